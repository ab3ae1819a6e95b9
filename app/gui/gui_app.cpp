// `hopperdem gui`: the window, the engine thread, the frame loop, input and the camera; the
// panels are in controls_panel.cpp, plots_panel.cpp and status_panel.cpp (gui/gui_app_impl.h).
#include "gui/gui_app.h"

#include "gui/gui_app_impl.h"
#include "gui/plot.h"
#include "render/gl.h"
#include "render/overlay.h"
#include "render/render_command.h"

#include "hopper/io/beds.h"
#include "hopper/io/files.h"

#include <CLI/CLI.hpp>
#include <backends/imgui_impl_glfw.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

namespace hopperapp {

namespace fs = std::filesystem;

namespace {

int bad(const std::string& msg) {
    std::cerr << "error: " << msg << "\n";
    return 2;
}

bool parse_size(const std::string& s, int& w, int& h) {
    return std::sscanf(s.c_str(), "%dx%d", &w, &h) == 2 && w >= 320 && h >= 240 && w <= 8192 && h <= 8192;
}

}  // namespace

std::string fmt(const char* f, double v) {
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return b;
}

GuiApp::GuiApp(const GuiOptions& opt, hopper::Scene scene, std::vector<ScriptAction> script, View view, ColourField field)
    : opt_(opt), ui_scene_(std::move(scene)), ui_sets_(opt.sets), script_(std::move(script), opt.script), view_(view), field_(field) {}

void GuiApp::message(const std::string& m, bool error) {
    message_ = m;
    message_error_ = error;
    if (error) std::cerr << "gui: " << m << "\n";
}

bool GuiApp::commit(const std::string& key, const std::string& value) {
    std::vector<std::string> sets = ui_sets_;
    sets.push_back(key + "=" + value);
    auto loaded = hopper::load_scene(opt_.scene, sets);
    if (auto* e = std::get_if<hopper::SceneError>(&loaded)) {
        message(e->message, true);
        return false;
    }
    ui_scene_ = std::get<hopper::Scene>(loaded);
    ui_sets_ = std::move(sets);
    post(Command::set(key, value));
    return true;
}

std::string GuiApp::scene(const std::string& path) {
    // Checked here first, as a scene file given on the command line; the widgets follow once the
    // engine has loaded it (take_engine_news), and stay if it refuses it.
    auto loaded = hopper::load_scene(path, {});
    if (auto* e = std::get_if<hopper::SceneError>(&loaded)) return "scene " + path + ": " + e->message;
    post(Command::scene(path));
    return "";
}

void GuiApp::list_scenes() {
    // Every scene file in the directory of the scene the GUI started with (assets/scenes/:
    // the watch, lab and paper scenes and the test scenes), by name.
    namespace fs = std::filesystem;
    scenes_.clear();
    std::error_code ec;
    const fs::path dir = fs::path(opt_.scene).has_parent_path() ? fs::path(opt_.scene).parent_path() : fs::path(".");
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
        if (entry.path().extension() != ".toml") continue;
        auto loaded = hopper::load_scene(entry.path().string(), {});
        if (!std::holds_alternative<hopper::Scene>(loaded)) continue;  // not a scene (or a broken one): not offered
        const auto& sc = std::get<hopper::Scene>(loaded);
        SceneChoice c;
        c.path = entry.path().string();
        c.stem = entry.path().stem().string();
        c.description = sc.description.empty() ? sc.name : sc.description;
        if (sc.has_hopper) {
            char b[160];
            std::snprintf(b, sizeof b, "\nhopper %.3g m, outlet %.3g m, bed %.3g m, sigma/mu %.2f", sc.hopper.cylinder_diameter,
                          sc.hopper.outlet_diameter, sc.fill.bed_height, sc.psd.sigma_over_mu);
            c.description += b;
        }
        scenes_.push_back(std::move(c));
    }
    std::sort(scenes_.begin(), scenes_.end(), [](const SceneChoice& a, const SceneChoice& b) { return a.stem < b.stem; });
}

