// The GUI's parts: the command queue and the engine thread (commands between steps, in order;
// live and refill parameters; refused changes), the snapshot exchange, scripts, and the window
// itself under Xvfb (a scripted run on ci-small whose screenshot shows particles and plots).
#include "gui/engine_thread.h"
#include "gui/script.h"
#include "gui/timeline.h"
#include "gui/triple_buffer.h"
#include "render/image_io.h"

#include "subprocess.h"

#include <gtest/gtest.h>

#include <mutex>

#include <map>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <thread>

using namespace hopperapp;
namespace fs = std::filesystem;

namespace {

const std::string kCiSmall = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";

/// ci-small on one thread, as fast as it goes.
EngineOptions small_options() {
    EngineOptions o;
    o.scene = kCiSmall;
    o.threads = 1;
    o.speed = 0;
    return o;
}

std::unique_ptr<EngineThread> make_engine(EngineOptions o) {
    auto made = EngineThread::create(o);
    if (auto* e = std::get_if<std::string>(&made)) {
        ADD_FAILURE() << *e;
        return nullptr;
    }
    return std::move(std::get<std::unique_ptr<EngineThread>>(made));
}

/// Waits (up to `timeout` s) until the newest frame satisfies `pred`; returns it.
template <class Pred>
bool wait_for(EngineThread& e, Pred pred, double timeout = 60) {
    const auto t0 = std::chrono::steady_clock::now();
    while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < timeout) {
        e.frames().acquire();
        if (pred(e.frames().front())) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return false;
}

}  // namespace

TEST(TripleBuffer, ReaderGetsTheNewestAndKeepsItsOwn) {
    TripleBuffer<int> tb;
    EXPECT_FALSE(tb.acquire());  // nothing published
    tb.back() = 1;
    tb.publish();
    tb.back() = 2;
    tb.publish();  // 1 is dropped: the reader only ever wants the newest
    EXPECT_TRUE(tb.fresh());
    EXPECT_TRUE(tb.acquire());
    EXPECT_EQ(tb.front(), 2);
    EXPECT_FALSE(tb.acquire());  // nothing newer: the reader keeps 2
    EXPECT_EQ(tb.front(), 2);
    tb.back() = 3;  // the writer's buffer is never the reader's
    EXPECT_EQ(tb.front(), 2);
    tb.publish();
    EXPECT_TRUE(tb.acquire());
    EXPECT_EQ(tb.front(), 3);
    EXPECT_EQ(tb.published(), 3u);
}

TEST(CommandQueue, DrainsEverythingInPushOrder) {
    CommandQueue q;
    std::vector<std::thread> pushers;
    for (int t = 0; t < 3; ++t)
        pushers.emplace_back([&q] {
            for (int i = 0; i < 200; ++i) q.push(Command::Kind::step);
        });
    std::vector<std::pair<std::uint64_t, Command>> got, all;
    for (int k = 0; k < 50; ++k) {
        q.drain(got);
        all.insert(all.end(), got.begin(), got.end());
    }
    for (auto& t : pushers) t.join();
    q.drain(got);
    all.insert(all.end(), got.begin(), got.end());
    ASSERT_EQ(all.size(), 600u);
    for (std::size_t i = 0; i < all.size(); ++i) EXPECT_EQ(all[i].first, i + 1);  // sequence = order of pushing
}

// Commands reach the simulation only between steps, in the order they were posted; a paused
// engine takes exactly the steps asked for.
TEST(EngineThread, CommandsApplyBetweenStepsInOrder) {
    EngineOptions o = small_options();
    o.start_paused = true;
    auto e = make_engine(o);
    ASSERT_TRUE(e);
    e->start();
    ASSERT_TRUE(wait_for(*e, [](const EngineFrame& f) { return f.info.state == "paused"; }));
    const std::uint64_t s0 = e->frames().front().snap.steps;
    e->post(Command::steps(25));
    const std::uint64_t last = e->post(Command::Kind::pause);
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= last; }));
    // The pause right after the step command stops it before its 25 steps are done, or the 25
    // ran first: either way the log is in order. Now 25 steps alone:
    ASSERT_TRUE(wait_for(*e, [](const EngineFrame& f) { return f.info.state == "paused"; }));
    e->frames().acquire();
    const std::uint64_t s1 = e->frames().front().snap.steps;
    EXPECT_GE(s1, s0);
    const std::uint64_t st = e->post(Command::steps(25));
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= st && f.info.state == "paused" && f.snap.steps >= s1 + 25; }));
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    e->frames().acquire();
    EXPECT_EQ(e->frames().front().snap.steps, s1 + 25);  // exactly: paused again after them

    // A burst of commands while running.
    e->post(Command::Kind::resume);
    std::vector<std::uint64_t> seqs;
    for (int i = 0; i < 40; ++i) {
        Command c;
        c.kind = i % 2 ? Command::Kind::set_colour : Command::Kind::set_speed;
        c.field = i % 4 == 1 ? ColourField::diameter : ColourField::speed;
        c.number = 0;
        seqs.push_back(e->post(c));
        if (i % 7 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(3));
    }
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= seqs.back(); }));
    e->stop();
    const auto log = e->applied();
    ASSERT_GE(log.size(), 44u);
    for (std::size_t i = 0; i < log.size(); ++i) {
        EXPECT_TRUE(log[i].between_steps) << "command " << log[i].seq << " applied inside a step";
        if (i) {
            EXPECT_EQ(log[i].seq, log[i - 1].seq + 1) << "out of order";
            EXPECT_GE(log[i].step, log[i - 1].step);
        }
    }
}

