// The parameter records (params.h): one per scene key, built by section; their lookup, checks
// and text are in params_text.cpp.
#include "hopper/params.h"

#include "hopper/scene.h"
#include "params_internal.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>

namespace hopper {

namespace {

using params_detail::as_real;

constexpr double kInf = std::numeric_limits<double>::infinity();

using Ref = const std::string&;

/// A wildcard record's slot that the scene does not have (yet): reads give a fresh element's value.
bool slot_absent(const Scene& s, const std::string& key, const std::string& slot) {
    if (key.rfind("materials.", 0) == 0) return !s.materials.count(slot);
    if (key.rfind("walls.", 0) == 0) return !s.walls.count(slot);
    if (key.rfind("particles.", 0) == 0) return std::stoul(slot) >= s.particles.size();
    return false;
}

/// Reads through an accessor that takes a mutable scene. The accessors do not change a slot
/// that exists; for one that does not, a fresh scene supplies the default element.
template <class T>
std::optional<ParamValue> read_ref(const std::function<T&(Scene&, const std::string&)>& ref, const std::string& key,
                                   const Scene& sc, const std::string& slot) {
    if (slot_absent(sc, key, slot)) {
        Scene fresh;
        return ParamValue(ref(fresh, slot));
    }
    return ParamValue(ref(const_cast<Scene&>(sc), slot));
}

struct Builder {
    std::vector<ParamSpec> specs;
    std::string group;  ///< the group of the records added next
    ParamSpec& add(std::string key, ParamType type, std::string unit, std::string help) {
        ParamSpec s;
        s.key = std::move(key);
        s.type = type;
        s.unit = std::move(unit);
        s.help = std::move(help);
        s.group = group;
        specs.push_back(std::move(s));
        return specs.back();
    }
    /// A record whose value is a field reached through `ref` (apply writes it, read reads it).
    template <class T>
    ParamSpec& field(std::string key, ParamType type, std::string unit, std::string help,
                     std::function<T&(Scene&, const std::string&)> ref) {
        auto& s = add(std::move(key), type, std::move(unit), std::move(help));
        s.apply = [ref](Scene& sc, const std::string& slot, const ParamValue& v) {
            if constexpr (std::is_same_v<T, double>) ref(sc, slot) = as_real(v);
            else ref(sc, slot) = std::get<T>(v);
        };
        s.read = [ref, key = s.key](const Scene& sc, const std::string& slot) { return read_ref<T>(ref, key, sc, slot); };
        return s;
    }
    ParamSpec& real(std::string key, std::string unit, double lo, double hi, std::string help,
                    std::function<double&(Scene&, const std::string&)> ref) {
        auto& s = field<double>(std::move(key), ParamType::real, std::move(unit), std::move(help), std::move(ref));
        s.lo = lo;
        s.hi = hi;
        return s;
    }
    ParamSpec& vec(std::string key, std::string unit, std::string help, std::function<Vec3&(Scene&, const std::string&)> ref) {
        return field<Vec3>(std::move(key), ParamType::vec3, std::move(unit), std::move(help), std::move(ref));
    }
    ParamSpec& boolean(std::string key, std::string help, std::function<bool&(Scene&, const std::string&)> ref) {
        return field<bool>(std::move(key), ParamType::boolean, "-", std::move(help), std::move(ref));
    }
    ParamSpec& text(std::string key, ParamType type, std::string help, std::function<std::string&(Scene&, const std::string&)> ref) {
        return field<std::string>(std::move(key), type, "-", std::move(help), std::move(ref));
    }
    /// Integers are stored in several types; the record converts.
    template <class I>
    ParamSpec& integer(std::string key, double lo, double hi, std::string help, std::function<I&(Scene&, const std::string&)> ref) {
        auto& s = add(std::move(key), ParamType::integer, "-", std::move(help));
        s.lo = lo;
        s.hi = hi;
        s.apply = [ref](Scene& sc, const std::string& slot, const ParamValue& v) { ref(sc, slot) = I(std::get<long long>(v)); };
        s.read = [ref](const Scene& sc, const std::string& slot) -> std::optional<ParamValue> {
            return (long long)ref(const_cast<Scene&>(sc), slot);
        };
        return s;
    }
};

/// Wraps a record's apply with a second action (mark the key given, the hopper present).
void then(ParamSpec& s, std::function<void(Scene&, const std::string&)> after) {
    auto inner = s.apply;
    s.apply = [inner, after](Scene& sc, const std::string& n, const ParamValue& v) { inner(sc, n, v); after(sc, n); };
}

Material& material_slot(Scene& s, const std::string& name) {
    if (!s.materials.count(name)) {
        s.materials[name].name = name;
        s.material_order.push_back(name);
    }
    return s.materials[name];
}
WallSpec& wall_slot(Scene& s, const std::string& name) {
    if (auto it = s.walls.find(name); it != s.walls.end()) return it->second;
    auto& w = s.walls[name];
    w.name = name;
    return w;
}
ParticleSpec& particle_slot(Scene& s, const std::string& index) {
    const std::size_t i = std::stoul(index);
    if (s.particles.size() <= i) s.particles.resize(i + 1);
    return s.particles[i];
}
Interaction& inter(Scene& s, bool wall) { return wall ? s.model.particle_wall : s.model.particle_particle; }

/// The GUI's controls: which records the controls panel shows, in what order and how.
void gui_controls(std::vector<ParamSpec>& specs) {
    const std::string fill = "Particles and hopper (refill)", contacts = "Contacts (live)";
    struct C {
        const char* key;
        const char* label;
        const std::string& section;
        double lo, hi;
        bool log_scale;
        const char* format;
        double display;
        const char* unit;
        long long step = 1;
    };
    const C controls[] = {
        {"psd.sigma_over_mu", "sigma/mu", fill, 0.0, 0.8, false, "%.2f", 1, ""},
        {"psd.mean_diameter", "mean diameter", fill, 0.002, 0.010, false, "%.2f", 1e3, "mm"},
        {"hopper.outlet_diameter", "outlet D0", fill, 0.015, 0.12, false, "%.1f", 1e3, "mm"},
        {"fill.bed_height", "bed height", fill, 0.0, 0.5, false, "%.3f", 1, ""},
        {"fill.count", "particles (bed height 0)", fill, 0, 300000, false, "%.0f", 1, "", 1000},
        {"simulation.seed", "random seed", fill, 0, 1e9, false, "%.0f", 1, ""},
        {"contact.particle_particle.friction", "mu_s particle-particle", contacts, 0.0, 1.5, false, "%.3f", 1, ""},
        {"contact.particle_wall.friction", "mu_s particle-wall", contacts, 0.0, 1.5, false, "%.3f", 1, ""},
        {"contact.particle_particle.rolling_friction", "mu_r particle-particle", contacts, 0.0, 0.5, false, "%.3f", 1, ""},
        {"contact.particle_wall.rolling_friction", "mu_r particle-wall", contacts, 0.0, 0.5, false, "%.3f", 1, ""},
        {"contact.particle_particle.restitution", "e particle-particle", contacts, 0.01, 1.0, false, "%.3f", 1, ""},
        {"contact.particle_wall.restitution", "e particle-wall", contacts, 0.01, 1.0, false, "%.3f", 1, ""},
        {"materials.*.youngs_modulus", "Y particles", contacts, 1e6, 1e11, true, "%.3g", 1, ""},
        {"wall_material.youngs_modulus", "Y walls", contacts, 1e6, 1e11, true, "%.3g", 1, ""},
        // A vector: the control edits its downward component.
        {"simulation.gravity", "gravity", contacts, 0.0, 30.0, false, "%.2f", 1, "m/s^2, down"},
    };
    int order = 0;
    for (const C& c : controls) {
        auto it = std::find_if(specs.begin(), specs.end(), [&](const ParamSpec& s) { return s.key == c.key; });
        if (it == specs.end()) continue;
        it->label = c.label;
        ParamWidget& w = it->gui;
        w.order = ++order;
        w.section = c.section;
        w.hopper_only = c.section == fill;
        w.lo = c.lo;
        w.hi = c.hi;
        w.log_scale = c.log_scale;
        w.format = c.format;
        w.display = c.display;
        w.unit = c.unit;
        w.step = c.step;
    }
}

/// Records without a label get their key's last segment, in words.
void labels(std::vector<ParamSpec>& specs) {
    for (auto& s : specs) {
        if (!s.label.empty()) continue;
        s.label = s.key.substr(s.key.rfind('.') + 1);
        std::replace(s.label.begin(), s.label.end(), '_', ' ');
    }
}

void scene_records(Builder& b) {
    // --- scene -------------------------------------------------------------------------
    b.group = "Scene";
    b.text("scene.name", ParamType::string, "Name of the scene, used in outputs.", [](Scene& s, Ref) -> std::string& { return s.name; });
    b.text("scene.description", ParamType::string, "Free text: where the scene's numbers come from.",
           [](Scene& s, Ref) -> std::string& { return s.description; });
}

void simulation_records(Builder& b) {
    // --- simulation --------------------------------------------------------------------
    b.group = "Time step";
    {
        auto& s = b.add("simulation.dt", ParamType::real, "s",
                        "Time step, or \"auto\" for dt_safety times the critical time step of the particles present.");
        s.lo = 0; s.lo_open = true; s.hi = 1e-2;
        s.choices = {"auto"};
        s.apply = [](Scene& sc, Ref, const ParamValue& v) {
            if (auto str = std::get_if<std::string>(&v)) { sc.dt_text = *str; }
            else { sc.model.dt = as_real(v); std::ostringstream o; o << sc.model.dt; sc.dt_text = o.str(); }
        };
        s.read = [](const Scene& sc, Ref) -> std::optional<ParamValue> {
            if (sc.dt_text == "auto") return ParamValue(std::string("auto"));
            return sc.model.dt;
        };
    }
    b.real("simulation.dt_safety", "-", 0.01, 1.0,
           "Largest allowed dt as a fraction of the Rayleigh time of the smallest particle present.",
           [](Scene& s, Ref) -> double& { return s.dt_safety; });
    b.boolean("simulation.allow_large_dt",
              "Run even when dt exceeds dt_safety times the critical time step (a warning instead of a refusal).",
              [](Scene& s, Ref) -> bool& { return s.allow_large_dt; });
    b.real("simulation.impact_speed", "m/s", 0, 1e3,
           "Largest expected impact speed, for the Hertz contact duration reported beside the critical time step; "
           "0: free fall over the bed or fill height.",
           [](Scene& s, Ref) -> double& { return s.impact_speed; });
    b.group = "Guards";
    b.real("simulation.max_overlap_ratio", "-", 0, 1,
           "Guard: stop the run when an overlap exceeds this fraction of the smaller radius (contacts too soft or dt too "
           "large); 0 turns it off.",
           [](Scene& s, Ref) -> double& { return s.model.max_overlap_ratio; });
    b.real("simulation.max_initial_overlap", "-", 0, 1,
           "Refuse to start when the initial state overlaps by more than this fraction of the smaller radius (a bad fill "
           "would fling particles off); 0 turns the check off.",
           [](Scene& s, Ref) -> double& { return s.max_initial_overlap; });
    b.real("simulation.max_energy_rise", "-", 0, 1e3,
           "Guard: stop the run when the total energy rises above its lowest value by more than this fraction of the largest "
           "kinetic plus elastic energy, with no energy input (an unstable time step); 0 turns it off.",
           [](Scene& s, Ref) -> double& { return s.model.max_energy_rise; });
    b.integer<std::uint64_t>("simulation.energy_check_every", 1, 1e9,
                             "Steps between two looks of the energy guard (each costs one pass over the contacts).",
                             [](Scene& s, Ref) -> std::uint64_t& { return s.model.energy_check_every; });
    b.boolean("simulation.energy_ledger",
              "Keep the energy balance: what the contacts dissipate each step (normal damping, tangential damping and "
              "sliding, rolling resistance) and what removed particles carry away, from the opening of a hopper (else "
              "the start). summary.json's energy_balance then gives the residual: the energy the integration made or "
              "lost. Costs a second contact pass each step (about twice the wall time of a discharge); off, nothing. "
              "See docs/accuracy.md.",
              [](Scene& s, Ref) -> bool& { return s.model.energy_ledger; });
    b.group = "Simulation";
    then(b.real("simulation.end_time", "s", 0, 1e4,
                "Simulated time at which the run ends. Hopper scenes run until the discharge ends unless this is set.",
                [](Scene& s, Ref) -> double& { return s.end_time; }),
         [](Scene& sc, Ref) { sc.end_time_set = true; });
    b.integer<int>("simulation.threads", 0, 4096,
                   "Worker threads of the engine; 0 takes the number of hardware threads. Overridden by --threads.",
                   [](Scene& s, Ref) -> int& { return s.model.threads; });
    b.integer<long long>("simulation.seed", 0, 9.2e18, "Random seed of every generator of the scene.",
                         [](Scene& s, Ref) -> long long& { return s.seed; });
    b.vec("simulation.gravity", "m/s^2", "Gravitational acceleration.", [](Scene& s, Ref) -> Vec3& { return s.model.gravity; });
    b.real("simulation.skin", "m", 0, 1,
           "Verlet skin of a pair in the neighbour lists (each particle carries a share of it; the lists are rebuilt when a particle has "
           "moved more than its share). 0: 0.4 of the mean diameter with the adaptive skin, 0.1 with a fixed one.",
           [](Scene& s, Ref) -> double& { return s.model.skin; });
    b.real("simulation.skin_steps", "steps", 0, 1e4,
           "Adaptive skin: each particle's share of the skin is what it travels in this many steps at its speed at the list build, "
           "between skin/20 and skin/2 (slow particles get thin shells, fast ones thick: fewer listed pairs and rebuilds). 0: a fixed "
           "skin, skin/2 for every particle.",
           [](Scene& s, Ref) -> double& { return s.model.skin_steps; });
    b.integer<std::size_t>("simulation.skin_local_max", 0, 1e6,
                           "Adaptive skin, no periodic axis: where at most this many particles have used their share of the skin in "
                           "a step, the lists are updated for those alone (a fresh share each, the pairs and walls now in reach "
                           "added) instead of rebuilt for the whole bed. 0: the whole bed every time.",
                           [](Scene& s, Ref) -> std::size_t& { return s.model.local_update_max; });
    b.boolean("simulation.clamp_normal_force",
              "Clamp the total normal force at zero (no attraction at the end of a contact). Off by default: "
              "the damping of Table 1 then gives exactly the set restitution; on, low restitutions rebound higher "
              "(e = 0.1 gives about 0.25). See docs/contact-model.md.",
              [](Scene& s, Ref) -> bool& { return s.model.clamp_normal_force; });
    b.boolean("simulation.record_forces",
              "Keep the sum of contact force magnitudes per particle (collision force). Costs time; switched on "
              "automatically when an output or colour needs it.",
              [](Scene& s, Ref) -> bool& { return s.model.record_forces; });
}

void domain_output_records(Builder& b) {
    // --- domain ------------------------------------------------------------------------
    b.group = "Domain";
    b.vec("domain.lo", "m", "Lower corner of the domain (used along periodic axes).", [](Scene& s, Ref) -> Vec3& { return s.model.domain.lo; });
    b.vec("domain.hi", "m", "Upper corner of the domain.", [](Scene& s, Ref) -> Vec3& { return s.model.domain.hi; });
    b.field<std::array<bool, 3>>("domain.periodic", ParamType::bool3, "-", "Periodic boundaries along x, y, z (positions wrap into [lo, hi)).",
                                 [](Scene& s, Ref) -> std::array<bool, 3>& { return s.model.domain.periodic; });
    // --- output and analysis -----------------------------------------------------------
    b.group = "Output";
    b.real("output.every", "s", 0, 1e4, "Interval of the time-series rows (time, energies, contacts).",
           [](Scene& s, Ref) -> double& { return s.output_every; }).lo_open = true;
    b.boolean("output.snapshots",
              "Write particle snapshots (position, velocity, angular velocity, diameter, collision force, id) into run.h5 "
              "(with the sidecar run.xdmf for ParaView) every output.snapshot_every. false: run.h5 holds the scene, the PSD "
              "and the time series only. See docs/output-format.md.",
              [](Scene& s, Ref) -> bool& { return s.output.snapshots; });
    b.real("output.snapshot_every", "s", 0, 1e4,
           "Interval of the particle snapshots (run.h5, run.xdmf and the VTK files). Larger values thin the output.",
           [](Scene& s, Ref) -> double& { return s.output.snapshot_every; }).lo_open = true;
    b.boolean("output.vtk",
              "Also write each snapshot as vtk/particles_NNNNNN.vtp, the walls as vtk/walls.vtp and the collection "
              "particles.pvd (binary, zlib-compressed VTK XML for ParaView).",
              [](Scene& s, Ref) -> bool& { return s.output.vtk; });
    b.real("output.checkpoint_every", "s", 0, 1e5,
           "Interval of simulated time between checkpoints (checkpoint.h5, written atomically; hopperdem run --resume "
           "continues from it). 0: only on SIGINT or SIGTERM.",
           [](Scene& s, Ref) -> double& { return s.output.checkpoint_every; });
    b.boolean("output.analyze", "Run hopperdem analyze on the run directory at the end of the run (needs snapshots of the discharge).",
              [](Scene& s, Ref) -> bool& { return s.output.analyze; });
    b.group = "Analysis";
    b.real("analysis.bin_size", "m", 0, 1, "Size of the square (r, z) bins of the velocity map and of the radial force profile.",
           [](Scene& s, Ref) -> double& { return s.analysis.bin_size; }).lo_open = true;
    b.real("analysis.z_profile", "m", 0, 100,
           "Height of the radial collision-force profile; 0: the hopper's cone height (0.052 m for the seed).",
           [](Scene& s, Ref) -> double& { return s.analysis.z_profile; });
    b.real("analysis.slab", "m", 0, 1, "Thickness of the slab around analysis.z_profile whose particles make the force profile.",
           [](Scene& s, Ref) -> double& { return s.analysis.slab; }).lo_open = true;
    b.real("analysis.mass_fraction", "-", 0, 1,
           "The analysis window: the snapshots after the outlet opened until this fraction of the finally discharged mass "
           "has left (the seed's first half: 0.5).",
           [](Scene& s, Ref) -> double& { return s.analysis.mass_fraction; }).lo_open = true;
    b.group = "Render";
    b.text("render.view", ParamType::choice,
           "Named camera view of rendered frames: side (a section through the axis, cut-away on), top, iso. "
           "hopperdem render --view overrides it.",
           [](Scene& s, Ref) -> std::string& { return s.render_view; })
        .choices = {"side", "top", "iso"};
}

void material_contact_records(Builder& b) {
    // --- materials ---------------------------------------------------------------------
    b.group = "Materials";
    b.real("materials.*.youngs_modulus", "Pa", 0, 1e13, "Young's modulus Y of a particle material (Table 2: 0.1 GPa).",
           [](Scene& s, Ref n) -> double& { return material_slot(s, n).youngs_modulus; }).lo_open = true;
    b.real("materials.*.poisson_ratio", "-", -1, 0.5, "Poisson's ratio v (Table 2: 0.25).",
           [](Scene& s, Ref n) -> double& { return material_slot(s, n).poisson_ratio; }).lo_open = true;
    b.real("materials.*.density", "kg/m^3", 0, 1e5, "Particle density (Table 2: 2460).",
           [](Scene& s, Ref n) -> double& { return material_slot(s, n).density; }).lo_open = true;
    b.real("wall_material.youngs_modulus", "Pa", 0, 1e13, "Young's modulus of every wall.",
           [](Scene& s, Ref) -> double& { return s.model.wall_material.youngs_modulus; }).lo_open = true;
    b.real("wall_material.poisson_ratio", "-", -1, 0.5, "Poisson's ratio of every wall.",
           [](Scene& s, Ref) -> double& { return s.model.wall_material.poisson_ratio; }).lo_open = true;
    // --- contact -----------------------------------------------------------------------
    for (int wall = 0; wall < 2; ++wall) {
        const std::string base = wall ? "contact.particle_wall." : "contact.particle_particle.";
        const std::string who = wall ? "particle-wall" : "particle-particle";
        b.group = "Contact: " + who;
        b.real(base + "restitution", "-", 0, 1, "Coefficient of " + who + " restitution e (Table 2: 0.99).",
               [wall](Scene& s, Ref) -> double& { return inter(s, wall).restitution; }).lo_open = true;
        b.real(base + "friction", "-", 0, 10, "Coefficient of " + who + " static (Coulomb) friction mu_s (Table 2: 0.6). 0 turns the tangential force off.",
               [wall](Scene& s, Ref) -> double& { return inter(s, wall).friction; });
        b.real(base + "rolling_friction", "-", 0, 10,
               "Coefficient of " + who + " rolling friction mu_r (Table 2: " + (wall ? "0.05" : "0.01") + "). 0 turns the rolling torque off.",
               [wall](Scene& s, Ref) -> double& { return inter(s, wall).rolling_friction; });
        b.real(base + "rolling_damping", "-", 0, 10,
               "contact.rolling_model = \"epsd\" only: viscous damping ratio eta_r of the " + who +
                   " rolling spring while it is below its plastic limit (Ai et al. 2011: 0.3).",
               [wall](Scene& s, Ref) -> double& { return inter(s, wall).rolling_damping; });
    }
    b.group = "Contact: rolling model";
    {
        auto& s = b.add("contact.rolling_model", ParamType::choice, "-",
                        "Rolling resistance (docs/contact-model.md): \"own_spin\", EDEM's standard constant torque from each "
                        "particle's own spin, -mu_r |F_n| R_i w_i/|w_i|; \"relative\", the same torque from the relative spin "
                        "w_i - w_j; \"epsd\", an elastic-plastic spring-dashpot per contact (Ai et al. 2011, LIGGGHTS' "
                        "epsd), which holds a particle at rest under a torque below mu_r |F_n| R*. mu_r = 0 on both contact "
                        "classes turns the torque off whatever the model.");
        s.choices = {"relative", "own_spin", "epsd"};
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) {
            const std::string& w = std::get<std::string>(v);
            sc.model.rolling_model = w == "own_spin" ? RollingModel::own_spin : w == "epsd" ? RollingModel::epsd : RollingModel::relative;
        };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> {
            return std::string(rolling_model_name(sc.model.rolling_model));
        };
    }
}

void wall_records(Builder& b) {
    // --- walls -------------------------------------------------------------------------
    b.group = "Walls";
    const std::string required = "required";
    {
        auto& s = b.text("walls.*.type", ParamType::choice,
                         "Wall type: plane (infinite), rect (bounded plane), disc, annulus (a plane with a circular hole: the outlet), "
                         "cylinder (inside), cone (inside of a frustum: the hopper), gate (a disc that closes the outlet until open_time or a command), "
                         "mesh (triangles from an STL file).",
                         [](Scene& s, Ref n) -> std::string& { return wall_slot(s, n).type; });
        s.choices = {"plane", "rect", "disc", "annulus", "cylinder", "cone", "gate", "mesh"};
        s.default_note = required;
    }
    // Each wall key marks itself given (for the per-type checks of the loader).
    auto wall_key = [&](ParamSpec& s, const std::string& k, std::vector<std::string> types) -> ParamSpec& {
        s.wall_types = std::move(types);
        then(s, [k](Scene& sc, Ref n) { wall_slot(sc, n).given.insert(k); });
        return s;
    };
    auto wreal = [&](const std::string& k, const std::string& unit, double lo, double hi, const std::string& help,
                     std::vector<std::string> types, double WallSpec::*m, bool lo_open, bool is_required) {
        auto& s = wall_key(b.real("walls.*." + k, unit, lo, hi, help, [m](Scene& sc, Ref n) -> double& { return wall_slot(sc, n).*m; }),
                           k, std::move(types));
        s.lo_open = lo_open;
        if (is_required) s.default_note = required;
    };
    auto wvec = [&](const std::string& k, const std::string& unit, const std::string& help, std::vector<std::string> types, Vec3 WallSpec::*m) {
        wall_key(b.vec("walls.*." + k, unit, help, [m](Scene& sc, Ref n) -> Vec3& { return wall_slot(sc, n).*m; }), k, std::move(types));
    };
    wvec("point", "m", "plane: a point on it; rect, disc, annulus, gate: the centre; cylinder, cone: the centre of the bottom end.",
         {"plane", "rect", "disc", "annulus", "cylinder", "cone", "gate"}, &WallSpec::point);
    wvec("normal", "-", "plane, rect: the normal; disc, annulus, gate, cylinder, cone: the axis (from the bottom end up). Normalised on load.",
         {"plane", "rect", "disc", "annulus", "cylinder", "cone", "gate"}, &WallSpec::normal);
    wvec("u", "-", "rect: the in-plane direction of half_u (made orthogonal to the normal).", {"rect"}, &WallSpec::u);
    wreal("half_u", "m", 0, 1e3, "rect: half size along u.", {"rect"}, &WallSpec::half_u, true, true);
    wreal("half_v", "m", 0, 1e3, "rect: half size along normal x u.", {"rect"}, &WallSpec::half_v, true, true);
    wreal("radius", "m", 0, 1e3, "disc, gate, cylinder: radius; annulus: outer radius.", {"disc", "gate", "cylinder", "annulus"},
          &WallSpec::radius, true, true);
    wreal("inner_radius", "m", 0, 1e3, "annulus: radius of the hole.", {"annulus"}, &WallSpec::inner_radius, true, true);
    wreal("r_bottom", "m", 0, 1e3, "cone: radius at the bottom end (the outlet radius for a hopper).", {"cone"}, &WallSpec::r_bottom, false, true);
    wreal("r_top", "m", 0, 1e3, "cone: radius at the top end.", {"cone"}, &WallSpec::r_top, false, true);
    wreal("height", "m", 0, 1e3, "cylinder, cone: length along the axis.", {"cylinder", "cone"}, &WallSpec::height, true, true);
    wreal("open_time", "s", -1, 1e4, "gate: simulated time at which it opens; -1: only on command.", {"gate"}, &WallSpec::open_time, false, false);
    wreal("scale", "-", 0, 1e6, "mesh: factor from the file's units to metres (0.001 for millimetres).", {"mesh"}, &WallSpec::scale, true, false);
    wvec("offset", "m", "mesh: shift applied after scaling.", {"mesh"}, &WallSpec::offset);
    wall_key(b.boolean("walls.*.outlet",
                       "annulus: marks its hole as an outlet (for the renderer and outputs; the [hopper] scenario builds, counts and removes its own outlet).",
                       [](Scene& s, Ref n) -> bool& { return wall_slot(s, n).outlet; }),
             "outlet", {"annulus"});
    wall_key(b.text("walls.*.file", ParamType::string, "mesh: path of an ASCII or binary STL file, relative to the scene file.",
                    [](Scene& s, Ref n) -> std::string& { return wall_slot(s, n).file; }),
             "file", {"mesh"})
        .default_note = required;
}

void hopper_records(Builder& b) {
    // --- hopper scenario: each key makes the scene a hopper scene ----------------------------
    auto hopper_key = [](ParamSpec& s) -> ParamSpec& {
        then(s, [](Scene& sc, Ref) { sc.has_hopper = true; });
        return s;
    };
    auto hreal = [&](const std::string& key, const std::string& unit, double lo, double hi, bool lo_open, const std::string& help,
                     std::function<double&(Scene&)> ref) {
        hopper_key(b.real(key, unit, lo, hi, help, [ref](Scene& sc, Ref) -> double& { return ref(sc); })).lo_open = lo_open;
    };
    b.group = "Hopper";
    hreal("hopper.cylinder_diameter", "m", 0, 100, true, "Diameter of the cylindrical section (Table 2: 0.24).",
          [](Scene& s) -> double& { return s.hopper.cylinder_diameter; });
    hreal("hopper.outlet_diameter", "m", 0, 100, true, "Outlet diameter D0 (Table 2: 0.06).",
          [](Scene& s) -> double& { return s.hopper.outlet_diameter; });
    hreal("hopper.cone_angle", "deg", 0, 89, true,
          "Half angle of the cone, measured from the vertical axis (Table 2: 60). The cone height follows: (D - D0)/2 / tan(angle) = 0.052 m for the seed.",
          [](Scene& s) -> double& { return s.hopper.cone_angle_deg; });
    hreal("hopper.cylinder_top", "m", 0, 100, false, "Height of the cylinder's top above the outlet plane; 0 leaves room for the fill.",
          [](Scene& s) -> double& { return s.hopper.cylinder_top; });
    b.group = "Particles";
    hreal("psd.mean_diameter", "m", 0, 10, true, "Arithmetic number-mean diameter mu of the lognormal PSD (seed: 0.005).",
          [](Scene& s) -> double& { return s.psd.mean_diameter; });
    hreal("psd.sigma_over_mu", "-", 0, 2, false, "PSD width sigma/mu by number (seed: 0, 0.1, 0.3, 0.5, 0.7); 0 is monodisperse.",
          [](Scene& s) -> double& { return s.psd.sigma_over_mu; });
    hreal("psd.d_min", "m", 0, 10, false, "Lower truncation of the PSD; 0: 0.4 mu. The smallest particles set the time step.",
          [](Scene& s) -> double& { return s.psd.d_min; });
    hreal("psd.d_max", "m", 0, 10, false, "Upper truncation of the PSD; 0: 4 mu (a size ratio of 10 with the default d_min).",
          [](Scene& s) -> double& { return s.psd.d_max; });
    {
        auto& s = b.add("psd.definition", ParamType::choice, "-",
                        "How mean_diameter and sigma_over_mu define the sampled PSD: \"resolved\", the lognormal truncated to "
                        "[d_min, d_max] has exactly the set mean and sigma/mu (its log-space parameters solved for it); "
                        "\"lognormal_cut\", the lognormal of the set (untruncated) mean and sigma/mu cut at the bounds, as EDEM "
                        "and LIGGGHTS users set it (the realised mean and sigma/mu, smaller at wide widths, are in summary.json); "
                        "\"tabulated\", the size classes of psd.classes (a sieve analysis), mean_diameter and sigma_over_mu "
                        "then being the table's. docs/hopper.md compares them with Table 2's counts.");
        s.choices = {"resolved", "lognormal_cut", "tabulated"};
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) {
            const auto& w = std::get<std::string>(v);
            sc.psd.definition = w == "lognormal_cut" ? PsdDefinition::lognormal_cut
                                : w == "tabulated"   ? PsdDefinition::tabulated
                                                     : PsdDefinition::resolved;
        };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> {
            return std::string(psd_definition_name(sc.psd.definition));
        };
    }
    {
        auto& s = b.add("psd.classes", ParamType::table, "m, m, -",
                        "psd.definition = \"tabulated\" only: the size classes [[d_lo, d_hi, fraction], ...], diameters in "
                        "metres (d_lo = d_hi: one size, as LIGGGHTS' particledistribution/discrete templates), fractions by "
                        "psd.basis summing to 1; inside a class the diameter is uniform by number.");
        s.columns = 3;
        s.default_note = "none";
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) {
            sc.psd.classes.clear();
            for (const auto& r : std::get<ParamTable>(v)) sc.psd.classes.push_back({r[0], r[1], r[2]});
        };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> {
            ParamTable t;
            for (const auto& c : sc.psd.classes) t.push_back({c.d_lo, c.d_hi, c.fraction});
            return t;
        };
        hopper_key(s);
    }
    {
        auto& s = b.add("psd.basis", ParamType::choice, "-",
                        "psd.definition = \"tabulated\" only: whether the fractions of psd.classes are by \"mass\" (a sieve "
                        "analysis, LIGGGHTS) or by \"number\".");
        s.choices = {"mass", "number"};
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.psd.by_mass = std::get<std::string>(v) == "mass"; };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> {
            return std::string(sc.psd.by_mass ? "mass" : "number");
        };
        hopper_key(s);
    }
    b.group = "Fill";
    hreal("fill.bed_height", "m", 0, 100, false,
          "Target settled bed height above the outlet plane (Table 2: 0.474), as an equivalent flat surface (docs/hopper.md); 0: fill to fill.count.",
          [](Scene& s) -> double& { return s.fill.bed_height; });
    hopper_key(b.integer<long long>("fill.count", 0, 1e8, "Number of particles, used when fill.bed_height = 0.",
                                    [](Scene& s, Ref) -> long long& { return s.fill.count; }));
    hreal("fill.ke_threshold", "J", 0, 1, true, "The bed counts as settled when the mean kinetic energy per particle is below this.",
          [](Scene& s) -> double& { return s.fill.ke_threshold; });
    hreal("fill.max_time", "s", 0, 1e4, true, "Longest filling and settling time; the run goes on (with a note) if the bed has not settled by then.",
          [](Scene& s) -> double& { return s.fill.max_time; });
    hreal("fill.packing_guess", "-", 0.1, 0.74, false, "Packing fraction assumed to size the first batch for a target bed height.",
          [](Scene& s) -> double& { return s.fill.packing_guess; });
    hreal("fill.placement_packing", "-", 0.05, 0.35, false, "Packing fraction of the random sequential placement region above the outlet.",
          [](Scene& s) -> double& { return s.fill.placement_packing; });
    hreal("fill.batch_height", "m", 0, 100, false,
          "Batched fill: 0 places the whole fill in one loose column from the outlet up; > 0 places it in successive batches, "
          "each in a loose region at most this tall just above the bed, the next released once the last has landed, so that "
          "large particles land slowly (about sqrt(2 g h)) on small ones (docs/hopper.md). At least 2 psd.d_max when set.",
          [](Scene& s) -> double& { return s.fill.batch_height; });
    b.group = "Discharge";
    hreal("discharge.open_delay", "s", 0, 1e4, false, "Time between the settled bed and the opening of the outlet.",
          [](Scene& s) -> double& { return s.discharge.open_delay; });
    // Not a hopper key: the GUI sets it on any scene.
    b.boolean("discharge.auto_open",
              "Open the outlet by itself once the bed has settled (after open_delay). The GUI sets it false and waits "
              "for its Open command (key O).",
              [](Scene& s, Ref) -> bool& { return s.discharge.auto_open; });
    hreal("discharge.remove_below", "m", 0, 10, true, "Particles this far below the outlet plane are counted as discharged and removed.",
          [](Scene& s) -> double& { return s.discharge.remove_below; });
    hreal("discharge.fit_from", "-", 0, 1, false, "Start of the rate fit window, as a fraction of the mass that leaves.",
          [](Scene& s) -> double& { return s.discharge.fit_from; });
    hreal("discharge.fit_to", "-", 0, 1, false, "End of the rate fit window, as a fraction of the mass that leaves.",
          [](Scene& s) -> double& { return s.discharge.fit_to; });
    hreal("discharge.stall_time", "s", 0, 1e4, true, "The discharge ends when no particle has left for this long (a jam or an empty hopper).",
          [](Scene& s) -> double& { return s.discharge.stall_time; });
    hreal("discharge.max_time", "s", 0, 1e5, true, "Longest discharge.", [](Scene& s) -> double& { return s.discharge.max_time; });
    hreal("discharge.stop_fraction", "-", 0, 1, true,
          "The discharge ends once this fraction of the settled bed's mass has left (1: until the hopper is empty, "
          "stalls or discharge.max_time; 0.5: the seed's analysis window, the first half).",
          [](Scene& s) -> double& { return s.discharge.stop_fraction; });
    hreal("discharge.sample_every", "s", 0, 10, true, "Interval of the discharged-mass time series.",
          [](Scene& s) -> double& { return s.discharge.sample_every; });
    b.group = "Correlations";
    hreal("beverloo.c", "-", 0, 10, true, "Beverloo's discharge coefficient C, also Mankoc et al.'s C (docs/hopper.md).",
          [](Scene& s) -> double& { return s.discharge.correlations.beverloo_c; });
    hreal("beverloo.k", "-", 0, 10, false, "Beverloo's empty-annulus coefficient k, also in Rose and Tanaka's form.",
          [](Scene& s) -> double& { return s.discharge.correlations.beverloo_k; });
    hreal("rose_tanaka.stagnant_angle", "deg", 0, 90, true,
          "Rose and Tanaka's phi_d: the stagnant-zone boundary's angle from the horizontal. The hopper factor "
          "(tan theta tan phi_d)^-0.35 applies when the cone half-angle theta < 90 - phi_d, else 1.",
          [](Scene& s) -> double& { return s.discharge.correlations.stagnant_angle_deg; });
    hreal("mankoc.b", "-", 0, 10, true, "Mankoc et al.'s decay constant b in 1 - exp(-b (D0/d - 1)) / 2.",
          [](Scene& s) -> double& { return s.discharge.correlations.mankoc_b; });
}

