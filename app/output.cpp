#include "output.h"

#include "hopper/io/vtk.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <regex>
#include <stdexcept>

namespace hopperapp {

namespace {
using Clock = std::chrono::steady_clock;
std::string vtp_name(std::size_t index) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "vtk/particles_%06zu.vtp", index);
    return buf;
}
}  // namespace

RunOutput::~RunOutput() {
    {
        std::lock_guard<std::mutex> lk(mu_);
        stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
}

bool RunOutput::start(const Options& opt, std::string& err) {
    opt_ = opt;
    const fs::path h5 = opt.dir / "run.h5";
    bool reopened = false;
    if (opt.resume && fs::exists(h5)) {
        std::string why;
        reopened = file_.reopen(h5, opt.resume_time, why);
        if (!reopened) {
            // Cut short by a kill while it was written: keep it aside, start a fresh one.
            std::error_code ec;
            fs::rename(h5, opt.dir / "run.h5.damaged", ec);
            std::fprintf(stderr, "note: %s; kept as run.h5.damaged, the resumed run writes a new run.h5\n", why.c_str());
        }
    }
    if (!reopened && !file_.create(h5, opt.meta, err)) return false;
    for (const auto& s : file_.snapshots()) {
        pvd_.push_back({s.time, vtp_name(s.index)});
        next_index_ = std::max(next_index_, s.index + 1);
    }
    if (opt.vtk) {
        std::error_code ec;
        fs::create_directories(opt.dir / "vtk", ec);
        if (ec) { err = "cannot create " + (opt.dir / "vtk").string() + ": " + ec.message(); return false; }
        if (!hopper::io::write_walls_vtp(opt.dir / "vtk" / "walls.vtp", opt.walls, err)) return false;
    }
    if (const char* f = std::getenv("HOPPER_FAULT_WRITE")) fault_job_ = std::atol(f);
    thread_ = std::thread([this] { loop(); });
    return true;
}

void RunOutput::push_snapshot(hopper::io::SnapshotFrame&& f) {
    f.index = next_index_++;
    std::lock_guard<std::mutex> lk(mu_);
    queue_.emplace_back(std::move(f));
    max_queue = std::max(max_queue, queue_.size());
    cv_.notify_all();
}

void RunOutput::push_checkpoint(hopper::Archive&& ar) {
    std::lock_guard<std::mutex> lk(mu_);
    queue_.emplace_back(std::move(ar));
    max_queue = std::max(max_queue, queue_.size());
    cv_.notify_all();
}

void RunOutput::write_snapshot(const hopper::io::SnapshotFrame& f) {
    std::string err;
    bool ok = file_.write_snapshot(f, err);
    if (ok) ok = hopper::io::write_xdmf(opt_.dir / "run.xdmf", "run.h5", file_.snapshots(), err);
    if (ok && opt_.vtk) {
        const std::string name = vtp_name(f.index);
        ok = hopper::io::write_vtp(opt_.dir / name, f, err);
        if (ok) {
            pvd_.push_back({f.time, name});
            ok = hopper::io::write_pvd(opt_.dir / "particles.pvd", pvd_, "vtk/walls.vtp", err);
        }
    }
    if (!ok && error_.empty()) error_ = err;
}

void RunOutput::loop() {
    for (;;) {
        Job job;
        {
            std::unique_lock<std::mutex> lk(mu_);
            cv_.wait(lk, [&] { return stop_ || !queue_.empty(); });
            if (queue_.empty()) return;
            job = std::move(queue_.front());
            queue_.pop_front();
            busy_ = true;
        }
        const auto t0 = Clock::now();
        // Nothing thrown here may reach std::terminate (a full disk, memory): it becomes the
        // writer's error, the run stops at its next step with the cause (exit 1), and the jobs
        // after it (the checkpoint of the stop) are still tried.
        try {
            if (jobs_++ == fault_job_) throw std::runtime_error("a fault injected in the writer's job " + std::to_string(fault_job_) + " (HOPPER_FAULT_WRITE)");
            if (auto* f = std::get_if<hopper::io::SnapshotFrame>(&job)) {
                write_snapshot(*f);
            } else {
                std::string err;
                if (!hopper::io::write_checkpoint(std::get<hopper::Archive>(job), opt_.dir / "checkpoint.h5", err) && error_.empty())
                    error_ = err;
                checkpoint_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
            }
        } catch (const std::exception& e) {
            if (error_.empty()) error_ = std::string("the output writer failed: ") + e.what();
        }
        if (!error_.empty()) failed_.store(true, std::memory_order_relaxed);
        writer_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
        {
            std::lock_guard<std::mutex> lk(mu_);
            busy_ = false;
        }
        cv_.notify_all();
    }
}

bool RunOutput::finish(const std::vector<std::pair<std::string, std::vector<std::pair<std::string, std::vector<double>>>>>& tables,
                       const std::map<std::string, std::map<std::string, double>>& attributes, std::string& err) {
    {
        std::lock_guard<std::mutex> lk(mu_);
        stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    bool ok = error_.empty();
    if (!ok) err = error_;
    for (const auto& [group, cols] : tables)
        if (ok) ok = file_.write_table(group, cols, err);
    for (const auto& [group, attrs] : attributes)
        if (ok) ok = file_.write_attributes(group, attrs, err);
    file_.close();
    return ok;
}

std::uintmax_t directory_bytes(const fs::path& dir) {
    std::uintmax_t b = 0;
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
        if (it->is_regular_file(ec)) b += it->file_size(ec);
    return b;
}

std::vector<fs::path> earlier_run_files(const fs::path& dir) {
    static const char* const top[] = {"summary.json", "timeseries.csv", "discharge.csv", "trace.csv", "run.h5", "run.h5.damaged",
                                      "run.xdmf", "checkpoint.h5", "failure_state.csv", "particles.pvd"};
    static const char* const analysis[] = {"velocity_map.csv", "velocity_map.png", "time_series.csv", "time_series.png",
                                           "force_histogram.csv", "force_profile.csv", "forces.png", "analysis.json"};
    static const std::regex vtk_file(R"((particles_[0-9]{6}|walls)\.vtp)");
    std::vector<fs::path> found;
    std::error_code ec;
    auto add_if = [&](const fs::path& rel) {
        for (const fs::path& p : {rel, fs::path(rel.string() + ".tmp")})
            if (fs::is_regular_file(dir / p, ec)) found.push_back(p);
    };
    for (const char* n : top) add_if(n);
    for (const char* n : analysis) add_if(fs::path("analysis") / n);
    if (fs::is_directory(dir / "vtk", ec))
        for (const auto& e : fs::directory_iterator(dir / "vtk", ec)) {
            std::string name = e.path().filename().string();
            if (name.size() > 4 && name.compare(name.size() - 4, 4, ".tmp") == 0) name.resize(name.size() - 4);
            if (e.is_regular_file(ec) && std::regex_match(name, vtk_file)) found.push_back(fs::path("vtk") / e.path().filename());
        }
    return found;
}

}  // namespace hopperapp