// Live keys apply to the running simulation; the others wait for a refill, which clears them;
// a refused change is reported and its old value handed back.
TEST(EngineThread, LiveChangesRefillChangesAndRefusals) {
    auto e = make_engine(small_options());
    ASSERT_TRUE(e);
    ASSERT_TRUE(e->frames().acquire());  // create() published the first snapshot
    EXPECT_EQ(e->frames().front().info.run_id, 1);
    e->start();
    auto set = [&](const std::string& k, const std::string& v) {
        return e->post(Command::set(k, v));
    };
    const auto a = set("contact.particle_particle.friction", "0.3");
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= a; }));
    EXPECT_TRUE(e->frames().front().info.pending_refill.empty());
    const auto b = set("psd.sigma_over_mu", "0.5");
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= b; }));
    EXPECT_EQ(e->frames().front().info.pending_refill, std::vector<std::string>{"psd.sigma_over_mu"});
    EXPECT_NE(e->frames().front().info.message.find("next refill"), std::string::npos);
    // dt far above the critical time step: refused (the scene does not allow large dt), old value back.
    const auto c = set("simulation.dt", "0.001");
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= c; }));
    const EngineInfo& in = e->frames().front().info;
    EXPECT_TRUE(in.message_error);
    EXPECT_NE(in.message.find("dt"), std::string::npos) << in.message;
    ASSERT_EQ(in.reverted.size(), 1u);
    EXPECT_EQ(in.reverted[0].rfind("simulation.dt=", 0), 0u);
    EXPECT_LT(in.dt.dt, 1e-4);
    // Out of range: refused by the parameter record.
    const auto d = set("contact.particle_wall.restitution", "1.5");
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= d; }));
    EXPECT_NE(e->frames().front().info.message.find("restitution"), std::string::npos);
    const auto r = e->post(Command::Kind::refill);
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= r; }));
    EXPECT_EQ(e->frames().front().info.run_id, 2);
    EXPECT_TRUE(e->frames().front().info.pending_refill.empty());
    EXPECT_EQ(e->frames().front().info.label, "sigma/mu = 0.50");
    e->stop();
    const auto log = e->applied();
    ASSERT_EQ(log.size(), 5u);
    EXPECT_TRUE(log[0].accepted);
    EXPECT_TRUE(log[1].accepted);
    EXPECT_FALSE(log[2].accepted);
    EXPECT_FALSE(log[3].accepted);
    EXPECT_TRUE(log[4].accepted);
}

// The whole cycle the GUI drives: fill, wait settled, open, discharge to the end, record the
// run; closing the outlet mid-way stops the flow without losing a particle.
TEST(EngineThread, FillOpenCloseAndFinish) {
    auto e = make_engine(small_options());
    ASSERT_TRUE(e);
    e->start();
    ASSERT_TRUE(wait_for(*e, [](const EngineFrame& f) { return f.info.settled; }, 300));
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    e->frames().acquire();
    const auto& f0 = e->frames().front();
    EXPECT_FALSE(f0.info.outlet_open);  // waits for the command
    EXPECT_FALSE(f0.info.running);
    const std::size_t n0 = f0.info.particles;
    e->post(Command::Kind::open_outlet);
    ASSERT_TRUE(wait_for(*e, [](const EngineFrame& f) { return f.snap.discharged_count >= 20; }, 300));
    const auto cl = e->post(Command::Kind::close_outlet);
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= cl; }));
    e->frames().acquire();
    const std::size_t out_closed = e->frames().front().snap.discharged_count;
    EXPECT_FALSE(e->frames().front().info.outlet_open);
    // Let what was below the outlet leave; then nothing more may.
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    e->frames().acquire();
    const std::size_t out_a = e->frames().front().snap.discharged_count;
    std::this_thread::sleep_for(std::chrono::milliseconds(1000));
    e->frames().acquire();
    const auto& fc = e->frames().front();
    EXPECT_EQ(fc.snap.discharged_count, out_a) << "particles left through a closed outlet";
    EXPECT_GE(out_a, out_closed);
    EXPECT_EQ(fc.info.particles + fc.snap.discharged_count, n0);
    EXPECT_NE(fc.info.state, "done");  // closed time does not count as a stall
    e->post(Command::Kind::open_outlet);
    ASSERT_TRUE(wait_for(*e, [](const EngineFrame& f) { return f.info.state == "done"; }, 600));
    ASSERT_TRUE(wait_for(*e, [](const EngineFrame& f) { return f.info.finished_runs == 1; }));
    e->stop();
    const auto runs = e->finished();
    ASSERT_EQ(runs.size(), 1u);
    EXPECT_GT(runs[0].results.discharge_rate, 0);
    EXPECT_EQ(runs[0].results.particles_lost, 0u);
    EXPECT_EQ(runs[0].label, "sigma/mu = 0.20");
    EXPECT_FALSE(runs[0].t.empty());
}

