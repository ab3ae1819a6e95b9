// The render layer, off-screen with OSMesa, checked on pixels: a sphere impostor covers its
// analytic disc and is lit as the shader's formula says; the nearer of two spheres shows, also
// where they intersect (per-fragment depth); the cut-away plane hides what lies in front of
// it; the colour bar's ends are the colormap's ends; walls are revolved onto the wall surfaces;
// and `hopperdem render` writes the frames, the movie and a still.
#include "render/camera.h"
#include "render/colormap.h"
#include "render/frame.h"
#include "render/glfw_context.h"
#include "render/image_io.h"
#include "render/osmesa_context.h"
#include "render/renderer.h"
#include "render/snapshot.h"

#include "hopper/hopper.h"
#include "hopper/scene.h"

#include "subprocess.h"

#include "hopper/archive.h"
#include "hopper/io/frame.h"
#include "hopper/io/h5.h"

#include <gtest/gtest.h>

#include <csignal>
#include <thread>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <variant>

namespace fs = std::filesystem;
using namespace hopperapp;

namespace {

constexpr int kW = 256, kH = 256;
const std::array<float, 3> kBackground{0.1f, 0.1f, 0.1f};

/// An orthographic camera looking along +y (screen x = world x, screen y = world z), the
/// visible height 2 m: a pixel is 2/256 m.
Camera ortho_camera() {
    Camera cam;
    cam.orthographic = true;
    cam.ortho_half_height = 1.0f;
    cam.target = {0, 0, 0};
    cam.distance = 5;
    cam.azimuth = 0;
    cam.elevation = 0;
    cam.near_plane = 1;
    cam.far_plane = 10;
    return cam;
}

/// Pixel (column, row from the top) of a world point under ortho_camera().
std::pair<int, int> pixel_of(float x, float z) {
    const float px = (x / 1.0f * 0.5f + 0.5f) * float(kW);
    const float py = (0.5f - z / 1.0f * 0.5f) * float(kH);
    return {int(std::floor(px)), int(std::floor(py))};
}

struct Rgb {
    int r, g, b;
};

Rgb at(const std::vector<std::uint8_t>& img, int x, int y) {
    const std::size_t i = (std::size_t(y) * kW + std::size_t(x)) * 3;
    return {img[i], img[i + 1], img[i + 2]};
}

int bg8(int k) { return int(std::lround(kBackground[std::size_t(k)] * 255)); }

bool is_background(const Rgb& c) {
    return std::abs(c.r - bg8(0)) <= 2 && std::abs(c.g - bg8(1)) <= 2 && std::abs(c.b - bg8(2)) <= 2;
}

SphereInstance sphere(float x, float y, float z, float r, std::uint8_t cr, std::uint8_t cg, std::uint8_t cb) {
    return {x, y, z, r, {cr, cg, cb, 255}};
}

class RenderTest : public ::testing::Test {
protected:
    void SetUp() override {
        ctx_ = OsMesaContext::create_current(kW, kH);
        scene_ = std::make_unique<SceneRenderer>();
    }
    std::vector<std::uint8_t> draw(const std::vector<SphereInstance>& spheres, const DrawOptions& opt_in = {}) {
        DrawOptions opt = opt_in;
        opt.background = kBackground;
        scene_->set_spheres(spheres);
        scene_->set_walls({});
        scene_->draw(ortho_camera(), kW, kH, opt);
        std::vector<std::uint8_t> img;
        EXPECT_TRUE(ctx_->read_rgb(img));
        return img;
    }
    std::unique_ptr<OsMesaContext> ctx_;
    std::unique_ptr<SceneRenderer> scene_;
};

}  // namespace

TEST_F(RenderTest, OneSphereCoversItsDiscAndIsLit) {
    // A sphere of radius 0.3 m = 38.4 px: the analytic disc is pi 38.4^2 = 4632 px.
    const float r = 0.3f, cx = 0.2f, cz = -0.1f;
    const auto img = draw({sphere(cx, 0.0f, cz, r, 200, 80, 40)});
    std::size_t covered = 0;
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) covered += is_background(at(img, x, y)) ? 0 : 1;
    const double r_px = r * kH / 2.0, area = 3.14159265358979 * r_px * r_px;
    // Pixel-centre sampling of a disc: the error is a fraction of the perimeter's pixels.
    EXPECT_NEAR(double(covered) / area, 1.0, 0.01) << covered << " px covered, disc area " << area;
    // Nothing outside the disc (+1 px).
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
            const double dx = (x + 0.5) - (cx * 0.5 + 0.5) * kW, dy = (y + 0.5) - (0.5 - cz * 0.5) * kH;
            if (std::hypot(dx, dy) > r_px + 1.0) {
                ASSERT_TRUE(is_background(at(img, x, y))) << x << "," << y;
            }
        }
    // The centre pixel: normal and view direction both towards the eye.
    const auto [px, py] = pixel_of(cx, cz);
    const Rgb c = at(img, px, py);
    const auto lit = scene_->lighting.lit_colour({200 / 255.0f, 80 / 255.0f, 40 / 255.0f}, {0, 0, 1}, {0, 0, 1});
    const int er = int(std::lround(std::clamp(lit[0], 0.0f, 1.0f) * 255));
    const int eg = int(std::lround(std::clamp(lit[1], 0.0f, 1.0f) * 255));
    const int eb = int(std::lround(std::clamp(lit[2], 0.0f, 1.0f) * 255));
    EXPECT_NEAR(c.r, er, 4);
    EXPECT_NEAR(c.g, eg, 4);
    EXPECT_NEAR(c.b, eb, 4);
    // Lit from the upper left: the upper-left limb is brighter than the lower-right one.
    const auto [ul_x, ul_y] = pixel_of(cx - 0.6f * r, cz + 0.6f * r);
    const auto [lr_x, lr_y] = pixel_of(cx + 0.6f * r, cz - 0.6f * r);
    EXPECT_GT(at(img, ul_x, ul_y).r, at(img, lr_x, lr_y).r + 40);
}