void particle_records(Builder& b) {
    // --- explicit particles ------------------------------------------------------------
    b.group = "Explicit particles";
    b.vec("particles.#.position", "m", "Explicit particle: centre position.", [](Scene& s, Ref i) -> Vec3& { return particle_slot(s, i).position; });
    b.vec("particles.#.velocity", "m/s", "Explicit particle: velocity.", [](Scene& s, Ref i) -> Vec3& { return particle_slot(s, i).velocity; });
    b.vec("particles.#.angular_velocity", "rad/s", "Explicit particle: angular velocity.",
          [](Scene& s, Ref i) -> Vec3& { return particle_slot(s, i).angular_velocity; });
    b.real("particles.#.diameter", "m", 0, 10, "Explicit particle: diameter.",
           [](Scene& s, Ref i) -> double& { return particle_slot(s, i).diameter; }).lo_open = true;
    b.text("particles.#.material", ParamType::string, "Explicit particle: material name (default: the first material).",
           [](Scene& s, Ref i) -> std::string& { return particle_slot(s, i).material; })
        .default_note = "the first material";
}

std::vector<ParamSpec> make_specs() {
    Builder b;
    for (auto* add : {scene_records, simulation_records, domain_output_records, material_contact_records, wall_records,
                      hopper_records, particle_records})
        add(b);
    gui_controls(b.specs);
    labels(b.specs);
    return b.specs;
}

}  // namespace

std::string ParamSpec::default_text() const {
    if (!default_note.empty() || !read) return default_note;
    // A wildcard slot that a default scene does not have: a fresh element.
    std::string slot;
    if (key.find('*') != std::string::npos) slot = "name";
    else if (key.find('#') != std::string::npos) slot = "0";
    const Scene fresh;
    const auto v = read(fresh, slot);
    return v ? format_value(*v) : default_note;
}

const std::vector<ParamSpec>& param_specs() {
    static const std::vector<ParamSpec> specs = make_specs();
    return specs;
}

}  // namespace hopper
