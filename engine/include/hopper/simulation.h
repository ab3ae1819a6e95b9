// The simulation: a Model (what the scene describes, constant during a run except for live
// parameters) and a State (particles, contact history, time) that step() advances.
//
// A step (velocity Verlet) is a short sequence of named stages (engine/src/step.cpp), each
// timed in its own bucket of StepProfile:
//   drift          half kick v += dt/2 f/m, w += dt/2 t/I; drift x += dt v; the skin check
//   list_rebuild   where a particle has used its share of the skin: the neighbour and wall
//                  lists rebuilt (contact history carried over)
//   pair_contacts  particle-particle contacts over each thread's rows (half list, batched SIMD
//                  kernel); contributions to other threads' particles kept as ghosts
//   ghost_merge    each thread adds the other threads' ghosts to its own particles, in thread order
//   wall_contacts  particle-wall contacts
//   gravity_kick   gravity and the closing half kick v += dt/2 f/m, w += dt/2 t/I
// then the guards (non-finite state, overlap, energy). The last three stages run per row block
// in one pass over the particles (no barrier between them); docs/architecture.md.
#pragma once

#include "hopper/archive.h"
#include "hopper/contact_law.h"
#include "hopper/neighbor.h"
#include "hopper/particles.h"
#include "hopper/thread_pool.h"
#include "hopper/walls.h"

#include <memory>
#include <vector>

