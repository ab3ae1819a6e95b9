#include "gui/gui_app.h"

#include "gui/engine_thread.h"
#include "gui/plot.h"
#include "gui/script.h"
#include "gui/ui_layer.h"
#include "render/frame.h"
#include "render/gl.h"
#include "render/glfw_context.h"
#include "render/image_io.h"
#include "render/imgui_gl3.h"
#include "render/overlay.h"
#include "render/render_command.h"

#include "hopper/params.h"
#include "hopper/scene.h"

#include <CLI/CLI.hpp>
#include <imgui.h>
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
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <thread>

namespace hopperapp {

namespace fs = std::filesystem;

namespace {

int bad(const std::string& msg) {
    std::cerr << "error: " << msg << "\n";
    return 2;
}

/// A control: a scene key shown as a widget, with the GUI's slider range inside the record's.
struct ControlDef {
    const char* key;      ///< '*' stands for the scene's first material
    const char* label;
    double lo, hi;        ///< slider range (clamped to the record's range)
    bool log_scale;
    const char* format;
    double display = 1;   ///< SI * display = shown (mm for diameters)
};

const ControlDef kPsdControls[] = {
    {"psd.sigma_over_mu", "sigma/mu", 0.0, 0.8, false, "%.2f"},
    {"psd.mean_diameter", "mean diameter (mm)", 0.002, 0.010, false, "%.2f", 1e3},
    {"hopper.outlet_diameter", "outlet D0 (mm)", 0.015, 0.12, false, "%.1f", 1e3},
    {"fill.bed_height", "bed height (m)", 0.0, 0.5, false, "%.3f"},
    {"fill.count", "particles (bed height 0)", 0, 300000, false, "%.0f"},
    {"simulation.seed", "random seed", 0, 1e9, false, "%.0f"},
};
const ControlDef kContactControls[] = {
    {"contact.particle_particle.friction", "mu_s particle-particle", 0.0, 1.5, false, "%.3f"},
    {"contact.particle_wall.friction", "mu_s particle-wall", 0.0, 1.5, false, "%.3f"},
    {"contact.particle_particle.rolling_friction", "mu_r particle-particle", 0.0, 0.5, false, "%.3f"},
    {"contact.particle_wall.rolling_friction", "mu_r particle-wall", 0.0, 0.5, false, "%.3f"},
    {"contact.particle_particle.restitution", "e particle-particle", 0.01, 1.0, false, "%.3f"},
    {"contact.particle_wall.restitution", "e particle-wall", 0.01, 1.0, false, "%.3f"},
    {"materials.*.youngs_modulus", "Y particles (Pa)", 1e6, 1e11, true, "%.3g"},
    {"wall_material.youngs_modulus", "Y walls (Pa)", 1e6, 1e11, true, "%.3g"},
};

bool parse_size(const std::string& s, int& w, int& h) {
    return std::sscanf(s.c_str(), "%dx%d", &w, &h) == 2 && w >= 320 && h >= 240 && w <= 8192 && h <= 8192;
}

std::string fmt(const char* f, double v) {
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return b;
}

/// Discharge rate (kg/s) from a mass series, by central differences over about 0.1 s.
void rate_series(const std::vector<float>& t, const std::vector<float>& m, std::vector<float>& rt, std::vector<float>& rv) {
    rt.clear();
    rv.clear();
    const std::size_t n = std::min(t.size(), m.size());
    if (n < 3) return;
    std::size_t half = 1;
    const double step = (t[n - 1] - t[0]) / double(n - 1);
    if (step > 0) half = std::max<std::size_t>(1, std::size_t(0.05 / step));
    for (std::size_t i = half; i + half < n; ++i) {
        const double dt = t[i + half] - t[i - half];
        if (dt <= 0) continue;
        rt.push_back(t[i]);
        rv.push_back(float((m[i + half] - m[i - half]) / dt));
    }
}

/// One rung of the error-vs-time ladder (assets/accuracy/ci-small-ladder.csv, docs/accuracy.md).
struct LadderRow {
    std::string setting, group;
    bool ok = false;
    double dt = 0, youngs = 0;           ///< the rung's setting (0: not this group)
    double rate_error = 0, bulk_error = 0;  ///< against the reference (fractions)
};

std::vector<LadderRow> load_ladder() {
    std::vector<LadderRow> rows;
    std::string path = "assets/accuracy/ci-small-ladder.csv";
#ifdef HOPPER_SOURCE_DIR
    if (!fs::exists(path)) path = std::string(HOPPER_SOURCE_DIR) + "/" + path;
#endif
    std::ifstream in(path);
    std::string line;
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#' || line.rfind("setting,", 0) == 0) continue;
        std::vector<std::string> f;
        std::stringstream ss(line);
        for (std::string c; std::getline(ss, c, ',');) f.push_back(c);
        if (f.size() < 8) continue;
        auto num = [](const std::string& t) { return t.empty() ? 0.0 : std::atof(t.c_str()); };
        LadderRow r;
        r.setting = f[0];
        r.group = f[1];
        r.ok = f[2] == "1";
        r.dt = num(f[3]);
        r.youngs = num(f[4]);
        r.rate_error = num(f[5]);
        r.bulk_error = num(f[6]);
        rows.push_back(r);
    }
    return rows;
}

/// The rung of `group` nearest (in log) to `value`; null if none.
const LadderRow* nearest_rung(const std::vector<LadderRow>& rows, bool by_dt, double value) {
    const LadderRow* best = nullptr;
    double dist = 1e300;
    for (const auto& r : rows) {
        const double v = by_dt ? r.dt : r.youngs;
        if (v <= 0 || value <= 0) continue;
        const double d = std::abs(std::log(v / value));
        if (d < dist) { dist = d; best = &r; }
    }
    return best;
}

class GuiApp {
public:
    GuiApp(const GuiOptions& opt, hopper::Scene scene, std::vector<ScriptAction> script, View view, ColourField field)
        : opt_(opt), ui_scene_(std::move(scene)), ui_sets_(opt.sets), script_(std::move(script)), view_(view), field_(field) {}
    int run();

private:
    // --- one frame ---
    /// `ui_now`: render the interface layer this frame (else the cached one is reused).
    void draw_frame(const EngineFrame& fr, int W, int H, bool ui_now);
    void controls_panel(const EngineFrame& fr);
    void plots_panel(const EngineFrame& fr);
    void status_bar(const EngineFrame& fr, int W, int H);
    void help_panel();
    void param_widget(const ControlDef& def, const EngineInfo& info);
    void handle_keys(const EngineFrame& fr);
    void handle_mouse(const EngineFrame& fr, int W, int H);
    void frame_camera(const Snapshot& snap, int W, int H);
    void scene_area(int W, int H, int& x, int& y, int& w, int& h) const;
    // --- actions ---
    bool commit(const std::string& key, const std::string& value);
    void post(Command c) { last_posted_ = engine_->post(std::move(c)); }
    void toggle_outlet(const EngineInfo& info);
    void request_screenshot(std::string path);
    bool start_movie(const std::string& path, int W, int H);
    void stop_movie();
    void run_script(const EngineFrame& fr);
    void capture(int W, int H);
    void write_layout(int W, int H);
    void message(const std::string& m, bool error);

