#include "hopper/hopper.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <sstream>
#include <type_traits>

namespace hopper {

namespace {
double deg2rad(double d) { return d * kPi / 180.0; }
}  // namespace

double HopperSpec::cone_height() const {
    return (0.5 * cylinder_diameter - 0.5 * outlet_diameter) / std::tan(deg2rad(cone_angle_deg));
}

double HopperSpec::cone_volume() const {
    const double R = 0.5 * cylinder_diameter, r0 = 0.5 * outlet_diameter, hc = cone_height();
    return kPi / 3.0 * hc * (R * R + R * r0 + r0 * r0);
}

double HopperSpec::volume_between(double z0, double z1) const {
    const double R = 0.5 * cylinder_diameter, r0 = 0.5 * outlet_diameter, hc = cone_height();
    const double tan_a = std::tan(deg2rad(cone_angle_deg));
    auto below = [&](double z) {  // volume from the outlet plane up to z
        z = std::max(z, 0.0);
        const double zc = std::min(z, hc), r = r0 + zc * tan_a;
        return kPi / 3.0 * zc * (r0 * r0 + r0 * r + r * r) + kPi * R * R * std::max(0.0, z - hc);
    };
    return below(z1) - below(z0);
}

double HopperSpec::fill_volume(double h) const {
    const double R = 0.5 * cylinder_diameter, hc = cone_height(), v_cone = cone_volume();
    return h > hc ? v_cone + kPi * R * R * (h - hc) : v_cone * std::pow(h / hc, 3);
}

double HopperSpec::fill_height(double v) const {
    const double R = 0.5 * cylinder_diameter, hc = cone_height(), v_cone = cone_volume();
    return v > v_cone ? hc + (v - v_cone) / (kPi * R * R) : hc * std::cbrt(v / v_cone);
}

std::vector<Wall> hopper_walls(const HopperSpec& spec, double top) {
    const double R = 0.5 * spec.cylinder_diameter, r0 = 0.5 * spec.outlet_diameter, hc = spec.cone_height();
    std::vector<Wall> walls(3);
    walls[0].kind = Wall::Kind::axi;
    walls[0].name = "hopper_cone";
    walls[0].type = "cone";
    walls[0].axi = {Vec3::Zero(), Vec3::UnitZ(), r0, 0.0, R, hc};
    walls[1].kind = Wall::Kind::axi;
    walls[1].name = "hopper_cylinder";
    walls[1].type = "cylinder";
    walls[1].axi = {Vec3::Zero(), Vec3::UnitZ(), R, hc, R, top};
    walls[2].kind = Wall::Kind::axi;
    walls[2].name = "hopper_gate";
    walls[2].type = "gate";
    walls[2].axi = {Vec3::Zero(), Vec3::UnitZ(), 0.0, 0.0, r0, 0.0};
    walls[2].is_gate = true;
    return walls;
}

RateFit fit_rate(const std::vector<double>& t, const std::vector<double>& m, double total, double from, double to) {
    std::vector<double> ft, fm;
    for (std::size_t i = 0; i < t.size() && i < m.size(); ++i)
        if (m[i] >= from * total && m[i] <= to * total) { ft.push_back(t[i]); fm.push_back(m[i]); }
    RateFit f;
    double b = 0;
    fit_line(ft, fm, f.rate, b, f.r2);
    if (!ft.empty()) { f.t0 = ft.front(); f.t1 = ft.back(); }
    return f;
}

void fit_line(const std::vector<double>& t, const std::vector<double>& m, double& slope, double& intercept,
              double& r2) {
    const double n = double(t.size());
    slope = intercept = r2 = 0;
    if (t.size() < 2) return;
    const double mt = std::accumulate(t.begin(), t.end(), 0.0) / n;
    const double mm = std::accumulate(m.begin(), m.end(), 0.0) / n;
    double stt = 0, stm = 0, smm = 0;
    for (std::size_t i = 0; i < t.size(); ++i) {
        stt += (t[i] - mt) * (t[i] - mt);
        stm += (t[i] - mt) * (m[i] - mm);
        smm += (m[i] - mm) * (m[i] - mm);
    }
    if (stt <= 0) return;
    slope = stm / stt;
    intercept = mm - slope * mt;
    r2 = smm > 0 ? stm * stm / (stt * smm) : 1.0;
}


HopperRun::HopperRun(const Model& base, const HopperSpec& hopper, const PsdSpec& psd, const FillSpec& fill,
                     const DischargeSpec& discharge, std::uint64_t seed)
    : hopper_(hopper), psd_(psd), fill_(fill), dis_(discharge), rng_(seed) {
    Model model = base;
    density_ = model.materials.empty() ? 2460.0 : model.materials[0].density;
    const double R = 0.5 * hopper_.cylinder_diameter, hc = hopper_.cone_height();
    // Room for the loose placement of the first batch: its solid volume at placement_packing.
    const double target_h = fill_.bed_height > 0 ? fill_.bed_height : 0.0;
    const double solid = target_h > 0
                              ? fill_.packing_guess * hopper_.fill_volume(target_h) * 1.04  // 4 % more, trimmed to the target later
                              : double(fill_.count) * sphere_volume(psd_.mean_diameter) * (1 + 3 * psd_.sigma_over_mu * psd_.sigma_over_mu);
    Particles P;
    if (fill_.batch_height > 0) {
        // Batched fill: the whole fill's solid volume (or count) is placed batch by batch, each
        // in a region at most batch_height tall just above the bed; the first one from the outlet.
        fill_left_ = target_h > 0 ? solid : double(fill_.count);
        // The cylinder: room for the settled bed plus a batch region above it, and splash.
        const double bed = target_h > 0 ? target_h : hopper_.fill_height(solid / fill_.packing_guess);
        top_ = hopper_.cylinder_top > 0 ? hopper_.cylinder_top
                                        : std::max({0.6, 1.3 * bed + 0.1, 1.5 * (bed + fill_.batch_height) + 0.1});
        place_batch(0.0, P);
    } else {
        // First batch: by volume for a bed height, by count otherwise.
        std::vector<double> d;
        if (target_h > 0) {
            d = sample_volume(solid, 1024);
        } else {
            d = sample_psd(psd_, std::size_t(fill_.count), rng_);
            std::sort(d.begin(), d.end(), std::greater<>());
        }
        // Random sequential placement of the whole batch, largest first, from just above the outlet.
        const double region = solid / fill_.placement_packing / (kPi * R * R);
        const double z_hi = place(d, 0.0, std::max(region + hc, 4 * d.front()), 1e3, P);
        // The cylinder reaches well above the placement region: with e = 0.99 small particles splash
        // up to several times the bed height when the large ones land. At least 0.6 m, like the seed's.
        top_ = hopper_.cylinder_top > 0 ? hopper_.cylinder_top : std::max({0.6, 1.5 * z_hi + 0.1, 1.3 * target_h + 0.1});
    }
    auto walls = hopper_walls(hopper_, top_);
    model.walls.insert(model.walls.begin(), walls.begin(), walls.end());
    sim_ = std::make_unique<Simulation>(std::move(model), std::move(P));
    sim_->set_energy_ledger(false);  // the fill takes none: the ledger starts at the opening
}

double HopperRun::progress() const {
    if (phase_ == Phase::filling) return 0.0;
    const double left = series_.empty() ? 1.0 : double(series_.back().remaining);
    const double filled = double(settled_.particles_filled);
    // Towards the set stop (discharge.stop_fraction; by count, near enough for an ETA).
    return filled > 0 ? std::min(1.0, (1.0 - left / filled) / dis_.stop_fraction) : 0.0;
}

void HopperRun::close_outlet() {
    if (!opened_ || closed_ || phase_ == Phase::done) return;
    remove_out();
    // What straddles the gate inside the outlet (or is below it) is on its way out.
    const auto& p = sim_->particles();
    const double r0 = 0.5 * hopper_.outlet_diameter;
    std::vector<char> keep(p.size(), 1);
    bool any = false;
    for (std::size_t i = 0; i < p.size(); ++i) {
        const Vec3& x = p.x[i];
        if (x.z() < p.radius[i] && std::sqrt(x.x() * x.x() + x.y() * x.y()) < r0 + p.radius[i]) {
            keep[i] = 0;
            any = true;
            mass_out_ += p.mass[i];
            ++count_out_;
        }
    }
    if (any) sim_->remove_particles(keep);
    sim_->close_gate();
    closed_ = true;
    closed_at_ = sim_->time();
    std::ostringstream o;
    o << "outlet closed at t = " << sim_->time() << " s\n";
    log_ += o.str();
}

void HopperRun::open_outlet() {
    if (closed_) {
        sim_->open_gate();
        closed_ = false;
        closed_for_ += sim_->time() - closed_at_;
        return;
    }
    if (opened_) return;
    sim_->open_gate();
    sim_->mark_energy_ledger();  // the energy balance of the discharge (Model::energy_ledger)
    opened_ = true;
    open_time_ = sim_->time();
    next_sample_ = 0;
    last_discharge_time_ = 0;
    phase_ = Phase::discharging;
    sample();
}

void HopperRun::sample() {
    DischargeSample s;
    s.t = time_since_open();
    s.mass = mass_out_;
    s.count = count_out_;
    s.remaining = sim_->particles().size();
    s.kinetic = sim_->kinetic_energy();
    series_.push_back(s);
}

void HopperRun::remove_out() {
    const auto& p = sim_->particles();
    const double R = 0.5 * hopper_.cylinder_diameter, r0 = 0.5 * hopper_.outlet_diameter, hc = hopper_.cone_height();
    const double tan_a = std::tan(deg2rad(hopper_.cone_angle_deg));
    std::vector<char> keep(p.size(), 1);
    bool any = false;
    auto lost = [&](std::size_t i) {
        ++lost_;
        if (report_.status == StepStatus::ok) {
            report_.status = StepStatus::escaped;
            report_.step = sim_->steps();
            report_.time = sim_->time();
            report_.particle = p.id[i];
            report_.cause = "the particle left the hopper other than through the outlet";
            report_.remedy = "it tunnelled through a wall or was flung out: reduce simulation.dt (try \"auto\"), or raise the wall's Young's modulus";
        }
        std::ostringstream o;
        o << "lost: particle " << p.id[i] << " (d = " << 2 * p.radius[i] << " m) left the domain at t = " << sim_->time()
          << " s, x = (" << p.x[i].x() << ", " << p.x[i].y() << ", " << p.x[i].z() << ") m, v = (" << p.v[i].x() << ", "
          << p.v[i].y() << ", " << p.v[i].z() << ") m/s\n";
        log_ += o.str();
    };
    for (std::size_t i = 0; i < p.size(); ++i) {
        const Vec3& x = p.x[i];
        const double rho = std::sqrt(x.x() * x.x() + x.y() * x.y());  // not hypot: no overflow here, and a fifth of its cost
        if (x.z() < -dis_.remove_below) {
            // Below the outlet plane a particle can only have come through the outlet.
            keep[i] = 0;
            any = true;
            mass_out_ += p.mass[i];
            ++count_out_;
        } else if (x.z() >= 0) {
            // Outside the hopper's wall by more than a radius (tunnelled), or above its top. Not
            // lost: a particle beneath the cone, outside the outlet and less than an outlet radius
            // above its plane, which left through the outlet and was knocked back up and out by
            // the falling stream (at sigma/mu = 0.7 the 20 mm spheres below the outlet throw 2 mm
            // ones sideways): it falls and is counted when it passes remove_below, as every
            // discharged particle.
            const double rw = x.z() < hc ? r0 + x.z() * tan_a : R;
            const bool beneath = rho > r0 && x.z() < r0;
            if ((rho > rw + p.radius[i] && !beneath) || x.z() > top_ + 0.5) {
                keep[i] = 0;
                any = true;
                lost(i);
            }
        }
    }
    if (any) {
        sim_->remove_particles(keep);
        last_discharge_time_ = time_since_open();
    }
}


StepStatus HopperRun::step_once() {
    if (phase_ == Phase::done) return StepStatus::ok;
    const StepStatus st = sim_->step();
    if (st != StepStatus::ok) return st;
    if (report_.status != StepStatus::ok) return report_.status;
    return phase_ == Phase::filling ? advance_fill() : advance_discharge();
}

double HopperRun::fraction_out() const {
    double left = 0;
    for (double m : sim_->particles().mass) left += m;
    return mass_out_ + left > 0 ? mass_out_ / (mass_out_ + left) : 1.0;
}

StepStatus HopperRun::advance_discharge() {
    bool reached = false;
    if (sim_->steps() % 50 == 0) {
        remove_out();
        if (dis_.stop_fraction < 1) reached = fraction_out() >= dis_.stop_fraction;
    }
    if (report_.status != StepStatus::ok) return report_.status;
    if (time_since_open() >= next_sample_) {
        sample();
        next_sample_ += dis_.sample_every;
    }
    const double closed_for = closed_for_ + (closed_ ? sim_->time() - closed_at_ : 0.0);
    const bool stalled = time_since_open() - last_discharge_time_ - closed_for > dis_.stall_time;
    if (reached || sim_->particles().size() == 0 || stalled || time_since_open() > dis_.max_time) {
        const double left = settled_.particles_filled > 0 ? double(sim_->particles().size()) / double(settled_.particles_filled) : 0;
        end_reason_ = sim_->particles().size() == 0 ? "empty"
                      : reached                      ? "stop_fraction"
                      : stalled                      ? (left > 0.1 ? "jammed" : "stalled")
                                                     : "max_time";
        remove_out();
        sample();
        phase_ = Phase::done;
    }
    return StepStatus::ok;
}

HopperResults HopperRun::results() const {
    HopperResults r = settled_;
    r.mass_discharged = mass_out_;
    r.count_discharged = count_out_;
    r.particles_remaining = sim_->particles().size();
    r.particles_lost = lost_;
    r.discharge_time = last_discharge_time_;
    r.end_reason = end_reason_;
    // Fit over the samples between fit_from and fit_to of the mass that left.
    std::vector<double> t, m;
    t.reserve(series_.size());
    m.reserve(series_.size());
    for (const auto& s : series_) { t.push_back(s.t); m.push_back(s.mass); }
    const RateFit fit = fit_rate(t, m, mass_out_, dis_.fit_from, dis_.fit_to);
    r.discharge_rate = fit.rate;
    r.r2 = fit.r2;
    r.fit_t0 = fit.t0;
    r.fit_t1 = fit.t1;
    const double g = sim_->model().gravity.norm();
    const auto& ps = psd_filled_;
    CorrelationInputs in;
    in.bulk_density = r.bulk_density;
    in.g = g;
    in.outlet_diameter = hopper_.outlet_diameter;
    in.cone_angle_deg = hopper_.cone_angle_deg;
    in.d_mean = ps.mean;
    in.d50_mass = ps.d50_m;
    in.d32 = ps.d32;
    r.correlations = discharge_correlations(in, dis_.correlations, r.discharge_rate);
    return r;
}

}  // namespace hopper


