// Tests of the camera renderer and the dataset generator against analytic answers and against
// the LiDAR simulator's ground truth (the same Embree world).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <tuple>
#include <utility>

#include <unistd.h>

#include <zlib.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/projection.hpp"
#include "calibench/core/simd.hpp"
#include "calibench/raycast/world.hpp"
#include "calibench/render/deflate.hpp"
#include "calibench/render/exr.hpp"
#include "calibench/render/generate.hpp"
#include "calibench/render/png.hpp"
#include "calibench/render/renderer.hpp"
#include "calibench/scenes/primitives.hpp"
#include "calibench/scenes/scene_file.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::render;

namespace {

fs::path temp_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() /
                     ("calibench_test_render_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  return p;
}

/// Camera looking along world +x (camera z), image right = world -y, image down = world -z.
SE3 camera_looking_along_x(const Vec3& position) {
  SE3 T = SE3::Identity();
  T.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  T.translation() = position;
  return T;
}

/// A scene with one wall facing -x at x = distance, material `material_name`.
scenes::Scene wall_scene(double distance, const std::string& material_name,
                         std::uint32_t instance = 7) {
  scenes::Scene scene;
  scenes::Material m;
  m.name = material_name;
  m.albedo = {0.8f, 0.8f, 0.8f};
  scene.materials.push_back(m);
  scenes::Mesh plane = scenes::make_plane(200.0f, 200.0f);  // z = 0, facing +z
  SE3 T = SE3::Identity();
  // +z -> -x: rotate about y by -90 degrees, then move to x = distance.
  T.linear() = Eigen::AngleAxisd(-M_PI / 2, Vec3::UnitY()).toRotationMatrix();
  T.translation() = Vec3(distance, 0, 0);
  plane.transform(T);
  scene.objects.push_back({"wall", plane, 0, scenes::SemanticClass::kBuilding, instance});
  return scene;
}

/// Settings that make pixel values proportional to albedo (no lighting or camera effects).
RenderSettings flat_settings(int supersampling) {
  RenderSettings s;
  s.supersampling = supersampling;
  s.shading = false;
  s.shadows = false;
  s.haze = false;
  s.sensor_noise = false;
  s.vignetting = false;
  s.filmic = false;
  s.gamma = 1.0;
  s.exposure_ev = 0.0;
  return s;
}

/// Bilinear interpolation of inverse depth around (u, v), valid only where the 3x3 block
/// around the nearest pixel is planar (inverse depth affine in the pixel coordinates, as it is
/// exactly on a plane) and has no empty pixel. Returns 0 on a depth edge.
double planar_depth_at(const cv::Mat& depth, double u, double v) {
  const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
  if (x0 < 1 || y0 < 1 || x0 + 2 >= depth.cols || y0 + 2 >= depth.rows) return 0;
  double id[4][4];
  for (int dy = -1; dy <= 2; ++dy)
    for (int dx = -1; dx <= 2; ++dx) {
      const float d = depth.at<float>(y0 + dy, x0 + dx);
      if (!(d > 0)) return 0;
      id[dy + 1][dx + 1] = 1.0 / d;
    }
  // Second differences vanish on a plane (relative tolerance).
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      const double scale = 1e-3 * id[r][c];
      if (c >= 1 && c <= 2 && std::abs(id[r][c - 1] + id[r][c + 1] - 2 * id[r][c]) > scale)
        return 0;
      if (r >= 1 && r <= 2 && std::abs(id[r - 1][c] + id[r + 1][c] - 2 * id[r][c]) > scale)
        return 0;
    }
  const double ax = u - x0, ay = v - y0;
  const double top = id[1][1] * (1 - ax) + id[1][2] * ax;
  const double bottom = id[2][1] * (1 - ax) + id[2][2] * ax;
  return 1.0 / (top * (1 - ay) + bottom * ay);
}

std::string file_bytes(const fs::path& p) {
  return read_file(p);
}

/// One fixture sequence generated once and shared by the tests that only read it.
struct Shared {
  GenerateSettings settings;
  GenerateResult result;
  fs::path dir;
};

GenerateSettings fixture_settings(const fs::path& dir) {
  GenerateSettings s = generate_preset("fixture");
  s.out_dir = dir;
  s.frames = 2;
  s.seed = 42;
  return s;
}

