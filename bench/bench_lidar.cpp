// LiDAR simulation throughput on the default street and on the ~1M-triangle street: the full
// simulator with its default effects against bare Embree loops over the same rays (one
// HDL-64E sweep, 133k rays), single rays and several packet layouts. All loops use every core.
// The summary printed at the end gives each layout's Mrays/s and its ratio to rtcIntersect1,
// and the simulator's ratio to the fastest bare loop, plus triangle counts and peak RSS.
#include <benchmark/benchmark.h>
#include <omp.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <set>

#include "calibench/raycast/lidar.hpp"
#include "calibench/raycast/world.hpp"
#include "calibench/scenes/scene_file.hpp"

namespace {

using namespace calibench;

struct Setup {
  std::string name;
  scenes::Scene scene;
  std::unique_ptr<raycast::World> world;
  std::unique_ptr<raycast::LidarModel> model;
  std::size_t lasers = 0, firings = 0;
  std::vector<float> ox, oy, oz, dx, dy, dz;  // laser-major, world frame
  double build_s = 0.0;
};

const double kSweepStart = 2.0;

Setup& setup(int which) {
  static std::map<int, std::unique_ptr<Setup>> cache;
  auto& slot = cache[which];
  if (slot) return *slot;
  slot = std::make_unique<Setup>();
  Setup& s = *slot;
  s.name = which == 0 ? "street" : "street-1m";
  s.scene = scenes::load_scene(scenes::resolve_scene_path(s.name));
  const auto t0 = std::chrono::steady_clock::now();
  s.world = std::make_unique<raycast::World>(s.scene);
  s.build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  s.model = raycast::make_lidar("hdl64e");
  s.lasers = s.model->laser_count();
  s.firings = s.model->firings_per_sweep();
  const SE3 T = s.scene.trajectory.pose_at(kSweepStart + 0.05) * s.scene.rig.T_vehicle_lidar;
  for (std::size_t l = 0; l < s.lasers; ++l)
    for (std::size_t f = 0; f < s.firings; ++f) {
      const raycast::BeamRay r = s.model->ray(l, f);
      const Vec3 o = T * r.origin, d = T.linear() * r.direction;
      s.ox.push_back(float(o.x()));
      s.oy.push_back(float(o.y()));
      s.oz.push_back(float(o.z()));
      s.dx.push_back(float(d.x()));
      s.dy.push_back(float(d.y()));
      s.dz.push_back(float(d.z()));
    }
  return s;
}

void set_counters(benchmark::State& state, const Setup& s, std::size_t hits) {
  const double rays = double(s.lasers * s.firings);
  state.counters["Mrays/s"] =
      benchmark::Counter(rays * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["sweeps/s"] =
      benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["hit%"] = 100.0 * double(hits) / rays;
  state.counters["Mtriangles"] = double(s.world->triangle_count()) * 1e-6;
}

void fill_ray(RTCRay& r, const Setup& s, std::size_t i) {
  r.org_x = s.ox[i];
  r.org_y = s.oy[i];
  r.org_z = s.oz[i];
  r.dir_x = s.dx[i];
  r.dir_y = s.dy[i];
  r.dir_z = s.dz[i];
  r.tnear = 0.9f;
  r.tfar = 120.0f;
  r.time = 0.0f;
  r.mask = 0xFFFFFFFFu;
  r.id = 0;
  r.flags = 0;
}

// The frame of every bare loop: `work(item, context)` traces item `item` of [0, count) and
// returns its hits, on all OpenMP threads (FTZ/DAZ set, one context per thread with the
// given coherence flag), items handed out `chunk` at a time.
template <class Work>
void bare_loop(benchmark::State& state, const Setup& s, std::size_t count, std::size_t chunk,
               bool coherent, const Work& work) {
  std::size_t hits = 0;
  for (auto _ : state) {
    std::size_t h = 0;
#pragma omp parallel reduction(+ : h)
    {
      const raycast::TracingThreadScope ftz;
      RTCIntersectContext ctx;
      rtcInitIntersectContext(&ctx);
      ctx.flags =
          coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
#pragma omp for schedule(dynamic, chunk)
      for (std::size_t i = 0; i < count; ++i) h += work(i, ctx);
    }
    hits = h;
  }
  set_counters(state, s, hits);
}

// The bare single-ray loop.
void BM_rtcIntersect1(benchmark::State& state) {
  const Setup& s = setup(int(state.range(0)));
  bare_loop(state, s, s.lasers * s.firings, 1024, false,
            [&](std::size_t i, RTCIntersectContext& ctx) {
              RTCRayHit rh;
              fill_ray(rh.ray, s, i);
              rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
              rtcIntersect1(s.world->rtc_scene(), &ctx, &rh);
              return std::size_t(rh.hit.geomID != RTC_INVALID_GEOMETRY_ID);
            });
}

// rtcIntersect1M streams of 64 consecutive rays of one laser (AOS): incoherent, as Open3D's
// RaycastingScene traces, or with the COHERENT flag, Embree's stream mode, which traverses up
// to 64 rays together.
void stream_1m(benchmark::State& state, bool coherent) {
  const Setup& s = setup(int(state.range(0)));
  constexpr std::size_t kStream = 64;
  const std::size_t blocks = (s.firings + kStream - 1) / kStream;
  bare_loop(state, s, s.lasers * blocks, 2, coherent, [&](std::size_t p, RTCIntersectContext& ctx) {
    const std::size_t l = p / blocks, f0 = (p % blocks) * kStream;
    const std::size_t m = std::min(kStream, s.firings - f0);
    RTCRayHit rh[kStream];
    for (std::size_t k = 0; k < m; ++k) {
      fill_ray(rh[k].ray, s, l * s.firings + f0 + k);
      rh[k].hit.geomID = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect1M(s.world->rtc_scene(), &ctx, rh, unsigned(m), sizeof(RTCRayHit));
    std::size_t h = 0;
    for (std::size_t k = 0; k < m; ++k) h += rh[k].hit.geomID != RTC_INVALID_GEOMETRY_ID;
    return h;
  });
}
void BM_rtcIntersect1M(benchmark::State& state) {
  stream_1m(state, false);
}
void BM_rtcIntersect1M_coherent(benchmark::State& state) {
  stream_1m(state, true);
}

constexpr std::uint32_t kNoRay = 0xFFFFFFFFu;

/// Lane k of an SOA packet set to ray i of the sweep (tnear 0.9 m, tfar 120 m), or to an empty
/// segment (tfar < tnear, which Embree skips) where i is kNoRay.
template <class RayHitN>
void fill_lane(RayHitN& rh, int k, const Setup& s, std::uint32_t ray) {
  const std::size_t i = ray == kNoRay ? 0 : ray;
  rh.ray.org_x[k] = s.ox[i];
  rh.ray.org_y[k] = s.oy[i];
  rh.ray.org_z[k] = s.oz[i];
  rh.ray.dir_x[k] = s.dx[i];
  rh.ray.dir_y[k] = s.dy[i];
  rh.ray.dir_z[k] = s.dz[i];
  rh.ray.tnear[k] = 0.9f;
  rh.ray.tfar[k] = ray == kNoRay ? -1.0f : 120.0f;
  rh.ray.time[k] = 0.0f;
  rh.ray.mask[k] = 0xFFFFFFFFu;
  rh.ray.id[k] = unsigned(k);
  rh.ray.flags[k] = 0;
  rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
}

// rtcIntersectNM: M packets of N consecutive azimuths of one laser (N * M = 64 rays) in one
// coherent call. With N = Embree's native width (8 on AVX2, 16 on AVX-512) Embree traverses
// the 64 rays together as one stream; other widths take its per-packet fallback.
template <std::size_t N, std::size_t M, class RayHitN>
void stream_nm(benchmark::State& state) {
  const Setup& s = setup(int(state.range(0)));
  const std::size_t blocks = (s.firings + N * M - 1) / (N * M);
  bare_loop(state, s, s.lasers * blocks, 2, true, [&](std::size_t p, RTCIntersectContext& ctx) {
    const std::size_t l = p / blocks, f0 = (p % blocks) * N * M;
    alignas(64) RayHitN rh[M];
    for (std::size_t j = 0; j < M; ++j)
      for (std::size_t k = 0; k < N; ++k) {
        const std::size_t f = f0 + j * N + k;
        fill_lane(rh[j], int(k), s, f < s.firings ? std::uint32_t(l * s.firings + f) : kNoRay);
      }
    rtcIntersectNM(s.world->rtc_scene(), &ctx, reinterpret_cast<RTCRayHitN*>(rh), N, M,
                   sizeof(RayHitN));
    std::size_t h = 0;
    for (std::size_t j = 0; j < M; ++j)
      for (std::size_t k = 0; k < N; ++k) h += rh[j].hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
    return h;
  });
}
void BM_streamNM_azimuths_coherent(benchmark::State& st) {
  stream_nm<16, 4, RTCRayHit16>(st);
}
void BM_streamNM8_azimuths_coherent(benchmark::State& st) {
  stream_nm<8, 8, RTCRayHit8>(st);
}

// Traces `packets` packets of N rays (RTCRayHit8 or RTCRayHit16): lane k of packet p is ray
// lane_ray(p, k) of the sweep, or kNoRay for a masked-off lane.
template <int N, class RayHitN, class LaneRay>
void trace_packets(benchmark::State& state, const Setup& s, std::size_t packets, bool coherent,
                   const LaneRay& lane_ray, int width = N) {
  bare_loop(state, s, packets, 128 / N, coherent, [&](std::size_t p, RTCIntersectContext& ctx) {
    alignas(64) RayHitN rh;
    alignas(64) int valid[N];
    for (int k = 0; k < N; ++k) {
      const std::uint32_t ray = lane_ray(p, std::size_t(k));
      valid[k] = ray == kNoRay ? 0 : -1;
      fill_lane(rh, k, s, ray);
    }
    if constexpr (N == 16)
      raycast::intersect16(valid, s.world->rtc_scene(), &ctx, rh, width);
    else
      rtcIntersect8(valid, s.world->rtc_scene(), &ctx, &rh);
    std::size_t h = 0;
    for (int k = 0; k < N; ++k) h += valid[k] && rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
    return h;
  });
}

// Packets of N consecutive azimuths (firings) of one laser.
template <int N, class RayHitN>
void azimuth_strips(benchmark::State& state, bool coherent, int width = N) {
  const Setup& s = setup(int(state.range(0)));
  const std::size_t blocks = (s.firings + N - 1) / N;
  trace_packets<N, RayHitN>(
      state, s, s.lasers * blocks, coherent,
      [&](std::size_t p, std::size_t k) {
        const std::size_t l = p / blocks, f = (p % blocks) * N + k;
        return f < s.firings ? std::uint32_t(l * s.firings + f) : kNoRay;
      },
      width);
}

void BM_packet16_azimuths_coherent(benchmark::State& st) {
  azimuth_strips<16, RTCRayHit16>(st, true);
}
// The simulator's layout as it traces it: 16-ray strips through raycast::intersect16 at the
// host's native width (two rtcIntersect8 halves on AVX2 hosts, one rtcIntersect16 on AVX-512).
void BM_packet16_native_coherent(benchmark::State& st) {
  azimuth_strips<16, RTCRayHit16>(st, true, setup(int(st.range(0))).world->packet_width());
}
void BM_packet16_azimuths_incoherent(benchmark::State& st) {
  azimuth_strips<16, RTCRayHit16>(st, false);
}
// rtcIntersect8 strips: AVX2's native width, where Embree runs a 16-ray packet as two halves.
void BM_packet8_azimuths_coherent(benchmark::State& st) {
  azimuth_strips<8, RTCRayHit8>(st, true);
}

// 16 lasers (in index order) at one firing.
void BM_packet16_lasers_coherent(benchmark::State& state) {
  const Setup& s = setup(int(state.range(0)));
  trace_packets<16, RTCRayHit16>(
      state, s, (s.lasers / 16) * s.firings, true, [&](std::size_t p, std::size_t k) {
        const std::size_t f = p % s.firings, l = (p / s.firings) * 16 + k;
        return std::uint32_t(l * s.firings + f);
      });
}

// 4 x 4 tiles: 4 lasers adjacent in elevation, each at 4 consecutive firings shifted by the
// laser's azimuth offset so that the 4 columns share one azimuth. Every ray is traced once
// (firing indices wrap around the sweep).
void BM_packet16_tiles_coherent(benchmark::State& state) {
  const Setup& s = setup(int(state.range(0)));
  static std::map<int, std::vector<std::uint32_t>> orders;  // per scene: packet lanes -> rays
  std::vector<std::uint32_t>& order = orders[int(state.range(0))];
  if (order.empty()) {
    std::vector<std::size_t> lasers(s.lasers);
    std::vector<double> elevation(s.lasers), azimuth(s.lasers);
    for (std::size_t l = 0; l < s.lasers; ++l) {
      const Vec3 d = s.model->ray(l, 0).direction;
      elevation[l] = std::atan2(d.z(), std::hypot(d.x(), d.y()));
      azimuth[l] = std::atan2(d.y(), d.x());
      lasers[l] = l;
    }
    std::sort(lasers.begin(), lasers.end(),
              [&](std::size_t a, std::size_t b) { return elevation[a] > elevation[b]; });
    const Vec3 d1 = s.model->ray(0, 1).direction;
    const double step = std::remainder(std::atan2(d1.y(), d1.x()) - azimuth[0], 2 * M_PI);
    const long F = long(s.firings);
    for (std::size_t g = 0; g + 4 <= s.lasers; g += 4)
      for (long a = 0; a < F; a += 4)
        for (std::size_t j = 0; j < 4; ++j) {
          const std::size_t l = lasers[g + j];
          const long shift =
              std::lround(std::remainder(azimuth[lasers[g]] - azimuth[l], 2 * M_PI) / step);
          for (long m = 0; m < 4; ++m) {
            const long f = ((a + m + shift) % F + F) % F;
            order.push_back(a + m < F ? std::uint32_t(l * s.firings + std::size_t(f)) : kNoRay);
          }
        }
  }
  trace_packets<16, RTCRayHit16>(state, s, order.size() / 16, true,
                                 [&](std::size_t p, std::size_t k) { return order[p * 16 + k]; });
}

// The full simulator with its default effects (noise, quantisation, intensity, drops, motion
// distortion, timestamps, ground truth), one ray per beam, including the PointCloud it returns.
// It traces four packets at a time as one 64-ray stream; BM_simulator_packets traces packet
// by packet (CALIBENCH_PACKETS), the same bytes, for comparison in the same run.
void simulator(benchmark::State& state) {
  const Setup& s = setup(int(state.range(0)));
  const raycast::LidarSimulator sim(*s.world, *s.model, s.scene.trajectory,
                                    s.scene.rig.T_vehicle_lidar, {});
  std::size_t points = 0;
  std::uint64_t seed = 1;
  raycast::SweepResult r;
  for (auto _ : state) {
    sim.simulate_into(kSweepStart, seed++, r);
    points = r.cloud.size();
    benchmark::DoNotOptimize(r.cloud.points.data());
  }
  set_counters(state, s, points);
  state.counters["points"] = double(points);
}
void BM_simulator(benchmark::State& state) {
  simulator(state);
}
void BM_simulator_packets(benchmark::State& state) {
  setenv("CALIBENCH_PACKETS", "1", 1);
  simulator(state);
  unsetenv("CALIBENCH_PACKETS");
}

// The simulator with every effect off (no noise, quantisation, drops, motion, timestamps or
// ground truth): what tracing, intensity and output cost without the sensor model.
void BM_simulator_no_effects(benchmark::State& state) {
  const Setup& s = setup(int(state.range(0)));
  raycast::LidarSimSettings settings;
  settings.range_noise = settings.range_quantisation = settings.intensity_quantisation = false;
  settings.drop_low_intensity = settings.drop_grazing = settings.drop_beyond_max_range = false;
  settings.motion_distortion = settings.timestamps = settings.ground_truth = false;
  const raycast::LidarSimulator sim(*s.world, *s.model, s.scene.trajectory,
                                    s.scene.rig.T_vehicle_lidar, settings);
  std::size_t points = 0;
  raycast::SweepResult r;
  for (auto _ : state) {
    sim.simulate_into(kSweepStart, 1, r);
    points = r.cloud.size();
    benchmark::DoNotOptimize(r.cloud.points.data());
  }
  set_counters(state, s, points);
}

// Rates are per CPU-second of the whole process (all threads): this machine is shared, and
// wall-clock rates under a load of 10+ on 2 cores say more about the neighbours than about
// the code. On idle cores, N threads give about N times these rates.
#define LIDAR_BENCH(fn) \
  BENCHMARK(fn)->Arg(0)->Arg(1)->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond)
LIDAR_BENCH(BM_rtcIntersect1);
LIDAR_BENCH(BM_rtcIntersect1M);
LIDAR_BENCH(BM_rtcIntersect1M_coherent);
LIDAR_BENCH(BM_streamNM_azimuths_coherent);
LIDAR_BENCH(BM_streamNM8_azimuths_coherent);
LIDAR_BENCH(BM_packet16_lasers_coherent);
LIDAR_BENCH(BM_packet16_azimuths_incoherent);
LIDAR_BENCH(BM_packet16_azimuths_coherent);
LIDAR_BENCH(BM_packet16_native_coherent);
LIDAR_BENCH(BM_packet16_tiles_coherent);
LIDAR_BENCH(BM_packet8_azimuths_coherent);
LIDAR_BENCH(BM_simulator);
LIDAR_BENCH(BM_simulator_packets);
LIDAR_BENCH(BM_simulator_no_effects);

// Captures every run so main() can print the ratios. With --benchmark_repetitions the summary
// takes each benchmark's median (this machine's speed swings by +-15-30% within a minute:
// compare layouts with --benchmark_repetitions=12 --benchmark_enable_random_interleaving=true).
class Capture : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      const bool median = r.run_type == Run::RT_Aggregate && r.aggregate_name == "median";
      if (r.run_type != Run::RT_Iteration && !median) continue;
      const std::string name = r.run_name.str();
      if (!median && medians.count(name)) continue;
      if (median) medians.insert(name);
      const auto it = r.counters.find("Mrays/s");
      if (it != r.counters.end()) mrays[name] = it->second.value;
      const double seconds =
          r.GetAdjustedRealTime() / benchmark::GetTimeUnitMultiplier(r.time_unit);
      if (seconds > 0.0) wall_sweeps[name] = 1.0 / seconds;
    }
    ConsoleReporter::ReportRuns(runs);
  }
  std::set<std::string> medians;  ///< benchmarks whose median has been seen
  std::map<std::string, double> mrays;
  std::map<std::string, double> wall_sweeps;  ///< sweeps per wall-clock second
};

}  // namespace