    GuiOptions opt_;
    hopper::Scene ui_scene_;           ///< what the widgets show: the scene with every accepted change
    std::vector<std::string> ui_sets_;
    std::vector<ScriptAction> script_;
    std::size_t script_pos_ = 0;
    double script_prev_wall_ = 0;
    bool quit_ = false;
    std::unique_ptr<EngineThread> engine_;
    std::unique_ptr<GlfwContext> ctx_;
    std::unique_ptr<FrameRenderer> frame_;
    std::unique_ptr<ImGuiGl3Renderer> imgui_gl_;
    std::unique_ptr<UiLayer> ui_layer_;
    double ui_interval_ = 0.2;  ///< the interface layer is redrawn at most this often without input (unit: s)
    double last_ui_ = -1;
    std::size_t ui_renders_ = 0;
    ImGuiContext* imgui_ = nullptr;
    float s_ = 1;                        ///< interface scale
    View view_ = View::side;
    ColourField field_ = ColourField::speed;
    CutMode cut_ = CutMode::automatic;
    RangeSpec range_;
    bool camera_framed_ = false;
    bool view_changed_ = true;
    std::uint64_t last_posted_ = 0;
    std::uint64_t seen_reverted_ = 0, seen_message_ = 0;
    std::string message_;
    bool message_error_ = false;
    bool show_help_ = false;
    std::vector<RunRecord> finished_;
    std::vector<std::string> pending_shots_;
    int shot_index_ = 0;
    MovieWriter movie_;
    std::string movie_path_;
    int movie_w_ = 0, movie_h_ = 0;
    double speed_ = 1;
    bool auto_open_ = false;
    bool exact_depth_ = true;
    // Panels in the last frame (pixels), for the camera framing and --layout-out.
    ImVec4 controls_rect_{0, 0, 0, 0}, plots_rect_{0, 0, 0, 0}, mass_plot_rect_{0, 0, 0, 0}, status_rect_{0, 0, 0, 0};
    // Frame statistics.
    double fps_ = 0;
    std::size_t frames_drawn_ = 0, frames_skipped_ = 0;
    /// HOPPER_GUI_PROFILE: glFinish after each part of a frame, to time it, and every frame redrawn.
    bool profile_ = std::getenv("HOPPER_GUI_PROFILE") != nullptr;
    double prof_[4] = {0, 0, 0, 0};  ///< seconds: interface build, scene draw, interface draw, swap
    double fps_t0_ = 0, start_wall_ = 0, fps_mean_ = 0, engine_ns_ = 0;
    std::size_t fps_frames_ = 0;
    std::string renderer_name_;
    // PSD histogram of the particles present (recomputed when the snapshot changes).
    std::vector<float> psd_edges_, psd_number_, psd_mass_;
    std::vector<LadderRow> ladder_ = load_ladder();
};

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

void GuiApp::toggle_outlet(const EngineInfo& info) {
    Command c;
    c.kind = info.outlet_open ? Command::Kind::close_outlet : Command::Kind::open_outlet;
    post(c);
}

void GuiApp::request_screenshot(std::string path) {
    if (path.empty()) {
        char name[64];
        std::snprintf(name, sizeof name, "hopperdem_%03d.png", shot_index_++);
        path = (fs::path("screenshots") / name).string();
    }
    pending_shots_.push_back(path);
}

bool GuiApp::start_movie(const std::string& path, int W, int H) {
    std::string err;
    movie_w_ = W & ~1;
    movie_h_ = H & ~1;
    if (fs::path(path).has_parent_path()) fs::create_directories(fs::path(path).parent_path());
    if (!movie_.open(path, movie_w_, movie_h_, opt_.fps_cap > 0 ? std::min(opt_.fps_cap, 60.0) : 30.0, err)) {
        message("movie: " + err, true);
        return false;
    }
    movie_path_ = path;
    message("recording " + path + " (" + std::to_string(movie_w_) + "x" + std::to_string(movie_h_) + ")", false);
    return true;
}

void GuiApp::stop_movie() {
    if (!movie_.is_open()) return;
    std::string err;
    const std::size_t n = movie_.frames();
    if (!movie_.close(err)) message("movie: " + err, true);
    else message("wrote " + movie_path_ + " (" + std::to_string(n) + " frames)", false);
}

/// Reads the drawn frame back for the pending screenshots and the movie.
void GuiApp::capture(int W, int H) {
    if (pending_shots_.empty() && !movie_.is_open()) return;
    std::vector<std::uint8_t> rgb;
    if (!ctx_->read_rgb(rgb)) {
        message("cannot read the frame back", true);
        pending_shots_.clear();
        return;
    }
    for (const auto& path : pending_shots_) {
        std::string err;
        if (fs::path(path).has_parent_path()) fs::create_directories(fs::path(path).parent_path());
        if (write_png(path, W, H, rgb, err)) message("wrote " + path, false);
        else message("screenshot: " + err, true);
    }
    pending_shots_.clear();
    if (movie_.is_open()) {
        std::vector<std::uint8_t> crop;
        const std::vector<std::uint8_t>* frame = &rgb;
        if (movie_w_ != W || movie_h_ != H) {
            // The window changed size while recording: crop or pad to the movie's size.
            crop.assign(std::size_t(movie_w_) * movie_h_ * 3, 0);
            for (int y = 0; y < std::min(H, movie_h_); ++y)
                std::copy_n(rgb.begin() + std::ptrdiff_t(std::size_t(y) * W * 3), std::size_t(std::min(W, movie_w_)) * 3,
                            crop.begin() + std::ptrdiff_t(std::size_t(y) * movie_w_ * 3));
            frame = &crop;
        }
        std::string err;
        if (!movie_.write(*frame, err)) {
            message("movie: " + err, true);
            stop_movie();
        }
    }
}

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
    camera_framed_ = true;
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
    if (ImGui::IsKeyPressed(GLFW_KEY_S, false)) request_screenshot("");
    if (ImGui::IsKeyPressed(GLFW_KEY_H, false) || ImGui::IsKeyPressed(GLFW_KEY_F1, false)) show_help_ = !show_help_;
    if (ImGui::IsKeyPressed(GLFW_KEY_N, false)) post(Command::Kind::step);
    for (int k = 0; k < 3; ++k)
        if (ImGui::IsKeyPressed(GLFW_KEY_1 + k, false)) {
            view_ = View(k);
            view_changed_ = true;
        }
    if (ImGui::IsKeyPressed(GLFW_KEY_ESCAPE, false)) quit_ = true;
}

