#include "hopper/params.h"

#include "hopper/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace hopper {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

double as_real(const ParamValue& v) {
    if (auto d = std::get_if<double>(&v)) return *d;
    if (auto i = std::get_if<long long>(&v)) return double(*i);
    return 0;
}

struct Builder {
    std::vector<ParamSpec> specs;
    ParamSpec& add(std::string key, ParamType type, std::string unit, std::string help,
                   std::string def) {
        ParamSpec s;
        s.key = std::move(key);
        s.type = type;
        s.unit = std::move(unit);
        s.help = std::move(help);
        s.default_text = std::move(def);
        specs.push_back(std::move(s));
        return specs.back();
    }
    ParamSpec& real(std::string key, std::string unit, double lo, double hi, std::string help,
                    std::string def, std::function<double&(Scene&, const std::string&)> ref) {
        auto& s = add(std::move(key), ParamType::real, std::move(unit), std::move(help), std::move(def));
        s.lo = lo;
        s.hi = hi;
        s.apply = [ref](Scene& sc, const std::string& slot, const ParamValue& v) { ref(sc, slot) = as_real(v); };
        s.read = [ref](const Scene& sc, const std::string& slot) -> std::optional<ParamValue> {
            return ref(const_cast<Scene&>(sc), slot);
        };
        return s;
    }
    ParamSpec& vec(std::string key, std::string unit, std::string help, std::string def,
                   std::function<Vec3&(Scene&, const std::string&)> ref) {
        auto& s = add(std::move(key), ParamType::vec3, std::move(unit), std::move(help), std::move(def));
        s.apply = [ref](Scene& sc, const std::string& slot, const ParamValue& v) { ref(sc, slot) = std::get<Vec3>(v); };
        s.read = [ref](const Scene& sc, const std::string& slot) -> std::optional<ParamValue> {
            return ref(const_cast<Scene&>(sc), slot);
        };
        return s;
    }
};