// Without a smoothed edge the quad holds the silhouette exactly (no pixel of room, fewer
// fragments for the small spheres): small spheres (1.2 to 4 px in radius, at sub-pixel
// offsets) cover every pixel whose centre lies inside their disc and none outside, pixel for
// pixel. 0.02 px either side of the edge is left out (float rounding of the projection).
TEST_F(RenderTest, SmallSpheresCoverExactlyTheirDiscWithoutTheSmoothedEdge) {
    const float px_m = 2.0f / kH;  // metres per pixel
    std::vector<SphereInstance> spheres;
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> off(0.0f, 1.0f), rad(1.2f, 4.0f);
    for (int gy = 0; gy < 15; ++gy)
        for (int gx = 0; gx < 15; ++gx) {
            const float x = (-kW / 2 + 8 + 16 * gx + off(rng)) * px_m, z = (kH / 2 - 8 - 16 * gy - off(rng)) * px_m;
            spheres.push_back(sphere(x, 0.0f, z, rad(rng) * px_m, 220, 220, 220));
        }
    const auto img = draw(spheres);
    std::size_t inside = 0, checked = 0;
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
            double best = 1e9, r_best = 0;
            for (const auto& s : spheres) {
                const double dx = (x + 0.5) - (s.x / px_m + kW / 2.0), dy = (y + 0.5) - (kH / 2.0 - s.z / px_m);
                const double d = std::hypot(dx, dy) - s.r / px_m;
                if (d < best) best = d, r_best = s.r / px_m;
            }
            if (std::abs(best) < 0.02) continue;
            ++checked;
            const bool covered = !is_background(at(img, x, y));
            inside += best < 0;
            ASSERT_EQ(covered, best < 0) << "pixel " << x << "," << y << ": " << best << " px from the edge of a sphere of " << r_best
                                         << " px";
        }
    std::printf("[measured] %zu pixels inside %zu small spheres, %zu checked\n", inside, spheres.size(), checked);
}

TEST_F(RenderTest, NearerSphereShowsWhateverTheDrawOrder) {
    const auto red = sphere(0.0f, -0.3f, 0.0f, 0.3f, 255, 0, 0);   // nearer (the eye is on -y)
    const auto green = sphere(0.0f, 0.3f, 0.0f, 0.3f, 0, 255, 0);
    for (const auto& order : {std::vector{red, green}, std::vector{green, red}}) {
        const auto img = draw(order);
        const auto [px, py] = pixel_of(0, 0);
        const Rgb c = at(img, px, py);
        EXPECT_GT(c.r, 100);
        EXPECT_LT(c.g, 30);
    }
    // Two spheres that intersect at the same distance: each shows on its own side of the
    // intersection, which only a per-fragment depth (gl_FragDepth) gets right.
    const auto a = sphere(-0.1f, 0.0f, 0.0f, 0.3f, 255, 0, 0), b = sphere(0.1f, 0.0f, 0.0f, 0.3f, 0, 0, 255);
    for (const auto& order : {std::vector{a, b}, std::vector{b, a}}) {
        const auto img = draw(order);
        const auto [lx, ly] = pixel_of(-0.05f, 0.0f);
        const auto [rx, ry] = pixel_of(0.05f, 0.0f);
        EXPECT_GT(at(img, lx, ly).r, 100);
        EXPECT_LT(at(img, lx, ly).b, 30);
        EXPECT_GT(at(img, rx, ry).b, 100);
        EXPECT_LT(at(img, rx, ry).r, 30);
    }
}

