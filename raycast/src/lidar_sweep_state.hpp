// Part of the LiDAR simulator (lidar_sim.cpp, its only includer): the packet and work-item sizes,
// the per-sweep tables, the trajectory knots, the drop and noise settings, and the output and
// staging buffers. Everything here has internal linkage, as it had in the one file, so the compiler
// sees and inlines the same code; the split is for the reader.
#pragma once
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

#include "calibench/core/simd.hpp"
#include "calibench/raycast/lidar.hpp"

namespace calibench::raycast {
namespace {

constexpr std::size_t kPacket = 16;
// Packets per work item: 512 rays, so the ordered hand-over happens 5 times per laser and the
// staging buffer stays in L1/L2.
constexpr std::size_t kTaskPackets = 32;

enum Status : std::uint8_t { kPoint, kMiss, kGrazing, kRandom, kLowIntensity };

struct PacketCounts {
  std::size_t status[5];
};

/// The model's rays and the scene's surfaces, computed once per simulator.
struct SweepTables {
  std::size_t lasers = 0, firings = 0, blocks = 0;
  // Per ray (index laser * firings + firing), in the sensor frame.
  std::vector<float> dx, dy, dz, ox, oy, oz, time;
  bool has_origins = false;  // any beam origin off the sensor centre (else ox.. are all 0)
  double period_s = 0.1;
  double reference_offset_s = 0.05;
  float min_range = 0.0f, max_range = 120.0f, resolution = 0.002f;
  float tan_half_divergence = 0.0f;
  // Per scene object (at least one entry): reflectivity, 1 for retro-reflectors else 0,
  // semantic class and instance id, as separate arrays for gathers.
  std::vector<float> surface_reflectivity, surface_retro;
  std::vector<std::uint32_t> surface_label, surface_instance;
};

/// The sensor pose at the first firing of a packet (row-major R, then p).
struct Knot {
  float R[9];
  float p[3];
  float time;   ///< since the sweep start
  bool moving;  ///< differs from the next knot (else the packet's pose is constant)
};

/// The settings of a packet's random draws (see draw_lanes).
struct DrawSettings {
  bool range_noise, drop_grazing, drop_low;
  double p_random;  ///< the random drop's probability (0: off)
  float cos_grazing, low_l, low_slope, low_floor, sigma;
};

/// Everything a packet needs, set up once per sweep.
struct PacketContext {
  const SweepTables* tb = nullptr;
  const LidarSimSettings* s = nullptr;
  const Knot* knots = nullptr;
  RTCScene rtc = nullptr;
  int packet_width = 16;  ///< Embree's native packet width (World::packet_width)
  bool avx2 = false;      ///< use the AVX2 draws (use_avx2())
  bool streams = true;    ///< trace kGroup packets as one stream (else packet by packet)
  DrawSettings draws{};
  /// Per laser l: splitmix64(splitmix64(seed) ^ l phi), so that a packet's key
  /// mix_seed(seed, l, f0) is one splitmix64 away (splitmix64(laser_key[l] ^ f0)).
  const std::uint64_t* laser_key = nullptr;
  float inv_resolution = 0.0f, alpha = 0.0f, k_exp = 1.0f;
  float retro_gain = 0.0f, tfar = 0.0f;
  bool response = false;  // intensity_gain / intensity_offset other than 1 / 0
  float gain = 1.0f, offset = 0.0f;
  float R_ref_T[9] = {}, t_ref[3] = {};  // deskew: world -> sensor frame at the reference time
};

/// Where the sweep's points go (null for a channel that is off).
struct Output {
  LidarPoint* points;
  std::uint16_t* laser;
  float* time;
  std::uint16_t* label;
  std::uint32_t* instance;
  float* range_true;
};

/// The points of every work item, compacted within the item's own range of ray indices,
/// before they are copied to their place in the output.
struct Staging {
  std::vector<LidarPoint> points;
  std::vector<float> time, range_true;
  std::vector<std::uint16_t> label;
  std::vector<std::uint32_t> instance;

  void reserve(std::size_t capacity) {
    if (points.size() >= capacity) return;
    points.resize(capacity);
    time.resize(capacity);
    range_true.resize(capacity);
    label.resize(capacity);
    instance.resize(capacity);
  }
  void copy_within(Staging& dst, std::size_t from, std::size_t n, std::size_t to) const {
    std::copy_n(&points[from], n, &dst.points[to]);
    std::copy_n(&time[from], n, &dst.time[to]);
    std::copy_n(&label[from], n, &dst.label[to]);
    std::copy_n(&instance[from], n, &dst.instance[to]);
    std::copy_n(&range_true[from], n, &dst.range_true[to]);
  }
  void copy_to(const Output& out, std::size_t from, std::size_t n, std::size_t to,
               std::uint16_t laser) const {
    std::copy_n(&points[from], n, out.points + to);
    std::fill_n(out.laser + to, n, laser);
    if (out.time) std::copy_n(&time[from], n, out.time + to);
    if (out.label) std::copy_n(&label[from], n, out.label + to);
    if (out.instance) std::copy_n(&instance[from], n, out.instance + to);
    if (out.range_true) std::copy_n(&range_true[from], n, out.range_true + to);
  }
};

DrawSettings draw_settings(const LidarSimSettings& s) {
  DrawSettings d;
  d.range_noise = s.range_noise;
  d.drop_grazing = s.drop_grazing;
  d.drop_low = s.drop_low_intensity;
  d.p_random = s.drop_random_probability;
  d.cos_grazing = static_cast<float>(std::cos(s.max_incidence_rad));
  d.low_l = static_cast<float>(s.drop_low_intensity_limit);
  d.low_slope = static_cast<float>(s.drop_low_intensity_zero / s.drop_low_intensity_limit);
  d.low_floor = static_cast<float>(1.0 - s.drop_low_intensity_zero);
  d.sigma = static_cast<float>(s.range_noise_sigma_m);
  return d;
}

}  // namespace
}  // namespace calibench::raycast