void GuiApp::toggle_outlet(const EngineInfo& info) {
    Command c;
    c.kind = info.outlet_open ? Command::Kind::close_outlet : Command::Kind::open_outlet;
    post(c);
}

double GuiApp::movie_fps() const { return opt_.fps_cap > 0 ? std::min(opt_.fps_cap, 60.0) : 30.0; }

// --- the script's actions ---------------------------------------------------------------

bool GuiApp::engine_caught_up() const { return frame_now_ && frame_now_->info.applied_seq >= last_posted_; }

std::string GuiApp::set(const std::string& key, const std::string& value) { return commit(key, value) ? "" : message_; }

void GuiApp::speed(double factor) {
    speed_ = factor;
    post(Command::speed(speed_));
}

std::string GuiApp::colour(const std::string& name) {
    const auto f = parse_field(name);
    if (!f) return "unknown field; allowed: " + field_names();
    field_ = *f;
    post(Command::colour(*f));
    return "";
}

std::string GuiApp::view(const std::string& name) {
    const auto v = parse_view(name);
    if (!v) return "allowed: " + view_names();
    view_ = *v;
    view_changed_ = true;
    return "";
}

void GuiApp::auto_open(bool on) {
    auto_open_ = on;
    post(Command::auto_open(auto_open_));
}

void GuiApp::record(const std::string& path) {
    const auto sz = ctx_->size();
    recorder_.start_movie(path, sz.width, sz.height, movie_fps());
}

// --- layout, camera and input -----------------------------------------------------------

void GuiApp::write_layout(int W, int H) {
    if (opt_.layout_out.empty()) return;
    std::ofstream f(opt_.layout_out);
    auto rect = [](const ImVec4& r) {
        std::ostringstream o;
        o << "[" << r.x << ", " << r.y << ", " << r.z << ", " << r.w << "]";
        return o.str();
    };
    f << "{\n  \"width\": " << W << ",\n  \"height\": " << H << ",\n  \"controls\": " << rect(controls_rect_)
      << ",\n  \"plots\": " << rect(plots_rect_) << ",\n  \"mass_plot\": " << rect(mass_plot_rect_)
      << ",\n  \"status\": " << rect(status_rect_) << ",\n  \"scene\": "
      << rect(ImVec4(controls_rect_.z, 0, plots_rect_.x, status_rect_.y)) << ",\n  \"frames_drawn\": " << frames_drawn_
      << ",\n  \"frames_skipped\": " << frames_skipped_ << ",\n  \"fps_mean\": " << fps_mean_
      << ",\n  \"engine_ns_per_particle_step\": " << engine_ns_ << ",\n  \"finished_runs\": " << finished_.size()
      << ",\n  \"renderer\": \"" << renderer_name_ << "\"\n}\n";
}

void GuiApp::scene_area(int W, int H, int& x, int& y, int& w, int& h) const {
    // Between the panels (as laid out in the last frame; estimates before the first).
    const float left = controls_rect_.z > 0 ? controls_rect_.z : 360 * s_;
    const float right = plots_rect_.x > 0 ? plots_rect_.x : float(W) - 470 * s_;
    const float bottom = status_rect_.y > 0 ? status_rect_.y : float(H) - 30 * s_;
    x = int(left);
    w = std::max(16, int(right) - x);
    h = std::max(16, int(bottom));
    y = H - h;  // GL: lower-left origin
}

void GuiApp::frame_camera(const Snapshot& snap, int W, int H) {
    int x, y, w, h;
    scene_area(W, H, x, y, w, h);
    const float aspect = float(w) / float(h);
    // Leave room on the right for the colour bar.
    const float x1 = std::max(0.5f, 1.0f - 130 * s_ / float(w));
    frame_->set_view(view_);
    frame_->set_camera(Camera::named(view_, FrameRenderer::frame_box(snap), aspect, 0.0f, x1));
}