Material& material_slot(Scene& s, const std::string& name) {
    if (!s.materials.count(name)) {
        s.materials[name].name = name;
        s.material_order.push_back(name);
    }
    return s.materials[name];
}
WallSpec& wall_slot(Scene& s, const std::string& name) {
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

std::vector<ParamSpec> make_specs() {
    Builder b;
    // --- scene -------------------------------------------------------------------------
    {
        auto& s = b.add("scene.name", ParamType::string, "-", "Name of the scene, used in outputs.", "\"scene\"");
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.name = std::get<std::string>(v); };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> { return sc.name; };
        auto& d = b.add("scene.description", ParamType::string, "-", "Free text: where the scene's numbers come from.", "\"\"");
        d.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.description = std::get<std::string>(v); };
    }
    // --- simulation --------------------------------------------------------------------
    {
        auto& s = b.add("simulation.dt", ParamType::real, "s",
                        "Time step, or \"auto\" for dt_safety times the critical time step of the particles present.",
                        "2e-5");
        s.lo = 0; s.lo_open = true; s.hi = 1e-2;
        s.choices = {"auto"};
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) {
            if (auto str = std::get_if<std::string>(&v)) { sc.dt_text = *str; }
            else { sc.model.dt = as_real(v); std::ostringstream o; o << sc.model.dt; sc.dt_text = o.str(); }
        };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> { return sc.model.dt; };
    }
    b.real("simulation.dt_safety", "-", 0.01, 1.0,
           "Largest allowed dt as a fraction of the Rayleigh time of the smallest particle present.",
           "0.5", [](Scene& s, const std::string&) -> double& { return s.dt_safety; }).lo_open = false;
    b.real("simulation.impact_speed", "m/s", 0, 1e3,
           "Largest expected impact speed, for the Hertz contact duration reported beside the critical time step; "
           "0: free fall over the bed or fill height.",
           "0", [](Scene& s, const std::string&) -> double& { return s.impact_speed; });
    b.real("simulation.max_overlap_ratio", "-", 0, 1,
           "Guard: stop the run when an overlap exceeds this fraction of the smaller radius (contacts too soft or dt too "
           "large); 0 turns it off.",
           "0.35", [](Scene& s, const std::string&) -> double& { return s.model.max_overlap_ratio; });
    b.real("simulation.max_initial_overlap", "-", 0, 1,
           "Refuse to start when the initial state overlaps by more than this fraction of the smaller radius (a bad fill "
           "would fling particles off); 0 turns the check off.",
           "0.05", [](Scene& s, const std::string&) -> double& { return s.max_initial_overlap; });
    b.real("simulation.max_energy_rise", "-", 0, 1e3,
           "Guard: stop the run when the total energy rises above its lowest value by more than this fraction of the largest "
           "kinetic plus elastic energy, with no energy input (an unstable time step); 0 turns it off.",
           "0.5", [](Scene& s, const std::string&) -> double& { return s.model.max_energy_rise; });
    {
        auto& s = b.add("simulation.energy_check_every", ParamType::integer, "-",
                        "Steps between two looks of the energy guard (each costs one pass over the contacts).", "500");
        s.lo = 1; s.hi = 1e9;
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.model.energy_check_every = std::uint64_t(std::get<long long>(v)); };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> { return (long long)sc.model.energy_check_every; };
    }
    {
        auto& s = b.add("simulation.allow_large_dt", ParamType::boolean, "-",
                        "Run even when dt exceeds dt_safety times the critical time step (a warning instead of a refusal).", "false");
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.allow_large_dt = std::get<bool>(v); };
    }
    {
        auto& s = b.real("simulation.end_time", "s", 0, 1e4,
                         "Simulated time at which the run ends. Hopper scenes run until the discharge ends unless this is set.", "0.1",
                         [](Scene& s, const std::string&) -> double& { return s.end_time; });
        auto inner = s.apply;
        s.apply = [inner](Scene& sc, const std::string& n, const ParamValue& v) { inner(sc, n, v); sc.end_time_set = true; };
    }
    {
        auto& s = b.add("simulation.threads", ParamType::integer, "-",
                        "Worker threads of the engine; 0 takes the number of hardware threads. Overridden by --threads.", "0");
        s.lo = 0; s.hi = 4096;
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.model.threads = int(std::get<long long>(v)); };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> { return (long long)sc.model.threads; };
    }
    {
        auto& s = b.add("simulation.seed", ParamType::integer, "-", "Random seed of every generator of the scene.", "1");
        s.lo = 0; s.hi = 9.2e18;
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.seed = std::get<long long>(v); };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> { return sc.seed; };
    }
    b.vec("simulation.gravity", "m/s^2", "Gravitational acceleration.", "[0, 0, -9.81]",
          [](Scene& s, const std::string&) -> Vec3& { return s.model.gravity; });
    b.real("simulation.skin", "m", 0, 1,
           "Verlet skin of a pair in the neighbour lists (each particle carries a share of it; the lists are rebuilt when a particle has "
           "moved more than its share). 0: 0.4 of the mean diameter with the adaptive skin, 0.1 with a fixed one.",
           "0", [](Scene& s, const std::string&) -> double& { return s.model.skin; });
    b.real("simulation.skin_steps", "steps", 0, 1e4,
           "Adaptive skin: each particle's share of the skin is what it travels in this many steps at its speed at the list build, "
           "between skin/20 and skin/2 (slow particles get thin shells, fast ones thick: fewer listed pairs and rebuilds). 0: a fixed "
           "skin, skin/2 for every particle.",
           "100", [](Scene& s, const std::string&) -> double& { return s.model.skin_steps; });
    {
        auto& s = b.add("simulation.clamp_normal_force", ParamType::boolean, "-",
                        "Clamp the total normal force at zero (no attraction at the end of a contact). Off by default: "
                        "the damping of Table 1 then gives exactly the set restitution; on, low restitutions rebound higher "
                        "(e = 0.1 gives about 0.25). See docs/contact-model.md.", "false");
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.model.clamp_normal_force = std::get<bool>(v); };
    }
    {
        auto& s = b.add("simulation.record_forces", ParamType::boolean, "-",
                        "Keep the sum of contact force magnitudes per particle (collision force). Costs time; switched on "
                        "automatically when an output or colour needs it.", "false");
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.model.record_forces = std::get<bool>(v); };
    }
    // --- domain ------------------------------------------------------------------------
    b.vec("domain.lo", "m", "Lower corner of the domain (used along periodic axes).", "[-1, -1, -1]",
          [](Scene& s, const std::string&) -> Vec3& { return s.model.domain.lo; });
    b.vec("domain.hi", "m", "Upper corner of the domain.", "[1, 1, 1]",
          [](Scene& s, const std::string&) -> Vec3& { return s.model.domain.hi; });
    {
        auto& s = b.add("domain.periodic", ParamType::bool3, "-",
                        "Periodic boundaries along x, y, z (positions wrap into [lo, hi)).", "[false, false, false]");
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.model.domain.periodic = std::get<std::array<bool, 3>>(v); };
    }
    b.real("output.every", "s", 0, 1e4, "Interval of the time-series rows (time, energies, contacts).", "1e-3",
           [](Scene& s, const std::string&) -> double& { return s.output_every; }).lo_open = true;
    auto flag = [&](const std::string& key, const std::string& help, const std::string& def, bool Scene::Output::*m) {
        auto& s = b.add(key, ParamType::boolean, "-", help, def);
        s.apply = [m](Scene& sc, const std::string&, const ParamValue& v) { sc.output.*m = std::get<bool>(v); };
        s.read = [m](const Scene& sc, const std::string&) -> std::optional<ParamValue> { return sc.output.*m; };
    };
    flag("output.snapshots",
         "Write particle snapshots (position, velocity, angular velocity, diameter, collision force, id) into run.h5 "
         "(with the sidecar run.xdmf for ParaView) every output.snapshot_every. false: run.h5 holds the scene, the PSD "
         "and the time series only. See docs/output-format.md.", "true", &Scene::Output::snapshots);
    b.real("output.snapshot_every", "s", 0, 1e4,
           "Interval of the particle snapshots (run.h5, run.xdmf and the VTK files). Larger values thin the output.", "0.05",
           [](Scene& s, const std::string&) -> double& { return s.output.snapshot_every; }).lo_open = true;
    flag("output.vtk",
         "Also write each snapshot as vtk/particles_NNNNNN.vtp, the walls as vtk/walls.vtp and the collection "
         "particles.pvd (binary, zlib-compressed VTK XML for ParaView).", "true", &Scene::Output::vtk);
    b.real("output.checkpoint_every", "s", 0, 1e5,
           "Interval of simulated time between checkpoints (checkpoint.h5, written atomically; hopperdem run --resume "
           "continues from it). 0: only on SIGINT or SIGTERM.", "0.5",
           [](Scene& s, const std::string&) -> double& { return s.output.checkpoint_every; });
    flag("output.analyze",
         "Run hopperdem analyze on the run directory at the end of the run (needs snapshots of the discharge).", "false",
         &Scene::Output::analyze);
    b.real("analysis.bin_size", "m", 0, 1, "Size of the square (r, z) bins of the velocity map and of the radial force profile.",
           "0.01", [](Scene& s, const std::string&) -> double& { return s.analysis.bin_size; }).lo_open = true;
    b.real("analysis.z_profile", "m", 0, 100,
           "Height of the radial collision-force profile; 0: the hopper's cone height (0.052 m for the seed).", "0",
           [](Scene& s, const std::string&) -> double& { return s.analysis.z_profile; });
    b.real("analysis.slab", "m", 0, 1, "Thickness of the slab around analysis.z_profile whose particles make the force profile.",
           "0.01", [](Scene& s, const std::string&) -> double& { return s.analysis.slab; }).lo_open = true;
    b.real("analysis.mass_fraction", "-", 0, 1,
           "The analysis window: the snapshots after the outlet opened until this fraction of the finally discharged mass "
           "has left (the seed's first half: 0.5).", "0.5",
           [](Scene& s, const std::string&) -> double& { return s.analysis.mass_fraction; }).lo_open = true;
    {
        auto& s = b.add("render.view", ParamType::choice, "-",
                        "Named camera view of rendered frames: side (a section through the axis, cut-away on), top, iso. "
                        "hopperdem render --view overrides it.", "\"side\"");
        s.choices = {"side", "top", "iso"};
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.render_view = std::get<std::string>(v); };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> { return sc.render_view; };
    }
    // --- materials ---------------------------------------------------------------------
    b.real("materials.*.youngs_modulus", "Pa", 0, 1e13, "Young's modulus Y of a particle material (Table 2: 0.1 GPa).", "1e8",
           [](Scene& s, const std::string& n) -> double& { return material_slot(s, n).youngs_modulus; }).lo_open = true;
    b.real("materials.*.poisson_ratio", "-", -1, 0.5, "Poisson's ratio v (Table 2: 0.25).", "0.25",
           [](Scene& s, const std::string& n) -> double& { return material_slot(s, n).poisson_ratio; }).lo_open = true;
    b.real("materials.*.density", "kg/m^3", 0, 1e5, "Particle density (Table 2: 2460).", "2460",
           [](Scene& s, const std::string& n) -> double& { return material_slot(s, n).density; }).lo_open = true;
    b.real("wall_material.youngs_modulus", "Pa", 0, 1e13, "Young's modulus of every wall.", "1e8",
           [](Scene& s, const std::string&) -> double& { return s.model.wall_material.youngs_modulus; }).lo_open = true;
    b.real("wall_material.poisson_ratio", "-", -1, 0.5, "Poisson's ratio of every wall.", "0.25",
           [](Scene& s, const std::string&) -> double& { return s.model.wall_material.poisson_ratio; }).lo_open = true;
    // --- contact -----------------------------------------------------------------------
    for (int wall = 0; wall < 2; ++wall) {
        const std::string base = wall ? "contact.particle_wall." : "contact.particle_particle.";
        const std::string who = wall ? "particle-wall" : "particle-particle";
        auto& e = b.real(base + "restitution", "-", 0, 1, "Coefficient of " + who + " restitution e (Table 2: 0.99).", "0.99",
                         [wall](Scene& s, const std::string&) -> double& { return inter(s, wall).restitution; });
        e.lo_open = true;
        b.real(base + "friction", "-", 0, 10, "Coefficient of " + who + " static (Coulomb) friction mu_s (Table 2: 0.6). 0 turns the tangential force off.", "0.6",
               [wall](Scene& s, const std::string&) -> double& { return inter(s, wall).friction; });
        b.real(base + "rolling_friction", "-", 0, 10,
               "Coefficient of " + who + " rolling friction mu_r (Table 2: " + (wall ? "0.05" : "0.01") + "). 0 turns the rolling torque off.",
               wall ? "0.05" : "0.01",
               [wall](Scene& s, const std::string&) -> double& { return inter(s, wall).rolling_friction; });
    }
    // --- walls -------------------------------------------------------------------------
    {
        auto& s = b.add("walls.*.type", ParamType::choice, "-",
                        "Wall type: plane (infinite), rect (bounded plane), disc, annulus (a plane with a circular hole: the outlet), "
                        "cylinder (inside), cone (inside of a frustum: the hopper), gate (a disc that closes the outlet until open_time or a command), "
                        "mesh (triangles from an STL file).", "");
        s.choices = {"plane", "rect", "disc", "annulus", "cylinder", "cone", "gate", "mesh"};
        s.apply = [](Scene& sc, const std::string& n, const ParamValue& v) { wall_slot(sc, n).type = std::get<std::string>(v); };
    }
    auto wreal = [&](const std::string& k, const std::string& unit, double lo, double hi, const std::string& help,
                     std::vector<std::string> types, double WallSpec::*m, bool lo_open) {
        auto& s = b.real("walls.*." + k, unit, lo, hi, help, "",
                         [m](Scene& sc, const std::string& n) -> double& { return wall_slot(sc, n).*m; });
        s.wall_types = std::move(types);
        s.lo_open = lo_open;
        auto inner = s.apply;
        s.apply = [inner, k](Scene& sc, const std::string& n, const ParamValue& v) { inner(sc, n, v); wall_slot(sc, n).given.insert(k); };
    };
    auto wvec = [&](const std::string& k, const std::string& unit, const std::string& help, std::vector<std::string> types,
                    Vec3 WallSpec::*m, const std::string& def) {
        auto& s = b.vec("walls.*." + k, unit, help, def, [m](Scene& sc, const std::string& n) -> Vec3& { return wall_slot(sc, n).*m; });
        s.wall_types = std::move(types);
        auto inner = s.apply;
        s.apply = [inner, k](Scene& sc, const std::string& n, const ParamValue& v) { inner(sc, n, v); wall_slot(sc, n).given.insert(k); };
    };
    wvec("point", "m", "plane: a point on it; rect, disc, annulus, gate: the centre; cylinder, cone: the centre of the bottom end.",
         {"plane", "rect", "disc", "annulus", "cylinder", "cone", "gate"}, &WallSpec::point, "[0, 0, 0]");
    wvec("normal", "-", "plane, rect: the normal; disc, annulus, gate, cylinder, cone: the axis (from the bottom end up). Normalised on load.",
         {"plane", "rect", "disc", "annulus", "cylinder", "cone", "gate"}, &WallSpec::normal, "[0, 0, 1]");
    wvec("u", "-", "rect: the in-plane direction of half_u (made orthogonal to the normal).", {"rect"}, &WallSpec::u, "[1, 0, 0]");
    wreal("half_u", "m", 0, 1e3, "rect: half size along u.", {"rect"}, &WallSpec::half_u, true);
    wreal("half_v", "m", 0, 1e3, "rect: half size along normal x u.", {"rect"}, &WallSpec::half_v, true);
    wreal("radius", "m", 0, 1e3, "disc, gate, cylinder: radius; annulus: outer radius.", {"disc", "gate", "cylinder", "annulus"}, &WallSpec::radius, true);
    wreal("inner_radius", "m", 0, 1e3, "annulus: radius of the hole.", {"annulus"}, &WallSpec::inner_radius, true);
    wreal("r_bottom", "m", 0, 1e3, "cone: radius at the bottom end (the outlet radius for a hopper).", {"cone"}, &WallSpec::r_bottom, false);
    wreal("r_top", "m", 0, 1e3, "cone: radius at the top end.", {"cone"}, &WallSpec::r_top, false);
    wreal("height", "m", 0, 1e3, "cylinder, cone: length along the axis.", {"cylinder", "cone"}, &WallSpec::height, true);
    wreal("open_time", "s", -1, 1e4, "gate: simulated time at which it opens; -1: only on command.", {"gate"}, &WallSpec::open_time, false);
    wreal("scale", "-", 0, 1e6, "mesh: factor from the file's units to metres (0.001 for millimetres).", {"mesh"}, &WallSpec::scale, true);
    wvec("offset", "m", "mesh: shift applied after scaling.", {"mesh"}, &WallSpec::offset, "[0, 0, 0]");
    {
        auto& s = b.add("walls.*.outlet", ParamType::boolean, "-", "annulus: marks its hole as an outlet (for the renderer and outputs; the [hopper] scenario builds, counts and removes its own outlet).", "false");
        s.wall_types = {"annulus"};
        s.apply = [](Scene& sc, const std::string& n, const ParamValue& v) { wall_slot(sc, n).outlet = std::get<bool>(v); wall_slot(sc, n).given.insert("outlet"); };
        auto& f = b.add("walls.*.file", ParamType::string, "-", "mesh: path of an ASCII or binary STL file, relative to the scene file.", "");
        f.wall_types = {"mesh"};
        f.apply = [](Scene& sc, const std::string& n, const ParamValue& v) { wall_slot(sc, n).file = std::get<std::string>(v); wall_slot(sc, n).given.insert("file"); };
    }
    // --- hopper scenario -----------------------------------------------------------------
    auto hreal = [&](const std::string& key, const std::string& unit, double lo, double hi, bool lo_open,
                     const std::string& help, const std::string& def, std::function<double&(Scene&)> ref) {
        auto& s = b.real(key, unit, lo, hi, help, def, [ref](Scene& sc, const std::string&) -> double& { return ref(sc); });
        s.lo_open = lo_open;
        auto inner = s.apply;
        s.apply = [inner](Scene& sc, const std::string& n, const ParamValue& v) { inner(sc, n, v); sc.has_hopper = true; };
    };
    hreal("hopper.cylinder_diameter", "m", 0, 100, true, "Diameter of the cylindrical section (Table 2: 0.24).", "0.24",
          [](Scene& s) -> double& { return s.hopper.cylinder_diameter; });
    hreal("hopper.outlet_diameter", "m", 0, 100, true, "Outlet diameter D0 (Table 2: 0.06).", "0.06",
          [](Scene& s) -> double& { return s.hopper.outlet_diameter; });
    hreal("hopper.cone_angle", "deg", 0, 89, true,
          "Half angle of the cone, measured from the vertical axis (Table 2: 60). The cone height follows: (D - D0)/2 / tan(angle) = 0.052 m for the seed.",
          "60", [](Scene& s) -> double& { return s.hopper.cone_angle_deg; });
    hreal("hopper.cylinder_top", "m", 0, 100, false, "Height of the cylinder's top above the outlet plane; 0 leaves room for the fill.", "0",
          [](Scene& s) -> double& { return s.hopper.cylinder_top; });
    hreal("psd.mean_diameter", "m", 0, 10, true, "Arithmetic number-mean diameter mu of the lognormal PSD (seed: 0.005).", "0.005",
          [](Scene& s) -> double& { return s.psd.mean_diameter; });
    hreal("psd.sigma_over_mu", "-", 0, 2, false, "PSD width sigma/mu by number (seed: 0, 0.1, 0.3, 0.5, 0.7); 0 is monodisperse.", "0.3",
          [](Scene& s) -> double& { return s.psd.sigma_over_mu; });
    hreal("psd.d_min", "m", 0, 10, false, "Lower truncation of the PSD; 0: 0.4 mu. The smallest particles set the time step.", "0",
          [](Scene& s) -> double& { return s.psd.d_min; });
    hreal("psd.d_max", "m", 0, 10, false, "Upper truncation of the PSD; 0: 4 mu (a size ratio of 10 with the default d_min).", "0",
          [](Scene& s) -> double& { return s.psd.d_max; });
    hreal("fill.bed_height", "m", 0, 100, false,
          "Target settled bed height above the outlet plane (Table 2: 0.474), as an equivalent flat surface (docs/hopper.md); 0: fill to fill.count.",
          "0.474", [](Scene& s) -> double& { return s.fill.bed_height; });
    {
        auto& c = b.add("fill.count", ParamType::integer, "-", "Number of particles, used when fill.bed_height = 0.", "0");
        c.lo = 0; c.hi = 1e8;
        c.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.fill.count = std::get<long long>(v); sc.has_hopper = true; };
        c.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> { return sc.fill.count; };
    }
    hreal("fill.ke_threshold", "J", 0, 1, true, "The bed counts as settled when the mean kinetic energy per particle is below this.", "1e-8",
          [](Scene& s) -> double& { return s.fill.ke_threshold; });
    hreal("fill.max_time", "s", 0, 1e4, true, "Longest filling and settling time; the run goes on (with a note) if the bed has not settled by then.", "10",
          [](Scene& s) -> double& { return s.fill.max_time; });
    hreal("fill.packing_guess", "-", 0.1, 0.74, false, "Packing fraction assumed to size the first batch for a target bed height.", "0.6",
          [](Scene& s) -> double& { return s.fill.packing_guess; });
    hreal("fill.placement_packing", "-", 0.05, 0.35, false, "Packing fraction of the random sequential placement region above the outlet.", "0.3",
          [](Scene& s) -> double& { return s.fill.placement_packing; });
    hreal("fill.batch_height", "m", 0, 100, false,
          "Batched fill: 0 places the whole fill in one loose column from the outlet up; > 0 places it in successive batches, "
          "each in a loose region at most this tall just above the bed, the next released once the last has landed, so that "
          "large particles land slowly (about sqrt(2 g h)) on small ones (docs/hopper.md). At least 2 psd.d_max when set.",
          "0", [](Scene& s) -> double& { return s.fill.batch_height; });
    hreal("discharge.open_delay", "s", 0, 1e4, false, "Time between the settled bed and the opening of the outlet.", "0",
          [](Scene& s) -> double& { return s.discharge.open_delay; });
    {
        auto& s = b.add("discharge.auto_open", ParamType::boolean, "-",
                        "Open the outlet by itself once the bed has settled (after open_delay). The GUI sets it false and waits "
                        "for its Open command (key O).", "true");
        s.apply = [](Scene& sc, const std::string&, const ParamValue& v) { sc.discharge.auto_open = std::get<bool>(v); };
        s.read = [](const Scene& sc, const std::string&) -> std::optional<ParamValue> { return sc.discharge.auto_open; };
    }
    hreal("discharge.remove_below", "m", 0, 10, true, "Particles this far below the outlet plane are counted as discharged and removed.", "0.05",
          [](Scene& s) -> double& { return s.discharge.remove_below; });
    hreal("discharge.fit_from", "-", 0, 1, false, "Start of the rate fit window, as a fraction of the mass that leaves.", "0.2",
          [](Scene& s) -> double& { return s.discharge.fit_from; });
    hreal("discharge.fit_to", "-", 0, 1, false, "End of the rate fit window, as a fraction of the mass that leaves.", "0.8",
          [](Scene& s) -> double& { return s.discharge.fit_to; });
    hreal("discharge.stall_time", "s", 0, 1e4, true, "The discharge ends when no particle has left for this long (a jam or an empty hopper).", "1",
          [](Scene& s) -> double& { return s.discharge.stall_time; });
    hreal("discharge.max_time", "s", 0, 1e5, true, "Longest discharge.", "60",
          [](Scene& s) -> double& { return s.discharge.max_time; });
    hreal("discharge.sample_every", "s", 0, 10, true, "Interval of the discharged-mass time series.", "0.01",
          [](Scene& s) -> double& { return s.discharge.sample_every; });
    hreal("beverloo.c", "-", 0, 10, true, "Beverloo's discharge coefficient C (default 0.58).", "0.58",
          [](Scene& s) -> double& { return s.discharge.beverloo_c; });
    hreal("beverloo.k", "-", 0, 10, false, "Beverloo's empty-annulus coefficient k (default 1.5).", "1.5",
          [](Scene& s) -> double& { return s.discharge.beverloo_k; });
    // --- explicit particles ------------------------------------------------------------
    b.vec("particles.#.position", "m", "Explicit particle: centre position.", "[0, 0, 0]",
          [](Scene& s, const std::string& i) -> Vec3& { return particle_slot(s, i).position; });
    b.vec("particles.#.velocity", "m/s", "Explicit particle: velocity.", "[0, 0, 0]",
          [](Scene& s, const std::string& i) -> Vec3& { return particle_slot(s, i).velocity; });
    b.vec("particles.#.angular_velocity", "rad/s", "Explicit particle: angular velocity.", "[0, 0, 0]",
          [](Scene& s, const std::string& i) -> Vec3& { return particle_slot(s, i).angular_velocity; });
    b.real("particles.#.diameter", "m", 0, 10, "Explicit particle: diameter.", "0.005",
           [](Scene& s, const std::string& i) -> double& { return particle_slot(s, i).diameter; }).lo_open = true;
    {
        auto& s = b.add("particles.#.material", ParamType::string, "-", "Explicit particle: material name (default: the first material).", "");
        s.apply = [](Scene& sc, const std::string& i, const ParamValue& v) { particle_slot(sc, i).material = std::get<std::string>(v); };
    }
    return b.specs;
}

