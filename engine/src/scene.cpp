#include "hopper/scene.h"

#include "hopper/io/files.h"
#include "hopper/params.h"

#include <Eigen/Geometry>
#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <thread>

#include <unistd.h>

namespace hopper {

namespace {

struct Loader {
    std::string file;
    std::map<std::string, std::string> where;  // key -> "file:line" or "--set"
    std::set<std::string> from_set;

    std::string at(const std::string& key, const toml::node& n) const {
        if (from_set.count(key)) return "--set " + key;
        const auto& src = n.source();
        return file + ":" + std::to_string(src.begin.line);
    }

    std::optional<ParamValue> to_value(const toml::node& n) {
        if (auto v = n.as_integer()) return ParamValue((long long)v->get());
        if (auto v = n.as_floating_point()) return ParamValue(v->get());
        if (auto v = n.as_boolean()) return ParamValue(v->get());
        if (auto v = n.as_string()) return ParamValue(v->get());
        if (auto a = n.as_array()) {
            if (!a->empty() && a->is_homogeneous(toml::node_type::array)) {
                // A table: rows of numbers (psd.classes).
                ParamTable rows;
                for (const auto& row : *a) {
                    rows.emplace_back();
                    for (const auto& e : *row.as_array()) {
                        if (auto i = e.as_integer()) rows.back().push_back(double(i->get()));
                        else if (auto f = e.as_floating_point()) rows.back().push_back(f->get());
                        else return std::nullopt;
                    }
                }
                return ParamValue(std::move(rows));
            }
            if (a->size() == 3 && a->is_homogeneous(toml::node_type::boolean)) {
                std::array<bool, 3> b{};
                for (int k = 0; k < 3; ++k) b[k] = a->get(k)->as_boolean()->get();
                return ParamValue(b);
            }
            if (a->size() == 3) {
                Vec3 v;
                for (int k = 0; k < 3; ++k) {
                    const auto* e = a->get(k);
                    if (auto i = e->as_integer()) v[k] = double(i->get());
                    else if (auto f = e->as_floating_point()) v[k] = f->get();
                    else return std::nullopt;
                }
                return ParamValue(v);
            }
        }
        return std::nullopt;
    }

