// The run's output files beside summary.json: run.h5 (+ run.xdmf), the VTK collection and the
// checkpoints. The engine thread only copies (take_frame, Simulation/HopperRun::save) and
// queues; a writer thread compresses and writes, in order, so that writing never stalls the
// engine longer than the copy.
#pragma once

#include "hopper/archive.h"
#include "hopper/io/frame.h"
#include "hopper/io/h5.h"
#include "hopper/io/vtk.h"
#include "hopper/walls.h"

#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <variant>
#include <vector>

namespace hopperapp {

namespace fs = std::filesystem;

class RunOutput {
public:
    struct Options {
        fs::path dir;
        bool snapshots = true;
        bool vtk = true;
        hopper::io::RunMeta meta;
        std::vector<hopper::Wall> walls;
        bool resume = false;
        double resume_time = 0;  ///< resume: snapshots after this time are written again
    };
    ~RunOutput();

    /// Creates (or, on resume, reopens) run.h5, writes walls.vtp, starts the writer thread.
    bool start(const Options& opt, std::string& err);
    /// Queues a snapshot (numbered here) / a checkpoint; called from the engine thread.
    void push_snapshot(hopper::io::SnapshotFrame&& f);
    void push_checkpoint(hopper::Archive&& ar);
    /// Waits for the queue to drain, writes the tables and closes run.h5. False on any write error.
    bool finish(const std::vector<std::pair<std::string, std::vector<std::pair<std::string, std::vector<double>>>>>& tables,
                const std::map<std::string, std::map<std::string, double>>& attributes, std::string& err);

    std::size_t snapshots_written() const { return next_index_; }
    /// The writer has failed (a write error or an exception in it): the run stops, finish()
    /// returns the cause. Read by the engine thread between steps.
    bool failed() const { return failed_.load(std::memory_order_relaxed); }
    double copy_seconds = 0;       ///< engine thread time spent copying and queueing (unit: s)
    double writer_seconds = 0;     ///< writer thread busy time (unit: s)
    std::size_t max_queue = 0;     ///< deepest the queue got
    double checkpoint_seconds = 0; ///< writer time spent on checkpoints (unit: s)

private:
    using Job = std::variant<hopper::io::SnapshotFrame, hopper::Archive>;
    void loop();
    void write_snapshot(const hopper::io::SnapshotFrame& f);

    Options opt_;
    hopper::io::RunFile file_;
    std::vector<hopper::io::PvdEntry> pvd_;
    std::size_t next_index_ = 0;
    std::thread thread_;
    std::mutex mu_;
    std::condition_variable cv_;
    std::deque<Job> queue_;
    bool busy_ = false;
    bool stop_ = false;
    std::string error_;  ///< the first writer error (written by the writer thread, read after join)
    std::atomic<bool> failed_{false};
    long fault_job_ = -1;  ///< HOPPER_FAULT_WRITE=N: the writer's N-th job throws (the fault tests)
    long jobs_ = 0;
};

/// Bytes of the files under dir (recursively).
std::uintmax_t directory_bytes(const fs::path& dir);

/// The files an earlier `hopperdem run` left in `dir`, relative to it: those a run writes
/// (summary.json, the CSV tables, run.h5 and run.xdmf, checkpoint.h5, failure_state.csv,
/// particles.pvd, vtk/particles_NNNNNN.vtp and vtk/walls.vtp, analysis/'s files, and their
/// temporaries), in that order; never anything else.
std::vector<fs::path> earlier_run_files(const fs::path& dir);

}  // namespace hopperapp