TEST_F(RenderTest, CutAwayPlaneHidesWhatIsInFront) {
    // Plane y = 0 facing away from the eye: the sphere at y < 0 is hidden, the one behind stays.
    const auto front = sphere(-0.4f, -0.2f, 0.0f, 0.2f, 255, 255, 0);
    const auto back = sphere(0.4f, 0.2f, 0.0f, 0.2f, 0, 255, 255);
    const auto [fx, fy] = pixel_of(-0.4f, 0.0f);
    const auto [bx, by] = pixel_of(0.4f, 0.0f);
    DrawOptions opt;
    const auto shown = draw({front, back}, opt);
    EXPECT_FALSE(is_background(at(shown, fx, fy)));
    EXPECT_FALSE(is_background(at(shown, bx, by)));
    opt.cut = true;
    opt.cut_plane = {0, 1, 0, 0};
    const auto cut = draw({front, back}, opt);
    EXPECT_TRUE(is_background(at(cut, fx, fy)));
    EXPECT_FALSE(is_background(at(cut, bx, by)));
    // The plane a side-view camera gets hides y < 0 through the axis.
    Camera side = ortho_camera();
    Plane4 plane{};
    Eigen::Vector3f section;
    ASSERT_TRUE(cut_plane_for(side, {0, 0, 0}, plane, section));
    EXPECT_NEAR(plane[1], 1.0f, 1e-6f);
    EXPECT_NEAR(plane[3], 0.0f, 1e-6f);
    Camera top = side;
    top.elevation = 1.5707964f;
    EXPECT_FALSE(cut_plane_for(top, {0, 0, 0}, plane, section));
}

TEST(Render, ColourBarEndsShowTheColormapEnds) {
    const int W = 640, H = 360;
    auto ctx = OsMesaContext::create_current(W, H);
    for (const auto field : {ColourField::diameter, ColourField::radial_velocity}) {
        FrameSettings settings;
        settings.samples = 1;
        FrameRenderer frame(*ctx, settings);
        Snapshot snap;
        snap.scene = "bar";
        snap.field = field;
        for (int i = 0; i < 50; ++i) {
            snap.centre.push_back({0.01f * float(i % 10), 0.0f, 0.01f * float(i / 10)});
            snap.radius.push_back(0.004f);
            snap.value.push_back(float(i) - 20.0f);
        }
        frame.render(snap);
        std::vector<std::uint8_t> img;
        ASSERT_TRUE(ctx->read_rgb(img));
        const PixelRect bar = frame.overlay()->colour_bar();
        ASSERT_GT(bar.y1 - bar.y0, 50.0f);
        const int x = int(0.5f * (bar.x0 + bar.x1));
        const Colormap map = field_colormap(field);
        // The first and the last pixel row inside the bar: the colormap within half a pixel of
        // its ends (t > 0.99 and t < 0.01), and those colours, each channel within 3 of 255.
        for (const int y : {int(std::ceil(bar.y0)), int(std::floor(bar.y1)) - 1}) {
            const float t = 1.0f - (float(y) + 0.5f - bar.y0) / (bar.y1 - bar.y0);
            EXPECT_TRUE(t > 0.99f || t < 0.01f) << t;
            const std::size_t i = (std::size_t(y) * W + std::size_t(x)) * 3;
            const auto want = colormap8(map, t);
            const auto end = colormap8(map, t > 0.5f ? 1.0f : 0.0f);
            for (int k = 0; k < 3; ++k) {
                EXPECT_NEAR(int(img[i + std::size_t(k)]), int(want[std::size_t(k)]), 3) << "t " << t << " channel " << k;
                EXPECT_NEAR(int(img[i + std::size_t(k)]), int(end[std::size_t(k)]), 8) << "t " << t << " channel " << k;
            }
        }
        // Signed fields get a range symmetric about 0.
        if (field == ColourField::radial_velocity) {
            EXPECT_DOUBLE_EQ(frame.last_range().lo, -frame.last_range().hi);
        }
    }
}

TEST(Render, ColourRangesAndFields) {
    std::vector<float> v;
    for (int i = 0; i <= 1000; ++i) v.push_back(float(i));
    v.push_back(1e9f);  // one outlier does not stretch the robust range
    RangeSpec spec;
    auto r = colour_range(v, ColourField::speed, spec);
    EXPECT_NEAR(r.lo, 10, 1.5);
    EXPECT_NEAR(r.hi, 990, 1.5);
    EXPECT_TRUE(r.automatic);
    spec.fixed = true;
    spec.lo = 0.5;
    spec.hi = 2;
    r = colour_range(v, ColourField::speed, spec);
    EXPECT_EQ(r.lo, 0.5);
    EXPECT_EQ(r.hi, 2);
    EXPECT_FALSE(r.automatic);
    r = colour_range({-3.0f, 1.0f, 0.5f}, ColourField::vertical_velocity, {});
    EXPECT_DOUBLE_EQ(r.lo, -r.hi);
    EXPECT_GT(r.hi, 0);
    r = colour_range({2.0f, 2.0f}, ColourField::diameter, {});  // a constant field still has a range
    EXPECT_LT(r.lo, 2.0);
    EXPECT_GT(r.hi, 2.0);
    // Radial velocity is the horizontal component away from the axis.
    EXPECT_NEAR(field_value(ColourField::radial_velocity, {0.1, 0, 0.3}, {2, 5, -1}, {0, 0, 0}, 0.002, 0), 2.0f, 1e-6f);
    EXPECT_NEAR(field_value(ColourField::radial_velocity, {0, -0.1, 0.3}, {2, 5, -1}, {0, 0, 0}, 0.002, 0), -5.0f, 1e-6f);
    EXPECT_NEAR(field_value(ColourField::diameter, {0, 0, 0}, {0, 0, 0}, {0, 0, 0}, 0.002, 0), 4.0f, 1e-6f);  // mm
    EXPECT_EQ(parse_field("speed"), ColourField::speed);
    EXPECT_EQ(parse_field("vertical_velocity"), ColourField::vertical_velocity);
    EXPECT_FALSE(parse_field("temperature"));
    // The colormaps' ends.
    EXPECT_EQ(colormap8(Colormap::viridis, 0)[0], 68);
    EXPECT_EQ(colormap8(Colormap::viridis, 1)[1], 231);
    const auto mid = colormap8(Colormap::coolwarm, 0.5f);
    EXPECT_NEAR(mid[0], mid[2], 1);  // neutral grey in the middle
}

