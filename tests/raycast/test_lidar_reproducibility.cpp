// Tests that the LiDAR simulation gives the same bytes whatever the thread count, the SIMD path
// (AVX2 or scalar draws) and the tracing (streams or packets), that a simulator made from another
// shares its tables, and that the draws keep their keys.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/simd.hpp"
#include "calibench/raycast/lidar.hpp"
#include "calibench/raycast/world.hpp"
#include "lidar_keys.hpp"
#include "calibench/scenes/scene_file.hpp"
#include "raycast_fixtures.hpp"

namespace calibench::raycast {
namespace {

using scenes::Scene;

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

}  // namespace
}  // namespace calibench::raycast