// The bed cache through the engine thread's hooks (the app gives it hopper::io::BedCache): the
// first fill stores its settled bed once; a refill of the same scene loads it and is settled at
// once with the same particles; a live change during a fill keeps that fill's bed out.
TEST(EngineThread, RefillLoadsTheBedSettledBefore) {
    struct Cache {
        std::mutex m;
        std::map<std::string, hopper::Archive> beds;
        int stores = 0, finds = 0, hits = 0;
    };
    auto cache = std::make_shared<Cache>();
    auto key = [](const std::string& scene, const std::vector<std::string>& sets, int threads) {
        std::string k = scene + "|" + std::to_string(threads);
        for (const auto& s : sets) k += "|" + s;
        return k;
    };
    EngineOptions o = small_options();
    o.find_bed = [cache, key](const std::string& scene, const std::vector<std::string>& sets, int threads, hopper::Archive& bed) {
        std::lock_guard lk(cache->m);
        ++cache->finds;
        auto it = cache->beds.find(key(scene, sets, threads));
        if (it == cache->beds.end()) return false;
        ++cache->hits;
        bed = it->second;
        return true;
    };
    o.store_bed = [cache, key](const std::string& scene, const std::string&, const std::vector<std::string>& sets, int threads,
                               hopper::Archive&& bed) {
        std::lock_guard lk(cache->m);
        ++cache->stores;
        cache->beds[key(scene, sets, threads)] = std::move(bed);
    };
    auto e = make_engine(o);
    ASSERT_TRUE(e);
    e->start();
    ASSERT_TRUE(wait_for(*e, [](const EngineFrame& f) { return f.info.settled; }, 300));
    e->frames().acquire();
    const std::size_t n0 = e->frames().front().info.particles;
    {
        std::lock_guard lk(cache->m);
        EXPECT_EQ(cache->stores, 1) << "the settled bed is stored once";
        EXPECT_EQ(cache->hits, 0);
    }
    const auto r = e->post(Command::Kind::refill);
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= r; }));
    e->frames().acquire();
    const auto& f1 = e->frames().front();
    EXPECT_TRUE(f1.info.settled) << "a refill to a bed settled before is settled at once";
    EXPECT_EQ(f1.info.particles, n0);
    EXPECT_NE(f1.info.message.find("bed cache"), std::string::npos) << f1.info.message;
    {
        std::lock_guard lk(cache->m);
        EXPECT_EQ(cache->hits, 1);
        EXPECT_EQ(cache->stores, 1) << "a bed from the cache is not stored again";
    }
    // Another PSD: a new fill, with a live change during it (friction): its bed is not stored.
    e->post(Command::set("psd.sigma_over_mu", "0.25"));
    const auto r2 = e->post(Command::Kind::refill);
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= r2; }));
    const auto l = e->post(Command::set("contact.particle_particle.friction", "0.5"));
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= l && f.info.settled; }, 300));
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    e->stop();
    std::lock_guard lk(cache->m);
    EXPECT_EQ(cache->stores, 1) << "a fill with a live change is not the scene's bed";
    EXPECT_EQ(cache->finds, 3);
}