void GuiApp::param_widget(const ControlDef& def, const EngineInfo& info) {
    std::string key = def.key;
    if (const auto star = key.find('*'); star != std::string::npos) {
        if (ui_scene_.material_order.empty()) return;
        key.replace(star, 1, ui_scene_.material_order.front());
    }
    std::string slot;
    const hopper::ParamSpec* spec = hopper::find_param(key, &slot);
    if (!spec || !spec->read) return;
    const auto value = spec->read(ui_scene_, slot);
    if (!value) return;
    ImGui::PushID(key.c_str());
    const bool live = is_live_key(key);
    const bool pending = std::find(info.pending_refill.begin(), info.pending_refill.end(), key) != info.pending_refill.end();
    double lo = std::max(def.lo, spec->lo), hi = std::min(def.hi, spec->hi);
    if (spec->lo_open && lo <= spec->lo) lo = spec->lo + (def.log_scale ? spec->lo * 1e-6 + 1e-300 : 1e-6 * (hi - lo));
    bool edited = false;
    std::string text;
    const float w = 150 * s_;
    ImGui::SetNextItemWidth(w);
    if (spec->type == hopper::ParamType::real) {
        double v = std::get<double>(*value) * def.display;
        double vlo = lo * def.display, vhi = hi * def.display;
        ImGui::SliderScalar(def.label, ImGuiDataType_Double, &v, &vlo, &vhi, def.format,
                            def.log_scale ? ImGuiSliderFlags_Logarithmic : ImGuiSliderFlags_None);
        if (ImGui::IsItemDeactivatedAfterEdit()) {
            edited = true;
            text = fmt("%.9g", v / def.display);
        }
    } else if (spec->type == hopper::ParamType::integer) {
        long long v = std::get<long long>(*value);
        const long long step = key == "fill.count" ? 1000 : 1;
        ImGui::InputScalar(def.label, ImGuiDataType_S64, &v, &step, nullptr, "%lld");
        if (ImGui::IsItemDeactivatedAfterEdit()) {
            edited = true;
            v = std::clamp<long long>(v, (long long)lo, (long long)hi);
            text = std::to_string(v);
        }
    }
    if (ImGui::IsItemHovered())
        ImGui::SetTooltip("%s\nkey: %s  (unit: %s)\nallowed: %s\n%s", spec->help.c_str(), key.c_str(), spec->unit.c_str(),
                          spec->range_text().c_str(), live ? "applies live, between two steps" : "takes effect at the next refill (R)");
    if (pending) {
        ImGui::SameLine();
        ImGui::TextColored(ImVec4(1.0f, 0.75f, 0.3f, 1.0f), "R");
        if (ImGui::IsItemHovered()) ImGui::SetTooltip("changed: refill (R) to apply");
    }
    if (edited) commit(key, text);
    ImGui::PopID();
}