namespace hopper {

/// Everything a scene describes about the physics.
struct Model {
    std::vector<Material> materials;  ///< particle materials (Particles::material indexes these)
    Material wall_material;           ///< the material of every wall
    Interaction particle_particle;    ///< Table 2: e, mu_s, mu_r between particles
    Interaction particle_wall{0.99, 0.6, 0.05};  ///< Table 2: e, mu_s, mu_r between a particle and a wall
    std::vector<Wall> walls;
    Domain domain;
    Vec3 gravity{0, 0, -9.81};        ///< (unit: m/s^2)
    double dt = 2e-5;                 ///< time step (unit: s)
    /// Verlet skin of a pair (unit: m); 0: automatic (0.1 of the mean diameter with a fixed
    /// skin, 0.4 with the adaptive one).
    double skin = 0.0;
    /// Adaptive skin: each particle's share of the skin is what it travels in this many steps
    /// at its speed at the list build, between skin/20 and skin/2 (slow particles get thin
    /// shells, fast ones thick: fewer listed pairs and fewer rebuilds). 0: every particle gets
    /// skin/2 (a fixed skin).
    double skin_steps = 100;
    /// Where at most this many particles have used their share of the skin in a step (and the
    /// skin is adaptive, no axis periodic), the lists are updated for those particles alone: each
    /// takes a fresh share at its present position, its rows gain the pairs and walls now in
    /// reach, the listed ones stay (lists_update). More movers, or entries added since the last
    /// build above 1/16 of the listed pairs: the whole bed is rebuilt. 0: always the whole bed.
    std::size_t local_update_max = 32;
    bool clamp_normal_force = false;  ///< clamp the normal force at zero (see docs/contact-model.md)
    /// The rolling resistance model (contact_law.h; none where every mu_r is 0).
    RollingModel rolling_model = RollingModel::relative;
    bool record_forces = false;       ///< keep Particles::force_sum
    int threads = 1;
    /// Reorder particles by grid cell on every rebuild (memory locality) once there are at least
    /// this many; 0 never. Particle indices then change at rebuilds: use Particles::id.
    std::size_t sort_threshold = 4096;
    /// The AVX-512 stages where the CPU has them: the touching pairs packed flat over the list
    /// (not with a periodic domain), their inputs gathered and their springs stored eight at a
    /// time, the drift and the closing kick eight particles at a time. The scalar code gives
    /// the same bits (tests compare the two).
    bool vector_pack = true;
    /// Guard: stop when an overlap exceeds this fraction of the smaller radius (0: off).
    double max_overlap_ratio = 0.35;
    /// Guard: stop when the total energy (kinetic + potential + elastic) rises above its lowest
    /// value by more than this fraction of the largest kinetic plus elastic energy seen, with
    /// no energy input (particles added reset it; removed ones take their energy with them).
    /// Contacts with e <= 1 only dissipate: a rise is the integrator's, from too large a dt (0: off).
    double max_energy_rise = 0.5;
    /// The energy guard looks every this many steps (it costs one pass over the contacts).
    std::uint64_t energy_check_every = 500;
    /// Keep the energy ledger (EnergyLedger): what the contacts dissipate each step and what
    /// removed particles carry away. Off: no contact pays anything for it.
    bool energy_ledger = false;
};

/// Energies of the current state (unit: J).
struct Energies {
    double kinetic_translational = 0;
    double kinetic_rotational = 0;
    double elastic = 0;     ///< normal Hertz energy plus tangential spring energy
    double potential = 0;   ///< -sum m g.x
    double kinetic() const { return kinetic_translational + kinetic_rotational; }
    double total() const { return kinetic() + elastic + potential; }
};

/// The energy ledger since its last mark (Model::energy_ledger; Simulation::mark_energy_ledger):
/// the total energy then, what the contacts have dissipated since (contact_work in sim/ledger.h, each
/// step's pair and wall contacts), and the kinetic plus potential energy of the particles removed
/// since. Particles placed by editing the state are not in it (mark after a fill). (unit: J)
struct EnergyLedger {
    bool on = false;
    double time_at_mark = 0;    ///< (unit: s)
    double total_at_mark = 0;   ///< Energies::total() at the mark
    ContactDissipation dissipated;
    double removed = 0;
    double dissipated_total() const { return dissipated.normal + dissipated.tangential + dissipated.rolling; }
    /// What the integration has made out of nothing (> 0) or lost unaccounted (< 0) since the
    /// mark: the energy now, plus what was dissipated and carried away, less the energy at the
    /// mark and what the springs' stiffness change made (ContactDissipation::stiffness).
    double residual(const Energies& now) const {
        return now.total() + dissipated_total() + removed - total_at_mark - dissipated.stiffness;
    }
};

/// Wall time spent in each stage of the step (unit: s; for the stages that run per row block,
/// the slowest thread's time of each pass), and the number of list rebuilds.
struct StepProfile {
    double drift = 0;
    double list_rebuild = 0;   ///< also the in-place compaction of the lists after a removal
    double pair_contacts = 0;
    double ghost_merge = 0;
    double wall_contacts = 0;
    double gravity_kick = 0;   ///< gravity alone where forces are computed without a step
    std::size_t rebuilds = 0;
    std::size_t local_updates = 0;  ///< lists updated for a few movers only (Model::local_update_max)
    std::size_t movers = 0;         ///< particles updated so
    double local_update = 0;        ///< the part of list_rebuild spent in the local updates (unit: s)
    /// The stages by name, in step order.
    std::vector<std::pair<const char*, double>> stages() const {
        return {{"drift", drift}, {"list_rebuild", list_rebuild}, {"pair_contacts", pair_contacts},
                {"ghost_merge", ghost_merge}, {"wall_contacts", wall_contacts}, {"gravity_kick", gravity_kick}};
    }
    double total() const { return drift + list_rebuild + pair_contacts + ghost_merge + wall_contacts + gravity_kick; }
};

/// The instruction set of the contact kernel this process uses ("avx512", "avx2", "baseline";
/// the environment variable HOPPER_SIMD caps it: docs/architecture.md).
const char* contact_kernel_isa();

class Simulation {
public:
    Simulation(Model model, Particles particles);
    ~Simulation();

    /// Advances one step. Returns ok or what went wrong (the state is kept for inspection).
    StepStatus step();