void GuiApp::handle_mouse(const EngineFrame& fr, int W, int H) {
    ImGuiIO& io = ImGui::GetIO();
    if (io.WantCaptureMouse || !frame_->camera()) return;
    Camera cam = *frame_->camera();
    bool moved = false;
    if (ImGui::IsMouseDragging(ImGuiMouseButton_Left)) {
        cam.orbit(-0.006f * io.MouseDelta.x, 0.006f * io.MouseDelta.y);
        moved = true;
    }
    if (ImGui::IsMouseDragging(ImGuiMouseButton_Right) || ImGui::IsMouseDragging(ImGuiMouseButton_Middle)) {
        int vx, vy, vw, vh;
        scene_area(W, H, vx, vy, vw, vh);
        cam.pan(-io.MouseDelta.x / float(vh), io.MouseDelta.y / float(vh));
        moved = true;
    }
    if (io.MouseWheel != 0) {
        cam.zoom(std::pow(0.9f, io.MouseWheel));
        moved = true;
    }
    if (ImGui::IsMouseDoubleClicked(ImGuiMouseButton_Left)) {
        frame_camera(fr.snap, W, H);
        return;
    }
    if (moved) frame_->set_camera(cam);
}

void GuiApp::handle_keys(const EngineFrame& fr) {
    ImGuiIO& io = ImGui::GetIO();
    if (io.WantTextInput) return;
    const EngineInfo& in = fr.info;
    if (ImGui::IsKeyPressed(GLFW_KEY_SPACE, false)) post(in.state == "paused" ? Command::Kind::resume : Command::Kind::pause);
    if (ImGui::IsKeyPressed(GLFW_KEY_R, false)) post(Command::Kind::refill);
    if (ImGui::IsKeyPressed(GLFW_KEY_O, false)) toggle_outlet(in);
    if (ImGui::IsKeyPressed(GLFW_KEY_S, false)) recorder_.screenshot("");
    if (ImGui::IsKeyPressed(GLFW_KEY_H, false) || ImGui::IsKeyPressed(GLFW_KEY_F1, false)) show_help_ = !show_help_;
    if (ImGui::IsKeyPressed(GLFW_KEY_N, false)) post(Command::Kind::step);
    for (int k = 0; k < 3; ++k)
        if (ImGui::IsKeyPressed(GLFW_KEY_1 + k, false)) {
            view_ = View(k);
            view_changed_ = true;
        }
    if (ImGui::IsKeyPressed(GLFW_KEY_ESCAPE, false)) quit_ = true;
}


// --- one frame ----------------------------------------------------------------------------

void GuiApp::draw_frame(const EngineFrame& fr, int W, int H, bool ui_now) {
    const double t0 = glfwGetTime();
    ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    handle_keys(fr);
    handle_mouse(fr, W, H);
    status_bar(fr, W, H);
    controls_panel(fr);
    plots_panel(fr);
    caption_and_colour_bar(fr);
    // Framed on the first snapshot, anew for a new view and for the first snapshot of another
    // scene (the scene menu).
    if (view_changed_ || fr.info.scene != framed_scene_) {
        frame_camera(fr.snap, W, H);
        framed_scene_ = fr.info.scene;
        view_changed_ = false;
    }
    ImGui::Render();
    const double t1 = glfwGetTime();
    // The scene between the panels (what they cover is only cleared), then the interface.
    int x, y, w, h;
    scene_area(W, H, x, y, w, h);
    frame_->set_viewport(x, y, w, h);
    gl::Disable(GL_SCISSOR_TEST);
    gl::ClearColor(0.118f, 0.129f, 0.165f, 1.0f);
    gl::Clear(GL_COLOR_BUFFER_BIT);
    frame_->render(fr.snap);
    if (profile_) gl::Finish();
    const double t2 = glfwGetTime();
    if (ui_now || !ui_layer_->valid()) {
        ui_layer_->update(ImGui::GetDrawData(), *imgui_gl_, W, H);
        ++ui_renders_;
    }
    ui_layer_->composite(W, H, {controls_rect_, plots_rect_, status_rect_}, ImVec4(float(x), 0.0f, float(x + w), float(h)));
    if (profile_) gl::Finish();
    const double t3 = glfwGetTime();
    prof_[0] += t1 - t0;
    prof_[1] += t2 - t1;
    prof_[2] += t3 - t2;
}