    std::optional<SceneError> walk(const toml::table& t, const std::string& prefix, Scene& scene) {
        for (const auto& [k, node] : t) {
            const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
            if (auto sub = node.as_table()) {
                if (auto e = walk(*sub, key, scene)) return e;
                continue;
            }
            if (auto arr = node.as_array(); arr && arr->is_array_of_tables() && !arr->empty()) {
                for (std::size_t i = 0; i < arr->size(); ++i)
                    if (auto e = walk(*arr->get(i)->as_table(), key + "." + std::to_string(i), scene)) return e;
                continue;
            }
            std::string slot;
            const ParamSpec* spec = find_param(key, &slot);
            if (!spec) {
                return SceneError{at(key, node) + ": unknown key '" + key + "'. Did you mean '" + nearest_key(key) +
                                  "'? (every key is listed in docs/scene-format.md, or run 'hopperdem keys')"};
            }
            auto v = to_value(node);
            std::string why;
            if (!v) why = "must be " + spec->range_text();
            else {
                if (spec->type == ParamType::real && std::holds_alternative<long long>(*v)) v = double(std::get<long long>(*v));
                why = check_value(*spec, *v);
            }
            if (!why.empty()) {
                std::ostringstream val;
                if (v) val << format_value(*v);
                else val << "(a value of type " << node.type() << ")";
                return SceneError{at(key, node) + ": key '" + key + "' = " + val.str() + " " + why +
                                  (spec->unit != "-" && !spec->unit.empty() ? " (unit: " + spec->unit + ")" : "") +
                                  ". Meaning: " + spec->help};
            }
            where[key] = at(key, node);
            spec->apply(scene, slot, *v);
        }
        return std::nullopt;
    }
};

std::optional<SceneError> apply_set(toml::table& root, const std::string& assignment, Loader& L) {
    const auto eq = assignment.find('=');
    if (eq == std::string::npos || eq == 0)
        return SceneError{"--set '" + assignment + "': expected key=value, for example --set simulation.dt=1e-5"};
    std::string key = assignment.substr(0, eq);
    std::string value = assignment.substr(eq + 1);
    key.erase(0, key.find_first_not_of(' '));
    key.erase(key.find_last_not_of(' ') + 1);
    std::string slot;
    if (!find_param(key, &slot))
        return SceneError{"--set " + key + ": unknown key '" + key + "'. Did you mean '" + nearest_key(key) + "'?"};
    toml::table parsed;
    try {
        parsed = toml::parse("v = " + value);
    } catch (const toml::parse_error&) {
        parsed = toml::table{};
        parsed.insert("v", value);  // a bare word: a string
    }
    // Walk/create the tables down to the leaf.
    toml::table* t = &root;
    std::size_t pos = 0;
    for (;;) {
        const auto dot = key.find('.', pos);
        const std::string seg = key.substr(pos, dot == std::string::npos ? std::string::npos : dot - pos);
        if (dot == std::string::npos) {
            t->insert_or_assign(seg, *parsed.get("v"));
            break;
        }
        toml::node* next = t->get(seg);
        if (next && next->is_array()) {
            // array of tables: the next segment is the index
            const auto dot2 = key.find('.', dot + 1);
            const std::string idx = key.substr(dot + 1, dot2 - dot - 1);
            auto* arr = next->as_array();
            const std::size_t i = std::stoul(idx);
            if (i >= arr->size())
                return SceneError{"--set " + key + ": the scene has " + std::to_string(arr->size()) + " entries in '" + seg +
                                  "', so index " + idx + " does not exist (indices start at 0)"};
            t = arr->get(i)->as_table();
            pos = dot2 + 1;
            if (dot2 == std::string::npos) return SceneError{"--set " + key + ": a whole table cannot be set"};
            continue;
        }
        if (!next) {
            t->insert_or_assign(seg, toml::table{});
            next = t->get(seg);
        }
        if (!next->is_table()) return SceneError{"--set " + key + ": '" + seg + "' is not a table"};
        t = next->as_table();
        pos = dot + 1;
    }
    L.from_set.insert(key);
    return std::nullopt;
}

std::optional<SceneError> validate_walls(const Scene& s, const Loader& L) {
    static const std::map<std::string, std::vector<std::string>> required = {
        {"plane", {}}, {"rect", {"half_u", "half_v"}}, {"disc", {"radius"}}, {"gate", {"radius"}},
        {"annulus", {"inner_radius", "radius"}}, {"cylinder", {"radius", "height"}},
        {"cone", {"r_bottom", "r_top", "height"}}, {"mesh", {"file"}}};
    for (const auto& [name, w] : s.walls) {
        const std::string base = "walls." + name + ".";
        if (w.type.empty())
            return SceneError{"wall '" + name + "' has no type: add walls." + name + ".type, one of " +
                              find_param("walls.x.type")->range_text()};
        for (const auto& k : w.given) {
            const ParamSpec* spec = find_param(base + k);
            if (spec && !spec->wall_types.empty() &&
                std::find(spec->wall_types.begin(), spec->wall_types.end(), w.type) == spec->wall_types.end()) {
                auto it = L.where.find(base + k);
                std::string types;
                for (auto& t : spec->wall_types) types += (types.empty() ? "" : ", ") + t;
                return SceneError{(it != L.where.end() ? it->second + ": " : "") + "key '" + base + k +
                                  "' does not apply to a wall of type '" + w.type + "' (it applies to: " + types + "); remove it or change the type"};
            }
        }
        for (const auto& k : required.at(w.type))
            if (!w.given.count(k))
                return SceneError{"wall '" + name + "' of type '" + w.type + "' needs key '" + base + k + "' (" +
                                  find_param(base + k)->help + ")"};
        if (w.type == "annulus" && w.inner_radius >= w.radius)
            return SceneError{"wall '" + name + "': inner_radius (" + std::to_string(w.inner_radius) +
                              " m) must be smaller than radius (" + std::to_string(w.radius) + " m)"};
        if (w.normal.norm() == 0) return SceneError{"wall '" + name + "': normal must not be zero"};
    }
    return std::nullopt;
}

std::variant<Scene, SceneError> load_impl(const std::string& text, const std::string& name,
                                          const std::vector<std::string>& sets) {
    Loader L;
    L.file = name;
    toml::table root;
    try {
        root = toml::parse(text, name);
    } catch (const toml::parse_error& e) {
        std::ostringstream o;
        o << name << ":" << e.source().begin.line << ": TOML syntax error: " << e.description();
        return SceneError{o.str()};
    }
    for (const auto& s : sets)
        if (auto e = apply_set(root, s, L)) return *e;
    Scene scene;
    scene.path = name;
    if (auto e = L.walk(root, "", scene)) return *e;
    if (auto e = validate_walls(scene, L)) return *e;
    if (scene.materials.empty()) {
        scene.materials["default"].name = "default";
        scene.material_order.push_back("default");
    }
    for (const auto& p : scene.particles)
        if (!p.material.empty() && !scene.materials.count(p.material))
            return SceneError{"a particle names material '" + p.material + "', which the scene does not define (add [materials." + p.material + "])"};
    if (scene.materials.size() > 1)
        for (std::size_t i = 0; i < scene.particles.size(); ++i)
            if (scene.particles[i].material.empty())
                return SceneError{"particles." + std::to_string(i) + " names no material, and the scene has several: add material = \"...\""};
    if (scene.has_hopper && scene.psd.definition == PsdDefinition::tabulated) {
        // The table defines the PSD: its moments and bounds replace the lognormal's inputs.
        auto& ps = scene.psd;
        std::string why;
        if (!psd_table_moments(ps, ps.mean_diameter, ps.sigma_over_mu, ps.d_min, ps.d_max, why)) return SceneError{why};
        if (ps.d_max <= ps.d_min) ps.sigma_over_mu = 0;  // one size
    } else if (scene.has_hopper && !scene.psd.classes.empty()) {
        return SceneError{"psd.classes is set but psd.definition is \"" + std::string(psd_definition_name(scene.psd.definition)) +
                          "\": set psd.definition = \"tabulated\" to use the table, or remove psd.classes"};
    }
    if (scene.has_hopper) {
        const auto& ps = scene.psd;
        const bool lognormal = ps.definition != PsdDefinition::tabulated;
        if (lognormal && !(ps.lower() < ps.mean_diameter && ps.mean_diameter < ps.upper()) && ps.sigma_over_mu > 0)
            return SceneError{"psd.d_min (" + std::to_string(ps.lower()) + " m) < psd.mean_diameter (" + std::to_string(ps.mean_diameter) +
                              " m) < psd.d_max (" + std::to_string(ps.upper()) + " m) must hold"};
        LogNormal ln;
        std::string why;
        if (lognormal && ps.sigma_over_mu > 0 && !psd_lognormal(ps, ln, why))
            return SceneError{"psd.sigma_over_mu = " + std::to_string(ps.sigma_over_mu) + ": " + why +
                              " (psd.d_min, psd.d_max; or psd.definition = \"lognormal_cut\", which cuts the set lognormal at the bounds)"};
        if (!(scene.discharge.fit_from < scene.discharge.fit_to))
            return SceneError{"discharge.fit_from must be smaller than discharge.fit_to"};
        if (scene.fill.bed_height <= 0 && scene.fill.count <= 0)
            return SceneError{"a hopper scene needs fill.bed_height > 0 or fill.count > 0"};
        if (scene.fill.batch_height > 0 && scene.fill.batch_height < 2 * ps.upper())
            return SceneError{"fill.batch_height = " + std::to_string(scene.fill.batch_height) + " m is too low for the PSD: a batch region must hold two of the largest particles, so it must be 0 (one batch) or at least 2 psd.d_max = " +
                              std::to_string(2 * ps.upper()) + " m; raise it (0.1-0.15 m for the seed's hopper) or set 0"};
        if (scene.hopper.outlet_diameter >= scene.hopper.cylinder_diameter)
            return SceneError{"hopper.outlet_diameter must be smaller than hopper.cylinder_diameter"};
    }
    for (int a = 0; a < 3; ++a)
        if (scene.model.domain.periodic[a] && !(scene.model.domain.hi[a] > scene.model.domain.lo[a]))
            return SceneError{"domain.hi must exceed domain.lo along every periodic axis"};
    return scene;
}

}  // namespace

std::variant<Scene, SceneError> load_scene(const std::string& path, const std::vector<std::string>& sets) {
    std::string text;
    if (!io::read_text_file(path, text))
        return SceneError{"cannot open scene file '" + path + "': check the path (scenes ship in assets/scenes/)"};
    return load_impl(text, path, sets);
}

std::variant<Scene, SceneError> load_scene_text(const std::string& text, const std::string& name,
                                                const std::vector<std::string>& sets) {
    return load_impl(text, name, sets);
}

std::vector<std::string> canonical_sets(const std::string& scene_text, const std::vector<std::string>& sets) {
    std::map<std::string, std::string> last;  // key -> its last assignment
    std::vector<std::string> odd;             // lines without '=': kept for the loader to refuse
    for (const auto& s : sets) {
        const auto eq = s.find('=');
        if (eq == std::string::npos) { odd.push_back(s); continue; }
        std::string k = s.substr(0, eq);
        while (!k.empty() && std::isspace(static_cast<unsigned char>(k.back()))) k.pop_back();
        while (!k.empty() && std::isspace(static_cast<unsigned char>(k.front()))) k.erase(k.begin());
        last[k] = s;
    }
    const auto base = load_scene_text(scene_text, "canonical", {});
    std::vector<std::string> out;
    for (const auto& [k, s] : last) {
        std::string slot;
        const ParamSpec* p = find_param(k, &slot);
        if (p && p->read && std::holds_alternative<Scene>(base)) {
            const auto with = load_scene_text(scene_text, "canonical", {s});
            if (std::holds_alternative<Scene>(with)) {
                const auto a = p->read(std::get<Scene>(base), slot), b = p->read(std::get<Scene>(with), slot);
                if (a && b && format_value(*a) == format_value(*b)) continue;  // the scene's own value
                if (b) { out.push_back(k + "=" + format_value(*b)); continue; }   // as the scene reads it ("0.50": "0.5")
            }
        }
        out.push_back(s);
    }
    out.insert(out.end(), odd.begin(), odd.end());
    return out;
}

std::optional<SceneError> build_model(const Scene& scene, Model& model, Particles& particles) {
    model = scene.model;
    model.materials.clear();
    std::map<std::string, std::uint16_t> mat_index;
    for (const auto& [name, m] : scene.materials) {
        mat_index[name] = std::uint16_t(model.materials.size());
        model.materials.push_back(m);
    }
    model.walls.clear();
    for (const auto& [name, w] : scene.walls) {
        Wall wall;
        wall.name = name;
        wall.type = w.type;
        const Vec3 n = w.normal.normalized();
        if (w.type == "plane") {
            wall.kind = Wall::Kind::plane;
            wall.plane.point = w.point;
            wall.plane.normal = n;
        } else if (w.type == "rect") {
            wall.kind = Wall::Kind::rect;
            Vec3 u = w.u - w.u.dot(n) * n;
            if (u.norm() < 1e-12) return SceneError{"wall '" + name + "': u must not be parallel to the normal"};
            u.normalize();
            wall.rect.centre = w.point;
            wall.rect.u = u;
            wall.rect.v = n.cross(u);
            wall.rect.half_u = w.half_u;
            wall.rect.half_v = w.half_v;
        } else if (w.type == "mesh") {
            wall.kind = Wall::Kind::mesh;
            namespace fs = std::filesystem;
            fs::path file = w.file;
            if (file.is_relative()) file = fs::path(scene.path).parent_path() / file;
            auto mesh = std::make_shared<TriMesh>();
            std::string err;
            if (!read_stl(file.string(), w.scale, w.offset, *mesh, err))
                return SceneError{"wall '" + name + "': " + err};
            wall.mesh = mesh;
        } else {
            wall.kind = Wall::Kind::axi;
            auto& a = wall.axi;
            a.origin = w.point;
            a.axis = n;
            if (w.type == "disc" || w.type == "gate") { a.rho0 = 0; a.rho1 = w.radius; }
            else if (w.type == "annulus") { a.rho0 = w.inner_radius; a.rho1 = w.radius; }
            else if (w.type == "cylinder") { a.rho0 = a.rho1 = w.radius; a.h0 = 0; a.h1 = w.height; }
            else if (w.type == "cone") { a.rho0 = w.r_bottom; a.rho1 = w.r_top; a.h0 = 0; a.h1 = w.height; }
            wall.is_gate = w.type == "gate";
            if (wall.is_gate && w.open_time >= 0) wall.open_time = w.open_time;
            wall.is_outlet = w.outlet;
        }
        model.walls.push_back(std::move(wall));
    }
    particles = Particles{};
    particles.reserve(scene.particles.size());
    std::uint32_t id = 0;
    for (const auto& ps : scene.particles) {
        const std::uint16_t m = ps.material.empty() ? 0 : mat_index.at(ps.material);
        particles.add(ps.position, ps.velocity, ps.angular_velocity, ps.diameter,
                      model.materials[m].density, m, id++);
    }
    if (!particles.radius.empty() || scene.dt_text == "auto") {
        TimeStepInfo info;
        if (auto e = check_time_step(scene, model.materials, particles, info)) return e;
        model.dt = info.dt;
    }
    return std::nullopt;
}

std::optional<SceneError> check_initial_overlap(const Scene& scene, const Simulation& sim) {
    if (scene.max_initial_overlap <= 0 || sim.max_overlap_ratio() <= scene.max_initial_overlap) return std::nullopt;
    std::ostringstream o;
    o << "the initial state overlaps by " << 100 * sim.max_overlap_ratio() << " % of the smaller radius, above simulation.max_initial_overlap ("
      << 100 * scene.max_initial_overlap << " %): released, that stored elastic energy would fling particles off at speed. Fix: place "
      << "the particles further apart (check [[particles]] positions and diameters), or raise simulation.max_initial_overlap";
    return SceneError{o.str()};
}

std::optional<SceneError> check_time_step(const Scene& scene, const std::vector<Material>& materials,
                                          const Particles& particles, TimeStepInfo& info) {
    info.dt = scene.model.dt;
    if (particles.radius.empty()) {
        if (scene.dt_text == "auto") info.dt = 2e-5;
        return std::nullopt;
    }
    double rmin = *std::min_element(particles.radius.begin(), particles.radius.end());
    // The batched fill places later batches after the time step is set: the PSD's lower bound
    // stands for the smallest particle any of them may bring.
    if (scene.has_hopper && scene.fill.batch_height > 0) rmin = std::min(rmin, 0.5 * scene.psd.lower());
    double tr = 1e300;
    for (const auto& m : materials) tr = std::min(tr, rayleigh_time(rmin, m.density, m.youngs_modulus, m.poisson_ratio));
    info.rayleigh = tr;
    info.d_min = 2 * rmin;
    info.safe = scene.dt_safety * tr;
    // Hertz contact duration of two of the smallest particles at the largest expected impact speed.
    double v = scene.impact_speed;
    if (v <= 0 && scene.has_hopper) {
        double h = scene.fill.bed_height > 0 ? scene.fill.bed_height : 0.1;
        if (scene.fill.batch_height > 0) h = std::min(h, scene.fill.batch_height);  // batches fall at most that far
        v = std::sqrt(2 * scene.model.gravity.norm() * h);
    }
    if (v <= 0) for (const auto& pv : particles.v) v = std::max(v, 2 * pv.norm());
    if (v <= 0) v = 1.0;
    info.impact_speed = v;
    {
        double th = 1e300;
        for (const auto& m : materials) {
            const double ms = m.density * 4.0 / 3.0 * kPi * rmin * rmin * rmin;
            th = std::min(th, hertz_contact_time(effective_youngs(m, m), 0.5 * rmin, 0.5 * ms, v));
        }
        info.hertz = th;
    }
    if (scene.dt_text == "auto") {
        info.dt = info.safe;
        info.steps_per_contact = info.hertz / info.dt;
        return std::nullopt;
    }
    info.steps_per_contact = info.hertz / info.dt;
    if (info.dt > info.safe) {
        std::ostringstream o;
        o << "simulation.dt = " << info.dt << " s is too large for the particles present: the smallest (diameter "
          << 2 * rmin << " m) has a Rayleigh time of " << tr << " s, and dt may be at most simulation.dt_safety ("
          << scene.dt_safety << ") times that, " << info.safe << " s";
        if (!scene.allow_large_dt)
            return SceneError{o.str() + ". Fix: set simulation.dt = " + [&] { std::ostringstream q; q.precision(3); q << info.safe; return q.str(); }() +
                              " (or \"auto\"), or simulation.allow_large_dt = true to run anyway."};
        info.note = "warning: " + o.str() + "; running anyway because simulation.allow_large_dt = true (results near the stability limit)";
    }
    return std::nullopt;
}

namespace {

/// A fill the machine cannot hold is refused before any particle is placed: the count it asks for
/// (fill.count, or the bed's volume at fill.packing_guess over the PSD's mean particle volume,
/// from 4,096 draws) at about 1 KiB a particle (docs/performance.md), against three quarters
/// of the physical memory.
std::optional<SceneError> check_fill_memory(const Scene& scene) {
    double n = scene.fill.count;
    if (scene.fill.bed_height > 0) {
        std::mt19937_64 rng(1);
        const std::vector<double> d = sample_psd(scene.psd, 4096, rng);
        double v = 0;
        for (double x : d) v += sphere_volume(x);
        v /= double(std::max<std::size_t>(1, d.size()));
        const double r = 0.5 * scene.hopper.cylinder_diameter;
        n = v > 0 ? scene.fill.packing_guess * kPi * r * r * scene.fill.bed_height / v : 0;
    }
    const double pages = double(sysconf(_SC_PHYS_PAGES)), page = double(sysconf(_SC_PAGE_SIZE));
    const double ram = pages > 0 && page > 0 ? pages * page : 0;
    const double need = n * 1024.0;
    if (!(ram > 0) || need <= 0.75 * ram) return std::nullopt;
    char b[512];
    std::snprintf(b, sizeof b,
                  "the fill asks for about %.3g particles (%s), about %.1f GiB at about 1 KiB each, more than three quarters of "
                  "this machine's %.1f GiB. Fix: a lower fill.bed_height or fill.count, or a larger psd.mean_diameter",
                  n, scene.fill.bed_height > 0 ? "fill.bed_height over the PSD's mean particle volume" : "fill.count",
                  need / 1073741824.0, ram / 1073741824.0);
    return SceneError{b};
}

/// The periodic length a scene needs, known at load: along each periodic axis at least
/// 4 (r_max + s_min), two of the largest diameters and the least skin share (skin/20 with the
/// adaptive skin, whose shares the rebuild caps along a short axis; skin/2 with a fixed one).
/// Above it the run never needs more, however fast its particles move.
std::optional<SceneError> check_periodic_length(const Model& model, double skin, double r_max) {
    const Domain& dom = model.domain;
    if (!dom.any_periodic()) return std::nullopt;
    const bool adaptive = model.skin_steps > 0;
    const double s_min = (adaptive ? 0.05 : 0.5) * skin;
    const double need = (r_max + s_min) / 0.2499999;
    for (int a = 0; a < 3; ++a) {
        const double L = dom.hi[a] - dom.lo[a];
        if (!dom.periodic[a] || L >= need) continue;
        char b[512];
        std::snprintf(b, sizeof b,
                      "domain: the periodic length along %c (%.6g m, domain.lo to domain.hi) is below the %.6g m the largest "
                      "particle (diameter %.6g m) needs: two diameters plus %s of %.3g m. Fix: a longer periodic axis, or "
                      "smaller particles%s",
                      "xyz"[a], L, need, 2 * r_max, adaptive ? "the least skin share (skin/20)" : "the skin", 4 * s_min,
                      adaptive ? "" : ", or the adaptive skin (simulation.skin_steps > 0)");
        return SceneError{b};
    }
    return std::nullopt;
}

}  // namespace

std::variant<RunSetup, SceneError> make_run(const Scene& scene, int threads) {
    if (scene.has_hopper)
        if (auto e = check_fill_memory(scene)) return *e;
    Model model;
    Particles particles;
    if (auto e = build_model(scene, model, particles)) return *e;
    if (threads >= 0) model.threads = threads;
    if (model.threads <= 0) model.threads = int(std::max(1u, std::thread::hardware_concurrency()));
    RunSetup run;
    try {
        if (scene.has_hopper) {
            auto hop = std::make_unique<HopperRun>(model, scene.hopper, scene.psd, scene.fill, scene.discharge,
                                                   std::uint64_t(scene.seed));
            if (auto e = check_time_step(scene, model.materials, hop->sim().particles(), run.dt)) return *e;
            if (auto e = check_periodic_length(hop->sim().model(), hop->sim().skin(), 0.5 * scene.psd.upper())) return *e;
            hop->sim().set_dt(run.dt.dt);
            run.run = std::move(hop);
        } else {
            check_time_step(scene, model.materials, particles, run.dt);
            // Before the simulation is built (its first list build needs the length): the skin as
            // Simulation::default_skin() sets it.
            double r_max = 0;
            for (double r : particles.radius) r_max = std::max(r_max, r);
            if (auto e = check_periodic_length(model, Simulation::default_skin(model, particles), r_max)) return *e;
            auto sim = std::make_unique<Simulation>(std::move(model), std::move(particles));
            if (auto e = check_initial_overlap(scene, *sim)) return *e;
            run.run = std::make_unique<PlainRun>(std::move(sim));
        }
    } catch (const std::exception& e) {
        return SceneError{e.what()};
    }
    if (!scene.has_hopper || scene.end_time_set) run.run->set_end_time(scene.end_time);
    return run;
}

}  // namespace hopper
