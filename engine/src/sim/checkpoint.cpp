// Checkpoints of a Simulation: every state array of the field registry, the pair and wall
// lists with their contact history, the positions and skin shares at the last build, the clock,
// the gates, and the live parameters, each as an entry of its own name (docs/output-format.md).
#include "hopper/simulation.h"

#include "hopper/fields.h"
#include "sim/workspace.h"

namespace hopper {

namespace {

void put_interaction(Archive& ar, const std::string& pre, const Interaction& in) {
    ar.put(pre + "restitution", in.restitution);
    ar.put(pre + "friction", in.friction);
    ar.put(pre + "rolling_friction", in.rolling_friction);
    ar.put(pre + "rolling_damping", in.rolling_damping);
}

bool get_interaction(const Archive& ar, const std::string& pre, Interaction& in) {
    return ar.get_scalar(pre + "restitution", in.restitution) && ar.get_scalar(pre + "friction", in.friction) &&
           ar.get_scalar(pre + "rolling_friction", in.rolling_friction) && ar.get_scalar(pre + "rolling_damping", in.rolling_damping);
}

/// Reads the live parameters; "" or what is missing.
std::string get_live(const Archive& ar, const std::string& pre, Model& m) {
    if (ar.find(pre + "live") && !ar.find(pre + "live/dt"))
        return "the checkpoint was written by an earlier hopperdem (its live parameters are the positional entry '" + pre +
               "live'): it cannot be resumed by this version; run the scene again from the start";
    std::vector<Vec3> g;
    double dt = 0;
    Interaction pp, pw;
    if (!ar.get_scalar(pre + "live/dt", dt) || !ar.get(pre + "live/gravity", g) || g.size() != 1 ||
        !get_interaction(ar, pre + "live/particle_particle/", pp) || !get_interaction(ar, pre + "live/particle_wall/", pw))
        return ar.error().empty() ? "checkpoint entry '" + pre + "live/gravity' is not one vector" : ar.error();
    m.dt = dt;
    m.gravity = g[0];
    m.particle_particle = pp;
    m.particle_wall = pw;
    return "";
}

}  // namespace

void Simulation::save(Archive& ar, const std::string& pre) const {
    for_each_array(p_, [&](const ParticleField& f, const auto& a) {
        if (f.state) ar.put(pre + "particles/" + std::string(f.name), a);
    });
    ar.put(pre + "record_forces", std::uint64_t(p_.force_recording() ? 1 : 0));
    ar.put(pre + "pairs/offset", pairs_.offset);
    ar.put(pre + "pairs/j", pairs_.j);
    ar.put(pre + "pairs/hist", pairs_.hist);
    ar.put(pre + "pairs/rolling_spring", pairs_.rhist);
    ar.put(pre + "pairs/image", pairs_.image);
    if (!loose_.j.empty()) {
        ar.put(pre + "loose/owner", loose_.owner);
        ar.put(pre + "loose/j", loose_.j);
        ar.put(pre + "loose/hist", loose_.hist);
        ar.put(pre + "loose/rolling_spring", loose_.rhist);
    }
    ar.put(pre + "walls/offset", wlist_.offset);
    ar.put(pre + "walls/wall", wlist_.wall);
    ar.put(pre + "walls/elem", wlist_.elem);
    ar.put(pre + "walls/hist", wlist_.hist);
    ar.put(pre + "walls/rolling_spring", wlist_.rhist);
    ar.put(pre + "x_at_build", x_at_build_);
    ar.put(pre + "skin_share", share_);
    ar.put(pre + "skin", skin_);
    ar.put(pre + "time", time_);
    ar.put(pre + "steps", std::uint64_t(steps_));
    ar.put(pre + "need_rebuild", std::uint64_t(need_rebuild_ ? 1 : 0));
    ar.put(pre + "rebuilds", std::uint64_t(prof_.rebuilds));
    ar.put(pre + "local_added", std::uint64_t(local_added_));
    ar.put(pre + "max_overlap", max_overlap_);
    ar.put(pre + "contacts", std::uint64_t(n_contacts_));
    ar.put(pre + "max_overlap_at", std::uint64_t(max_overlap_at_));
    ar.put(pre + "threads", std::uint64_t(pool_->size()));
    std::vector<std::uint8_t> enabled;
    for (const auto& w : model_.walls) enabled.push_back(w.enabled ? 1 : 0);
    ar.put(pre + "wall_enabled", enabled);
    // The live parameters (the GUI may have changed them since the scene was read), by name.
    // The energy ledger (Model::energy_ledger), by name.
    if (ledger_.on) {
        ar.put(pre + "ledger/time_at_mark_s", ledger_.time_at_mark);
        ar.put(pre + "ledger/total_at_mark_J", ledger_.total_at_mark);
        ar.put(pre + "ledger/dissipated_normal_J", ledger_.dissipated.normal);
        ar.put(pre + "ledger/dissipated_tangential_J", ledger_.dissipated.tangential);
        ar.put(pre + "ledger/dissipated_rolling_J", ledger_.dissipated.rolling);
        ar.put(pre + "ledger/stiffness_J", ledger_.dissipated.stiffness);
        ar.put(pre + "ledger/removed_J", ledger_.removed);
    }
    ar.put(pre + "live/dt", model_.dt);
    ar.put(pre + "live/gravity", std::vector<Vec3>{model_.gravity});
    put_interaction(ar, pre + "live/particle_particle/", model_.particle_particle);
    put_interaction(ar, pre + "live/particle_wall/", model_.particle_wall);
}

std::string Simulation::load(const Archive& ar, const std::string& pre) {
    std::vector<std::uint8_t> enabled;
    if (!ar.get(pre + "wall_enabled", enabled)) return ar.error();
    if (enabled.size() != model_.walls.size())
        return "the checkpoint has " + std::to_string(enabled.size()) + " walls, the scene " + std::to_string(model_.walls.size());
    std::uint64_t rec = 0, steps = 0, need = 0, rebuilds = 0, contacts = 0, at = 0;
    double skin = 0, time = 0, maxov = 0;
    if (!ar.get_scalar(pre + "record_forces", rec) || !ar.get_scalar(pre + "steps", steps) ||
        !ar.get_scalar(pre + "need_rebuild", need) || !ar.get_scalar(pre + "rebuilds", rebuilds) ||
        !ar.get_scalar(pre + "contacts", contacts) || !ar.get_scalar(pre + "max_overlap_at", at) ||
        !ar.get_scalar(pre + "skin", skin) || !ar.get_scalar(pre + "time", time) ||
        !ar.get_scalar(pre + "max_overlap", maxov))
        return ar.error();
    // The entries the local list updates added since the last build (older checkpoints: none).
    std::uint64_t added = 0;
    if (ar.find(pre + "local_added") && !ar.get_scalar(pre + "local_added", added)) return ar.error();
    // Live parameters first: setup_constants() resets the history arrays, which are loaded after.
    if (std::string err = get_live(ar, pre, model_); !err.empty()) return err;
    model_.record_forces = rec != 0;
    p_.set_force_recording(rec != 0);
    setup_constants();
    Particles np = p_;
    std::string bad;
    for_each_array(np, [&](const ParticleField& f, auto& a) {
        if (!f.state || !bad.empty()) return;
        if (!ar.get(pre + "particles/" + std::string(f.name), a)) bad = ar.error();
    });
    if (!bad.empty()) return bad;
    const std::size_t N = np.x.size();
    for_each_array(np, [&](const ParticleField& f, const auto& a) {
        if (f.state && a.size() != N && !(f.optional && a.empty() && rec == 0) && bad.empty())
            bad = "particle array '" + std::string(f.name) + "' has the wrong length";
    });
    if (!bad.empty()) return bad;
    PairList pl;
    WallList wl;
    std::vector<Vec3> xb;
    if (!ar.get(pre + "pairs/offset", pl.offset) || !ar.get(pre + "pairs/j", pl.j) || !ar.get(pre + "pairs/hist", pl.hist) ||
        !ar.get(pre + "pairs/image", pl.image) || !ar.get(pre + "walls/offset", wl.offset) ||
        !ar.get(pre + "walls/wall", wl.wall) || !ar.get(pre + "walls/elem", wl.elem) || !ar.get(pre + "walls/hist", wl.hist) ||
        !ar.get(pre + "x_at_build", xb))
        return ar.error();
    // The rolling springs (RollingModel::epsd; absent from checkpoints written without them).
    if ((ar.find(pre + "pairs/rolling_spring") && !ar.get(pre + "pairs/rolling_spring", pl.rhist)) ||
        (ar.find(pre + "walls/rolling_spring") && !ar.get(pre + "walls/rolling_spring", wl.rhist)))
        return ar.error();
    if ((parts_.rolling == RollingModel::epsd) != (pl.rhist.size() == pl.j.size() && wl.rhist.size() == wl.wall.size()) &&
        !(pl.j.empty() && wl.wall.empty()))
        return std::string("the checkpoint's rolling springs do not fit the scene's contact.rolling_model (") +
               rolling_model_name(parts_.rolling) + "): resume with the rolling model it was written with";
    if (pl.offset.size() != N + 1 || wl.offset.size() != N + 1 || xb.size() != N)
        return "the neighbour lists do not match the particle count";
    // The loose pairs of the local list updates (absent where there were none).
    LoosePairs lp;
    if (ar.find(pre + "loose/j")) {
        if (!ar.get(pre + "loose/owner", lp.owner) || !ar.get(pre + "loose/j", lp.j) || !ar.get(pre + "loose/hist", lp.hist) ||
            !ar.get(pre + "loose/rolling_spring", lp.rhist))
            return ar.error();
        bool ok = lp.owner.size() == lp.j.size() && (lp.hist.empty() || lp.hist.size() == lp.j.size()) &&
                  (lp.rhist.empty() || lp.rhist.size() == lp.j.size()) && lp.hist.size() == (pl.hist.empty() ? 0 : lp.j.size()) &&
                  lp.rhist.size() == (pl.rhist.empty() ? 0 : lp.j.size());
        for (std::size_t q = 0; q < lp.j.size() && ok; ++q) ok = lp.owner[q] < N && lp.j[q] < N;
        if (!ok) return "the checkpoint's loose pairs do not match its lists";
    }
    // The energy ledger (absent from checkpoints written without it: it then starts at the load).
    EnergyLedger led;
    const bool led_saved = ar.find(pre + "ledger/total_at_mark_J");
    if (led_saved && (!ar.get_scalar(pre + "ledger/time_at_mark_s", led.time_at_mark) ||
                      !ar.get_scalar(pre + "ledger/total_at_mark_J", led.total_at_mark) ||
                      !ar.get_scalar(pre + "ledger/dissipated_normal_J", led.dissipated.normal) ||
                      !ar.get_scalar(pre + "ledger/dissipated_tangential_J", led.dissipated.tangential) ||
                      !ar.get_scalar(pre + "ledger/dissipated_rolling_J", led.dissipated.rolling) ||
                      !ar.get_scalar(pre + "ledger/stiffness_J", led.dissipated.stiffness) ||
                      !ar.get_scalar(pre + "ledger/removed_J", led.removed)))
        return ar.error();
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
    loose_ = std::move(lp);
    wlist_ = std::move(wl);
    x_at_build_ = std::move(xb);
    for (std::size_t k = 0; k < enabled.size(); ++k) model_.walls[k].enabled = enabled[k] != 0;
    skin_ = skin;
    time_ = time;
    steps_ = steps;
    need_rebuild_ = need != 0;
    skin_used_ = false;
    local_added_ = std::size_t(added);
    ws_->forces_zeroed = false;
    ws_->ref_grid.valid = false;  // built anew at the first local update (the same cells' contents)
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
    if (model_.energy_ledger && led_saved) {
        led.on = true;
        ledger_ = led;
    } else if (ledger_.on) {
        mark_energy_ledger();  // saved without it: from here
    }
    return "";
}

}  // namespace hopper