void GuiApp::controls_panel(const EngineFrame& fr) {
    const EngineInfo& in = fr.info;
    const float W = 360 * s_;
    ImGui::SetNextWindowPos(ImVec2(0, 0), ImGuiCond_Always);
    ImGui::SetNextWindowSize(ImVec2(W, ImGui::GetIO().DisplaySize.y - status_rect_.w + status_rect_.y), ImGuiCond_Always);
    ImGui::Begin("Controls", nullptr, ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse);
    const ImVec2 pos = ImGui::GetWindowPos(), size = ImGui::GetWindowSize();
    controls_rect_ = ImVec4(pos.x, pos.y, pos.x + size.x, pos.y + size.y);

    // --- run ---
    const bool paused = in.state == "paused";
    if (ImGui::Button(paused ? "Resume (space)" : "Pause (space)")) post(paused ? Command::Kind::resume : Command::Kind::pause);
    ImGui::SameLine();
    if (ImGui::Button("Step (N)")) post(Command::Kind::step);
    ImGui::SameLine();
    if (ImGui::Button("Refill (R)")) post(Command::Kind::refill);
    if (in.hopper) {
        ImGui::BeginDisabled(!in.settled || in.state == "done");
        if (ImGui::Button(in.outlet_open ? "Close outlet (O)" : "Open outlet (O)")) toggle_outlet(in);
        ImGui::EndDisabled();
        ImGui::SameLine();
        if (ImGui::Checkbox("open when settled", &auto_open_)) post(Command::auto_open(auto_open_));
    }
    bool max_speed = speed_ == 0;
    double sp = speed_ > 0 ? speed_ : 1.0;
    ImGui::SetNextItemWidth(150 * s_);
    ImGui::BeginDisabled(max_speed);
    const double sp_lo = 0.001, sp_hi = 10;
    ImGui::SliderScalar("speed (x real time)", ImGuiDataType_Double, &sp, &sp_lo, &sp_hi, "%.3g", ImGuiSliderFlags_Logarithmic);
    if (ImGui::IsItemDeactivatedAfterEdit()) {
        speed_ = sp;
        post(Command::speed(speed_));
    }
    ImGui::EndDisabled();
    ImGui::SameLine();
    if (ImGui::Checkbox("max", &max_speed)) {
        speed_ = max_speed ? 0.0 : 1.0;
        post(Command::speed(speed_));
    }

    // --- the fill ---
    if (in.hopper && ImGui::CollapsingHeader("Particles and hopper (refill)", ImGuiTreeNodeFlags_DefaultOpen))
        for (const auto& d : kPsdControls) param_widget(d, in);
    if (ImGui::CollapsingHeader("Contacts (live)", ImGuiTreeNodeFlags_DefaultOpen)) {
        for (const auto& d : kContactControls) param_widget(d, in);
        // Gravity (simulation.gravity, a vector): its downward magnitude, live.
        double g = -ui_scene_.model.gravity.z();
        const double g_lo = 0.0, g_hi = 30.0;
        ImGui::SetNextItemWidth(150 * s_);
        ImGui::SliderScalar("gravity (m/s^2, down)", ImGuiDataType_Double, &g, &g_lo, &g_hi, "%.2f");
        if (ImGui::IsItemDeactivatedAfterEdit()) {
            const auto& gv = ui_scene_.model.gravity;
            commit("simulation.gravity", "[" + fmt("%.9g", gv.x()) + ", " + fmt("%.9g", gv.y()) + ", " + fmt("%.9g", -g) + "]");
        }
        if (ImGui::IsItemHovered()) ImGui::SetTooltip("simulation.gravity (m/s^2): applies live, between two steps");
    }

    // --- time step ---
    if (ImGui::CollapsingHeader("Time step", ImGuiTreeNodeFlags_DefaultOpen)) {
        const hopper::TimeStepInfo& dt = in.dt;
        double v = dt.dt;
        const double lo = 1e-7, hi = 1e-3;
        ImGui::SetNextItemWidth(150 * s_);
        ImGui::SliderScalar("dt (s)", ImGuiDataType_Double, &v, &lo, &hi, "%.3g", ImGuiSliderFlags_Logarithmic);
        if (ImGui::IsItemDeactivatedAfterEdit()) commit("simulation.dt", fmt("%.6g", v));
        ImGui::SameLine();
        if (ImGui::SmallButton("auto")) commit("simulation.dt", "auto");
        const double ratio = dt.rayleigh > 0 ? dt.dt / dt.rayleigh : 0;
        const bool large = dt.safe > 0 && dt.dt > dt.safe * (1 + 1e-9);
        ImGui::TextColored(large ? ImVec4(1, 0.45f, 0.35f, 1) : ImVec4(0.7f, 0.9f, 0.7f, 1), "dt = %.3g s = %.2f x Rayleigh%s", dt.dt,
                           ratio, large ? "  (too large)" : "");
        ImGui::TextDisabled("critical: Rayleigh %.3g s (d_min %.2f mm)", dt.rayleigh, dt.d_min * 1e3);
        ImGui::TextDisabled("safe dt <= %.3g s (dt_safety x Rayleigh)", dt.safe);
        ImGui::TextDisabled("Hertz contact %.3g s at %.2f m/s = %.0f steps", dt.hertz, dt.impact_speed, dt.steps_per_contact);
        // The estimated cost in accuracy of these settings, from the measured ladder.
        if (!ladder_.empty()) {
            double y = 0;
            if (!ui_scene_.material_order.empty()) y = ui_scene_.materials.at(ui_scene_.material_order.front()).youngs_modulus;
            double scatter_rate = 0, scatter_bulk = 0;
            for (const auto& r : ladder_)
                if (r.group == "scatter") {
                    scatter_rate = std::max(scatter_rate, std::abs(r.rate_error));
                    scatter_bulk = std::max(scatter_bulk, std::abs(r.bulk_error));
                }
            ImGui::TextDisabled("estimated error (ladder, docs/accuracy.md):");
            for (const LadderRow* r : {nearest_rung(ladder_, true, dt.dt), nearest_rung(ladder_, false, y)}) {
                if (!r) continue;
                if (r->ok)
                    ImGui::TextDisabled("  %s: rate %+.1f %%, bulk %+.1f %%", r->setting.c_str(), 100 * r->rate_error, 100 * r->bulk_error);
                else
                    ImGui::TextColored(ImVec4(1, 0.45f, 0.35f, 1), "  %s: stopped by a guard", r->setting.c_str());
            }
            if (scatter_rate > 0)
                ImGui::TextDisabled("  one fill's scatter: rate %.0f %%, bulk %.1f %%", 100 * scatter_rate, 100 * scatter_bulk);
        }
    }

    // --- view ---
    if (ImGui::CollapsingHeader("View and colour", ImGuiTreeNodeFlags_DefaultOpen)) {
        static const ColourField fields[] = {ColourField::diameter, ColourField::speed, ColourField::radial_velocity,
                                             ColourField::vertical_velocity, ColourField::angular_velocity, ColourField::force};
        ImGui::SetNextItemWidth(150 * s_);
        if (ImGui::BeginCombo("colour", field_info(field_).label)) {
            for (ColourField f : fields)
                if (ImGui::Selectable(field_info(f).label, f == field_)) {
                    field_ = f;
                    post(Command::colour(f));
                }
            ImGui::EndCombo();
        }
        ImGui::Checkbox("fixed range", &range_.fixed);
        if (range_.fixed) {
            ImGui::SetNextItemWidth(150 * s_);
            ImGui::InputDouble("lo", &range_.lo, 0, 0, "%.4g");
            ImGui::SetNextItemWidth(150 * s_);
            ImGui::InputDouble("hi", &range_.hi, 0, 0, "%.4g");
            if (!(range_.hi > range_.lo)) range_.hi = range_.lo + 1;
        }
        frame_->set_range(range_);
        const char* views[] = {"side (1)", "top (2)", "iso (3)"};
        for (int k = 0; k < 3; ++k) {
            if (k) ImGui::SameLine();
            if (ImGui::RadioButton(views[k], view_ == View(k))) {
                view_ = View(k);
                view_changed_ = true;
            }
        }
        int cut = int(cut_);
        ImGui::TextUnformatted("cut-away:");
        ImGui::SameLine();
        ImGui::RadioButton("auto", &cut, 0);
        ImGui::SameLine();
        ImGui::RadioButton("on", &cut, 1);
        ImGui::SameLine();
        ImGui::RadioButton("off", &cut, 2);
        cut_ = CutMode(cut);
        frame_->set_cut(cut_);
        if (ImGui::Checkbox("exact sphere depth", &exact_depth_)) frame_->set_exact_depth(exact_depth_);
        if (ImGui::IsItemHovered())
            ImGui::SetTooltip("Each fragment writes its sphere's true depth (exact intersections).\nOff: faster on a software "
                              "renderer (llvmpipe), spheres drawn front to back.");
        ImGui::TextDisabled("drag: orbit, right-drag: pan, wheel: zoom,\ndouble-click: frame again");
    }
    if (ImGui::CollapsingHeader("Record")) {
        if (ImGui::Button("Screenshot (S)")) request_screenshot("");
        ImGui::SameLine();
        if (!movie_.is_open()) {
            if (ImGui::Button("Record movie")) {
                char name[64];
                std::snprintf(name, sizeof name, "screenshots/hopperdem_%03d.mp4", shot_index_++);
                const auto sz = ctx_->size();
                start_movie(name, sz.width, sz.height);
            }
        } else if (ImGui::Button("Stop recording")) {
            stop_movie();
        }
    }
    ImGui::End();
}

