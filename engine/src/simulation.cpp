#include "hopper/simulation.h"

#include "hopper/fields.h"

#include "hopper/pair_batch.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace hopper {

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}
}  // namespace

std::vector<std::int64_t> Particles::compact(const std::vector<char>& keep) {
    const std::size_t N = size();
    std::vector<std::int64_t> map(N, -1);
    std::size_t k = 0;
    for (std::size_t i = 0; i < N; ++i) {
        if (!keep[i]) continue;
        map[i] = std::int64_t(k);
        if (k != i) {
            x[k] = x[i]; v[k] = v[i]; w[k] = w[i]; f[k] = f[i]; t[k] = t[i];
            radius[k] = radius[i]; mass[k] = mass[i]; inertia[k] = inertia[i];
            inv_mass[k] = inv_mass[i]; inv_inertia[k] = inv_inertia[i];
            material[k] = material[i]; id[k] = id[i];
            if (!force_sum.empty()) force_sum[k] = force_sum[i];
        }
        ++k;
    }
    x.resize(k); v.resize(k); w.resize(k); f.resize(k); t.resize(k);
    radius.resize(k); mass.resize(k); inertia.resize(k); inv_mass.resize(k);
    inv_inertia.resize(k); material.resize(k); id.resize(k);
    if (!force_sum.empty()) force_sum.resize(k);
    return map;
}

void Particles::permute(const std::vector<Index>& perm) {
    auto apply = [&](auto& vec) {
        auto copy = vec;
        for (std::size_t k = 0; k < perm.size(); ++k) vec[k] = copy[perm[k]];
    };
    apply(x); apply(v); apply(w); apply(f); apply(t); apply(radius); apply(mass);
    apply(inertia); apply(inv_mass); apply(inv_inertia); apply(material); apply(id);
    if (!force_sum.empty()) apply(force_sum);
}

Simulation::Simulation(Model model, Particles particles)
    : model_(std::move(model)), p_(std::move(particles)) {
    if (model_.materials.empty()) model_.materials.push_back(Material{});
    pool_ = std::make_unique<ThreadPool>(model_.threads);
    skin_ = default_skin();
    p_.set_force_recording(model_.record_forces);
    setup_constants();
    refresh_forces();
}

Simulation::~Simulation() = default;

namespace {
// The six pair constants of one lane of a contact batch.
inline void put_constants(PairBatch& B, int l, const PairConstants& pc) {
    B.ys[l] = pc.y_star; B.gs[l] = pc.g_star; B.damp[l] = pc.damp;
    B.mus[l] = pc.mu_s; B.mur[l] = pc.mu_r; B.ton[l] = pc.t_over_n;
}
}  // namespace

double Simulation::default_skin() const {
    if (model_.skin > 0) return model_.skin;
    double mean = 0;
    for (double r : p_.radius) mean += 2 * r;
    mean = p_.size() ? mean / double(p_.size()) : 0.005;
    return (model_.skin_steps > 0 ? 0.4 : 0.1) * mean;
}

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
    parts_.rolling = model_.particle_particle.rolling_friction > 0 ||
                     model_.particle_wall.rolling_friction > 0;
    parts_.record_force = model_.record_forces;
    parts_.clamp_normal = model_.clamp_normal_force;
    if (parts_.tangential && !had_tangential) {
        pairs_.hist.assign(pairs_.j.size(), Vec3::Zero());
        wlist_.hist.assign(wlist_.wall.size(), Vec3::Zero());
    } else if (!parts_.tangential) {
        pairs_.hist.clear(); pairs_.hist.shrink_to_fit();
        wlist_.hist.clear(); wlist_.hist.shrink_to_fit();
    }
    // Pick the kernel compiled for exactly the parts this scene uses.
    const bool per = model_.domain.any_periodic();
    using S = Simulation;
    static constexpr PassFn table[32] = {
#define HOP_P(t, r, f, p, c) &S::force_pass<t, r, f, p, c>
        HOP_P(0,0,0,0,0), HOP_P(0,0,0,0,1), HOP_P(0,0,0,1,0), HOP_P(0,0,0,1,1),
        HOP_P(0,0,1,0,0), HOP_P(0,0,1,0,1), HOP_P(0,0,1,1,0), HOP_P(0,0,1,1,1),
        HOP_P(0,1,0,0,0), HOP_P(0,1,0,0,1), HOP_P(0,1,0,1,0), HOP_P(0,1,0,1,1),
        HOP_P(0,1,1,0,0), HOP_P(0,1,1,0,1), HOP_P(0,1,1,1,0), HOP_P(0,1,1,1,1),
        HOP_P(1,0,0,0,0), HOP_P(1,0,0,0,1), HOP_P(1,0,0,1,0), HOP_P(1,0,0,1,1),
        HOP_P(1,0,1,0,0), HOP_P(1,0,1,0,1), HOP_P(1,0,1,1,0), HOP_P(1,0,1,1,1),
        HOP_P(1,1,0,0,0), HOP_P(1,1,0,0,1), HOP_P(1,1,0,1,0), HOP_P(1,1,0,1,1),
        HOP_P(1,1,1,0,0), HOP_P(1,1,1,0,1), HOP_P(1,1,1,1,0), HOP_P(1,1,1,1,1),
#undef HOP_P
    };
    batch_fn_ = pair_batch_kernel(parts_.tangential, parts_.rolling, parts_.clamp_normal);
    const bool had_vec = pack_fn_ != nullptr;
    pack_fn_ = model_.vector_pack && !per ? pair_pack_kernel() : nullptr;
    gather_fn_ = pack_fn_ ? pair_gather_kernel() : nullptr;
    store_fn_ = pack_fn_ ? pair_store_kernel() : nullptr;
    drift_fn_ = model_.vector_pack ? drift_kernel() : nullptr;
    kick_fn_ = model_.vector_pack ? kick_kernel() : nullptr;
    if ((pack_fn_ != nullptr) != had_vec) lists_changed();  // the vector pack reads each pair's owner
    pass_ = table[(parts_.tangential ? 16 : 0) + (parts_.rolling ? 8 : 0) +
                  (parts_.record_force ? 4 : 0) + (per ? 2 : 0) + (parts_.clamp_normal ? 1 : 0)];
    reset_energy_guard();  // a live change of the contact law changes the elastic energy
}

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

