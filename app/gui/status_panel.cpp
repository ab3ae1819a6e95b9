// The status bar (time, particles, speed, frame rate, the last message) and the help window.
#include "gui/gui_app_impl.h"
#include "render/overlay.h"

#include <cstdio>

namespace hopperapp {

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
    // What limits the pace: the engine when it falls short of the target (or runs flat out),
    // else the target itself.
    const bool engine_bound = in.running && (in.speed <= 0 || in.realtime_factor < 0.95 * in.speed);
    char eta[64] = "";
    if (in.eta_s >= 0) {
        const int s = int(in.eta_s + 0.5);
        std::snprintf(eta, sizeof eta, "  |  %.0f %% out, ETA %d:%02d", 100 * in.progress, s / 60, s % 60);
    }
    ImGui::Text("t = %.4f s  |  %s particles  |  %.4g sim s per wall s (%s, %s)  |  %.0f ns per particle-step, %d threads  |  %.0f fps%s  |  %s",
                sn.time, thousands(in.particles).c_str(), in.realtime_factor, speed,
                in.running ? (engine_bound ? "engine-bound" : "paced") : "idle", in.ns_per_particle_step, in.threads, fps_, eta,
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

}  // namespace hopperapp
