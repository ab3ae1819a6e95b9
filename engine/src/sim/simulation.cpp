// Simulation: construction, the model's constants and the kernels chosen for them, and the
// live changes applied between steps (materials, interactions, gates, force recording).
#include "hopper/simulation.h"

#include "sim/workspace.h"
#include "simd/cpu.h"

#include <limits>

namespace hopper {

const char* contact_kernel_isa() { return simd::pair_batch_isa(); }

Simulation::Simulation(Model model, Particles particles)
    : model_(std::move(model)), p_(std::move(particles)), ws_(std::make_unique<Workspace>()) {
    if (model_.materials.empty()) model_.materials.push_back(Material{});
    pool_ = std::make_unique<ThreadPool>(model_.threads);
    skin_ = default_skin();
    p_.set_force_recording(model_.record_forces);
    setup_constants();
    refresh_forces();
    mark_energy_ledger();  // from the start (HopperRun marks it again at the opening)
}

Simulation::~Simulation() = default;

double Simulation::default_skin() const { return default_skin(model_, p_); }

double Simulation::default_skin(const Model& model, const Particles& p) {
    if (model.skin > 0) return model.skin;
    double mean = 0;
    for (double r : p.radius) mean += 2 * r;
    mean = p.size() ? mean / double(p.size()) : 0.005;
    return (model.skin_steps > 0 ? 0.4 : 0.1) * mean;
}

namespace {

using WallFn = void (Simulation::*)(std::size_t, std::size_t, int);
using LedgerFn = void (Simulation::*)();

}  // namespace

void Simulation::setup_constants() {
    const std::size_t nm = model_.materials.size();
    pp_.resize(nm * nm);
    pw_.resize(nm);
    for (std::size_t a = 0; a < nm; ++a) {
        for (std::size_t b = 0; b < nm; ++b)
            pp_[a * nm + b] = make_pair_constants(model_.materials[a], model_.materials[b],
                                                  model_.particle_particle);
        pw_[a] = make_pair_constants(model_.materials[a], model_.wall_material, model_.particle_wall);
    }
    const bool had_tangential = parts_.tangential;
    parts_.tangential = model_.particle_particle.friction > 0 || model_.particle_wall.friction > 0;
    const bool any_mu_r = model_.particle_particle.rolling_friction > 0 || model_.particle_wall.rolling_friction > 0;
    const RollingModel had_rolling = parts_.rolling;
    parts_.rolling = any_mu_r ? model_.rolling_model : RollingModel::none;
    parts_.record_force = model_.record_forces;
    parts_.clamp_normal = model_.clamp_normal_force;
    if (parts_.tangential && !had_tangential) {
        pairs_.hist.assign(pairs_.j.size(), Vec3::Zero());
        loose_.hist.assign(loose_.j.size(), Vec3::Zero());
        wlist_.hist.assign(wlist_.wall.size(), Vec3::Zero());
    } else if (!parts_.tangential) {
        pairs_.hist.clear(); pairs_.hist.shrink_to_fit();
        loose_.hist.clear(); loose_.hist.shrink_to_fit();
        wlist_.hist.clear(); wlist_.hist.shrink_to_fit();
    }
    // The rolling springs exist only with the epsd model (a scene without it pays nothing).
    if (parts_.rolling == RollingModel::epsd && (had_rolling != RollingModel::epsd || pairs_.rhist.size() != pairs_.j.size())) {
        pairs_.rhist.assign(pairs_.j.size(), Vec3::Zero());
        loose_.rhist.assign(loose_.j.size(), Vec3::Zero());
        wlist_.rhist.assign(wlist_.wall.size(), Vec3::Zero());
    } else if (parts_.rolling != RollingModel::epsd) {
        pairs_.rhist.clear(); pairs_.rhist.shrink_to_fit();
        loose_.rhist.clear(); loose_.rhist.shrink_to_fit();
        wlist_.rhist.clear(); wlist_.rhist.shrink_to_fit();
    }
    // The kernel and the stages compiled for exactly the parts this scene uses.
    Workspace& ws = *ws_;
    ws.kernel = simd::pair_batch_kernel(parts_.tangential, parts_.rolling, parts_.clamp_normal);
    ws.uniform_kernel = simd::pair_batch_kernel(parts_.tangential, parts_.rolling, parts_.clamp_normal, true);
    ws.wall_kernel = simd::wall_batch_kernel(parts_.tangential, parts_.rolling, parts_.clamp_normal);
    ws.stages = &simd::stages(model_.vector_pack);
    const bool per = model_.domain.any_periodic();
    ws.pack = per ? &simd::pack_scalar : ws.stages->pack;  // the image shift has no vector stage
    using S = Simulation;
    // Walls: the same law, one instantiation per combination of parts (wall_stage.cpp).
    constexpr RollingModel R0 = RollingModel::none, R1 = RollingModel::relative, R2 = RollingModel::own_spin,
                           R3 = RollingModel::epsd;
    static constexpr WallFn walls[32] = {
#define HOP_W(t, r) &S::wall_contacts<t, r, 0, 0>, &S::wall_contacts<t, r, 0, 1>, &S::wall_contacts<t, r, 1, 0>, &S::wall_contacts<t, r, 1, 1>
        HOP_W(0, R0), HOP_W(0, R1), HOP_W(0, R2), HOP_W(0, R3), HOP_W(1, R0), HOP_W(1, R1), HOP_W(1, R2), HOP_W(1, R3),
#undef HOP_W
    };
    ws.walls = walls[(parts_.tangential ? 16 : 0) + 4 * int(parts_.rolling) + (parts_.record_force ? 2 : 0) +
                     (parts_.clamp_normal ? 1 : 0)];
    static constexpr LedgerFn ledgers[16] = {
#define HOP_L(t, r) &S::ledger_contacts<t, r, 0>, &S::ledger_contacts<t, r, 1>
        HOP_L(0, R0), HOP_L(0, R1), HOP_L(0, R2), HOP_L(0, R3), HOP_L(1, R0), HOP_L(1, R1), HOP_L(1, R2), HOP_L(1, R3),
#undef HOP_L
    };
    ws.ledger = ledgers[(parts_.tangential ? 8 : 0) + 2 * int(parts_.rolling) + (parts_.clamp_normal ? 1 : 0)];
    reset_energy_guard();  // a live change of the contact law changes the elastic energy
}

const char* Simulation::stages_name() const { return ws_->stages->name; }
bool Simulation::vector_pack_active() const { return ws_->pack != &simd::pack_scalar; }

void Simulation::set_interactions(const Interaction& pp, const Interaction& pw) {
    model_.particle_particle = pp;
    model_.particle_wall = pw;
    setup_constants();
}

void Simulation::set_force_recording(bool on) {
    model_.record_forces = on;
    p_.set_force_recording(on);
    setup_constants();
}

void Simulation::set_materials(const std::vector<Material>& particles, const Material& wall) {
    for (std::size_t k = 0; k < model_.materials.size() && k < particles.size(); ++k) {
        const double rho = model_.materials[k].density;
        model_.materials[k] = particles[k];
        model_.materials[k].density = rho;
    }
    model_.wall_material = wall;
    setup_constants();
}

void Simulation::refresh_forces() {
    need_rebuild_ = true;
    ws_->forces_zeroed = false;  // not after a drift: the force pass zeroes them itself
    compute_forces();
    reset_energy_guard();  // the state was edited from outside (particles added, moved)
}

void Simulation::open_gate(const std::string& name) {
    for (auto& w : model_.walls)
        if (w.is_gate && (name.empty() || w.name == name)) w.enabled = false;
}

void Simulation::close_gate(const std::string& name) {
    for (auto& w : model_.walls)
        if (w.is_gate && (name.empty() || w.name == name)) {
            w.enabled = true;
            w.open_time = std::numeric_limits<double>::infinity();
        }
    need_rebuild_ = true;  // the wall lists hold enabled walls only
}

void Simulation::open_due_gates() {
    for (auto& w : model_.walls)
        if (w.is_gate && w.enabled && time_ >= w.open_time) w.enabled = false;
}

std::size_t Simulation::scratch_bytes() const {
    return x_at_build_.capacity() * sizeof(Vec3) + share_.capacity() * sizeof(double) + ws_->bytes() +
           (loose_.owner.capacity() + loose_.j.capacity()) * sizeof(Index) +
           (loose_.hist.capacity() + loose_.rhist.capacity()) * sizeof(Vec3);
}

}  // namespace hopper