// The scene menu (docs/gui.md): another scene file is loaded with its own values (the changes
// made to the last one dropped) and filled; a scene that does not load is refused with its
// reason, and the run in progress goes on; the finished discharges stay, labelled by scene.
TEST(EngineThread, SceneMenuLoadsAnotherSceneAndRefusesABadOne) {
    const std::string two = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/two-spheres.toml";
    const fs::path bad = fs::temp_directory_path() / "hopper_gui_bad_scene.toml";
    {
        std::ofstream f(bad);
        f << "[simulation]\ndt = -1\n";
    }
    EngineOptions o = small_options();
    o.sets = {"psd.sigma_over_mu=0.25"};
    auto e = make_engine(o);
    ASSERT_TRUE(e);
    e->start();
    ASSERT_TRUE(wait_for(*e, [](const EngineFrame& f) { return f.info.settled; }, 300));
    e->frames().acquire();
    const std::size_t n_small = e->frames().front().info.particles;
    EXPECT_EQ(e->frames().front().info.scene, kCiSmall);
    EXPECT_EQ(e->frames().front().info.label, "sigma/mu = 0.25");
    // A bad scene: refused, the hopper run stays.
    const auto r1 = e->post(Command::scene(bad.string()));
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= r1; }));
    e->frames().acquire();
    {
        const auto& f = e->frames().front();
        EXPECT_TRUE(f.info.message_error);
        EXPECT_NE(f.info.message.find("simulation.dt"), std::string::npos) << f.info.message;
        EXPECT_EQ(f.info.scene, kCiSmall);
        EXPECT_EQ(f.info.particles, n_small);
        EXPECT_TRUE(f.info.hopper);
    }
    // Another scene: its own particles, no hopper, no PSD override carried over.
    const auto r2 = e->post(Command::scene(two));
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= r2; }));
    e->frames().acquire();
    {
        const auto& f = e->frames().front();
        EXPECT_EQ(f.info.scene, two);
        EXPECT_FALSE(f.info.hopper);
        EXPECT_EQ(f.info.particles, 2u);
        EXPECT_FALSE(f.info.message_error) << f.info.message;
    }
    // And back: the hopper scene with its own width (the 0.25 override is gone), labelled by name.
    const auto r3 = e->post(Command::scene(kCiSmall));
    ASSERT_TRUE(wait_for(*e, [&](const EngineFrame& f) { return f.info.applied_seq >= r3; }));
    e->frames().acquire();
    {
        const auto& f = e->frames().front();
        EXPECT_EQ(f.info.scene, kCiSmall);
        EXPECT_TRUE(f.info.hopper);
        EXPECT_EQ(f.info.label.find("ci-small: sigma/mu = "), 0u) << f.info.label;
        EXPECT_EQ(f.info.label.find("0.25"), std::string::npos) << f.info.label;
    }
    e->stop();
    std::error_code ec;
    fs::remove(bad, ec);
}

TEST(Script, ParsesEveryWhenAndAction) {
    std::vector<ScriptAction> s;
    const std::string text = "# demo\nnow set psd.sigma_over_mu 0.5   # wider\n+1.5 refill\nsettled open\nopened+0.2 screenshot a.png\n"
                             "t=3 speed max\ndone quit\n";
    ASSERT_FALSE(parse_script(text, "demo.txt", s));
    ASSERT_EQ(s.size(), 6u);
    EXPECT_EQ(s[0].action, "set");
    EXPECT_EQ(s[0].args, (std::vector<std::string>{"psd.sigma_over_mu", "0.5"}));
    EXPECT_EQ(s[1].when, ScriptAction::When::wall_after);
    EXPECT_DOUBLE_EQ(s[1].seconds, 1.5);
    EXPECT_EQ(s[2].when, ScriptAction::When::settled);
    EXPECT_EQ(s[3].when, ScriptAction::When::opened_after);
    EXPECT_EQ(s[4].when, ScriptAction::When::sim_time);
    EXPECT_EQ(s[5].line, 7);
    ScriptClock c;
    EXPECT_FALSE(script_due(s[1], c));
    c.wall_since_previous = 1.6;
    EXPECT_TRUE(script_due(s[1], c));
    EXPECT_FALSE(script_due(s[3], c));  // not open
    c.since_open = 0.25;
    EXPECT_TRUE(script_due(s[3], c));
    EXPECT_FALSE(script_due(s[5], c));
    c.done = true;
    EXPECT_TRUE(script_due(s[5], c));
}

namespace {
/// Records what a script does; the engine applies what is posted when told to.
struct FakeHost : ScriptHost {
    std::vector<std::string> log;
    bool caught_up = true;
    bool engine_caught_up() const override { return caught_up; }
    std::string set(const std::string& k, const std::string& v) override {
        log.push_back("set " + k + " " + v);
        return v == "9" ? "out of range" : "";
    }
    void posted(const std::string& what) {
        log.push_back(what);
        caught_up = false;
    }
    void refill() override { posted("refill"); }
    void open_outlet() override { posted("open"); }
    void close_outlet() override { posted("close"); }
    void pause() override { posted("pause"); }
    void resume() override { posted("resume"); }
    void step(long long n) override { posted("step " + std::to_string(n)); }
    void speed(double f) override { posted("speed " + std::to_string(f)); }
    std::string colour(const std::string& f) override { return f == "speed" ? "" : "unknown field"; }
    std::string view(const std::string& v) override {
        log.push_back("view " + v);
        return "";
    }
    void auto_open(bool on) override { posted(on ? "auto-open on" : "auto-open off"); }
    void screenshot(const std::string& p) override { log.push_back("screenshot " + p); }
    void record(const std::string& p) override { log.push_back("record " + p); }
    void stop_record() override { log.push_back("stop-record"); }
    void quit() override { log.push_back("quit"); }
    void error(const std::string& m) override { log.push_back("error " + m); }
    std::string scene(const std::string& p) override {
        posted("scene " + p);
        return "";
    }
};
}  // namespace