const Shared& shared() {
  static const Shared* instance = [] {
    auto* sh = new Shared;
    sh->dir = temp_dir("shared");
    sh->settings = fixture_settings(sh->dir);
    sh->result = generate_sequence(sh->settings);
    std::atexit([] { fs::remove_all(temp_dir("shared")); });
    return sh;
  }();
  return *instance;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Analytic images

TEST(RenderAnalytic, PlaneAtKnownDistanceGivesConstantDepth) {
  const double d = 7.5;
  const scenes::Scene scene = wall_scene(d, "plain");
  const raycast::World world(scene);
  const Renderer renderer(world, flat_settings(1));
  // "half" is KITTI's P2 scaled: it has a baseline offset, which the depth must include.
  for (const std::string preset : {"fixture", "half"}) {
    const CameraModel cam = camera_preset(preset);
    const RenderOutput out = renderer.render(cam, camera_looking_along_x(Vec3::Zero()), 1, 1);
    ASSERT_EQ(out.depth.cols, cam.width);
    ASSERT_EQ(out.depth.rows, cam.height);
    const double expected = d + cam.offset.z();  // z in the image camera's own frame
    double max_err = 0;
    for (int y = 0; y < cam.height; ++y)
      for (int x = 0; x < cam.width; ++x)
        max_err = std::max(max_err, std::abs(out.depth.at<float>(y, x) - expected));
    EXPECT_LT(max_err, 1e-4) << preset;
    // Normals face the camera: (0, 0, -1) in the camera frame; every pixel is the wall.
    const cv::Vec3f n = out.normals.at<cv::Vec3f>(cam.height / 2, cam.width / 2);
    EXPECT_NEAR(n[2], -1.0f, 1e-5);
    EXPECT_EQ(cv::countNonZero(out.instance == 7), cam.width * cam.height);
    EXPECT_EQ(cv::countNonZero(out.semantic == 50), cam.width * cam.height);
  }
}

TEST(RenderAnalytic, CheckerboardCornersLandWhereTheCameraModelPredicts) {
  // Through the pinhole "half" camera and the same camera with plumb-bob distortion (barrel,
  // tangential and k3 terms): the renderer traces CameraModel::ray_direction, so the board's
  // edges must cross the image where CameraModel::project puts them. Each edge is checked 6 px
  // from a corner, where the projection of the world edge (a straight line on the wall,
  // curved by the distortion) crosses that row or column.
  const double d = 5.0;
  const scenes::Scene scene = wall_scene(d, "checker");  // 1 m squares on the world y-z grid
  const raycast::World world(scene);
  const Renderer renderer(world, flat_settings(8));
  CameraModel distorted = camera_preset("half");  // with the P2 offset
  distorted.distortion = {-0.18, 0.05, 0.002, -0.0015, -0.01};
  for (const CameraModel& cam : {camera_preset("half"), distorted}) {
    SCOPED_TRACE(cam.has_distortion() ? "plumb-bob" : "pinhole");
    const SE3 T_world_cam = camera_looking_along_x(Vec3(0, 0.3, 0.2));
    const RenderOutput out = renderer.render(cam, T_world_cam, 1, 1);
    cv::Mat grey;
    cv::cvtColor(out.image, grey, cv::COLOR_BGR2GRAY);
    const SE3 T_cam_world = T_world_cam.inverse();
    const auto project = [&](const Vec3& world_point) {
      Eigen::Vector2d uv;
      EXPECT_TRUE(cam.project(Vec3(T_cam_world * world_point), uv));
      return uv;
    };
    // The point of the world edge p(s) = a + s b, s in [-0.5, 0.5], whose image coordinate
    // `axis` equals `target` (bisection: the coordinate is monotonic in s along the edge).
    const auto edge_at = [&](const Vec3& a, const Vec3& b, int axis, double target) {
      double s0 = -0.5, s1 = 0.5;
      const bool rising = project(a + s1 * b)[axis] > project(a + s0 * b)[axis];
      for (int it = 0; it < 60; ++it) {
        const double sm = 0.5 * (s0 + s1);
        ((project(a + sm * b)[axis] < target) == rising ? s0 : s1) = sm;
      }
      return project(a + 0.5 * (s0 + s1) * b);
    };
    int corners = 0;
    double max_err = 0;
    // Sub-pixel edge crossing where the profile passes the midpoint between the two colours.
    const double lo = 0.032 * 255, hi = 0.8 * 255, mid = 0.5 * (lo + hi);
    auto crossing = [&](auto value, double guess) {
      const int g = static_cast<int>(std::round(guess));
      for (int x = g - 3; x <= g + 2; ++x) {
        const double a = value(x), b = value(x + 1);
        if ((a - mid) * (b - mid) <= 0 && a != b) return x + (mid - a) / (b - a);
      }
      return std::nan("");
    };
    for (int j = -6; j <= 6; ++j)
      for (int k = -3; k <= 3; ++k) {
        const Vec3 corner_world(d, j, k);
        const Eigen::Vector2d uv = project(corner_world);
        if (uv.x() < 12 || uv.y() < 12 || uv.x() > cam.width - 13 || uv.y() > cam.height - 13)
          continue;
        // The vertical edge through the corner, 6 px above and below it; the horizontal edge
        // 6 px left and right of it (a square is ~72 px here).
        for (int side : {-6, 6}) {
          const int row = static_cast<int>(std::round(uv.y())) + side;
          const int col = static_cast<int>(std::round(uv.x())) + side;
          const double expect_x = edge_at(corner_world, Vec3(0, 0, 1), 1, row).x();
          const double expect_y = edge_at(corner_world, Vec3(0, 1, 0), 0, col).y();
          const double ex =
              crossing([&](int x) { return double(grey.at<uchar>(row, x)); }, expect_x);
          const double ey =
              crossing([&](int y) { return double(grey.at<uchar>(y, col)); }, expect_y);
          ASSERT_FALSE(std::isnan(ex) || std::isnan(ey)) << "corner " << j << "," << k;
          max_err = std::max({max_err, std::abs(ex - expect_x), std::abs(ey - expect_y)});
        }
        ++corners;
      }
    EXPECT_GE(corners, 12);
    // The crossing is interpolated linearly between two pixels of an edge ramp about a pixel
    // wide, which alone misplaces it by up to 0.1 px (0.096 measured on the pinhole camera,
    // with 8x8 or 16x16 samples alike); the distortion tilts and bends the edges, which widens
    // the ramp (0.137 measured). Ignoring the distortion misses the edges by pixels.
    EXPECT_LT(max_err, cam.has_distortion() ? 0.15 : 0.1) << "pixels";
  }
}

TEST(RenderAnalytic, SceneImageTextureLandsWhereTheCameraModelPredicts) {
  // A 64x64 image in four quadrants (top-left red, top-right green, bottom-left blue,
  // bottom-right white) on a 2 m x 4 m plane from a scene file. The plane's UVs run in metres
  // along its edges, so the image repeats every metre. The material's name starts with a
  // procedural pattern's word ("facade"), which must not override the scene's image.
  const fs::path dir = temp_dir("image_texture");
  fs::create_directories(dir);
  cv::Mat tex(64, 64, CV_8UC3);
  const cv::Vec3b red(0, 0, 255), green(0, 255, 0), blue(255, 0, 0), white(255, 255, 255);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x)
      tex.at<cv::Vec3b>(y, x) = y < 32 ? (x < 32 ? red : green) : (x < 32 ? blue : white);
  ASSERT_TRUE(cv::imwrite((dir / "quadrants.png").string(), tex));
  write_file_atomic(dir / "poster.yaml", R"(name: poster
textures:
  - {name: quadrants, file: quadrants.png}
materials:
  - {name: facade-poster, albedo: [0.3, 0.3, 0.3], texture: quadrants}
objects:
  - name: poster
    primitive: {type: plane, size: [2, 4]}
    material: facade-poster
    class: traffic-sign
    position: [5, 0, 0]
    rotation_deg: [0, -90, 0]
)");
  const scenes::Scene scene = scenes::load_scene(dir / "poster.yaml");
  ASSERT_EQ(resolve_texture(scene, 0).pattern, Pattern::kImage);
  const raycast::World world(scene);
  const CameraModel cam = camera_preset("half");  // with the P2 offset
  const SE3 T_world_cam = camera_looking_along_x(Vec3(0, 0.1, -0.05));
  const RenderOutput out = Renderer(world, flat_settings(1)).render(cam, T_world_cam, 1, 1);
  const SE3 T_cam_world = T_world_cam.inverse();

  // World point of texture coordinate (s, t) on the plane, from its mesh: vertex 0 has UV
  // (0, 0), vertex 1 (w, 0) and vertex 3 (0, h).
  const scenes::Mesh& mesh = scene.objects[0].mesh;
  ASSERT_EQ(mesh.uvs.size(), mesh.vertices.size());
  const Vec3 p0 = mesh.vertices[0].cast<double>();
  const Vec3 eu = (mesh.vertices[1] - mesh.vertices[0]).cast<double>() / mesh.uvs[1].x();
  const Vec3 ev = (mesh.vertices[3] - mesh.vertices[0]).cast<double>() / mesh.uvs[3].y();
  auto pixel_of = [&](double s, double t, Eigen::Vector2d& uv) {
    return cam.project(Vec3(T_cam_world * Vec3(p0 + s * eu + t * ev)), uv);
  };
  auto colour_at = [&](const Eigen::Vector2d& uv) {
    return out.image.at<cv::Vec3b>(static_cast<int>(std::lround(uv.y())),
                                   static_cast<int>(std::lround(uv.x())));
  };
  auto near = [](const cv::Vec3b& a, const cv::Vec3b& b) {
    return cv::norm(cv::Vec3i(a) - cv::Vec3i(b), cv::NORM_INF) <= 2;
  };
  int checked = 0;
  for (int period_u = 0; period_u < 2; ++period_u)
    for (int period_v = 0; period_v < 4; ++period_v) {
      // Quadrant centres: exactly the quadrant's colour (flat settings: linear output).
      const cv::Vec3b expected[2][2] = {{red, green}, {blue, white}};
      for (int qv = 0; qv < 2; ++qv)
        for (int qu = 0; qu < 2; ++qu) {
          Eigen::Vector2d uv;
          ASSERT_TRUE(pixel_of(period_u + 0.25 + 0.5 * qu, period_v + 0.25 + 0.5 * qv, uv));
          if (!cam.in_image(uv.x(), uv.y())) continue;
          EXPECT_TRUE(near(colour_at(uv), expected[qv][qu]))
              << "period " << period_u << "," << period_v << " quadrant " << qu << "," << qv
              << " at " << uv.transpose() << ": " << colour_at(uv);
          ++checked;
        }
      // The red | green edge at s = period + 0.5 lies where the camera model puts it: 2 px to
      // its left is red, 2 px to its right green (the texel is 1.1 px here).
      Eigen::Vector2d edge;
      ASSERT_TRUE(pixel_of(period_u + 0.5, period_v + 0.25, edge));
      if (!cam.in_image(edge.x() - 3, edge.y()) || !cam.in_image(edge.x() + 3, edge.y())) continue;
      // The direction in which s grows in the image, from a point further along s.
      Eigen::Vector2d ahead;
      ASSERT_TRUE(pixel_of(period_u + 0.6, period_v + 0.25, ahead));
      const Eigen::Vector2d step = (ahead - edge).normalized() * 2.0;
      EXPECT_TRUE(near(colour_at(edge - step), red)) << colour_at(edge - step);
      EXPECT_TRUE(near(colour_at(edge + step), green)) << colour_at(edge + step);
      checked += 2;
    }
  EXPECT_GE(checked, 20);
  // The same scene with the material renamed to the procedural street's convention keeps the
  // procedural pattern (the street's own small image textures are only stand-ins).
  scenes::Scene street = scene;
  street.materials[0].name = "street/facade-1";
  EXPECT_EQ(resolve_texture(street, 0).pattern, Pattern::kFacade);
  fs::remove_all(dir);
}