/// The help window or the caption over the scene, and the colour bar.
void GuiApp::caption_and_colour_bar(const EngineFrame& fr) {
    if (show_help_) help_panel();
    else {
        ImGui::SetNextWindowPos(ImVec2(controls_rect_.z + 8 * s_, 8 * s_), ImGuiCond_Always);
        ImGui::Begin("##hint", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoInputs |
                                            ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoFocusOnAppearing);
        ImGui::Text("hopperdem - %s  (%s)", fr.snap.scene.c_str(), fr.info.label.c_str());
        ImGui::TextDisabled("%s; H: help", view_caption(view_, frame_->cut_active()).c_str());
        ImGui::End();
    }
    const ColourRange& cr = frame_->last_range();
    const ImGuiWindowFlags flags = ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings |
                                   ImGuiWindowFlags_NoInputs | ImGuiWindowFlags_NoFocusOnAppearing | ImGuiWindowFlags_NoNav;
    colour_bar_window(fr.snap.field, cr, s_, int(plots_rect_.x), int(status_rect_.y),
                      cr.automatic ? (field_info(fr.snap.field).is_signed ? "auto: +-p99 of |value|" : "auto: p1 to p99") : "fixed", flags);
}

// --- the window and the engine --------------------------------------------------------------

namespace {
std::chrono::steady_clock::time_point g_launch = std::chrono::steady_clock::now();  ///< run_gui's start
}  // namespace

bool GuiApp::open_window(int W, int H) {
    // On a small machine a software renderer (llvmpipe) rasterises on one thread of its own
    // rather than one per core: its threads otherwise take both cores at once every frame, and a
    // parallel engine step waits for whichever of its workers was put aside (measured on the
    // scripted session, 2 cores: the engine at 53.9 ns per particle-step beside llvmpipe's two
    // threads, 43.6 beside one, at the same 15 frames a second; docs/gui.md). A GPU driver ignores
    // the variable; a value the user set is kept.
    if (std::max(1u, std::thread::hardware_concurrency()) <= 4) setenv("LP_NUM_THREADS", "1", 0);
    try {
        ctx_ = GlfwContext::create_current(W, H, "hopperdem - " + ui_scene_.name, true);
    } catch (const std::exception& e) {
        std::cerr << "error: hopperdem gui: " << e.what()
                  << ". Without a display, write frames and movies with `hopperdem render SCENE --out DIR` (OSMesa).\n";
        return false;
    }
    launch_wall_ = glfwGetTime() - std::chrono::duration<double>(std::chrono::steady_clock::now() - g_launch).count();
    glfwSwapInterval(0);  // the frame cap paces the loop, not the display
    if (const auto* r = reinterpret_cast<const char*>(gl::GetString(GL_RENDERER))) renderer_name_ = r;
    software_renderer_ = renderer_name_.find("llvmpipe") != std::string::npos || renderer_name_.find("softpipe") != std::string::npos;
    return true;
}

bool GuiApp::start_engine() {
    // The engine takes the scene's threads (all cores by default) even beside llvmpipe: with
    // llvmpipe on one thread (open_window) and the engine at nice 10, two engine threads beat one
    // (43.6 against 65.5 ns per particle-step on the 2-core scripted session, docs/gui.md).
    const int threads = opt_.threads;
    EngineOptions eo;
    eo.scene = opt_.scene;
    eo.sets = opt_.sets;
    eo.threads = threads;
    eo.speed = opt_.speed;
    eo.start_paused = opt_.paused;
    eo.auto_open = opt_.auto_open;
    eo.field = field_;
    const bool software = renderer_name_.find("llvmpipe") != std::string::npos || renderer_name_.find("softpipe") != std::string::npos;
    eo.nice = software ? 10 : 0;
    if (opt_.bed_cache) {
        // The bed cache of hopperdem run --bed-cache and bench (docs/output-format.md): the key
        // is the scene file's text, the overrides and the thread count.
        auto cache = std::make_shared<hopper::io::BedCache>();
        auto key = [](const std::string& scene, const std::vector<std::string>& sets, int threads) {
            const std::string text = hopper::io::read_text_file(scene);
            return hopper::io::bed_key(text, hopper::canonical_sets(text, sets), threads);
        };
        auto stem = [](const std::string& scene) { return std::filesystem::path(scene).stem().string(); };
        eo.find_bed = [cache, key, stem](const std::string& scene, const std::vector<std::string>& sets, int threads, hopper::Archive& bed) {
            std::string why;
            return cache->find(stem(scene), key(scene, sets, threads), bed, why);
        };
        eo.store_bed = [cache, key, stem](const std::string& scene, const std::string& name, const std::vector<std::string>& sets,
                                          int threads, hopper::Archive&& bed) {
            std::string err;
            if (!cache->store(stem(scene), key(scene, sets, threads), name, std::move(bed), err))
                std::fprintf(stderr, "gui: the settled bed could not be cached (%s)\n", err.c_str());
        };
    }
    auto made = EngineThread::create(eo);
    if (auto* e = std::get_if<std::string>(&made)) {
        std::cerr << "error: " << *e << "\n";
        return false;
    }
    engine_ = std::move(std::get<std::unique_ptr<EngineThread>>(made));
    speed_ = opt_.speed;
    auto_open_ = opt_.auto_open;
    return true;
}