TEST(Render, HopperWallsAreRevolvedOntoTheirSurfaces) {
    hopper::HopperSpec spec;
    const auto walls = hopper::hopper_walls(spec, 0.3);
    const auto g = build_wall_geometry(walls, {1, 0, 0}, 48);
    ASSERT_EQ(g.triangles.size() % 6, 0u);
    EXPECT_EQ(g.triangles.size() / 6, 3u * 48u * 6u);  // cone, cylinder, gate: 48 sectors, 2 triangles each
    EXPECT_GT(g.lines.size(), 0u);
    for (std::size_t k = 0; k < g.triangles.size(); k += 6) {
        const hopper::Vec3 p(g.triangles[k], g.triangles[k + 1], g.triangles[k + 2]);
        double best = 1e9;
        for (const auto& w : walls) best = std::min(best, std::sqrt(w.closest(p).dist2));
        ASSERT_LT(best, 1e-6) << p.transpose();
    }
    // An opened gate is not drawn.
    auto open = walls;
    open[2].enabled = false;
    EXPECT_EQ(build_wall_geometry(open, {0, 0, 0}, 48).triangles.size() / 6, 2u * 48u * 6u);
}

TEST(Render, NamedViewsFrameTheBox) {
    Box box;
    box.add({-0.12f, -0.12f, -0.05f});
    box.add({0.12f, 0.12f, 0.3f});
    for (const View v : {View::side, View::top, View::iso}) {
        const Camera cam = Camera::named(v, box, 16.0f / 9.0f);
        const Eigen::Matrix4f m = cam.projection_matrix(16.0f / 9.0f) * cam.view_matrix();
        float max_ndc = 0;
        for (int i = 0; i < 8; ++i) {
            const Eigen::Vector4f p((i & 1) ? 0.12f : -0.12f, (i & 2) ? 0.12f : -0.12f, (i & 4) ? 0.3f : -0.05f, 1);
            const Eigen::Vector4f c = m * p;
            max_ndc = std::max({max_ndc, std::abs(c.x() / c.w()), std::abs(c.y() / c.w())});
            EXPECT_GT(c.w(), 0);
        }
        EXPECT_LE(max_ndc, 1.0f) << view_name(v);   // everything in view
        EXPECT_GT(max_ndc, 0.85f) << view_name(v);  // and filling it
    }
    // Orbit, pan and zoom.
    Camera cam = Camera::named(View::side, box, 1.0f);
    const float d = cam.distance;
    cam.zoom(0.5f);
    EXPECT_NEAR(cam.distance, 0.5f * d, 1e-6f);
    const Eigen::Vector3f t = cam.target;
    cam.pan(0.1f, 0.0f);
    EXPECT_GT(cam.target.x(), t.x());
    cam.orbit(0.0f, 10.0f);
    EXPECT_NEAR(cam.elevation, 1.5707964f, 1e-5f);
    EXPECT_NEAR(cam.up().norm(), 1.0f, 1e-5f);
}

namespace {

int run(const std::string& args, std::string* output = nullptr) { return hoptest::run_hopperdem(args, output); }
using hoptest::capture;

}  // namespace