TEST(RenderAnalytic, ReusedBuffersGiveTheSameFramesAsFreshOnes) {
  // Buffers are reused without clearing (the pool and render-into-out), so every pixel of
  // every output must be written each frame: a view of the wall (all hits), then a view away
  // from it (all sky, no depth), must equal fresh renders of the same views exactly.
  const scenes::Scene scene = wall_scene(6.0, "checker");
  const raycast::World world(scene);
  RenderSettings s;  // everything on: textures, shading, shadows, noise
  const CameraModel cam = camera_preset("fixture");
  const SE3 at_wall = camera_looking_along_x(Vec3(0, 0.2, 0.1));
  SE3 away_pose = at_wall;
  away_pose.linear() = Eigen::AngleAxisd(M_PI, Vec3::UnitZ()).toRotationMatrix() * at_wall.linear();
  const SE3 away = away_pose;
  auto expect_same = [](const RenderOutput& a, const RenderOutput& b, const char* what) {
    EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0.0) << what;
    EXPECT_EQ(cv::norm(a.depth, b.depth, cv::NORM_INF), 0.0) << what;
    EXPECT_EQ(cv::norm(a.normals, b.normals, cv::NORM_INF), 0.0) << what;
    EXPECT_EQ(cv::norm(a.instance, b.instance, cv::NORM_INF), 0.0) << what;
    EXPECT_EQ(cv::norm(a.semantic, b.semantic, cv::NORM_INF), 0.0) << what;
  };
  const RenderOutput fresh_wall = Renderer(world, s).render(cam, at_wall, 3, 1);
  const RenderOutput fresh_away = Renderer(world, s).render(cam, away, 3, 1);
  ASSERT_EQ(cv::countNonZero(fresh_wall.depth), cam.width * cam.height);
  ASSERT_EQ(cv::countNonZero(fresh_away.depth), 0);

  const Renderer renderer(world, s);
  RenderOutput out;
  for (const SE3* pose : {&at_wall, &away, &at_wall}) {
    renderer.render(
        cam, [&](double) { return *pose; }, 0.0, 3, out, 1);
    expect_same(out, pose == &away ? fresh_away : fresh_wall, "render into out");
  }
  // The pool: a released frame's buffers come back for the next one.
  const uchar* first = nullptr;
  for (const SE3* pose : {&at_wall, &away, &at_wall, &away}) {
    const RenderOutput o = renderer.render(cam, *pose, 3, 2);
    if (!first) first = o.depth.data;
    EXPECT_EQ(o.depth.data, first);
    expect_same(o, pose == &away ? fresh_away : fresh_wall, "pooled");
  }
  // Buffers still held by a caller are never handed out again.
  const RenderOutput held = renderer.render(cam, at_wall, 3, 1);
  const RenderOutput next = renderer.render(cam, away, 3, 1);
  EXPECT_NE(held.depth.data, next.depth.data);
  expect_same(held, fresh_wall, "held");
}

TEST(RenderAnalytic, ImagesDoNotDependOnTheThreadCount) {
  // Bands of rows go to whichever thread is free, and noise is a function of (seed, pixel):
  // the image, radiance and ground truth must be the same for any thread count, with one
  // pass per pixel, with several (supersampling and motion blur), and with defocus blur.
  const scenes::Scene scene = wall_scene(6.0, "checker");
  const raycast::World world(scene);
  const CameraModel cam = camera_preset("fixture");
  const PoseAt pose = [](double t) { return camera_looking_along_x(Vec3(0, 0.2 + 4.0 * t, 0.1)); };
  RenderSettings plain;  // everything on by default: textures, shading, shadows, noise
  RenderSettings passes = plain;
  passes.supersampling = 2;
  passes.motion_blur = true;
  passes.exposure_time_s = 0.01;
  passes.motion_samples = 2;
  RenderSettings blurred = plain;
  blurred.defocus_blur = true;
  blurred.defocus_sigma_px = 1.5;
  for (const RenderSettings* s : {&plain, &passes, &blurred}) {
    const Renderer renderer(world, *s);
    const RenderOutput one = renderer.render(cam, pose, 0.0, 9, 1);
    EXPECT_EQ(cv::norm(one.image, develop(one.radiance, cam, *s, 9, 1), cv::NORM_INF), 0.0);
    for (int threads : {2, 3}) {
      const RenderOutput many = renderer.render(cam, pose, 0.0, 9, threads);
      EXPECT_EQ(cv::norm(many.image, one.image, cv::NORM_INF), 0.0) << threads << " threads";
      EXPECT_EQ(cv::norm(many.radiance, one.radiance, cv::NORM_INF), 0.0) << threads;
      EXPECT_EQ(cv::norm(many.depth, one.depth, cv::NORM_INF), 0.0) << threads;
      EXPECT_EQ(cv::norm(many.instance, one.instance, cv::NORM_INF), 0.0) << threads;
    }
  }
}

TEST(RenderAnalytic, MotionBlurSmearsEdgesButNotTheGroundTruth) {
  const scenes::Scene scene = wall_scene(5.0, "checker");
  const raycast::World world(scene);
  const CameraModel cam = camera_preset("fixture");
  // The camera slides along world y at 10 m/s; the image is taken at t = 0.
  const PoseAt pose = [](double t) { return camera_looking_along_x(Vec3(0, 10.0 * t, 0)); };
  RenderSettings s = flat_settings(1);
  const RenderOutput sharp = Renderer(world, s).render(cam, pose, 0.0, 1, 1);
  s.motion_blur = true;
  s.exposure_time_s = 0.02;  // 20 cm of travel: ~7 px at 5 m
  s.motion_samples = 8;
  const RenderOutput blurred = Renderer(world, s).render(cam, pose, 0.0, 1, 1);
  auto intermediate = [](const cv::Mat& img) {
    cv::Mat g;
    cv::cvtColor(img, g, cv::COLOR_BGR2GRAY);
    return cv::countNonZero((g > 30) & (g < 180));
  };
  EXPECT_LT(intermediate(sharp.image), cam.width * cam.height / 50);
  EXPECT_GT(intermediate(blurred.image), 4 * intermediate(sharp.image) + 100);
  // Ground truth comes from the pixel centres at the image time, blur or not.
  EXPECT_EQ(cv::norm(sharp.depth, blurred.depth, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(sharp.instance, blurred.instance, cv::NORM_INF), 0.0);
}

TEST(RenderAnalytic, ShadowsAndShadingDarkenAndLight) {
  // A wall lit by a sun behind the camera, and a small box casting a shadow on it.
  scenes::Scene scene = wall_scene(10.0, "plain");
  scene.materials.push_back(scene.materials[0]);
  scenes::Mesh box = scenes::make_box({0.5f, 1.0f, 1.0f});
  SE3 T = SE3::Identity();
  T.translation() = Vec3(9.0, 0, 0);
  box.transform(T);
  scene.objects.push_back({"box", box, 1, scenes::SemanticClass::kPole, 9});
  scene.sun.direction = Vec3(-1, 0.35, 0.35).normalized();
  const raycast::World world(scene);
  RenderSettings s;
  s.sensor_noise = false;
  s.vignetting = false;
  s.haze = false;
  const CameraModel cam = camera_preset("fixture");
  const SE3 pose = camera_looking_along_x(Vec3::Zero());
  const RenderOutput lit = Renderer(world, s).render(cam, pose, 1, 1);
  s.shadows = false;
  const RenderOutput unshadowed = Renderer(world, s).render(cam, pose, 1, 1);
  // The shadow falls on the wall to the box's -y +z side... find wall pixels that differ.
  int darker = 0, wall = 0;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      if (lit.instance.at<std::uint16_t>(y, x) != 7) continue;
      ++wall;
      const int a = lit.image.at<cv::Vec3b>(y, x)[1], b = unshadowed.image.at<cv::Vec3b>(y, x)[1];
      EXPECT_LE(a, b);
      if (a + 20 < b) ++darker;
    }
  EXPECT_GT(darker, 20);        // a shadow exists
  EXPECT_LT(darker, wall / 2);  // and is not everywhere
  EXPECT_GT(lit.shadow_rays, 0u);
}

// ---------------------------------------------------------------------------------------------
// Generated sequences: consistency between image and scan

