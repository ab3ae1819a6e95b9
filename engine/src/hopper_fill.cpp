// The hopper scenario's fill: random sequential placement of the PSD in batches, the batched
// fill's release of the next batch once the last has landed, and the settling of the bed
// (trimmed to the target height, topped up when short, then marked settled).
#include "hopper/hopper.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <unordered_map>

namespace hopper {

std::vector<double> HopperRun::sample_volume(double volume, std::size_t chunk, double max_count) {
    std::vector<double> d;
    double acc = 0;
    while (acc < volume && double(d.size()) < max_count) {
        for (double x : sample_psd(psd_, chunk, rng_)) {
            if (acc >= volume || double(d.size()) >= max_count) break;
            d.push_back(x);
            acc += sphere_volume(x);
        }
    }
    std::sort(d.begin(), d.end(), std::greater<>());
    return d;
}

void HopperRun::place_batch(double z_lo, Particles& P) {
    const double h = fill_.batch_height;
    const bool by_volume = fill_.bed_height > 0;
    const double room = fill_.placement_packing * hopper_.volume_between(z_lo, z_lo + h);
    // By volume: what fits, at most what is left; by count: the same, at most the count left.
    const double want = by_volume ? std::min(room, fill_left_) : room;
    const std::vector<double> d = sample_volume(want, 256, by_volume ? std::numeric_limits<double>::infinity() : fill_left_);
    if (d.empty()) { fill_left_ = 0; return; }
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
    // Clamped into the key's range (a region far taller than any hopper, from extreme settings,
    // shares its end cells instead of overflowing an int; the distance test stays exact).
    auto cidx = [&](double v) { return int(std::clamp(std::floor(v / cell), -500.0, 1048000.0)); };
    for (Index j : near) grid[key(cidx(P.x[j].x()), cidx(P.x[j].y()), cidx(P.x[j].z()))].push_back(j);
    std::uniform_real_distribution<double> u(0, 1);
    const double angle = hopper_.cone_angle_deg * kPi / 180.0;
    const double tan_a = std::tan(angle), cos_a = std::cos(angle);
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

bool HopperRun::settled(double zmax) const {
    const auto& p = sim_->particles();
    double ke = 0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
        if (!(p.x[i].z() <= zmax)) continue;
        ke += 0.5 * p.mass[i] * p.v[i].squaredNorm() + 0.5 * p.inertia[i] * p.w[i].squaredNorm();
        ++n;
    }
    return n == 0 || ke / double(n) < fill_.ke_threshold;
}

// Equivalent flat-surface bed height: the height of a flat top that holds the bed's solid volume
// at its interior packing fraction (measured between the cone top and three mean diameters
// below the highest particle tops).
double HopperRun::measure_bed(double& packing) const {
    const auto& p = sim_->particles();
    const double R = 0.5 * hopper_.cylinder_diameter, hc = hopper_.cone_height();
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
    double z0 = hc, z1 = ztop - 3 * dmean;
    if (z1 - z0 > 4 * dmean) {
        double v = 0;
        for (std::size_t i = 0; i < p.size(); ++i)
            if (p.x[i].z() >= z0 && p.x[i].z() < z1) v += sphere_volume(2 * p.radius[i]);
        packing = v / (kPi * R * R * (z1 - z0));
    } else {
        // A shallow bed: the whole bed up to its top.
        packing = vsolid / hopper_.fill_volume(ztop);
    }
    return hopper_.fill_height(vsolid / packing);
}

// ---- the fill phase ---------------------------------------------------------------------------

StepStatus HopperRun::advance_fill() {
    const std::uint64_t n = sim_->steps();
    const std::uint64_t check = std::max<std::uint64_t>(1, std::uint64_t(0.005 / sim_->model().dt));
    fill_peak_overlap_ = std::max(fill_peak_overlap_, sim_->max_overlap_ratio());
    if (n % 50 == 0) remove_out();
    if (report_.status != StepStatus::ok) return report_.status;
    if (fill_left_ > 0 && settled_time_ < 0 && n % check == 0) release_next_batch();
    else if (settled_time_ < 0 && n % check == 0 && sim_->time() > 0.05) settle();
    if (dis_.auto_open && settled_time_ >= 0 && sim_->time() >= settled_time_ + dis_.open_delay) open_outlet();
    return StepStatus::ok;
}

// Batched fill: the next batch once the last one has landed, just above the bed top (the 99th
// percentile of the particle tops; the placement keeps clear of the few particles above it).
void HopperRun::release_next_batch() {
    if (sim_->time() > fill_.max_time) {
        log_ += "fill: t = " + std::to_string(sim_->time()) + " s: fill.max_time reached with batches still to place: the fill stops here\n";
        fill_left_ = 0;
        return;
    }
    if (!batch_landed()) return;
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

// ---- the settle phase -------------------------------------------------------------------------

void HopperRun::settle() {
    const bool calm = settled() || sim_->time() > fill_.max_time;
    // A bed to be trimmed: with e near 1 the loose top, which the cut removes, rattles longest
    // (paper-mono: the mean kinetic energy of the whole bed falls from 8e-7 to 1e-8 J per
    // particle in the 0.4 s after the landing, most of it the top's; the cut then takes it below
    // 1e-9). The cut needs only the part that stays at rest (the same threshold over the
    // particles centred below the target); the bed left after the cut must then come to rest
    // as a whole, as before, before it counts as settled.
    const bool to_cut = fill_.bed_height > 0 && !cut_done_;
    const bool calm_below = to_cut && !calm && settled(fill_.bed_height);
    if (!calm && !calm_below) return;
    double phi = 0;
    const double h = measure_bed(phi);
    const double dm = psd_.mean_diameter;
    const double R = 0.5 * hopper_.cylinder_diameter;
    const bool too_high = to_cut && h > fill_.bed_height + 0.5 * dm;
    if (!calm && !too_high) return;  // the other branches need the whole bed at rest
    const bool short_of_target = fill_.bed_height > 0 && !cut_done_ && h < fill_.bed_height - dm;
    std::ostringstream o;
    if (too_high) {
        // Trim the bed to the target: remove particles centred above it.
        const auto& p = sim_->particles();
        std::vector<char> keep(p.size(), 1);
        std::size_t cut = 0;
        for (std::size_t i = 0; i < p.size(); ++i)
            if (p.x[i].z() > fill_.bed_height) { keep[i] = 0; ++cut; }
        sim_->remove_particles(keep);
        cut_done_ = true;
        o << "fill: t = " << sim_->time() << " s: bed " << h << " m, removed " << cut
          << " particles above " << fill_.bed_height << " m"
          << (calm ? "" : " (the part below at rest, the top still moving)") << "\n";
    } else if (fill_.batch_height > 0 && short_of_target && topups_ < 4) {
        // Batched fill short of the target: the deficit, batch by batch as before.
        fill_left_ = phi * kPi * R * R * (fill_.bed_height - h) * 1.04;
        ++topups_;
        batch_time_ = sim_->time();
        batch_fall_ = 0;  // released at the next check: the bed is at rest
        batch_mass_ = 0;
        o << "fill: t = " << sim_->time() << " s: bed " << h << " m is short of " << fill_.bed_height
          << " m: more batches for the deficit\n";
    } else if (short_of_target && batches_ < 8) {
        // Short of the target: another batch above the bed, sized by the deficit.
        const double solid = phi * kPi * R * R * (fill_.bed_height - h) * 1.04;
        const std::vector<double> d = sample_volume(solid, 256);
        double ztop = 0;
        const auto& p = sim_->particles();
        for (std::size_t i = 0; i < p.size(); ++i) ztop = std::max(ztop, p.x[i].z() + p.radius[i]);
        const double z_lo = ztop + 0.02 * dm;
        const double region = solid / fill_.placement_packing / (kPi * R * R);
        place(d, z_lo, z_lo + std::max(region, 2 * d.front()), top_ - d.front(), sim_->mutable_particles());
        sim_->refresh_forces();
        o << "fill: t = " << sim_->time() << " s: bed " << h << " m is short of " << fill_.bed_height << " m: added a batch\n";
    } else {
        o << mark_settled(h, phi);
    }
    log_ += o.str();
}

std::string HopperRun::mark_settled(double h, double phi) {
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
    std::ostringstream o;
    o << "fill: t = " << sim_->time() << " s: settled, " << sim_->particles().size()
      << " particles, bed height " << h << " m, packing fraction " << phi << ", peak overlap in the fill "
      << fill_peak_overlap_ << " (" << batches_ << (batches_ == 1 ? " batch)" : " batches)")
      << (sim_->time() > fill_.max_time ? " (fill.max_time reached before the kinetic energy fell below fill.ke_threshold)" : "")
      << "\n";
    return o.str();
}

}  // namespace hopper
