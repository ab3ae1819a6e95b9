// A frame's data, copied out of the simulation between steps: what the renderer draws, with no
// reference back into the engine. The simulation can step on while a snapshot is drawn on
// another thread. No GL here.
#pragma once

#include "render/colormap.h"

#include "hopper/walls.h"

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace hopper {
class Simulation;
class HopperRun;
}  // namespace hopper

namespace hopperapp {

/// What colours the particles.
enum class ColourField {
    diameter,           ///< 2 r (mm)
    speed,              ///< |v| (m/s)
    radial_velocity,    ///< v . e_rho, horizontal, away from the hopper axis z (m/s; signed)
    vertical_velocity,  ///< v_z (m/s; signed)
    angular_velocity,   ///< |w| (rad/s)
    force,              ///< Particles::force_sum, the sum of contact force magnitudes (N)
};

struct FieldInfo {
    ColourField field;
    const char* name;    ///< the command line's word, e.g. "velocity"
    const char* label;   ///< for the colour bar, e.g. "speed |v|"
    const char* unit;    ///< of the displayed values, e.g. "m/s"
    double scale;        ///< SI value * scale = displayed value
    bool is_signed;      ///< diverging colormap, range symmetric about 0
    const char* source;  ///< the engine field it is computed from (hopper/fields.h; tests/test_fields.cpp checks)
};

const FieldInfo& field_info(ColourField f);
/// "diameter", "velocity" (or "speed"), "radial-velocity", "vertical-velocity",
/// "angular-velocity", "force"; '_' may stand for '-'. nullopt otherwise.
std::optional<ColourField> parse_field(const std::string& name);
/// The allowed words, for messages.
std::string field_names();
inline Colormap field_colormap(ColourField f) { return field_info(f).is_signed ? Colormap::coolwarm : Colormap::viridis; }

/// How the colour range is chosen.
struct RangeSpec {
    bool fixed = false;
    double lo = 0, hi = 1;       ///< the fixed range, in displayed units (--range lo,hi)
    double percentile = 0.01;    ///< automatic: from this to 1 - this quantile of the snapshot
};

struct ColourRange {
    double lo = 0, hi = 1;       ///< displayed units
    bool automatic = true;
};

/// The range for these values (displayed units): the fixed one, or the robust percentiles
/// (symmetric about 0 for signed fields); never empty.
ColourRange colour_range(const std::vector<float>& values, ColourField field, const RangeSpec& spec);

struct Snapshot {
    std::string scene;               ///< scene name
    double time = 0;                 ///< simulated time (unit: s)
    std::size_t steps = 0;
    std::string phase;               ///< "filling", "discharging", "done" for hopper runs; "" otherwise
    bool hopper = false;
    double time_since_open = 0;      ///< (unit: s)
    double discharged_mass = 0;      ///< (unit: kg)
    std::size_t discharged_count = 0;
    std::size_t filled = 0;          ///< particles after the fill (hopper runs)
    double discharge_rate = 0;       ///< fitted so far (unit: kg/s), hopper runs
    double remove_below = 0;         ///< particles this far below the outlet leave (unit: m); the caller sets it
    std::vector<float> series_t;     ///< discharge series: time since opening (unit: s)
    std::vector<float> series_mass;  ///< discharged mass (unit: kg)

    ColourField field = ColourField::speed;
    std::vector<std::array<float, 3>> centre;  ///< particle centres (unit: m)
    std::vector<float> radius;                 ///< (unit: m)
    std::vector<float> value;                  ///< the colour field, displayed units
    std::vector<hopper::Wall> walls;           ///< copies (meshes shared, immutable)

    std::size_t size() const { return centre.size(); }
};

/// Copies what a frame needs out of a simulation (and of its hopper run, if any). The value
/// of ColourField::force is 0 where Particles::force_sum is empty (recording off).
void take_snapshot(const hopper::Simulation& sim, const hopper::HopperRun* run, ColourField field,
                   const std::string& scene_name, Snapshot& out);

/// The value of one particle's field in displayed units (exposed for tests).
float field_value(ColourField field, const hopper::Vec3& x, const hopper::Vec3& v, const hopper::Vec3& w,
                  double radius, double force_sum);

}  // namespace hopperapp
