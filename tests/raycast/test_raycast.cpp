// Raycast: the Embree world, the LiDAR models and the sensor simulation, checked against
// analytic scenes (sphere, ground plane, wall, room) and by statistical tests with stated
// significance levels.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <numeric>

#include <opencv2/imgcodecs.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/simd.hpp"
#include "calibench/raycast/lidar.hpp"
#include "calibench/raycast/sequence.hpp"
#include "calibench/raycast/world.hpp"
#include "lidar_keys.hpp"
#include "calibench/scenes/primitives.hpp"
#include "calibench/scenes/scene_file.hpp"

namespace calibench::raycast {
namespace {

using scenes::Scene;
using scenes::SemanticClass;

constexpr double kDeg = M_PI / 180.0;

fs::path temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() /
                       ("calibench_test_raycast_" + name + "_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

Scene single_object_scene(scenes::Mesh mesh, float reflectivity = 0.5f,
                          SemanticClass cls = SemanticClass::kBuilding) {
  Scene scene;
  scenes::Material m;
  m.name = "test";
  m.reflectivity = reflectivity;
  scene.materials.push_back(m);
  scene.objects.push_back({"object", std::move(mesh), 0, cls, 3});
  return scene;
}

// Every effect off: exact geometry.
LidarSimSettings exact_settings() {
  LidarSimSettings s;
  s.range_noise = false;
  s.range_quantisation = false;
  s.intensity_quantisation = false;
  s.drop_low_intensity = false;
  s.drop_grazing = false;
  s.motion_distortion = false;
  return s;
}

SE3 at_height(double h) {
  return make_transform(Mat3(Mat3::Identity()), Vec3(0, 0, h));
}

// Two-sided p-value of a standard normal statistic.
double normal_p(double z) {
  return std::erfc(std::abs(z) / std::sqrt(2.0));
}

TEST(World, PacketsAgreeWithSingleRaysAndReportObjects) {
  Scene scene = single_object_scene(scenes::make_box({2, 2, 2}), 0.5f, SemanticClass::kCar);
  scene.objects[0].mesh.transform(make_transform(Vec3(Vec3::Zero()), Vec3(5, 0, 0)));
  const World world(scene);
  EXPECT_EQ(world.triangle_count(), 12u);
  std::vector<Ray> rays;
  Rng rng(3);
  for (int i = 0; i < 100; ++i) {
    Ray r;
    r.direction = Vec3f(1.0f, static_cast<float>(rng.uniform(-0.3, 0.3)),
                        static_cast<float>(rng.uniform(-0.3, 0.3)))
                      .normalized();
    rays.push_back(r);
  }
  std::vector<Hit> hits(rays.size());
  world.intersect(rays.data(), hits.data(), rays.size());
  std::vector<std::uint8_t> blocked(rays.size());
  world.occluded(rays.data(), blocked.data(), rays.size());
  int n_hits = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const std::optional<Hit> single = world.intersect1(rays[i]);
    ASSERT_EQ(single.has_value(), hits[i].valid());
    EXPECT_EQ(blocked[i] != 0, hits[i].valid());
    EXPECT_EQ(world.occluded1(rays[i]), hits[i].valid());
    if (!single) continue;
    ++n_hits;
    EXPECT_FLOAT_EQ(single->t, hits[i].t);
    // The front face of the box is the plane x = 4, its normal -x.
    const Vec3f p = rays[i].origin + single->t * rays[i].direction;
    EXPECT_NEAR(p.x(), 4.0f, 1e-5f);
    EXPECT_NEAR(single->normal_geometric.x(), -1.0f, 1e-6f);
    EXPECT_EQ(world.object(single->object).semantic, SemanticClass::kCar);
    EXPECT_EQ(world.object(single->object).instance, 3u);
    EXPECT_FLOAT_EQ(world.material(single->object).reflectivity, 0.5f);
  }
  EXPECT_GT(n_hits, 50);
  // A short ray stops before the box.
  Ray short_ray;
  short_ray.tfar = 3.0f;
  EXPECT_FALSE(world.intersect1(short_ray).has_value());
  EXPECT_FALSE(world.occluded1(short_ray));
}

// intersect16 / occluded16 at every width (16, halves of 8, quarters of 4) give what
// rtcIntersect16 / rtcOccluded16 give, lane by lane; the split widths leave masked-off lanes
// alone.
// Shadow rays toward one distant light, traced as 64-ray streams (or packet by packet with
// CALIBENCH_PACKETS), must agree ray by ray with single occlusion rays, at every packet width,
// for counts that end in a part stream and a part packet.
TEST(World, OccludedTowardAgreesWithSingleRays) {
  const Scene scene = scenes::load_scene(scenes::resolve_scene_path("street"));
  const World world(scene);
  const TracingThreadScope ftz;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  const Vec3f sun = Vec3f(0.4f, -0.3f, 0.6f).normalized();
  Rng rng(23);
  std::vector<Vec3f> origins(1000 + 13);
  for (Vec3f& o : origins)  // near the ground along the street, some under parked cars or trees
    o = Vec3f(static_cast<float>(rng.uniform(-60, 60)), static_cast<float>(rng.uniform(-12, 12)),
              static_cast<float>(rng.uniform(0.05, 1.5)));
  std::vector<std::uint8_t> expected(origins.size());
  std::size_t blocked = 0;
  for (std::size_t i = 0; i < origins.size(); ++i) {
    Ray ray;
    ray.origin = origins[i];
    ray.direction = sun;
    ray.tnear = 0.01f;
    expected[i] = world.occluded1(ray) ? 1 : 0;
    blocked += expected[i];
  }
  EXPECT_GT(blocked, origins.size() / 20);       // some shadow
  EXPECT_LT(blocked, origins.size() * 19 / 20);  // and some sun
  for (const bool streams : {true, false}) {
    if (!streams) {
      ASSERT_EQ(setenv("CALIBENCH_PACKETS", "1", 1), 0);
    }
    ASSERT_EQ(use_streams(), streams);
    for (const int width : {16, 8, 4}) {
      if (width == 8 && world.packet_width() < 8) continue;  // that path needs AVX
      for (const std::size_t count : {origins.size(), std::size_t{64}, std::size_t{5}}) {
        SCOPED_TRACE(::testing::Message()
                     << "streams " << streams << ", width " << width << ", count " << count);
        std::vector<std::uint8_t> got(count, 7);
        occluded_toward(world.rtc_scene(), &context, origins.data(), count, sun, 0.01f,
                        std::numeric_limits<float>::infinity(), got.data(), width);
        EXPECT_TRUE(std::equal(got.begin(), got.end(), expected.begin()));
      }
    }
    if (!streams) {
      ASSERT_EQ(unsetenv("CALIBENCH_PACKETS"), 0);
    }
  }
}

TEST(World, SixteenRayPacketsAndStreamsAtEveryWidthAgreeWithRtcIntersect16) {
  Scene scene = single_object_scene(scenes::make_sphere(1.0f, 24, 12));
  scene.objects[0].mesh.transform(make_transform(Vec3(Vec3::Zero()), Vec3(4, 0, 0)));
  scenes::Object wall{"wall", scenes::make_box({0.2f, 6.0f, 6.0f}), 0, SemanticClass::kBuilding, 4};
  wall.mesh.transform(make_transform(Vec3(Vec3::Zero()), Vec3(8, 0, 0)));
  scene.objects.push_back(std::move(wall));
  const World world(scene);
  const int native = world.packet_width();
  EXPECT_TRUE(native == 16 || native == 8 || native == 4) << native;
  EXPECT_EQ(native, native_packet_width(world.rtc_device()));

  const TracingThreadScope ftz;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  constexpr int kTrials = 40;
  Rng rng(11);
  std::vector<RTCRayHit16> base(kTrials), reference(kTrials);
  std::vector<RTCRay16> reference_shadow(kTrials);
  // Embree's 16-wide kernels load the valid masks aligned: each packet's 16 lanes start on a
  // 64-byte boundary.
  alignas(64) int valid[kTrials * 16];
  for (int trial = 0; trial < kTrials; ++trial) {
    for (int k = 0; k < 16; ++k) {
      // Trial 0 masks off the whole upper half, trial 1 all but lane 5; then random masks.
      valid[trial * 16 + k] = trial == 0   ? (k < 8 ? -1 : 0)
                              : trial == 1 ? (k == 5 ? -1 : 0)
                                           : (rng.uniform() < 0.8 ? -1 : 0);
      const Vec3f d = Vec3f(1.0f, static_cast<float>(rng.uniform(-0.45, 0.45)),
                            static_cast<float>(rng.uniform(-0.45, 0.45)))
                          .normalized();
      RTCRayHit16& b = base[static_cast<std::size_t>(trial)];
      b.ray.org_x[k] = 0.0f;
      b.ray.org_y[k] = static_cast<float>(rng.uniform(-0.2, 0.2));
      b.ray.org_z[k] = 0.0f;
      b.ray.dir_x[k] = d.x();
      b.ray.dir_y[k] = d.y();
      b.ray.dir_z[k] = d.z();
      b.ray.tnear[k] = 0.0f;
      b.ray.tfar[k] = 100.0f + static_cast<float>(k);  // marks lanes left alone
      b.ray.time[k] = 0.0f;
      b.ray.mask[k] = 0xFFFFFFFFu;
      b.ray.id[k] = static_cast<unsigned>(k);
      b.ray.flags[k] = 0;
      b.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      b.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    const auto t = static_cast<std::size_t>(trial);
    reference[t] = base[t];
    rtcIntersect16(&valid[t * 16], world.rtc_scene(), &context, &reference[t]);
    reference_shadow[t] = base[t].ray;
    rtcOccluded16(&valid[t * 16], world.rtc_scene(), &context, &reference_shadow[t]);
  }

  int compared = 0, hits = 0;
  // Lane by lane against rtcIntersect16. Embree's rtcIntersect16 on hosts without 16-wide
  // kernels ignores the mask (its emulation traces every lane with tnear <= tfar), so
  // masked-off lanes are checked only where calibench splits or streams the packet.
  auto check = [&](const RTCRayHit16& packet, int trial, bool check_masked) {
    const auto t = static_cast<std::size_t>(trial);
    for (int k = 0; k < 16; ++k) {
      SCOPED_TRACE(::testing::Message() << "lane " << k);
      if (!valid[t * 16 + k]) {
        if (!check_masked) continue;
        EXPECT_EQ(packet.ray.tfar[k], 100.0f + static_cast<float>(k));
        EXPECT_EQ(packet.hit.geomID[k], RTC_INVALID_GEOMETRY_ID);
        continue;
      }
      ++compared;
      ASSERT_EQ(packet.hit.geomID[k], reference[t].hit.geomID[k]);
      if (reference[t].hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
      ++hits;
      EXPECT_EQ(packet.hit.primID[k], reference[t].hit.primID[k]);
      EXPECT_NEAR(packet.ray.tfar[k], reference[t].ray.tfar[k], 1e-5f);
      EXPECT_NEAR(packet.hit.u[k], reference[t].hit.u[k], 1e-4f);
      EXPECT_NEAR(packet.hit.v[k], reference[t].hit.v[k], 1e-4f);
      EXPECT_NEAR(packet.hit.Ng_x[k], reference[t].hit.Ng_x[k], 1e-5f);
      EXPECT_NEAR(packet.hit.Ng_y[k], reference[t].hit.Ng_y[k], 1e-5f);
      EXPECT_NEAR(packet.hit.Ng_z[k], reference[t].hit.Ng_z[k], 1e-5f);
    }
  };
  for (const int width : {16, 8, 4}) {
    if (width == 8 && native < 8) continue;  // the 8-wide path uses AVX, as Embree's 8-wide kernels
    SCOPED_TRACE(::testing::Message() << "width " << width);
    for (int trial = 0; trial < kTrials; ++trial) {
      SCOPED_TRACE(::testing::Message() << "trial " << trial);
      const auto t = static_cast<std::size_t>(trial);
      alignas(64) RTCRayHit16 packet = base[t];
      intersect16(&valid[t * 16], world.rtc_scene(), &context, packet, width);
      check(packet, trial, width < 16);
      alignas(64) RTCRay16 shadow = base[t].ray;
      occluded16(&valid[t * 16], world.rtc_scene(), &context, shadow, width);
      for (int k = 0; k < 16; ++k) {
        if (valid[t * 16 + k]) {
          EXPECT_EQ(shadow.tfar[k] < 0.0f, reference_shadow[t].tfar[k] < 0.0f) << k;
        } else if (width < 16) {
          EXPECT_EQ(shadow.tfar[k], 100.0f + static_cast<float>(k)) << k;
        }
      }
    }
    // Groups of 1 to kStreamPackets packets as one stream: every lane as rtcIntersect16 gives
    // it, masked-off lanes left alone.
    for (int first = 0, count = 1; first + count <= kTrials;
         first += count, count = count % kStreamPackets + 1) {
      SCOPED_TRACE(::testing::Message() << "stream of " << count << " from trial " << first);
      alignas(64) RTCRayHit16 group[kStreamPackets];
      for (int p = 0; p < count; ++p) group[p] = base[static_cast<std::size_t>(first + p)];
      intersect16_stream(&valid[static_cast<std::size_t>(first) * 16], world.rtc_scene(), &context,
                         group, count, width);
      for (int p = 0; p < count; ++p) check(group[p], first + p, true);
    }
  }
  EXPECT_GT(compared, 3000);
  EXPECT_GT(hits, 1800);  // most rays hit the sphere or the wall behind it
  EXPECT_THROW(intersect16_stream(valid, world.rtc_scene(), &context, base.data(),
                                  kStreamPackets + 1, native),
               Error);
  // An unaligned mask is refused on every host (it crashes Embree's 16-wide kernels).
  EXPECT_THROW(intersect16(valid + 1, world.rtc_scene(), &context, base[0], native), Error);
  EXPECT_THROW(occluded16(valid + 1, world.rtc_scene(), &context, reference_shadow[0], native),
               Error);
  EXPECT_THROW(intersect16_stream(valid + 1, world.rtc_scene(), &context, base.data(), 1, native),
               Error);
}

TEST(LidarModels, PresetsAndUserTables) {
  const std::map<std::string, std::size_t> lasers{
      {"hdl64e", 64}, {"vlp16", 16}, {"hdl32e", 32}, {"os128", 128}};
  for (const auto& [name, n] : lasers) {
    const auto model = make_lidar(name);
    EXPECT_EQ(model->laser_count(), n) << name;
    EXPECT_NEAR(model->sweep_period_s(), 0.1, 1e-12);
  }
  const auto hdl = make_lidar("hdl64e");
  EXPECT_EQ(hdl->firings_per_sweep(), 2083u);
  EXPECT_NEAR(hdl->elevation_rad(0) / kDeg, -7.158, 1e-9);
  EXPECT_NEAR(hdl->elevation_rad(31) / kDeg, -0.022, 1e-9);
  EXPECT_NEAR(hdl->elevation_rad(38) / kDeg, -24.711, 1e-9);
  EXPECT_NEAR(hdl->max_range_m(), 120.0, 1e-12);
  // Head azimuth: behind at the start, forward at mid-sweep, clockwise.
  const auto* spinning = dynamic_cast<const SpinningLidar*>(hdl.get());
  ASSERT_NE(spinning, nullptr);
  EXPECT_NEAR(spinning->head_azimuth_rad(0), M_PI, 1e-12);
  const BeamRay r = hdl->ray(6, 1000);  // laser 6 has no azimuth offset
  EXPECT_NEAR(std::atan2(r.direction.y(), r.direction.x()), M_PI - 2 * M_PI * 1000 / 2083, 1e-9);
  EXPECT_NEAR(r.time_s, 1000 / 2083.0 * 0.1, 1e-12);

  const fs::path dir = temp_dir("beams");
  std::ofstream(dir / "mine.yaml") << "name: mine\nfirings_per_revolution: 360\nlasers:\n"
                                      "  - [-10, 0]\n  - [0, 1.5, 0.02, 0.1]\n";
  const auto mine = make_lidar((dir / "mine.yaml").string());
  EXPECT_EQ(mine->laser_count(), 2u);
  EXPECT_EQ(mine->firings_per_sweep(), 360u);
  EXPECT_NEAR(mine->ray(1, 0).origin.z(), 0.1, 1e-12);
  std::ofstream(dir / "bad.yaml") << "name: bad\nlasers:\n  - [-10, 0]\nspin: 10\n";
  try {
    make_lidar((dir / "bad.yaml").string());
    ADD_FAILURE() << "no error for an unknown key";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.yaml:4: 'spin': unknown key"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(make_lidar("hdl65e"), ConfigError);
  fs::remove_all(dir);
}

// A sensor at the centre of a sphere: every ray returns r within the noise.
TEST(LidarSim, SphereGivesRadiusOnEveryRay) {
  const float radius = 20.0f;
  const Scene scene = single_object_scene(scenes::make_sphere(radius, 256, 128), 0.5f);
  const World world(scene);
  const auto model = make_lidar("hdl64e");
  const auto trajectory = scenes::Trajectory::stationary(SE3::Identity());
  LidarSimSettings s = exact_settings();
  s.range_noise = true;  // sigma 2 cm
  const LidarSimulator sim(world, *model, trajectory, SE3::Identity(), s);
  const SweepResult sweep = sim.simulate(0.0, 1);
  ASSERT_EQ(sweep.cloud.size(), model->rays_per_sweep());  // no ray lost
  // Facets lie inside the sphere by at most r (1 - cos(pi / 256)).
  const double facet = radius * (1.0 - std::pow(std::cos(M_PI / 256), 2)) + 1e-4;
  double sum = 0.0, sum2 = 0.0;
  for (std::size_t i = 0; i < sweep.cloud.size(); ++i) {
    const auto& p = sweep.cloud.points[i];
    const double range = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
    ASSERT_NEAR(sweep.cloud.range_true[i], radius, facet);
    ASSERT_NEAR(range, radius, facet + 6.0 * 0.02);  // 6 sigma: P(exceed) ~ 2e-9 per ray
    const double e = range - sweep.cloud.range_true[i];
    sum += e;
    sum2 += e * e;
    EXPECT_EQ(sweep.cloud.label[i], static_cast<std::uint16_t>(SemanticClass::kBuilding));
    EXPECT_EQ(sweep.cloud.instance[i], 3u);
  }
  const double n = static_cast<double>(sweep.cloud.size());
  EXPECT_NEAR(sum / n, 0.0, 4.0 * 0.02 / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.02, 0.02 * 0.02);
}

// A flat ground and a sensor at height h: laser l's ring has radius h / tan(-elevation).
TEST(LidarSim, GroundPlaneRingRadii) {
  const double h = 1.73;
  const Scene scene =
      single_object_scene(scenes::make_plane(400.0f, 400.0f), 0.3f, SemanticClass::kRoad);
  const World world(scene);
  const auto model = make_lidar("hdl64e");
  const auto trajectory = scenes::Trajectory::stationary(SE3::Identity());
  const LidarSimulator sim(world, *model, trajectory, at_height(h), exact_settings());
  const SweepResult sweep = sim.simulate(0.0, 1);
  std::map<int, std::vector<double>> radii;
  for (std::size_t i = 0; i < sweep.cloud.size(); ++i) {
    const auto& p = sweep.cloud.points[i];
    radii[sweep.laser[i]].push_back(std::hypot(p.x, p.y));
    ASSERT_NEAR(p.z, -h, 1e-4);
  }
  int rings = 0;
  for (std::size_t l = 0; l < model->laser_count(); ++l) {
    const double el = model->elevation_rad(l);
    const double expected = el < 0 ? h / std::tan(-el) : 1e9;
    const auto& r = radii[static_cast<int>(l)];
    if (expected > model->max_range_m()) {  // beyond the maximum range: no returns
      EXPECT_TRUE(r.empty()) << "laser " << l;
      continue;
    }
    ASSERT_EQ(r.size(), model->firings_per_sweep()) << "laser " << l;
    for (double x : r) ASSERT_NEAR(x, expected, 1e-5 * expected + 1e-4) << "laser " << l;
    ++rings;
  }
  EXPECT_GE(rings, 55);
}

TEST(LidarSim, WallAtKnownDistance) {
  const double d = 12.5;
  scenes::Mesh wall = scenes::make_box({1.0f, 200.0f, 200.0f});
  wall.transform(make_transform(Vec3(Vec3::Zero()), Vec3(d + 0.5, 0, 0)));
  const Scene scene1 = single_object_scene(std::move(wall));
  const World world(scene1);
  const auto model = make_lidar("vlp16");
  const auto trajectory = scenes::Trajectory::stationary(SE3::Identity());
  const LidarSimulator sim(world, *model, trajectory, SE3::Identity(), exact_settings());
  const SweepResult sweep = sim.simulate(0.0, 1);
  // Every ray that reaches the wall within the maximum range hits it; the others see nothing.
  std::size_t forward = 0;
  for (std::size_t l = 0; l < model->laser_count(); ++l)
    for (std::size_t f = 0; f < model->firings_per_sweep(); ++f)
      if (model->ray(l, f).direction.x() * model->max_range_m() > d) ++forward;
  EXPECT_NEAR(static_cast<double>(sweep.cloud.size()), static_cast<double>(forward), 16.0);
  for (const auto& p : sweep.cloud.points) ASSERT_NEAR(p.x, d, 1e-4);
}

// Shadows: a box between the sensor and a wall leaves no return on the wall inside its
// geometric shadow (the central projection of its front face from the sensor onto the wall),
// every ray into that cone returns from the box's front face, and the wall returns all around
// the shadow.
TEST(LidarSim, OccluderCastsItsGeometricShadowOnAWall) {
  const double D = 20.0;                      // the wall's face, x = D
  const double x0 = 8.0, hy = 1.0, hz = 1.0;  // the box: front face x = x0, |y|, |z| <= h
  // 400 m wide and high: every ray with x > 0 that reaches x = D within 120 m hits it.
  scenes::Mesh wall = scenes::make_box({1.0f, 400.0f, 400.0f});
  wall.transform(make_transform(Vec3(Vec3::Zero()), Vec3(D + 0.5, 0, 0)));
  Scene scene = single_object_scene(std::move(wall), 0.5f, SemanticClass::kBuilding);  // id 3
  scenes::Mesh box = scenes::make_box({1.0f, float(2 * hy), float(2 * hz)});
  box.transform(make_transform(Vec3(Vec3::Zero()), Vec3(x0 + 0.5, 0, 0)));
  scene.objects.push_back({"box", std::move(box), 0, SemanticClass::kCar, 7});
  const World world(scene);
  const auto model = make_lidar("hdl64e");  // +2 to -24.8 deg: the shadow's lower half is seen
  const auto trajectory = scenes::Trajectory::stationary(SE3::Identity());
  const SweepResult sweep =
      LidarSimulator(world, *model, trajectory, SE3::Identity(), exact_settings()).simulate(0, 1);

  // A direction (1, a, b) per metre of x meets the front face iff |a| <= hy/x0, |b| <= hz/x0.
  const double ay = hy / x0, bz = hz / x0, eps = 1e-4;
  std::size_t cone_rays = 0;
  for (std::size_t l = 0; l < model->laser_count(); ++l)
    for (std::size_t f = 0; f < model->firings_per_sweep(); ++f) {
      const Vec3 d = model->ray(l, f).direction;
      if (d.x() > 0 && std::abs(d.y() / d.x()) < ay && std::abs(d.z() / d.x()) < bz) ++cone_rays;
    }
  ASSERT_GT(cone_rays, 500u);
  std::size_t on_box = 0, left = 0, right = 0, below = 0;
  for (std::size_t i = 0; i < sweep.cloud.size(); ++i) {
    const auto& p = sweep.cloud.points[i];
    const double a = p.y / p.x, b = p.z / p.x;
    if (sweep.cloud.instance[i] == 7) {
      ++on_box;
      ASSERT_NEAR(p.x, x0, 1e-4);  // only the front face is visible from the sensor
      ASSERT_LE(std::abs(a), ay + eps);
      ASSERT_LE(std::abs(b), bz + eps);
      continue;
    }
    ASSERT_EQ(sweep.cloud.instance[i], 3u);
    ASSERT_NEAR(p.x, D, 1e-4);
    // On the wall the shadow is |y| <= hy D / x0 = 2.5 m, |z| <= hz D / x0 = 2.5 m.
    ASSERT_FALSE(std::abs(a) < ay - eps && std::abs(b) < bz - eps)
        << "a wall return inside the shadow at y " << p.y << ", z " << p.z;
    // Returns right around the shadow: within 1 m of its edges.
    const double ys = hy * D / x0, zs = hz * D / x0;
    if (std::abs(p.z) < zs && p.y > ys && p.y < ys + 1.0) ++left;
    if (std::abs(p.z) < zs && p.y < -ys && p.y > -ys - 1.0) ++right;
    if (std::abs(p.y) < ys && p.z < -zs && p.z > -zs - 1.0) ++below;
  }
  // Every ray into the cone returned from the box (boundary rays may go either way).
  EXPECT_NEAR(static_cast<double>(on_box), static_cast<double>(cone_rays), 8.0);
  EXPECT_GT(left, 100u);
  EXPECT_GT(right, 100u);
  EXPECT_GT(below, 100u);
  // And every other ray towards the wall reached it: nothing else is lost.
  std::size_t forward = 0;
  for (std::size_t l = 0; l < model->laser_count(); ++l)
    for (std::size_t f = 0; f < model->firings_per_sweep(); ++f)
      if (model->ray(l, f).direction.x() * model->max_range_m() > D) ++forward;
  EXPECT_NEAR(static_cast<double>(sweep.cloud.size()), static_cast<double>(forward), 16.0);
}

// Recover the 64 elevations from the points alone (cluster atan2(z, r_xy)) and compare them to
// the table of SENSORS.md.
TEST(LidarSim, Hdl64eElevationsRecovered) {
  const Scene scene2 = single_object_scene(scenes::make_sphere(30.0f, 128, 64));
  const World world(scene2);
  const auto model = make_lidar("hdl64e");
  const auto trajectory = scenes::Trajectory::stationary(SE3::Identity());
  const LidarSimulator sim(world, *model, trajectory, SE3::Identity(), LidarSimSettings{});
  const SweepResult sweep = sim.simulate(0.0, 9);
  std::vector<double> el;
  for (const auto& p : sweep.cloud.points)
    el.push_back(std::atan2(p.z, std::hypot(p.x, p.y)) / kDeg);
  std::sort(el.begin(), el.end());
  std::vector<double> centres;
  std::size_t start = 0;
  for (std::size_t i = 1; i <= el.size(); ++i)
    if (i == el.size() || el[i] - el[i - 1] > 0.1) {
      if (i - start > 100) centres.push_back(el[start + (i - start) / 2]);
      start = i;
    }
  const double table[64] = {-7.158,  -6.818,  0.318,   0.658,   -6.478,  -6.138,  -8.521,  -8.180,
                            -5.798,  -5.458,  -7.839,  -7.499,  -3.080,  -2.741,  -5.118,  -4.778,
                            -2.401,  -2.061,  -4.439,  -4.099,  -1.722,  -1.382,  -3.759,  -3.420,
                            0.999,   1.339,   -1.042,  -0.702,  1.680,   2.021,   -0.362,  -0.022,
                            -22.738, -22.226, -11.514, -11.002, -21.715, -21.204, -24.711, -24.276,
                            -20.693, -20.183, -23.763, -23.250, -16.615, -16.106, -19.673, -19.163,
                            -15.596, -15.087, -18.558, -18.144, -14.577, -14.067, -17.634, -17.125,
                            -10.490, -9.977,  -13.557, -13.047, -9.464,  -8.950,  -12.536, -12.025};
  std::vector<double> expected(table, table + 64);
  std::sort(expected.begin(), expected.end());
  ASSERT_EQ(centres.size(), 64u);
  for (std::size_t i = 0; i < 64; ++i) EXPECT_NEAR(centres[i], expected[i], 0.002) << i;
}

// Range noise: mean, variance and shape against N(0, sigma^2). Each test at alpha = 1e-3.
TEST(LidarSim, RangeNoiseMatchesItsSettings) {
  const Scene scene3 = single_object_scene(scenes::make_sphere(15.0f, 64, 32));
  const World world(scene3);
  const auto model = make_lidar("hdl64e");
  const auto trajectory = scenes::Trajectory::stationary(SE3::Identity());
  LidarSimSettings s = exact_settings();
  s.range_noise = true;
  s.range_noise_sigma_m = 0.05;
  const LidarSimulator sim(world, *model, trajectory, SE3::Identity(), s);
  const SweepResult sweep = sim.simulate(0.0, 2024);
  std::vector<double> e;
  for (std::size_t i = 0; i < sweep.cloud.size(); ++i) {
    const auto& p = sweep.cloud.points[i];
    e.push_back(std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z) -
                sweep.cloud.range_true[i]);
  }
  const double n = static_cast<double>(e.size());
  const double mean = std::accumulate(e.begin(), e.end(), 0.0) / n;
  double ss = 0.0;
  for (double x : e) ss += (x - mean) * (x - mean);
  const double var = ss / (n - 1);
  const double sigma2 = s.range_noise_sigma_m * s.range_noise_sigma_m;
  EXPECT_GT(normal_p(mean / (s.range_noise_sigma_m / std::sqrt(n))), 1e-3) << "mean " << mean;
  // (n-1) s^2 / sigma^2 ~ chi2(n-1) ~ N(n-1, 2(n-1)) for large n.
  EXPECT_GT(normal_p(((n - 1) * var / sigma2 - (n - 1)) / std::sqrt(2 * (n - 1))), 1e-3)
      << "var " << var;
  // Kolmogorov-Smirnov against the normal CDF: critical D at alpha = 1e-3 is 1.95 / sqrt(n).
  std::sort(e.begin(), e.end());
  double d = 0.0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    const double F = 0.5 * std::erfc(-e[i] / (s.range_noise_sigma_m * std::sqrt(2.0)));
    d = std::max({d, F - i / n, (i + 1) / n - F});
  }
  EXPECT_LT(d, 1.95 / std::sqrt(n));

  // Quantisation: every range is a multiple of the 2 mm resolution.
  s.range_noise = false;
  s.range_quantisation = true;
  const LidarSimulator quantised(world, *model, trajectory, SE3::Identity(), s);
  const SweepResult q = quantised.simulate(0.0, 1);
  for (const auto& p : q.cloud.points) {
    const double range = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
    ASSERT_NEAR(range / 0.002, std::round(range / 0.002), 5e-3);  // float32 coordinates
  }
}

// Drops: binomial counts against their probabilities (two-sided, alpha = 1e-3 each).
TEST(LidarSim, DropStatisticsMatchTheirSettings) {
  const double r = 15.0;
  const float reflectivity = 0.03f;
  const Scene scene4 =
      single_object_scene(scenes::make_sphere(static_cast<float>(r), 128, 64), reflectivity);
  const World world(scene4);
  const auto model = make_lidar("hdl64e");
  const auto trajectory = scenes::Trajectory::stationary(SE3::Identity());
  const double n = static_cast<double>(model->rays_per_sweep());
  auto binomial_p = [&](double count, double trials, double p) {
    return normal_p((count - trials * p) / std::sqrt(trials * p * (1 - p)));
  };
  {  // Random drop.
    LidarSimSettings s = exact_settings();
    s.drop_random_probability = 0.3;
    const SweepResult sweep =
        LidarSimulator(world, *model, trajectory, SE3::Identity(), s).simulate(0.0, 5);
    EXPECT_EQ(sweep.dropped_random + sweep.cloud.size(), model->rays_per_sweep());
    EXPECT_GT(binomial_p(static_cast<double>(sweep.dropped_random), n, 0.3), 1e-3);
  }
  {  // Low intensity (CARLA's rule). Normal incidence: I = rho exp(-alpha r) < l.
    LidarSimSettings s = exact_settings();
    s.drop_low_intensity = true;
    const SweepResult sweep =
        LidarSimulator(world, *model, trajectory, SE3::Identity(), s).simulate(0.0, 6);
    const double I = reflectivity * std::exp(-s.intensity_attenuation_per_m * r);
    ASSERT_LT(I, s.drop_low_intensity_limit);
    const double keep =
        s.drop_low_intensity_zero / s.drop_low_intensity_limit * I + 1 - s.drop_low_intensity_zero;
    EXPECT_GT(binomial_p(static_cast<double>(sweep.cloud.size()), n, keep), 1e-3)
        << sweep.cloud.size() << " kept of " << n << ", expected " << keep * n;
    for (const auto& p : sweep.cloud.points) ASSERT_NEAR(p.intensity, I, 1e-4);
  }
  {  // Grazing: on a ground plane, lasers within 90 deg - max_incidence of the horizon drop.
    const Scene scene5 = single_object_scene(scenes::make_plane(400.0f, 400.0f));
    const World ground(scene5);
    LidarSimSettings s = exact_settings();
    s.drop_grazing = true;
    const SweepResult sweep =
        LidarSimulator(ground, *model, trajectory, at_height(1.73), s).simulate(0.0, 7);
    std::vector<std::size_t> per_laser(64, 0);
    for (auto l : sweep.laser) ++per_laser[l];
    for (std::size_t l = 0; l < 64; ++l) {
      const double el = -model->elevation_rad(l) / kDeg;
      const double limit = 90.0 - s.max_incidence_rad / kDeg;  // 2 deg by default
      if (el < limit - 0.05) {
        EXPECT_EQ(per_laser[l], 0u) << l;
      } else if (el > limit + 0.05 && 1.73 / std::tan(el * kDeg) < 120.0) {
        EXPECT_EQ(per_laser[l], model->firings_per_sweep()) << l;
      }
    }
    EXPECT_GT(sweep.dropped_grazing, 0u);
  }
}

// The room for the motion test: inside a 60 x 40 x 12 m box, so every ray hits a wall.
Scene room() {
  scenes::Mesh box = scenes::make_box({60.0f, 40.0f, 12.0f});
  box.transform(make_transform(Vec3(Vec3::Zero()), Vec3(0, 0, 4)));
  return single_object_scene(std::move(box));
}

double distance_to_room(const Vec3& p) {
  return std::min({std::abs(std::abs(p.x()) - 30.0), std::abs(std::abs(p.y()) - 20.0),
                   std::abs(p.z() + 2.0), std::abs(p.z() - 10.0)});
}

// A car at 15 m/s: the raw sweep is distorted; de-skewing it with the known poses (each point
// moved into the reference frame by the pose at its timestamp) recovers the static geometry.
TEST(LidarSim, MotionDistortionAndDeskew) {
  const Scene scene = room();
  const World world(scene);
  const auto model = make_lidar("hdl64e");
  const auto trajectory = scenes::Trajectory::from_spline({{-10, 0, 0}, {10, 0, 0}}, 15.0);
  LidarSimSettings s = exact_settings();
  s.motion_distortion = true;
  const SE3 T_vl = at_height(1.73);
  const SweepResult raw = LidarSimulator(world, *model, trajectory, T_vl, s).simulate(0.3, 4);
  s.deskew = true;
  const SweepResult deskewed = LidarSimulator(world, *model, trajectory, T_vl, s).simulate(0.3, 4);
  s.motion_distortion = false;
  s.deskew = false;
  const SweepResult still = LidarSimulator(world, *model, trajectory, T_vl, s).simulate(0.3, 4);
  ASSERT_EQ(raw.cloud.size(), deskewed.cloud.size());
  const SE3& T_ref = raw.T_world_lidar_reference;
  EXPECT_NEAR(raw.reference_time_s, 0.35, 1e-12);  // head forward at mid-sweep
  EXPECT_NEAR(T_ref.translation().x(), -10.0 + 15.0 * 0.35, 1e-6);
  double max_raw = 0.0, max_fixed = 0.0, max_still = 0.0, max_diff = 0.0;
  for (std::size_t i = 0; i < raw.cloud.size(); ++i) {
    const auto& p = raw.cloud.points[i];
    const Vec3 p_sensor(p.x, p.y, p.z);
    const SE3 T_firing = trajectory.pose_at(raw.start_time_s + raw.cloud.time[i]) * T_vl;
    const Vec3 fixed = T_ref.inverse() * (T_firing * p_sensor);
    max_raw = std::max(max_raw, distance_to_room(T_ref * p_sensor));  // taken as if static
    max_fixed = std::max(max_fixed, distance_to_room(T_ref * fixed));
    const auto& q = deskewed.cloud.points[i];
    max_diff = std::max(max_diff, (fixed - Vec3(q.x, q.y, q.z)).norm());
  }
  for (const auto& p : still.cloud.points)
    max_still = std::max(max_still, distance_to_room(T_ref * Vec3(p.x, p.y, p.z)));
  EXPECT_GT(max_raw, 0.5);     // the car moves 1.5 m during the sweep
  EXPECT_LT(max_fixed, 2e-3);  // float32 points and interpolated poses
  EXPECT_LT(max_still, 1e-3);
  EXPECT_LT(max_diff, 2e-3);  // the simulator's deskew switch agrees
}

// Beam divergence: sub-rays on the footprint edge make thin objects catch more beams, and the
// nearest sub-ray return wins, so no range grows.
TEST(LidarSim, BeamDivergenceSubRays) {
  Scene scene = room();
  scenes::Mesh pole = scenes::make_cylinder(0.02f, 6.0f, 16);
  pole.transform(make_transform(Vec3(Vec3::Zero()), Vec3(8.0, 0.0, -2.0)));
  scene.objects.push_back({"pole", std::move(pole), 0, SemanticClass::kPole, 9});
  const World world(scene);
  const auto model = make_lidar("vlp16");  // 3 mrad divergence: 2.4 cm footprint at 8 m
  const auto trajectory = scenes::Trajectory::stationary(SE3::Identity());
  LidarSimSettings s = exact_settings();
  const SweepResult one =
      LidarSimulator(world, *model, trajectory, SE3::Identity(), s).simulate(0.0, 1);
  s.sub_rays = 9;
  const SweepResult nine =
      LidarSimulator(world, *model, trajectory, SE3::Identity(), s).simulate(0.0, 1);
  ASSERT_EQ(one.cloud.size(), model->rays_per_sweep());  // inside the room every ray returns
  ASSERT_EQ(nine.cloud.size(), one.cloud.size());
  std::size_t pole_one = 0, pole_nine = 0;
  for (std::size_t i = 0; i < one.cloud.size(); ++i) {
    ASSERT_LE(nine.cloud.range_true[i], one.cloud.range_true[i] + 1e-4f);
    pole_one += one.cloud.instance[i] == 9;
    pole_nine += nine.cloud.instance[i] == 9;
  }
  EXPECT_GT(pole_one, 0u);
  // The 4 cm pole widens by the 2.4 cm footprint: about 1.6x as many beams see it.
  EXPECT_GT(static_cast<double>(pole_nine), 1.2 * static_cast<double>(pole_one));
}

std::string read_bytes(const fs::path& p) {
  return read_file(p);
}

TEST(LidarSim, ByteIdenticalWhateverTheThreadCount) {
  const Scene scene = scenes::load_scene(scenes::resolve_scene_path("street"));
  const World world(scene);
  const auto model = make_lidar("hdl64e");
  const fs::path dir = temp_dir("determinism");
  std::vector<std::string> bins, labels;
  for (int threads : {1, 2, 3}) {
    LidarSimSettings s;
    s.threads = threads;
    s.drop_random_probability = 0.05;
    const LidarSimulator sim(world, *model, scene.trajectory, scene.rig.T_vehicle_lidar, s);
    const SweepResult sweep = sim.simulate(1.0, 77);
    const fs::path bin = dir / ("t" + std::to_string(threads) + ".bin");
    const fs::path lab = dir / ("t" + std::to_string(threads) + "_labels.bin");
    kitti::write_velodyne_bin(bin, sweep.cloud);
    kitti::write_velodyne_labels(lab, sweep.cloud);
    bins.push_back(read_bytes(bin));
    labels.push_back(read_bytes(lab));
  }
  EXPECT_GT(bins[0].size(), 16u * 50000u);
  EXPECT_EQ(bins[0], bins[1]);
  EXPECT_EQ(bins[0], bins[2]);
  EXPECT_EQ(labels[0], labels[1]);
  EXPECT_EQ(labels[0], labels[2]);
  // Another seed gives other noise.
  const LidarSimulator sim(world, *model, scene.trajectory, scene.rig.T_vehicle_lidar, {});
  const SweepResult other = sim.simulate(1.0, 78);
  kitti::write_velodyne_bin(dir / "other.bin", other.cloud);
  EXPECT_NE(read_bytes(dir / "other.bin"), bins[0]);
  fs::remove_all(dir);
}

TEST(LidarSim, SimulatorWithOtherSettingsSharesTablesAndMatchesAFreshOne) {
  const Scene scene = scenes::load_scene(scenes::resolve_scene_path("street"));
  const World world(scene);
  const auto model = make_lidar("vlp16");
  const LidarSimulator base(world, *model, scene.trajectory, scene.rig.T_vehicle_lidar, {});
  LidarSimSettings s;
  s.deskew = true;
  s.range_noise_sigma_m = 0.05;
  s.threads = 2;
  const LidarSimulator shared(base, s);
  const LidarSimulator fresh(world, *model, scene.trajectory, scene.rig.T_vehicle_lidar, s);
  EXPECT_EQ(shared.settings().range_noise_sigma_m, 0.05);
  const SweepResult a = shared.simulate(1.5, 5), b = fresh.simulate(1.5, 5);
  const SweepResult c = base.simulate(1.5, 5);
  ASSERT_GT(a.cloud.size(), 1000u);
  ASSERT_EQ(a.cloud.size(), b.cloud.size());
  EXPECT_EQ(std::memcmp(a.cloud.points.data(), b.cloud.points.data(),
                        a.cloud.size() * sizeof(a.cloud.points[0])),
            0);
  EXPECT_EQ(a.cloud.range_true, b.cloud.range_true);
  // The settings are its own: the base's sweep (2 cm noise, raw scan) differs.
  EXPECT_FALSE(c.cloud.size() == a.cloud.size() &&
               std::memcmp(c.cloud.points.data(), a.cloud.points.data(),
                           a.cloud.size() * sizeof(a.cloud.points[0])) == 0);
  s.sub_rays = 0;
  EXPECT_THROW(LidarSimulator(base, s), ConfigError);
}

// The street sweep has KITTI-like intensity contrast: bright retro-reflective paint and signs
// on dark asphalt; some rays miss (sky) or drop.
TEST(LidarSim, StreetSweepHasIntensityContrast) {
  const Scene scene = scenes::load_scene(scenes::resolve_scene_path("street"));
  const World world(scene);
  const auto model = make_lidar("hdl64e");
  const LidarSimulator sim(world, *model, scene.trajectory, scene.rig.T_vehicle_lidar, {});
  const SweepResult sweep = sim.simulate(2.0, 1);
  std::map<std::uint16_t, std::pair<double, std::size_t>> by_class;
  for (std::size_t i = 0; i < sweep.cloud.size(); ++i) {
    auto& [sum, count] = by_class[sweep.cloud.label[i]];
    sum += sweep.cloud.points[i].intensity;
    ++count;
  }
  auto mean = [&](SemanticClass c) {
    const auto& [sum, count] = by_class[static_cast<std::uint16_t>(c)];
    return count ? sum / static_cast<double>(count) : -1.0;
  };
  EXPECT_GT(by_class[static_cast<std::uint16_t>(SemanticClass::kLaneMarking)].second, 200u);
  EXPECT_GT(by_class[static_cast<std::uint16_t>(SemanticClass::kTrafficSign)].second, 10u);
  EXPECT_GT(mean(SemanticClass::kLaneMarking), 0.4);  // retro-reflective paint, as in KITTI
  EXPECT_GT(mean(SemanticClass::kTrafficSign), 0.4);
  EXPECT_LT(mean(SemanticClass::kRoad), 0.1);
  EXPECT_LT(mean(SemanticClass::kBuilding), 0.4);
  EXPECT_GT(sweep.cloud.size(), 80000u);
  EXPECT_LT(sweep.cloud.size(), model->rays_per_sweep());
}

template <class V>
std::string bytes_of(const V& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(v[0]));
}

/// Two sweeps of the same rays: every byte of every channel, and every count, must agree.
void expect_same_sweep(const SweepResult& a, const SweepResult& b) {
  ASSERT_EQ(a.cloud.size(), b.cloud.size());
  EXPECT_GT(a.cloud.size(), 20000u);
  EXPECT_TRUE(bytes_of(a.cloud.points) == bytes_of(b.cloud.points));
  EXPECT_TRUE(bytes_of(a.cloud.label) == bytes_of(b.cloud.label));
  EXPECT_TRUE(bytes_of(a.cloud.instance) == bytes_of(b.cloud.instance));
  EXPECT_TRUE(bytes_of(a.cloud.range_true) == bytes_of(b.cloud.range_true));
  EXPECT_TRUE(bytes_of(a.cloud.time) == bytes_of(b.cloud.time));
  EXPECT_TRUE(bytes_of(a.laser) == bytes_of(b.laser));
  EXPECT_EQ(a.dropped_low_intensity, b.dropped_low_intensity);
  EXPECT_EQ(a.dropped_grazing, b.dropped_grazing);
  EXPECT_EQ(a.dropped_random, b.dropped_random);
  EXPECT_EQ(a.beyond_range, b.beyond_range);
}

// The sensor model's random draws run eight lanes at a time where the CPU has AVX2;
// CALIBENCH_NO_AVX2 selects the scalar loop. On the street, with the default effects, with
// drops that fire often (low intensity, grazing incidence), with the random drop (which takes
// the scalar loop either way) and without noise: every byte of every channel must agree.
TEST(LidarSim, Avx2AndScalarDrawsGiveTheSameBytes) {
  if (!use_avx2()) GTEST_SKIP() << "no AVX2 on this CPU: one path only";
  const Scene scene = scenes::load_scene(scenes::resolve_scene_path("street"));
  const World world(scene);
  const auto model = make_lidar("hdl64e");
  std::vector<LidarSimSettings> variants(4);
  variants[1].drop_low_intensity_limit = 0.3;
  variants[1].drop_low_intensity_zero = 0.9;
  variants[1].max_incidence_rad = 60.0 * kDeg;
  variants[2].drop_random_probability = 0.1;
  variants[3].range_noise = false;
  for (std::size_t i = 0; i < variants.size(); ++i) {
    SCOPED_TRACE(::testing::Message() << "variant " << i);
    const LidarSimulator sim(world, *model, scene.trajectory, scene.rig.T_vehicle_lidar,
                             variants[i]);
    const SweepResult fast = sim.simulate(2.0, 5 + i);
    ASSERT_EQ(setenv("CALIBENCH_NO_AVX2", "1", 1), 0);
    const SweepResult scalar = sim.simulate(2.0, 5 + i);
    ASSERT_EQ(unsetenv("CALIBENCH_NO_AVX2"), 0);
    expect_same_sweep(fast, scalar);
    if (i == 1) {  // the drops this variant makes frequent did fire
      EXPECT_GT(fast.dropped_low_intensity, 1000u);
      EXPECT_GT(fast.dropped_grazing, 1000u);
    }
  }
}

// The simulator traces four packets at a time as one coherent stream (rtcIntersectNM);
// CALIBENCH_PACKETS traces them packet by packet. Embree's stream and packet kernels
// must find the same hits: every byte agrees, for the HDL-64E with the default effects (motion
// distortion included), with beam divergence (sub-rays, traced per packet), for the VLP-16
// (whose 1800 firings end in a part packet of 8), and de-skewed.
TEST(LidarSim, StreamsAndPacketsGiveTheSameBytes) {
  const Scene scene = scenes::load_scene(scenes::resolve_scene_path("street"));
  const World world(scene);
  struct Variant {
    const char* lidar;
    LidarSimSettings settings;
  };
  std::vector<Variant> variants = {{"hdl64e", {}}, {"hdl64e", {}}, {"vlp16", {}}, {"hdl64e", {}}};
  variants[1].settings.sub_rays = 3;
  variants[3].settings.deskew = true;
  for (std::size_t i = 0; i < variants.size(); ++i) {
    SCOPED_TRACE(::testing::Message() << "variant " << i << " (" << variants[i].lidar << ")");
    const auto model = make_lidar(variants[i].lidar);
    ASSERT_NE(model->firings_per_sweep() % 64, 0u);  // a part stream and a part packet
    const LidarSimulator sim(world, *model, scene.trajectory, scene.rig.T_vehicle_lidar,
                             variants[i].settings);
    const SweepResult streams = sim.simulate(2.0, 11 + i);
    ASSERT_EQ(setenv("CALIBENCH_PACKETS", "1", 1), 0);
    const SweepResult packets = sim.simulate(2.0, 11 + i);
    ASSERT_EQ(unsetenv("CALIBENCH_PACKETS"), 0);
    expect_same_sweep(streams, packets);
  }
}

// The simulator keys each packet's random draws by mix_seed(seed, laser, first firing), in two
// steps (raycast/src/lidar_keys.hpp, the functions the simulator calls); the two must agree,
// and mix_seed itself keeps its values, or every generated sequence would change.
TEST(LidarSim, PacketKeysAreMixSeedOfSeedLaserAndFiring) {
  for (const std::uint64_t seed : {0ull, 1ull, 0xDEADBEEFull, ~0ull})
    for (std::uint64_t laser = 0; laser < 128; laser += 7)
      for (std::uint64_t f0 = 0; f0 < 4000; f0 += 16 * 37)
        EXPECT_EQ(raycast::packet_key(raycast::laser_key(seed, laser), f0),
                  mix_seed(seed, laser, f0));
  // Values from the Python model of mix_seed (three SplitMix64 steps, stream times phi).
  EXPECT_EQ(mix_seed(0, 0, 0), 0x238275BC38FCBE91ull);
  EXPECT_EQ(mix_seed(1, 2, 3), 0x0CFCFA9905534C7Bull);
  EXPECT_EQ(mix_seed(0xDEADBEEF, 63, 4000), 0xD10B8F229D0E316Bull);
  EXPECT_EQ(mix_seed(~0ull, 127, 16), 0x96CA9A5E799D3C97ull);
}

TEST(Sequence, WritesAKittiOdometrySequence) {
  const Scene scene = scenes::load_scene(scenes::resolve_scene_path("street"));
  const fs::path dir = temp_dir("sequence");
  LidarSequenceSettings settings;
  settings.frames = 2;
  settings.birds_eye = true;
  const LidarSequenceResult r = generate_lidar_sequence(scene, settings, dir);
  EXPECT_EQ(r.frames, 2u);
  for (const char* f :
       {"velodyne/000000.bin", "velodyne/000001.bin", "velodyne_labels/000001.bin", "calib.txt",
        "times.txt", "poses.txt", "manifest.json", "birds_eye/000000.png"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  PointCloud cloud = kitti::read_velodyne_bin(dir / "velodyne/000001.bin");
  kitti::read_velodyne_labels(dir / "velodyne_labels/000001.bin", cloud);
  EXPECT_GT(cloud.size(), 80000u);
  EXPECT_TRUE(cloud.has_labels());
  EXPECT_EQ(cloud.size(), cloud.range_true.size());
  for (std::size_t i = 0; i < cloud.size(); i += 97) {
    const auto& p = cloud.points[i];
    const double range = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
    ASSERT_NEAR(range, cloud.range_true[i], 0.15);  // 2 cm noise, beam origin at the sensor
    ASSERT_GE(cloud.time[i], 0.0f);
    ASSERT_LT(cloud.time[i], 0.1f);
  }
  const kitti::Calibration calib = kitti::read_odometry_calib(dir / "calib.txt");
  EXPECT_NEAR((calib.T_cam_lidar.matrix() - scene.rig.T_cam_lidar.matrix()).norm(), 0.0, 1e-6);
  EXPECT_EQ(kitti::read_times(dir / "times.txt").size(), 2u);
  const auto poses = kitti::read_poses(dir / "poses.txt");
  ASSERT_EQ(poses.size(), 2u);
  // 8 m/s for 0.1 s, along the camera's z (forward) axis.
  EXPECT_NEAR(poses[1].translation().z(), 0.8, 0.01);
  const cv::Mat bev = cv::imread((dir / "birds_eye/000000.png").string());
  EXPECT_EQ(bev.cols, BirdsEyeSettings{}.size_px);

  // The LiDAR-only sequence opens as a dataset: frames with an empty image, the camera of
  // calib.txt at the size it states, the scans and labels as written, the times.
  const auto dataset = open_dataset(dir);
  ASSERT_EQ(dataset->layout(), DatasetLayout::kOdometry);
  EXPECT_FALSE(dataset->has_images());
  ASSERT_EQ(dataset->size(), 2u);
  const Frame frame = dataset->load(1);
  EXPECT_TRUE(frame.image.empty());
  EXPECT_EQ(frame.camera.width, 1242);
  EXPECT_EQ(frame.camera.height, 375);
  EXPECT_TRUE(frame.camera.P().isApprox(calib.P[2], 1e-12));
  EXPECT_LT((frame.T_cam_lidar.matrix() - scene.rig.T_cam_lidar.matrix()).norm(), 1e-6);
  EXPECT_NEAR(frame.timestamp, kitti::read_times(dir / "times.txt")[1], 1e-12);
  ASSERT_EQ(frame.cloud.size(), cloud.size());
  EXPECT_EQ(std::memcmp(frame.cloud.points.data(), cloud.points.data(),
                        cloud.size() * sizeof(LidarPoint)),
            0);
  EXPECT_EQ(frame.cloud.label, cloud.label);
  EXPECT_EQ(frame.cloud.range_true, cloud.range_true);
  EXPECT_TRUE(dataset->warnings().empty());
  // What `calibench inspect` prints: every frame loads, and the forward camera sees a share
  // of the points (the HDL-64E covers 360 degrees, the camera about 80).
  const DatasetSummary summary = summarize_dataset(*dataset);
  EXPECT_FALSE(summary.has_images);
  EXPECT_EQ(summary.n_failed, 0u);
  ASSERT_EQ(summary.frames.size(), 2u);
  EXPECT_GT(summary.frames[0].fraction_in_image, 0.05);
  EXPECT_LT(summary.frames[0].fraction_in_image, 0.5);
  EXPECT_EQ(summary.frames[0].width, 1242);
  fs::remove_all(dir);
}

// A LiDAR-only sequence without a stated image size (as KITTI's velodyne-only download: P2 and
// Tr only) gets the camera at the size that centres the principal point; a sequence with some
// images is not LiDAR-only, and a missing image stays an error.
TEST(Sequence, LidarOnlyWithoutImageSizeAndMixedSequences) {
  const fs::path dir = temp_dir("lidar_only");
  kitti::Calibration calib;
  for (int i = 0; i < 4; ++i)
    calib.P[i] << 721.5377, 0, 609.5593, 44.85728 * (i == 2), 0, 721.5377, 172.854, 0, 0, 0, 1, 0;
  calib.T_cam_lidar = make_transform(Vec3(0.01, -0.02, 0.03), Vec3(0.27, -0.08, -0.06));
  PointCloud cloud;
  cloud.points = {{10.0f, 0.0f, 0.0f, 0.5f}, {0.0f, 5.0f, 1.0f, 0.25f}, {-8.0f, 1.0f, 0.0f, 1.0f}};
  {
    const OdometryWriter writer(dir / "lidar", calib);
    writer.write_frame(0, cv::Mat(), cloud);
    writer.write_frame(1, cv::Mat(), cloud);
    writer.write_metadata({0.0, 0.1}, {});
  }
  fs::remove_all(dir / "lidar" / "image_2");  // the folder may be missing as well as empty
  const auto dataset = open_dataset(dir / "lidar");
  EXPECT_FALSE(dataset->has_images());
  const Frame frame = dataset->load(0, LoadOptions{});
  EXPECT_TRUE(frame.image.empty());
  EXPECT_EQ(frame.camera.width, 1220);  // 2 * 609.5593 + 1, rounded
  EXPECT_EQ(frame.camera.height, 347);  // 2 * 172.854 + 1, rounded
  EXPECT_NEAR(frame.camera.cx, 609.5593, 1e-9);
  EXPECT_LT((frame.T_cam_lidar.matrix() - calib.T_cam_lidar.matrix()).norm(), 1e-12);
  ASSERT_EQ(frame.cloud.size(), 3u);
  EXPECT_EQ(frame.cloud.points[1].y, 5.0f);
  EXPECT_DOUBLE_EQ(dataset->load(1).timestamp, 0.1);

  {
    const OdometryWriter writer(dir / "mixed", calib);
    writer.write_frame(0, cv::Mat(40, 60, CV_8UC3, cv::Scalar(1, 2, 3)), cloud);
    writer.write_frame(1, cv::Mat(), cloud);
    writer.write_metadata({0.0, 0.1}, {});
  }
  const auto mixed = open_dataset(dir / "mixed");
  EXPECT_TRUE(mixed->has_images());
  EXPECT_EQ(mixed->load(0).image.cols, 60);
  try {
    mixed->load(1);
    ADD_FAILURE() << "a missing image in a sequence with images must throw";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("image not found"), std::string::npos) << e.what();
  }

  // A bad stated size names the file, line and key.
  write_file_atomic(dir / "lidar" / "calib.txt",
                    read_file(dir / "lidar" / "calib.txt") + "S_rect_02: 0 375\n");
  try {
    open_dataset(dir / "lidar");
    ADD_FAILURE() << "S_rect_02 of 0 must throw";
  } catch (const DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("calib.txt"), std::string::npos) << what;
    EXPECT_NE(what.find("S_rect_02"), std::string::npos) << what;
    EXPECT_NE(what.find(":6"), std::string::npos) << what;
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace calibench::raycast