bool GuiApp::make_renderer() {
    FrameSettings fs_;
    fs_.view = view_;
    fs_.overlay = false;
    fs_.samples = opt_.samples;
    fs_.cut = cut_;
    // A software renderer shades every hidden fragment of a sphere that writes its own depth;
    // the GUI then draws spheres with their quads' depth, front to back (docs/gui.md).
    exact_depth_ = opt_.exact_depth || renderer_name_.find("llvmpipe") == std::string::npos;
    fs_.exact_depth = exact_depth_;
    try {
        frame_ = std::make_unique<FrameRenderer>(*ctx_, fs_);
    } catch (const std::exception& e) {
        std::cerr << "error: hopperdem gui: " << e.what() << "\n";
        return false;
    }
    return true;
}

void GuiApp::init_imgui(int H) {
    IMGUI_CHECKVERSION();
    imgui_ = ImGui::CreateContext();
    ImGui::SetCurrentContext(imgui_);
    ImGuiIO& io = ImGui::GetIO();
    io.IniFilename = nullptr;
    s_ = std::clamp(float(H) / 900.0f, 0.75f, 2.0f);
    const std::string font = find_ui_font();
    ImFontConfig cfg;
    cfg.OversampleH = 2;
    if (font.empty() || !io.Fonts->AddFontFromFileTTF(font.c_str(), std::round(15.0f * s_), &cfg)) io.Fonts->AddFontDefault();
    ImGui::StyleColorsDark();
    ImGuiStyle& st = ImGui::GetStyle();
    st.WindowRounding = 0;
    st.FrameRounding = 3;
    st.ScaleAllSizes(s_);
    st.Colors[ImGuiCol_WindowBg].w = 1.0f;  // opaque panels: the scene is drawn between them
    ImGui_ImplGlfw_InitForOpenGL(ctx_->window(), true);
    imgui_gl_ = std::make_unique<ImGuiGl3Renderer>();
    ui_layer_ = std::make_unique<UiLayer>();
}

int GuiApp::run() {
    int W0 = 0, H0 = 0;
    parse_size(opt_.size, W0, H0);
    if (!open_window(W0, H0)) return 1;
    if (!start_engine()) return 2;
    list_scenes();
    if (!make_renderer()) return 1;
    init_imgui(H0);
    // Wake the event loop when a snapshot arrives (glfwPostEmptyEvent is thread-safe).
    engine_->set_on_publish([] { glfwPostEmptyEvent(); });
    engine_->start();
    script_.start(glfwGetTime());
    fps_t0_ = glfwGetTime();
    start_wall_ = glfwGetTime();
    loop();
    report_and_close();
    return 0;
}

// --- the frame loop -------------------------------------------------------------------------

