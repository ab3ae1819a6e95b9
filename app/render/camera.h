// The camera: an orbit around a target point (azimuth about the world z axis, elevation above
// the horizontal, distance), with pan and zoom, a perspective or orthographic projection, and
// the named views of the command line. The world is z-up (the hopper axis). Plain math, no GL.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <optional>
#include <string>
#include <vector>

namespace hopperapp {

/// An axis-aligned box (unit: m).
struct Box {
    Eigen::Vector3f lo{0, 0, 0}, hi{0, 0, 0};
    bool empty = true;
    void add(const Eigen::Vector3f& p);
    Eigen::Vector3f centre() const { return 0.5f * (lo + hi); }
    float radius() const { return 0.5f * (hi - lo).norm(); }
};

enum class View { side, top, iso };

/// "side", "top", "iso" -> View; nullopt otherwise.
std::optional<View> parse_view(const std::string& name);
const char* view_name(View v);
/// Allowed names, for messages: "side, top, iso".
std::string view_names();

class Camera {
public:
    Eigen::Vector3f target{0, 0, 0};  ///< orbit centre (unit: m)
    float distance = 1;               ///< eye to target (unit: m)
    float azimuth = 0;                ///< about +z (unit: rad); 0: the eye on -y, looking along +y
    float elevation = 0;              ///< above the horizontal (unit: rad), within [-pi/2, pi/2]
    float fov_y = 0.5236f;            ///< vertical field of view of the perspective projection (unit: rad)
    bool orthographic = false;
    float ortho_half_height = 1;      ///< half the visible height of the orthographic projection (unit: m)
    float near_plane = 0.01f, far_plane = 100;  ///< (unit: m)
    /// Shift of the image in normalised device coordinates (x right, y up), after projection:
    /// moves the framed scene off centre to leave room for the overlay.
    Eigen::Vector2f screen_offset{0, 0};

    Eigen::Vector3f eye() const;
    Eigen::Vector3f forward() const;  ///< unit, eye towards target
    Eigen::Vector3f right() const;    ///< unit, screen x
    Eigen::Vector3f up() const;       ///< unit, screen y
    Eigen::Matrix4f view_matrix() const;
    Eigen::Matrix4f projection_matrix(float aspect) const;

    /// Rotates about the target (unit: rad); the elevation is clamped to [-pi/2, pi/2].
    void orbit(float d_azimuth, float d_elevation);
    /// Moves the target in the screen plane by fractions of the visible height.
    void pan(float dx, float dy);
    /// Multiplies the distance (and the orthographic height) by `factor` (< 1 zooms in).
    void zoom(float factor);

    /// Places the camera for the current orientation so that every point fits into the part
    /// [x0, x1] (fractions of the image width) of an image of this aspect, with a margin factor.
    void fit(const std::vector<Eigen::Vector3f>& points, float aspect, float margin = 1.08f, float x0 = 0,
             float x1 = 1);
    /// Radius about the target that the near and far planes enclose (unit: m); fit() sets it.
    float scene_radius = 1;
    /// Near and far planes from the distance and scene_radius (fit, zoom and pan call it).
    void update_depth_range();

    /// A named view of a box: orientation of the view, then fit() to the box's corners.
    static Camera named(View v, const Box& box, float aspect, float x0 = 0, float x1 = 1);
};

}  // namespace hopperapp
