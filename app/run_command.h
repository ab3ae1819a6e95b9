#pragma once

#include <string>
#include <vector>

namespace hopperapp {

struct RunOptions {
    std::string scene;
    std::vector<std::string> sets;
    std::string out;
    int threads = -1;                 ///< -1: the scene's
    std::vector<unsigned> trace;      ///< particle ids
    bool quiet = false;
    bool overwrite = false;           ///< --out holds an earlier run: remove its files first (else refused)
    std::string resume;               ///< run directory to continue from its checkpoint.h5
    std::string bed;                  ///< start from this settled bed (a checkpoint: --save-bed, the bed cache)
    std::string save_bed;             ///< write the settled bed to this file when it settles
    bool bed_cache = false;           ///< load the settled bed from the bed cache, or store it there
    std::string bed_cache_dir;        ///< the cache's directory ("": BedCache::default_dir())
};

/// `hopperdem run`: returns the process exit code.
int run_scene(const RunOptions& opt);

}  // namespace hopperapp