TEST(Render, HeadlessFramesMovieAndStill) {
    const auto out = fs::temp_directory_path() / "hopperdem_render_frames";
    fs::remove_all(out);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    const std::string movie = (out / "ci.mp4").string();
    std::string msg;
    // 0.1 s of the fill, a frame every 0.02 s: t = 0, 0.02, ..., 0.1, six frames.
    ASSERT_EQ(run("render " + scene + " --out " + out.string() + " --every 0.02 --set simulation.end_time=0.1 --size 320x240 --fps 10 --movie " +
                      movie + " --colour diameter --threads 1",
                  &msg),
              0)
        << msg;
    int n_png = 0;
    for (const auto& e : fs::directory_iterator(out))
        if (e.path().extension() == ".png") {
            ++n_png;
            int w = 0, h = 0;
            ASSERT_TRUE(png_size(e.path().string(), w, h)) << e.path();
            EXPECT_EQ(w, 320);
            EXPECT_EQ(h, 240);
        }
    EXPECT_EQ(n_png, 6) << msg;
    EXPECT_TRUE(fs::exists(out / "frame_00000.png"));
    EXPECT_TRUE(fs::exists(out / "frame_00005.png"));
    const std::string frames = capture("ffprobe -v error -select_streams v:0 -count_frames -show_entries stream=nb_read_frames,width,height -of csv=p=0 " + movie);
    EXPECT_EQ(frames, "320,240,6\n") << frames;
    // The last frame shows particles (viridis colours, not only background and grey).
    int w = 0, h = 0;
    std::vector<std::uint8_t> img;
    ASSERT_TRUE(read_png((out / "frame_00005.png").string(), w, h, img));
    std::size_t coloured = 0;
    for (std::size_t i = 0; i + 2 < img.size(); i += 3) {
        const int r = img[i], g = img[i + 1], b = img[i + 2];
        if (std::max({r, g, b}) - std::min({r, g, b}) > 40) ++coloured;
    }
    EXPECT_GT(coloured, std::size_t(w * h / 50)) << coloured;

    // A still at t = 0.03 s.
    const auto still = out / "still.png";
    ASSERT_EQ(run("render " + scene + " --at 0.03 --out " + still.string() + " --size 200x150 --view iso --threads 1 --quiet", &msg), 0) << msg;
    ASSERT_TRUE(png_size(still.string(), w, h));
    EXPECT_EQ(w, 200);
    EXPECT_EQ(h, 150);
}

// From part way through a run (docs/rendering.md): the settled bed a run wrote, drawn as a
// still a little later and as frames after it; a still before the checkpoint's time is refused.
TEST(Render, FromACheckpointPartWay) {
    const auto out = fs::temp_directory_path() / "hopperdem_render_from";
    fs::remove_all(out);
    fs::create_directories(out);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    const std::string sets = " --set fill.bed_height=0 --set fill.count=300 --threads 1";
    std::string msg;
    ASSERT_EQ(run("run " + scene + sets + " --quiet --out " + (out / "run").string() + " --save-bed " + (out / "bed.h5").string() +
                      " --set discharge.max_time=0.01 --set output.snapshots=false",
                  &msg),
              0)
        << msg;
    hopper::Archive ar;
    std::string err;
    ASSERT_TRUE(hopper::io::read_checkpoint(out / "bed.h5", ar, err)) << err;
    double t0 = 0;
    ASSERT_TRUE(ar.get_scalar("sim/time", t0));
    char at[32];
    std::snprintf(at, sizeof at, "%.6f", t0 + 0.01);
    ASSERT_EQ(run("render " + scene + sets + " --from " + (out / "bed.h5").string() + " --at " + at + " --out " +
                      (out / "still.png").string() + " --size 200x150 --quiet",
                  &msg),
              0)
        << msg;
    int w = 0, h = 0;
    ASSERT_TRUE(png_size((out / "still.png").string(), w, h));
    EXPECT_EQ(w, 200);
    // Frames every 0.01 s for 0.03 s after the bed: the first due after its time, three of them.
    ASSERT_EQ(run("render " + scene + sets + " --from " + (out / "bed.h5").string() + " --every 0.01 --duration 0.03 --out " +
                      (out / "frames").string() + " --size 200x150 --quiet",
                  &msg),
              0)
        << msg;
    int n = 0;
    for (const auto& e : fs::directory_iterator(out / "frames")) n += e.path().extension() == ".png";
    EXPECT_GE(n, 3);
    EXPECT_LE(n, 4);
    EXPECT_EQ(run("render " + scene + sets + " --from " + (out / "bed.h5").string() + " --at 0.001 --out " + (out / "early.png").string(), &msg), 2);
    EXPECT_NE(msg.find("the checkpoint is at t ="), std::string::npos) << msg;
    EXPECT_FALSE(fs::exists(out / "early.png"));
}

