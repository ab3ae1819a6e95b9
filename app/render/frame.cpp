#include "render/frame.h"

#include "render/gl.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace hopperapp {

std::string view_caption(View view, bool cut) {
    switch (view) {
        case View::side: return cut ? "side view, section through the axis" : "side view";
        case View::top: return cut ? "top view, cut away" : "top view";
        case View::iso: return cut ? "iso view, front half cut away" : "iso view";
    }
    return "";
}

FrameRenderer::FrameRenderer(GlContext& context, FrameSettings settings) : context_(context), settings_(settings) {
    if (!gl::loaded()) throw std::runtime_error("render: the GL entry points are not loaded");
    scene_ = std::make_unique<SceneRenderer>();
    if (settings_.overlay) overlay_ = std::make_unique<Overlay>(context_.size().height);
    settings_.samples = std::clamp(settings_.samples, 1, 16);
}

FrameRenderer::~FrameRenderer() {
    if (fbo_) gl::DeleteFramebuffers(1, &fbo_);
    if (colour_rb_) gl::DeleteRenderbuffers(1, &colour_rb_);
    if (depth_rb_) gl::DeleteRenderbuffers(1, &depth_rb_);
}

Box FrameRenderer::frame_box(const Snapshot& snap) {
    Box parts;
    for (std::size_t i = 0; i < snap.size(); ++i) {
        const auto& c = snap.centre[i];
        const float r = snap.radius[i];
        parts.add(Eigen::Vector3f(c[0] - r, c[1] - r, c[2] - r));
        parts.add(Eigen::Vector3f(c[0] + r, c[1] + r, c[2] + r));
    }
    // Wall points, sampled: rims of axisymmetric walls, rectangle corners, mesh boxes.
    std::vector<Eigen::Vector3f> wall_pts;
    for (const auto& w : snap.walls) {
        if (!w.enabled && !w.is_gate) continue;
        switch (w.kind) {
            case hopper::Wall::Kind::axi: {
                const auto& a = w.axi;
                const Eigen::Vector3f o = a.origin.cast<float>(), ax = a.axis.cast<float>().normalized();
                const Eigen::Vector3f e1 = a.axis.unitOrthogonal().cast<float>().normalized(), e2 = ax.cross(e1);
                for (const auto& [rho, h] : {std::pair<double, double>{a.rho0, a.h0}, {a.rho1, a.h1}})
                    for (int k = 0; k < 16; ++k) {
                        const float phi = 6.2831853f * float(k) / 16.0f;
                        wall_pts.push_back(o + float(h) * ax + float(rho) * (std::cos(phi) * e1 + std::sin(phi) * e2));
                    }
                break;
            }
            case hopper::Wall::Kind::rect: {
                const auto& r = w.rect;
                for (int k = 0; k < 4; ++k)
                    wall_pts.push_back((r.centre + ((k & 1) ? 1 : -1) * r.half_u * r.u + ((k & 2) ? 1 : -1) * r.half_v * r.v).cast<float>());
                break;
            }
            case hopper::Wall::Kind::mesh:
                if (w.mesh) {
                    wall_pts.push_back(w.mesh->lo().cast<float>());
                    wall_pts.push_back(w.mesh->hi().cast<float>());
                }
                break;
            case hopper::Wall::Kind::plane: break;
        }
    }
    Box walls;
    for (const auto& p : wall_pts) walls.add(p);
    Box box;
    if (parts.empty) {
        box = walls;
    } else {
        box = parts;
        if (!walls.empty) {
            // The walls' horizontal extent and their lowest point; their top only up to the
            // particles' top (a hopper's cylinder reaches far above the bed).
            const float top = std::max(parts.hi.z(), walls.lo.z());
            for (const auto& p : wall_pts) box.add(Eigen::Vector3f(p.x(), p.y(), std::min(p.z(), top)));
        }
    }
    if (box.empty) box.add(Eigen::Vector3f::Zero());
    if (snap.remove_below > 0) box.add(Eigen::Vector3f(box.centre().x(), box.centre().y(), box.lo.z() - float(snap.remove_below) * 0.5f));
    const float size = std::max((box.hi - box.lo).maxCoeff(), 1e-3f);
    for (int k = 0; k < 3; ++k)
        if (box.hi[k] - box.lo[k] < 1e-3f * size) {
            box.lo[k] -= 0.05f * size;
            box.hi[k] += 0.05f * size;
        }
    return box;
}

void FrameRenderer::ensure_target(int width, int height) {
    if (settings_.samples <= 1) return;
    if (fbo_ && fbo_w_ == width && fbo_h_ == height && fbo_samples_ == settings_.samples) return;
    if (!fbo_) {
        gl::GenFramebuffers(1, &fbo_);
        gl::GenRenderbuffers(1, &colour_rb_);
        gl::GenRenderbuffers(1, &depth_rb_);
    }
    GLint max_samples = 4;
    gl::GetIntegerv(GL_MAX_SAMPLES, &max_samples);
    fbo_samples_ = std::min(settings_.samples, int(max_samples));
    gl::BindRenderbuffer(GL_RENDERBUFFER, colour_rb_);
    gl::RenderbufferStorageMultisample(GL_RENDERBUFFER, fbo_samples_, GL_RGBA8, width, height);
    gl::BindRenderbuffer(GL_RENDERBUFFER, depth_rb_);
    gl::RenderbufferStorageMultisample(GL_RENDERBUFFER, fbo_samples_, GL_DEPTH_COMPONENT24, width, height);
    gl::BindRenderbuffer(GL_RENDERBUFFER, 0);
    gl::BindFramebuffer(GL_FRAMEBUFFER, fbo_);
    gl::FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour_rb_);
    gl::FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_rb_);
    const GLenum status = gl::CheckFramebufferStatus(GL_FRAMEBUFFER);
    gl::BindFramebuffer(GL_FRAMEBUFFER, 0);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
        settings_.samples = 1;  // fall back to no multisampling
        return;
    }
    fbo_w_ = width;
    fbo_h_ = height;
}