    double time() const { return time_; }
    std::uint64_t steps() const { return steps_; }
    const Model& model() const { return model_; }
    const Particles& particles() const { return p_; }
    const PairList& pair_list() const { return pairs_; }
    /// The pairs the local list updates added since the last build (Model::local_update_max).
    const LoosePairs& loose_pairs() const { return loose_; }
    const WallList& wall_list() const { return wlist_; }
    const StepProfile& profile() const { return prof_; }
    double skin() const { return skin_; }
    /// The skin a simulation of these particles starts with: model.skin, else 0.4 (adaptive) or
    /// 0.1 (fixed) of the mean diameter (unit: m).
    static double default_skin(const Model& model, const Particles& p);
    /// Each particle's share of the skin at the last build (unit: m); empty with a fixed skin
    /// (then skin/2 for all).
    const std::vector<double>& skin_shares() const { return share_; }
    int threads() const { return pool_->size(); }
    const LawParts& parts() const { return parts_; }
    /// The stages in use: "avx512" where the force pass and the integrator run the AVX-512
    /// stages (Model::vector_pack, the CPU, no periodic axis for the pack), "scalar" otherwise.
    const char* stages_name() const;
    /// True where the force pass packs the touching pairs with the AVX-512 stage (Model::vector_pack).
    bool vector_pack_active() const;
    /// Bytes of the per-thread buffers, the positions and skin shares at the last build, the
    /// pairs' owners and the permutation's scratch arrays.
    std::size_t scratch_bytes() const;

    /// What went wrong in the last step (status ok if nothing).
    const StepReport& report() const { return report_; }
    /// Largest overlap / smaller radius of the last force pass.
    double max_overlap_ratio() const { return max_overlap_; }
    /// Number of particle-particle and particle-wall contacts (overlap > 0) of the last pass.
    std::size_t contacts() const { return n_contacts_; }

    Energies energies() const;
    /// The kinetic energy alone (energies().kinetic(), the same bits), without the pass over the
    /// contact lists (unit: J).
    double kinetic_energy() const;
    /// The energy ledger (Model::energy_ledger; on false where the model does not keep one).
    const EnergyLedger& energy_ledger() const { return ledger_; }
    /// Starts the ledger afresh from the present state where the model keeps one (HopperRun: at
    /// the opening).
    void mark_energy_ledger();
    /// Holds the ledger (off: no step pays for it until the next mark) or marks it (on).
    void set_energy_ledger(bool on) {
        if (on) mark_energy_ledger();
        else ledger_ = EnergyLedger{};
    }
    /// FNV-1a hash of positions, velocities and angular velocities (bitwise).
    std::uint64_t state_hash() const;

    /// Opens (disables) every gate now, or the gate of that name.
    void open_gate(const std::string& name = "");
    /// Closes (re-enables) every gate, or the gate of that name; it no longer opens by time.
    void close_gate(const std::string& name = "");
    /// Live material change (between steps): Young's modulus, Poisson ratio; masses are kept
    /// (a density change needs a refill). Recomputes the pair constants.
    void set_materials(const std::vector<Material>& particles, const Material& wall);
    /// Removes the particles with keep[i] == 0 (history of the others is kept).
    void remove_particles(const std::vector<char>& keep);
    /// Live parameter changes (between steps): recomputes the pair constants.
    void set_interactions(const Interaction& pp, const Interaction& pw);
    void set_gravity(const Vec3& g) {
        model_.gravity = g;
        reset_energy_guard();  // the potential energy's reference changed
    }
    void set_dt(double dt) { model_.dt = dt; }
    void set_force_recording(bool on);
    /// Forces a neighbour rebuild before the next force pass.
    void invalidate_lists() { need_rebuild_ = true; }
    /// Recomputes forces at the current positions (after external edits of the state).
    void refresh_forces();

    /// Checkpoint: the complete state (every particle array of the field registry, the pair and
    /// wall lists with their contact history, the positions at the last build, time, steps, the
    /// rebuild flag, the gates' state, the live parameters) into `ar` under `prefix`.
    void save(Archive& ar, const std::string& prefix = "sim/") const;
    /// Restores what save() wrote into a Simulation built from the same model; the next step
    /// then gives the same bits as the saved run's next step (same thread count). Returns ""
    /// or what did not match.
    std::string load(const Archive& ar, const std::string& prefix = "sim/");

    /// Direct access for scene set-up and tests; call refresh_forces() after editing.
    Particles& mutable_particles() { return p_; }

private:
    struct Workspace;  ///< the stages' scratch and chosen kernels (engine/src/sim/workspace.h)