// Peak RSS (MiB) of a process that holds the default street alone: the scene, its Embree
// world, an HDL-64E simulator and one simulated sweep. Measured in a forked child before any
// benchmark runs, so the other scene and the benchmarks' ray arrays do not count.
double default_scene_peak_rss_mib() {
  int fds[2];
  if (::pipe(fds) != 0) return -1.0;
  const pid_t pid = ::fork();
  if (pid < 0) return -1.0;
  if (pid == 0) {
    ::close(fds[0]);
    double mib = -1.0;
    try {
      const scenes::Scene scene = scenes::load_scene(scenes::resolve_scene_path("street"));
      const raycast::World world(scene);
      const auto model = raycast::make_lidar("hdl64e");
      const raycast::LidarSimulator sim(world, *model, scene.trajectory, scene.rig.T_vehicle_lidar,
                                        {});
      const raycast::SweepResult sweep = sim.simulate(kSweepStart, 1);
      benchmark::DoNotOptimize(sweep.cloud.points.data());
      struct rusage usage {};
      getrusage(RUSAGE_SELF, &usage);
      mib = double(usage.ru_maxrss) / 1024.0;
    } catch (...) {
    }
    const ssize_t written = ::write(fds[1], &mib, sizeof mib);
    ::_exit(written == sizeof mib ? 0 : 1);
  }
  ::close(fds[1]);
  double mib = -1.0;
  if (::read(fds[0], &mib, sizeof mib) != sizeof mib) mib = -1.0;
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return mib;
}

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  const double default_rss_mib = default_scene_peak_rss_mib();
  Capture reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  std::printf(
      "\nSummary (%d threads; rates per CPU-second of all threads; one HDL-64E sweep = 133,289 "
      "rays)\n",
      omp_get_max_threads());
  for (int which : {0, 1}) {
    const std::string suffix = "/" + std::to_string(which) + "/process_time";
    auto get = [&](const char* n) {
      const auto it = reporter.mrays.find(std::string(n) + suffix);
      return it == reporter.mrays.end() ? 0.0 : it->second;
    };
    bool ran = false;
    for (const auto& [name, value] : reporter.mrays)
      ran = ran || name.find(suffix) != std::string::npos;
    if (!ran) continue;  // e.g. --benchmark_filter=/0/ for the default scene alone
    const Setup& s = setup(which);
    const double single = get("BM_rtcIntersect1");
    double best = 0.0;
    std::string best_name;
    std::printf("%s: %zu triangles, Embree build %.3f s, native packet width %d\n", s.name.c_str(),
                s.world->triangle_count(), s.build_s, s.world->packet_width());
    // Every bare layout measured: the simulator's share is of the fastest of them.
    for (const char* n : {"BM_rtcIntersect1", "BM_rtcIntersect1M", "BM_rtcIntersect1M_coherent",
                          "BM_streamNM_azimuths_coherent", "BM_streamNM8_azimuths_coherent",
                          "BM_packet16_lasers_coherent", "BM_packet16_azimuths_incoherent",
                          "BM_packet16_azimuths_coherent", "BM_packet16_native_coherent",
                          "BM_packet16_tiles_coherent", "BM_packet8_azimuths_coherent"}) {
      const double v = get(n);
      if (v <= 0.0) continue;
      std::printf("  %-34s %7.1f Mrays/s  %5.2fx rtcIntersect1\n", n, v,
                  single > 0 ? v / single : 0.0);
      if (v > best) {
        best = v;
        best_name = n;
      }
    }
    for (const char* n : {"BM_simulator", "BM_simulator_packets", "BM_simulator_no_effects"}) {
      const double sim = get(n);
      if (sim <= 0.0) continue;
      const auto wall = reporter.wall_sweeps.find(std::string(n) + suffix);
      std::printf(
          "  %-34s %7.1f Mrays/s  %6.1f sweeps/s  %5.1f%% of the best bare loop (%s); "
          "wall clock %.1f sweeps/s\n",
          n, sim, sim * 1e6 / double(s.lasers * s.firings), best > 0 ? 100.0 * sim / best : 0.0,
          best_name.c_str(), wall == reporter.wall_sweeps.end() ? 0.0 : wall->second);
    }
  }
  struct rusage usage {};
  getrusage(RUSAGE_SELF, &usage);
  std::printf("peak RSS, default street alone (scene, world, simulator, one sweep): %.0f MiB%s\n",
              default_rss_mib, default_rss_mib > 1024.0 ? "  OVER the 1 GiB limit" : "");
  std::printf("peak RSS of this run (scenes benchmarked above, worlds built): %.0f MiB\n",
              double(usage.ru_maxrss) / 1024.0);
  return 0;
}
