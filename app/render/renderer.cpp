#include "render/renderer.h"

#include "render/gl.h"
#include "render/shader.h"

#include <algorithm>
#include <cmath>

namespace hopperapp {

namespace {
constexpr float kTwoPi = 6.28318530718f;

Eigen::Vector3f to_f(const hopper::Vec3& v) { return v.cast<float>(); }

void push(std::vector<float>& out, const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
    out.insert(out.end(), {p.x(), p.y(), p.z(), n.x(), n.y(), n.z()});
}
}  // namespace

std::array<float, 3> Lighting::light_unit() const {
    const Eigen::Vector3f l = Eigen::Vector3f(light[0], light[1], light[2]).normalized();
    return {l.x(), l.y(), l.z()};
}

std::array<float, 3> Lighting::lit_colour(const std::array<float, 3>& rgb, const std::array<float, 3>& n,
                                          const std::array<float, 3>& v) const {
    const auto lu = light_unit();
    const Eigen::Vector3f L(lu[0], lu[1], lu[2]), N(n[0], n[1], n[2]), V(v[0], v[1], v[2]);
    const Eigen::Vector3f H = (L + V).normalized();
    const float lambert = std::max(N.dot(L), 0.0f);
    const float spec = lambert > 0 ? std::pow(std::max(N.dot(H), 0.0f), shininess) : 0.0f;
    std::array<float, 3> out{};
    for (int k = 0; k < 3; ++k) out[std::size_t(k)] = rgb[std::size_t(k)] * (ambient + diffuse * lambert) + specular * spec;
    return out;
}

WallGeometry build_wall_geometry(const std::vector<hopper::Wall>& walls, const Eigen::Vector3f& section_dir, int segments,
                                 float z_max) {
    WallGeometry g;
    const int n = std::max(segments, 8);
    for (const auto& w : walls) {
        if (!w.enabled) continue;
        switch (w.kind) {
            case hopper::Wall::Kind::plane: break;
            case hopper::Wall::Kind::axi: {
                const auto& a = w.axi;
                const Eigen::Vector3f o = to_f(a.origin), ax = to_f(a.axis).normalized();
                const Eigen::Vector3f e1 = to_f(a.axis.unitOrthogonal()).normalized(), e2 = ax.cross(e1);
                float r0 = float(a.rho0), h0 = float(a.h0), r1 = float(a.rho1), h1 = float(a.h1);
                if (ax.z() > 0.999f && std::isfinite(z_max)) {  // cut off above z_max
                    const float h_max = (z_max - o.z()) / ax.z();
                    if (h0 > h_max && h1 > h_max) break;
                    if (h0 > h_max || h1 > h_max) {
                        const float f = (h_max - h0) / (h1 - h0);
                        const float rc = r0 + f * (r1 - r0);
                        if (h0 > h_max) { r0 = rc; h0 = h_max; } else { r1 = rc; h1 = h_max; }
                    }
                }
                // Meridian normal: perpendicular to the segment (d_rho, d_h) in the (rho, h) plane.
                Eigen::Vector2f mn(h1 - h0, -(r1 - r0));
                if (mn.norm() < 1e-12f) break;
                mn.normalize();
                auto point = [&](float rho, float h, float phi) {
                    return Eigen::Vector3f(o + h * ax + rho * (std::cos(phi) * e1 + std::sin(phi) * e2));
                };
                auto normal = [&](float phi) {
                    return Eigen::Vector3f(mn.x() * (std::cos(phi) * e1 + std::sin(phi) * e2) + mn.y() * ax);
                };
                for (int k = 0; k < n; ++k) {
                    const float p0 = kTwoPi * float(k) / float(n), p1 = kTwoPi * float(k + 1) / float(n);
                    const Eigen::Vector3f a0 = point(r0, h0, p0), a1 = point(r0, h0, p1), b0 = point(r1, h1, p0),
                                          b1 = point(r1, h1, p1);
                    const Eigen::Vector3f n0 = normal(p0), n1 = normal(p1);
                    push(g.triangles, a0, n0); push(g.triangles, b0, n0); push(g.triangles, b1, n1);
                    push(g.triangles, a0, n0); push(g.triangles, b1, n1); push(g.triangles, a1, n1);
                }
                for (const auto& [rho, h] : {std::pair<float, float>{r0, h0}, {r1, h1}}) {
                    if (rho < 1e-9f) continue;
                    for (int k = 0; k < n; ++k) {
                        const float p0 = kTwoPi * float(k) / float(n), p1 = kTwoPi * float(k + 1) / float(n);
                        push(g.lines, point(rho, h, p0), Eigen::Vector3f::Zero());
                        push(g.lines, point(rho, h, p1), Eigen::Vector3f::Zero());
                    }
                }
                if (section_dir.squaredNorm() > 0.5f) {
                    Eigen::Vector3f s = section_dir - section_dir.dot(ax) * ax;
                    if (s.norm() > 1e-6f) {
                        s.normalize();
                        for (float sign : {1.0f, -1.0f}) {
                            push(g.lines, Eigen::Vector3f(o + h0 * ax + sign * r0 * s), Eigen::Vector3f::Zero());
                            push(g.lines, Eigen::Vector3f(o + h1 * ax + sign * r1 * s), Eigen::Vector3f::Zero());
                        }
                    }
                }
                break;
            }
            case hopper::Wall::Kind::rect: {
                const auto& r = w.rect;
                const Eigen::Vector3f c = to_f(r.centre), u = to_f(r.u) * float(r.half_u), v = to_f(r.v) * float(r.half_v);
                const Eigen::Vector3f nn = to_f(r.u.cross(r.v)).normalized();
                const Eigen::Vector3f p[4] = {c - u - v, c + u - v, c + u + v, c - u + v};
                for (int k : {0, 1, 2, 0, 2, 3}) push(g.triangles, p[k], nn);
                for (int k = 0; k < 4; ++k) {
                    push(g.lines, p[k], Eigen::Vector3f::Zero());
                    push(g.lines, p[(k + 1) % 4], Eigen::Vector3f::Zero());
                }
                break;
            }
            case hopper::Wall::Kind::mesh: {
                if (!w.mesh) break;
                const auto& vs = w.mesh->vertices();
                for (const auto& t : w.mesh->triangles()) {
                    const Eigen::Vector3f a = to_f(vs[t[0]]), b = to_f(vs[t[1]]), c = to_f(vs[t[2]]);
                    Eigen::Vector3f nn = (b - a).cross(c - a);
                    if (nn.norm() > 0) nn.normalize();
                    push(g.triangles, a, nn); push(g.triangles, b, nn); push(g.triangles, c, nn);
                }
                break;
            }
        }
    }
    return g;
}

bool cut_plane_for(const Camera& camera, const Eigen::Vector3f& point, Plane4& plane, Eigen::Vector3f& section_dir) {
    Eigen::Vector3f f = camera.forward();
    f.z() = 0;
    if (f.norm() < 1e-3f) {
        section_dir.setZero();
        return false;
    }
    f.normalize();
    plane = {f.x(), f.y(), f.z(), -f.dot(point)};
    section_dir = Eigen::Vector3f(0, 0, 1).cross(f).normalized();
    return true;
}

struct SceneRenderer::Impl {
    ShaderProgram sphere{"sphere"};
    std::unique_ptr<ShaderProgram> sphere_fast;  ///< FAST_DEPTH variant, compiled when first used
    ShaderProgram wall{"wall"};
    GLuint sphere_vao = 0, corner_vbo = 0, instance_vbo = 0;
    GLuint wall_vao = 0, wall_vbo = 0, line_vao = 0, line_vbo = 0;
    std::size_t n_spheres = 0, n_wall_verts = 0, n_line_verts = 0;