void Simulation::refresh_forces() {
    need_rebuild_ = true;
    forces_zeroed_ = false;  // not after a drift: the force pass zeroes them itself
    compute_forces();
    reset_energy_guard();  // the state was edited from outside (particles added, moved)
}

void Simulation::reset_energy_guard() {
    e_valid_ = false;
    e_active_max_ = 0;
}

void Simulation::check_energy() {
    const Energies e = energies();
    const double total = e.total(), active = e.kinetic() + e.elastic;
    if (!e_valid_) {
        e_low_ = total;
        e_active_max_ = active;
        e_valid_ = true;
        return;
    }
    e_active_max_ = std::max(e_active_max_, active);
    const double rise = total - e_low_;
    // An absolute floor keeps round-off of a bed at rest (energies of 1e-12 J) from counting.
    if (rise > model_.max_energy_rise * e_active_max_ && rise > 1e-9 * double(std::max<std::size_t>(1, p_.size()))) {
        std::size_t at = 0;
        double ke_max = -1;
        for (std::size_t i = 0; i < p_.size(); ++i) {
            const double k = 0.5 * p_.mass[i] * p_.v[i].squaredNorm();
            if (k > ke_max) { ke_max = k; at = i; }
        }
        report_.status = StepStatus::energy_rising;
        report_.particle = p_.size() ? p_.id[at] : 0;
        report_.value = rise;
        std::ostringstream o;
        o << "the total energy rose by " << rise << " J (" << (e_active_max_ > 0 ? 100 * rise / e_active_max_ : 0.0)
          << " % of the largest kinetic plus elastic energy, " << e_active_max_ << " J) with no energy input; particle "
          << report_.particle << " has the largest kinetic energy";
        report_.cause = o.str();
        report_.remedy = "the time step is too large for the stiffest contacts (the integrator gains energy): reduce "
                         "simulation.dt or set it to \"auto\"; or lower a Young's modulus. simulation.max_energy_rise "
                         "sets the guard (0 turns it off)";
        return;
    }
    e_low_ = std::min(e_low_, total);
}

void Simulation::rebuild(const std::vector<std::int64_t>& new_to_old) {
    const auto t0 = Clock::now();
    const Domain& dom = model_.domain;
    const std::size_t N = p_.size();
    if (dom.any_periodic()) {
        const Vec3 L = dom.length();
        for (std::size_t i = 0; i < N; ++i)
            for (int a = 0; a < 3; ++a)
                if (dom.periodic[a]) {
                    double& c = p_.x[i][a];
                    c -= L[a] * std::floor((c - dom.lo[a]) / L[a]);
                    if (c >= dom.hi[a]) c = dom.lo[a];
                }
    }
    const double* share = nullptr;
    if (model_.skin_steps > 0) {
        // Adaptive skin: a particle's share is what it travels in skin_steps steps at its
        // present speed, between skin/20 and skin/2.
        share_.resize(N);
        const double span = model_.skin_steps * model_.dt, lo = 0.05 * skin_, hi = 0.5 * skin_;
        for_rows(N, [&](std::size_t b, std::size_t e, int) {
            for (std::size_t i = b; i < e; ++i) share_[i] = std::clamp(span * p_.v[i].norm(), lo, hi);
        });
        share = share_.data();
    } else {
        share_.clear();
        share_.shrink_to_fit();
    }
    std::vector<std::int64_t> composed;
    const std::vector<std::int64_t>* map = &new_to_old;
    if (model_.sort_threshold > 0 && N >= model_.sort_threshold) {
        // The grid's own cell order: the search then scans contiguous ranges of particles.
        // Each thread writes the rows it owns in the force passes (the blocks of the last
        // build: close enough, the lists change little between builds).
        const auto order = grid_order(p_, dom, skin_, share);
        permute_particles(order);
        if (share) share = share_.data();  // the shares were permuted too (another buffer)
        composed.resize(N);
        for (std::size_t k = 0; k < N; ++k) composed[k] = new_to_old.empty() ? std::int64_t(order[k]) : new_to_old[order[k]];
        map = &composed;
    }
    PairList fresh;
    build_pair_list(p_, dom, skin_, *pool_, fresh, share);
    WallList wfresh;
    build_wall_list(p_, model_.walls, skin_, *pool_, wfresh, share);
    if (parts_.tangential) {
        transfer_history(pairs_, *map, fresh, pool_.get());
        transfer_history(wlist_, *map, wfresh);
    }
    pairs_ = std::move(fresh);
    wlist_ = std::move(wfresh);
    x_at_build_.resize(N);
    for_rows(N, [&](std::size_t b, std::size_t e, int) { std::copy(p_.x.begin() + b, p_.x.begin() + e, x_at_build_.begin() + b); });
    lists_changed();
    need_rebuild_ = false;
    ++prof_.rebuilds;
    prof_.t_neighbor += seconds_since(t0);
}

void Simulation::permute_particles(const std::vector<Index>& order) {
    // Particles::permute, in parallel: each thread gathers its block of rows into a scratch
    // array, which then trades places with the field (no allocation after the first build).
    // Every stored field of the registry, and the skin shares.
    const std::size_t N = order.size();
    auto gather = [&](auto& field, auto& scratch) {
        if (field.size() != N) return;  // an optional field left empty
        scratch.resize(N);
        for_rows(N, [&](std::size_t b, std::size_t e, int) {
            for (std::size_t k = b; k < e; ++k) scratch[k] = field[order[k]];
        });
        field.swap(scratch);
    };
    for (const auto& f : particle_fields()) {
        switch (f.store) {
            case FieldStore::vec3: gather(p_.*f.vec3, perm_v_); break;
            case FieldStore::real: gather(p_.*f.real, perm_d_); break;
            case FieldStore::u32: gather(p_.*f.u32, perm_u32_); break;
            case FieldStore::u16: gather(p_.*f.u16, perm_u16_); break;
            case FieldStore::derived: break;
        }
    }
    gather(share_, perm_d_);
}