bool match(const std::string& pattern, const std::string& key, std::string* slot) {
    // Segment-wise match; '*' matches any name, '#' any non-negative integer.
    std::size_t pi = 0, ki = 0;
    std::string found;
    while (pi <= pattern.size() && ki <= key.size()) {
        const std::size_t pe = std::min(pattern.find('.', pi), pattern.size());
        const std::size_t ke = std::min(key.find('.', ki), key.size());
        const std::string ps = pattern.substr(pi, pe - pi), ks = key.substr(ki, ke - ki);
        if (ps == "*") {
            if (ks.empty()) return false;
            found = ks;
        } else if (ps == "#") {
            if (ks.empty() || !std::all_of(ks.begin(), ks.end(), ::isdigit)) return false;
            found = ks;
        } else if (ps != ks) {
            return false;
        }
        const bool pend = pe == pattern.size(), kend = ke == key.size();
        if (pend || kend) {
            if (pend && kend) { if (slot) *slot = found; return true; }
            return false;
        }
        pi = pe + 1;
        ki = ke + 1;
    }
    return false;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
    std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        cur[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j)
            cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] != b[j - 1] ? 1 : 0)});
        std::swap(prev, cur);
    }
    return prev[b.size()];
}

std::string fmt_num(double x) {
    if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
    std::ostringstream o;
    o << x;
    return o.str();
}

}  // namespace

