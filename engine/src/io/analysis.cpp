#include "hopper/io/analysis.h"

#include "hopper/io/h5.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>

namespace hopper::io {

namespace {

constexpr double kRad2Deg = 180.0 / kPi;

struct View {
    const float* x = nullptr;
    const float* v = nullptr;
    const float* w = nullptr;
    const float* d = nullptr;
    const float* f = nullptr;
};

View view_of(const SnapshotFrame& fr) {
    View s;
    auto get = [&](const char* n) { const auto* c = fr.column(n); return c && !c->values.empty() ? c->values.data() : nullptr; };
    s.x = get("position"); s.v = get("velocity"); s.w = get("angular_velocity"); s.d = get("diameter"); s.f = get("collision_force");
    return s;
}

/// Angle of (a, b) from the downward vertical, where b is the vertical component (radians).
double angle_from_down(double horizontal, double vertical) { return std::atan2(std::abs(horizontal), -vertical); }

}  // namespace

namespace {

using Frames = std::vector<std::reference_wrapper<const SnapshotFrame>>;

/// The (r, z) map's extent and bins over the frames; returns the largest force.
double set_up_map(const Frames& frames, const AnalysisSpec& spec, AnalysisResult& R) {
    double rmax = 0, zmax = 0, fmax = 0;
    for (const SnapshotFrame& fr : frames) {
        const View s = view_of(fr);
        for (std::size_t i = 0; i < fr.count; ++i) {
            const double z = s.x[3 * i + 2];
            if (z < 0) continue;
            rmax = std::max(rmax, std::hypot(double(s.x[3 * i]), double(s.x[3 * i + 1])));
            zmax = std::max(zmax, z);
            if (s.f) fmax = std::max(fmax, double(s.f[i]));
        }
    }
    R.nr = std::max(1, int(std::ceil(rmax / spec.bin)));
    R.nz = std::max(1, int(std::ceil(zmax / spec.bin)));
    R.map.assign(std::size_t(R.nr) * std::size_t(R.nz), MapBin{});
    for (int k = 0; k < R.nz; ++k)
        for (int j = 0; j < R.nr; ++j) {
            auto& b = R.map[std::size_t(k) * std::size_t(R.nr) + std::size_t(j)];
            b.r0 = j * spec.bin;
            b.z0 = k * spec.bin;
        }
    return fmax;
}

/// The force histogram's upper edge: the force_quantile of all forces (the tail is long).
double force_range(const Frames& frames, const AnalysisSpec& spec, double fmax) {
    double fhi = fmax;
    {
        std::vector<float> all;
        for (const SnapshotFrame& fr : frames) {
            const View s = view_of(fr);
            if (!s.f) continue;
            for (std::size_t i = 0; i < fr.count; ++i)
                if (s.x[3 * i + 2] >= 0) all.push_back(s.f[i]);
        }
        if (!all.empty()) {
            const std::size_t k = std::min(all.size() - 1, std::size_t(spec.force_quantile * double(all.size() - 1)));
            std::nth_element(all.begin(), all.begin() + std::ptrdiff_t(k), all.end());
            fhi = all[k] > 0 ? double(all[k]) : fmax;
        }
    }
    return fhi;
}

/// What the frames add up to: the histogram, the forces, the radial profile at the cone
/// height, the slab means and the totals of the whole-bed means.
struct Sums {
    int nf = 1, npr = 1;
    double fhi = 0;
    std::vector<double> hist;
    std::vector<float> forces;
    std::vector<std::vector<double>> prof;  // per radial bin: the snapshot means
    std::vector<double> slab_means;
    double tot_n = 0, tot_w = 0, tot_vr = 0, tot_abs_vr = 0, tot_abs_wr = 0, tot_abs_wz = 0, tot_ang = 0, tot_ang_w = 0;