void GuiApp::plots_panel(const EngineFrame& fr) {
    const EngineInfo& in = fr.info;
    const Snapshot& sn = fr.snap;
    const ImVec2 disp = ImGui::GetIO().DisplaySize;
    const float W = 470 * s_;
    ImGui::SetNextWindowPos(ImVec2(disp.x - W, 0), ImGuiCond_Always);
    ImGui::SetNextWindowSize(ImVec2(W, status_rect_.y > 0 ? status_rect_.y : disp.y - 30 * s_), ImGuiCond_Always);
    ImGui::Begin("Discharge", nullptr, ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse);
    const ImVec2 pos = ImGui::GetWindowPos(), size = ImGui::GetWindowSize();
    plots_rect_ = ImVec4(pos.x, pos.y, pos.x + size.x, pos.y + size.y);
    const float ph = 170 * s_;

    // Discharged mass: every finished fill, the current one, its fit and the Beverloo lines.
    std::vector<PlotCurve> curves;
    int k = 0;
    for (const auto& r : finished_) {
        PlotCurve c;
        c.label = r.label + ": " + fmt("%.3f kg/s", r.results.discharge_rate);
        c.x = r.t;
        c.y = r.mass;
        c.colour = curve_colour(k++);
        curves.push_back(std::move(c));
    }
    const bool current_done = !finished_.empty() && finished_.back().run_id == in.run_id;
    if (!current_done && sn.series_t.size() >= 2) {
        PlotCurve c;
        c.label = in.label + " (now)" + (in.results.discharge_rate > 0 ? ": " + fmt("%.3f kg/s", in.results.discharge_rate) : "");
        c.x = sn.series_t;
        c.y = sn.series_mass;
        c.colour = curve_colour(k);
        c.thickness = 2.5f;
        curves.push_back(std::move(c));
    }
    const auto& res = in.results;
    if (res.discharge_rate > 0 && res.fit_t1 > res.fit_t0 && !sn.series_t.empty()) {
        // Anchor the lines at the fit window's start on the current curve.
        double m0 = 0;
        for (std::size_t i = 0; i < sn.series_t.size(); ++i)
            if (sn.series_t[i] <= res.fit_t0) m0 = sn.series_mass[i];
        const float t0 = float(res.fit_t0), t1 = float(res.fit_t1);
        PlotCurve fit;
        fit.label = "fit " + fmt("%.3f kg/s", res.discharge_rate) + fmt(", R^2 %.4f", res.r2);
        fit.x = {t0, t1};
        fit.y = {float(m0), float(m0 + res.discharge_rate * (t1 - t0))};
        fit.colour = IM_COL32(255, 255, 255, 230);
        fit.thickness = 1.5f;
        curves.push_back(fit);
        static const ImU32 bev[] = {IM_COL32(255, 110, 110, 220), IM_COL32(120, 220, 255, 220), IM_COL32(190, 160, 255, 220)};
        for (std::size_t b = 0; b < res.beverloo.size() && b < 3; ++b) {
            const auto& p = res.beverloo[b];
            PlotCurve c;
            c.label = "Beverloo d = " + p.diameter_kind + fmt(": %+.0f %%", p.error_percent);
            c.x = {t0, t1};
            c.y = {float(m0), float(m0 + p.rate * (t1 - t0))};
            c.colour = bev[b];
            c.thickness = 1.5f;
            c.dashed = true;
            curves.push_back(std::move(c));
        }
    }
    PlotSpec spec;
    spec.title = "discharged mass (kg)";
    spec.x_label = "time since the outlet opened (s)";
    spec.height = 1.35f * ph;
    mass_plot_rect_ = plot_lines("mass", spec, curves);

    // Flow rate.
    std::vector<PlotCurve> rates;
    k = 0;
    for (const auto& r : finished_) {
        PlotCurve c;
        rate_series(r.t, r.mass, c.x, c.y);
        c.colour = curve_colour(k++);
        rates.push_back(std::move(c));
    }
    if (!current_done) {
        PlotCurve c;
        rate_series(sn.series_t, sn.series_mass, c.x, c.y);
        c.colour = curve_colour(k);
        c.thickness = 2.5f;
        rates.push_back(std::move(c));
    }
    PlotSpec rs;
    rs.title = "flow rate (kg/s), over 0.1 s";
    rs.x_label = "time since the outlet opened (s)";
    rs.height = ph;
    rs.legend = false;
    plot_lines("rate", rs, rates);

    // Kinetic energy of the current fill.
    if (ImGui::CollapsingHeader("kinetic energy, PSD", ImGuiTreeNodeFlags_DefaultOpen)) {
        PlotCurve ke;
        ke.x = sn.series_t;
        ke.y = in.series_ke;
        ke.colour = IM_COL32(120, 220, 160, 255);
        PlotSpec ks;
        ks.title = "kinetic energy in the hopper (J)";
        ks.x_label = "time since the outlet opened (s)";
        ks.height = 0.8f * ph;
        ks.legend = false;
        plot_lines("ke", ks, {ke});
        PlotSpec hs;
        hs.title = "PSD of the particles present: fraction per bin";
        hs.x_label = "diameter (mm)";
        hs.height = 0.9f * ph;
        plot_histogram("psd", hs, psd_edges_, psd_number_, "by number", IM_COL32(86, 180, 233, 230), psd_mass_, "by mass",
                       IM_COL32(255, 196, 61, 230));
    }

    // The comparison table.
    if (ImGui::CollapsingHeader("finished discharges", ImGuiTreeNodeFlags_DefaultOpen)) {
        if (finished_.empty()) ImGui::TextDisabled("none yet: each finished discharge stays here and on the plots");
        else if (ImGui::BeginTable("runs", 6, ImGuiTableFlags_Borders | ImGuiTableFlags_SizingFixedFit)) {
            ImGui::TableSetupColumn("fill");
            ImGui::TableSetupColumn("N");
            ImGui::TableSetupColumn("kg/s");
            ImGui::TableSetupColumn("Bev mean");
            ImGui::TableSetupColumn("Bev d50m");
            ImGui::TableSetupColumn("Bev d32");
            ImGui::TableHeadersRow();
            for (const auto& r : finished_) {
                ImGui::TableNextRow();
                ImGui::TableNextColumn();
                ImGui::TextUnformatted(r.label.c_str());
                ImGui::TableNextColumn();
                ImGui::Text("%zu", r.results.particles_filled);
                ImGui::TableNextColumn();
                ImGui::Text("%.3f", r.results.discharge_rate);
                for (std::size_t b = 0; b < 3; ++b) {
                    ImGui::TableNextColumn();
                    if (b < r.results.beverloo.size()) ImGui::Text("%+.0f %%", r.results.beverloo[b].error_percent);
                }
            }
            ImGui::EndTable();
        }
    }
    ImGui::End();
}