    Impl() {
        const float corners[8] = {-1, -1, 1, -1, -1, 1, 1, 1};
        gl::GenVertexArrays(1, &sphere_vao);
        gl::BindVertexArray(sphere_vao);
        gl::GenBuffers(1, &corner_vbo);
        gl::BindBuffer(GL_ARRAY_BUFFER, corner_vbo);
        gl::BufferData(GL_ARRAY_BUFFER, sizeof corners, corners, GL_STATIC_DRAW);
        gl::EnableVertexAttribArray(0);
        gl::VertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 2 * sizeof(float), nullptr);
        gl::GenBuffers(1, &instance_vbo);
        gl::BindBuffer(GL_ARRAY_BUFFER, instance_vbo);
        gl::EnableVertexAttribArray(1);
        gl::VertexAttribPointer(1, 4, GL_FLOAT, GL_FALSE, sizeof(SphereInstance), nullptr);
        gl::VertexAttribDivisor(1, 1);
        gl::EnableVertexAttribArray(2);
        gl::VertexAttribPointer(2, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(SphereInstance),
                                reinterpret_cast<const void*>(offsetof(SphereInstance, rgba)));
        gl::VertexAttribDivisor(2, 1);
        for (auto [vao, vbo] : {std::pair<GLuint*, GLuint*>{&wall_vao, &wall_vbo}, {&line_vao, &line_vbo}}) {
            gl::GenVertexArrays(1, vao);
            gl::BindVertexArray(*vao);
            gl::GenBuffers(1, vbo);
            gl::BindBuffer(GL_ARRAY_BUFFER, *vbo);
            gl::EnableVertexAttribArray(0);
            gl::VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
            gl::EnableVertexAttribArray(1);
            gl::VertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<const void*>(3 * sizeof(float)));
        }
        gl::BindVertexArray(0);
    }
    ~Impl() {
        const GLuint vaos[3] = {sphere_vao, wall_vao, line_vao};
        const GLuint vbos[4] = {corner_vbo, instance_vbo, wall_vbo, line_vbo};
        gl::DeleteVertexArrays(3, vaos);
        gl::DeleteBuffers(4, vbos);
    }
};