TEST(Script, RunnerActsInOrderAndWaitsForTheEngine) {
    std::vector<ScriptAction> s;
    // Lines that parse but that the host refuses when they run (a value the GUI refuses, a field it
    // cannot show): the runner reports them and goes on.
    ASSERT_FALSE(parse_script("now set psd.sigma_over_mu 9\nnow view top\nnow screenshot a.png\nnow step\nnow colour diameter\n"
                              "+2 refill\nsettled quit\n",
                              "r.txt", s));
    ScriptRunner run(s, "r.txt");
    FakeHost h;
    run.start(0);
    ScriptClock c;
    run.run_due(0, c, h);  // set, view, screenshot (no post) and step (posts: the turn ends)
    EXPECT_EQ(h.log, (std::vector<std::string>{"set psd.sigma_over_mu 9", "error r.txt:1: out of range", "view top", "screenshot a.png",
                                                "step 1"}));
    run.run_due(0, c, h);  // the engine has not applied the step yet
    EXPECT_EQ(h.log.size(), 5u);
    h.caught_up = true;
    run.run_due(0, c, h);  // colour fails: the error names the line; it ends the turn like a posting action
    EXPECT_EQ(h.log.back(), "error r.txt:5: colour diameter: unknown field");
    run.run_due(1, c, h);  // +2 is not due yet
    EXPECT_EQ(h.log.back(), "error r.txt:5: colour diameter: unknown field");
    run.run_due(2.5, c, h);
    EXPECT_EQ(h.log.back(), "refill");
    h.caught_up = true;
    run.run_due(3, c, h);
    EXPECT_FALSE(run.finished());
    c.settled = true;
    run.run_due(3, c, h);
    EXPECT_EQ(h.log.back(), "quit");
    EXPECT_TRUE(run.finished());
}

TEST(Script, ErrorsNameTheLineAndTheFix) {
    std::vector<ScriptAction> s;
    auto err = parse_script("now refill\nnow explode\n", "x.txt", s);
    ASSERT_TRUE(err);
    EXPECT_NE(err->message.find("x.txt:2"), std::string::npos);
    EXPECT_NE(err->message.find("allowed: set, refill"), std::string::npos) << err->message;
    err = parse_script("soon refill\n", "x.txt", s);
    ASSERT_TRUE(err);
    EXPECT_NE(err->message.find("+SECONDS"), std::string::npos);
    err = parse_script("+x refill\n", "x.txt", s);
    ASSERT_TRUE(err);
    err = parse_script("now set psd.sigma_over_mu\n", "x.txt", s);
    ASSERT_TRUE(err);
    EXPECT_NE(err->message.find("set KEY VALUE"), std::string::npos);
    EXPECT_TRUE(load_script("/nonexistent/script.txt", s));
}