// A movie of a long run from its run file, without simulating (docs/rendering.md): a still
// replayed from a snapshot of the discharge is pixel for pixel the still the live render draws
// at that time (the same float32 centres and radii, the gate open, the discharge series and the
// rate fitted so far in the overlay; coloured by diameter, which both paths compute exactly
// alike: no tolerance); --start/--duration pick the snapshots; bad input exits 2.
TEST(Render, ReplayOfARunFileDrawsWhatTheLiveRunDrew) {
    const auto out = fs::temp_directory_path() / "hopperdem_render_replay";
    fs::remove_all(out);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    const std::string sets = " --set discharge.max_time=0.5 --set output.vtk=false --set output.analyze=false";
    std::string msg;
    ASSERT_EQ(run("run " + scene + sets + " --threads 1 --quiet --out " + (out / "run").string(), &msg), 0) << msg;
    hopper::io::RunReader rd;
    std::string err;
    ASSERT_TRUE(rd.open(out / "run" / "run.h5", err)) << err;
    const hopper::io::SnapshotInfo* mid = nullptr;  // a snapshot with the outlet open and particles out
    for (const auto& s : rd.snapshots())
        if (s.phase == "discharging" && s.discharged_mass > 0 && !mid) mid = &s;
    ASSERT_NE(mid, nullptr);
    char at[32];
    std::snprintf(at, sizeof at, "%.9g", mid->time);
    const std::string still_opts = std::string(" --at ") + at + " --size 320x240 --colour diameter --quiet";
    ASSERT_EQ(run("render --replay " + (out / "run").string() + still_opts + " --out " + (out / "replay.png").string(), &msg), 0) << msg;
    ASSERT_EQ(run("render " + scene + sets + " --threads 1" + still_opts + " --out " + (out / "live.png").string(), &msg), 0) << msg;
    int w1 = 0, h1 = 0, w2 = 0, h2 = 0;
    std::vector<std::uint8_t> a, b;
    ASSERT_TRUE(read_png((out / "replay.png").string(), w1, h1, a));
    ASSERT_TRUE(read_png((out / "live.png").string(), w2, h2, b));
    ASSERT_EQ(w1, w2);
    ASSERT_EQ(h1, h2);
    std::size_t differ = 0;
    for (std::size_t i = 0; i < a.size(); ++i) differ += a[i] != b[i];
    EXPECT_EQ(differ, 0u) << "of " << a.size() << " channel values";

    // Frames from --start for --duration: the snapshots in that window, one frame each.
    const double t0 = rd.snapshots().front().time, every = rd.snapshots()[1].time - t0;
    char window[96];
    std::snprintf(window, sizeof window, " --start %.9g --duration %.9g", t0 + every, 2.5 * every);
    ASSERT_EQ(run("render --replay " + (out / "run" / "run.h5").string() + window + " --size 160x120 --quiet --out " +
                      (out / "frames").string(),
                  &msg),
              0)
        << msg;
    int n = 0;
    for (const auto& e : fs::directory_iterator(out / "frames")) n += e.path().extension() == ".png";
    EXPECT_EQ(n, 3);

    // Refused before anything is written: a scene beside --replay, --set, a time outside the run,
    // a file that is no run file.
    EXPECT_EQ(run("render " + scene + " --replay " + (out / "run").string() + " --out " + (out / "bad").string(), &msg), 2);
    EXPECT_NE(msg.find("leave out the scene"), std::string::npos) << msg;
    EXPECT_EQ(run("render --replay " + (out / "run").string() + " --set psd.sigma_over_mu=0.5 --out " + (out / "bad").string(), &msg), 2);
    EXPECT_NE(msg.find("not with --replay"), std::string::npos) << msg;
    EXPECT_EQ(run("render --replay " + (out / "run").string() + " --at 1000 --out " + (out / "bad.png").string(), &msg), 2);
    EXPECT_NE(msg.find("Fix: a time in that range"), std::string::npos) << msg;
    EXPECT_EQ(run("render --replay " + scene + " --out " + (out / "bad").string(), &msg), 2);
    EXPECT_NE(msg.find("output.snapshots = true"), std::string::npos) << msg;
    EXPECT_EQ(run("render --start 1 --out " + (out / "bad").string() + " " + scene, &msg), 2);
    EXPECT_NE(msg.find("only with --replay"), std::string::npos) << msg;
    EXPECT_EQ(run("render --out " + (out / "bad").string(), &msg), 2);
    EXPECT_NE(msg.find("a scene file is required"), std::string::npos) << msg;
    EXPECT_FALSE(fs::exists(out / "bad"));
    EXPECT_FALSE(fs::exists(out / "bad.png"));
}

