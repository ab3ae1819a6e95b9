#include "render/render_command.h"

#include "hopper/io/h5.h"

#include "../progress.h"
#include "../run_scene.h"
#include "render/frame.h"
#include "render/image_io.h"
#include "render/osmesa_context.h"
#include "render/snapshot_queue.h"

#include "hopper/hopper.h"
#include "hopper/scene.h"
#include "hopper/simulation.h"

#include <CLI/CLI.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <thread>

namespace hopperapp {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

bool parse_size(const std::string& s, int& w, int& h) {
    const auto x = s.find_first_of("xX");
    if (x == std::string::npos) return false;
    try {
        std::size_t p1 = 0, p2 = 0;
        const std::string a = s.substr(0, x), b = s.substr(x + 1);
        w = std::stoi(a, &p1);
        h = std::stoi(b, &p2);
        return p1 == a.size() && p2 == b.size();
    } catch (...) {
        return false;
    }
}

bool parse_range(const std::string& s, double& lo, double& hi) {
    const auto c = s.find(',');
    if (c == std::string::npos) return false;
    try {
        std::size_t p1 = 0, p2 = 0;
        const std::string a = s.substr(0, c), b = s.substr(c + 1);
        lo = std::stod(a, &p1);
        hi = std::stod(b, &p2);
        return p1 == a.size() && p2 == b.size() && std::isfinite(lo) && std::isfinite(hi);
    } catch (...) {
        return false;
    }
}

int bad(const std::string& msg) {
    std::cerr << "error: " << msg << "\n";
    return 2;
}

/// What the render thread reports back.
struct WorkerResult {
    std::mutex m;
    std::string error;
    std::size_t frames = 0;
    double t_draw = 0, t_png = 0, t_movie = 0;  ///< seconds in total
    std::size_t particles = 0;                   ///< summed over frames
};

/// The render thread: its own OSMesa context, renders each queued snapshot and writes it.
void render_worker(SnapshotQueue& queue, WorkerResult& res, const FrameSettings& settings, int width, int height,
                   std::string out_dir, std::string still_file, std::string movie_file, double fps,
                   std::atomic<int>& ready) {
    auto fail = [&](const std::string& e) {
        {
            std::lock_guard lk(res.m);
            if (res.error.empty()) res.error = e;
        }
        queue.stop();
    };
    std::unique_ptr<OsMesaContext> ctx;
    std::unique_ptr<FrameRenderer> frame;
    MovieWriter movie;
    try {
        ctx = OsMesaContext::create_current(width, height);
        frame = std::make_unique<FrameRenderer>(*ctx, settings);
    } catch (const std::exception& e) {
        fail(e.what());
        ready = -1;
        ready.notify_all();
        return;
    }
    std::string err;
    if (!movie_file.empty() && !movie.open(movie_file, width, height, fps, err)) {
        fail(err);
        ready = -1;
        ready.notify_all();
        return;
    }
    ready = 1;
    ready.notify_all();
    std::vector<std::uint8_t> rgb;
    std::size_t index = 0;
    while (auto snap = queue.pop()) {
        const auto t0 = Clock::now();
        frame->render(*snap);
        if (!ctx->read_rgb(rgb)) {
            fail("cannot read the rendered pixels back");
            return;
        }
        const auto t1 = Clock::now();
        const std::size_t n = snap->size();
        queue.release(std::move(snap));
        std::string path = still_file;
        if (path.empty()) {
            char name[32];
            std::snprintf(name, sizeof name, "frame_%05zu.png", index);
            path = (fs::path(out_dir) / name).string();
        }
        if (!write_png(path, width, height, rgb, err)) {
            fail(err);
            return;
        }
        const auto t2 = Clock::now();
        if (movie.is_open() && !movie.write(rgb, err)) {
            fail(err);
            return;
        }
        const auto t3 = Clock::now();
        std::lock_guard lk(res.m);
        res.t_draw += std::chrono::duration<double>(t1 - t0).count();
        res.t_png += std::chrono::duration<double>(t2 - t1).count();
        res.t_movie += std::chrono::duration<double>(t3 - t2).count();
        res.particles += n;
        res.frames = ++index;
    }
    if (queue.stopped()) return;
    if (movie.is_open() && !movie.close(err)) fail(err);
}

}  // namespace