/// Mouse moves or presses, typed characters, held keys or a resized window since the last turn.
bool GuiApp::input_since_last_frame(int W, int H) {
    double cx = 0, cy = 0;
    glfwGetCursorPos(ctx_->window(), &cx, &cy);
    bool input = cx != last_cursor_x_ || cy != last_cursor_y_;
    last_cursor_x_ = cx;
    last_cursor_y_ = cy;
    for (int b = 0; b < 3; ++b) input = input || glfwGetMouseButton(ctx_->window(), b) == GLFW_PRESS;
    if (W != last_w_ || H != last_h_) {
        input = true;
        view_changed_ = true;
        last_w_ = W;
        last_h_ = H;
    }
    if (ImGui::GetIO().InputQueueCharacters.Size > 0) input = true;
    for (int k = 0; k < 512 && !input; ++k) input = ImGui::GetIO().KeysDown[k];
    return input;
}

/// Finished discharges, reverted widgets and engine messages.
void GuiApp::take_engine_news(const EngineFrame& fr) {
    if (fr.info.finished_runs != finished_.size()) finished_ = engine_->finished();
    if (fr.info.reverted_seq != seen_reverted_) {
        seen_reverted_ = fr.info.reverted_seq;
        for (const auto& kv : fr.info.reverted) {
            ui_sets_.push_back(kv);
            auto loaded = hopper::load_scene(opt_.scene, ui_sets_);
            if (auto* sc = std::get_if<hopper::Scene>(&loaded)) ui_scene_ = *sc;
            else ui_sets_.pop_back();
        }
    }
    if (!fr.info.scene.empty() && fr.info.scene != opt_.scene) {
        // The engine has loaded another scene (the scene menu): the widgets show it, with no
        // overrides.
        auto loaded = hopper::load_scene(fr.info.scene, {});
        if (auto* sc = std::get_if<hopper::Scene>(&loaded)) ui_scene_ = std::move(*sc);
        opt_.scene = fr.info.scene;
        ui_sets_.clear();
    }
    if (fr.info.message_seq != seen_message_) {
        seen_message_ = fr.info.message_seq;
        message(fr.info.message, fr.info.message_error);
    }
}

/// Draws, captures and swaps one frame, and keeps the frame rate.
void GuiApp::present(const EngineFrame& fr, int W, int H, bool ui_now) {
    draw_frame(fr, W, H, ui_now);
    recorder_.capture(*ctx_, W, H);
    const double ts = glfwGetTime();
    glfwSwapBuffers(ctx_->window());
    prof_[3] += glfwGetTime() - ts;
    if (frames_drawn_ == 0) first_frame_wall_ = glfwGetTime();
    ++frames_drawn_;
    ++fps_frames_;
    const double t = glfwGetTime();
    if (t - fps_t0_ >= 0.5) {
        fps_ = double(fps_frames_) / (t - fps_t0_);
        fps_t0_ = t;
        fps_frames_ = 0;
    }
}

void GuiApp::loop() {
    const double frame_interval = opt_.fps_cap > 0 ? 1.0 / opt_.fps_cap : 0.0;
    double next_frame = 0;
    while (!quit_ && !glfwWindowShouldClose(ctx_->window())) {
        const double now = glfwGetTime();
        if (now < next_frame) glfwWaitEventsTimeout(next_frame - now);
        else glfwPollEvents();
        if (glfwGetTime() < next_frame) continue;  // woken early: keep the cap
        const auto sz = ctx_->size();
        if (input_since_last_frame(sz.width, sz.height)) ui_frames_ = 3;
        const bool fresh = engine_->frames().acquire();
        const EngineFrame& fr = engine_->frames().front();
        take_engine_news(fr);
        if (fresh) psd_.update(fr.snap.radius);
        frame_now_ = &fr;
        ScriptClock c;
        c.sim_time = fr.snap.time;
        c.since_open = fr.info.outlet_open || fr.snap.phase == "done" ? fr.snap.time_since_open : -1.0;
        c.settled = fr.info.settled;
        c.done = fr.info.state == "done";
        script_.run_due(glfwGetTime(), c, *this);
        const bool need = fresh || ui_frames_ > 0 || view_changed_ || recorder_.shots_pending() || quit_ || profile_;
        if (!need) {
            timeline_.observe(fr, glfwGetTime(), false);
            ++frames_skipped_;
            glfwWaitEventsTimeout(0.25);  // a snapshot, an input event or a quarter second
            continue;
        }
        const double tu = glfwGetTime();
        const bool ui_now = ui_frames_ > 0 || tu - last_ui_ >= ui_interval_ || recorder_.shots_pending() || recorder_.recording() || view_changed_;
        if (ui_now) last_ui_ = tu;
        if (ui_frames_ > 0) --ui_frames_;
        present(fr, sz.width, sz.height, ui_now);
        timeline_.observe(fr, glfwGetTime(), true);
        // A software renderer draws on the engine's cores: while the engine falls short of its
        // target (or runs flat out) the frames are held to 15 per second, so that the cores go
        // to the engine (the status line says "engine-bound"; docs/gui.md).
        const EngineInfo& in = fr.info;
        const bool behind = in.running && (in.speed <= 0 || in.realtime_factor < 0.95 * in.speed);
        const double interval = software_renderer_ && behind && !recorder_.recording() ? std::max(frame_interval, 1.0 / 15) : frame_interval;
        next_frame = std::max(next_frame + interval, glfwGetTime() - interval);
    }
}

