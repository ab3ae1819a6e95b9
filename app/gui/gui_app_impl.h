// The GUI's window object, shared by its parts (internal to app/gui):
//   gui_app.cpp        the window, the engine thread, the frame loop, input, the camera, script host
//   controls_panel.cpp the controls panel (widgets built from the parameter records' gui hints)
//   plots_panel.cpp    the plots panel (discharged mass, flow rate, kinetic energy, PSD, table)
//   status_panel.cpp   the status bar and the help window
// with its own units beside: psd_histogram (the PSD plot's data), ladder (the accuracy
// estimate), recorder (screenshots, movies) and script (the script language and its runner).
#pragma once

#include "gui/engine_thread.h"
#include "gui/gui_app.h"
#include "gui/ladder.h"
#include "gui/psd_histogram.h"
#include "gui/recorder.h"
#include "gui/script.h"
#include "gui/timeline.h"
#include "gui/ui_layer.h"
#include "render/frame.h"
#include "render/glfw_context.h"
#include "render/imgui_gl3.h"

#include "hopper/params.h"
#include "hopper/scene.h"

#include <imgui.h>

#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

namespace hopperapp {

std::string fmt(const char* f, double v);

class GuiApp final : private ScriptHost {
public:
    GuiApp(const GuiOptions& opt, hopper::Scene scene, std::vector<ScriptAction> script, View view, ColourField field);
    int run();

private:
    // --- setting up and tearing down (gui_app.cpp) ---
    bool open_window(int W, int H);
    bool start_engine();
    bool make_renderer();
    void init_imgui(int H);
    void loop();
    bool input_since_last_frame(int W, int H);
    void take_engine_news(const EngineFrame& fr);
    void present(const EngineFrame& fr, int W, int H, bool ui_now);
    void report_and_close();
    // --- one frame ---
    /// `ui_now`: render the interface layer this frame (else the cached one is reused).
    void draw_frame(const EngineFrame& fr, int W, int H, bool ui_now);
    void caption_and_colour_bar(const EngineFrame& fr);
    void handle_keys(const EngineFrame& fr);
    void handle_mouse(const EngineFrame& fr, int W, int H);
    void frame_camera(const Snapshot& snap, int W, int H);
    void scene_area(int W, int H, int& x, int& y, int& w, int& h) const;
    // --- the panels (controls_panel.cpp, plots_panel.cpp, status_panel.cpp) ---
    void controls_panel(const EngineFrame& fr);
    void run_controls(const EngineInfo& in);
    void param_controls(const EngineInfo& in);
    void param_widget(const hopper::ParamSpec& spec, const EngineInfo& info);
    void time_step_controls(const EngineInfo& in);
    void accuracy_estimate(const hopper::TimeStepInfo& dt);
    void view_controls();
    void record_controls();
    void plots_panel(const EngineFrame& fr);
    void mass_plot(const EngineFrame& fr, float ph, bool current_done);
    void rate_plot(const Snapshot& sn, float ph, bool current_done);
    void kinetic_and_psd_plots(const EngineFrame& fr, float ph);
    void finished_table();
    void status_bar(const EngineFrame& fr, int W, int H);
    void help_panel();
    // --- actions ---
    bool commit(const std::string& key, const std::string& value);
    void post(Command c) { last_posted_ = engine_->post(std::move(c)); }
    void toggle_outlet(const EngineInfo& info);
    double movie_fps() const;
    void write_layout(int W, int H);
    void message(const std::string& m, bool error);
    // --- the script's actions (ScriptHost) ---
    bool engine_caught_up() const override;
    std::string set(const std::string& key, const std::string& value) override;
    void refill() override { post(Command::Kind::refill); }
    void open_outlet() override { post(Command::Kind::open_outlet); }
    void close_outlet() override { post(Command::Kind::close_outlet); }
    void pause() override { post(Command::Kind::pause); }
    void resume() override { post(Command::Kind::resume); }
    void step(long long n) override { post(Command::steps(n)); }
    void speed(double factor) override;
    std::string colour(const std::string& field) override;
    std::string view(const std::string& name) override;
    void auto_open(bool on) override;
    void screenshot(const std::string& path) override { recorder_.screenshot(path); }
    void record(const std::string& path) override;
    void stop_record() override { recorder_.stop_movie(); }
    void quit() override { quit_ = true; }
    void error(const std::string& m) override { message(m, true); }
    std::string scene(const std::string& path) override;

    /// The scene menu: the scene files beside the one the GUI started with.
    void scene_menu(const EngineInfo& in);
    void list_scenes();

    GuiOptions opt_;
    hopper::Scene ui_scene_;           ///< what the widgets show: the scene with every accepted change
    std::vector<std::string> ui_sets_;
    /// A scene of the menu, with what its tooltip says.
    struct SceneChoice {
        std::string path, stem, description;
    };
    std::vector<SceneChoice> scenes_;
    ScriptRunner script_;
    const EngineFrame* frame_now_ = nullptr;  ///< the frame the script runs against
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
    std::string framed_scene_;  ///< the scene file of the snapshot the camera was framed on ("": not framed yet)
    bool view_changed_ = true;
    std::uint64_t last_posted_ = 0;
    std::uint64_t seen_reverted_ = 0, seen_message_ = 0;
    std::string message_;
    bool message_error_ = false;
    bool show_help_ = false;
    std::vector<RunRecord> finished_;
    Recorder recorder_{[this](const std::string& m, bool e) { message(m, e); }};
    double speed_ = 1;
    bool auto_open_ = false;
    bool exact_depth_ = true;
    // Panels in the last frame (pixels), for the camera framing and --layout-out.
    ImVec4 controls_rect_{0, 0, 0, 0}, plots_rect_{0, 0, 0, 0}, mass_plot_rect_{0, 0, 0, 0}, status_rect_{0, 0, 0, 0};
    // Input and frame pacing of the loop.
    int ui_frames_ = 3;  ///< frames to draw after input (ImGui settles hover and layout in two)
    double last_cursor_x_ = -1, last_cursor_y_ = -1;
    int last_w_ = 0, last_h_ = 0;
    // Frame statistics.
    double fps_ = 0;
    std::size_t frames_drawn_ = 0, frames_skipped_ = 0;
    /// HOPPER_GUI_PROFILE: glFinish after each part of a frame, to time it, and every frame redrawn.
    bool profile_ = std::getenv("HOPPER_GUI_PROFILE") != nullptr;
    double prof_[4] = {0, 0, 0, 0};  ///< seconds: interface build, scene draw, interface draw, swap
    double fps_t0_ = 0, start_wall_ = 0, fps_mean_ = 0, engine_ns_ = 0;
    double launch_wall_ = 0;       ///< the launch (run_gui's start) on glfwGetTime()'s clock (unit: s; negative)
    double first_frame_wall_ = -1; ///< the first frame drawn, on the same clock
    std::size_t fps_frames_ = 0;
    std::string renderer_name_;
    bool software_renderer_ = false;  ///< llvmpipe or softpipe: frames compete with the engine for the cores
    SessionTimeline timeline_;  ///< each fill's settle, discharge, frame rate and engine speed (printed at exit)
    PsdHistogram psd_;  ///< of the particles present (recomputed when the snapshot changes)
    std::vector<LadderRow> ladder_ = load_ladder();
};

}  // namespace hopperapp