// Every argument is checked when the script is parsed, before any window (docs/gui.md): the
// colour field, the view, numbers, on/off, the screenshot's .png, the keys of set; and the
// values of set against the scene, in order. Each error names the line and the fix.
TEST(Script, ArgumentsAreCheckedBeforeTheWindowOpens) {
    std::vector<ScriptAction> s;
    const std::pair<const char*, const char*> bad[] = {
        {"now colour collision_force\n", "allowed: diameter"},  // the field is force (issue 19)
        {"now view front\n", "allowed: side, top, iso"},
        {"now speed fast\n", "or max"},
        {"now step -3\n", ">= 1"},
        {"now step 2.5\n", ">= 1"},
        {"now auto-open yes\n", "on, off"},
        {"now screenshot shot.jpg\n", ".png"},
        {"now set psd.sigma_ovr_mu 0.5\n", "did you mean psd.sigma_over_mu"},
        {"now scene lab.json\n", "ending in .toml"},
        {"now scene /nonexistent/lab.toml\n", "cannot open the file"},
    };
    for (const auto& [text, fix] : bad) {
        const auto err = parse_script(std::string("now refill\n") + text, "x.txt", s);
        ASSERT_TRUE(err) << text;
        EXPECT_NE(err->message.find("x.txt:2: "), std::string::npos) << err->message;
        EXPECT_NE(err->message.find(fix), std::string::npos) << err->message;
    }
    ASSERT_FALSE(parse_script("now colour force\nnow view iso\nnow speed 0.5\nnow step 20\nnow auto-open off\n"
                              "now set psd.sigma_over_mu 9\nnow set psd.sigma_over_mu 0.5\n",
                              "v.txt", s));
    // The set values against the scene: the first set is out of range (line 6).
    auto err = check_script_values(s, "v.txt", kCiSmall, {});
    ASSERT_TRUE(err);
    EXPECT_NE(err->message.find("v.txt:6: set psd.sigma_over_mu 9"), std::string::npos) << err->message;
    s.erase(s.begin() + 5);
    EXPECT_FALSE(check_script_values(s, "v.txt", kCiSmall, {}));
    // After a scene action the sets are checked against that scene, with no overrides: an outlet of
    // 0.1 m is refused in ci-small (cylinder 0.06 m) and accepted in watch (cylinder 0.24 m).
    const std::string watch = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/watch.toml";
    ASSERT_FALSE(parse_script("now set hopper.outlet_diameter 0.1\n", "w.txt", s));
    err = check_script_values(s, "w.txt", kCiSmall, {});
    ASSERT_TRUE(err);
    EXPECT_NE(err->message.find("w.txt:1: set hopper.outlet_diameter 0.1"), std::string::npos) << err->message;
    ASSERT_FALSE(parse_script("now scene " + watch + "\nnow set hopper.outlet_diameter 0.1\n", "w.txt", s));
    EXPECT_FALSE(check_script_values(s, "w.txt", kCiSmall, {}));
    // A scene file that opens but does not load is refused on its line.
    const fs::path bad_scene = fs::temp_directory_path() / "hopper_script_bad_scene.toml";
    std::ofstream(bad_scene) << "[simulation]\ndt = -1\n";
    ASSERT_FALSE(parse_script("now refill\nnow scene " + bad_scene.string() + "\n", "b.txt", s));
    err = check_script_values(s, "b.txt", kCiSmall, {});
    ASSERT_TRUE(err);
    EXPECT_NE(err->message.find("b.txt:2: scene "), std::string::npos) << err->message;
    fs::remove(bad_scene);
}

// `hopperdem gui` without a display: one line that points to `hopperdem render`; bad options
// are refused before any window opens.
TEST(GuiCli, NoDisplayAndBadOptions) {
    std::string out;
    EXPECT_EQ(hoptest::run_hopperdem("gui " + kCiSmall, &out, "env -u DISPLAY -u WAYLAND_DISPLAY"), 1);
    EXPECT_NE(out.find("needs a display"), std::string::npos) << out;
    EXPECT_NE(out.find("hopperdem render"), std::string::npos) << out;
    EXPECT_EQ(hoptest::run_hopperdem("gui " + kCiSmall + " --colour pink", &out, "env -u DISPLAY"), 2);
    EXPECT_NE(out.find("allowed: diameter"), std::string::npos) << out;
    EXPECT_EQ(hoptest::run_hopperdem("gui " + kCiSmall + " --set psd.sigma_over_mu=9", &out, "env -u DISPLAY"), 2);
    EXPECT_NE(out.find("psd.sigma_over_mu"), std::string::npos) << out;
    const auto bad = fs::temp_directory_path() / "hopperdem_bad_script.txt";
    std::ofstream(bad) << "now jump\n";
    EXPECT_EQ(hoptest::run_hopperdem("gui " + kCiSmall + " --script " + bad.string(), &out, "env -u DISPLAY"), 2);
    EXPECT_NE(out.find("unknown action 'jump'"), std::string::npos) << out;
    // A bad argument is refused the same way, before the display is looked for (issue 19: the
    // field is force, not collision_force), and so is a set value the scene refuses.
    std::ofstream(bad) << "now speed max\nsettled colour collision_force\n";
    EXPECT_EQ(hoptest::run_hopperdem("gui " + kCiSmall + " --script " + bad.string(), &out, "env -u DISPLAY"), 2);
    EXPECT_NE(out.find(bad.string() + ":2: colour collision_force: unknown field"), std::string::npos) << out;
    std::ofstream(bad) << "now set fill.bed_height -1\n";
    EXPECT_EQ(hoptest::run_hopperdem("gui " + kCiSmall + " --script " + bad.string(), &out, "env -u DISPLAY"), 2);
    EXPECT_NE(out.find(":1: set fill.bed_height -1"), std::string::npos) << out;
}

