// `hopperdem sweep`: a study's cases run one after another (or shared between MPI ranks), each
// in its own directory, skipped when finished and resumed when interrupted; the study's table
// collected from whatever has finished (docs/sweep.md).
#include "sweep_command.h"

#include "figures.h"
#include "sweep_study.h"

#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <thread>

extern char** environ;

namespace hopperapp {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

enum class State { waiting, running, interrupted, done, failed };

const char* state_name(State s) {
    switch (s) {
        case State::waiting: return "waiting";
        case State::running: return "running";
        case State::interrupted: return "interrupted";
        case State::done: return "done";
        case State::failed: return "failed";
    }
    return "";
}

struct CaseInfo {
    State state = State::waiting;
    double fraction = 0, eta = -1;
    std::string what;
};

std::optional<json> read_json(const fs::path& p) {
    std::ifstream in(p);
    if (!in) return std::nullopt;
    try {
        return json::parse(in);
    } catch (const json::exception&) {
        return std::nullopt;  // a file being replaced, or torn: treated as absent
    }
}

double unix_now() {
    return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

/// A case's state from its directory: summary.json (done or failed), a fresh progress.json
/// newer than any summary (running: updated in the last minute), a checkpoint (interrupted:
/// the summary of an interrupted run says so, and a resume continues from the checkpoint),
/// else waiting.
CaseInfo inspect(const fs::path& dir) {
    CaseInfo c;
    std::error_code ec;
    const auto summary_time = fs::last_write_time(dir / "summary.json", ec);
    const bool has_summary = !ec;
    if (auto s = read_json(dir / "summary.json")) {
        const std::string st = s->value("status", "");
        if (st == "completed") {
            c.state = State::done;
            c.fraction = 1;
            return c;
        }
        if (st == "diverged" || st == "failed") {
            c.state = State::failed;
            c.what = "diverged";
            return c;
        }
    }
    if (auto p = read_json(dir / "progress.json")) {
        c.fraction = p->value("fraction", 0.0);
        c.eta = p->value("eta_s", -1.0);
        char w[96];
        std::snprintf(w, sizeof w, "%s t = %.3f s, %zu particles", p->value("phase", std::string("?")).c_str(),
                      p->value("sim_time_s", 0.0), p->value("particles", std::size_t(0)));
        c.what = w;
        const auto progress_time = fs::last_write_time(dir / "progress.json", ec);
        const bool newer = !has_summary || (!ec && progress_time > summary_time);
        if (newer && unix_now() - p->value("unix_time", 0.0) < 60) {
            c.state = State::running;
            return c;
        }
    }
    if (fs::exists(dir / "checkpoint.h5")) c.state = State::interrupted;
    else if (fs::exists(dir)) c.what = "started, no checkpoint yet: starts again";
    return c;
}

std::string hms(double s) {
    if (s < 0) return "-";
    char b[32];
    std::snprintf(b, sizeof b, "%d:%02d:%02d", int(s / 3600), int(s / 60) % 60, int(s) % 60);
    return b;
}

void print_status(const Study& st, const fs::path& out) {
    std::printf("study %s (%s): %zu cases in %s\n", st.name.c_str(), st.file.c_str(), st.cases.size(), out.c_str());
    std::size_t w = 4;
    for (const auto& c : st.cases) w = std::max(w, c.name.size());
    std::printf("  %-4s %-*s %-12s %8s %10s  %s\n", "#", int(w), "case", "state", "progress", "ETA", "");
    for (std::size_t k = 0; k < st.cases.size(); ++k) {
        const auto c = inspect(out / st.cases[k].name);
        std::printf("  %-4zu %-*s %-12s %7.1f%% %10s  %s\n", k, int(w), st.cases[k].name.c_str(), state_name(c.state), 100 * c.fraction,
                    c.state == State::running ? hms(c.eta).c_str() : "-", c.what.c_str());
    }
    std::fflush(stdout);
}

// ---- running a case -------------------------------------------------------------------------

volatile std::sig_atomic_t g_stop = 0;
volatile pid_t g_child = 0;

void on_signal(int s) {
    g_stop = s;
    if (g_child > 0) kill(g_child, s);  // the case writes its checkpoint and stops
}

struct SignalForward {
    struct sigaction old_int {}, old_term {};
    SignalForward() {
        struct sigaction sa {};
        sa.sa_handler = on_signal;
        sigemptyset(&sa.sa_mask);
        sigaction(SIGINT, &sa, &old_int);
        sigaction(SIGTERM, &sa, &old_term);
    }
    ~SignalForward() {
        sigaction(SIGINT, &old_int, nullptr);
        sigaction(SIGTERM, &old_term, nullptr);
    }
};

/// Runs `hopperdem run` for the case in a child process (this same binary), its output
/// appended to `log`. Returns its exit code (128 + signal when killed), -1 if it cannot start.
int run_case(const SweepCase& c, const fs::path& dir, const fs::path& log, int threads, bool resume) {
    std::vector<std::string> args = {"hopperdem", "run"};
    if (resume) {
        args.insert(args.end(), {"--resume", dir.string()});
    } else {
        args.insert(args.end(), {c.scene, "--out", dir.string()});
        for (const auto& s : c.sets) args.insert(args.end(), {"--set", s});
    }
    if (threads >= 0) args.insert(args.end(), {"--threads", std::to_string(threads)});
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    pid_t pid = 0;
    const int err = posix_spawn(&pid, "/proc/self/exe", &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (err != 0) return -1;
    g_child = pid;
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    g_child = 0;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

/// This process's rank and the number of ranks: Open MPI's, PMI's (MPICH, Slurm's srun) or 0 of 1.
std::pair<int, int> mpi_rank() {
    for (auto [r, n] : {std::pair{"OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE"}, std::pair{"PMI_RANK", "PMI_SIZE"},
                        std::pair{"PMIX_RANK", "OMPI_COMM_WORLD_SIZE"}})
        if (const char* rs = std::getenv(r))
            if (const char* ns = std::getenv(n)) {
                const int rank = std::atoi(rs), size = std::atoi(ns);
                if (size > 0 && rank >= 0 && rank < size) return {rank, size};
            }
    return {0, 1};
}

/// Rank 0 waits for the other ranks' cases: until each is done or failed, or none has shown
/// progress for ten looks a second apart (a rank that stopped: its cases stay unfinished).
void wait_for_others(const Study& st, const fs::path& out) {
    int idle = 0;
    while (!g_stop) {
        bool all_final = true, any_running = false;
        for (const auto& c : st.cases) {
            const State s = inspect(out / c.name).state;
            all_final &= s == State::done || s == State::failed;
            any_running |= s == State::running;
        }
        if (all_final) return;
        idle = any_running ? 0 : idle + 1;
        if (idle >= 10) {
            std::printf("sweep: some cases are unfinished and none is running: collecting what has finished\n");
            return;
        }
        std::this_thread::sleep_for(std::chrono::seconds(1));
    }
}

// ---- the study's table ------------------------------------------------------------------------

/// A number at a JSON pointer of a summary, or nothing.
std::optional<double> num(const json& j, const std::string& ptr) {
    const json::json_pointer p(ptr);
    if (!j.contains(p) || !j.at(p).is_number()) return std::nullopt;
    return j.at(p).get<double>();
}

/// The rate against the realised sigma/mu beside the correlations (with d32; Beverloo also
/// with the number mean): OUT/figures/rate_vs_width.svg and .png.
void rate_figure(const Study& st, const fs::path& out) {
    struct Row {
        double cv, rate;
        std::vector<double> pred;
    };
    static const std::pair<const char*, const char*> forms[] = {
        {"Beverloo, number mean", "/correlations/beverloo/number_mean/rate_kg_s"},
        {"Beverloo, d_{32}", "/correlations/beverloo/sauter_d32/rate_kg_s"},
        {"Rose & Tanaka, d_{32}", "/correlations/rose_tanaka/sauter_d32/rate_kg_s"},
        {"Fowler & Glastonbury, d_{32}", "/correlations/fowler_glastonbury/sauter_d32/rate_kg_s"},
        {"Mankoc et al., d_{32}", "/correlations/mankoc/sauter_d32/rate_kg_s"}};
    std::vector<Row> rows;
    for (const auto& c : st.cases) {
        if (inspect(out / c.name).state != State::done) continue;
        const auto s = read_json(out / c.name / "summary.json");
        if (!s) continue;
        const auto cv = num(*s, "/psd/sigma_over_mu"), rate = num(*s, "/discharge_rate_kg_s");
        if (!cv || !rate) continue;
        Row r{*cv, *rate, {}};
        for (const auto& f : forms) r.pred.push_back(num(*s, f.second).value_or(0));
        rows.push_back(std::move(r));
    }
    if (rows.empty()) return;
    std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.cv < b.cv; });
    fig::Series sim{"simulated (fit 20-80 %)", {}, {}, {}, "points", "#000000"};
    std::vector<fig::Series> series;
    const char* colours[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#d62728"};
    for (std::size_t k = 0; k < std::size(forms); ++k) series.push_back({forms[k].first, {}, {}, {}, "linespoints", colours[k]});
    for (const auto& r : rows) {
        sim.x.push_back(r.cv);
        sim.y.push_back(r.rate);
        for (std::size_t k = 0; k < r.pred.size(); ++k) {
            series[k].x.push_back(r.cv);
            series[k].y.push_back(r.pred[k]);
        }
    }
    series.push_back(sim);
    std::string err;
    if (!fig::write_figure(out / "figures" / "rate_vs_width",
                           {{"Discharge rate against the PSD width: " + st.name, "{/Symbol s}/{/Symbol m} (realised, by number)",
                             "discharge rate (kg/s)", series}},
                           err, 900, 600))
        std::fprintf(stderr, "sweep: no rate figure: %s\n", err.c_str());
}

/// The seed's highlights (ii) to (iv), and (i) through the correlations' errors, across the
/// finished cases in the order of their realised sigma/mu: each quantity's value per case (from
/// OUT/<case>/analysis/analysis.json, written by the run's `output.analyze`, and summary.json),
/// its change from the narrowest to the widest, how many of the steps between neighbouring
/// widths go the way the seed states, and the verdict. Appended to study.md; OUT/highlights.csv.
std::string highlights(const Study& st, const fs::path& out) {
    struct Q {
        const char* label;
        bool summary;           // from summary.json, else analysis/analysis.json
        const char* ptr;
        int dec;
        int seed_sign;          // +1: the seed says it grows with the width, -1: falls
        bool absolute_change;   // the change as a difference (degrees, percentage points), else in %
        bool magnitude;         // the trend of |value| (a correlation's error: over or under)
        const char* highlight;  // the seed's highlight it tests
        int panel = 0;          // in the figure: 1 the mass-weighted panel, 2 the number-weighted one
        const char* title = nullptr;
        const char* colour = nullptr;
    };
    static const Q qs[] = {
        {"discharge rate (kg/s)", true, "/discharge_rate_kg_s", 4, -1, false, false, "(ii) the rate falls", 1, "discharge rate", "#000000"},
        {"Beverloo error, number mean (%)", true, "/correlations/beverloo/number_mean/error_percent", 1, +1, true, true, "(i)"},
        {"Beverloo error, d50 by mass (%)", true, "/correlations/beverloo/mass_median/error_percent", 1, +1, true, true, "(i)"},
        {"Beverloo error, d32 (%)", true, "/correlations/beverloo/sauter_d32/error_percent", 1, +1, true, true, "(i)"},
        {"Rose-Tanaka error, d32 (%)", true, "/correlations/rose_tanaka/sauter_d32/error_percent", 1, +1, true, true, "(i)"},
        {"Fowler-Glastonbury error, d32 (%)", true, "/correlations/fowler_glastonbury/sauter_d32/error_percent", 1, +1, true, true, "(i)"},
        {"Mankoc error, d32 (%)", true, "/correlations/mankoc/sauter_d32/error_percent", 1, +1, true, true, "(i)"},
        {"velocity angle from the downward vertical, mass-weighted (deg)", false, "/angle_particles_deg", 2, +1, true, false, "(ii)", 2, "velocity angle (mass-weighted)", "#8c564b"},
        {"the same of the binned mean vectors (deg)", false, "/angle_map_deg", 2, +1, true, false, "(ii)"},
        {"mean |v_r|, by mass (m/s)", false, "/mean_abs_vr_m_s", 5, +1, false, false, "(iii)", 1, "|v_r| by mass", "#1f77b4"},
        {"mean |v_r|, by number (m/s)", false, "/number_mean_abs_vr_m_s", 5, +1, false, false, "(iii)", 2, "|v_r| by number", "#1f77b4"},
        {"mean |w_r|, by mass (rad/s)", false, "/mean_abs_wr_rad_s", 3, +1, false, false, "(iii)", 1, "|w_r| by mass", "#ff7f0e"},
        {"mean |w_r|, by number (rad/s)", false, "/number_mean_abs_wr_rad_s", 3, +1, false, false, "(iii)", 2, "|w_r| by number", "#ff7f0e"},
        {"mean |w_z|, by mass (rad/s)", false, "/mean_abs_wz_rad_s", 3, +1, false, false, "(iii)", 1, "|w_z| by mass", "#2ca02c"},
        {"mean |w_z|, by number (rad/s)", false, "/number_mean_abs_wz_rad_s", 3, +1, false, false, "(iii)", 2, "|w_z| by number", "#2ca02c"},
        {"collision force, mean (N)", false, "/force_mean_N", 4, +1, false, false, "(iv)", 1, "collision force, mean", "#d62728"},
        {"collision force, 90th percentile (N)", false, "/force_p90_N", 4, +1, false, false, "(iv)"},
        {"fluctuation of the radial force profile at the cone height (N)", false, "/profile_fluctuation_N", 4, +1, false, false, "(iv)", 1, "force profile fluctuation", "#9467bd"},
    };
    struct Case {
        std::string name;
        double cv;
        json summary, analysis;
    };
    std::vector<Case> cs;
    for (const auto& c : st.cases) {
        if (inspect(out / c.name).state != State::done) continue;
        auto s = read_json(out / c.name / "summary.json");
        if (!s) continue;
        auto a = read_json(out / c.name / "analysis" / "analysis.json");
        cs.push_back({c.name, num(*s, "/psd/sigma_over_mu").value_or(0), *s, a ? *a : json::object()});
    }
    if (cs.size() < 2) return {};
    std::stable_sort(cs.begin(), cs.end(), [](const Case& a, const Case& b) { return a.cv < b.cv; });
    std::ostringstream md, csv;
    md << "\n## The seed's highlights across the finished widths\n\n"
          "Each quantity per case (the analysis window: the first half of the discharge by mass), its change from the "
          "narrowest to the widest PSD, the steps between neighbouring widths that go the way the seed states, and the "
          "verdict: **holds** when every step does, **holds overall** when the change does, **does not hold** when it goes "
          "the other way. For the correlations (i) the steps and the change are those of the error's size.\n\n| quantity | highlight |";
    csv << "quantity,highlight";
    for (const auto& c : cs) {
        char h[96];
        std::snprintf(h, sizeof h, " %s (sigma/mu %.2f) |", c.name.c_str(), c.cv);
        md << h;
        csv << "," << c.name;
    }
    md << " change | steps the seed's way | verdict |\n|---|---|";
    for (std::size_t k = 0; k < cs.size(); ++k) md << "---|";
    md << "---|---|---|\n";
    csv << ",change,steps_seed_way,steps,verdict\n";
    for (const auto& q : qs) {
        std::vector<std::optional<double>> v;
        for (const auto& c : cs) v.push_back(num(q.summary ? c.summary : c.analysis, q.ptr));
        std::string label;  // a | of the label escaped for the Markdown table
        for (const char* c = q.label; *c; ++c) {
            if (*c == '|') label += '\\';
            label += *c;
        }
        md << "| " << label << " | " << q.highlight << " |";
        csv << "\"" << q.label << "\"," << q.highlight;
        for (const auto& x : v) {
            char b[48] = "";
            if (x) std::snprintf(b, sizeof b, "%.*f", q.dec, *x);
            md << " " << b << " |";
            csv << "," << b;
        }
        // The change and the steps over the cases that have the quantity.
        std::vector<double> have;
        for (const auto& x : v)
            if (x) have.push_back(q.magnitude ? std::abs(*x) : *x);
        std::string change, steps, verdict;
        if (have.size() >= 2) {
            const double first = have.front(), last = have.back();
            char b[64];
            if (q.absolute_change) std::snprintf(b, sizeof b, "%+.*f", q.dec, last - first);
            else if (first != 0) std::snprintf(b, sizeof b, "%+.1f %%", 100 * (last - first) / std::abs(first));
            else std::snprintf(b, sizeof b, "n/a");
            change = b;
            int way = 0;
            for (std::size_t k = 1; k < have.size(); ++k) way += (have[k] - have[k - 1]) * q.seed_sign > 0;
            const int n = int(have.size()) - 1;
            steps = std::to_string(way) + " of " + std::to_string(n);
            const double d = (last - first) * q.seed_sign;
            verdict = way == n ? "holds" : d > 0 ? "holds overall" : "does not hold";
        }
        md << " " << change << " | " << steps << " | " << verdict << " |\n";
        csv << ",\"" << change << "\",\"" << steps << "\"," << verdict << "\n";
    }
    std::ofstream(out / "highlights.csv") << csv.str();
    // The quantities with a panel, each relative to the narrowest width's:
    // OUT/figures/highlights_vs_width.
    fig::Panel panels[2] = {{"The seed's highlights against the PSD width: rate and mass-weighted measures", "", "", {}, false},
                            {"Number-weighted measures (the many small spheres)", "", "", {}, false}};
    for (auto& p : panels) {
        p.xlabel = "{/Symbol s}/{/Symbol m} (realised, by number)";
        p.ylabel = "relative to the narrowest width";
    }
    for (const auto& q : qs) {
        if (q.panel == 0) continue;
        fig::Series se{q.title, {}, {}, {}, "linespoints", q.colour};
        std::optional<double> ref;
        for (const auto& c : cs)
            if (auto v = num(q.summary ? c.summary : c.analysis, q.ptr)) {
                if (!ref) ref = *v;
                if (*ref == 0) break;
                se.x.push_back(c.cv);
                se.y.push_back(*v / *ref);
            }
        if (se.x.size() >= 2) panels[q.panel - 1].series.push_back(std::move(se));
    }
    std::string err;
    if (!fig::write_figure(out / "figures" / "highlights_vs_width",
                           {panels[0], panels[1]},
                           err, 900, 900))
        std::fprintf(stderr, "sweep: no highlights figure: %s\n", err.c_str());
    return md.str();
}

int collect(const Study& st, const fs::path& out) {
    // (header, pointer into summary.json, scale, decimals)
    struct Col {
        const char* head;
        const char* ptr;
        double scale;
        int dec;
    };
    static const Col cols[] = {
        {"particles", "/particles_filled", 1, 0},          {"bed height (m)", "/bed_height_m", 1, 4},
        {"packing", "/packing_fraction", 1, 4},            {"bulk density (kg/m^3)", "/bulk_density_kg_m3", 1, 1},
        {"mean d (mm)", "/psd/mean_m", 1e3, 3},            {"sigma/mu", "/psd/sigma_over_mu", 1, 3},
        {"d50 mass (mm)", "/psd/d50_mass_m", 1e3, 3},      {"d32 (mm)", "/psd/d32_m", 1e3, 3},
        {"rate (kg/s)", "/discharge_rate_kg_s", 1, 4},     {"fit from (s)", "/fit_window/t_start_s", 1, 3},
        {"fit to (s)", "/fit_window/t_end_s", 1, 3},       {"R^2", "/r2", 1, 4},
        {"Beverloo mean (%)", "/correlations/beverloo/number_mean/error_percent", 1, 1},
        {"Beverloo d50m (%)", "/correlations/beverloo/mass_median/error_percent", 1, 1},
        {"Beverloo d32 (%)", "/correlations/beverloo/sauter_d32/error_percent", 1, 1},
        {"Rose-Tanaka d32 (%)", "/correlations/rose_tanaka/sauter_d32/error_percent", 1, 1},
        {"Fowler-Glastonbury d32 (%)", "/correlations/fowler_glastonbury/sauter_d32/error_percent", 1, 1},
        {"Mankoc d32 (%)", "/correlations/mankoc/sauter_d32/error_percent", 1, 1},
        {"fill (s simulated)", "/fill_time_s", 1, 3},      {"wall (s)", "/wall_time_s", 1, 0},
    };
    std::ostringstream csv, md;
    csv << "case,status,end";
    md << "| case | status | end |";
    for (const auto& c : cols) {
        csv << "," << c.head;
        md << " " << c.head << " |";
    }
    csv << "\n";
    md << "\n|---|---|---|";
    for (std::size_t k = 0; k < std::size(cols); ++k) md << "---|";
    md << "\n";
    std::size_t finished = 0;
    for (const auto& c : st.cases) {
        const auto info = inspect(out / c.name);
        csv << c.name << "," << state_name(info.state);
        md << "| " << c.name << " | " << state_name(info.state) << " |";
        const auto s = info.state == State::done ? read_json(out / c.name / "summary.json") : std::nullopt;
        finished += s.has_value();
        const std::string end = s ? s->value("discharge_end", std::string()) : std::string();
        csv << "," << end;
        md << " " << end << " |";
        for (const auto& col : cols) {
            std::string cell;
            if (s)
                if (auto v = num(*s, col.ptr)) {
                    char b[48];
                    std::snprintf(b, sizeof b, "%.*f", col.dec, *v * col.scale);
                    cell = b;
                }
            csv << "," << cell;
            md << " " << cell << " |";
        }
        csv << "\n";
        md << "\n";
    }
    std::ofstream(out / "study.csv") << csv.str();
    rate_figure(st, out);
    const std::string hl = highlights(st, out);
    std::ofstream(out / "study.md") << "# Study " << st.name << "\n\n" << st.description << "\n\n" << md.str() << hl;
    std::printf("%s%s\nsweep: %zu of %zu cases finished; table in %s and %s\n", md.str().c_str(), hl.c_str(), finished, st.cases.size(),
                (out / "study.md").c_str(), (out / "study.csv").c_str());
    return 0;
}

/// The cases this process runs: --case K, else its rank's share (k mod N).
std::optional<std::vector<std::size_t>> my_cases(const Study& st, const SweepOptions& opt, int rank, int size) {
    std::vector<std::size_t> mine;
    if (!opt.only_case.empty()) {
        for (std::size_t k = 0; k < st.cases.size(); ++k)
            if (st.cases[k].name == opt.only_case || std::to_string(k) == opt.only_case) mine.push_back(k);
        if (mine.empty()) {
            std::fprintf(stderr, "error: --case %s: no such case; the study's cases are 0 to %zu:", opt.only_case.c_str(),
                         st.cases.size() - 1);
            for (const auto& c : st.cases) std::fprintf(stderr, " %s", c.name.c_str());
            std::fprintf(stderr, "\n");
            return std::nullopt;
        }
        return mine;
    }
    for (std::size_t k = 0; k < st.cases.size(); ++k)
        if (int(k % std::size_t(size)) == rank) mine.push_back(k);
    return mine;
}

/// One case: skipped when finished, failed or running elsewhere; resumed from its checkpoint;
/// else run from the start. Returns false when it ran and did not finish.
bool sweep_case(const Study& st, std::size_t k, const fs::path& out, int threads, int rank, int size) {
    const SweepCase& c = st.cases[k];
    const fs::path dir = out / c.name, log = out / "logs" / (c.name + ".log");
    const CaseInfo info = inspect(dir);
    const std::string tag_s = size > 1 ? "sweep (rank " + std::to_string(rank) + " of " + std::to_string(size) + ")" : "sweep";
    const char* tag = tag_s.c_str();
    if (info.state == State::done) {
        std::printf("%s: case %zu %s: done, skipped\n", tag, k, c.name.c_str());
        return true;
    }
    if (info.state == State::failed) {
        std::printf("%s: case %zu %s: failed earlier (%s; %s): remove %s to run it again\n", tag, k, c.name.c_str(), info.what.c_str(),
                    log.c_str(), dir.c_str());
        return false;
    }
    if (info.state == State::running) {
        std::printf("%s: case %zu %s: running elsewhere (%s), skipped\n", tag, k, c.name.c_str(), info.what.c_str());
        return true;
    }
    const bool resume = info.state == State::interrupted;
    std::error_code ec;
    if (!resume && fs::exists(dir)) fs::remove_all(dir, ec);  // a start that wrote no checkpoint
    std::printf("%s: case %zu %s: %s (log %s)\n", tag, k, c.name.c_str(), resume ? "resuming from its checkpoint" : "starting",
                log.c_str());
    std::fflush(stdout);
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = run_case(c, dir, log, threads, resume);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%s: case %zu %s: exit %d after %s (%s)\n", tag, k, c.name.c_str(), rc, hms(wall).c_str(),
                state_name(inspect(dir).state));
    std::fflush(stdout);
    return rc == 0;
}

}  // namespace

int sweep_command(const SweepOptions& opt) {
    auto loaded = load_study(opt.study);
    if (auto* err = std::get_if<std::string>(&loaded)) {
        std::fprintf(stderr, "error: %s\n", err->c_str());
        return 2;
    }
    const Study& st = std::get<Study>(loaded);
    const fs::path out = opt.out.empty() ? fs::path("runs") / st.name : fs::path(opt.out);
    const int threads = opt.threads >= 0 ? opt.threads : st.threads;
    if (opt.status) {
        print_status(st, out);
        return 0;
    }
    if (opt.collect) return collect(st, out);
    const auto [rank, size] = mpi_rank();
    const auto mine = my_cases(st, opt, rank, size);
    if (!mine) return 2;
    std::error_code ec;
    fs::create_directories(out / "logs", ec);
    if (ec) {
        std::fprintf(stderr, "error: cannot create %s: %s\n", (out / "logs").c_str(), ec.message().c_str());
        return 2;
    }
    if (rank == 0) {
        // The resolved cases, for the record (and for a reader of the study's folder).
        json j = {{"study", st.name}, {"file", st.file}, {"threads", threads}, {"ranks", size}};
        for (const auto& c : st.cases) j["cases"].push_back({{"name", c.name}, {"scene", c.scene}, {"set", c.sets}});
        std::ofstream(out / "study.json") << j.dump(2) << "\n";
        print_status(st, out);
    }
    SignalForward forward;
    bool ok = true;
    for (std::size_t k : *mine) {
        if (g_stop) break;
        ok &= sweep_case(st, k, out, threads, rank, size);
    }
    if (g_stop) {
        std::printf("sweep: stopped by signal %d; run the same command again to resume\n", int(g_stop));
        print_status(st, out);
        return 128 + int(g_stop);
    }
    if (rank == 0 && opt.only_case.empty()) {
        if (size > 1) wait_for_others(st, out);
        collect(st, out);
    }
    return ok ? 0 : 1;
}

}  // namespace hopperapp
