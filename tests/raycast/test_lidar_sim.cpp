// Tests of the LiDAR models and the sensor simulation against analytic scenes (sphere, ground
// plane, wall, occluder, room), by statistical tests with stated significance levels (range
// noise, drops), and the street sweep's intensity contrast.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/random.hpp"
#include "calibench/raycast/lidar.hpp"
#include "calibench/raycast/world.hpp"
#include "calibench/scenes/primitives.hpp"
#include "calibench/scenes/scene_file.hpp"
#include "raycast_fixtures.hpp"

namespace calibench::raycast {
namespace {

using scenes::Scene;
using scenes::SemanticClass;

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

}  // namespace
}  // namespace calibench::raycast