// The window under Xvfb, driven by a script on ci-small: it fills, opens, discharges, takes a
// screenshot and quits with 0. The screenshot shows particles in the scene area (many colours of
// the colour map, not the grey background or walls) and the discharge curve in the plot panel.
TEST(GuiXvfb, ScriptedRunShowsParticlesAndPlots) {
    hoptest::Xvfb display(96);
    if (!display.available()) GTEST_SKIP() << "no DISPLAY and no Xvfb";
    const auto dir = fs::temp_directory_path() / "hopperdem_gui_smoke";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const auto shot = dir / "shot.png", layout = dir / "layout.json", script = dir / "script.txt", movie = dir / "gui.mp4";
    const bool ffmpeg = std::system("command -v ffmpeg > /dev/null 2>&1") == 0;
    std::ofstream(script) << "now speed max\n"
                          << (ffmpeg ? "now record " + movie.string() + "\n" : "") << "settled open\nopened+0.15 screenshot "
                          << shot.string() << "\n"
                          << (ffmpeg ? "now stop-record\n" : "") << "now quit\n";
    std::string out;
    const int rc = hoptest::run_hopperdem("gui " + kCiSmall + " --script " + script.string() + " --layout-out " + layout.string() +
                                              " --size 1280x720 --threads 1 --no-bed-cache",
                                          &out);
    ASSERT_EQ(rc, 0) << out;
    int W = 0, H = 0;
    std::vector<std::uint8_t> rgb;
    ASSERT_TRUE(read_png(shot.string(), W, H, rgb)) << out;
    ASSERT_EQ(W, 1280);
    ASSERT_EQ(H, 720);
    std::ifstream lf(layout);
    std::stringstream ls;
    ls << lf.rdbuf();
    const std::string js = ls.str();
    auto rect = [&](const std::string& name) {
        const std::regex re("\"" + name + "\": \\[([-0-9.e]+), ([-0-9.e]+), ([-0-9.e]+), ([-0-9.e]+)\\]");
        std::smatch m;
        EXPECT_TRUE(std::regex_search(js, m, re)) << name << " in " << js;
        return std::array<int, 4>{int(std::stod(m[1])), int(std::stod(m[2])), int(std::stod(m[3])), int(std::stod(m[4]))};
    };
    const auto scene = rect("scene"), plot = rect("mass_plot");
    // Particles: pixels far from grey (saturated colours of viridis) in the scene area.
    std::size_t coloured = 0;
    std::set<int> hues;
    for (int y = scene[1]; y < scene[3]; ++y)
        for (int x = scene[0]; x < scene[2]; ++x) {
            const std::uint8_t* p = &rgb[(std::size_t(y) * W + x) * 3];
            const int mx = std::max({p[0], p[1], p[2]}), mn = std::min({p[0], p[1], p[2]});
            if (mx - mn > 40) {
                ++coloured;
                hues.insert((p[0] / 32) * 64 + (p[1] / 32) * 8 + p[2] / 32);
            }
        }
    EXPECT_GT(coloured, 20000u) << "too few particle pixels in the scene area";
    EXPECT_GE(hues.size(), 6u) << "the particles should show several colours of the map";
    // The plot panel: the current discharge curve (the palette's first colour, 255 196 61).
    std::size_t curve = 0;
    for (int y = plot[1]; y < plot[3]; ++y)
        for (int x = plot[0]; x < plot[2]; ++x) {
            const std::uint8_t* p = &rgb[(std::size_t(y) * W + x) * 3];
            if (std::abs(p[0] - 255) < 30 && std::abs(p[1] - 196) < 30 && std::abs(p[2] - 61) < 40) ++curve;
        }
    EXPECT_GT(curve, 150u) << "no discharge curve in the plot panel";
    EXPECT_NE(out.find("frames drawn"), std::string::npos);
    // The session's timeline (docs/gui.md; its figures printed, not asserted as timings).
    EXPECT_NE(out.find("hopperdem gui: launch to the first frame "), std::string::npos) << out;
    EXPECT_NE(out.find("hopperdem gui: fill 1 ("), std::string::npos) << out;
    EXPECT_NE(out.find("after its start (filled)"), std::string::npos) << out;
    if (ffmpeg) {  // the movie of every frame drawn while recording, with the writer of `hopperdem render`
        const std::string probe = hoptest::capture("ffprobe -v error -select_streams v:0 -count_frames -show_entries "
                                                   "stream=nb_read_frames,width,height -of csv=p=0 " + movie.string());
        EXPECT_EQ(probe.rfind("1280,720,", 0), 0u) << probe;
        EXPECT_GT(std::atoi(probe.c_str() + 9), 2) << probe;
    }
}