// A run still going holds HDF5's lock on its run file: the replay reads it without the lock,
// as of the run's last flush (after each snapshot), with the snapshots' own discharged mass
// for the plot where the run has not yet written its /discharge table.
TEST(Render, ReplayOfARunFileStillBeingWritten) {
    const auto out = fs::temp_directory_path() / "hopperdem_render_replay_live";
    fs::remove_all(out);
    fs::create_directories(out);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    auto loaded = hopper::load_scene(scene, {});
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(loaded));
    auto made = hopper::make_run(std::get<hopper::Scene>(loaded), 1);
    ASSERT_TRUE(std::holds_alternative<hopper::RunSetup>(made));
    hopper::Run& sim_run = *std::get<hopper::RunSetup>(made).run;
    for (int s = 0; s < 200; ++s) ASSERT_EQ(sim_run.advance(), hopper::StepStatus::ok);
    hopper::io::SnapshotFrame fr;
    hopper::io::take_frame(sim_run.sim(), sim_run.hopper(), fr);
    hopper::io::RunMeta meta;
    meta.scene_name = "ci-small";
    std::ifstream in(scene);
    std::stringstream text;
    text << in.rdbuf();
    meta.scene_text = text.str();
    hopper::io::RunFile rf;
    std::string err, msg;
    ASSERT_TRUE(rf.create(out / "run.h5", meta, err)) << err;
    ASSERT_TRUE(rf.write_snapshot(fr, err)) << err;
    char at[32];
    std::snprintf(at, sizeof at, "%.9g", sim_run.sim().time());
    ASSERT_EQ(run(std::string("render --replay ") + out.string() + " --at " + at + " --size 160x120 --quiet --out " +
                      (out / "live.png").string(),
                  &msg),
              0)
        << msg;
    int w = 0, h = 0;
    ASSERT_TRUE(png_size((out / "live.png").string(), w, h));
    EXPECT_EQ(w, 160);
    // The lock is what was in the way: forced on, the same replay is refused.
    EXPECT_EQ(hoptest::run_hopperdem(std::string("render --replay ") + out.string() + " --at " + at + " --size 160x120 --quiet --out " +
                                         (out / "locked.png").string(),
                                     &msg, "HDF5_USE_FILE_LOCKING=TRUE"),
              2)
        << msg;
    rf.close();
}

TEST(Render, BadInputExitsTwoWithOneLine) {
    const auto out = fs::temp_directory_path() / "hopperdem_render_bad";
    fs::remove_all(out);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    std::string msg;
    EXPECT_EQ(run("render " + scene + " --out " + out.string() + " --colour temperature", &msg), 2);
    EXPECT_NE(msg.find("--colour temperature"), std::string::npos) << msg;
    EXPECT_NE(msg.find("radial-velocity"), std::string::npos) << msg;
    EXPECT_EQ(run("render " + scene + " --out " + out.string() + " --view front", &msg), 2);
    EXPECT_NE(msg.find("side, top, iso"), std::string::npos) << msg;
    EXPECT_EQ(run("render " + scene + " --out " + out.string() + " --size 641x360 --movie " + (out / "m.mp4").string(), &msg), 2);
    EXPECT_NE(msg.find("even"), std::string::npos) << msg;
    EXPECT_EQ(run("render " + scene + " --out " + out.string() + " --range 3,1", &msg), 2);
    EXPECT_NE(msg.find("lo < hi"), std::string::npos) << msg;
    EXPECT_EQ(run("render " + scene + " --out " + out.string() + " --set hopper.outlet_diameter=-1", &msg), 2);
    EXPECT_FALSE(fs::exists(out));
}

// Frame rate of the OSMesa renderer at 1280x720 on synthetic beds (no simulation): N spheres
// of a 5 mm mean placed at random in the seed's hopper (cylinder 0.24 m), side section view,
// overlay on. Not run by default (--gtest_also_run_disabled_tests); the figures are in
// docs/render-performance.md.
TEST(RenderPerf, DISABLED_SyntheticBeds1280x720) {
    const int W = 1280, H = 720;
    auto ctx = OsMesaContext::create_current(W, H);
    std::vector<std::size_t> counts{20000, 181483};
    if (const char* env = std::getenv("HOPPER_RENDER_PERF_N")) counts = {std::size_t(std::atol(env))};
    for (const std::size_t n : counts) {
        hopper::HopperSpec spec;
        Snapshot snap;
        snap.scene = "synthetic";
        snap.hopper = true;
        snap.phase = "discharging";
        snap.field = ColourField::diameter;
        std::mt19937_64 rng(7);
        std::lognormal_distribution<float> dist(std::log(0.005f) - 0.5f * 0.086f, 0.294f);  // mean 5 mm, sigma/mu 0.3
        std::uniform_real_distribution<float> u(0, 1);
        const float R = 0.12f, hc = float(spec.cone_height());
        double vol = 0;
        std::vector<float> d(n);
        for (auto& x : d) {
            x = std::clamp(dist(rng), 0.002f, 0.02f);
            vol += 3.14159265 / 6 * double(x) * x * x;
        }
        const double height = hc + (vol / 0.6 - 3.14159265 / 3 * hc * (R * R + R * 0.03 + 0.03 * 0.03)) / (3.14159265 * R * R);
        for (std::size_t i = 0; i < n; ++i) {
            const float z = u(rng) * float(height);
            const float rmax = (z < hc ? 0.03f + (R - 0.03f) * z / hc : R) - 0.5f * d[i];
            const float rr = std::max(0.0f, rmax) * std::sqrt(u(rng)), ph = 6.2831853f * u(rng);
            snap.centre.push_back({rr * std::cos(ph), rr * std::sin(ph), z});
            snap.radius.push_back(0.5f * d[i]);
            snap.value.push_back(d[i] * 1e3f);
        }
        snap.walls = hopper::hopper_walls(spec, height * 1.1);
        for (int k = 0; k < 200; ++k) {
            snap.series_t.push_back(0.01f * float(k));
            snap.series_mass.push_back(0.02f * float(k));
        }
        for (const int samples : {4, 1}) {
            FrameSettings settings;
            settings.samples = samples;
            FrameRenderer frame(*ctx, settings);
            std::vector<std::uint8_t> img;
            for (int k = 0; k < 2; ++k) {  // warm up (shader compilation)
                frame.render(snap);
                ctx->read_rgb(img);
            }
            const int frames = n > 100000 ? 5 : 10;
            double t_submit = 0, t_total = 0;
            for (int k = 0; k < frames; ++k) {
                const auto t0 = std::chrono::steady_clock::now();
                frame.render(snap);  // colours, upload, draw calls (GL work queued)
                const auto t1 = std::chrono::steady_clock::now();
                ctx->read_rgb(img);  // glFinish: the rasterisation completes, then the copy out
                const auto t2 = std::chrono::steady_clock::now();
                t_submit += std::chrono::duration<double>(t1 - t0).count();
                t_total += std::chrono::duration<double>(t2 - t0).count();
            }
            const double s = t_total / frames;
            std::printf("RenderPerf: %zu particles (bed %.3f m), %dx%d, samples %d: %.1f ms per frame (%.1f ms until the draw calls "
                        "return), %.2f fps\n",
                        n, height, W, H, samples, 1e3 * s, 1e3 * t_submit / frames, 1 / s);
            if (samples == 4) {
                std::string err;
                write_png((fs::temp_directory_path() / ("hopperdem_perf_" + std::to_string(n) + ".png")).string(), W, H, img, err);
            }
        }
    }
}