void Simulation::lists_changed() {
    // What follows from the lists: each pair's row for the vector pack (it walks the list
    // flat), and the row blocks of the force passes.
    const std::size_t N = p_.size();
    balance_rows();
    if (pack_fn_ && pairs_.offset.size() == N + 1) {
        pair_owner_.resize(pairs_.j.size());
        for_rows(N, [&](std::size_t b, std::size_t e, int) {
            for (std::size_t i = b; i < e; ++i)
                std::fill(pair_owner_.begin() + pairs_.offset[i], pair_owner_.begin() + pairs_.offset[i + 1], Index(i));
        });
    } else {
        pair_owner_.clear();
        pair_owner_.shrink_to_fit();
    }
}

void Simulation::balance_rows() {
    // Blocks of rows of about equal work for the force passes: a particle costs about two pair
    // checks (zeroing, gravity, the kick), a wall candidate two. Blocks by particle count
    // alone leave one thread waiting where the other has the dense bed and the walls.
    const std::size_t N = p_.size();
    const int T = pool_->serial(N) ? 1 : pool_->size();
    split_.assign(std::size_t(T) + 1, N);
    split_[0] = 0;
    if (T == 1 || pairs_.offset.size() != N + 1 || wlist_.offset.size() != N + 1) {
        for (int t = 1; t < T; ++t) split_[t] = pool_->block(N, t).first;
        return;
    }
    const double total = 2.0 * double(N) + double(pairs_.pairs()) + 2.0 * double(wlist_.entries());
    double acc = 0;
    int t = 1;
    for (std::size_t i = 0; i < N && t < T; ++i) {
        acc += 2.0 + double(pairs_.offset[i + 1] - pairs_.offset[i]) + 2.0 * double(wlist_.offset[i + 1] - wlist_.offset[i]);
        while (t < T && acc * T >= total * t) split_[t++] = i + 1;
    }
}