TEST(Generate, LidarRangesAgreeWithRenderedDepth) {
  // The most important test: LiDAR points projected with the ground-truth calibration into
  // the rendered depth map agree with it, so image and scan share one geometry and convention.
  // Each raw point is taken to the world with the LiDAR pose at its own firing time and into
  // the camera at the image time: with the vehicle moving, this checks the timing as well.
  const Shared& sh = shared();
  const auto dataset = open_dataset(sh.dir);
  ASSERT_EQ(dataset->size(), sh.settings.frames);
  const scenes::Scene scene = scenes::load_scene(scenes::resolve_scene_path(sh.settings.scene));
  const SequenceGenerator gen(sh.settings);
  std::size_t tested = 0, agree = 0, projected = 0, inst_tested = 0, inst_agree = 0;
  for (std::size_t k = 0; k < dataset->size(); ++k) {
    const Frame frame = dataset->load(k);
    ASSERT_FALSE(frame.depth.empty());
    ASSERT_EQ(frame.cloud.range_true.size(), frame.cloud.size());
    const SE3 T_cam_world = gen.T_world_cam(k).inverse();
    const double sweep_start = scene.trajectory.start_time() + k * sh.settings.frame_interval_s;
    for (std::size_t i = 0; i < frame.cloud.size(); ++i) {
      const LidarPoint& p = frame.cloud.points[i];
      const Vec3 measured(p.x, p.y, p.z);
      const Vec3 exact = measured * (frame.cloud.range_true[i] / measured.norm());
      const SE3 T_world_lidar =
          scene.trajectory.pose_at(sweep_start + frame.cloud.time[i]) * gen.T_vehicle_lidar();
      const Vec3 p_cam = T_cam_world * (T_world_lidar * exact);
      Eigen::Vector2d uv;
      if (!frame.camera.project(p_cam, uv, 0.5) || !frame.camera.in_image(uv.x(), uv.y())) continue;
      ++projected;
      const double rendered = planar_depth_at(frame.depth, uv.x(), uv.y());
      if (rendered <= 0) continue;  // on a depth edge
      ++tested;
      const double z = (p_cam + frame.camera.offset).z();
      if (std::abs(rendered - z) < 0.01) ++agree;
      // Instance masks agree with the per-point labels away from edges.
      const int x = static_cast<int>(std::lround(uv.x())),
                y = static_cast<int>(std::lround(uv.y()));
      ++inst_tested;
      if (frame.instance_mask.at<std::uint16_t>(y, x) == frame.cloud.instance[i] &&
          frame.semantic_mask.at<std::uint16_t>(y, x) == frame.cloud.label[i])
        ++inst_agree;
    }
  }
  std::printf("projected %zu, away from edges %zu, depth within 1 cm %zu, masks agree %zu\n",
              projected, tested, agree, inst_agree);
  ASSERT_GT(projected, 1000u);
  EXPECT_GT(tested, projected / 4) << "too few points away from depth edges to be a test";
  EXPECT_GE(static_cast<double>(agree), 0.99 * tested) << agree << " of " << tested;
  EXPECT_GE(static_cast<double>(inst_agree), 0.99 * inst_tested)
      << inst_agree << " of " << inst_tested;
}

TEST(Generate, ImageTimeIsWhenTheLidarFacesForward) {
  const Shared& sh = shared();
  const SequenceGenerator gen(sh.settings);
  const GeneratedFrame f = gen.frame(1, 2);
  EXPECT_NEAR(f.image_time_s, gen.image_time(1), 1e-9);
  EXPECT_NEAR(f.image_time_s - f.sweep_start_s, 0.05, 1e-9);  // half a 10 Hz revolution
  // Points straight ahead (small |azimuth|) fire near the image time.
  for (std::size_t i = 0; i < f.cloud.size(); ++i) {
    const LidarPoint& p = f.cloud.points[i];
    if (p.x > 0 && std::abs(std::atan2(p.y, p.x)) < 0.02) {
      EXPECT_NEAR(f.cloud.time[i], 0.05, 0.004);  // laser azimuth offsets: up to 10 deg
    }
  }
}

TEST(Generate, CoreReadersOpenTheSequenceLikeKitti) {
  const Shared& sh = shared();
  const auto dataset = open_dataset(sh.dir);
  EXPECT_EQ(dataset->layout(), DatasetLayout::kOdometry);
  ASSERT_EQ(dataset->size(), 2u);
  EXPECT_EQ(dataset->frame_id(1), "000001");
  const Frame f = dataset->load(0);
  const CameraModel expect = camera_preset("fixture");
  EXPECT_EQ(f.image.cols, expect.width);
  EXPECT_EQ(f.image.rows, expect.height);
  EXPECT_EQ(f.image.type(), CV_8UC3);
  EXPECT_NEAR(f.camera.fx, expect.fx, 1e-6);
  EXPECT_NEAR(f.camera.cx, expect.cx, 1e-6);
  EXPECT_LT((f.T_cam_lidar.matrix() - sh.result.T_cam_lidar.matrix()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(f.normals.type(), CV_32FC3);
  EXPECT_EQ(f.instance_mask.type(), CV_16U);
  EXPECT_EQ(f.semantic_mask.type(), CV_16U);
  EXPECT_TRUE(f.cloud.has_labels());
  EXPECT_GT(f.cloud.size(), 1000u);
  // Normals read back through core face the camera and are unit length.
  const cv::Vec3f n = f.normals.at<cv::Vec3f>(f.image.rows - 3, f.image.cols / 2);  // road
  EXPECT_NEAR(n[0] * n[0] + n[1] * n[1] + n[2] * n[2], 1.0f, 1e-4);
  EXPECT_LT(n[1], -0.9f);  // the road's normal points up: -y in the camera frame
  // Our EXR reader and core's agree.
  const cv::Mat mine = kitti::read_exr(sh.dir / "normals_2" / "000000.exr");
  EXPECT_EQ(cv::norm(mine, f.normals, cv::NORM_INF), 0.0);
  // What `calibench inspect` prints (summarize_dataset), against the files: every frame loads,
  // at the fixture camera's size, with labels, simulator ground truth and the times of
  // times.txt; the points it counts in the image are those the ground-truth calibration
  // projects into it, and they land on rendered surfaces (depth > 0), not on the sky.
  const DatasetSummary summary = summarize_dataset(*dataset);
  EXPECT_TRUE(summary.has_images);
  EXPECT_EQ(summary.n_failed, 0u);
  EXPECT_TRUE(summary.warnings.empty());
  ASSERT_EQ(summary.frames.size(), 2u);
  const std::vector<double> times = kitti::read_times(sh.dir / "times.txt");
  ASSERT_EQ(times.size(), 2u);
  for (std::size_t k = 0; k < summary.frames.size(); ++k) {
    const FrameSummary& fk = summary.frames[k];
    const Frame frame = dataset->load(k);
    EXPECT_TRUE(fk.error.empty()) << fk.error;
    EXPECT_EQ(fk.width, expect.width);
    EXPECT_EQ(fk.height, expect.height);
    EXPECT_TRUE(fk.has_labels);
    EXPECT_TRUE(fk.has_ground_truth);
    EXPECT_NEAR(fk.timestamp, times[k], 1e-12);
    EXPECT_EQ(fk.n_points, frame.cloud.size());
    std::size_t in_image = 0, on_surface = 0;
    for (const LidarPoint& p : frame.cloud.points) {
      const Vec3 pc = frame.T_cam_lidar * Vec3(p.x, p.y, p.z);
      Eigen::Vector2d uv;
      if (!frame.camera.project(pc, uv) || !frame.camera.in_image(uv.x(), uv.y())) continue;
      ++in_image;
      const int x = std::clamp(static_cast<int>(std::lround(uv.x())), 0, expect.width - 1);
      const int y = std::clamp(static_cast<int>(std::lround(uv.y())), 0, expect.height - 1);
      on_surface += frame.depth.at<float>(y, x) > 0.f;
    }
    EXPECT_EQ(fk.n_in_image, in_image);
    EXPECT_GT(in_image, frame.cloud.size() / 20);  // the camera sees part of the 360 sweep
    EXPECT_GE(static_cast<double>(on_surface), 0.95 * static_cast<double>(in_image));
  }
  // The fixture is small enough to commit.
  std::uintmax_t bytes = 0;
  for (const auto& e : fs::recursive_directory_iterator(sh.dir))
    if (e.is_regular_file()) bytes += e.file_size();
  EXPECT_LT(bytes, 5u * 1024 * 1024 * 2 / 3) << "two frames; a three-frame fixture stays < 5 MB";
}

// ---------------------------------------------------------------------------------------------
// Determinism, regeneration, resume

TEST(Generate, SameSeedSameFilesAndRegenerateFrameK) {
  const Shared& sh = shared();
  GenerateSettings s = sh.settings;
  s.out_dir = temp_dir("again");
  s.threads = 1;  // the shared run used all cores: files must not depend on it
  generate_sequence(s);
  for (const auto& e : fs::recursive_directory_iterator(sh.dir)) {
    if (!e.is_regular_file() || e.path().filename() == "manifest.json") continue;
    const fs::path rel = fs::relative(e.path(), sh.dir);
    ASSERT_TRUE(fs::exists(s.out_dir / rel)) << rel;
    EXPECT_TRUE(file_bytes(e.path()) == file_bytes(s.out_dir / rel)) << rel;
  }
  fs::remove_all(s.out_dir);
  // Frame 1 alone, from the manifest.
  const fs::path one = temp_dir("regenerated");
  regenerate_frame_to(sh.dir, 1, one);
  int compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(one)) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), one);
    EXPECT_TRUE(file_bytes(e.path()) == file_bytes(sh.dir / rel)) << rel;
    ++compared;
  }
  EXPECT_EQ(compared, 7);
  // A different seed changes the images and scans.
  s.out_dir = temp_dir("other_seed");
  s.seed = 43;
  s.frames = 1;
  generate_sequence(s);
  EXPECT_FALSE(file_bytes(s.out_dir / "image_2/000000.png") ==
               file_bytes(sh.dir / "image_2/000000.png"));
  fs::remove_all(s.out_dir);
  fs::remove_all(one);
}