std::string load_scene_and_view(const std::string& path, const std::vector<std::string>& sets, const std::string& view_word,
                                LoadedScene& out) {
    auto loaded = hopper::load_scene(path, sets);
    if (auto* e = std::get_if<hopper::SceneError>(&loaded)) return e->message;
    out.scene = std::move(std::get<hopper::Scene>(loaded));
    const std::string word = view_word.empty() ? out.scene.render_view : view_word;
    const auto view = parse_view(word);
    if (!view) return "--view " + word + ": unknown view; allowed: " + view_names();
    out.view = *view;
    return "";
}

namespace {

/// The output options, checked: what render_scene and render_replay share.
struct OutputSpec {
    ColourField field = ColourField::speed;
    int width = 0, height = 0;
    double every = 0;
    RangeSpec range;
    CutMode cut = CutMode::automatic;
    bool still = false;
};

/// Checks the output options; "" or the message (the option, its value, what is allowed).
std::string check_outputs(const RenderOptions& opt, OutputSpec& o) {
    const auto field = parse_field(opt.colour);
    if (!field) return "--colour " + opt.colour + ": unknown field; allowed: " + field_names();
    o.field = *field;
    if (!parse_size(opt.size, o.width, o.height) || o.width < 16 || o.height < 16 || o.width > 8192 || o.height > 8192)
        return "--size " + opt.size + ": expected WxH with 16 <= W, H <= 8192, e.g. --size 1280x720";
    if (!opt.movie.empty() && (o.width % 2 || o.height % 2))
        return "--size " + opt.size + ": a movie (H.264, yuv420p) needs an even width and height, e.g. 1280x720";
    if (!(opt.fps > 0) || opt.fps > 1000) return "--fps " + std::to_string(opt.fps) + ": must be in (0, 1000]";
    if (opt.every < 0 || !std::isfinite(opt.every)) return "--every " + std::to_string(opt.every) + ": must be > 0 (simulated seconds)";
    o.every = opt.every > 0 ? opt.every : 1.0 / opt.fps;
    if (!opt.range.empty()) {
        if (!parse_range(opt.range, o.range.lo, o.range.hi) || !(o.range.hi > o.range.lo))
            return "--range " + opt.range + ": expected lo,hi with lo < hi, in the field's unit, e.g. --range 0,1.5";
        o.range.fixed = true;
    }
    if (opt.cut == "on") o.cut = CutMode::on;
    else if (opt.cut == "off") o.cut = CutMode::off;
    else if (opt.cut != "auto") return "--cut " + opt.cut + ": allowed: auto, on, off";
    if (opt.samples < 1 || opt.samples > 16) return "--samples " + std::to_string(opt.samples) + ": must be 1 to 16";
    o.still = opt.at >= 0;
    if (o.still && !opt.movie.empty()) return "--at " + std::to_string(opt.at) + ": a still has no movie; leave out --movie";
    if (opt.out.empty()) return "--out: required (the frame directory, or with --at the still's .png file)";
    if (o.still && fs::path(opt.out).extension() != ".png")
        return "--out " + opt.out + ": with --at, --out is the still's file name and must end in .png";
    if (opt.duration < 0)
        return "--duration " + std::to_string(opt.duration) + ": must be > 0 (simulated seconds), or 0 for the scene's end";
    return "";
}

/// Creates the output directories; "" or why not.
std::string make_output_dirs(const RenderOptions& opt, bool still) {
    std::error_code ec;
    const fs::path out(opt.out);
    if (still) {
        if (out.has_parent_path()) fs::create_directories(out.parent_path(), ec);
    } else {
        fs::create_directories(out, ec);
    }
    if (ec) return "--out " + opt.out + ": cannot create the directory: " + ec.message();
    if (!opt.movie.empty() && fs::path(opt.movie).has_parent_path()) {
        fs::create_directories(fs::path(opt.movie).parent_path(), ec);
        if (ec) return "--movie " + opt.movie + ": cannot create the directory: " + ec.message();
    }
    return "";
}

FrameSettings frame_settings(const RenderOptions& opt, const OutputSpec& o, View view) {
    FrameSettings settings;
    settings.view = view;
    settings.cut = o.cut;
    settings.range = o.range;
    settings.overlay = !opt.no_overlay;
    settings.samples = opt.samples;
    return settings;
}

/// The render thread, started and ready (its context and movie open), or the error.
struct Worker {
    SnapshotQueue queue{2};
    WorkerResult res;
    std::thread thread;