// Issue 20's scripted session on the default scene (docs/gui.md): launch, settle, open, discharge
// to empty, sigma/mu 0.5, refill, open, discharge to empty, back to 0.3 (its bed cached by then),
// refill, quit. Its timeline is printed for the record (wall times depend on the machine and on
// what else runs: never asserted); what is asserted is that every step of the session happened:
// two discharges to empty, the refill at a width seen before loaded from the bed cache.
TEST(GuiXvfb, WholeTwoWidthSessionOfTheDefaultScene) {
    hoptest::Xvfb display(97);
    if (!display.available()) GTEST_SKIP() << "no DISPLAY and no Xvfb";
    const auto dir = fs::temp_directory_path() / "hopperdem_gui_session";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const auto script = dir / "session.txt";
    std::ofstream(script) << "now speed max\nsettled open\ndone set psd.sigma_over_mu 0.5\nnow refill\nsettled open\n"
                             "done set psd.sigma_over_mu 0.3\nnow refill\nsettled quit\n";
    const std::string watch = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/watch.toml";
    std::string out;
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = hoptest::run_hopperdem("gui " + watch + " --script " + script.string() + " --size 1600x900", &out,
                                          "HOPPERDEM_BED_CACHE=" + (dir / "cache").string());
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_EQ(rc, 0) << out;
    std::istringstream lines(out);
    std::vector<std::string> fills;
    for (std::string l; std::getline(lines, l);) {
        if (l.rfind("hopperdem gui: fill ", 0) == 0) fills.push_back(l);
        if (l.rfind("hopperdem gui: launch ", 0) == 0) std::printf("[ session  ] %s\n", l.c_str());
    }
    std::printf("[ session  ] %.1f s wall in all\n", wall);
    for (const auto& l : fills) std::printf("[ session  ] %s\n", l.c_str());
    ASSERT_EQ(fills.size(), 3u) << out;
    EXPECT_NE(fills[0].find("(sigma/mu = 0.30): settled"), std::string::npos) << fills[0];
    EXPECT_NE(fills[0].find("(filled)"), std::string::npos) << fills[0];
    EXPECT_NE(fills[0].find("; discharge "), std::string::npos) << "the first discharge ran to empty: " << fills[0];
    EXPECT_NE(fills[1].find("(sigma/mu = 0.50): settled"), std::string::npos) << fills[1];
    EXPECT_NE(fills[1].find("; discharge "), std::string::npos) << "the second discharge ran to empty: " << fills[1];
    EXPECT_NE(fills[2].find("(from the bed cache)"), std::string::npos) << "a refill at a width seen before: " << fills[2];
}

// The session's timeline (printed at exit, docs/gui.md): each fill's settle (filled or from the
// bed cache), its discharge from the opening to the end, the frames drawn meanwhile and the
// engine's speed over it, from the frames the engine publishes.
TEST(Timeline, SettleDischargeFramesAndEngineSpeedOfEachFill) {
    using hopperapp::EngineFrame;
    hopperapp::SessionTimeline tl;
    EngineFrame f;
    f.info.hopper = true;
    f.info.run_id = 1;
    f.info.label = "sigma/mu 0.3";
    tl.observe(f, 1.0, true);
    f.info.settled = true;
    f.info.particles = 9000;
    tl.observe(f, 13.0, true);
    f.info.outlet_open = true;
    f.info.total_step_seconds = 10;
    f.info.total_particle_steps = 1e8;
    f.snap.time = 0.5;
    tl.observe(f, 14.0, true);
    for (int k = 0; k < 30; ++k) tl.observe(f, 14.0 + k, k % 2 == 0);  // 15 frames drawn in 30 s
    f.info.state = "done";
    f.info.total_step_seconds = 40;
    f.info.total_particle_steps = 7e8;
    f.snap.time = 2.5;
    tl.observe(f, 74.0, true);
    f.info = {};
    f.info.hopper = true;
    f.info.run_id = 2;
    f.info.label = "sigma/mu 0.5";
    f.info.settled = true;
    f.info.from_cache = true;
    tl.observe(f, 80.0, true);
    ASSERT_EQ(tl.fills().size(), 2u);
    const auto& a = tl.fills()[0];
    EXPECT_DOUBLE_EQ(a.settled - a.start, 12.0);
    EXPECT_DOUBLE_EQ(a.done - a.opened, 60.0);
    EXPECT_EQ(a.frames_discharge, 1u + 15u + 1u);
    EXPECT_FALSE(a.from_cache);
    EXPECT_TRUE(tl.fills()[1].from_cache);
    const auto lines = tl.report();
    ASSERT_EQ(lines.size(), 2u);
    EXPECT_NE(lines[0].find("settled 12.0 s after its start (filled), 9000 particles; discharge 60.0 s wall for 2.000 s simulated"),
              std::string::npos) << lines[0];
    EXPECT_NE(lines[0].find("engine 50.0 ns per particle-step"), std::string::npos) << lines[0];  // 30 s / 6e8
    EXPECT_NE(lines[1].find("(from the bed cache)"), std::string::npos) << lines[1];
}
