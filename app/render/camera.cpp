#include "render/camera.h"

#include <algorithm>
#include <cmath>

namespace hopperapp {

namespace {
constexpr float kPiF = 3.14159265358979f;
}

void Box::add(const Eigen::Vector3f& p) {
    if (empty) {
        lo = hi = p;
        empty = false;
    } else {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
}

std::optional<View> parse_view(const std::string& name) {
    if (name == "side") return View::side;
    if (name == "top") return View::top;
    if (name == "iso") return View::iso;
    return std::nullopt;
}

const char* view_name(View v) {
    switch (v) {
        case View::side: return "side";
        case View::top: return "top";
        case View::iso: return "iso";
    }
    return "?";
}

std::string view_names() { return "side, top, iso"; }

Eigen::Vector3f Camera::forward() const {
    const float ce = std::cos(elevation), se = std::sin(elevation);
    return {-ce * std::sin(azimuth), ce * std::cos(azimuth), -se};
}

Eigen::Vector3f Camera::right() const { return {std::cos(azimuth), std::sin(azimuth), 0}; }

Eigen::Vector3f Camera::up() const { return right().cross(forward()); }

Eigen::Vector3f Camera::eye() const { return target - distance * forward(); }

Eigen::Matrix4f Camera::view_matrix() const {
    const Eigen::Vector3f f = forward(), r = right(), u = up(), e = eye();
    Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
    m.block<1, 3>(0, 0) = r.transpose();
    m.block<1, 3>(1, 0) = u.transpose();
    m.block<1, 3>(2, 0) = -f.transpose();
    m(0, 3) = -r.dot(e);
    m(1, 3) = -u.dot(e);
    m(2, 3) = f.dot(e);
    return m;
}

Eigen::Matrix4f Camera::projection_matrix(float aspect) const {
    Eigen::Matrix4f p = Eigen::Matrix4f::Zero();
    const float n = near_plane, f = far_plane;
    if (orthographic) {
        const float h = ortho_half_height, w = h * aspect;
        p(0, 0) = 1 / w;
        p(1, 1) = 1 / h;
        p(2, 2) = -2 / (f - n);
        p(2, 3) = -(f + n) / (f - n);
        p(3, 3) = 1;
    } else {
        const float t = 1 / std::tan(0.5f * fov_y);
        p(0, 0) = t / aspect;
        p(1, 1) = t;
        p(2, 2) = -(f + n) / (f - n);
        p(2, 3) = -2 * f * n / (f - n);
        p(3, 2) = -1;
    }
    // Screen offset: x_ndc += ox, y_ndc += oy (clip space: add o * w).
    Eigen::Matrix4f shift = Eigen::Matrix4f::Identity();
    shift(0, 3) = screen_offset.x();
    shift(1, 3) = screen_offset.y();
    return shift * p;
}

void Camera::orbit(float d_azimuth, float d_elevation) {
    azimuth = std::remainder(azimuth + d_azimuth, 2 * kPiF);
    elevation = std::clamp(elevation + d_elevation, -0.5f * kPiF, 0.5f * kPiF);
}

void Camera::pan(float dx, float dy) {
    const float visible = orthographic ? 2 * ortho_half_height : 2 * distance * std::tan(0.5f * fov_y);
    target += visible * (dx * right() + dy * up());
}

void Camera::zoom(float factor) {
    if (!(factor > 0)) return;
    distance *= factor;
    ortho_half_height *= factor;
    update_depth_range();
}

void Camera::update_depth_range() {
    const float r = std::max(scene_radius, 1e-6f);
    if (orthographic) {
        near_plane = std::max(1e-4f, distance - 2 * r);
        far_plane = distance + 2 * r;
    } else {
        near_plane = std::max(distance * 0.01f, distance - 2 * r);
        far_plane = distance + 2 * r;
    }
}

void Camera::fit(const std::vector<Eigen::Vector3f>& points, float aspect, float margin, float x0, float x1) {
    if (points.empty()) return;
    const float frac = std::clamp(x1 - x0, 0.1f, 1.0f);
    const float aspect_eff = aspect * frac;
    Eigen::Vector3f c = Eigen::Vector3f::Zero();
    for (const auto& p : points) c += p;
    c /= float(points.size());
    target = c;
    const Eigen::Vector3f r = right(), u = up(), f = forward();
    float radius = 0;
    for (const auto& p : points) radius = std::max(radius, (p - c).norm());
    if (orthographic) {
        float h = 1e-6f;
        for (const auto& p : points) {
            const Eigen::Vector3f d = p - c;
            h = std::max({h, std::abs(d.dot(u)), std::abs(d.dot(r)) / aspect_eff});
        }
        ortho_half_height = h * margin;
        distance = 2 * radius + 1e-3f;
    } else {
        const float ty = std::tan(0.5f * fov_y), tx = ty * aspect_eff;
        float dist = 1e-6f;
        for (const auto& p : points) {
            const Eigen::Vector3f d = p - c;
            const float toward = -d.dot(f);  // towards the eye
            dist = std::max({dist, toward + margin * std::abs(d.dot(u)) / ty, toward + margin * std::abs(d.dot(r)) / tx});
        }
        distance = dist;
    }
    screen_offset = {(x0 + x1) - 1.0f, 0.0f};
    scene_radius = std::max(radius, 1e-6f) * 1.5f;
    update_depth_range();
}

Camera Camera::named(View v, const Box& box, float aspect, float x0, float x1) {
    Camera cam;
    switch (v) {
        case View::side:
            cam.azimuth = 0;
            cam.elevation = 0;
            break;
        case View::top:
            cam.azimuth = 0;
            cam.elevation = 0.5f * kPiF;
            break;
        case View::iso:
            cam.azimuth = -0.25f * kPiF;
            cam.elevation = 0.5236f;  // 30 deg
            break;
    }
    std::vector<Eigen::Vector3f> corners;
    if (box.empty) {
        corners.push_back(Eigen::Vector3f::Zero());
    } else {
        for (int i = 0; i < 8; ++i)
            corners.emplace_back(i & 1 ? box.hi.x() : box.lo.x(), i & 2 ? box.hi.y() : box.lo.y(),
                                 i & 4 ? box.hi.z() : box.lo.z());
    }
    cam.fit(corners, aspect, 1.08f, x0, x1);
    return cam;
}

}  // namespace hopperapp