void GuiApp::status_bar(const EngineFrame& fr, int W, int H) {
    const EngineInfo& in = fr.info;
    const float h = ImGui::GetFrameHeight() + 2 * ImGui::GetStyle().WindowPadding.y;
    ImGui::SetNextWindowPos(ImVec2(0, float(H) - h), ImGuiCond_Always);
    ImGui::SetNextWindowSize(ImVec2(float(W), h), ImGuiCond_Always);
    ImGui::Begin("##status", nullptr,
                 ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoFocusOnAppearing);
    status_rect_ = ImVec4(0, float(H) - h, float(W), float(H));
    const Snapshot& sn = fr.snap;
    char speed[48];
    if (in.speed > 0) std::snprintf(speed, sizeof speed, "target %.3gx", in.speed);
    else std::snprintf(speed, sizeof speed, "as fast as possible");
    ImGui::Text("t = %.4f s  |  %s particles  |  %.4g sim s per wall s (%s)  |  %.0f ns per particle-step, %d threads  |  %.0f fps  |  %s",
                sn.time, thousands(in.particles).c_str(), in.realtime_factor, speed, in.ns_per_particle_step, in.threads, fps_,
                in.state.c_str());
    if (!message_.empty()) {
        ImGui::SameLine();
        ImGui::TextColored(message_error_ ? ImVec4(1, 0.45f, 0.35f, 1) : ImVec4(0.6f, 0.85f, 1, 1), "|  %s", message_.c_str());
        if (ImGui::IsItemHovered()) ImGui::SetTooltip("%s", message_.c_str());
    }
    ImGui::End();
}

void GuiApp::help_panel() {
    ImGui::SetNextWindowPos(ImVec2(ImGui::GetIO().DisplaySize.x * 0.5f, ImGui::GetIO().DisplaySize.y * 0.4f), ImGuiCond_Appearing,
                            ImVec2(0.5f, 0.5f));
    ImGui::Begin("Help (H)", &show_help_, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoCollapse);
    static const char* rows[][2] = {{"space", "pause / resume"}, {"N", "one step"}, {"R", "refill with the changed parameters"},
                                    {"O", "open / close the outlet (once the bed has settled)"}, {"S", "screenshot (screenshots/*.png)"},
                                    {"1 2 3", "side, top, iso view"}, {"H, F1", "this help"}, {"Esc", "quit"},
                                    {"left drag", "orbit"}, {"right drag", "pan"}, {"wheel", "zoom"}, {"double-click", "frame the view again"}};
    if (ImGui::BeginTable("keys", 2, ImGuiTableFlags_SizingFixedFit)) {
        for (const auto& r : rows) {
            ImGui::TableNextRow();
            ImGui::TableNextColumn();
            ImGui::TextColored(ImVec4(1, 0.8f, 0.4f, 1), "%s", r[0]);
            ImGui::TableNextColumn();
            ImGui::TextUnformatted(r[1]);
        }
        ImGui::EndTable();
    }
    ImGui::TextDisabled("Parameters marked R take effect at the next refill; contacts, gravity and dt apply live.");
    ImGui::End();
}

