#pragma once

#include <string>
#include <vector>

namespace hopperapp {

struct BenchOptions {
    std::string scene = "assets/scenes/bench.toml";
    int threads = -1;
    long long steps = 15000;
    bool steps_given = false;       ///< --steps was given (the fill is timed to its end otherwise)
    /// "discharge" (the settled bed, cached) or "fill" (placement, fill and settling, never cached).
    std::string phase = "discharge";
    std::string json;
    std::vector<std::string> sets;  ///< scene overrides, as for run
    /// Also time each optional part on and off on the same flow: blocks of steps of each
    /// variant in turn (rolling friction off, tangential force off, force recording on), and
    /// the energy guard's look.
    bool parts = false;
    /// Directory of cached settled beds ("" : always fill); --refill ignores and rewrites the cache.
    std::string cache_dir = "runs/bed-cache";  // main sets hopper::io::BedCache::default_dir()
    bool refill = false;
    /// Write the settled bed and the hopper for a peer code (LIGGGHTS) into this directory and
    /// exit without timing ("": time as usual; app/peer_export.h).
    std::string export_peer;
};

/// `hopperdem bench`: fills and settles the scene untimed, then times `steps` steps of
/// discharge. Returns the exit code.
int bench_scene(const BenchOptions& opt);

}  // namespace hopperapp