void Simulation::remove_particles(const std::vector<char>& keep) {
    const std::size_t Nold = p_.size();
    if (e_valid_) {
        // The energy guard's baseline loses what the removed particles carry away.
        double gone = 0;
        for (std::size_t i = 0; i < Nold; ++i)
            if (!keep[i])
                gone += 0.5 * p_.mass[i] * p_.v[i].squaredNorm() + 0.5 * p_.inertia[i] * p_.w[i].squaredNorm() -
                        p_.mass[i] * model_.gravity.dot(p_.x[i]);
        e_low_ -= gone;
    }
    auto old_to_new = p_.compact(keep);
    if (need_rebuild_ || pairs_.offset.size() != Nold + 1 || wlist_.offset.size() != Nold + 1 || x_at_build_.size() != Nold ||
        (model_.skin_steps > 0 && share_.size() != Nold)) {
        std::vector<std::int64_t> new_to_old(p_.size());
        for (std::size_t i = 0; i < Nold; ++i)
            if (old_to_new[i] >= 0) new_to_old[old_to_new[i]] = std::int64_t(i);
        rebuild(new_to_old);  // the history follows the surviving particles
        return;
    }
    // The lists stay valid for the survivors (their skin is untouched): drop the rows and the
    // pairs of the removed particles and renumber, in place, instead of a rebuild (a discharge
    // removes a few particles every few dozen steps).
    const auto t0 = Clock::now();
    const bool tang = !pairs_.hist.empty(), per = !pairs_.image.empty();
    std::size_t w = 0, row = 0;
    for (std::size_t i = 0; i < Nold; ++i) {
        const Index kb = pairs_.offset[i], ke = pairs_.offset[i + 1];
        if (!keep[i]) continue;
        pairs_.offset[row] = Index(w);
        for (Index k = kb; k < ke; ++k) {
            const Index j = pairs_.j[k];
            if (!keep[j]) continue;
            pairs_.j[w] = Index(old_to_new[j]);
            if (tang) pairs_.hist[w] = pairs_.hist[k];
            if (per) pairs_.image[w] = pairs_.image[k];
            ++w;
        }
        x_at_build_[row] = x_at_build_[i];
        if (!share_.empty()) share_[row] = share_[i];
        ++row;
    }
    pairs_.offset[row] = Index(w);
    pairs_.offset.resize(row + 1);
    pairs_.j.resize(w);
    if (tang) pairs_.hist.resize(w);
    if (per) pairs_.image.resize(w);
    x_at_build_.resize(row);
    if (!share_.empty()) share_.resize(row);
    const bool wtang = !wlist_.hist.empty();
    w = 0;
    row = 0;
    for (std::size_t i = 0; i < Nold; ++i) {
        const Index kb = wlist_.offset[i], ke = wlist_.offset[i + 1];
        if (!keep[i]) continue;
        wlist_.offset[row] = Index(w);
        for (Index k = kb; k < ke; ++k, ++w) {
            wlist_.wall[w] = wlist_.wall[k];
            wlist_.elem[w] = wlist_.elem[k];
            if (wtang) wlist_.hist[w] = wlist_.hist[k];
        }
        ++row;
    }
    wlist_.offset[row] = Index(w);
    wlist_.offset.resize(row + 1);
    wlist_.wall.resize(w);
    wlist_.elem.resize(w);
    if (wtang) wlist_.hist.resize(w);
    lists_changed();
    prof_.t_neighbor += seconds_since(t0);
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

void Simulation::set_materials(const std::vector<Material>& particles, const Material& wall) {
    for (std::size_t k = 0; k < model_.materials.size() && k < particles.size(); ++k) {
        const double rho = model_.materials[k].density;
        model_.materials[k] = particles[k];
        model_.materials[k].density = rho;
    }
    model_.wall_material = wall;
    setup_constants();
}

void Simulation::open_due_gates() {
    for (auto& w : model_.walls)
        if (w.is_gate && w.enabled && time_ >= w.open_time) w.enabled = false;
}

template <bool Tang, bool Roll, bool Rec, bool Per, bool Clamp>
void Simulation::force_pass() {
    const std::size_t N = p_.size();
    const int T = pool_->size();
    const bool serial = pool_->serial(N);
    const int nbuf = serial ? 1 : T;
    while (int(batch_.size()) < nbuf) batch_.push_back(std::make_unique<PairBatch>());
    if (int(ghosts_.size()) < nbuf) ghosts_.resize(nbuf);
    thread_max_overlap_.assign(nbuf, 0.0);
    thread_max_overlap_at_.assign(nbuf, 0);
    thread_contacts_.assign(nbuf, 0);
    const std::size_t nm = model_.materials.size();
    const double dt = model_.dt;
    const Vec3 g = model_.gravity;
    const Vec3 L = model_.domain.length();

    const auto t0 = Clock::now();
    const PairBatchFn kernel = batch_fn_;
    // The step's drift has zeroed the forces and torques where it read them last (no pass of
    // its own over them).
    const bool zero = !forces_zeroed_;
    forces_zeroed_ = false;
    for_rows(N, [&](std::size_t b, std::size_t e, int tid) {
        // Each thread owns the rows [b, e): it writes the forces of its own particles directly
        // and keeps what it adds to other threads' particles as ghosts, applied by their owner
        // after the pass in thread order (race-free, and deterministic for a thread count).
        Vec3* F = p_.f.data();
        Vec3* Tq = p_.t.data();
        double* FS = nullptr;
        if constexpr (Rec) FS = p_.force_sum.data();
        if (zero) for (std::size_t i = b; i < e; ++i) { F[i].setZero(); Tq[i].setZero(); }
        if constexpr (Rec) std::fill(FS + b, FS + e, 0.0);
        // A thread-local vector (its capacity kept in ghosts_ between passes), so that the two
        // threads' push_backs do not write the headers of ghosts_[0] and ghosts_[1], which
        // share a cache line (measured neutral here; docs/performance.md).
        std::vector<Ghost> ghosts;
        ghosts.swap(ghosts_[tid]);
        ghosts.clear();
        PairBatch& B = *batch_[tid];
        B.n = 0;
        // One particle material: the pair constants are the same in every lane, set once.
        const bool uniform = nm == 1;
        if (uniform) {
            const PairConstants& pc = pp_[0];
            for (int l = 0; l < PairBatch::kLanes; ++l) put_constants(B, l, pc);
        }
        const Index lo = Index(b), hi = Index(e);
        double maxov = 0;
        Index maxat = 0;
        std::size_t ncont = 0;
        const Vec3* X = p_.x.data();
        const Vec3* V = p_.v.data();
        const Vec3* W = p_.w.data();
        const double* R = p_.radius.data();
        const double* M = p_.mass.data();
        const double* IINV = p_.inv_inertia.data();
        const auto* MAT = p_.material.data();
        const Index* J = pairs_.j.data();
        const Index* OFF = pairs_.offset.data();
        Vec3* H = Tang ? pairs_.hist.data() : nullptr;
        const PairConstants* PP = pp_.data();
        // The AVX-512 pack (flat over the rows' pairs), where available.
        const bool vec = !Per && pack_fn_ && pair_owner_.size() == pairs_.j.size();
        PairSource src;
        if (vec) {
            static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 arrays are read as 3 doubles per entry");
            src.x = reinterpret_cast<const double*>(X); src.r = R;
            src.owner = pair_owner_.data(); src.j = J; src.hist = Tang ? reinterpret_cast<double*>(H) : nullptr;
        }
        BodySource bsrc;
        bsrc.v = reinterpret_cast<const double*>(V); bsrc.w = reinterpret_cast<const double*>(W);
        bsrc.m = M; bsrc.iinv = IINV; bsrc.hist = Tang ? reinterpret_cast<const double*>(H) : nullptr;
        auto flush = [&] {
            if (vec) {
                // The per-contact inputs of the packed pairs (the AVX-512 gather stage).
                gather_fn_(B, bsrc);
                if (!uniform)
                    for (int m = 0; m < B.n; ++m) put_constants(B, m, PP[std::size_t(MAT[B.i[m]]) * nm + MAT[B.j[m]]]);
            }
            // Whole vectors of eight lanes (the lanes past n hold an earlier batch's inputs,
            // their results are not read): every contact then goes through the kernel's
            // vector body, never its remainder loop, whose rounding may differ. A contact's
            // forces do not depend on where in a batch it lands.
            const int n = B.n;
            B.n = (n + 7) & ~7;
            kernel(B, dt);
            B.n = n;
            const bool stored = store_fn_ != nullptr;
            if (stored) {
                int at = -1;
                const double r = store_fn_(B, Tang ? reinterpret_cast<double*>(H) : nullptr, maxov, at);
                if (at >= 0) { maxov = r; maxat = B.ri[at] < B.rj[at] ? B.i[at] : B.j[at]; }
            }
            for (int l = 0; l < B.n; ++l) {
                const Index i = B.i[l], j = B.j[l];
                const Vec3 f(B.fx[l], B.fy[l], B.fz[l]);
                const Vec3 tj(B.tjx[l], B.tjy[l], B.tjz[l]);
                F[i] += f;
                Tq[i] += Vec3(B.tix[l], B.tiy[l], B.tiz[l]);
                double fm = 0;
                if constexpr (Rec) { fm = f.norm(); FS[i] += fm; }
                if (j >= lo && j < hi) {
                    F[j] -= f;
                    Tq[j] += tj;
                    if constexpr (Rec) FS[j] += fm;
                } else {
                    ghosts.push_back(Ghost{j, -f, tj, fm});
                }
                if (stored) continue;
                if constexpr (Tang) H[B.k[l]] = Vec3(B.hx[l], B.hy[l], B.hz[l]);
                // The largest overlap over the smaller radius: a division only when it grows.
                const double rmin = std::min(B.ri[l], B.rj[l]);
                if (B.delta[l] > maxov * rmin) { maxov = B.delta[l] / rmin; maxat = B.ri[l] < B.rj[l] ? i : j; }
            }
            ncont += std::size_t(B.n);
            B.n = 0;
        };
        if (vec) {
            for (Index k = OFF[b], kend = OFF[e]; k < kend;) {
                k = pack_fn_(B, src, k, kend);
                if (B.n > PairBatch::kLanes - 8) flush();
            }
        } else
        for (std::size_t i = b; i < e; ++i) {
            const Vec3 xi = X[i], vi = V[i], wi = W[i];
            const double ri = R[i], mi = M[i], ii = IINV[i];
            const std::size_t row = std::size_t(MAT[i]) * nm;
            for (Index k0 = OFF[i], kend = OFF[i + 1]; k0 < kend; k0 += PairBatch::kChunk) {
                const Index k1 = std::min<Index>(k0 + PairBatch::kChunk, kend);
                if (B.n + PairBatch::kChunk > PairBatch::kLanes) flush();
                const int q1 = int(k1 - k0);
                double cdx[PairBatch::kChunk], cdy[PairBatch::kChunk], cdz[PairBatch::kChunk], cd2[PairBatch::kChunk],
                    crj[PairBatch::kChunk];
                Index cj[PairBatch::kChunk];
                int ct[PairBatch::kChunk];
                for (int q = 0; q < q1; ++q) {
                    const Index k = k0 + Index(q);
                    const Index j = J[k];
                    Vec3 d = X[j] - xi;
                    if constexpr (Per) d += image_shift(pairs_.image[k], L);
                    const double rj = R[j];
                    const double rs = ri + rj;
                    const double dist2 = d.x() * d.x() + d.y() * d.y() + d.z() * d.z();  // as the vector stage
                    cj[q] = j; cdx[q] = d.x(); cdy[q] = d.y(); cdz[q] = d.z(); cd2[q] = dist2; crj[q] = rj;
                    ct[q] = dist2 < rs * rs ? 1 : 0;
                }
                int l = B.n;
                for (int q = 0; q < q1; ++q) {
                    const Index k = k0 + Index(q);
                    B.j[l] = cj[q]; B.k[l] = k;
                    B.dx[l] = cdx[q]; B.dy[l] = cdy[q]; B.dz[l] = cdz[q]; B.d2[l] = cd2[q]; B.rj[l] = crj[q];
                    if constexpr (Tang) {
                        double* h = H[k].data();
                        const double hx = h[0], hy = h[1], hz = h[2];
                        B.hx[l] = hx; B.hy[l] = hy; B.hz[l] = hz;
                        const bool touch = ct[q] != 0;
                        h[0] = touch ? hx : 0.0; h[1] = touch ? hy : 0.0; h[2] = touch ? hz : 0.0;
                    }
                    l += ct[q];
                }
                for (int m = B.n; m < l; ++m) {
                    const Index j = B.j[m];
                    B.i[m] = Index(i);
                    B.ri[m] = ri; B.mi[m] = mi; B.mj[m] = M[j]; B.ii[m] = ii; B.ij[m] = IINV[j];
                    const Vec3 vr = vi - V[j];
                    B.vx[m] = vr.x(); B.vy[m] = vr.y(); B.vz[m] = vr.z();
                    const Vec3& wj = W[j];
                    B.wix[m] = wi.x(); B.wiy[m] = wi.y(); B.wiz[m] = wi.z();
                    B.wjx[m] = wj.x(); B.wjy[m] = wj.y(); B.wjz[m] = wj.z();
                    if (!uniform) put_constants(B, m, PP[row + MAT[j]]);
                }
                B.n = l;
            }
        }
        if (B.n) flush();
        ghosts_[tid].swap(ghosts);
        thread_max_overlap_[tid] = maxov;
        thread_max_overlap_at_[tid] = maxat;
        thread_contacts_[tid] = ncont;
    });
    const auto t1 = Clock::now();
    prof_.t_pairs += std::chrono::duration<double>(t1 - t0).count();

    // Per block of rows (owner only: no race): the other threads' ghosts in thread order, the wall
    // contacts, gravity and the closing half kick.
    const bool kick = kick_;
    const double half = 0.5 * dt;
    thread_nonfinite_.assign(nbuf, 0);
    for_rows(N, [&](std::size_t b, std::size_t e, int tid) {
        double maxov = 0;
        Index maxat = 0;
        std::size_t ncont = 0;
        bool nonfinite = false;
        if (nbuf > 1)
            for (int t = 0; t < nbuf; ++t) {
                if (t == tid) continue;  // a thread's own ghosts lie outside its block
                for (const Ghost& gh : ghosts_[t])
                    if (gh.j >= b && gh.j < e) {
                        p_.f[gh.j] += gh.f;
                        p_.t[gh.j] += gh.t;
                        if constexpr (Rec) p_.force_sum[gh.j] += gh.fs;
                    }
            }
        const Index* WOFF = wlist_.offset.data();
        for (std::size_t i = b; i < e; ++i) {
            if (WOFF[i] == WOFF[i + 1]) continue;  // most particles are nowhere near a wall
            const double ri = p_.radius[i];
            Vec3 used[8];
            std::uint16_t used_wall[8];
            int nused = 0;
            for (Index k = wlist_.offset[i]; k < wlist_.offset[i + 1]; ++k) {
                const Wall& wall = model_.walls[wlist_.wall[k]];
                if (!wall.enabled) {
                    if constexpr (Tang) wlist_.hist[k].setZero();
                    continue;
                }
                const WallPoint wp = wall.closest(p_.x[i], wlist_.elem[k]);
                if (wp.dist2 >= ri * ri || wp.dist2 <= 1e-24 * ri * ri) {
                    if constexpr (Tang) wlist_.hist[k].setZero();
                    continue;
                }
                if (wall.kind == Wall::Kind::mesh && wp.feature == 1) {
                    // An edge or vertex shared by several triangles counts once.
                    bool dup = false;
                    for (int u = 0; u < nused; ++u)
                        if (used_wall[u] == wlist_.wall[k] &&
                            (used[u] - wp.point).squaredNorm() <= 1e-20 * ri * ri) dup = true;
                    if (dup) {
                        if constexpr (Tang) wlist_.hist[k].setZero();
                        continue;
                    }
                    if (nused < 8) { used[nused] = wp.point; used_wall[nused] = wlist_.wall[k]; ++nused; }
                }
                const double dist = std::sqrt(wp.dist2);
                ContactGeometry geo;
                geo.n = (wp.point - p_.x[i]) / dist;
                geo.delta = ri - dist;
                geo.li = ri - 0.5 * geo.delta;
                geo.lj = 0;
                Vec3 dummy;
                Vec3* hist = &dummy;
                if constexpr (Tang) hist = &wlist_.hist[k];
                const auto c = hertz_mindlin<Tang, Roll, Clamp>(
                    pw_[p_.material[i]], geo, ri, p_.mass[i], p_.v[i], p_.w[i], Vec3::Zero(), ri,
                    0.0, p_.inertia[i], 0.0, hist, dt);
                p_.f[i] += c.force;
                p_.t[i] += c.torque_i;
                if constexpr (Rec) p_.force_sum[i] += c.force.norm();
                if (geo.delta / ri > maxov) { maxov = geo.delta / ri; maxat = Index(i); }
                ++ncont;
            }
        }
        // Gravity, then the step's closing half kick while the forces are at hand (no pass of
        // its own over the particles).
        if (b < e) {
            double* Fd = p_.f.data()->data();
            const double* Td = p_.t.data()->data();
            double* Vd = p_.v.data()->data();
            double* Wd = p_.w.data()->data();
            const double* Md = p_.mass.data();
            const double* IMd = p_.inv_mass.data();
            const double* IId = p_.inv_inertia.data();
            const double gx = g.x(), gy = g.y(), gz = g.z();
            if (kick && kick_fn_) {
                KickArgs ka;
                ka.f = Fd; ka.t = Td; ka.v = Vd; ka.w = Wd; ka.m = Md; ka.im = IMd; ka.ii = IId;
                ka.gx = gx; ka.gy = gy; ka.gz = gz; ka.half = half;
                nonfinite = kick_fn_(ka, b, e);
            } else if (kick) {
                double bad = 0;
                for (std::size_t i = b; i < e; ++i) {
                    const double m = Md[i], hm = half * IMd[i], hi = half * IId[i];
                    double* f = Fd + 3 * i;
                    f[0] += m * gx; f[1] += m * gy; f[2] += m * gz;
                    double* v = Vd + 3 * i;
                    v[0] += hm * f[0]; v[1] += hm * f[1]; v[2] += hm * f[2];
                    double* w = Wd + 3 * i;
                    const double* t = Td + 3 * i;
                    w[0] += hi * t[0]; w[1] += hi * t[1]; w[2] += hi * t[2];
                    bad += (v[0] - v[0]) + (v[1] - v[1]) + (v[2] - v[2]);  // NaN for a non-finite velocity
                }
                nonfinite = !(bad == 0);
            } else {
                for (std::size_t i = b; i < e; ++i) {
                    const double m = Md[i];
                    double* f = Fd + 3 * i;
                    f[0] += m * gx; f[1] += m * gy; f[2] += m * gz;
                }
            }
        }
        thread_nonfinite_[tid] = nonfinite;
        if (maxov > thread_max_overlap_[tid]) {
            thread_max_overlap_[tid] = maxov;
            thread_max_overlap_at_[tid] = maxat;
        }
        thread_contacts_[tid] += ncont;
    });
    prof_.t_walls += seconds_since(t1);
    max_overlap_ = 0;
    n_contacts_ = 0;
    for (int t = 0; t < nbuf; ++t) {
        if (thread_max_overlap_[t] > max_overlap_) max_overlap_at_ = thread_max_overlap_at_[t];
        max_overlap_ = std::max(max_overlap_, thread_max_overlap_[t]);
        n_contacts_ += thread_contacts_[t];
    }
}

void Simulation::compute_forces() {
    if (need_rebuild_) rebuild();
    (this->*pass_)();
}

StepStatus Simulation::step() {
    const std::size_t N = p_.size();
    const double dt = model_.dt;
    const double half = 0.5 * dt;
    const double trigger = 0.25 * skin_ * skin_;  // (skin/2)^2
    auto t0 = Clock::now();
    std::vector<char> moved(pool_->size(), 0);
    const double* share = share_.size() == N ? share_.data() : nullptr;
    if (model_.skin_steps > 0 && !share) need_rebuild_ = true;
    // The rows of the force passes: each thread drifts the particles whose forces it writes
    // (a particle's data crossing between the two cores costs more than the drift itself).
    const DriftFn drift = drift_fn_;
    DriftArgs da;
    if (drift) {
        da.x = p_.x.data()->data(); da.v = p_.v.data()->data(); da.w = p_.w.data()->data();
        da.f = p_.f.data()->data(); da.t = p_.t.data()->data(); da.x0 = x_at_build_.data()->data();
        da.im = p_.inv_mass.data(); da.ii = p_.inv_inertia.data(); da.share = share;
        da.trigger = trigger; da.half = half; da.dt = dt;
    }
    for_rows(N, [&](std::size_t b, std::size_t e, int tid) {
        if (drift) { moved[tid] = drift(da, b, e); return; }
        bool any = false;
        for (std::size_t i = b; i < e; ++i) {
            p_.v[i] += (half * p_.inv_mass[i]) * p_.f[i];
            p_.w[i] += (half * p_.inv_inertia[i]) * p_.t[i];
            p_.f[i].setZero();
            p_.t[i].setZero();
            p_.x[i] += dt * p_.v[i];
            // Each particle against its own share of the skin (the adaptive skin) or skin/2.
            const double s2 = share ? share[i] * share[i] : trigger;
            const Vec3 d = p_.x[i] - x_at_build_[i];
            any |= (d.x() * d.x() + d.y() * d.y()) + d.z() * d.z() > s2;  // as the vector stage
        }
        moved[tid] = any;
    });
    for (char m : moved) need_rebuild_ |= (m != 0);
    forces_zeroed_ = true;
    time_ += dt;
    ++steps_;
    open_due_gates();
    prof_.t_integrate += seconds_since(t0);

    kick_ = true;  // the force pass ends with the closing half kick
    compute_forces();
    kick_ = false;

    report_ = StepReport{};
    for (char c : thread_nonfinite_)
        if (c) {
            std::size_t i = 0;
            while (i < N && p_.v[i].allFinite() && p_.x[i].allFinite()) ++i;
            report_.status = StepStatus::non_finite;
            report_.particle = i < N ? p_.id[i] : 0;
            report_.cause = "a non-finite velocity (NaN or infinity)";
            report_.remedy = "reduce simulation.dt (try \"auto\"), or check the initial state for large overlaps";
            break;
        }
    if (report_.status == StepStatus::ok && model_.max_overlap_ratio > 0 && max_overlap_ > model_.max_overlap_ratio) {
        report_.status = StepStatus::overlap_too_large;
        report_.particle = N ? p_.id[max_overlap_at_] : 0;
        report_.value = max_overlap_;
        std::ostringstream o;
        o << "an overlap of " << 100 * max_overlap_ << " % of the smaller radius (the guard is "
          << 100 * model_.max_overlap_ratio << " %)";
        report_.cause = o.str();
        report_.remedy = "the contacts are too soft for the impact speeds, or dt is too large: reduce simulation.dt, raise the "
                         "Young's modulus, or raise simulation.max_overlap_ratio if such overlaps are intended";
    }
    // The baseline is taken at the first step after a reset, then looked at every few steps.
    if (report_.status == StepStatus::ok && model_.max_energy_rise > 0 && model_.energy_check_every > 0 &&
        (!e_valid_ || steps_ % model_.energy_check_every == 0))
        check_energy();
    report_.step = steps_;
    report_.time = time_;
    return report_.status;
}

Energies Simulation::energies() const {
    Energies e;
    const std::size_t N = p_.size();
    for (std::size_t i = 0; i < N; ++i) {
        e.kinetic_translational += 0.5 * p_.mass[i] * p_.v[i].squaredNorm();
        e.kinetic_rotational += 0.5 * p_.inertia[i] * p_.w[i].squaredNorm();
        e.potential -= p_.mass[i] * model_.gravity.dot(p_.x[i]);
    }
    const std::size_t nm = model_.materials.size();
    const Vec3 L = model_.domain.length();
    const bool per = model_.domain.any_periodic();
    for (std::size_t i = 0; i < N; ++i) {
        for (Index k = pairs_.offset[i]; k < pairs_.offset[i + 1]; ++k) {
            const Index j = pairs_.j[k];
            Vec3 d = p_.x[j] - p_.x[i];
            if (per) d += image_shift(pairs_.image[k], L);
            const double rs = p_.radius[i] + p_.radius[j];
            const double delta = rs - d.norm();
            if (delta <= 0) continue;
            const auto& pc = pp_[p_.material[i] * nm + p_.material[j]];
            const double reff = p_.radius[i] * p_.radius[j] / rs;
            e.elastic += (8.0 / 15.0) * pc.y_star * std::sqrt(reff) * std::pow(delta, 2.5);
            if (!pairs_.hist.empty())
                e.elastic += 0.5 * 8.0 * pc.g_star * std::sqrt(reff * delta) * pairs_.hist[k].squaredNorm();
        }
        for (Index k = wlist_.offset[i]; k < wlist_.offset[i + 1]; ++k) {
            const Wall& wall = model_.walls[wlist_.wall[k]];
            if (!wall.enabled) continue;
            const WallPoint wp = wall.closest(p_.x[i], wlist_.elem[k]);
            const double delta = p_.radius[i] - std::sqrt(wp.dist2);
            if (delta <= 0) continue;
            const auto& pc = pw_[p_.material[i]];
            e.elastic += (8.0 / 15.0) * pc.y_star * std::sqrt(p_.radius[i]) * std::pow(delta, 2.5);
            if (!wlist_.hist.empty())
                e.elastic += 0.5 * 8.0 * pc.g_star * std::sqrt(p_.radius[i] * delta) * wlist_.hist[k].squaredNorm();
        }
    }
    return e;
}

std::size_t Simulation::scratch_bytes() const {
    std::size_t b = x_at_build_.capacity() * sizeof(Vec3) + share_.capacity() * sizeof(double) +
                    pair_owner_.capacity() * sizeof(Index) + perm_v_.capacity() * sizeof(Vec3) +
                    perm_d_.capacity() * sizeof(double) + perm_u16_.capacity() * sizeof(std::uint16_t) +
                    perm_u32_.capacity() * sizeof(std::uint32_t);
    b += batch_.size() * sizeof(PairBatch);
    for (const auto& v : ghosts_) b += v.capacity() * sizeof(Ghost);
    return b;
}

std::uint64_t Simulation::state_hash() const {
    std::uint64_t h = 1469598103934665603ull;
    auto mix = [&](const void* data, std::size_t bytes) {
        const auto* c = static_cast<const unsigned char*>(data);
        for (std::size_t k = 0; k < bytes; ++k) { h ^= c[k]; h *= 1099511628211ull; }
    };
    mix(p_.x.data(), p_.x.size() * sizeof(Vec3));
    mix(p_.v.data(), p_.v.size() * sizeof(Vec3));
    mix(p_.w.data(), p_.w.size() * sizeof(Vec3));
    return h;
}

}  // namespace hopper