    // Set-up and live changes (simulation.cpp).
    void setup_constants();
    double default_skin() const;
    void open_due_gates();
    // The stages of the step (step.cpp, pair_stage.cpp, wall_stage.cpp).
    void drift();
    void pair_contacts();
    void merge_ghosts(std::size_t b, std::size_t e, int tid);
    template <bool Tang, RollingModel Roll, bool Rec, bool Clamp>
    void wall_contacts(std::size_t b, std::size_t e, int tid);
    void gravity_and_kick(std::size_t b, std::size_t e, int tid);
    void gravity(std::size_t b, std::size_t e, int tid);
    /// The forces at the current state: pair contacts, then per row block the ghost merge, the
    /// wall contacts and closing (gravity_and_kick in a step, gravity alone otherwise).
    void force_pass(void (Simulation::*closing)(std::size_t, std::size_t, int));
    /// Forces at the current positions without a step (rebuilding the lists if due).
    void compute_forces();
    void check_guards();
    // Lists (lists.cpp): rebuild, reorder, compaction after removals, row blocks.
    void list_rebuild(const std::vector<std::int64_t>& new_to_old = {});
    /// After a drift in which particles used their share: the lists updated for those alone
    /// where Model::local_update_max allows, else list_rebuild().
    void lists_update();
    void update_movers(const std::vector<Index>& movers);
    /// The loose pairs into the rows (before a build reads the rows as the old lists).
    void fold_loose_pairs();
    double fresh_share(std::size_t i) const;
    void compact_lists(const std::vector<char>& keep, const std::vector<std::int64_t>& old_to_new);
    void permute_particles(const std::vector<Index>& order);
    void lists_changed();
    void balance_rows();
    /// Runs fn(begin, end, tid) on the row blocks of the particles [0, n) (n = the particle
    /// count), balancing them first where they do not fit the count (sim/workspace.h).
    template <class F>
    void for_rows(std::size_t n, F&& fn);
    // Guards (guards.cpp).
    void reset_energy_guard();
    void check_energy();

    Model model_;
    Particles p_;
    std::unique_ptr<ThreadPool> pool_;
    PairList pairs_;
    LoosePairs loose_;
    WallList wlist_;
    std::vector<Vec3> x_at_build_;  ///< positions at the last build
    std::vector<double> share_;     ///< adaptive skin: each particle's share at the build
    double skin_ = 0;
    double time_ = 0;
    std::uint64_t steps_ = 0;
    bool need_rebuild_ = true;
    bool skin_used_ = false;         ///< the last drift moved a particle past its share
    std::size_t local_added_ = 0;    ///< list entries added by lists_update since the last build
    LawParts parts_;
    std::vector<PairConstants> pp_;   ///< per (material_i, material_j)
    std::vector<PairConstants> pw_;   ///< per material
    std::unique_ptr<Workspace> ws_;
    double max_overlap_ = 0;
    std::size_t n_contacts_ = 0;
    Index max_overlap_at_ = 0;
    StepReport report_;
    StepProfile prof_;
    // Energy guard (Model::max_energy_rise): the lowest total energy and the largest kinetic
    // plus elastic energy since the last reset.
    double e_low_ = 0, e_active_max_ = 0;
    bool e_valid_ = false;
    EnergyLedger ledger_;
    // The energy ledger (ledger.cpp): the springs kept before the force pass; after the kick,
    // each contact's dissipation with the law's forces at the half-step velocities the pass
    // used and their work at the full-step velocities (time-centred), added in thread order.
    void keep_springs();
    /// After the kick: the half-step velocities, the pairs' pass (ledger_pairs) and the walls'.
    template <bool Tang, RollingModel Roll, bool Clamp>
    void ledger_contacts();
    void ledger_pairs();
    struct PairPassArgs;  ///< (sim/workspace.h)
    /// One pass over each thread's rows of pairs: the pair_contacts stage, or the ledger's.
    void pair_pass(const PairPassArgs& a);
};

}  // namespace hopper
