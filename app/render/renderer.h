// The 3D part of a frame: particles as instanced ray-cast sphere impostors (shaders/sphere.*)
// and the walls as light translucent surfaces with outlines (shaders/wall.*), with an optional
// cut-away plane. Needs a current OpenGL 3.3 core context with the entry points loaded.
#pragma once

#include "render/camera.h"

#include "hopper/walls.h"

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace hopperapp {

/// One particle as the GPU sees it (20 bytes): centre and radius (m), sRGB colour.
struct SphereInstance {
    float x, y, z, r;
    std::uint8_t rgba[4];
};
static_assert(sizeof(SphereInstance) == 20);

/// The sphere lighting (view space), shared by the shader and by lit_colour().
struct Lighting {
    std::array<float, 3> light{-0.35f, 0.55f, 0.758f};  ///< towards the light; normalised on use
    float ambient = 0.32f;
    float diffuse = 0.68f;
    float specular = 0.28f;
    float shininess = 48.0f;
    /// The colour the shader gives a surface point of normal n (view space, unit) seen along
    /// view direction v (unit, from the point towards the eye), components in [0, 1] before
    /// 8-bit rounding and clamping.
    std::array<float, 3> lit_colour(const std::array<float, 3>& rgb, const std::array<float, 3>& n,
                                    const std::array<float, 3>& v) const;
    std::array<float, 3> light_unit() const;
};

/// Triangles and lines of the walls, interleaved position (3) and normal (3) floats.
struct WallGeometry {
    std::vector<float> triangles;
    std::vector<float> lines;
};

/// Revolves Wall::Kind::axi segments (cone, cylinder, disc, annulus, gate) into a mesh of
/// `segments` sectors, with outline circles at every rim; rectangles and meshes as they are;
/// infinite planes and disabled walls (an opened gate) are left out. With a section direction
/// (a unit vector across the cut plane, horizontal), the meridian lines where the cut plane
/// meets each axisymmetric wall are added too. Axisymmetric walls about +z are cut off above
/// z_max (a hopper's cylinder reaches far above the bed), with a rim line there.
WallGeometry build_wall_geometry(const std::vector<hopper::Wall>& walls, const Eigen::Vector3f& section_dir,
                                 int segments = 96, float z_max = std::numeric_limits<float>::infinity());

/// A cut-away plane (n, d): particles and walls with n.x + d < 0 are hidden.
using Plane4 = std::array<float, 4>;

struct DrawOptions {
    std::array<float, 3> background{0.118f, 0.129f, 0.165f};
    bool cut = false;
    Plane4 cut_plane{0, 1, 0, 0};
    std::array<float, 4> wall_colour{0.80f, 0.84f, 0.90f, 0.16f};
    std::array<float, 4> line_colour{0.88f, 0.91f, 0.96f, 0.75f};
    bool clear = true;
    /// Write each fragment's true sphere depth (exact intersections). Off: the quad's depth,
    /// so that hidden fragments are rejected before shading (draw front to back).
    bool exact_depth = true;
    /// Lower-left corner of the drawing area in the target (pixels); the area is width x height.
    int viewport_x = 0, viewport_y = 0;
    /// The target is multisampled: smooth sphere edges through alpha-to-coverage.
    bool alpha_to_coverage = false;
};

class SceneRenderer {
public:
    /// Compiles the shaders (throws std::runtime_error with the reason).
    SceneRenderer();
    ~SceneRenderer();
    SceneRenderer(const SceneRenderer&) = delete;
    SceneRenderer& operator=(const SceneRenderer&) = delete;

    void set_spheres(const std::vector<SphereInstance>& spheres);
    void set_walls(const WallGeometry& geometry);
    /// Clears (optionally) and draws spheres, then walls, into the bound framebuffer.
    void draw(const Camera& camera, int width, int height, const DrawOptions& options);

    Lighting lighting;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// The cut plane for a camera: through `point`, facing away from the eye horizontally, so that
/// what lies between the eye and the plane is hidden. Disabled (returns false) when the camera
/// looks straight down or up.
bool cut_plane_for(const Camera& camera, const Eigen::Vector3f& point, Plane4& plane, Eigen::Vector3f& section_dir);

}  // namespace hopperapp
