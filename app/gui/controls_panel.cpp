// The controls panel: run buttons, the parameter widgets (built from the records flagged as
// GUI controls in engine/src/params.cpp), the time step and its accuracy estimate, view and
// colour, recording.
#include "gui/gui_app_impl.h"

#include <filesystem>

#include <algorithm>
#include <cmath>

namespace hopperapp {

namespace {

/// The records shown as controls, by section (in the order of their first control).
std::vector<std::pair<std::string, std::vector<const hopper::ParamSpec*>>> control_sections() {
    std::vector<const hopper::ParamSpec*> controls;
    for (const auto& s : hopper::param_specs())
        if (s.gui.order > 0) controls.push_back(&s);
    std::sort(controls.begin(), controls.end(), [](const auto* a, const auto* b) { return a->gui.order < b->gui.order; });
    std::vector<std::pair<std::string, std::vector<const hopper::ParamSpec*>>> sections;
    for (const auto* c : controls) {
        auto it = std::find_if(sections.begin(), sections.end(), [&](const auto& s) { return s.first == c->gui.section; });
        if (it == sections.end()) it = sections.insert(sections.end(), {c->gui.section, {}});
        it->second.push_back(c);
    }
    return sections;
}

std::string widget_label(const hopper::ParamSpec& spec) {
    const std::string unit = spec.gui.unit.empty() ? spec.unit : spec.gui.unit;
    return unit.empty() || unit == "-" ? spec.label : spec.label + " (" + unit + ")";
}

}  // namespace

void GuiApp::controls_panel(const EngineFrame& fr) {
    const EngineInfo& in = fr.info;
    const float W = 360 * s_;
    ImGui::SetNextWindowPos(ImVec2(0, 0), ImGuiCond_Always);
    ImGui::SetNextWindowSize(ImVec2(W, ImGui::GetIO().DisplaySize.y - status_rect_.w + status_rect_.y), ImGuiCond_Always);
    ImGui::Begin("Controls", nullptr, ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse);
    const ImVec2 pos = ImGui::GetWindowPos(), size = ImGui::GetWindowSize();
    controls_rect_ = ImVec4(pos.x, pos.y, pos.x + size.x, pos.y + size.y);
    run_controls(in);
    param_controls(in);
    time_step_controls(in);
    view_controls();
    record_controls();
    ImGui::End();
}

void GuiApp::scene_menu(const EngineInfo& in) {
    // The scene files beside the first (the lab and paper scenes one menu away); choosing one
    // loads it with its own values and fills it (or loads its settled bed from the cache).
    if (scenes_.empty()) return;
    const std::string current = std::filesystem::path(in.scene).stem().string();
    ImGui::SetNextItemWidth(220 * s_);
    if (ImGui::BeginCombo("scene", current.c_str())) {
        for (const auto& c : scenes_) {
            if (ImGui::Selectable(c.stem.c_str(), c.stem == current) && c.stem != current) {
                if (const std::string e = scene(c.path); !e.empty()) message(e, true);
            }
            if (ImGui::IsItemHovered()) ImGui::SetTooltip("%s", c.description.c_str());
        }
        ImGui::EndCombo();
    }
}

void GuiApp::run_controls(const EngineInfo& in) {
    scene_menu(in);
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
}

void GuiApp::param_controls(const EngineInfo& in) {
    static const auto sections = control_sections();
    for (const auto& [title, specs] : sections) {
        const bool hopper_only = std::any_of(specs.begin(), specs.end(), [](const auto* s) { return s->gui.hopper_only; });
        if (hopper_only && !in.hopper) continue;
        if (!ImGui::CollapsingHeader(title.c_str(), ImGuiTreeNodeFlags_DefaultOpen)) continue;
        for (const auto* spec : specs) param_widget(*spec, in);
    }
}

/// One record's widget: a slider for a real, an input for an integer, the downward component
/// of a vector (gravity); committed when the edit ends.
void GuiApp::param_widget(const hopper::ParamSpec& spec, const EngineInfo& info) {
    const hopper::ParamWidget& g = spec.gui;
    std::string key = spec.key;
    if (const auto star = key.find('*'); star != std::string::npos) {
        if (ui_scene_.material_order.empty()) return;
        key.replace(star, 1, ui_scene_.material_order.front());  // the scene's first material
    }
    std::string slot;
    hopper::find_param(key, &slot);
    const auto value = spec.read(ui_scene_, slot);
    if (!value) return;
    ImGui::PushID(key.c_str());
    const bool live = is_live_key(key);
    const bool pending = std::find(info.pending_refill.begin(), info.pending_refill.end(), key) != info.pending_refill.end();
    double lo = g.lo, hi = g.hi;
    if (spec.type != hopper::ParamType::vec3) {
        lo = std::max(lo, spec.lo);
        hi = std::min(hi, spec.hi);
        if (spec.lo_open && lo <= spec.lo) lo = spec.lo + (g.log_scale ? spec.lo * 1e-6 + 1e-300 : 1e-6 * (hi - lo));
    }
    const std::string label = widget_label(spec);
    bool edited = false;
    std::string text;
    ImGui::SetNextItemWidth(150 * s_);
    if (spec.type == hopper::ParamType::real || spec.type == hopper::ParamType::vec3) {
        const hopper::Vec3* vec = std::get_if<hopper::Vec3>(&*value);
        double v = (vec ? -vec->z() : std::get<double>(*value)) * g.display;
        double vlo = lo * g.display, vhi = hi * g.display;
        ImGui::SliderScalar(label.c_str(), ImGuiDataType_Double, &v, &vlo, &vhi, g.format.c_str(),
                            g.log_scale ? ImGuiSliderFlags_Logarithmic : ImGuiSliderFlags_None);
        if (ImGui::IsItemDeactivatedAfterEdit()) {
            edited = true;
            v /= g.display;
            text = vec ? "[" + fmt("%.9g", vec->x()) + ", " + fmt("%.9g", vec->y()) + ", " + fmt("%.9g", -v) + "]" : fmt("%.9g", v);
        }
    } else if (spec.type == hopper::ParamType::integer) {
        long long v = std::get<long long>(*value);
        const long long step = g.step;
        ImGui::InputScalar(label.c_str(), ImGuiDataType_S64, &v, &step, nullptr, "%lld");
        if (ImGui::IsItemDeactivatedAfterEdit()) {
            edited = true;
            v = std::clamp<long long>(v, (long long)lo, (long long)hi);
            text = std::to_string(v);
        }
    }
    if (ImGui::IsItemHovered())
        ImGui::SetTooltip("%s\nkey: %s  (unit: %s)\nallowed: %s\n%s", spec.help.c_str(), key.c_str(), spec.unit.c_str(),
                          spec.range_text().c_str(), live ? "applies live, between two steps" : "takes effect at the next refill (R)");
    if (pending) {
        ImGui::SameLine();
        ImGui::TextColored(ImVec4(1.0f, 0.75f, 0.3f, 1.0f), "R");
        if (ImGui::IsItemHovered()) ImGui::SetTooltip("changed: refill (R) to apply");
    }
    if (edited) commit(key, text);
    ImGui::PopID();
}

void GuiApp::time_step_controls(const EngineInfo& in) {
    if (!ImGui::CollapsingHeader("Time step", ImGuiTreeNodeFlags_DefaultOpen)) return;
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
    accuracy_estimate(dt);
}

/// The estimated cost in accuracy of these settings, from the measured ladder.
void GuiApp::accuracy_estimate(const hopper::TimeStepInfo& dt) {
    if (ladder_.empty()) return;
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
    if (scatter_rate > 0) ImGui::TextDisabled("  one fill's scatter: rate %.0f %%, bulk %.1f %%", 100 * scatter_rate, 100 * scatter_bulk);
}

void GuiApp::view_controls() {
    if (!ImGui::CollapsingHeader("View and colour", ImGuiTreeNodeFlags_DefaultOpen)) return;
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

void GuiApp::record_controls() {
    if (!ImGui::CollapsingHeader("Record")) return;
    if (ImGui::Button("Screenshot (S)")) recorder_.screenshot("");
    ImGui::SameLine();
    if (!recorder_.recording()) {
        if (ImGui::Button("Record movie")) {
            const auto sz = ctx_->size();
            recorder_.start_movie("", sz.width, sz.height, movie_fps());
        }
    } else if (ImGui::Button("Stop recording")) {
        recorder_.stop_movie();
    }
}

}  // namespace hopperapp