// ---- checkpoints ----------------------------------------------------------------------------

namespace hopper {

void Simulation::save(Archive& ar, const std::string& pre) const {
    for (const auto& f : particle_fields()) {
        if (!f.state) continue;
        const std::string n = pre + "particles/" + std::string(f.name);
        switch (f.store) {
            case FieldStore::vec3: ar.put(n, p_.*f.vec3); break;
            case FieldStore::real: ar.put(n, p_.*f.real); break;
            case FieldStore::u32: ar.put(n, p_.*f.u32); break;
            case FieldStore::u16: ar.put(n, p_.*f.u16); break;
            case FieldStore::derived: break;
        }
    }
    ar.put(pre + "record_forces", std::uint64_t(p_.force_recording() ? 1 : 0));
    ar.put(pre + "pairs/offset", pairs_.offset);
    ar.put(pre + "pairs/j", pairs_.j);
    ar.put(pre + "pairs/hist", pairs_.hist);
    ar.put(pre + "pairs/image", pairs_.image);
    ar.put(pre + "walls/offset", wlist_.offset);
    ar.put(pre + "walls/wall", wlist_.wall);
    ar.put(pre + "walls/elem", wlist_.elem);
    ar.put(pre + "walls/hist", wlist_.hist);
    ar.put(pre + "x_at_build", x_at_build_);
    ar.put(pre + "skin_share", share_);
    ar.put(pre + "skin", skin_);
    ar.put(pre + "time", time_);
    ar.put(pre + "steps", std::uint64_t(steps_));
    ar.put(pre + "need_rebuild", std::uint64_t(need_rebuild_ ? 1 : 0));
    ar.put(pre + "rebuilds", std::uint64_t(prof_.rebuilds));
    ar.put(pre + "max_overlap", max_overlap_);
    ar.put(pre + "contacts", std::uint64_t(n_contacts_));
    ar.put(pre + "max_overlap_at", std::uint64_t(max_overlap_at_));
    ar.put(pre + "threads", std::uint64_t(pool_->size()));
    std::vector<std::uint8_t> enabled;
    for (const auto& w : model_.walls) enabled.push_back(w.enabled ? 1 : 0);
    ar.put(pre + "wall_enabled", enabled);
    // The live parameters (the GUI may have changed them since the scene was read).
    const auto& pp = model_.particle_particle;
    const auto& pw = model_.particle_wall;
    ar.put(pre + "live", std::vector<double>{model_.dt, model_.gravity.x(), model_.gravity.y(), model_.gravity.z(),
                                              pp.restitution, pp.friction, pp.rolling_friction, pw.restitution,
                                              pw.friction, pw.rolling_friction});
}

std::string Simulation::load(const Archive& ar, const std::string& pre) {
    std::vector<std::uint8_t> enabled;
    if (!ar.get(pre + "wall_enabled", enabled)) return ar.error();
    if (enabled.size() != model_.walls.size())
        return "the checkpoint has " + std::to_string(enabled.size()) + " walls, the scene " + std::to_string(model_.walls.size());
    std::vector<double> live;
    if (!ar.get(pre + "live", live) || live.size() != 10) return "missing entry '" + pre + "live'";
    std::uint64_t rec = 0, steps = 0, need = 0, rebuilds = 0, contacts = 0, at = 0;
    double skin = 0, time = 0, maxov = 0;
    if (!ar.get_scalar(pre + "record_forces", rec) || !ar.get_scalar(pre + "steps", steps) ||
        !ar.get_scalar(pre + "need_rebuild", need) || !ar.get_scalar(pre + "rebuilds", rebuilds) ||
        !ar.get_scalar(pre + "contacts", contacts) || !ar.get_scalar(pre + "max_overlap_at", at) ||
        !ar.get_scalar(pre + "skin", skin) || !ar.get_scalar(pre + "time", time) ||
        !ar.get_scalar(pre + "max_overlap", maxov))
        return ar.error();
    // Live parameters first: setup_constants() resets the history arrays, which are loaded after.
    model_.dt = live[0];
    model_.gravity = Vec3(live[1], live[2], live[3]);
    model_.particle_particle = {live[4], live[5], live[6]};
    model_.particle_wall = {live[7], live[8], live[9]};
    model_.record_forces = rec != 0;
    p_.set_force_recording(rec != 0);
    setup_constants();
    Particles np = p_;
    for (const auto& f : particle_fields()) {
        if (!f.state) continue;
        const std::string n = pre + "particles/" + std::string(f.name);
        bool ok = true;
        switch (f.store) {
            case FieldStore::vec3: ok = ar.get(n, np.*f.vec3); break;
            case FieldStore::real: ok = ar.get(n, np.*f.real); break;
            case FieldStore::u32: ok = ar.get(n, np.*f.u32); break;
            case FieldStore::u16: ok = ar.get(n, np.*f.u16); break;
            case FieldStore::derived: break;
        }
        if (!ok) return ar.error();
    }
    const std::size_t N = np.x.size();
    for (const auto& f : particle_fields()) {
        if (!f.state || f.store == FieldStore::derived) continue;
        std::size_t n = 0;
        switch (f.store) {
            case FieldStore::vec3: n = (np.*f.vec3).size(); break;
            case FieldStore::real: n = (np.*f.real).size(); break;
            case FieldStore::u32: n = (np.*f.u32).size(); break;
            case FieldStore::u16: n = (np.*f.u16).size(); break;
            case FieldStore::derived: break;
        }
        if (n != N && !(f.optional && n == 0 && rec == 0)) return "particle array '" + std::string(f.name) + "' has the wrong length";
    }
    PairList pl;
    WallList wl;
    std::vector<Vec3> xb;
    if (!ar.get(pre + "pairs/offset", pl.offset) || !ar.get(pre + "pairs/j", pl.j) || !ar.get(pre + "pairs/hist", pl.hist) ||
        !ar.get(pre + "pairs/image", pl.image) || !ar.get(pre + "walls/offset", wl.offset) ||
        !ar.get(pre + "walls/wall", wl.wall) || !ar.get(pre + "walls/elem", wl.elem) || !ar.get(pre + "walls/hist", wl.hist) ||
        !ar.get(pre + "x_at_build", xb))
        return ar.error();
    if (pl.offset.size() != N + 1 || wl.offset.size() != N + 1 || xb.size() != N)
        return "the neighbour lists do not match the particle count";
    // Each particle's share of the adaptive skin (older checkpoints: none, the lists are rebuilt).
    std::vector<double> sh;
    if (ar.find(pre + "skin_share") && !ar.get(pre + "skin_share", sh)) return ar.error();
    // Lists built with other shares than this model's skin would honour are rebuilt: saved with
    // a fixed skin and resumed with an adaptive one, or the other way round (a particle with a
    // thin share could otherwise move skin/2 before the next rebuild).
    const bool relist = model_.skin_steps > 0 ? sh.size() != N : !sh.empty();
    if (model_.skin_steps <= 0) sh.clear();
    share_ = std::move(sh);
    p_ = std::move(np);
    pairs_ = std::move(pl);
    wlist_ = std::move(wl);
    x_at_build_ = std::move(xb);
    for (std::size_t k = 0; k < enabled.size(); ++k) model_.walls[k].enabled = enabled[k] != 0;
    skin_ = skin;
    time_ = time;
    steps_ = steps;
    need_rebuild_ = need != 0;
    forces_zeroed_ = false;
    if (relist) {
        skin_ = default_skin();
        need_rebuild_ = true;
    }
    prof_ = StepProfile{};
    prof_.rebuilds = rebuilds;
    max_overlap_ = maxov;
    n_contacts_ = contacts;
    max_overlap_at_ = Index(at);
    report_ = StepReport{};
    lists_changed();  // the row blocks follow the lists (the uninterrupted run set them from the same lists)
    return "";
}

}  // namespace hopper