std::string ParamSpec::range_text() const {
    switch (type) {
        case ParamType::real:
        case ParamType::integer: {
            std::string s = (lo_open ? "(" : "[") + fmt_num(lo) + ", " + fmt_num(hi) + (hi_open ? ")" : "]");
            if (!choices.empty()) s += " or \"" + choices[0] + "\"";
            return s;
        }
        case ParamType::boolean: return "true or false";
        case ParamType::string: return "a string";
        case ParamType::vec3: return "an array of 3 numbers";
        case ParamType::bool3: return "an array of 3 booleans";
        case ParamType::choice: {
            std::string s = "one of";
            for (auto& c : choices) s += " \"" + c + "\"";
            return s;
        }
    }
    return "";
}

const std::vector<ParamSpec>& param_specs() {
    static const std::vector<ParamSpec> specs = make_specs();
    return specs;
}

const ParamSpec* find_param(const std::string& key, std::string* slot) {
    for (const auto& s : param_specs())
        if (match(s.key, key, slot)) return &s;
    return nullptr;
}

std::string nearest_key(const std::string& key) {
    // Compare with each record, its wildcard replaced by the key's own segment there.
    std::string best;
    std::size_t best_d = std::string::npos;
    for (const auto& s : param_specs()) {
        std::string cand = s.key;
        const auto star = cand.find_first_of("*#");
        if (star != std::string::npos) {
            // take the key's segment at the same position
            std::size_t seg = std::count(cand.begin(), cand.begin() + star, '.');
            std::size_t pos = 0;
            for (std::size_t k = 0; k < seg && pos != std::string::npos; ++k) pos = key.find('.', pos) + 1;
            std::string name = "name";
            if (pos != std::string::npos && pos > 0 && pos <= key.size()) name = key.substr(pos, key.find('.', pos) - pos);
            else if (seg == 0) name = key.substr(0, key.find('.'));
            cand.replace(star, 1, name);
        }
        const std::size_t d = edit_distance(cand, key);
        if (d < best_d) { best_d = d; best = cand; }
    }
    return best;
}

