// The seed's measurements, from the run file's snapshots over the first half of the
// discharge (by discharged mass: the snapshots after the outlet opened with at most half of
// the finally discharged mass gone):
//  - the axisymmetric (r, z) map of mass-weighted mean velocity (v_r, v_z) in square bins, and
//    how uniformly downward the velocities point: the mass-weighted mean angle of each
//    particle's velocity from the downward vertical, and that of the binned (v_r, v_z) vectors;
//  - the mean radial velocity and the radial and vertical angular velocity components over
//    time (per snapshot) and over the hopper (per bin);
//  - the collision force magnitudes (Particles::force_sum): their distribution, and their
//    radial profile in a slab around the cone height with its fluctuation (the standard
//    deviation over the snapshots).
// Only particles inside the hopper (z >= 0) count.
#pragma once

#include "hopper/io/frame.h"

#include <filesystem>
#include <string>
#include <vector>

namespace hopper::io {

struct AnalysisSpec {
    double bin = 0.01;           ///< (r, z) bin size (unit: m)
    double z_profile = 0;        ///< height of the force profile (unit: m); 0: the run's cone height (0.052 m for the seed)
    double slab = 0.01;          ///< thickness of the slab around z_profile (unit: m)
    double mass_fraction = 0.5;  ///< the window ends when this fraction of the discharged mass has left
    int force_bins = 40;         ///< histogram bins of the force magnitudes, up to force_quantile
    double force_quantile = 0.995;  ///< upper end of the histogram; the last bin also holds the larger forces
    double min_speed = 1e-3;     ///< particles slower than this carry no direction (unit: m/s)
};

struct MapBin {
    double r0 = 0, z0 = 0;       ///< lower bin corner (unit: m)
    double volume = 0;           ///< solid volume summed over the snapshots (unit: m^3); mass weights = volume weights (one density)
    std::size_t samples = 0;     ///< particle-snapshots in the bin
    double vr = 0, vz = 0;       ///< mass-weighted mean velocity components (unit: m/s)
    double wr = 0, wz = 0;       ///< mass-weighted mean angular velocity components (unit: rad/s)
    double abs_wr = 0, abs_wz = 0;
    /// At least one particle per snapshot on average: part of the bed, not a few splashed
    /// particles above it. Only occupied bins enter angle_map_deg and the plot.
    bool occupied = false;
};

struct TimeRow {
    double t = 0;                ///< time since the outlet opened (unit: s)
    double discharged_mass = 0;  ///< (unit: kg)
    std::size_t particles = 0;   ///< in the hopper
    double vr = 0, abs_vr = 0;   ///< mass-weighted mean radial velocity and its magnitude (unit: m/s)
    double wr = 0, abs_wr = 0;   ///< radial angular velocity component (unit: rad/s)
    double wz = 0, abs_wz = 0;   ///< vertical angular velocity component (unit: rad/s)
    double angle_deg = 0;        ///< mass-weighted mean angle of the velocity from the downward vertical
    double n_abs_vr = 0, n_abs_wr = 0, n_abs_wz = 0;  ///< the same magnitudes as plain means over the particles (by number)
    double force = 0;            ///< mean collision force (unit: N)
};

struct AnalysisResult {
    std::size_t snapshots = 0;          ///< used
    double t_start = 0, t_end = 0;      ///< window, time since opening (unit: s)
    double mass_total = 0;              ///< finally discharged mass (unit: kg)
    double mass_end = 0;                ///< discharged at the window's end (unit: kg)
    int nr = 0, nz = 0;
    double bin = 0;
    std::vector<MapBin> map;            ///< nr * nz, r fastest
    double angle_particles_deg = 0;     ///< mass-weighted mean angle of particle velocities from the downward vertical
    double angle_map_deg = 0;           ///< mass-weighted mean angle of the binned (v_r, v_z) vectors
    std::vector<TimeRow> series;
    double vr = 0, abs_vr = 0, abs_wr = 0, abs_wz = 0;  ///< over the window (mass-weighted)
    double n_abs_vr = 0, n_abs_wr = 0, n_abs_wz = 0;    ///< over the window, by number (small particles count as much as large)
    // forces
    std::vector<double> hist_edges;     ///< force_bins + 1, up to the force_quantile (unit: N)
    std::vector<double> hist_fraction;  ///< of the particle-snapshots
    double force_mean = 0, force_median = 0, force_p90 = 0, force_max = 0;  ///< (unit: N)
    std::vector<double> profile_r;      ///< radial bin centres at z_profile (unit: m)
    std::vector<double> profile_mean;   ///< mean over snapshots of the bin's mean force (unit: N)
    std::vector<double> profile_std;    ///< standard deviation over snapshots (unit: N)
    double profile_fluctuation = 0;     ///< mean of profile_std over the bins (unit: N)
    double slab_mean_std = 0;           ///< standard deviation over snapshots of the slab's mean force (unit: N)
    std::size_t slab_samples = 0;
};

/// The measurements over these frames (already chosen: the window). mass_total: the finally
/// discharged mass, reported only.
AnalysisResult analyze_frames(const std::vector<SnapshotFrame>& frames, const AnalysisSpec& spec, double mass_total);

/// Reads the run file, picks the snapshots of the window, and analyses them.
/// spec.z_profile = 0 takes the cone height stored in the run file; `used` receives the spec
/// as applied.
bool analyze_run(const std::filesystem::path& run_h5, AnalysisSpec spec, AnalysisResult& out, std::string& err,
                 AnalysisSpec* used = nullptr);

/// Writes the CSV files (velocity_map, time_series, force_histogram, force_profile) and
/// analysis.json into dir.
bool write_analysis_csv(const AnalysisResult& r, const AnalysisSpec& spec, const std::filesystem::path& dir, std::string& err);

}  // namespace hopper::io