TEST(Generate, ResumeContinuesAndExistingFolderNeedsAFlag) {
  const Shared& sh = shared();
  GenerateSettings s = sh.settings;
  s.out_dir = temp_dir("resume");
  fs::create_directories(s.out_dir);
  fs::copy(sh.dir, s.out_dir, fs::copy_options::recursive);
  // As a killed run leaves it: frame 1 incomplete, no metadata.
  fs::remove(s.out_dir / "velodyne" / "000001.bin");
  fs::remove(s.out_dir / "times.txt");
  try {
    generate_sequence(s);
    FAIL() << "an existing folder without --resume or --force must be refused";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("--resume"), std::string::npos) << e.what();
  }
  s.resume = true;
  const GenerateResult r = generate_sequence(s);
  EXPECT_EQ(r.frames_resumed, 1u);
  EXPECT_EQ(r.frames_written, 1u);
  EXPECT_TRUE(file_bytes(s.out_dir / "velodyne/000001.bin") ==
              file_bytes(sh.dir / "velodyne/000001.bin"));
  EXPECT_TRUE(fs::exists(s.out_dir / "times.txt"));
  // Resuming with other settings is refused, naming the setting.
  s.seed = 7;
  try {
    generate_sequence(s);
    FAIL() << "resume with a different seed must be refused";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("seed"), std::string::npos) << e.what();
  }
  // --force starts over.
  s.resume = false;
  s.force = true;
  s.frames = 1;
  const GenerateResult forced = generate_sequence(s);
  EXPECT_EQ(forced.frames_written, 1u);
  EXPECT_FALSE(fs::exists(s.out_dir / "velodyne/000001.bin"));
  fs::remove_all(s.out_dir);
}

TEST(Generate, PerSequenceExtrinsicVariationStaysInItsRange) {
  GenerateSettings s = generate_preset("fixture");
  s.extrinsic_rotation_deg = 5.0;
  s.extrinsic_translation_m = 0.2;
  s.frames = 1;
  s.seed = 3;
  const SequenceGenerator a(s);
  const SE3 base = scenes::SensorRig::default_T_cam_lidar();
  const SE3 delta = a.T_cam_lidar() * base.inverse();
  const Vec3 e = euler_from_rotation(delta.linear()) * 180.0 / M_PI;
  EXPECT_GT(rotation_angle(delta.linear()), 1e-4);
  EXPECT_LE(e.cwiseAbs().maxCoeff(), 5.0 + 1e-9);
  EXPECT_LE(delta.translation().cwiseAbs().maxCoeff(), 0.2 + 1e-9);
  s.seed = 4;
  const SequenceGenerator b(s);
  EXPECT_GT(rotation_distance(a.T_cam_lidar().linear(), b.T_cam_lidar().linear()), 1e-4);
}

TEST(Generate, PerFrameSceneVariationChangesTheStreetReproducibly) {
  GenerateSettings s = generate_preset("fixture");
  s.scene_variation = SceneVariation::kPerFrame;
  s.frames = 2;
  s.seed = 11;
  s.lidar_firings = 300;
  const SequenceGenerator gen(s);
  const GeneratedFrame a = gen.frame(0, 1), b = gen.frame(1, 1);
  // Different streets (and suns): the instance layouts differ, not just the noise.
  EXPECT_GT(cv::countNonZero(a.render.instance != b.render.instance), a.image.total() / 10);
  // Frame 1 again, from a fresh generator: identical.
  const SequenceGenerator again(s);
  const GeneratedFrame b2 = again.frame(1, 2);
  EXPECT_EQ(cv::norm(b.image, b2.image, cv::NORM_INF), 0.0);
  EXPECT_EQ(b.cloud.size(), b2.cloud.size());
}

// ---------------------------------------------------------------------------------------------
// Bad input

TEST(Generate, InvalidCameraSpecificationsGiveClearErrors) {
  EXPECT_THROW(parse_camera_spec("kitti-p9"), ConfigError);
  EXPECT_THROW(parse_camera_spec("100,50,0,100,50,25"), ConfigError);  // fx = 0
  EXPECT_THROW(parse_camera_spec("100,50,100,100,50"), ConfigError);   // 5 values
  EXPECT_THROW(parse_camera_spec("100,fifty,100,100,50,25"), ConfigError);
  try {
    parse_camera_spec("kitti-p9");
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("kitti-p2"), std::string::npos) << e.what();
  }
  const CameraModel c = parse_camera_spec("640,480,500,500,319.5,239.5");
  EXPECT_EQ(c.width, 640);
  EXPECT_DOUBLE_EQ(c.cx, 319.5);
  EXPECT_EQ(parse_camera_spec("kitti").width, 1242);

  GenerateSettings s = generate_preset("fixture");
  s.camera = "nonsense";
  s.out_dir = temp_dir("bad_camera");
  EXPECT_THROW(generate_sequence(s), ConfigError);
  EXPECT_FALSE(fs::exists(s.out_dir)) << "bad settings must not create the output folder";
  EXPECT_THROW(generate_preset("huge"), ConfigError);
  s = generate_preset("fixture");
  s.frames = 0;
  EXPECT_THROW(s.validate(), ConfigError);
}

TEST(Settings, JsonRoundTripAndUnknownKeys) {
  GenerateSettings s = generate_preset("fixture");
  s.render.gamma = 1.8;
  s.lidar_sim.range_noise_sigma_m = 0.03;
  s.scene_variation = SceneVariation::kPerFrame;
  const nlohmann::json j = settings_to_json(s);
  const GenerateSettings back = settings_from_json(j, "test");
  EXPECT_EQ(settings_to_json(back), j);
  nlohmann::json bad = j;
  bad["render"]["gama"] = 2.0;
  EXPECT_THROW(settings_from_json(bad, "test"), ConfigError);
  bad = j;
  bad["render"]["gamma"] = "two";
  EXPECT_THROW(settings_from_json(bad, "test"), ConfigError);
}