std::string check_value(const ParamSpec& spec, const ParamValue& v) {
    auto bad_type = [&] { return "must be " + spec.range_text(); };
    switch (spec.type) {
        case ParamType::real:
        case ParamType::integer: {
            if (auto s = std::get_if<std::string>(&v)) {
                if (std::find(spec.choices.begin(), spec.choices.end(), *s) != spec.choices.end()) return "";
                return bad_type();
            }
            if (spec.type == ParamType::integer && !std::holds_alternative<long long>(v)) return "must be an integer in " + spec.range_text();
            if (!std::holds_alternative<double>(v) && !std::holds_alternative<long long>(v)) return bad_type();
            const double x = as_real(v);
            if (!std::isfinite(x)) return "must be a finite number in " + spec.range_text();
            const bool lo_ok = spec.lo_open ? x > spec.lo : x >= spec.lo;
            const bool hi_ok = spec.hi_open ? x < spec.hi : x <= spec.hi;
            if (!lo_ok || !hi_ok) return "is out of range: allowed " + spec.range_text() + (spec.unit != "-" ? " " + spec.unit : "");
            return "";
        }
        case ParamType::boolean: return std::holds_alternative<bool>(v) ? "" : bad_type();
        case ParamType::string: return std::holds_alternative<std::string>(v) ? "" : bad_type();
        case ParamType::vec3: {
            if (auto p = std::get_if<Vec3>(&v)) return p->allFinite() ? "" : "must hold finite numbers";
            return bad_type();
        }
        case ParamType::bool3: return std::holds_alternative<std::array<bool, 3>>(v) ? "" : bad_type();
        case ParamType::choice: {
            if (auto s = std::get_if<std::string>(&v))
                if (std::find(spec.choices.begin(), spec.choices.end(), *s) != spec.choices.end()) return "";
            return "must be " + spec.range_text();
        }
    }
    return "";
}