    /// Adds one frame: its row of the time series and its share of every sum and map bin.
    void add(const SnapshotFrame& fr, const AnalysisSpec& spec, AnalysisResult& R) {
        const View s = view_of(fr);
        TimeRow row;
        row.t = fr.time_since_open;
        row.discharged_mass = fr.discharged_mass;
        double W = 0, Wa = 0, fsum = 0;
        std::vector<double> pf(std::size_t(npr), 0.0), pn(std::size_t(npr), 0.0);
        double slab_f = 0, slab_n = 0;
        for (std::size_t i = 0; i < fr.count; ++i) {
            const double x = s.x[3 * i], y = s.x[3 * i + 1], z = s.x[3 * i + 2];
            if (z < 0) continue;
            const double r = std::hypot(x, y);
            const double ex = r > 1e-12 ? x / r : 1.0, ey = r > 1e-12 ? y / r : 0.0;
            const double vx = s.v[3 * i], vy = s.v[3 * i + 1], vz = s.v[3 * i + 2];
            const double vr = vx * ex + vy * ey;
            const double wr = s.w ? s.w[3 * i] * ex + s.w[3 * i + 1] * ey : 0.0;
            const double wz = s.w ? double(s.w[3 * i + 2]) : 0.0;
            const double d = s.d[i];
            const double m = kPi / 6.0 * d * d * d;
            const double force = s.f ? double(s.f[i]) : 0.0;
            ++row.particles;
            row.n_abs_vr += std::abs(vr); row.n_abs_wr += std::abs(wr); row.n_abs_wz += std::abs(wz);
            W += m;
            row.vr += m * vr; row.abs_vr += m * std::abs(vr);
            row.wr += m * wr; row.abs_wr += m * std::abs(wr);
            row.wz += m * wz; row.abs_wz += m * std::abs(wz);
            fsum += force;
            const double speed = std::sqrt(vx * vx + vy * vy + vz * vz);
            if (speed > spec.min_speed) {
                row.angle_deg += m * std::acos(std::clamp(-vz / speed, -1.0, 1.0)) * kRad2Deg;
                Wa += m;
            }
            const int j = std::min(R.nr - 1, int(r / spec.bin)), k = std::min(R.nz - 1, int(z / spec.bin));
            auto& b = R.map[std::size_t(k) * std::size_t(R.nr) + std::size_t(j)];
            b.volume += m; ++b.samples;
            b.vr += m * vr; b.vz += m * vz; b.wr += m * wr; b.wz += m * wz;
            b.abs_wr += m * std::abs(wr); b.abs_wz += m * std::abs(wz);
            if (s.f) {
                forces.push_back(float(force));
                const int h = fhi > 0 ? std::min(nf - 1, int(force / fhi * nf)) : 0;
                hist[std::size_t(h)] += 1;
                if (std::abs(z - spec.z_profile) <= 0.5 * spec.slab) {
                    pf[std::size_t(j)] += force; pn[std::size_t(j)] += 1;
                    slab_f += force; slab_n += 1;
                }
            }
        }
        tot_w += W;
        tot_n += double(row.particles);
        R.n_abs_vr += row.n_abs_vr; R.n_abs_wr += row.n_abs_wr; R.n_abs_wz += row.n_abs_wz;
        if (row.particles) {
            const double n = double(row.particles);
            row.n_abs_vr /= n; row.n_abs_wr /= n; row.n_abs_wz /= n;
        }
        tot_vr += row.vr; tot_abs_vr += row.abs_vr; tot_abs_wr += row.abs_wr; tot_abs_wz += row.abs_wz;
        tot_ang += row.angle_deg; tot_ang_w += Wa;
        if (W > 0) {
            row.vr /= W; row.abs_vr /= W; row.wr /= W; row.abs_wr /= W; row.wz /= W; row.abs_wz /= W;
        }
        row.angle_deg = Wa > 0 ? row.angle_deg / Wa : 0.0;
        row.force = row.particles ? fsum / double(row.particles) : 0.0;
        R.series.push_back(row);
        for (int j = 0; j < npr; ++j)
            if (pn[std::size_t(j)] > 0) prof[std::size_t(j)].push_back(pf[std::size_t(j)] / pn[std::size_t(j)]);
        if (slab_n > 0) { slab_means.push_back(slab_f / slab_n); R.slab_samples += std::size_t(slab_n); }
    }

