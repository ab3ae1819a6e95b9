#include "hopper/fields.h"

#include <array>
#include <type_traits>

namespace hopper {

namespace {

template <std::vector<Vec3> Particles::*M>
void vec3_of(const Particles& p, std::size_t i, double* out) {
    const Vec3& v = (p.*M)[i];
    out[0] = v.x(); out[1] = v.y(); out[2] = v.z();
}
template <std::vector<double> Particles::*M>
void real_of(const Particles& p, std::size_t i, double* out) {
    const auto& a = p.*M;
    out[0] = i < a.size() ? a[i] : 0.0;
}
void diameter_of(const Particles& p, std::size_t i, double* out) { out[0] = 2 * p.radius[i]; }
void id_of(const Particles& p, std::size_t i, double* out) { out[0] = double(p.id[i]); }
void material_of(const Particles& p, std::size_t i, double* out) { out[0] = double(p.material[i]); }

/// A state field stored in its own array of Particles (Vec3 or double).
template <class T>
ParticleField stored(std::string_view name, std::string_view unit, bool snap, std::string_view help,
                     std::vector<T> Particles::*m, void (*ex)(const Particles&, std::size_t, double*)) {
    ParticleField f;
    f.name = name; f.unit = unit; f.snapshot = snap; f.state = true; f.help = help; f.extract = ex;
    if constexpr (std::is_same_v<T, Vec3>) { f.components = 3; f.store = FieldStore::vec3; f.vec3 = m; }
    else { f.components = 1; f.store = FieldStore::real; f.real = m; }
    return f;
}
ParticleField vec3_field(std::string_view name, std::string_view unit, bool snap, std::string_view help,
                         std::vector<Vec3> Particles::*m, void (*ex)(const Particles&, std::size_t, double*)) {
    return stored(name, unit, snap, help, m, ex);
}
ParticleField real_field(std::string_view name, std::string_view unit, bool snap, std::string_view help,
                         std::vector<double> Particles::*m, void (*ex)(const Particles&, std::size_t, double*)) {
    return stored(name, unit, snap, help, m, ex);
}

std::vector<ParticleField> make_fields() {
    std::vector<ParticleField> v;
    v.push_back(vec3_field("position", "m", true, "centre position", &Particles::x, &vec3_of<&Particles::x>));
    v.push_back(vec3_field("velocity", "m/s", true, "velocity", &Particles::v, &vec3_of<&Particles::v>));
    v.push_back(vec3_field("angular_velocity", "rad/s", true, "angular velocity", &Particles::w, &vec3_of<&Particles::w>));
    {
        ParticleField d;
        d.name = "diameter"; d.unit = "m"; d.components = 1; d.store = FieldStore::derived;
        d.snapshot = true; d.help = "diameter 2 r"; d.extract = &diameter_of;
        v.push_back(d);
    }
    {
        auto c = real_field("collision_force", "N", true,
                            "sum of the contact force magnitudes on the particle (Particles::force_sum; 0 without force recording)",
                            &Particles::force_sum, &real_of<&Particles::force_sum>);
        c.optional = true;
        v.push_back(c);
    }
    {
        ParticleField id;
        id.name = "id"; id.unit = "-"; id.components = 1; id.store = FieldStore::u32;
        id.snapshot = true; id.state = true; id.help = "stable identifier"; id.extract = &id_of; id.u32 = &Particles::id;
        v.push_back(id);
    }
    v.push_back(vec3_field("force", "N", false, "total force of the last force pass", &Particles::f, &vec3_of<&Particles::f>));
    v.push_back(vec3_field("torque", "N m", false, "total torque of the last force pass", &Particles::t, &vec3_of<&Particles::t>));
    v.push_back(real_field("radius", "m", false, "radius", &Particles::radius, &real_of<&Particles::radius>));
    v.push_back(real_field("mass", "kg", false, "mass", &Particles::mass, &real_of<&Particles::mass>));
    v.push_back(real_field("inertia", "kg m^2", false, "moment of inertia", &Particles::inertia, &real_of<&Particles::inertia>));
    v.push_back(real_field("inv_mass", "1/kg", false, "1/mass", &Particles::inv_mass, &real_of<&Particles::inv_mass>));
    v.push_back(real_field("inv_inertia", "1/(kg m^2)", false, "1/inertia", &Particles::inv_inertia, &real_of<&Particles::inv_inertia>));
    {
        ParticleField m;
        m.name = "material"; m.unit = "-"; m.components = 1; m.store = FieldStore::u16;
        m.state = true; m.help = "index into Model::materials"; m.extract = &material_of; m.u16 = &Particles::material;
        v.push_back(m);
    }
    return v;
}

}  // namespace

std::span<const ParticleField> particle_fields() {
    static const std::vector<ParticleField> fields = make_fields();
    return fields;
}

const ParticleField* find_field(std::string_view name) {
    for (const auto& f : particle_fields())
        if (f.name == name) return &f;
    return nullptr;
}

std::vector<const ParticleField*> snapshot_fields() {
    std::vector<const ParticleField*> out;
    for (const auto& f : particle_fields())
        if (f.snapshot) out.push_back(&f);
    return out;
}

void extract_field(const ParticleField& f, const Particles& p, std::vector<float>& out) {
    const std::size_t n = p.size();
    const int c = f.components;
    out.resize(n * std::size_t(c));
    std::array<double, 3> tmp{};
    for (std::size_t i = 0; i < n; ++i) {
        f.extract(p, i, tmp.data());
        for (int k = 0; k < c; ++k) out[i * std::size_t(c) + std::size_t(k)] = float(tmp[std::size_t(k)]);
    }
}

}  // namespace hopper
