// Scenes: a TOML file (SI units) read through the parameter records into a Scene, and the
// Scene turned into a Model and Particles.
#pragma once

#include "hopper/hopper.h"
#include "hopper/params.h"
#include "hopper/run.h"
#include "hopper/simulation.h"

#include <map>
#include <memory>
#include <set>
#include <variant>
#include <optional>
#include <string>
#include <vector>

namespace hopper {

struct ParticleSpec {
    Vec3 position = Vec3::Zero();          ///< (unit: m)
    Vec3 velocity = Vec3::Zero();          ///< (unit: m/s)
    Vec3 angular_velocity = Vec3::Zero();  ///< (unit: rad/s)
    double diameter = 0.005;               ///< (unit: m)
    std::string material;                  ///< material name; empty: the first material
};

struct WallSpec {
    std::string name;
    std::string type;                      ///< plane rect disc annulus cylinder cone gate mesh
    Vec3 point = Vec3::Zero();             ///< plane: a point of it; others: centre or base centre
    Vec3 normal = Vec3::UnitZ();           ///< plane and rect normal; axis of the others
    Vec3 u = Vec3::UnitX();                ///< rect in-plane axis
    double half_u = 0.5, half_v = 0.5;     ///< rect half sizes (unit: m)
    double radius = 0;                     ///< disc, gate, cylinder radius; annulus outer (unit: m)
    double inner_radius = 0;               ///< annulus hole radius (unit: m)
    double r_bottom = 0, r_top = 0;        ///< cone radii (unit: m)
    double height = 0;                     ///< cylinder and cone height (unit: m)
    double open_time = -1;                 ///< gate opening time (unit: s); < 0: on command only
    bool outlet = false;                   ///< annulus: particles leave through the hole
    std::string file;                      ///< mesh: STL path (relative to the scene file)
    double scale = 1.0;                    ///< mesh: factor to metres
    Vec3 offset = Vec3::Zero();            ///< mesh: shift after scaling (unit: m)
    std::set<std::string> given;           ///< keys set in the file (for per-type checks)
};

struct Scene {
    std::string path;                 ///< the scene file
    std::string name = "scene";
    std::string description;
    /// The model's defaults, but threads 0: a scene takes every hardware thread unless it says.
    Model model = [] {
        Model m;
        m.threads = 0;
        return m;
    }();
    std::string dt_text = "2e-05";    ///< as given ("auto" or a number)
    double dt_safety = 0.5;           ///< largest allowed dt / critical dt
    bool allow_large_dt = false;
    double impact_speed = 0;          ///< for the Hertz contact duration (unit: m/s); 0: derived
    double max_initial_overlap = 0.05;///< refuse initial overlaps above this fraction of the smaller radius
    double end_time = 0.1;            ///< (unit: s)
    bool end_time_set = false;        ///< end_time given in the file or by --set
    long long seed = 1;
    double output_every = 1e-3;       ///< time-series interval (unit: s)
    /// Files of a run beyond the summary (docs/output-format.md).
    struct Output {
        bool snapshots = true;            ///< particle snapshots in run.h5 (and run.xdmf)
        double snapshot_every = 0.05;     ///< (unit: s)
        bool vtk = true;                  ///< a .vtp per snapshot, walls.vtp and particles.pvd
        double checkpoint_every = 0.5;    ///< (unit: s); 0: only on SIGINT/SIGTERM
        bool analyze = false;             ///< run the analysis at the end
    } output;
    struct Analysis {
        double bin_size = 0.01;           ///< (r, z) bin (unit: m)
        double z_profile = 0;             ///< height of the force profile (unit: m); 0: the cone height
        double slab = 0.01;               ///< its slab thickness (unit: m)
        double mass_fraction = 0.5;       ///< window: up to this fraction of the discharged mass
    } analysis;
    std::map<std::string, Material> materials;  ///< by name (sorted: material index order)
    std::vector<std::string> material_order;
    std::map<std::string, WallSpec> walls;
    std::vector<ParticleSpec> particles;
    std::string render_view = "side"; ///< named camera view of rendered frames (side, top, iso)
    // The hopper scenario (present when the file has a [hopper] table).
    bool has_hopper = false;
    HopperSpec hopper;
    PsdSpec psd;
    FillSpec fill;
    DischargeSpec discharge;
};

/// A load error: one clear message (key, line, value, allowed range, fix).
struct SceneError {
    std::string message;
};

/// Reads a scene file; `sets` are "key=value" overrides checked like file keys.
/// Returns the scene or the error; never exits and writes nothing.
std::variant<Scene, SceneError> load_scene(const std::string& path,
                                           const std::vector<std::string>& sets = {});
/// Same from a string (tests).
std::variant<Scene, SceneError> load_scene_text(const std::string& text, const std::string& name,
                                                const std::vector<std::string>& sets = {});

/// The overrides as they change a scene: the last assignment of each key, in key order, without
/// those that leave the key at the scene's own value (`psd.sigma_over_mu=0.3` on a scene of
/// 0.3). Two override lists that give the same scene give the same list (the bed cache's keys:
/// a refill back to a width already seen finds its bed). Lines that do not load are kept as
/// they are (the loader refuses them).
std::vector<std::string> canonical_sets(const std::string& scene_text, const std::vector<std::string>& sets);

/// Builds the model and the explicit particles. Returns an error message for inconsistent
/// scenes (unknown material name, bad STL file, ...).
std::optional<SceneError> build_model(const Scene& scene, Model& model, Particles& particles);

/// The time step check: the Rayleigh time of the smallest particle present, dt_safety times it,
/// "auto" resolved. Returns an error for a dt above that (unless allow_large_dt), and puts a
/// warning in `note` when allow_large_dt lets it pass.
struct TimeStepInfo {
    double dt = 0;            ///< the dt in use (unit: s)
    double rayleigh = 0;      ///< Rayleigh time of the smallest particle (unit: s)
    double safe = 0;          ///< dt_safety * rayleigh (unit: s)
    double d_min = 0;         ///< smallest diameter present (unit: m)
    double impact_speed = 0;  ///< used for the contact duration (unit: m/s)
    double hertz = 0;         ///< Hertz contact duration of two smallest particles at impact_speed (unit: s)
    double steps_per_contact = 0;  ///< hertz / dt
    std::string note;
};
/// Refuses an initial state whose overlaps exceed simulation.max_initial_overlap (a bad fill
/// would release its stored elastic energy as particles flying off).
std::optional<SceneError> check_initial_overlap(const Scene& scene, const Simulation& sim);

std::optional<SceneError> check_time_step(const Scene& scene, const std::vector<Material>& materials,
                                          const Particles& particles, TimeStepInfo& info);

/// A scene made runnable, the same way for every command: the hopper scenario or a plain
/// simulation of the explicit particles (hopper/run.h), with the time step checked and set, the
/// initial overlaps checked and the end condition set (the scene's end_time; a hopper scene
/// without one runs until its discharge is done).
struct RunSetup {
    std::unique_ptr<Run> run;
    TimeStepInfo dt;
    Simulation& sim() { return run->sim(); }
    /// The hopper scenario's extras; nullptr for a plain scene.
    HopperRun* hopper() { return run->hopper(); }
};

/// threads: -1 the scene's simulation.threads, 0 all hardware threads, else that many.
std::variant<RunSetup, SceneError> make_run(const Scene& scene, int threads);

}  // namespace hopper
