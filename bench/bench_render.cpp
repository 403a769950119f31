// Camera renderer and whole-frame generation benchmarks, on the ~1M-triangle street
// (scenes/presets/street-1m.yaml; the whole-frame benchmark uses the default street).
//
//   BM_BarePrimaryRtc16   baseline: coherent 4x4 rtcIntersect16 packets straight into Embree,
//                         depth only, 1242x375 (the "bare primary rays" figure)
//   BM_BarePrimaryWorld   the same pixels through World::intersect (hit completion included)
//   BM_Render             full image at 1 spp: textures, sun + sky shading, shadow rays,
//                         camera response and noise, plus depth/normal/mask buffers
//   BM_WholeFrame         image + HDL-64E sweep + all ground truth, encoded and written
//
// Ratios against the rtcIntersect16 baseline are reported as counters (x_bare) in the same
// run, so machines can be compared by ratio. Figures are recorded in render/README.md.
#include <benchmark/benchmark.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <thread>
#include <vector>

#include <embree3/rtcore.h>

#include "calibench/core/camera.hpp"
#include "calibench/raycast/world.hpp"
#include "calibench/render/generate.hpp"
#include "calibench/render/renderer.hpp"
#include "calibench/scenes/scene_file.hpp"

namespace fs = std::filesystem;
using namespace calibench;