std::string format_value(const ParamValue& v) {
    std::ostringstream o;
    std::visit([&](const auto& x) {
        using T = std::decay_t<decltype(x)>;
        if constexpr (std::is_same_v<T, Vec3>) o << "[" << x.x() << ", " << x.y() << ", " << x.z() << "]";
        else if constexpr (std::is_same_v<T, std::array<bool, 3>>) o << "[" << x[0] << ", " << x[1] << ", " << x[2] << "]";
        else if constexpr (std::is_same_v<T, std::string>) o << '"' << x << '"';
        else if constexpr (std::is_same_v<T, bool>) o << (x ? "true" : "false");
        else o << x;
    }, v);
    return o.str();
}

std::string params_markdown() {
    std::ostringstream o;
    o << "| key | unit | allowed | default | meaning |\n|---|---|---|---|---|\n";
    for (const auto& s : param_specs()) {
        std::string help = s.help;
        if (!s.wall_types.empty()) {
            std::string t;
            for (auto& w : s.wall_types) t += (t.empty() ? "" : ", ") + w;
            help += " (types: " + t + ")";
        }
        o << "| `" << s.key << "` | " << s.unit << " | " << s.range_text() << " | "
          << (s.default_text.empty() ? "required" : "`" + s.default_text + "`") << " | " << help << " |\n";
    }
    return o.str();
}

}  // namespace hopper
