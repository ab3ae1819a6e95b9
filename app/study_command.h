#pragma once

#include <string>
#include <vector>

namespace hopperapp {

struct StudyOptions {
    std::string kind;           ///< "error-vs-time"
    std::string scene;
    std::string out;
    int threads = -1;
    double bed_height = 0.06;   ///< the scene's fill.bed_height, for the shorter-bed rungs (unit: m)
    std::vector<std::string> sets;
    int first_seed = 1;                ///< simulation.seed of the first fill; the others follow
    int seeds = 3;                     ///< random fills of the reference: the scatter band, and the beds each rung discharges
    std::vector<std::string> groups;   ///< the ladder's groups to run (dt, youngs_modulus, skin, bed; empty: all)
};

/// `hopperdem study error-vs-time SCENE`: runs a ladder of cheaper settings against the finest
/// (half the seed's dt) and tabulates the error in discharge rate, bulk density and discharge
/// time against wall time. The rungs of dt, Young's modulus and skin discharge the reference's
/// own settled beds (one per seed), so that their errors are told from the scatter of a fill,
/// which the reference over the seeds measures. Returns the exit code.
int study_error_vs_time(const StudyOptions& opt);

}  // namespace hopperapp