TEST(Textures, BatchedNoiseAndPreparedTexturesGiveTheSameBits) {
  // The renderer asks each hit for its fbm query, evaluates the band's queries sixteen or eight
  // at a time (AVX-512 or AVX2 where the CPU has it) and then the pattern with the value, on
  // textures whose per-object constants are prepared once. Every albedo must equal
  // evaluate(texture, point), bit for bit, and every batched fbm value fbm's, on every path.
  std::mt19937 gen(31);
  std::uniform_real_distribution<float> coord(-3000.f, 3000.f), small(-2.f, 2.f), fp(0.f, 1.5f);
  std::vector<FbmQuery> queries(4001);
  for (std::size_t i = 0; i < queries.size(); ++i) {
    FbmQuery& q = queries[i];
    q.x = i % 2 ? coord(gen) : small(gen);
    q.y = i % 3 ? coord(gen) : small(gen);
    q.octaves = static_cast<int>(i % 13);  // 0 (none) to 12, past one vector of eight
    q.footprint = i % 4 == 0 ? 0.f : i % 4 == 1 ? 0.01f * fp(gen) : fp(gen);
    q.seed = static_cast<std::uint32_t>(gen());
  }
  const auto same = [](float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; };
  // Each kernel the host can run: AVX-512 (16 lanes), AVX2 (8 lanes), scalar.
  for (const char* path : {"fastest", "CALIBENCH_NO_AVX512", "CALIBENCH_NO_AVX2"}) {
    const bool narrower = std::strcmp(path, "fastest") != 0;
    if (narrower) setenv(path, "1", 1);
    std::vector<float> out(queries.size(), -1.f);
    fbm_batch(queries.data(), queries.size(), out.data());
    std::size_t differ = 0, untouched = 0, faded = 0;
    for (std::size_t i = 0; i < queries.size(); ++i) {
      const FbmQuery& q = queries[i];
      if (q.octaves == 0) {
        untouched += out[i] == -1.f;
        continue;
      }
      differ += !same(out[i], fbm(q.x, q.y, q.octaves, q.footprint, q.seed));
      faded += out[i] == 0.5f;
    }
    if (narrower) unsetenv(path);
    EXPECT_EQ(differ, 0u) << path;
    EXPECT_EQ(untouched, queries.size() / 13 + 1);  // queries without octaves are left alone
    EXPECT_GT(faded, 0u);                           // footprints above 1 m fade every octave out
  }
  for (Pattern p : {Pattern::kFacade, Pattern::kAsphalt, Pattern::kConcrete, Pattern::kFoliage,
                    Pattern::kBark, Pattern::kLaneMarking, Pattern::kChecker, Pattern::kPlain}) {
    Texture t;
    t.pattern = p;
    t.seed = 12345u;
    t.albedo = Eigen::Vector3f(0.4f, 0.3f, 0.2f);
    Texture prepared = t;
    prepare(prepared);
    EXPECT_EQ(prepared.facade.has_value(), p == Pattern::kFacade);
    std::vector<SurfacePoint> points(500);
    std::vector<FbmQuery> q(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) {
      SurfacePoint& sp = points[i];
      sp.position = Eigen::Vector3f(coord(gen) * 0.01f, coord(gen) * 0.01f, small(gen) * 5.f);
      sp.normal = i % 3 == 0 ? Eigen::Vector3f(0.f, 0.f, 1.f)
                             : Eigen::Vector3f(small(gen), small(gen), 0.1f).normalized();
      sp.footprint_m = i % 5 == 0 ? 0.f : 0.05f * fp(gen);
      q[i] = fbm_query(prepared, sp);
    }
    std::vector<float> noise(points.size(), 0.f);
    fbm_batch(q.data(), q.size(), noise.data());
    std::size_t differ = 0;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3f a = evaluate(t, points[i]);
      const Eigen::Vector3f b = evaluate(prepared, points[i], noise[i]);
      differ += !(same(a.x(), b.x()) && same(a.y(), b.y()) && same(a.z(), b.z()));
    }
    EXPECT_EQ(differ, 0u) << to_string(p);
  }
}

TEST(Textures, NoiseIsBoundedAndDeterministic) {
  for (int i = 0; i < 1000; ++i) {
    const float x = 0.37f * i - 100.f, y = 0.11f * i;
    const float v = value_noise(x, y, 5u);
    EXPECT_GE(v, 0.f);
    EXPECT_LE(v, 1.f);
    EXPECT_EQ(v, value_noise(x, y, 5u));
    const float f = fbm(x, y, 5, 0.f, 9u);
    EXPECT_GE(f, 0.f);
    EXPECT_LE(f, 1.f);
  }
  // Every pattern returns albedo in [0, 1].
  for (Pattern p : {Pattern::kFacade, Pattern::kAsphalt, Pattern::kConcrete, Pattern::kFoliage,
                    Pattern::kBark, Pattern::kLaneMarking, Pattern::kChecker}) {
    Texture t;
    t.pattern = p;
    for (int i = 0; i < 200; ++i) {
      SurfacePoint sp;
      sp.position = Eigen::Vector3f(0.13f * i, -0.07f * i, 0.05f * i);
      sp.normal = i % 2 ? Eigen::Vector3f::UnitZ() : Eigen::Vector3f(0.f, -1.f, 0.f);
      const Eigen::Vector3f c = evaluate(t, sp);
      EXPECT_TRUE((c.array() >= 0.f).all() && (c.array() <= 1.f).all()) << to_string(p);
    }
  }
  EXPECT_EQ(parse_pattern("facade"), Pattern::kFacade);
  EXPECT_THROW(parse_pattern("marble"), ConfigError);
}