void GuiApp::report_and_close() {
    engine_->stop();
    recorder_.stop_movie();
    engine_->frames().acquire();
    const EngineInfo& last = engine_->frames().front().info;
    const double wall = glfwGetTime() - start_wall_;
    fps_mean_ = wall > 0 ? double(frames_drawn_) / wall : 0.0;
    engine_ns_ = last.total_particle_steps > 0 ? 1e9 * last.total_step_seconds / last.total_particle_steps : 0.0;
    const auto sz = ctx_->size();
    write_layout(sz.width, sz.height);
    std::fprintf(stderr,
                 "hopperdem gui: %.1f s wall, %zu frames drawn (%.1f fps), %zu loop turns with nothing new (not redrawn); engine %.1f ns "
                 "per particle-step on %d threads, simulated %.4f s; renderer %s\n",
                 wall, frames_drawn_, fps_mean_, frames_skipped_, engine_ns_, last.threads, engine_->frames().front().snap.time,
                 renderer_name_.c_str());
    if (frames_drawn_ > 0)
        std::fprintf(stderr, "hopperdem gui: per frame: interface %.1f ms, scene %.1f ms, interface layer %.1f ms (redrawn in %zu of %zu frames), swap %.1f ms%s\n",
                     1e3 * prof_[0] / double(frames_drawn_), 1e3 * prof_[1] / double(frames_drawn_), 1e3 * prof_[2] / double(frames_drawn_),
                     ui_renders_, frames_drawn_, 1e3 * prof_[3] / double(frames_drawn_), profile_ ? " (HOPPER_GUI_PROFILE: glFinish after each)" : "");
    if (first_frame_wall_ >= 0) {
        const auto& fills = timeline_.fills();
        if (!fills.empty() && fills.front().settled >= 0)
            std::fprintf(stderr, "hopperdem gui: launch to the first frame %.1f s, to the first settled bed %.1f s\n",
                         first_frame_wall_ - launch_wall_, fills.front().settled - launch_wall_);
        else
            std::fprintf(stderr, "hopperdem gui: launch to the first frame %.1f s (no settled bed)\n", first_frame_wall_ - launch_wall_);
    }
    for (const std::string& line : timeline_.report()) std::fprintf(stderr, "%s\n", line.c_str());
    frame_now_ = nullptr;
    ui_layer_.reset();
    imgui_gl_.reset();
    ImGui_ImplGlfw_Shutdown();
    ImGui::DestroyContext(imgui_);
    frame_.reset();
}



