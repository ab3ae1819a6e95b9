#include "hopper/hopper.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <sstream>
#include <unordered_map>

namespace hopper {

namespace {
double deg2rad(double d) { return d * kPi / 180.0; }
double sphere_volume(double d) { return kPi / 6.0 * d * d * d; }
}  // namespace

double HopperSpec::cone_height() const {
    return (0.5 * cylinder_diameter - 0.5 * outlet_diameter) / std::tan(deg2rad(cone_angle_deg));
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

double beverloo_rate(double c, double k, double rho_b, double g, double d0, double d) {
    const double a = d0 - k * d;
    return a > 0 ? c * rho_b * std::sqrt(g) * std::pow(a, 2.5) : 0.0;
}

HopperRun::HopperRun(const Model& base, const HopperSpec& hopper, const PsdSpec& psd, const FillSpec& fill,
                     const DischargeSpec& discharge, std::uint64_t seed)
    : hopper_(hopper), psd_(psd), fill_(fill), dis_(discharge), rng_(seed) {
    Model model = base;
    density_ = model.materials.empty() ? 2460.0 : model.materials[0].density;
    const double R = 0.5 * hopper_.cylinder_diameter, hc = hopper_.cone_height();
    // Room for the loose placement of the first batch: its solid volume at placement_packing.
    const double target_h = fill_.bed_height > 0 ? fill_.bed_height : 0.0;
    double solid;
    if (target_h > 0) {
        const double r0 = 0.5 * hopper_.outlet_diameter;
        const double v_cone = kPi / 3.0 * hc * (R * R + R * r0 + r0 * r0);
        const double v_bed = target_h > hc ? v_cone + kPi * R * R * (target_h - hc) : v_cone * std::pow(target_h / hc, 3);
        solid = fill_.packing_guess * v_bed * 1.04;  // 4 % more, trimmed to the target later
    } else {
        solid = double(fill_.count) * sphere_volume(psd_.mean_diameter) * (1 + 3 * psd_.sigma_over_mu * psd_.sigma_over_mu);
    }
    const double region = solid / fill_.placement_packing / (kPi * R * R);
    if (fill_.batch_height > 0) {
        // Batched fill: the whole fill's solid volume (or count) is placed batch by batch, each
        // in a region at most batch_height tall just above the bed; the first one from the outlet.
        fill_left_ = target_h > 0 ? solid : double(fill_.count);
        // The cylinder: room for the settled bed plus a batch region above it, and splash.
        const double r0 = 0.5 * hopper_.outlet_diameter;
        const double v_cone = kPi / 3.0 * hc * (R * R + R * r0 + r0 * r0);
        const double bed = target_h > 0 ? target_h
                                        : (solid / fill_.packing_guess > v_cone ? hc + (solid / fill_.packing_guess - v_cone) / (kPi * R * R)
                                                                                : hc * std::cbrt(solid / fill_.packing_guess / v_cone));
        top_ = hopper_.cylinder_top > 0 ? hopper_.cylinder_top
                                        : std::max({0.6, 1.3 * bed + 0.1, 1.5 * (bed + fill_.batch_height) + 0.1});
        Particles P;
        place_batch(0.0, P);
        auto walls = hopper_walls(hopper_, top_);
        model.walls.insert(model.walls.begin(), walls.begin(), walls.end());
        sim_ = std::make_unique<Simulation>(std::move(model), std::move(P));
        return;
    }
    // First batch: by volume for a bed height, by count otherwise.
    std::vector<double> d;
    if (target_h > 0) {
        double acc = 0;
        while (acc < solid) {
            auto more = sample_psd(psd_, 1024, rng_);
            for (double x : more) { if (acc >= solid) break; d.push_back(x); acc += sphere_volume(x); }
        }
    } else {
        d = sample_psd(psd_, std::size_t(fill_.count), rng_);
    }
    std::sort(d.begin(), d.end(), std::greater<>());
    // Random sequential placement of the whole batch, largest first, from just above the outlet.
    Particles P;
    const double z_hi = place(d, 0.0, std::max(region + hc, 4 * d.front()), 1e3, P);
    // The cylinder reaches well above the placement region: with e = 0.99 small particles splash
    // up to several times the bed height when the large ones land. At least 0.6 m, like the seed's.
    top_ = hopper_.cylinder_top > 0 ? hopper_.cylinder_top : std::max({0.6, 1.5 * z_hi + 0.1, 1.3 * target_h + 0.1});
    auto walls = hopper_walls(hopper_, top_);
    model.walls.insert(model.walls.begin(), walls.begin(), walls.end());
    sim_ = std::make_unique<Simulation>(std::move(model), std::move(P));
}

double HopperRun::hopper_volume(double z0, double z1) const {
    const double R = 0.5 * hopper_.cylinder_diameter, r0 = 0.5 * hopper_.outlet_diameter, hc = hopper_.cone_height();
    const double tan_a = std::tan(deg2rad(hopper_.cone_angle_deg));
    auto below = [&](double z) {  // volume from the outlet plane up to z
        z = std::max(z, 0.0);
        const double zc = std::min(z, hc), r = r0 + zc * tan_a;
        return kPi / 3.0 * zc * (r0 * r0 + r0 * r + r * r) + kPi * R * R * std::max(0.0, z - hc);
    };
    return below(z1) - below(z0);
}

void HopperRun::place_batch(double z_lo, Particles& P) {
    const double h = fill_.batch_height;
    const bool by_volume = fill_.bed_height > 0;
    const double room = fill_.placement_packing * hopper_volume(z_lo, z_lo + h);
    std::vector<double> d;
    double acc = 0;
    // By volume: what fits, at most what is left; by count: the same, at most the count left.
    const double want = by_volume ? std::min(room, fill_left_) : room;
    while (acc < want && !(!by_volume && double(d.size()) >= fill_left_)) {
        for (double x : sample_psd(psd_, 256, rng_)) {
            if (acc >= want || (!by_volume && double(d.size()) >= fill_left_)) break;
            d.push_back(x);
            acc += sphere_volume(x);
        }
    }
    if (d.empty()) { fill_left_ = 0; return; }
    std::sort(d.begin(), d.end(), std::greater<>());
    const std::size_t before = P.size();
    const double z_hi = std::min(z_lo + std::max(h, 2 * d.front()), top_ - d.front());
    place(d, z_lo, z_hi, z_hi, P, true);
    double placed = 0, mass = 0;
    for (std::size_t i = before; i < P.size(); ++i) {
        placed += sphere_volume(2 * P.radius[i]);
        mass += P.mass[i];
    }
    fill_left_ = by_volume ? fill_left_ - placed : fill_left_ - double(P.size() - before);
    // Below the volume of a mean particle (or less than one particle) nothing is left.
    if (fill_left_ < (by_volume ? sphere_volume(psd_.mean_diameter) : 0.5)) fill_left_ = 0;
    batch_time_ = sim_ ? sim_->time() : 0.0;
    batch_mass_ = mass;
    const double g = sim_ ? sim_->model().gravity.norm() : 9.81;
    batch_fall_ = std::sqrt(2 * std::max(z_hi - z_lo, 0.0) / std::max(g, 1e-12));
}

// The last batch has landed when (1) its top has had the time to fall freely onto the bed top it
// was placed above, plus 20 ms, and (2) the kinetic energy of all particles is below 2 % of the
// batch's mass falling batch_height (the rms speed of the batch below about a fifth of its impact
// speed: what is left is the bed's rattle, not a falling batch). If (2) has not come by twice the
// fall time plus 0.1 s, the batch is released anyway: the placement keeps clear of every particle,
// and the bed is only ever rattling by then.
bool HopperRun::batch_landed() const {
    if (batch_mass_ <= 0) return true;  // a top-up round: the bed is at rest already
    const double t = sim_->time() - batch_time_;
    if (t < batch_fall_ + 0.02) return false;
    if (t >= 2 * batch_fall_ + 0.1) return true;
    const double g = sim_->model().gravity.norm();
    const auto& p = sim_->particles();
    double ke = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
        ke += 0.5 * p.mass[i] * p.v[i].squaredNorm() + 0.5 * p.inertia[i] * p.w[i].squaredNorm();
    return ke < 0.02 * batch_mass_ * g * fill_.batch_height;
}

double HopperRun::place(const std::vector<double>& d, double z_lo, double z_hi, double z_cap, Particles& P,
                        bool avoid_existing) {
    const double R = 0.5 * hopper_.cylinder_diameter, hc = hopper_.cone_height();
    const double gap = 0.02 * psd_.mean_diameter;
    const double dmax = d.front();
    const std::size_t first = P.size();
    P.reserve(first + d.size());
    // Particles already there that could touch the region (the batched fill).
    std::vector<Index> near;
    double dcell = dmax;
    if (avoid_existing)
        for (std::size_t j = 0; j < first; ++j)
            if (P.x[j].z() + P.radius[j] > z_lo - gap && P.x[j].z() - P.radius[j] < z_cap + gap) {
                near.push_back(Index(j));
                dcell = std::max(dcell, 2 * P.radius[j]);
            }
    const double cell = dcell + gap;
    std::unordered_map<std::int64_t, std::vector<Index>> grid;
    auto key = [&](int x, int y, int z) { return (std::int64_t(x + 512) << 42) | (std::int64_t(y + 512) << 21) | std::int64_t(z + 8); };
    auto cidx = [&](double v) { return int(std::floor(v / cell)); };
    for (Index j : near) grid[key(cidx(P.x[j].x()), cidx(P.x[j].y()), cidx(P.x[j].z()))].push_back(j);
    std::uniform_real_distribution<double> u(0, 1);
    const double tan_a = std::tan(deg2rad(hopper_.cone_angle_deg)), cos_a = std::cos(deg2rad(hopper_.cone_angle_deg));
    const double r0 = 0.5 * hopper_.outlet_diameter;
    // Exact clearance from the walls (the cone near its junction with the cylinder is closer
    // than the radial bound suggests).
    const auto check_walls = hopper_walls(hopper_, 1e3);
    for (double di : d) {
        const double ri = 0.5 * di;
        for (int attempt = 0; attempt < 100000; ++attempt) {
            if (attempt > 0 && attempt % 200 == 0) z_hi = std::min(z_cap, z_hi + 2 * dmax);  // grow when crowded
            const double z = z_lo + ri + u(rng_) * std::max(0.0, z_hi - z_lo - 2 * ri);
            double rho_max = z >= hc ? R - ri - gap : (r0 + z * tan_a) - (ri + gap) / cos_a;
            if (z < hc) rho_max = std::min(rho_max, R - ri - gap);
            if (rho_max <= 0) continue;
            const double rr = rho_max * std::sqrt(u(rng_)), ph = 2 * kPi * u(rng_);
            const Vec3 x(rr * std::cos(ph), rr * std::sin(ph), z);
            const int cx = cidx(x.x()), cy = cidx(x.y()), cz = cidx(x.z());
            bool ok = true;
            for (const auto& w : check_walls)
                if (w.closest(x).dist2 < (ri + gap) * (ri + gap)) ok = false;
            for (int dz = -1; dz <= 1 && ok; ++dz)
                for (int dy = -1; dy <= 1 && ok; ++dy)
                    for (int dx = -1; dx <= 1 && ok; ++dx) {
                        auto it = grid.find(key(cx + dx, cy + dy, cz + dz));
                        if (it == grid.end()) continue;
                        for (Index j : it->second) {
                            const double lim = ri + P.radius[j] + gap;
                            if ((P.x[j] - x).squaredNorm() < lim * lim) { ok = false; break; }
                        }
                    }
            if (!ok) continue;
            grid[key(cx, cy, cz)].push_back(Index(P.size()));
            P.add(x, Vec3::Zero(), Vec3::Zero(), di, density_, 0, next_id_++);
            break;
        }
    }
    ++batches_;
    std::ostringstream o;
    o << "fill: batch " << batches_ << " of " << P.size() - first << " particles placed in z = [" << z_lo << ", " << z_hi << "] m\n";
    log_ += o.str();
    return z_hi;
}

const char* HopperRun::phase_name() const {
    switch (phase_) {
        case Phase::filling: return "filling";
        case Phase::discharging: return "discharging";
        case Phase::done: return "done";
    }
    return "?";
}

bool HopperRun::settled() const {
    const auto& p = sim_->particles();
    if (p.size() == 0) return true;
    double ke = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
        ke += 0.5 * p.mass[i] * p.v[i].squaredNorm() + 0.5 * p.inertia[i] * p.w[i].squaredNorm();
    return ke / double(p.size()) < fill_.ke_threshold;
}

// Equivalent flat-surface bed height: the height of a flat top that holds the bed's solid volume
// at its interior packing fraction (measured between the cone top and three mean diameters
// below the highest particle tops).
double HopperRun::measure_bed(double& packing) const {
    const auto& p = sim_->particles();
    const double R = 0.5 * hopper_.cylinder_diameter, r0 = 0.5 * hopper_.outlet_diameter, hc = hopper_.cone_height();
    double vsolid = 0, dmean = 0;
    std::vector<double> tops;
    for (std::size_t i = 0; i < p.size(); ++i) {
        if (p.x[i].z() < 0) continue;
        vsolid += sphere_volume(2 * p.radius[i]);
        dmean += 2 * p.radius[i];
        tops.push_back(p.x[i].z() + p.radius[i]);
    }
    if (tops.empty()) { packing = 0; return 0; }
    dmean /= double(tops.size());
    std::sort(tops.begin(), tops.end());
    const double ztop = tops[std::size_t(0.99 * double(tops.size() - 1))];
    const double v_cone = kPi / 3.0 * hc * (R * R + R * r0 + r0 * r0);
    double z0 = hc, z1 = ztop - 3 * dmean;
    if (z1 - z0 > 4 * dmean) {
        double v = 0;
        for (std::size_t i = 0; i < p.size(); ++i)
            if (p.x[i].z() >= z0 && p.x[i].z() < z1) v += sphere_volume(2 * p.radius[i]);
        packing = v / (kPi * R * R * (z1 - z0));
    } else {
        // A shallow bed: the whole bed up to its top.
        const double vol = ztop > hc ? v_cone + kPi * R * R * (ztop - hc) : v_cone * std::pow(ztop / hc, 3);
        packing = vsolid / vol;
    }
    const double vbed = vsolid / packing;
    if (vbed <= v_cone) return hc * std::cbrt(vbed / v_cone);
    return hc + (vbed - v_cone) / (kPi * R * R);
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
        if (x.z() < p.radius[i] && std::hypot(x.x(), x.y()) < r0 + p.radius[i]) {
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
    s.kinetic = sim_->energies().kinetic();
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
        const double rho = std::hypot(x.x(), x.y());
        if (x.z() < -dis_.remove_below) {
            // Below the outlet plane a particle can only have come through the outlet.
            keep[i] = 0;
            any = true;
            mass_out_ += p.mass[i];
            ++count_out_;
        } else if (x.z() >= 0) {
            // Outside the hopper's wall by more than a radius (tunnelled), or above its top.
            const double rw = x.z() < hc ? r0 + x.z() * tan_a : R;
            if (rho > rw + p.radius[i] || x.z() > top_ + 0.5) {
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

StepStatus HopperRun::advance() {
    if (phase_ == Phase::done) return StepStatus::ok;
    const StepStatus st = sim_->step();
    if (st != StepStatus::ok) return st;
    if (report_.status != StepStatus::ok) return report_.status;
    const std::uint64_t n = sim_->steps();
    const std::uint64_t check = std::max<std::uint64_t>(1, std::uint64_t(0.005 / sim_->model().dt));
    if (phase_ == Phase::filling) {
        fill_peak_overlap_ = std::max(fill_peak_overlap_, sim_->max_overlap_ratio());
        if (n % 50 == 0) remove_out();
        if (report_.status != StepStatus::ok) return report_.status;
        if (fill_left_ > 0 && settled_time_ < 0 && n % check == 0) {
            // Batched fill: the next batch once the last one has landed, just above the bed top
            // (the 99th percentile of the particle tops; the placement keeps clear of the few
            // particles above it).
            if (sim_->time() > fill_.max_time) {
                log_ += "fill: t = " + std::to_string(sim_->time()) + " s: fill.max_time reached with batches still to place: the fill stops here\n";
                fill_left_ = 0;
            } else if (batch_landed()) {
                const auto& p = sim_->particles();
                std::vector<double> tops;
                tops.reserve(p.size());
                for (std::size_t i = 0; i < p.size(); ++i) tops.push_back(p.x[i].z() + p.radius[i]);
                double ztop = 0;
                if (!tops.empty()) {
                    const std::size_t k = std::size_t(0.99 * double(tops.size() - 1));
                    std::nth_element(tops.begin(), tops.begin() + std::ptrdiff_t(k), tops.end());
                    ztop = std::max(0.0, tops[k]);
                }
                const double waited = sim_->time() - batch_time_;
                const bool topup = batch_mass_ <= 0;
                place_batch(ztop + 0.02 * psd_.mean_diameter, sim_->mutable_particles());
                sim_->refresh_forces();
                std::ostringstream o;
                o << "fill: t = " << sim_->time() << " s: "
                  << (topup ? std::string("a top-up batch") : "the last batch landed (after " + std::to_string(waited) + " s)")
                  << ", bed top " << ztop
                  << " m, " << sim_->particles().size() << " particles, overlap now " << sim_->max_overlap_ratio()
                  << ", peak so far " << fill_peak_overlap_ << (fill_left_ > 0 ? "" : "; the last batch") << "\n";
                log_ += o.str();
            }
        } else if (settled_time_ < 0 && n % check == 0 && sim_->time() > 0.05) {
            const bool calm = settled() || sim_->time() > fill_.max_time;
            if (calm) {
                double phi = 0;
                const double h = measure_bed(phi);
                const double dm = psd_.mean_diameter;
                std::ostringstream o;
                if (fill_.bed_height > 0 && !cut_done_ && h > fill_.bed_height + 0.5 * dm) {
                    // Trim the bed to the target: remove particles centred above it.
                    const auto& p = sim_->particles();
                    std::vector<char> keep(p.size(), 1);
                    std::size_t cut = 0;
                    for (std::size_t i = 0; i < p.size(); ++i)
                        if (p.x[i].z() > fill_.bed_height) { keep[i] = 0; ++cut; }
                    sim_->remove_particles(keep);
                    cut_done_ = true;
                    o << "fill: t = " << sim_->time() << " s: bed " << h << " m, removed " << cut
                      << " particles above " << fill_.bed_height << " m\n";
                } else if (fill_.batch_height > 0 && fill_.bed_height > 0 && !cut_done_ && h < fill_.bed_height - dm && topups_ < 4) {
                    // Batched fill short of the target: the deficit, batch by batch as before.
                    const double R = 0.5 * hopper_.cylinder_diameter;
                    fill_left_ = phi * kPi * R * R * (fill_.bed_height - h) * 1.04;
                    ++topups_;
                    batch_time_ = sim_->time();
                    batch_fall_ = 0;  // released at the next check: the bed is at rest
                    batch_mass_ = 0;
                    o << "fill: t = " << sim_->time() << " s: bed " << h << " m is short of " << fill_.bed_height
                      << " m: more batches for the deficit\n";
                } else if (fill_.bed_height > 0 && !cut_done_ && h < fill_.bed_height - dm && batches_ < 8) {
                    // Short of the target: another batch above the bed, sized by the deficit.
                    const double R = 0.5 * hopper_.cylinder_diameter;
                    const double solid = phi * kPi * R * R * (fill_.bed_height - h) * 1.04;
                    std::vector<double> d;
                    double acc = 0;
                    while (acc < solid) {
                        for (double x : sample_psd(psd_, 256, rng_)) { if (acc >= solid) break; d.push_back(x); acc += sphere_volume(x); }
                    }
                    std::sort(d.begin(), d.end(), std::greater<>());
                    double ztop = 0;
                    const auto& p = sim_->particles();
                    for (std::size_t i = 0; i < p.size(); ++i) ztop = std::max(ztop, p.x[i].z() + p.radius[i]);
                    const double z_lo = ztop + 0.02 * dm;
                    const double region = solid / fill_.placement_packing / (kPi * R * R);
                    place(d, z_lo, z_lo + std::max(region, 2 * d.front()), top_ - d.front(), sim_->mutable_particles());
                    sim_->refresh_forces();
                    o << "fill: t = " << sim_->time() << " s: bed " << h << " m is short of " << fill_.bed_height << " m: added a batch\n";
                } else {
                    settled_time_ = sim_->time();
                    settled_.bed_height = h;
                    settled_.packing_fraction = phi;
                    settled_.bulk_density = phi * density_;
                    settled_.particles_filled = sim_->particles().size();
                    settled_.fill_time = sim_->time();
                    psd_filled_ = psd_stats([&] {
                        std::vector<double> d;
                        for (double r : sim_->particles().radius) d.push_back(2 * r);
                        return d;
                    }());
                    o << "fill: t = " << sim_->time() << " s: settled, " << sim_->particles().size()
                      << " particles, bed height " << h << " m, packing fraction " << phi << ", peak overlap in the fill "
                      << fill_peak_overlap_ << " (" << batches_ << (batches_ == 1 ? " batch)" : " batches)")
                      << (sim_->time() > fill_.max_time ? " (fill.max_time reached before the kinetic energy fell below fill.ke_threshold)" : "")
                      << "\n";
                }
                log_ += o.str();
            }
        }
        if (dis_.auto_open && settled_time_ >= 0 && sim_->time() >= settled_time_ + dis_.open_delay) open_outlet();
        return StepStatus::ok;
    }
    // Discharging.
    if (n % 50 == 0) remove_out();
    if (report_.status != StepStatus::ok) return report_.status;
    if (time_since_open() >= next_sample_) {
        sample();
        next_sample_ += dis_.sample_every;
    }
    const double closed_for = closed_for_ + (closed_ ? sim_->time() - closed_at_ : 0.0);
    if (sim_->particles().size() == 0 || time_since_open() - last_discharge_time_ - closed_for > dis_.stall_time ||
        time_since_open() > dis_.max_time) {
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
    // Fit over the samples between fit_from and fit_to of the mass that left.
    std::vector<double> t, m;
    const double total = mass_out_;
    for (const auto& s : series_)
        if (s.mass >= dis_.fit_from * total && s.mass <= dis_.fit_to * total) { t.push_back(s.t); m.push_back(s.mass); }
    double b = 0;
    fit_line(t, m, r.discharge_rate, b, r.r2);
    if (!t.empty()) { r.fit_t0 = t.front(); r.fit_t1 = t.back(); }
    const double g = sim_->model().gravity.norm();
    const auto& ps = psd_filled_;
    for (auto [kind, d] : {std::pair<const char*, double>{"number_mean", ps.mean}, {"mass_median", ps.d50_m}, {"sauter_d32", ps.d32}}) {
        BeverlooPrediction bp;
        bp.diameter_kind = kind;
        bp.d = d;
        bp.rate = beverloo_rate(dis_.beverloo_c, dis_.beverloo_k, r.bulk_density, g, hopper_.outlet_diameter, d);
        bp.error_percent = r.discharge_rate > 0 ? (bp.rate - r.discharge_rate) / r.discharge_rate * 100 : 0;
        r.beverloo.push_back(bp);
    }
    return r;
}

}  // namespace hopper

// ---- checkpoints ----------------------------------------------------------------------------

namespace hopper {

namespace {
std::vector<double> psd_stats_values(const PsdStats& s) {
    return {double(s.count), s.mean, s.sigma_over_mu, s.d10_n, s.d50_n, s.d90_n, s.d10_m, s.d50_m, s.d90_m, s.d32, s.d_min, s.d_max};
}
}  // namespace

void HopperRun::save(Archive& ar) const {
    sim_->save(ar, "sim/");
    std::ostringstream rng;
    rng << rng_;
    ar.put_text("hopper/rng", rng.str());
    ar.put("hopper/phase", std::uint64_t(phase_));
    ar.put("hopper/reals", std::vector<double>{top_, density_, open_time_, settled_time_, last_discharge_time_, next_sample_,
                                                mass_out_});
    ar.put("hopper/counts", std::vector<std::uint64_t>{next_id_, cut_done_ ? 1u : 0u, opened_ ? 1u : 0u, count_out_, lost_,
                                                        std::uint64_t(batches_)});
    const auto& r = settled_;
    ar.put("hopper/settled", std::vector<double>{r.bulk_density, r.packing_fraction, r.bed_height, double(r.particles_filled),
                                                  r.fill_time});
    ar.put("hopper/psd_filled", psd_stats_values(psd_filled_));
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
    ar.put("hopper/outlet_closed", std::vector<double>{closed_ ? 1.0 : 0.0, closed_for_, closed_at_});  // the GUI's close
    ar.put("hopper/batched", std::vector<double>{fill_left_, batch_time_, batch_fall_, batch_mass_, fill_peak_overlap_, double(topups_)});
}

std::string HopperRun::load(const Archive& ar) {
    std::vector<double> reals, settled, psd, t, m, k;
    std::vector<std::uint64_t> counts, c, rem;
    std::uint64_t phase = 0;
    std::string rng, log;
    if (!ar.get_text("hopper/rng", rng) || !ar.get_scalar("hopper/phase", phase) || !ar.get("hopper/reals", reals) ||
        !ar.get("hopper/counts", counts) || !ar.get("hopper/settled", settled) || !ar.get("hopper/psd_filled", psd) ||
        !ar.get("hopper/series/t", t) || !ar.get("hopper/series/mass", m) || !ar.get("hopper/series/kinetic", k) ||
        !ar.get("hopper/series/count", c) || !ar.get("hopper/series/remaining", rem) || !ar.get_text("hopper/log", log))
        return ar.error();
    if (reals.size() != 7 || counts.size() != 6 || settled.size() != 5 || psd.size() != 12 || phase > 2)
        return "the hopper entries have the wrong sizes";
    if (reals[0] != top_ || reals[1] != density_)
        return "the checkpoint's hopper (cylinder top " + std::to_string(reals[0]) + " m) differs from the scene's (" +
               std::to_string(top_) + " m)";
    if (auto e = sim_->load(ar, "sim/"); !e.empty()) return e;
    std::istringstream in(rng);
    in >> rng_;
    if (!in) return "the generator state does not read back";
    phase_ = Phase(phase);
    open_time_ = reals[2]; settled_time_ = reals[3]; last_discharge_time_ = reals[4]; next_sample_ = reals[5]; mass_out_ = reals[6];
    next_id_ = std::uint32_t(counts[0]); cut_done_ = counts[1] != 0; opened_ = counts[2] != 0;
    count_out_ = counts[3]; lost_ = counts[4]; batches_ = int(counts[5]);
    settled_ = HopperResults{};
    settled_.bulk_density = settled[0]; settled_.packing_fraction = settled[1]; settled_.bed_height = settled[2];
    settled_.particles_filled = std::size_t(settled[3]); settled_.fill_time = settled[4];
    psd_filled_ = PsdStats{std::size_t(psd[0]), psd[1], psd[2], psd[3], psd[4], psd[5], psd[6], psd[7], psd[8], psd[9], psd[10], psd[11]};
    series_.clear();
    for (std::size_t i = 0; i < t.size(); ++i) series_.push_back({t[i], m[i], std::size_t(c[i]), std::size_t(rem[i]), k[i]});
    log_ = log;
    std::vector<double> closed;
    if (ar.get("hopper/outlet_closed", closed) && closed.size() == 3) {
        closed_ = closed[0] != 0;
        closed_for_ = closed[1];
        closed_at_ = closed[2];
    }
    // The batched fill's state (absent in checkpoints written before it: a one-batch fill).
    std::vector<double> batched;
    if (ar.get("hopper/batched", batched)) {
        if (batched.size() != 6) return "the hopper entry 'hopper/batched' has the wrong size";
        fill_left_ = batched[0]; batch_time_ = batched[1]; batch_fall_ = batched[2]; batch_mass_ = batched[3];
        fill_peak_overlap_ = batched[4]; topups_ = int(batched[5]);
    } else {
        fill_left_ = 0; batch_time_ = 0; batch_fall_ = 0; batch_mass_ = 0; fill_peak_overlap_ = 0; topups_ = 0;
    }
    report_ = StepReport{};
    return "";
}

}  // namespace hopper