    std::string start(const RenderOptions& opt, const OutputSpec& o, const FrameSettings& settings) {
        std::atomic<int> ready{0};
        const std::string out = opt.out;
        thread = std::thread(render_worker, std::ref(queue), std::ref(res), std::cref(settings), o.width, o.height,
                             o.still ? std::string() : out, o.still ? out : std::string(), opt.movie, opt.fps, std::ref(ready));
        ready.wait(0);
        if (ready < 0) {
            thread.join();
            return res.error;
        }
        return "";
    }
    void finish() {
        queue.close();
        if (thread.joinable()) thread.join();
    }
    ~Worker() { finish(); }
};

/// The closing lines: what was written and where the time went.
void print_summary(const RenderOptions& opt, const OutputSpec& o, const WorkerResult& res, double wall, double t_sim,
                   double t_snap, double still_time) {
    if (opt.quiet) return;
    const double nf = double(std::max<std::size_t>(res.frames, 1));
    if (o.still) std::fprintf(stderr, "wrote %s (t = %.4f s)\n", opt.out.c_str(), still_time);
    else
        std::fprintf(stderr, "wrote %zu frames (%dx%d) to %s%s%s\n", res.frames, o.width, o.height, opt.out.c_str(),
                     opt.movie.empty() ? "" : " and ", opt.movie.c_str());
    std::fprintf(stderr,
                 "time: %.1f s wall, simulation %.1f s, snapshots %.3f s; per frame (render thread): draw + read back %.1f ms "
                 "(%.1f fps, %.0f particles), PNG %.1f ms, ffmpeg %.1f ms\n",
                 wall, t_sim, t_snap, 1e3 * res.t_draw / nf, res.t_draw > 0 ? nf / res.t_draw : 0.0,
                 double(res.particles) / nf, 1e3 * res.t_png / nf, 1e3 * res.t_movie / nf);
}

}  // namespace

