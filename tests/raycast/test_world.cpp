// Tests of the Embree world: packets, streams and 16-ray packets at every width agreeing with
// single rays and with rtcIntersect16 / rtcOccluded16, lane by lane.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <optional>
#include <vector>

#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"
#include "calibench/raycast/world.hpp"
#include "calibench/scenes/primitives.hpp"
#include "calibench/scenes/scene_file.hpp"
#include "raycast_fixtures.hpp"

namespace calibench::raycast {
namespace {

using scenes::Scene;
using scenes::SemanticClass;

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

// kTrials packets of 16 rays from about the origin toward +x, with their valid masks, and what
// rtcIntersect16 and rtcOccluded16 give for them: the reference the packet and stream paths
// are checked against.
struct PacketTrials {
  static constexpr int kTrials = 40;
  std::vector<RTCRayHit16> base, reference;
  std::vector<RTCRay16> reference_shadow;
  // Embree's 16-wide kernels load the valid masks aligned: each packet's 16 lanes start on a
  // 64-byte boundary.
  alignas(64) int valid[kTrials * 16];
};

void make_packet_trials(const World& world, RTCIntersectContext* context, PacketTrials& trials) {
  constexpr int kTrials = PacketTrials::kTrials;
  Rng rng(11);
  trials.base.resize(kTrials);
  trials.reference.resize(kTrials);
  trials.reference_shadow.resize(kTrials);
  for (int trial = 0; trial < kTrials; ++trial) {
    for (int k = 0; k < 16; ++k) {
      // Trial 0 masks off the whole upper half, trial 1 all but lane 5; then random masks.
      trials.valid[trial * 16 + k] = trial == 0   ? (k < 8 ? -1 : 0)
                                     : trial == 1 ? (k == 5 ? -1 : 0)
                                                  : (rng.uniform() < 0.8 ? -1 : 0);
      const Vec3f d = Vec3f(1.0f, static_cast<float>(rng.uniform(-0.45, 0.45)),
                            static_cast<float>(rng.uniform(-0.45, 0.45)))
                          .normalized();
      RTCRayHit16& b = trials.base[static_cast<std::size_t>(trial)];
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
    trials.reference[t] = trials.base[t];
    rtcIntersect16(&trials.valid[t * 16], world.rtc_scene(), context, &trials.reference[t]);
    trials.reference_shadow[t] = trials.base[t].ray;
    rtcOccluded16(&trials.valid[t * 16], world.rtc_scene(), context, &trials.reference_shadow[t]);
  }
}

// intersect16 / occluded16 at every width (16, halves of 8, quarters of 4) give what
// rtcIntersect16 / rtcOccluded16 give, lane by lane; the split widths leave masked-off lanes
// alone.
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
  PacketTrials trials;
  make_packet_trials(world, &context, trials);
  constexpr int kTrials = PacketTrials::kTrials;
  std::vector<RTCRayHit16>& base = trials.base;
  const std::vector<RTCRayHit16>& reference = trials.reference;
  std::vector<RTCRay16>& reference_shadow = trials.reference_shadow;
  const int* const valid = trials.valid;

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

}  // namespace
}  // namespace calibench::raycast