void GuiApp::draw_frame(const EngineFrame& fr, int W, int H, bool ui_now) {
    const double t0 = glfwGetTime();
    ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    handle_keys(fr);
    handle_mouse(fr, W, H);
    status_bar(fr, W, H);
    controls_panel(fr);
    plots_panel(fr);
    if (show_help_) help_panel();
    else {
        ImGui::SetNextWindowPos(ImVec2(controls_rect_.z + 8 * s_, 8 * s_), ImGuiCond_Always);
        ImGui::Begin("##hint", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoInputs |
                                            ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoFocusOnAppearing);
        ImGui::Text("hopperdem - %s  (%s)", fr.snap.scene.c_str(), fr.info.label.c_str());
        ImGui::TextDisabled("%s; H: help", view_caption(view_, frame_->cut_active()).c_str());
        ImGui::End();
    }
    if (view_changed_ || !camera_framed_) {
        frame_camera(fr.snap, W, H);
        view_changed_ = false;
    }
    const ColourRange& cr = frame_->last_range();
    const ImGuiWindowFlags flags = ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings |
                                   ImGuiWindowFlags_NoInputs | ImGuiWindowFlags_NoFocusOnAppearing | ImGuiWindowFlags_NoNav;
    colour_bar_window(fr.snap.field, cr, s_, int(plots_rect_.x), int(status_rect_.y),
                      cr.automatic ? (field_info(fr.snap.field).is_signed ? "auto: +-p99 of |value|" : "auto: p1 to p99") : "fixed", flags);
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

void GuiApp::run_script(const EngineFrame& fr) {
    const double now = glfwGetTime();
    while (script_pos_ < script_.size()) {
        // The engine must have applied every command posted so far: its state is then current.
        if (fr.info.applied_seq < last_posted_) return;
        const ScriptAction& a = script_[script_pos_];
        ScriptClock c;
        c.wall_since_previous = now - script_prev_wall_;
        c.sim_time = fr.snap.time;
        c.since_open = fr.info.outlet_open || fr.snap.phase == "done" ? fr.snap.time_since_open : -1.0;
        c.settled = fr.info.settled;
        c.done = fr.info.state == "done";
        if (!script_due(a, c)) return;
        const auto& w = a.action;
        const std::string where = opt_.script + ":" + std::to_string(a.line) + ": ";
        if (w == "set") {
            if (!commit(a.args[0], a.args[1])) message(where + message_, true);
        } else if (w == "refill") post(Command::Kind::refill);
        else if (w == "open") post(Command::Kind::open_outlet);
        else if (w == "close") post(Command::Kind::close_outlet);
        else if (w == "pause") post(Command::Kind::pause);
        else if (w == "resume") post(Command::Kind::resume);
        else if (w == "step") {
            post(Command::steps(a.args.empty() ? 1 : std::max(1LL, std::atoll(a.args[0].c_str()))));
        } else if (w == "speed") {
            speed_ = a.args[0] == "max" ? 0.0 : std::max(0.0, std::atof(a.args[0].c_str()));
            post(Command::speed(speed_));
        } else if (w == "colour") {
            if (auto f = parse_field(a.args[0])) {
                field_ = *f;
                post(Command::colour(*f));
            } else {
                message(where + "colour " + a.args[0] + ": unknown field; allowed: " + field_names(), true);
            }
        } else if (w == "view") {
            if (auto v = parse_view(a.args[0])) {
                view_ = *v;
                view_changed_ = true;
            } else {
                message(where + "view " + a.args[0] + ": allowed: " + view_names(), true);
            }
        } else if (w == "auto-open") {
            auto_open_ = a.args[0] == "on";
            post(Command::auto_open(auto_open_));
        } else if (w == "screenshot") request_screenshot(a.args[0]);
        else if (w == "record") {
            const auto sz = ctx_->size();
            start_movie(a.args[0], sz.width, sz.height);
        } else if (w == "stop-record") stop_movie();
        else if (w == "quit") quit_ = true;
        ++script_pos_;
        script_prev_wall_ = now;
        if (w != "set" && w != "view" && w != "screenshot" && w != "quit" && w != "record" && w != "stop-record") return;
        if (quit_) return;
    }
}

int GuiApp::run() {
    int W0 = 0, H0 = 0;
    parse_size(opt_.size, W0, H0);
    try {
        ctx_ = GlfwContext::create_current(W0, H0, "hopperdem - " + ui_scene_.name, true);
    } catch (const std::exception& e) {
        std::cerr << "error: hopperdem gui: " << e.what()
                  << ". Without a display, write frames and movies with `hopperdem render SCENE --out DIR` (OSMesa).\n";
        return 1;
    }
    glfwSwapInterval(0);  // the frame cap paces the loop, not the display
    if (const auto* r = reinterpret_cast<const char*>(gl::GetString(GL_RENDERER))) renderer_name_ = r;
    // llvmpipe draws on the CPU: on a small machine leave it a core (the status line shows it).
    int threads = opt_.threads;
    const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
    if (threads < 0 && renderer_name_.find("llvmpipe") != std::string::npos && hw <= 4) {
        const int scene_threads = ui_scene_.model.threads > 0 ? ui_scene_.model.threads : int(hw);
        threads = std::max(1, std::min(scene_threads, int(hw) - 1));
    }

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
    auto made = EngineThread::create(eo);
    if (auto* e = std::get_if<std::string>(&made)) {
        std::cerr << "error: " << *e << "\n";
        return 2;
    }
    engine_ = std::move(std::get<std::unique_ptr<EngineThread>>(made));
    speed_ = opt_.speed;
    auto_open_ = opt_.auto_open;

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
        return 1;
    }

    IMGUI_CHECKVERSION();
    imgui_ = ImGui::CreateContext();
    ImGui::SetCurrentContext(imgui_);
    ImGuiIO& io = ImGui::GetIO();
    io.IniFilename = nullptr;
    s_ = std::clamp(float(H0) / 900.0f, 0.75f, 2.0f);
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

    // Wake the event loop when a snapshot arrives (glfwPostEmptyEvent is thread-safe).
    engine_->set_on_publish([] { glfwPostEmptyEvent(); });
    engine_->start();
    script_prev_wall_ = glfwGetTime();
    fps_t0_ = glfwGetTime();
    start_wall_ = glfwGetTime();

    const double frame_interval = opt_.fps_cap > 0 ? 1.0 / opt_.fps_cap : 0.0;
    double next_frame = 0;
    int ui_frames = 3;  // frames to draw after input (ImGui settles hover and layout in two)
    double last_cursor_x = -1, last_cursor_y = -1;
    int last_w = 0, last_h = 0;
    while (!quit_ && !glfwWindowShouldClose(ctx_->window())) {
        const double now = glfwGetTime();
        if (now < next_frame) glfwWaitEventsTimeout(next_frame - now);
        else glfwPollEvents();
        if (glfwGetTime() < next_frame) continue;  // woken early: keep the cap
        // Input since the last frame?
        double cx = 0, cy = 0;
        glfwGetCursorPos(ctx_->window(), &cx, &cy);
        bool input = cx != last_cursor_x || cy != last_cursor_y;
        last_cursor_x = cx;
        last_cursor_y = cy;
        for (int b = 0; b < 3; ++b) input = input || glfwGetMouseButton(ctx_->window(), b) == GLFW_PRESS;
        const auto sz = ctx_->size();
        if (sz.width != last_w || sz.height != last_h) {
            input = true;
            view_changed_ = true;
            last_w = sz.width;
            last_h = sz.height;
        }
        if (ImGui::GetIO().InputQueueCharacters.Size > 0) input = true;
        for (int k = 0; k < 512 && !input; ++k) input = ImGui::GetIO().KeysDown[k];
        if (input) ui_frames = 3;
        const bool fresh = engine_->frames().acquire();
        const EngineFrame& fr = engine_->frames().front();
        // Finished discharges, reverted widgets and engine messages.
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
        if (fr.info.message_seq != seen_message_) {
            seen_message_ = fr.info.message_seq;
            message(fr.info.message, fr.info.message_error);
        }
        if (fresh) {
            // PSD histogram of the particles present.
            const auto& r = fr.snap.radius;
            psd_edges_.clear();
            psd_number_.assign(24, 0.0f);
            psd_mass_.assign(24, 0.0f);
            if (!r.empty()) {
                const auto [mn, mx] = std::minmax_element(r.begin(), r.end());
                const float lo = 2e3f * *mn * 0.98f, hi = std::max(2e3f * *mx * 1.02f, lo + 1e-3f);
                for (int b = 0; b <= 24; ++b) psd_edges_.push_back(lo + (hi - lo) * float(b) / 24.0f);
                double mtot = 0;
                for (float ri : r) {
                    const int b = std::clamp(int((2e3f * ri - lo) / (hi - lo) * 24.0f), 0, 23);
                    psd_number_[std::size_t(b)] += 1.0f / float(r.size());
                    const double m = double(ri) * ri * ri;
                    psd_mass_[std::size_t(b)] += float(m);
                    mtot += m;
                }
                for (auto& m : psd_mass_) m = mtot > 0 ? float(m / mtot) : 0.0f;
            }
        }
        run_script(fr);
        const bool need = fresh || ui_frames > 0 || view_changed_ || !pending_shots_.empty() || quit_ || profile_;
        if (!need) {
            ++frames_skipped_;
            glfwWaitEventsTimeout(0.25);  // a snapshot, an input event or a quarter second
            continue;
        }
        const double tu = glfwGetTime();
        const bool ui_now = ui_frames > 0 || tu - last_ui_ >= ui_interval_ || !pending_shots_.empty() || movie_.is_open() || view_changed_;
        if (ui_now) last_ui_ = tu;
        if (ui_frames > 0) --ui_frames;
        draw_frame(fr, sz.width, sz.height, ui_now);
        capture(sz.width, sz.height);
        const double ts = glfwGetTime();
        glfwSwapBuffers(ctx_->window());
        prof_[3] += glfwGetTime() - ts;
        ++frames_drawn_;
        ++fps_frames_;
        const double t = glfwGetTime();
        if (t - fps_t0_ >= 0.5) {
            fps_ = double(fps_frames_) / (t - fps_t0_);
            fps_t0_ = t;
            fps_frames_ = 0;
        }
        next_frame = std::max(next_frame + frame_interval, t - frame_interval);
    }
    engine_->stop();
    stop_movie();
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
    ui_layer_.reset();
    imgui_gl_.reset();
    ImGui_ImplGlfw_Shutdown();
    ImGui::DestroyContext(imgui_);
    frame_.reset();
    return 0;
}

}  // namespace

int run_gui(const GuiOptions& in) {
    GuiOptions opt = in;
    if (opt.scene.empty()) {
        opt.scene = "assets/scenes/lab.toml";
#ifdef HOPPER_SOURCE_DIR
        if (!fs::exists(opt.scene)) opt.scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/lab.toml";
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
    cmd->add_option("scene", opt->scene, "Scene file (TOML); default assets/scenes/lab.toml");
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
    cmd->add_flag("--exact-depth", opt->exact_depth, "Exact sphere depth also on a software renderer (slower on llvmpipe)");
    cmd->add_option("--layout-out", opt->layout_out, "Write the panel rectangles and frame counts as JSON at exit (tests)");
    return [cmd, opt]() -> int {
        if (!*cmd) return -1;
        return run_gui(*opt);
    };
}

}  // namespace hopperapp
