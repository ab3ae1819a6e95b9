#include "render/snapshot.h"

#include "hopper/hopper.h"
#include "hopper/simulation.h"

#include <algorithm>
#include <cmath>

namespace hopperapp {

namespace {

const FieldInfo kFields[] = {
    {ColourField::diameter, "diameter", "diameter", "mm", 1e3, false, "diameter"},
    {ColourField::speed, "velocity", "speed |v|", "m/s", 1.0, false, "velocity"},
    {ColourField::radial_velocity, "radial-velocity", "radial velocity", "m/s", 1.0, true, "velocity"},
    {ColourField::vertical_velocity, "vertical-velocity", "vertical velocity", "m/s", 1.0, true, "velocity"},
    {ColourField::angular_velocity, "angular-velocity", "angular velocity |w|", "rad/s", 1.0, false, "angular_velocity"},
    {ColourField::force, "force", "contact force sum", "N", 1.0, false, "collision_force"},
};

}  // namespace

const FieldInfo& field_info(ColourField f) {
    for (const auto& fi : kFields)
        if (fi.field == f) return fi;
    return kFields[1];
}

std::optional<ColourField> parse_field(const std::string& name) {
    std::string n = name;
    std::replace(n.begin(), n.end(), '_', '-');
    if (n == "speed") return ColourField::speed;
    for (const auto& fi : kFields)
        if (n == fi.name) return fi.field;
    return std::nullopt;
}

std::string field_names() {
    std::string s;
    for (const auto& fi : kFields) {
        if (!s.empty()) s += ", ";
        s += fi.name;
    }
    return s;
}

ColourRange colour_range(const std::vector<float>& values, ColourField field, const RangeSpec& spec) {
    ColourRange r;
    if (spec.fixed) {
        r.lo = spec.lo;
        r.hi = spec.hi;
        r.automatic = false;
        return r;
    }
    const bool sym = field_info(field).is_signed;
    std::vector<float> v;
    v.reserve(values.size());
    for (float x : values)
        if (std::isfinite(x)) v.push_back(sym ? std::abs(x) : x);
    if (v.empty()) {
        r.lo = sym ? -1 : 0;
        r.hi = 1;
        return r;
    }
    const double p = std::clamp(spec.percentile, 0.0, 0.5);
    auto quantile = [&](double q) {
        const std::size_t k = std::min(v.size() - 1, std::size_t(std::llround(q * double(v.size() - 1))));
        std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(k), v.end());
        return double(v[k]);
    };
    if (sym) {
        const double m = quantile(1 - p);
        r.lo = -m;
        r.hi = m;
    } else {
        r.hi = quantile(1 - p);
        r.lo = quantile(p);
    }
    if (!(r.hi > r.lo)) {  // a constant field: a small range about it
        const double c = 0.5 * (r.lo + r.hi), w = std::max(1e-6, std::abs(c) * 0.05);
        r.lo = sym ? -std::max(w, std::abs(c)) : c - w;
        r.hi = sym ? std::max(w, std::abs(c)) : c + w;
    }
    return r;
}

float field_value(ColourField field, const hopper::Vec3& x, const hopper::Vec3& v, const hopper::Vec3& w,
                  double radius, double force_sum) {
    const double s = field_info(field).scale;
    switch (field) {
        case ColourField::diameter: return float(2 * radius * s);
        case ColourField::speed: return float(v.norm() * s);
        case ColourField::radial_velocity: {
            const double rho = std::hypot(x.x(), x.y());
            return rho > 1e-12 ? float((v.x() * x.x() + v.y() * x.y()) / rho * s) : 0.0f;
        }
        case ColourField::vertical_velocity: return float(v.z() * s);
        case ColourField::angular_velocity: return float(w.norm() * s);
        case ColourField::force: return float(force_sum * s);
    }
    return 0;
}

void take_snapshot(const hopper::Simulation& sim, const hopper::HopperRun* run, ColourField field,
                   const std::string& scene_name, Snapshot& out) {
    const auto& p = sim.particles();
    const std::size_t n = p.size();
    out.scene = scene_name;
    out.time = sim.time();
    out.steps = sim.steps();
    out.field = field;
    out.centre.resize(n);
    out.radius.resize(n);
    out.value.resize(n);
    const bool has_force = p.force_sum.size() == n;
    for (std::size_t i = 0; i < n; ++i) {
        out.centre[i] = {float(p.x[i].x()), float(p.x[i].y()), float(p.x[i].z())};
        out.radius[i] = float(p.radius[i]);
        out.value[i] = field_value(field, p.x[i], p.v[i], p.w[i], p.radius[i], has_force ? p.force_sum[i] : 0.0);
    }
    out.walls = sim.model().walls;
    out.hopper = run != nullptr;
    out.series_t.clear();
    out.series_mass.clear();
    if (run) {
        out.phase = run->phase_name();
        out.time_since_open = run->time_since_open();
        const auto& ser = run->series();
        out.series_t.reserve(ser.size());
        out.series_mass.reserve(ser.size());
        for (const auto& s : ser) {
            out.series_t.push_back(float(s.t));
            out.series_mass.push_back(float(s.mass));
        }
        const auto res = run->results();
        out.discharged_mass = res.mass_discharged;
        out.discharged_count = res.count_discharged;
        out.filled = res.particles_filled;
        out.discharge_rate = res.discharge_rate;
    } else {
        out.phase.clear();
        out.time_since_open = 0;
        out.discharged_mass = 0;
        out.discharged_count = 0;
        out.filled = 0;
        out.discharge_rate = 0;
    }
}

}  // namespace hopperapp