int render_scene(const RenderOptions& opt) {
    if (!opt.replay.empty()) return render_replay(opt);
    // --- check the options (nothing is written before all of them pass) ---
    if (opt.scene.empty()) return bad("render: a scene file is required (e.g. assets/scenes/lab.toml), or --replay RUN.h5 to draw a run's snapshots");
    if (opt.start >= 0) return bad("--start " + std::to_string(opt.start) + ": only with --replay (a run starts at its beginning, or at --from's checkpoint)");
    OutputSpec o;
    if (const std::string e = check_outputs(opt, o); !e.empty()) return bad(e);
    const bool still = o.still;
    const double every = o.every;
    const ColourField* field = &o.field;

    // --- the scene, as `hopperdem run` builds it ---
    LoadedScene ls;
    if (const std::string err = load_scene_and_view(opt.scene, opt.sets, opt.view, ls); !err.empty()) return bad(err);
    hopper::Scene& scene = ls.scene;
    const std::optional<View> view = ls.view;
    auto made = hopper::make_run(scene, opt.threads);
    if (auto* e = std::get_if<hopper::SceneError>(&made)) return bad(e->message);
    auto& setup = std::get<hopper::RunSetup>(made);
    hopper::Run& run = *setup.run;
    const hopper::TimeStepInfo& dtinfo = setup.dt;
    hopper::Simulation* sim = &run.sim();
    if (!opt.from.empty()) {
        // A run's state part way (its checkpoint.h5, or a settled bed): drawn from there on, so
        // that a frame of a long discharge needs no rerun of what came before.
        hopper::Archive ar;
        std::string err;
        if (!hopper::io::read_checkpoint(opt.from, ar, err)) return bad("--from " + opt.from + ": " + err);
        if (const std::string e = run.load(ar); !e.empty())
            return bad("--from " + opt.from + ": the checkpoint does not fit the scene (" + e + "). Fix: the scene and --set it was written with");
        if (still && opt.at < sim->time()) {
            char b[160];
            std::snprintf(b, sizeof b, "--at %g: the checkpoint is at t = %g s; a still from it is at that time or later", opt.at, sim->time());
            return bad(b);
        }
    }
    if (*field == ColourField::force) {
        sim->set_force_recording(true);  // Particles::force_sum exists only while recording
        sim->refresh_forces();
    }

    // --- outputs ---
    if (const std::string e = make_output_dirs(opt, still); !e.empty()) return bad(e);

    const double dt = sim->model().dt;
    if (still) run.set_end_time(opt.at);  // else the scene's end condition (make_run)
    else if (opt.duration > 0) run.set_end_time(sim->time() + opt.duration);

    const FrameSettings settings = frame_settings(opt, o, *view);
    Worker worker;
    if (const std::string e = worker.start(opt, o, settings); !e.empty()) {
        std::cerr << "error: render: " << e << "\n";
        return 1;
    }
    SnapshotQueue& queue = worker.queue;
    const WorkerResult& res = worker.res;
    if (!opt.quiet) {
        std::fprintf(stderr, "hopperdem render %s: %zu particles, dt %.3g s, %d threads; %dx%d, colour %s, view %s, ",
                     opt.scene.c_str(), sim->particles().size(), dt, sim->threads(), o.width, o.height, field_info(*field).name,
                     view_name(*view));
        if (still) std::fprintf(stderr, "a still at t = %g s\n", opt.at);
        else std::fprintf(stderr, "a frame every %g s of simulated time\n", every);
        if (!dtinfo.note.empty()) std::fprintf(stderr, "%s\n", dtinfo.note.c_str());
    }

    const double remove_below = scene.has_hopper ? scene.discharge.remove_below : 0.0;
    auto send = [&]() -> bool {
        auto snap = queue.acquire();
        if (!snap) return false;
        take_snapshot(*sim, run.hopper(), *field, scene.name, *snap);
        snap->remove_below = remove_below;
        queue.push(std::move(snap));
        return true;
    };

    Progress progress(opt.quiet);
    const auto t_start = Clock::now();
    double t_sim = 0, t_snap = 0;
    std::size_t sent = 0;
    // Index of the next frame, due at next_frame * every (from a checkpoint: the first after its time).
    std::uint64_t next_frame = opt.from.empty() ? 0 : std::uint64_t(std::ceil(sim->time() / every - 1e-9));
    hopper::StepStatus status = hopper::StepStatus::ok;
    bool reached = !still || opt.at <= sim->time() + 0.5 * dt;
    bool ok = true;
    if (!still) {
        const auto t0 = Clock::now();
        ok = send();
        t_snap += seconds_since(t0);
        ++sent;
        ++next_frame;
    }
    for (std::uint64_t s = 1; ok && sim->steps() < run.end_step() && !(still && reached); ++s) {
        const auto t0 = Clock::now();
        status = run.advance();
        t_sim += seconds_since(t0);
        if (status != hopper::StepStatus::ok) break;
        const double t = sim->time();
        if (still) {
            reached = t >= opt.at - 0.5 * dt;
        } else if (t >= double(next_frame) * every - 0.5 * dt) {
            const auto t1 = Clock::now();
            ok = send();
            t_snap += seconds_since(t1);
            ++sent;
            while (double(next_frame) * every - 0.5 * dt <= t) ++next_frame;
        }
        if (run.finished()) break;
        if ((s & 255) == 0) {
            char what[160];
            // Up to the end time, or as `hopperdem run`: the share of the bed that has left.
            const double frac = run.has_end_time() ? std::min(1.0, t / run.end_time()) : run.progress();
            std::snprintf(what, sizeof what, "%s t = %.3f s, %zu particles, %zu frames", run.phase_name(), t,
                          sim->particles().size(), sent);
            progress.update(frac, what);
        }
    }
    if (ok && still) {
        if (!reached) {
            worker.finish();
            progress.done();
            std::cerr << "error: --at " << opt.at << ": the run ended at t = " << sim->time() << " s ("
                      << (run.hopper() ? run.phase_name() : "end_time") << ") before that time\n";
            return 1;
        }
        const auto t1 = Clock::now();
        ok = send();
        t_snap += seconds_since(t1);
        ++sent;
    }
    worker.finish();
    progress.done();
    const double wall = seconds_since(t_start);
    if (!res.error.empty()) {
        std::cerr << "error: render: " << res.error << "\n";
        return 1;
    }
    print_summary(opt, o, res, wall, t_sim, t_snap, sim->time());
    if (status != hopper::StepStatus::ok) {
        std::cerr << "error: the run stopped at " << hopper::describe_stop(run.report()) << "; frames up to then were written\n";
        return 1;
    }
    return 0;
}

