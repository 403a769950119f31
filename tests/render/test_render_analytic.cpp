// Tests of the camera renderer against analytic answers: depth of a plane, checkerboard and
// texture corners where the camera model puts them, reused buffers and thread counts, motion
// blur, shadows and shading.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/projection.hpp"
#include "calibench/raycast/world.hpp"
#include "calibench/render/generate.hpp"
#include "calibench/render/renderer.hpp"
#include "calibench/scenes/primitives.hpp"
#include "calibench/scenes/scene_file.hpp"
#include "render_fixtures.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::render;

namespace {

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

TEST(RenderAnalytic, TextureContrastAndDetailRaiseEdgesAroundTheSameMeanAlbedo) {
  // Asphalt and foliage walls under albedo-only settings (pixel = albedo): texture contrast c
  // multiplies every grain factor's deviation from neutral, so asphalt's grey spread grows
  // about c times (to first order) around the same mean; foliage lies between two fixed
  // colours (gap and lit leaf), so there contrast steepens the steps between them. Gradient
  // energy grows with both; texture detail adds worn chippings and single leaves, the fine
  // structure that Canny finds.
  const CameraModel cam = camera_preset("half");
  const SE3 pose = camera_looking_along_x(Vec3::Zero());
  for (const std::string material : {"asphalt", "foliage"}) {
    scenes::Scene scene = wall_scene(6.0, material);
    scene.materials[0].albedo = {0.3f, 0.3f, 0.3f};  // no clipping at 255 at any contrast
    const raycast::World world(scene);
    struct Measured {
      double mean, std, gradient_energy, edge_density;
    };
    const auto measure = [&](double contrast, double detail) {
      RenderSettings s = flat_settings(1);
      s.texture_contrast = contrast;
      s.texture_detail = detail;
      const RenderOutput out = Renderer(world, s).render(cam, pose, 1, 1);
      cv::Mat grey, gx, gy, edges;
      cv::cvtColor(out.image, grey, cv::COLOR_BGR2GRAY);
      cv::Scalar mean, stddev;
      cv::meanStdDev(grey, mean, stddev);
      cv::Sobel(grey, gx, CV_64F, 1, 0, 3, 1.0 / 8.0);
      cv::Sobel(grey, gy, CV_64F, 0, 1, 3, 1.0 / 8.0);
      cv::Canny(grey, edges, 50, 150);
      return Measured{mean[0], stddev[0], cv::mean(gx.mul(gx) + gy.mul(gy))[0],
                      cv::countNonZero(edges) / static_cast<double>(grey.total())};
    };
    const Measured base = measure(1.0, 0.0), doubled = measure(2.0, 0.0);
    const Measured kitti = measure(3.0, 1.5), flat = measure(0.0, 0.0);
    EXPECT_GT(base.std, 0.5) << material;
    if (material == "asphalt")
      EXPECT_NEAR(doubled.std / base.std, 2.0, 0.5);
    else
      EXPECT_GT(doubled.std, 1.1 * base.std);
    EXPECT_NEAR(doubled.mean, base.mean, 0.1 * base.mean) << material;
    EXPECT_GT(doubled.gradient_energy, 2.0 * base.gradient_energy) << material;
    EXPECT_GT(kitti.edge_density, base.edge_density + 0.01) << material;
    EXPECT_LT(flat.std, 0.5 * base.std) << material;  // contrast 0: the grain is gone
  }
}

TEST(RenderAnalytic, RoadWearTonesTheAsphaltDownAndNothingElse) {
  // road_wear multiplies texture contrast and detail on asphalt only (issue #27): at the kitti
  // preset's contrast 3 and detail 1.5, a road wear of 0.5 gives the asphalt wall less grey
  // spread and much less gradient energy (the fine speckle that read as gravel) around about
  // the same mean; 1 is the image without it, bit for bit; foliage ignores it.
  const CameraModel cam = camera_preset("half");
  const SE3 pose = camera_looking_along_x(Vec3::Zero());
  for (const std::string material : {"asphalt", "foliage"}) {
    scenes::Scene scene = wall_scene(6.0, material);
    scene.materials[0].albedo = {0.3f, 0.3f, 0.3f};
    const raycast::World world(scene);
    const auto render = [&](double road_wear) {
      RenderSettings s = flat_settings(1);
      s.texture_contrast = 3.0;
      s.texture_detail = 1.5;
      s.road_wear = road_wear;
      cv::Mat grey;
      cv::cvtColor(Renderer(world, s).render(cam, pose, 1, 1).image, grey, cv::COLOR_BGR2GRAY);
      return grey;
    };
    const auto gradient_energy = [](const cv::Mat& grey) {
      cv::Mat gx, gy;
      cv::Sobel(grey, gx, CV_64F, 1, 0, 3, 1.0 / 8.0);
      cv::Sobel(grey, gy, CV_64F, 0, 1, 3, 1.0 / 8.0);
      return cv::mean(gx.mul(gx) + gy.mul(gy))[0];
    };
    RenderSettings unset = flat_settings(1);
    unset.texture_contrast = 3.0;
    unset.texture_detail = 1.5;
    cv::Mat without;
    cv::cvtColor(Renderer(world, unset).render(cam, pose, 1, 1).image, without, cv::COLOR_BGR2GRAY);
    const cv::Mat full = render(1.0), half = render(0.5);
    EXPECT_EQ(cv::norm(full, without, cv::NORM_INF), 0.0) << material;
    if (material == "foliage") {
      EXPECT_EQ(cv::norm(half, full, cv::NORM_INF), 0.0);
      continue;
    }
    cv::Scalar mean_full, std_full, mean_half, std_half;
    cv::meanStdDev(full, mean_full, std_full);
    cv::meanStdDev(half, mean_half, std_half);
    EXPECT_LT(std_half[0], 0.75 * std_full[0]);
    EXPECT_NEAR(mean_half[0], mean_full[0], 0.15 * mean_full[0]);
    EXPECT_LT(gradient_energy(half), 0.6 * gradient_energy(full));
  }
  RenderSettings bad;
  bad.road_wear = 4.5;
  try {
    bad.validate();
    ADD_FAILURE() << "accepted road_wear 4.5";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("'road_wear'"), std::string::npos) << e.what();
  }
}