namespace {

struct Setup {
  scenes::Scene scene;
  std::unique_ptr<raycast::World> world;
  CameraModel camera = camera_preset("kitti-p2");
  SE3 T_world_cam = SE3::Identity();
};

Setup& setup() {
  static Setup* s = [] {
    auto* st = new Setup;
    // The ~1M-triangle street of the figures; CALIBENCH_BENCH_SCENE picks another.
    const char* name = std::getenv("CALIBENCH_BENCH_SCENE");
    st->scene = scenes::load_scene(scenes::resolve_scene_path(name ? name : "street-1m"));
    st->world = std::make_unique<raycast::World>(st->scene);
    const SE3 T_lidar = st->scene.trajectory.pose_at(st->scene.trajectory.start_time() + 0.05) *
                        st->scene.rig.T_vehicle_lidar;
    st->T_world_cam = T_lidar * st->scene.rig.T_cam_lidar.inverse();
    return st;
  }();
  return *s;
}

double g_bare_ms = 0;  // baseline of this run, for the ratios

template <typename F>
double time_ms(F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void record_bare(benchmark::State& state, double ms) {
  state.counters["ms/frame"] = ms;
  if (g_bare_ms > 0) state.counters["x_bare"] = ms / g_bare_ms;
}

/// One band of 4 image rows in 4x4 tiles, each tile one coherent rtcIntersect16 packet.
std::size_t trace_band_rtc16(const Setup& s, int band) {
  const CameraModel& cam = s.camera;
  const Eigen::Matrix3d R = s.T_world_cam.linear();
  const Eigen::Vector3f o = (s.T_world_cam * cam.center()).cast<float>();
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRayHit16 rh;
  alignas(64) int valid[16];
  std::size_t hits = 0;
  for (int tx = 0; tx < (cam.width + 3) / 4; ++tx) {
    for (int i = 0; i < 16; ++i) {
      const int x = tx * 4 + i % 4, y = band * 4 + i / 4;
      valid[i] = (x < cam.width && y < cam.height) ? -1 : 0;
      const Eigen::Vector3f d =
          (R * cam.ray_direction(std::min(x, cam.width - 1), std::min(y, cam.height - 1)))
              .cast<float>();
      rh.ray.org_x[i] = o.x();
      rh.ray.org_y[i] = o.y();
      rh.ray.org_z[i] = o.z();
      rh.ray.dir_x[i] = d.x();
      rh.ray.dir_y[i] = d.y();
      rh.ray.dir_z[i] = d.z();
      rh.ray.tnear[i] = 0.f;
      rh.ray.tfar[i] = 1e30f;
      rh.ray.mask[i] = 0xFFFFFFFFu;
      rh.ray.time[i] = 0.f;
      rh.ray.flags[i] = 0;
      rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect16(valid, s.world->rtc_scene(), &ctx, &rh);
    for (int i = 0; i < 16; ++i) hits += valid[i] && rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
  }
  return hits;
}

void BM_BarePrimaryRtc16(benchmark::State& state) {
  const Setup& s = setup();
  const int bands = (s.camera.height + 3) / 4;
  const int nthreads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::size_t hits = 0;
  double total = 0;
  int n = 0;
  for (auto _ : state) {
    std::atomic<int> next{0};
    std::atomic<std::size_t> hit_count{0};
    total += time_ms([&] {
      auto work = [&] {
        raycast::TracingThreadScope ftz;
        std::size_t h = 0;
        for (int b = next++; b < bands; b = next++) h += trace_band_rtc16(s, b);
        hit_count += h;
      };
      std::vector<std::thread> pool;
      for (int t = 1; t < nthreads; ++t) pool.emplace_back(work);
      work();
      for (auto& t : pool) t.join();
    });
    hits = hit_count;
    ++n;
  }
  g_bare_ms = total / n;
  const double rays = static_cast<double>(s.camera.width) * s.camera.height;
  state.counters["ms/frame"] = g_bare_ms;
  state.counters["Mrays/s"] = rays * 1e-3 / g_bare_ms;
  state.counters["fps"] = 1e3 / g_bare_ms;
  state.counters["hit_frac"] = static_cast<double>(hits) / rays;
  state.counters["triangles"] = static_cast<double>(s.world->triangle_count());
  state.counters["threads"] = nthreads;
}

void BM_BarePrimaryWorld(benchmark::State& state) {
  Setup& s = setup();
  const render::Renderer renderer(*s.world);
  cv::Mat depth;
  double total = 0;
  int n = 0;
  for (auto _ : state) {
    total += time_ms([&] { renderer.trace_depth_only(s.camera, s.T_world_cam, depth, 0); });
    ++n;
  }
  record_bare(state, total / n);
}

void BM_Render(benchmark::State& state) {
  Setup& s = setup();
  render::RenderSettings settings;
  settings.shadows = state.range(0) != 0;
  const render::Renderer renderer(*s.world, settings);
  double total = 0, trace = 0, shade = 0, develop = 0;
  int n = 0;
  for (auto _ : state) {
    render::RenderOutput out;
    total += time_ms([&] { out = renderer.render(s.camera, s.T_world_cam, 1, 0); });
    trace += out.timings.trace_s * 1e3;
    shade += out.timings.shade_s * 1e3;
    develop += out.timings.develop_s * 1e3;
    ++n;
  }
  record_bare(state, total / n);
  state.counters["fps"] = 1e3 * n / total;
  state.counters["trace_ms"] = trace / n;
  state.counters["shade_ms"] = shade / n;
  state.counters["develop_ms"] = develop / n;
}

void BM_WholeFrame(benchmark::State& state) {
  // Frames go through generate_sequence's own worker pool: one frame per core.
  const fs::path dir = fs::temp_directory_path() / "calibench_bench_render";
  render::GenerateSettings settings;
  settings.frames = static_cast<std::size_t>(state.range(0));
  settings.out_dir = dir;
  settings.force = true;
  render::GenerateResult r;
  double frames = 0, seconds = 0;
  render::FrameTimings sum;
  for (auto _ : state) {
    r = render::generate_sequence(settings);
    frames += static_cast<double>(r.frames_written);
    seconds += r.seconds;
    sum += r.timings;
  }
  fs::remove_all(dir);
  state.counters["frames/s"] = frames / seconds;
  const double per = 1e3 / frames;  // thread-ms per frame
  state.counters["lidar_ms"] = sum.lidar_s * per;
  state.counters["trace_ms"] = sum.trace_s * per;
  state.counters["shade_ms"] = sum.shade_s * per;
  state.counters["develop_ms"] = sum.develop_s * per;
  state.counters["encode_ms"] = sum.encode_s * per;
  state.counters["write_ms"] = sum.write_s * per;
  state.counters["threads"] = r.threads;
}

}  // namespace

BENCHMARK(BM_BarePrimaryRtc16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BarePrimaryWorld)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Render)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_WholeFrame)->Arg(20)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK_MAIN();