TEST(ImageFormation, SensorNoiseHasTheConfiguredSigma) {
  // Constant radiance through a linear camera (no tone curve, gamma 1, no vignetting): the
  // output's standard deviation is sqrt(shot^2 * e + read^2) in [0, 1] units.
  RenderSettings s = flat_settings(1);
  s.sensor_noise = true;
  s.shot_noise = 0.02;
  s.read_noise = 0.01;
  const float e = 0.3f;
  const cv::Mat radiance(200, 300, CV_32FC3, cv::Scalar(e, e, e));
  const CameraModel cam = parse_camera_spec("300,200,200,200,149.5,99.5");
  const cv::Mat out = develop(radiance, cam, s, 99, 2);
  cv::Scalar mean, sd;
  cv::meanStdDev(out.reshape(1), mean, sd);
  const double expected = std::sqrt(0.02 * 0.02 * e + 0.01 * 0.01) * 255.0;
  // 180k samples: the sample sigma is within 1% of the truth at many sigmas; 3% allows for
  // the 8-bit quantisation (adds 1/12 level^2 of variance).
  EXPECT_NEAR(sd[0], std::sqrt(expected * expected + 1.0 / 12.0), 0.03 * expected);
  EXPECT_NEAR(mean[0], e * 255.0, 0.05);
  // Same seed, same image; another seed, another image.
  EXPECT_EQ(cv::norm(out, develop(radiance, cam, s, 99, 1), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(out, develop(radiance, cam, s, 98, 1), cv::NORM_INF), 0.0);
}

TEST(ImageFormation, Avx512Avx2AndScalarPathsGiveTheSameBytes) {
  // develop() runs whole rows sixteen pixels at a time where the CPU has AVX-512 (with VBMI),
  // and its noise and tone curve eight values at a time where it has AVX2;
  // CALIBENCH_NO_AVX512 selects the AVX2 path, CALIBENCH_NO_AVX2 the scalar loop. Radiance
  // from below 0 to past the filmic curve's end, an odd width (partial vectors in each row),
  // vignetting, both tone curves, with and without noise: every byte must agree.
  if (!calibench::use_avx2()) GTEST_SKIP() << "no AVX2 on this CPU: one path only";
  cv::Mat radiance(37, 203, CV_32FC3);
  cv::randu(radiance, -0.2, 12.0);
  radiance.at<cv::Vec3f>(3, 5) = cv::Vec3f(0.f, -0.f, 8.f);
  const CameraModel cam = parse_camera_spec("203,37,180,180,101.0,18.0");
  for (const bool noise : {true, false})
    for (const bool filmic : {true, false}) {
      RenderSettings s;
      s.sensor_noise = noise;
      s.filmic = filmic;
      s.vignetting = true;
      const cv::Mat fast = develop(radiance, cam, s, 7, 2);
      ASSERT_EQ(setenv("CALIBENCH_NO_AVX512", "1", 1), 0);
      const cv::Mat avx2 = develop(radiance, cam, s, 7, 2);
      ASSERT_EQ(unsetenv("CALIBENCH_NO_AVX512"), 0);
      ASSERT_EQ(setenv("CALIBENCH_NO_AVX2", "1", 1), 0);
      const cv::Mat scalar = develop(radiance, cam, s, 7, 2);
      ASSERT_EQ(unsetenv("CALIBENCH_NO_AVX2"), 0);
      EXPECT_EQ(cv::norm(fast, scalar, cv::NORM_INF), 0.0)
          << "noise " << noise << " filmic " << filmic;
      EXPECT_EQ(cv::norm(avx2, scalar, cv::NORM_INF), 0.0)
          << "noise " << noise << " filmic " << filmic;
    }
}

// calibench's PNG encoder: both coders, every filter, every supported type, odd sizes (1 x 1, a
// single row, a single column), random and flat content, decoded by OpenCV's libpng reader to
// exactly the pixels written; colour stays BGR in memory (RGB in the file); unsupported types
// are refused.
TEST(Png, EncoderRoundTripsThroughLibpngForEveryFilterAndType) {
  cv::RNG rng(5);
  std::vector<cv::Mat> images;
  for (const int type : {CV_8UC1, CV_8UC3, CV_16UC1})
    for (const cv::Size size :
         {cv::Size(1, 1), cv::Size(17, 1), cv::Size(1, 9), cv::Size(53, 37)}) {
      cv::Mat random(size, type), flat(size, type, cv::Scalar::all(type == CV_16UC1 ? 65535 : 200));
      rng.fill(random, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 65536 : 256);
      images.push_back(random);
      images.push_back(flat);
    }
  cv::Mat gradient(40, 64, CV_8UC3);  // compressible: the file must be far smaller than raw
  for (int y = 0; y < gradient.rows; ++y)
    for (int x = 0; x < gradient.cols; ++x)
      gradient.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uchar>(x), static_cast<uchar>(2 * y), 9);
  images.push_back(gradient);
  for (const PngCoder coder : {PngCoder::kDeflate, PngCoder::kHuffman, PngCoder::kRuns})
    for (const PngFilter filter : {PngFilter::kSub, PngFilter::kUp, PngFilter::kPaeth})
      for (std::size_t i = 0; i < images.size(); ++i) {
        SCOPED_TRACE(::testing::Message() << "coder " << static_cast<int>(coder) << " filter "
                                          << static_cast<int>(filter) << " image " << i);
        const cv::Mat& img = images[i];
        const std::string png = encode_png(img, filter, coder);
        const cv::Mat back = cv::imdecode(
            cv::Mat(1, static_cast<int>(png.size()), CV_8U, const_cast<char*>(png.data())),
            cv::IMREAD_UNCHANGED);
        ASSERT_EQ(back.type(), img.type());
        ASSERT_EQ(back.size(), img.size());
        EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0.0);
      }
  EXPECT_LT(encode_png(gradient).size(), gradient.total() * 3 / 4);
  // Huffman coding alone: Gaussian noise of 3 grey levels (as in a rendered image), Up-filtered
  // (sigma 4.2, entropy about 4.1 bits), packs to under 5 of its 8 bits per byte.
  cv::Mat noisy(64, 64, CV_8UC3);
  rng.fill(noisy, cv::RNG::NORMAL, 128, 3);
  EXPECT_LT(encode_png(noisy, PngFilter::kUp, PngCoder::kHuffman).size(),
            noisy.total() * 3 * 5 / 8);
  const cv::Mat blue(2, 2, CV_8UC3, cv::Scalar(255, 0, 0));  // BGR: pure blue
  const std::string ours = encode_png(blue);
  const cv::Mat back =
      cv::imdecode(cv::Mat(1, static_cast<int>(ours.size()), CV_8U, const_cast<char*>(ours.data())),
                   cv::IMREAD_COLOR);
  EXPECT_EQ(back.at<cv::Vec3b>(1, 1), cv::Vec3b(255, 0, 0));
  // Skewed histograms make Huffman trees deeper than deflate's 15 bits; the limited codes
  // must still be complete, or zlib refuses the stream ("invalid literal/lengths set"). One row
  // each, so that the Up filter leaves the bytes as they are: Fibonacci counts (a tree 24
  // levels deep), then random heavy-tailed ones (byte v with weight ~ 2^-(v/k) for random k).
  std::vector<std::vector<uchar>> rows(1);
  for (std::uint64_t v = 0, a = 1, b = 1; v < 25; ++v, b = a + b, a = b - a)
    rows[0].insert(rows[0].end(), static_cast<std::size_t>(a), static_cast<uchar>(v * 7));
  std::mt19937 gen(17);
  for (int trial = 0; trial < 60; ++trial) {
    std::vector<double> weight(256);
    const double k = std::uniform_real_distribution<double>(0.3, 3.0)(gen);
    for (int v = 0; v < 256; ++v) weight[static_cast<std::size_t>(v)] = std::exp2(-v / k);
    std::discrete_distribution<int> pick(weight.begin(), weight.end());
    std::vector<uchar> row(static_cast<std::size_t>(2000 + 500 * trial));
    for (uchar& x : row) x = static_cast<uchar>(pick(gen));
    rows.push_back(std::move(row));
  }
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const cv::Mat row(1, static_cast<int>(rows[r].size()), CV_8UC1, rows[r].data());
    const std::string png = encode_png(row, PngFilter::kUp, PngCoder::kHuffman);
    const cv::Mat decoded =
        cv::imdecode(cv::Mat(1, static_cast<int>(png.size()), CV_8U, const_cast<char*>(png.data())),
                     cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(decoded.empty()) << "row " << r;
    EXPECT_EQ(cv::norm(decoded, row, cv::NORM_INF), 0.0) << "row " << r;
  }
  EXPECT_THROW(encode_png(cv::Mat(2, 2, CV_32F)), Error);
  EXPECT_THROW(encode_png(cv::Mat(2, 2, CV_8UC4)), Error);
  EXPECT_THROW(encode_png(cv::Mat()), Error);
}

TEST(Deflate, OwnCodersInflateToTheirInputThroughZlib) {
  // zlib's inflate is the reference decoder: every stream must inflate to its input exactly,
  // whatever the data and the distances, and compress what repeats at those distances.
  std::mt19937 gen(23);
  std::vector<std::vector<unsigned char>> inputs;
  inputs.push_back({});
  inputs.push_back({7});
  inputs.push_back({1, 2, 3});
  inputs.push_back({9, 9, 9, 9});
  std::vector<unsigned char> noise(20000);
  for (unsigned char& b : noise) b = static_cast<unsigned char>(gen());
  inputs.push_back(noise);
  inputs.push_back(std::vector<unsigned char>(100000, 128));  // one long run
  std::vector<unsigned char> periodic(50000);                 // period 3: "abcabc..."
  for (std::size_t i = 0; i < periodic.size(); ++i) periodic[i] = static_cast<unsigned char>(i % 3);
  inputs.push_back(periodic);
  // Image-like rows of 300 bytes: each row the one above with a few bytes changed.
  constexpr std::size_t kRow = 300;
  std::vector<unsigned char> rows(kRow * 200);
  for (std::size_t i = 0; i < kRow; ++i) rows[i] = static_cast<unsigned char>(gen());
  for (std::size_t i = kRow; i < rows.size(); ++i)
    rows[i] = gen() % 50 == 0 ? static_cast<unsigned char>(gen()) : rows[i - kRow];
  inputs.push_back(rows);
  // Skewed bytes (codes deeper than 15 bits before limiting) with runs in between.
  std::vector<unsigned char> skewed;
  for (std::uint64_t v = 0, a = 1, b = 1; v < 25; ++v, b = a + b, a = b - a) {
    skewed.insert(skewed.end(), static_cast<std::size_t>(a), static_cast<unsigned char>(v * 7));
    skewed.push_back(static_cast<unsigned char>(gen()));
  }
  inputs.push_back(skewed);
  const std::vector<std::vector<std::uint32_t>> distance_sets = {
      {}, {1}, {1, 2}, {3}, {1, 2, static_cast<std::uint32_t>(kRow)}, {32768, 5, 1}};
  const auto inflate = [](const std::string& z, std::size_t n) {
    std::vector<unsigned char> back(n + 1);
    uLongf size = static_cast<uLongf>(back.size());
    const int rc = uncompress(back.data(), &size, reinterpret_cast<const Bytef*>(z.data()),
                              static_cast<uLong>(z.size()));
    back.resize(rc == Z_OK ? size : 0);
    return std::make_pair(rc, back);
  };
  for (std::size_t k = 0; k < inputs.size(); ++k) {
    const std::vector<unsigned char>& in = inputs[k];
    std::string z;
    zlib_huffman_only(in.data(), in.size(), z);
    auto [rc, back] = inflate(z, in.size());
    EXPECT_EQ(rc, Z_OK) << "input " << k << ", Huffman only";
    EXPECT_EQ(back, in) << "input " << k << ", Huffman only";
    for (std::size_t d = 0; d < distance_sets.size(); ++d) {
      z.clear();
      zlib_fixed_distances(in.data(), in.size(), distance_sets[d], z);
      std::tie(rc, back) = inflate(z, in.size());
      EXPECT_EQ(rc, Z_OK) << "input " << k << ", distances " << d;
      EXPECT_EQ(back, in) << "input " << k << ", distances " << d;
      // Noise does not grow by more than its Huffman header and a bit per 100 bytes.
      EXPECT_LT(z.size(), in.size() + in.size() / 800 + 700) << "input " << k << ", set " << d;
    }
  }
  const auto packed = [](const std::vector<unsigned char>& in, std::vector<std::uint32_t> d) {
    std::string z;
    zlib_fixed_distances(in.data(), in.size(), d, z);
    return z.size();
  };
  EXPECT_LT(packed(inputs[5], {1}), 1000u);           // 100 kB of one byte: ~390 matches of 258
  EXPECT_LT(packed(periodic, {3}), 1000u);            // period 3 at distance 3
  EXPECT_GT(packed(periodic, {2}), 10000u);           // and no matches at distance 2
  EXPECT_LT(packed(rows, {kRow}), rows.size() / 8);   // the row above
  EXPECT_GT(packed(noise, {1, 2, 3}), noise.size());  // nothing to find in noise
  // The same data always give the same stream.
  std::string a, b;
  zlib_fixed_distances(rows.data(), rows.size(), {1, kRow}, a);
  zlib_fixed_distances(rows.data(), rows.size(), {1, kRow}, b);
  EXPECT_EQ(a, b);
  std::string z;
  EXPECT_THROW(zlib_fixed_distances(rows.data(), rows.size(), {0}, z), Error);
  EXPECT_THROW(zlib_fixed_distances(rows.data(), rows.size(), {32769}, z), Error);
  EXPECT_THROW(zlib_fixed_distances(rows.data(), rows.size(), std::vector<std::uint32_t>(17, 1), z),
               Error);
}