SceneRenderer::SceneRenderer() : impl_(std::make_unique<Impl>()) {}
SceneRenderer::~SceneRenderer() = default;

void SceneRenderer::set_spheres(const std::vector<SphereInstance>& spheres) {
    gl::BindBuffer(GL_ARRAY_BUFFER, impl_->instance_vbo);
    const auto bytes = GLsizeiptr(spheres.size() * sizeof(SphereInstance));
    gl::BufferData(GL_ARRAY_BUFFER, bytes, spheres.empty() ? nullptr : spheres.data(), GL_STREAM_DRAW);
    impl_->n_spheres = spheres.size();
}

void SceneRenderer::set_walls(const WallGeometry& g) {
    gl::BindBuffer(GL_ARRAY_BUFFER, impl_->wall_vbo);
    gl::BufferData(GL_ARRAY_BUFFER, GLsizeiptr(g.triangles.size() * sizeof(float)), g.triangles.empty() ? nullptr : g.triangles.data(),
                   GL_STATIC_DRAW);
    impl_->n_wall_verts = g.triangles.size() / 6;
    gl::BindBuffer(GL_ARRAY_BUFFER, impl_->line_vbo);
    gl::BufferData(GL_ARRAY_BUFFER, GLsizeiptr(g.lines.size() * sizeof(float)), g.lines.empty() ? nullptr : g.lines.data(),
                   GL_STATIC_DRAW);
    impl_->n_line_verts = g.lines.size() / 6;
}