int render_replay(const RenderOptions& opt) {
    // --- check the options (nothing is written before all of them pass) ---
    if (!opt.scene.empty())
        return bad("render --replay " + opt.replay + ": leave out the scene (" + opt.scene + "); the run file holds the scene it was run with");
    if (!opt.sets.empty()) return bad("--set " + opt.sets.front() + ": not with --replay (the snapshots were recorded with the run's own scene)");
    if (!opt.from.empty()) return bad("--from " + opt.from + ": not with --replay (--start picks where in the run file to begin)");
    if (opt.threads != -1) return bad("--threads: not with --replay (nothing is simulated)");
    OutputSpec o;
    if (const std::string e = check_outputs(opt, o); !e.empty()) return bad(e);

    fs::path h5(opt.replay);
    if (fs::is_directory(h5)) h5 /= "run.h5";
    hopper::io::RunReader rd;
    std::string err;
    if (!rd.open(h5, err))
        return bad("--replay " + opt.replay + ": " + err + ". Fix: name a run.h5 (or its run directory) written with output.snapshots = true");
    const auto& all = rd.snapshots();
    if (all.empty()) return bad("--replay " + h5.string() + ": the run file holds no snapshots. Fix: run with output.snapshots = true");

    // The run's scene, as it ran: its walls (and the view's default).
    auto loaded = load_run_scene(rd, h5.string());
    if (auto* e = std::get_if<hopper::SceneError>(&loaded))
        return bad("--replay " + h5.string() + ": its scene does not load (" + e->message + ")");
    hopper::Scene scene = std::move(std::get<hopper::Scene>(loaded));
    const std::string view_word = opt.view.empty() ? scene.render_view : opt.view;
    const auto view = parse_view(view_word);
    if (!view) return bad("--view " + view_word + ": unknown view; allowed: " + view_names());
    auto made = hopper::make_run(scene, 1);
    if (auto* e = std::get_if<hopper::SceneError>(&made)) return bad("--replay " + h5.string() + ": " + e->message);
    const std::vector<hopper::Wall> walls = std::get<hopper::RunSetup>(made).run->sim().model().walls;

    // Which snapshots: from --start for --duration, thinned to one every --every; or --at's nearest.
    const double eps = 1e-9;
    std::vector<const hopper::io::SnapshotInfo*> chosen;
    if (o.still) {
        const hopper::io::SnapshotInfo* best = &all.front();
        for (const auto& si : all)
            if (std::abs(si.time - opt.at) < std::abs(best->time - opt.at)) best = &si;
        const double spacing = all.size() > 1 ? (all.back().time - all.front().time) / double(all.size() - 1) : 0.0;
        if (std::abs(best->time - opt.at) > 0.5 * spacing + eps) {
            char b[240];
            std::snprintf(b, sizeof b, "--at %g: the run file's snapshots are from t = %g to %g s (about every %g s). Fix: a time in that range",
                          opt.at, all.front().time, all.back().time, spacing);
            return bad(b);
        }
        chosen.push_back(best);
    } else {
        const double t0 = opt.start >= 0 ? opt.start : all.front().time;
        const double t1 = opt.duration > 0 ? t0 + opt.duration : std::numeric_limits<double>::infinity();
        double due = t0;
        for (const auto& si : all) {
            if (si.time < t0 - eps || si.time > t1 + eps) continue;
            if (opt.every > 0 && si.time < due - eps) continue;
            chosen.push_back(&si);
            due = si.time + opt.every;
        }
        if (chosen.empty()) {
            char b[240];
            std::snprintf(b, sizeof b, "--start %g --duration %g: no snapshot of the run file lies there (they are from t = %g to %g s)",
                          t0, opt.duration, all.front().time, all.back().time);
            return bad(b);
        }
    }
    if (o.field == ColourField::force) {
        std::vector<float> probe;
        if (!rd.read(*chosen.front(), "collision_force", probe, err))
            return bad("--colour force: the run file has no collision_force (the run recorded no contact forces). Fix: another --colour, "
                       "or run again with simulation.record_forces = true");
    }

    // The discharge series, for the overlay's plot and the rate fitted so far.
    std::vector<double> ser_t, ser_m, ser_n;
    if (!rd.read_column("/discharge", "t_since_open_s", ser_t, err) || !rd.read_column("/discharge", "mass_kg", ser_m, err) ||
        !rd.read_column("/discharge", "count", ser_n, err) || ser_t.size() != ser_m.size() || ser_t.size() != ser_n.size())
        ser_t.clear(), ser_m.clear(), ser_n.clear();
    if (ser_t.empty()) {
        // A run still going (or killed) has written no /discharge table yet: the snapshots' own
        // discharged mass stands in for it, at the snapshots' interval (the counts unknown).
        for (const auto& si : all)
            if (si.phase == "discharging" || si.phase == "done") {
                ser_t.push_back(si.time_since_open);
                ser_m.push_back(si.discharged_mass);
            }
    }
    double filled = 0;
    if (!rd.read_attribute("/results", "particles_filled", filled)) rd.read_attribute("/psd/filled", "count", filled);

    if (const std::string e = make_output_dirs(opt, o.still); !e.empty()) return bad(e);
    const FrameSettings settings = frame_settings(opt, o, *view);
    Worker worker;
    if (const std::string e = worker.start(opt, o, settings); !e.empty()) {
        std::cerr << "error: render: " << e << "\n";
        return 1;
    }
    if (!opt.quiet)
        std::fprintf(stderr, "hopperdem render --replay %s: %zu of its %zu snapshots (t = %g to %g s); %dx%d, colour %s, view %s\n",
                     h5.c_str(), chosen.size(), all.size(), chosen.front()->time, chosen.back()->time, o.width, o.height,
                     field_info(o.field).name, view_name(*view));

    Progress progress(opt.quiet);
    const auto t_start = Clock::now();
    double t_read = 0;
    std::vector<float> x, d, v, w, f;
    for (std::size_t k = 0; k < chosen.size(); ++k) {
        const hopper::io::SnapshotInfo& si = *chosen[k];
        const auto t0 = Clock::now();
        if (!rd.read(si, "position", x, err) || !rd.read(si, "diameter", d, err) || !rd.read(si, "velocity", v, err) ||
            !rd.read(si, "angular_velocity", w, err) || (o.field == ColourField::force && !rd.read(si, "collision_force", f, err))) {
            worker.finish();
            std::cerr << "error: --replay " << h5.string() << ": snapshot " << si.group << ": " << err << "\n";
            return 1;
        }
        const std::size_t n = d.size();
        if (x.size() != 3 * n || v.size() != 3 * n || w.size() != 3 * n || (o.field == ColourField::force && f.size() != n)) {
            worker.finish();
            std::cerr << "error: --replay " << h5.string() << ": snapshot " << si.group << ": its fields differ in length\n";
            return 1;
        }
        auto snap = worker.queue.acquire();
        if (!snap) break;
        snap->scene = scene.name;
        snap->time = si.time;
        snap->steps = std::size_t(si.step);
        snap->field = o.field;
        snap->centre.resize(n);
        snap->radius.resize(n);
        snap->value.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            const hopper::Vec3 xi(x[3 * i], x[3 * i + 1], x[3 * i + 2]), vi(v[3 * i], v[3 * i + 1], v[3 * i + 2]),
                wi(w[3 * i], w[3 * i + 1], w[3 * i + 2]);
            snap->centre[i] = {x[3 * i], x[3 * i + 1], x[3 * i + 2]};
            snap->radius[i] = 0.5f * d[i];
            snap->value[i] = field_value(o.field, xi, vi, wi, 0.5 * double(d[i]), o.field == ColourField::force ? double(f[i]) : 0.0);
        }
        const bool open = si.phase == "discharging" || si.phase == "done";
        snap->walls = walls;
        if (open)
            for (auto& wall : snap->walls)
                if (wall.is_gate) wall.enabled = false;
        snap->hopper = scene.has_hopper;
        snap->phase = si.phase;
        snap->time_since_open = si.time_since_open;
        snap->discharged_mass = si.discharged_mass;
        snap->filled = std::size_t(filled);
        snap->remove_below = scene.has_hopper ? scene.discharge.remove_below : 0.0;
        snap->series_t.clear();
        snap->series_mass.clear();
        snap->discharged_count = 0;
        snap->discharge_rate = 0;
        if (open) {
            // The series up to this snapshot, and the rate fitted over it as the run fits it.
            std::size_t upto = 0;
            while (upto < ser_t.size() && ser_t[upto] <= si.time_since_open + eps) {
                snap->series_t.push_back(float(ser_t[upto]));
                snap->series_mass.push_back(float(ser_m[upto]));
                if (upto < ser_n.size()) snap->discharged_count = std::size_t(ser_n[upto]);
                ++upto;
            }
            // Out so far: the settled bed less what is left (a lost particle stops the run, so
            // none is missing from a snapshot); the series' last sample may be a little older.
            if (filled >= double(si.count)) snap->discharged_count = std::size_t(filled) - si.count;
            const std::vector<double> st(ser_t.begin(), ser_t.begin() + std::ptrdiff_t(upto)),
                sm(ser_m.begin(), ser_m.begin() + std::ptrdiff_t(upto));
            snap->discharge_rate = hopper::fit_rate(st, sm, si.discharged_mass, scene.discharge.fit_from, scene.discharge.fit_to).rate;
        }
        worker.queue.push(std::move(snap));
        t_read += seconds_since(t0);
        char what[160];
        std::snprintf(what, sizeof what, "t = %.3f s, %zu particles, %zu of %zu frames", si.time, n, k + 1, chosen.size());
        progress.update(double(k + 1) / double(chosen.size()), what);
    }
    worker.finish();
    progress.done();
    const WorkerResult& res = worker.res;
    if (!res.error.empty()) {
        std::cerr << "error: render: " << res.error << "\n";
        return 1;
    }
    print_summary(opt, o, res, seconds_since(t_start), 0.0, t_read, chosen.back()->time);
    return 0;
}