TEST(Deflate, HuffmanCodeLengthsAreCompleteOptimalAndLimited) {
  const auto kraft = [](const std::vector<int>& len, int max_len) {
    std::uint64_t sum = 0;
    for (int l : len)
      if (l > 0) sum += std::uint64_t{1} << (max_len - l);
    return sum;
  };
  // Uniform over 256 symbols: 8 bits each.
  const std::vector<int> uniform = huffman_code_lengths(std::vector<std::uint64_t>(256, 7), 15);
  for (int l : uniform) EXPECT_EQ(l, 8);
  // Two symbols: one bit each; one symbol: one bit; none: no codes.
  EXPECT_EQ(huffman_code_lengths({5, 0, 9}, 15), (std::vector<int>{1, 0, 1}));
  EXPECT_EQ(huffman_code_lengths({0, 3}, 15), (std::vector<int>{0, 1}));
  EXPECT_EQ(huffman_code_lengths({0, 0}, 15), (std::vector<int>{0, 0}));
  // Dyadic frequencies 8:4:2:1:1 have the exact Huffman lengths 1, 2, 3, 4, 4.
  EXPECT_EQ(huffman_code_lengths({8, 4, 2, 1, 1}, 15), (std::vector<int>{1, 2, 3, 4, 4}));
  // Fibonacci frequencies make a tree 29 levels deep: limited to 15 and to 7 bits, the code
  // must stay complete (Kraft sum exactly 1), and rarer symbols never get shorter codes.
  std::vector<std::uint64_t> fib(30);
  fib[0] = fib[1] = 1;
  for (std::size_t i = 2; i < fib.size(); ++i) fib[i] = fib[i - 1] + fib[i - 2];
  for (const int max_len : {15, 7, 5}) {
    const std::vector<int> len = huffman_code_lengths(fib, max_len);
    EXPECT_EQ(kraft(len, max_len), std::uint64_t{1} << max_len) << max_len;
    for (std::size_t i = 0; i < len.size(); ++i) {
      EXPECT_GE(len[i], 1);
      EXPECT_LE(len[i], max_len);
      if (i > 0) {
        EXPECT_LE(len[i], len[i - 1]) << "symbol " << i;
      }
    }
  }
  // Random heavy-tailed histograms over 19, 30 and 286 symbols (deflate's alphabets), some
  // symbols unused: every code complete and within its limit.
  std::mt19937 gen(41);
  for (int trial = 0; trial < 300; ++trial) {
    const std::size_t n = trial % 3 == 0 ? 19 : trial % 3 == 1 ? 30 : 286;
    const int max_len = n == 19 ? 7 : 15;
    std::vector<std::uint64_t> f(n);
    const double k = std::uniform_real_distribution<double>(0.2, 4.0)(gen);
    for (std::size_t i = 0; i < n; ++i)
      f[i] = gen() % 4 == 0 ? 0 : static_cast<std::uint64_t>(std::exp2(40.0 - i / k * 0.5)) + 1;
    if (std::count_if(f.begin(), f.end(), [](std::uint64_t v) { return v > 0; }) < 2) continue;
    const std::vector<int> len = huffman_code_lengths(f, max_len);
    EXPECT_EQ(kraft(len, max_len), std::uint64_t{1} << max_len) << "trial " << trial;
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_EQ(len[i] > 0, f[i] > 0) << "trial " << trial;
      EXPECT_LE(len[i], max_len);
    }
  }
}

TEST(Exr, RoundTripIsExactForEveryCompression) {
  cv::Mat depth(7, 5, CV_32F), normals(7, 5, CV_32FC3);
  cv::randu(depth, 0.0, 100.0);
  cv::randu(normals, -1.0, 1.0);
  for (ExrCompression c :
       {ExrCompression::kNone, ExrCompression::kZip, ExrCompression::kPiz, ExrCompression::kRle}) {
    const fs::path d = temp_dir("exr_" + to_string(c));
    fs::create_directories(d);
    write_exr_atomic(d / "d.exr", depth, c);
    write_exr_atomic(d / "n.exr", normals, c);
    EXPECT_EQ(cv::norm(kitti::read_exr(d / "d.exr"), depth, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(kitti::read_exr(d / "n.exr"), normals, cv::NORM_INF), 0.0);
    fs::remove_all(d);
  }
  EXPECT_THROW(kitti::read_exr("/nonexistent/x.exr"), DataError);
}

TEST(Exr, ZipBlocksReadBackBitExactThroughOpenExrsOwnReader) {
  // The ZIP path writes its own libdeflate chunks into OpenEXRCore's file; OpenEXR's C++
  // reader (read_exr) must give back every bit, including inf, NaN and -0, over blocks of 16
  // lines and a last partial block (37 rows), and the file must be smaller than the uncompressed
  // one.
  cv::Mat depth(37, 53, CV_32F), normals(37, 53, CV_32FC3);
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x) {
      depth.at<float>(y, x) = y < 5 ? std::numeric_limits<float>::infinity()
                                    : 3.0f + 0.01f * static_cast<float>(x * x + 7 * y);
      const float nz = x < 20 ? 1.0f : 0.6f;
      normals.at<cv::Vec3f>(y, x) = {0.0f, x < 20 ? 0.0f : 0.8f, nz};
    }
  depth.at<float>(10, 10) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(11, 11) = -0.0f;
  const auto same_bits = [](const cv::Mat& a, const cv::Mat& b) {
    return a.size() == b.size() && a.type() == b.type() &&
           std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
  };
  const fs::path d = temp_dir("exr_zip_blocks");
  fs::create_directories(d);
  for (const ZlibCoder coder : {ZlibCoder::kDeflate, ZlibCoder::kHuffman, ZlibCoder::kRuns})
    for (const cv::Mat* m : {&depth, &normals}) {
      SCOPED_TRACE(::testing::Message()
                   << "coder " << static_cast<int>(coder) << " channels " << m->channels());
      const std::string zip = encode_exr_fast(*m, ExrCompression::kZip, coder);
      const std::string none = encode_exr_fast(*m, ExrCompression::kNone);
      EXPECT_LT(static_cast<double>(zip.size()), 0.9 * static_cast<double>(none.size()));
      write_exr_atomic(d / "z.exr", *m, ExrCompression::kZip, coder);
      EXPECT_TRUE(same_bits(kitti::read_exr(d / "z.exr"), *m));
    }
  fs::remove_all(d);
}