void SceneRenderer::draw(const Camera& camera, int width, int height, const DrawOptions& o) {
    const float aspect = height > 0 ? float(width) / float(height) : 1.0f;
    const Eigen::Matrix4f view = camera.view_matrix(), proj = camera.projection_matrix(aspect);
    const auto L = lighting.light_unit();
    gl::Viewport(o.viewport_x, o.viewport_y, width, height);
    const bool part = o.viewport_x != 0 || o.viewport_y != 0;
    if (part) {
        gl::Enable(GL_SCISSOR_TEST);  // the clear stays inside the area
        gl::Scissor(o.viewport_x, o.viewport_y, width, height);
    } else {
        gl::Disable(GL_SCISSOR_TEST);
    }
    gl::Disable(GL_CULL_FACE);
    gl::Enable(GL_DEPTH_TEST);
    gl::DepthFunc(GL_LESS);
    gl::DepthMask(GL_TRUE);
    if (o.clear) {
        gl::ClearColor(o.background[0], o.background[1], o.background[2], 1.0f);
        gl::ClearDepth(1.0);
        gl::Clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    }
    gl::Disable(GL_SCISSOR_TEST);
    gl::Disable(GL_BLEND);

    if (!o.exact_depth && !impl_->sphere_fast) impl_->sphere_fast = std::make_unique<ShaderProgram>("sphere", "#define FAST_DEPTH\n");
    const ShaderProgram& sp = o.exact_depth ? impl_->sphere : *impl_->sphere_fast;
    sp.use();
    gl::UniformMatrix4fv(sp.uniform("u_view"), 1, GL_FALSE, view.data());
    gl::UniformMatrix4fv(sp.uniform("u_proj"), 1, GL_FALSE, proj.data());
    gl::Uniform1i(sp.uniform("u_ortho"), camera.orthographic ? 1 : 0);
    gl::Uniform1i(sp.uniform("u_cut"), o.cut ? 1 : 0);
    gl::Uniform4f(sp.uniform("u_cut_plane"), o.cut_plane[0], o.cut_plane[1], o.cut_plane[2], o.cut_plane[3]);
    gl::Uniform3f(sp.uniform("u_light"), L[0], L[1], L[2]);
    gl::Uniform1f(sp.uniform("u_ambient"), lighting.ambient);
    gl::Uniform1f(sp.uniform("u_diffuse"), lighting.diffuse);
    gl::Uniform1f(sp.uniform("u_specular"), lighting.specular);
    gl::Uniform1f(sp.uniform("u_shininess"), lighting.shininess);
    gl::Uniform1i(sp.uniform("u_aa"), o.alpha_to_coverage ? 1 : 0);
    const float pixel = camera.orthographic ? 2 * camera.ortho_half_height / float(std::max(height, 1))
                                            : 2 * std::tan(0.5f * camera.fov_y) / float(std::max(height, 1));
    // The pixel of room round the silhouette is for the smoothed edge only: without it the quad
    // holds the silhouette exactly (no pixel centre inside it is left out), which spares the
    // small far spheres, a few pixels across, most of their discarded fragments (a sphere 3 px
    // in radius: 36 px^2 of quad instead of 64; the software renderer of the GUI shades them all).
    gl::Uniform1f(sp.uniform("u_pixel"), o.alpha_to_coverage ? pixel : 0.0f);
    if (impl_->n_spheres > 0) {
        if (o.alpha_to_coverage) gl::Enable(GL_SAMPLE_ALPHA_TO_COVERAGE);
        gl::BindVertexArray(impl_->sphere_vao);
        gl::DrawArraysInstanced(GL_TRIANGLE_STRIP, 0, 4, GLsizei(impl_->n_spheres));
        gl::Disable(GL_SAMPLE_ALPHA_TO_COVERAGE);
    }

    // Walls: translucent, after the opaque particles, depth-tested but not written.
    auto& wp = impl_->wall;
    wp.use();
    gl::UniformMatrix4fv(wp.uniform("u_view"), 1, GL_FALSE, view.data());
    gl::UniformMatrix4fv(wp.uniform("u_proj"), 1, GL_FALSE, proj.data());
    gl::Uniform1i(wp.uniform("u_cut"), o.cut ? 1 : 0);
    gl::Uniform4f(wp.uniform("u_cut_plane"), o.cut_plane[0], o.cut_plane[1], o.cut_plane[2], o.cut_plane[3]);
    gl::Uniform3f(wp.uniform("u_light"), L[0], L[1], L[2]);
    gl::Enable(GL_BLEND);
    gl::BlendEquation(GL_FUNC_ADD);
    gl::BlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    gl::DepthMask(GL_FALSE);
    if (impl_->n_wall_verts > 0) {
        gl::Uniform1i(wp.uniform("u_lit"), 1);
        gl::Uniform4f(wp.uniform("u_colour"), o.wall_colour[0], o.wall_colour[1], o.wall_colour[2], o.wall_colour[3]);
        gl::BindVertexArray(impl_->wall_vao);
        gl::DrawArrays(GL_TRIANGLES, 0, GLsizei(impl_->n_wall_verts));
    }
    if (impl_->n_line_verts > 0) {
        gl::DepthFunc(GL_LEQUAL);
        gl::Uniform1i(wp.uniform("u_lit"), 0);
        gl::Uniform4f(wp.uniform("u_colour"), o.line_colour[0], o.line_colour[1], o.line_colour[2], o.line_colour[3]);
        gl::BindVertexArray(impl_->line_vao);
        gl::DrawArrays(GL_LINES, 0, GLsizei(impl_->n_line_verts));
        gl::DepthFunc(GL_LESS);
    }
    gl::DepthMask(GL_TRUE);
    gl::Disable(GL_BLEND);
    gl::BindVertexArray(0);
    gl::UseProgram(0);
}

}  // namespace hopperapp