    /// The means, the map's directions, the force statistics and the profile's fluctuation.
    void finish(std::size_t nframes, const AnalysisSpec& spec, AnalysisResult& R);
};

void Sums::finish(std::size_t nframes, const AnalysisSpec& spec, AnalysisResult& R) {
    if (tot_w > 0) {
        R.vr = tot_vr / tot_w; R.abs_vr = tot_abs_vr / tot_w; R.abs_wr = tot_abs_wr / tot_w; R.abs_wz = tot_abs_wz / tot_w;
    }
    if (tot_n > 0) { R.n_abs_vr /= tot_n; R.n_abs_wr /= tot_n; R.n_abs_wz /= tot_n; }
    R.angle_particles_deg = tot_ang_w > 0 ? tot_ang / tot_ang_w : 0.0;
    double map_ang = 0, map_w = 0;
    for (auto& b : R.map) {
        if (b.volume <= 0) continue;
        b.occupied = b.samples >= nframes;
        b.vr /= b.volume; b.vz /= b.volume; b.wr /= b.volume; b.wz /= b.volume; b.abs_wr /= b.volume; b.abs_wz /= b.volume;
        if (b.occupied && std::hypot(b.vr, b.vz) > spec.min_speed) {
            map_ang += b.volume * angle_from_down(b.vr, b.vz) * kRad2Deg;
            map_w += b.volume;
        }
    }
    R.angle_map_deg = map_w > 0 ? map_ang / map_w : 0.0;
    const double nforce = double(forces.size());
    R.hist_fraction.resize(std::size_t(nf));
    for (int k = 0; k < nf; ++k) R.hist_fraction[std::size_t(k)] = nforce > 0 ? hist[std::size_t(k)] / nforce : 0.0;
    if (!forces.empty()) {
        double sum = 0;
        for (float f : forces) sum += f;
        R.force_mean = sum / nforce;
        auto q = [&](double p) {
            const std::size_t k = std::min(forces.size() - 1, std::size_t(p * double(forces.size() - 1)));
            std::nth_element(forces.begin(), forces.begin() + std::ptrdiff_t(k), forces.end());
            return double(forces[k]);
        };
        R.force_median = q(0.5);
        R.force_p90 = q(0.9);
    }
    auto mean_std = [](const std::vector<double>& v, double& mean, double& sd) {
        mean = sd = 0;
        if (v.empty()) return;
        for (double x : v) mean += x;
        mean /= double(v.size());
        for (double x : v) sd += (x - mean) * (x - mean);
        sd = v.size() > 1 ? std::sqrt(sd / double(v.size() - 1)) : 0.0;
    };
    double fl = 0;
    int nfl = 0;
    for (int j = 0; j < npr; ++j) {
        if (prof[std::size_t(j)].empty()) continue;
        double m = 0, sd = 0;
        mean_std(prof[std::size_t(j)], m, sd);
        R.profile_r.push_back((j + 0.5) * spec.bin);
        R.profile_mean.push_back(m);
        R.profile_std.push_back(sd);
        fl += sd;
        ++nfl;
    }
    R.profile_fluctuation = nfl ? fl / nfl : 0.0;
    double sm = 0;
    mean_std(slab_means, sm, R.slab_mean_std);
}

}  // namespace

AnalysisResult analyze_frames(const std::vector<SnapshotFrame>& all_frames, const AnalysisSpec& spec, double mass_total) {
    // Frames without the fields the measurements need are left out.
    Frames frames;
    for (const auto& fr : all_frames) {
        const View s = view_of(fr);
        if (s.x && s.v && s.d) frames.push_back(std::cref(fr));
    }
    AnalysisResult R;
    R.snapshots = frames.size();
    R.mass_total = mass_total;
    R.bin = spec.bin;
    if (frames.empty()) return R;
    R.t_start = frames.front().get().time_since_open;
    R.t_end = frames.back().get().time_since_open;
    R.mass_end = frames.back().get().discharged_mass;
    const double fmax = set_up_map(frames, spec, R);
    R.force_max = fmax;
    Sums S;
    S.fhi = force_range(frames, spec, fmax);
    S.nf = std::max(1, spec.force_bins);
    R.hist_edges.resize(std::size_t(S.nf) + 1);
    for (int k = 0; k <= S.nf; ++k) R.hist_edges[std::size_t(k)] = S.fhi * k / S.nf;
    S.hist.assign(std::size_t(S.nf), 0.0);
    // Radial profile at the cone height: per snapshot, the mean force in each radial bin.
    S.npr = R.nr;
    S.prof.resize(std::size_t(S.npr));
    for (const SnapshotFrame& fr : frames) S.add(fr, spec, R);
    S.finish(frames.size(), spec, R);
    return R;
}

bool analyze_run(const std::filesystem::path& run_h5, AnalysisSpec spec, AnalysisResult& out, std::string& err,
                 AnalysisSpec* used) {
    RunReader rd;
    if (!rd.open(run_h5, err)) return false;
    double hc = 0;
    if (spec.z_profile <= 0) {
        if (!rd.read_attribute("/hopper", "cone_height_m", hc) || hc <= 0) {
            err = run_h5.string() + ": no /hopper cone height in the run file (missing, or damaged: its checksum differs): set analysis.z_profile";
            return false;
        }
        spec.z_profile = hc;
    }
    if (used) *used = spec;
    // The finally discharged mass: the discharge table's last row, else the last snapshot's.
    double total = 0;
    std::vector<double> m;
    std::string e2;
    if (rd.read_column("/discharge", "mass_kg", m, e2) && !m.empty()) total = m.back();
    else if (e2.rfind("no dataset", 0) != 0) { err = run_h5.string() + ": " + e2; return false; }  // there but damaged
    for (const auto& s : rd.snapshots()) total = std::max(total, s.discharged_mass);
    if (total <= 0) {
        err = run_h5.string() + ": nothing was discharged in the snapshots (is it a hopper run that opened its outlet?)";
        return false;
    }
    std::vector<SnapshotFrame> frames;
    for (const auto& s : rd.snapshots()) {
        if (s.time_since_open <= 0 || s.discharged_mass > spec.mass_fraction * total) continue;
        if (s.phase != "discharging" && s.phase != "done") continue;
        SnapshotFrame fr;
        fr.index = s.index; fr.time = s.time; fr.step = s.step; fr.phase = s.phase;
        fr.time_since_open = s.time_since_open; fr.discharged_mass = s.discharged_mass; fr.count = s.count;
        for (const auto* f : snapshot_fields()) {
            if (f->store == FieldStore::u32) continue;
            SnapshotFrame::Column c;
            c.field = f;
            if (!rd.read(s, std::string(f->name), c.values, err)) return false;
            for (float v : c.values)
                if (!std::isfinite(v)) {
                    err = run_h5.string() + ": " + s.group + "/" + std::string(f->name) +
                          " holds a value that is not finite (the run file is damaged)";
                    return false;
                }
            fr.columns.push_back(std::move(c));
        }
        frames.push_back(std::move(fr));
    }
    if (frames.empty()) {
        err = run_h5.string() + ": no snapshot lies in the first half of the discharge: lower output.snapshot_every";
        return false;
    }
    out = analyze_frames(frames, spec, total);
    return true;
}

bool write_analysis_csv(const AnalysisResult& r, const AnalysisSpec& spec, const std::filesystem::path& dir, std::string& err) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    auto write = [&](const char* name, const std::string& text) {
        std::ofstream o(dir / name);
        o << text;
        if (!o) { err = "cannot write " + (dir / name).string(); return false; }
        return true;
    };
    std::ostringstream map, ts, hist, prof, js;
    for (auto* o : {&map, &ts, &hist, &prof, &js}) o->precision(8);
    map << "r0_m,z0_m,r_centre_m,z_centre_m,samples,occupied,volume_m3,vr_m_s,vz_m_s,wr_rad_s,wz_rad_s,abs_wr_rad_s,abs_wz_rad_s\n";
    for (const auto& b : r.map)
        map << b.r0 << "," << b.z0 << "," << b.r0 + 0.5 * r.bin << "," << b.z0 + 0.5 * r.bin << "," << b.samples << ","
            << (b.occupied ? 1 : 0) << "," << b.volume
            << "," << b.vr << "," << b.vz << "," << b.wr << "," << b.wz << "," << b.abs_wr << "," << b.abs_wz << "\n";
    ts << "t_since_open_s,discharged_mass_kg,particles,vr_m_s,abs_vr_m_s,wr_rad_s,abs_wr_rad_s,wz_rad_s,abs_wz_rad_s,angle_deg,"
          "mean_force_N,number_abs_vr_m_s,number_abs_wr_rad_s,number_abs_wz_rad_s\n";
    for (const auto& t : r.series)
        ts << t.t << "," << t.discharged_mass << "," << t.particles << "," << t.vr << "," << t.abs_vr << "," << t.wr << ","
           << t.abs_wr << "," << t.wz << "," << t.abs_wz << "," << t.angle_deg << "," << t.force << "," << t.n_abs_vr << ","
           << t.n_abs_wr << "," << t.n_abs_wz << "\n";
    hist << "force_lo_N,force_hi_N,fraction\n";  // the last bin also holds the forces above its upper edge
    for (std::size_t k = 0; k < r.hist_fraction.size(); ++k)
        hist << r.hist_edges[k] << "," << r.hist_edges[k + 1] << "," << r.hist_fraction[k] << "\n";
    prof << "r_centre_m,mean_force_N,std_over_snapshots_N\n";
    for (std::size_t k = 0; k < r.profile_r.size(); ++k) prof << r.profile_r[k] << "," << r.profile_mean[k] << "," << r.profile_std[k] << "\n";
    js << "{\n  \"window\": \"first half of the discharge by discharged mass\",\n"
       << "  \"mass_fraction\": " << spec.mass_fraction << ",\n  \"snapshots\": " << r.snapshots << ",\n"
       << "  \"t_start_s\": " << r.t_start << ",\n  \"t_end_s\": " << r.t_end << ",\n"
       << "  \"mass_total_kg\": " << r.mass_total << ",\n  \"mass_at_end_kg\": " << r.mass_end << ",\n"
       << "  \"bin_m\": " << r.bin << ",\n  \"angle_particles_deg\": " << r.angle_particles_deg << ",\n"
       << "  \"angle_map_deg\": " << r.angle_map_deg << ",\n  \"mean_vr_m_s\": " << r.vr << ",\n"
       << "  \"mean_abs_vr_m_s\": " << r.abs_vr << ",\n  \"mean_abs_wr_rad_s\": " << r.abs_wr << ",\n"
       << "  \"mean_abs_wz_rad_s\": " << r.abs_wz << ",\n  \"number_mean_abs_vr_m_s\": " << r.n_abs_vr << ",\n"
       << "  \"number_mean_abs_wr_rad_s\": " << r.n_abs_wr << ",\n  \"number_mean_abs_wz_rad_s\": " << r.n_abs_wz << ",\n"
       << "  \"force_mean_N\": " << r.force_mean << ",\n"
       << "  \"force_median_N\": " << r.force_median << ",\n  \"force_p90_N\": " << r.force_p90 << ",\n"
       << "  \"force_max_N\": " << r.force_max << ",\n  \"z_profile_m\": " << spec.z_profile << ",\n"
       << "  \"slab_m\": " << spec.slab << ",\n  \"profile_fluctuation_N\": " << r.profile_fluctuation << ",\n"
       << "  \"slab_mean_std_N\": " << r.slab_mean_std << ",\n  \"slab_samples\": " << r.slab_samples << "\n}\n";
    return write("velocity_map.csv", map.str()) && write("time_series.csv", ts.str()) &&
           write("force_histogram.csv", hist.str()) && write("force_profile.csv", prof.str()) &&
           write("analysis.json", js.str());
}

}  // namespace hopper::io