std::function<int()> add_render_commands(CLI::App& app) {
    auto opt = std::make_shared<RenderOptions>();
    auto* cmd = app.add_subcommand("render", "Run a scene and write rendered frames (PNG), an MP4 movie, or a still, off-screen (OSMesa)");
    cmd->add_option("scene", opt->scene, "Scene file (TOML), e.g. assets/scenes/lab.toml (none with --replay)");
    cmd->add_option("--replay", opt->replay, "Draw the snapshots a run recorded (its run.h5, or its directory) instead of running: a movie of any stretch of a long run");
    cmd->add_option("--start", opt->start, "With --replay: begin at the first snapshot at or after this simulated time (s)");
    cmd->add_option("--out", opt->out, "Frame directory (frame_00000.png ...); with --at, the still's .png file")->required();
    cmd->add_option("--colour,--color", opt->colour, "Colour field: " + field_names() + " (default velocity)");
    cmd->add_option("--view", opt->view, "Camera: side (section through the axis), top, iso (default: the scene's render.view, else side)");
    cmd->add_option("--size", opt->size, "Frame size WxH in pixels (default 1280x720)");
    auto* every = cmd->add_option("--every", opt->every, "Simulated seconds between frames (default 1/fps: real time)");
    cmd->add_option("--fps", opt->fps, "Movie frame rate (default 25)");
    auto* movie = cmd->add_option("--movie", opt->movie, "Also write an H.264 MP4 through ffmpeg");
    cmd->add_option("--set", opt->sets, "Override a scene key: --set key=value (repeatable); checked like the file")->take_all();
    cmd->add_option("--threads", opt->threads, "Engine threads (default: the scene's simulation.threads, 0 = all hardware threads)");
    cmd->add_option("--range", opt->range, "Fixed colour range lo,hi in the field's unit (default: automatic, robust percentiles of each frame)");
    auto* at = cmd->add_option("--at", opt->at, "Write one still at this simulated time (--out is then the .png file)");
    cmd->add_option("--from", opt->from, "Start from this checkpoint (a run's checkpoint.h5 or a settled bed) of the same scene and --set: a still or frames part way through a long run");
    cmd->add_option("--duration", opt->duration, "Frames for this many simulated seconds from the start (default: to the scene's end)");
    cmd->add_option("--cut", opt->cut, "Cut-away plane through the axis: auto (on for side and iso), on, off");
    cmd->add_option("--samples", opt->samples, "Multisampling for smooth edges, 1 to 16 (default 4; 1: off)");
    cmd->add_flag("--no-overlay", opt->no_overlay, "No text, plot or colour bar");
    cmd->add_flag("--quiet", opt->quiet, "No progress output");
    at->excludes(every);
    at->excludes(movie);
    return [cmd, opt]() -> int {
        if (!*cmd) return -1;
        return render_scene(*opt);
    };
}

}  // namespace hopperapp