void FrameRenderer::render(const Snapshot& snap) {
    const auto sz = context_.size();
    const bool part = vp_.w > 0 && vp_.h > 0;
    const int W = part ? vp_.w : sz.width, H = part ? vp_.h : sz.height;
    const float aspect = float(W) / float(std::max(H, 1));
    if (!camera_ || !std::isfinite(wall_top_)) {
        const Box box = frame_box(snap);
        wall_top_ = box.hi.z() + 0.03f * (box.hi.z() - box.lo.z());
        if (!camera_) {
            const float x0 = overlay_ ? overlay_->info_panel_fraction(W) : 0.0f;
            const float x1 = overlay_ ? overlay_->bar_panel_fraction(W) : 1.0f;
            camera_ = Camera::named(settings_.view, box, aspect, x0, x1);
        }
    }
    const Camera& cam = *camera_;

    // Cut-away plane through the hopper axis (the first axisymmetric wall's), else the target.
    Eigen::Vector3f axis_point = cam.target;
    for (const auto& w : snap.walls)
        if (w.kind == hopper::Wall::Kind::axi) {
            axis_point = w.axi.origin.cast<float>();
            break;
        }
    DrawOptions opt;
    Eigen::Vector3f section = Eigen::Vector3f::Zero();
    const bool want_cut = settings_.cut == CutMode::on || (settings_.cut == CutMode::automatic && settings_.view != View::top);
    cut_active_ = want_cut && cut_plane_for(cam, axis_point, opt.cut_plane, section);
    opt.cut = cut_active_;
    if (!cut_active_) section.setZero();

    // Colours; the particles the cut hides are left out here already (the shader would drop
    // them too, after their vertices had been processed).
    range_ = colour_range(snap.value, snap.field, settings_.range);
    const Colormap map = field_colormap(snap.field);
    const double span = range_.hi - range_.lo;
    const float inv_span = span > 0 ? float(1.0 / span) : 0.0f, lo = float(range_.lo);
    const auto& cp = opt.cut_plane;
    instances_.resize(snap.size());
    std::size_t n = 0;
    for (std::size_t i = 0; i < snap.size(); ++i) {
        const auto& c = snap.centre[i];
        if (cut_active_ && cp[0] * c[0] + cp[1] * c[1] + cp[2] * c[2] + cp[3] < 0) continue;
        const float t = span > 0 ? (snap.value[i] - lo) * inv_span : 0.5f;
        const auto rgb = colormap8(map, t);
        instances_[n++] = {c[0], c[1], c[2], snap.radius[i], {rgb[0], rgb[1], rgb[2], 255}};
    }
    instances_.resize(n);
    opt.exact_depth = settings_.exact_depth;
    if (!settings_.exact_depth) {
        // Front to back, so that the depth test rejects what is hidden before it is shaded.
        // Depth of each sphere's nearest point along the view, computed once, then sorted.
        const Eigen::Vector3f eye = cam.eye(), fwd = cam.forward();
        order_.resize(instances_.size());
        for (std::size_t k = 0; k < instances_.size(); ++k) {
            const SphereInstance& a = instances_[k];
            order_[k] = {fwd.dot(Eigen::Vector3f(a.x, a.y, a.z) - eye) - a.r, std::uint32_t(k)};
        }
        std::sort(order_.begin(), order_.end());
        sorted_.resize(instances_.size());
        for (std::size_t k = 0; k < order_.size(); ++k) sorted_[k] = instances_[order_[k].second];
        instances_.swap(sorted_);
    }
    scene_->set_spheres(instances_);

    std::string sig;
    for (const auto& w : snap.walls) sig += w.name + (w.enabled ? "+" : "-");
    char buf[96];
    std::snprintf(buf, sizeof buf, "|%.4f,%.4f,%.4f", double(section.x()), double(section.y()), double(section.z()));
    sig += buf;
    if (sig != wall_signature_) {
        scene_->set_walls(build_wall_geometry(snap.walls, section, 96, wall_top_));
        wall_signature_ = sig;
    }

    ensure_target(W, H);
    const bool msaa = settings_.samples > 1 && fbo_;
    gl::BindFramebuffer(GL_FRAMEBUFFER, msaa ? fbo_ : 0);
    opt.alpha_to_coverage = msaa;
    if (part && !msaa) {
        opt.viewport_x = vp_.x;
        opt.viewport_y = vp_.y;
    }
    scene_->draw(cam, W, H, opt);
    if (overlay_) {
        overlay_->set_caption(view_caption(settings_.view, cut_active_));
        overlay_->draw(snap, range_, W, H);
    }
    if (msaa) {
        gl::BindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
        gl::BindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
        const int x0 = part ? vp_.x : 0, y0 = part ? vp_.y : 0;
        gl::BlitFramebuffer(0, 0, W, H, x0, y0, x0 + W, y0 + H, GL_COLOR_BUFFER_BIT, GL_NEAREST);
        gl::BindFramebuffer(GL_FRAMEBUFFER, 0);
    }
}

}  // namespace hopperapp