// ---- checkpoints ----------------------------------------------------------------------------

namespace hopper {

// Every scalar of the scenario's state, by entry name ("hopper/<name>"): reals as float64,
// flags and counts as uint64.
template <class Self, class Visit>
void HopperRun::visit_scalars(Self& s, Visit&& v) {
    v("top_m", s.top_);
    v("density_kg_m3", s.density_);
    v("next_id", s.next_id_);
    v("cut_done", s.cut_done_);
    v("batches", s.batches_);
    v("fill/left", s.fill_left_);
    v("fill/batch_time_s", s.batch_time_);
    v("fill/batch_fall_s", s.batch_fall_);
    v("fill/batch_mass_kg", s.batch_mass_);
    v("fill/peak_overlap", s.fill_peak_overlap_);
    v("fill/topups", s.topups_);
    v("settled/time_s", s.settled_time_);
    v("settled/bulk_density_kg_m3", s.settled_.bulk_density);
    v("settled/packing_fraction", s.settled_.packing_fraction);
    v("settled/bed_height_m", s.settled_.bed_height);
    v("settled/particles_filled", s.settled_.particles_filled);
    v("settled/fill_time_s", s.settled_.fill_time);
    v("psd_filled/count", s.psd_filled_.count);
    v("psd_filled/mean_m", s.psd_filled_.mean);
    v("psd_filled/sigma_over_mu", s.psd_filled_.sigma_over_mu);
    v("psd_filled/d10_number_m", s.psd_filled_.d10_n);
    v("psd_filled/d50_number_m", s.psd_filled_.d50_n);
    v("psd_filled/d90_number_m", s.psd_filled_.d90_n);
    v("psd_filled/d10_mass_m", s.psd_filled_.d10_m);
    v("psd_filled/d50_mass_m", s.psd_filled_.d50_m);
    v("psd_filled/d90_mass_m", s.psd_filled_.d90_m);
    v("psd_filled/d32_m", s.psd_filled_.d32);
    v("psd_filled/d_min_m", s.psd_filled_.d_min);
    v("psd_filled/d_max_m", s.psd_filled_.d_max);
    v("discharge/opened", s.opened_);
    v("discharge/open_time_s", s.open_time_);
    v("discharge/last_discharge_time_s", s.last_discharge_time_);
    v("discharge/next_sample_s", s.next_sample_);
    v("discharge/mass_out_kg", s.mass_out_);
    v("discharge/count_out", s.count_out_);
    v("discharge/lost", s.lost_);
    v("outlet/closed", s.closed_);  // the GUI's close
    v("outlet/closed_for_s", s.closed_for_);
    v("outlet/closed_at_s", s.closed_at_);
}

namespace {
template <class T>
constexpr bool is_real = std::is_same_v<std::remove_cv_t<T>, double>;
const std::string kHop = "hopper/";
}  // namespace

void HopperRun::save(Archive& ar) const {
    sim_->save(ar, "sim/");
    std::ostringstream rng;
    rng << rng_;
    ar.put_text("hopper/rng", rng.str());
    ar.put_text("hopper/phase", phase_name());
    visit_scalars(*this, [&](const char* name, const auto& x) {
        if constexpr (is_real<std::remove_reference_t<decltype(x)>>) ar.put(kHop + name, x);
        else ar.put(kHop + name, std::uint64_t(x));
    });
    std::vector<double> t, m, k;
    std::vector<std::uint64_t> c, rem;
    for (const auto& s : series_) {
        t.push_back(s.t); m.push_back(s.mass); k.push_back(s.kinetic); c.push_back(s.count); rem.push_back(s.remaining);
    }
    ar.put("hopper/series/t", t);
    ar.put("hopper/series/mass", m);
    ar.put("hopper/series/kinetic", k);
    ar.put("hopper/series/count", c);
    ar.put("hopper/series/remaining", rem);
    ar.put_text("hopper/log", log_);
}

std::string HopperRun::load(const Archive& ar) {
    // Every entry is read (or found missing) before anything changes.
    std::vector<double> t, m, k;
    std::vector<std::uint64_t> c, rem;
    std::string rng, log, phase;
    bool ok = ar.get_text("hopper/rng", rng) && ar.get_text("hopper/phase", phase) && ar.get("hopper/series/t", t) &&
              ar.get("hopper/series/mass", m) && ar.get("hopper/series/kinetic", k) && ar.get("hopper/series/count", c) &&
              ar.get("hopper/series/remaining", rem) && ar.get_text("hopper/log", log);
    auto read = [&](const char* name, auto& x, bool assign) {
        using T = std::remove_reference_t<decltype(x)>;
        if (!ok) return;
        if constexpr (is_real<T>) {
            double v = 0;
            ok = ar.get_scalar(kHop + name, v);
            if (ok && assign) x = v;
        } else {
            std::uint64_t v = 0;
            ok = ar.get_scalar(kHop + name, v);
            if (ok && assign) x = T(v);
        }
    };
    visit_scalars(*this, [&](const char* name, auto& x) { read(name, x, false); });
    if (!ok) return ar.error() + " (checkpoints written before the hopper entries were named cannot be resumed)";
    Phase ph = Phase::filling;
    if (phase == "filling") ph = Phase::filling;
    else if (phase == "discharging") ph = Phase::discharging;
    else if (phase == "done") ph = Phase::done;
    else return "the entry 'hopper/phase' names no hopper phase ('" + phase + "')";
    if (m.size() != t.size() || k.size() != t.size() || c.size() != t.size() || rem.size() != t.size())
        return "the entries 'hopper/series/*' differ in length";
    double top = 0, density = 0;
    ar.get_scalar("hopper/top_m", top);
    ar.get_scalar("hopper/density_kg_m3", density);
    if (top != top_ || density != density_)
        return "the checkpoint's hopper (cylinder top " + std::to_string(top) + " m) differs from the scene's (" +
               std::to_string(top_) + " m)";
    if (auto e = sim_->load(ar, "sim/"); !e.empty()) return e;
    std::istringstream in(rng);
    in >> rng_;
    if (!in) return "the generator state does not read back";
    phase_ = ph;
    settled_ = HopperResults{};
    visit_scalars(*this, [&](const char* name, auto& x) { read(name, x, true); });
    series_.clear();
    for (std::size_t i = 0; i < t.size(); ++i) series_.push_back({t[i], m[i], std::size_t(c[i]), std::size_t(rem[i]), k[i]});
    log_ = log;
    report_ = StepReport{};
    // A discharge that ended on its stop fraction or its time limit goes on when this run's
    // scene asks for more (a larger discharge.stop_fraction or max_time): `render --from` a
    // finished run's checkpoint with `--set discharge.stop_fraction=...` films past its end
    // (`run --resume` refuses a finished run and any --set: docs/output-format.md).
    if (phase_ == Phase::done && opened_ && sim_->particles().size() > 0) {
        const double out_frac = fraction_out();
        const bool more_mass = dis_.stop_fraction >= 1 || out_frac < dis_.stop_fraction;
        if (more_mass && time_since_open() < dis_.max_time) {
            phase_ = Phase::discharging;
            std::ostringstream o;
            o << "discharge: t = " << sim_->time() << " s: goes on from the checkpoint (" << out_frac
              << " of the bed out; discharge.stop_fraction " << dis_.stop_fraction << ", max_time " << dis_.max_time << " s)\n";
            log_ += o.str();
        }
    }
    // The energy ledger of a discharge whose checkpoint was written without one: from here.
    if (opened_ && phase_ == Phase::discharging && !sim_->energy_ledger().on) sim_->mark_energy_ledger();
    return "";
}

std::string HopperRun::load_bed(const Archive& ar) {
    // This run's live parameters, before load() puts the bed's in their place.
    const Model& m = sim_->model();
    const double dt = m.dt;
    const Vec3 g = m.gravity;
    const Interaction pp = m.particle_particle, pw = m.particle_wall;
    if (auto e = load(ar); !e.empty()) return e;
    if (settled_time_ < 0) return "the checkpoint was written before its bed settled (it is no settled bed)";
    if (phase_ == Phase::done || (opened_ && (sim_->time() != open_time_ || mass_out_ > 0 || count_out_ > 0 || closed_)))
        return "the checkpoint's bed has discharged for " + std::to_string(sim_->time() - open_time_) +
               " s (a settled bed is written before any particle leaves)";
    // This scene's discharge settings decide when the outlet opens: at once (a bed written by a
    // run that opened at once is left as it is: the same bits as that run), or later (the bed
    // goes back to settled and closed).
    const bool open_now = dis_.auto_open && sim_->time() >= settled_time_ + dis_.open_delay;
    if (opened_ && !open_now) {
        sim_->close_gate();
        opened_ = false;
        phase_ = Phase::filling;
        series_.clear();
        next_sample_ = 0;
        last_discharge_time_ = 0;
        open_time_ = 0;
    }
    sim_->set_dt(dt);
    if (g != sim_->model().gravity) sim_->set_gravity(g);  // (resets the energy guard's reference)
    sim_->set_interactions(pp, pw);
    if (!opened_ && open_now) open_outlet();
    else if (opened_) sim_->mark_energy_ledger();  // this run's dt and contact law: the ledger from here
    return "";
}

}  // namespace hopper