// The lab scene's own particles and walls (assets/scenes/lab.toml: 20,056 particles of its PSD,
// placed by HopperRun in the loose fill region, before any step) at 1280x720, side view.
TEST(RenderPerf, DISABLED_LabScene1280x720) {
    auto loaded = hopper::load_scene(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/lab.toml");
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(loaded));
    const auto& scene = std::get<hopper::Scene>(loaded);
    hopper::Model model;
    hopper::Particles particles;
    ASSERT_FALSE(hopper::build_model(scene, model, particles));
    model.threads = 1;
    hopper::HopperRun run(model, scene.hopper, scene.psd, scene.fill, scene.discharge, std::uint64_t(scene.seed));
    const int W = 1280, H = 720;
    auto ctx = OsMesaContext::create_current(W, H);
    {
        const ColourField field = ColourField::diameter;
        Snapshot snap;
        take_snapshot(run.sim(), &run, field, scene.name, snap);
        snap.remove_below = scene.discharge.remove_below;
        for (const int samples : {4, 1}) {
            FrameSettings settings;
            settings.samples = samples;
            FrameRenderer frame(*ctx, settings);
            std::vector<std::uint8_t> img;
            for (int k = 0; k < 2; ++k) {
                frame.render(snap);
                ctx->read_rgb(img);
            }
            const int frames = 10;
            const auto t0 = std::chrono::steady_clock::now();
            for (int k = 0; k < frames; ++k) {
                frame.render(snap);
                ctx->read_rgb(img);
            }
            const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / frames;
            std::printf("RenderPerf: lab scene, %zu particles, %s, %dx%d, samples %d: %.1f ms per frame, %.2f fps\n", snap.size(),
                        field_info(field).name, W, H, samples, 1e3 * sec, 1 / sec);
        }
    }
}

// The same render layer in a GLFW window (the GUI's context): the sphere covers its analytic
// disc there too. Needs a display: without DISPLAY the test starts its own Xvfb.
TEST(RenderGlfw, WindowContextDrawsTheSameSphere) {
    hoptest::Xvfb display(97, "320x240x24");
    if (!display.available()) GTEST_SKIP() << "no DISPLAY and no Xvfb";
    {
        auto ctx = hopperapp::GlfwContext::create_current(kW, kH, "hopperdem test", false);
        ASSERT_EQ(ctx->size().width, kW);
        SceneRenderer scene;
        const float r = 0.3f, cx = 0.2f, cz = -0.1f;
        scene.set_spheres({sphere(cx, 0.0f, cz, r, 200, 80, 40)});
        scene.set_walls({});
        DrawOptions opt;
        opt.background = kBackground;
        scene.draw(ortho_camera(), kW, kH, opt);
        std::vector<std::uint8_t> img;
        ASSERT_TRUE(ctx->read_rgb(img));
        std::size_t covered = 0;
        for (int y = 0; y < kH; ++y)
            for (int x = 0; x < kW; ++x) covered += is_background(at(img, x, y)) ? 0 : 1;
        const double r_px = r * kH / 2.0, area = 3.14159265358979 * r_px * r_px;
        EXPECT_NEAR(double(covered) / area, 1.0, 0.01) << covered << " px covered, disc area " << area;
        const auto [px, py] = pixel_of(cx, cz);
        EXPECT_FALSE(is_background(at(img, px, py)));
    }
}