int run_gui(const GuiOptions& in) {
    g_launch = std::chrono::steady_clock::now();
    GuiOptions opt = in;
    if (opt.scene.empty()) {
        opt.scene = "assets/scenes/watch.toml";  // the default for watching (docs/gui.md)
#ifdef HOPPER_SOURCE_DIR
        if (!fs::exists(opt.scene)) opt.scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/watch.toml";
#endif
    }
    int w = 0, h = 0;
    if (!parse_size(opt.size, w, h)) return bad("--size " + opt.size + ": expected WxH with 320 <= W <= 8192, 240 <= H <= 8192, e.g. --size 1600x900");
    if (!(opt.fps_cap >= 0) || opt.fps_cap > 1000) return bad("--fps-cap " + std::to_string(opt.fps_cap) + ": must be in [0, 1000] (0: no cap)");
    if (!(opt.speed >= 0) || !std::isfinite(opt.speed)) return bad("--speed " + std::to_string(opt.speed) + ": must be >= 0 (0: as fast as possible)");
    if (opt.samples < 1 || opt.samples > 16) return bad("--samples " + std::to_string(opt.samples) + ": must be 1 to 16");
    const auto field = parse_field(opt.colour);
    if (!field) return bad("--colour " + opt.colour + ": unknown field; allowed: " + field_names());
    std::vector<ScriptAction> script;
    if (!opt.script.empty())
        if (auto e = load_script(opt.script, script)) return bad(e->message);
    LoadedScene ls;
    if (const std::string err = load_scene_and_view(opt.scene, opt.sets, opt.view, ls); !err.empty()) return bad(err);
    if (auto e = check_script_values(script, opt.script, opt.scene, opt.sets)) return bad(e->message);
    if (!std::getenv("DISPLAY") && !std::getenv("WAYLAND_DISPLAY")) {
        std::cerr << "error: hopperdem gui needs a display and DISPLAY is not set. Without one, write frames and movies with "
                     "`hopperdem render "
                  << opt.scene << " --out DIR` (OSMesa), or run the GUI under Xvfb (xvfb-run hopperdem gui).\n";
        return 1;
    }
    GuiApp app(opt, std::move(ls.scene), std::move(script), ls.view, *field);
    return app.run();
}


std::function<int()> add_gui_command(CLI::App& app) {
    auto opt = std::make_shared<GuiOptions>();
    auto* cmd = app.add_subcommand("gui", "Open the interactive window: change parameters, refill, open the outlet, watch and compare discharges");
    cmd->add_option("scene", opt->scene, "Scene file (TOML); default assets/scenes/watch.toml (the seed's hopper, about 10,000 particles)");
    cmd->add_option("--set", opt->sets, "Override a scene key: --set key=value (repeatable); checked like the file")->take_all();
    cmd->add_option("--threads", opt->threads, "Engine threads (default: the scene's; one fewer when llvmpipe draws on a small machine)");
    cmd->add_option("--script", opt->script, "Timed actions (set, refill, open, screenshot, quit ...): see docs/gui.md");
    cmd->add_option("--size", opt->size, "Window size WxH (default 1600x900)");
    cmd->add_option("--fps-cap", opt->fps_cap, "Frames per second at most (default 60; 0: no cap); nothing is redrawn when nothing changed");
    cmd->add_option("--speed", opt->speed, "Real-time factor the engine paces itself to (default 1; 0: as fast as possible)");
    cmd->add_option("--colour,--color", opt->colour, "Colour field: " + field_names() + " (default velocity)");
    cmd->add_option("--view", opt->view, "Camera: side, top, iso (default: the scene's render.view)");
    cmd->add_option("--samples", opt->samples, "Multisampling of the scene, 1 to 16 (default 1: llvmpipe pays for each sample)");
    cmd->add_flag("--auto-open", opt->auto_open, "Open the outlet by itself once the bed has settled (default: wait for O)");
    cmd->add_flag("--paused", opt->paused, "Start paused");
    cmd->add_flag("!--no-bed-cache", opt->bed_cache, "Refills fill anew even when the bed cache holds the bed (default: a bed settled before is loaded: hopperdem cache)");
    cmd->add_flag("--exact-depth", opt->exact_depth, "Exact sphere depth also on a software renderer (slower on llvmpipe)");
    cmd->add_option("--layout-out", opt->layout_out, "Write the panel rectangles and frame counts as JSON at exit (tests)");
    return [cmd, opt]() -> int {
        if (!*cmd) return -1;
        return run_gui(*opt);
    };
}

}  // namespace hopperapp
