// Camera renderer and whole-frame generation benchmarks, on the ~1M-triangle street
// (scenes/presets/street-1m.yaml; the whole-frame benchmark uses the default street).
//
//   BM_BarePrimary        baseline: coherent 4x4 16-ray packets straight into Embree, depth
//                         only, 1242x375, ray directions made before the timing (the "bare
//                         primary rays" figure); args: threads, width 16 = rtcIntersect16,
//                         0 = the host's native width (two 4x2 rtcIntersect8 halves on AVX2
//                         hosts), 1 = single rays (rtcIntersect1), 2 = one rtcIntersect1M
//                         stream per band, as Open3D's RaycastingScene calls Embree. The
//                         fastest is the baseline of every ratio
//   BM_BarePrimaryWorld   the same pixels through World::intersect (hit completion included)
//   BM_Render             full image at 1 spp: textures, sun + sky shading, shadow rays,
//                         camera response and noise, plus depth/normal/mask buffers
//   BM_Encode             the ground-truth encoders on one rendered frame, per format
//   BM_WholeFrame         image + HDL-64E sweep + all ground truth, encoded and written
//                         (args: frames, threads, EXR compression 1 = zip, 0 = none);
//                         cpu_frames/s = threads / CPU-seconds per frame, the rate the
//                         machine would reach if the process had its cores to itself
//
// Each benchmark takes the thread count as an argument (1, and 2 = this machine's cores).
// Ratios against the bare baseline of the same thread count are reported as counters
// in the same run: x_bare on wall time, x_bare_cpu on process CPU time (CPU-seconds per frame,
// all threads: steadier than wall time on a shared machine). load1 is the 1-minute load
// average when the benchmark finished. BM_Render also times a bare frame before each render
// (x_bare_interleaved, x_bare_cpu_interleaved): the steadiest ratio on a loaded machine.
// Figures are recorded in render/README.md.
#include <benchmark/benchmark.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>
#include <vector>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfOutputFile.h>
#include <embree3/rtcore.h>
#include <time.h>

#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/raycast/world.hpp"
#include "calibench/render/generate.hpp"
#include "calibench/render/png.hpp"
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
    // The ~1M-triangle street of the issue's figures; CALIBENCH_BENCH_SCENE picks another.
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

// Baselines of this run, by thread count, for the ratios.
std::map<int, double> g_bare_ms, g_bare_cpu_ms;

double process_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double load_average() {
  std::ifstream f("/proc/loadavg");
  double load = -1;
  f >> load;
  return load;
}

/// Wall and process-CPU milliseconds of the iterations so far.
struct Timer {
  double wall_ms = 0, cpu_ms = 0;
  int n = 0;
  template <typename F>
  void run(F&& f) {
    const double c0 = process_cpu_ms();
    const auto t0 = std::chrono::steady_clock::now();
    f();
    wall_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    cpu_ms += process_cpu_ms() - c0;
    ++n;
  }
};

int thread_arg(const benchmark::State& state, int index) {
  const auto t = static_cast<int>(state.range(index));
  return t > 0 ? t : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

void record(benchmark::State& state, const Timer& t, int threads) {
  const double ms = t.wall_ms / t.n, cpu = t.cpu_ms / t.n;
  state.counters["ms/frame"] = ms;
  state.counters["cpu_ms/frame"] = cpu;
  state.counters["fps"] = 1e3 / ms;
  state.counters["threads"] = threads;
  state.counters["load1"] = load_average();
  if (g_bare_ms.count(threads)) {
    state.counters["x_bare"] = ms / g_bare_ms[threads];
    state.counters["x_bare_cpu"] = cpu / g_bare_cpu_ms[threads];
  }
}

/// World-frame ray directions of every pixel, in 4x4 tile order (tile-major per band of 4
/// rows, 16 lanes per tile; lanes past the image edge repeat the last pixel), made once so
/// that the bare loop times Embree alone.
struct TileRays {
  std::vector<float> dx, dy, dz;
  std::vector<int> valid;
};
const TileRays& tile_rays(const Setup& s) {
  static const TileRays rays = [&] {
    TileRays t;
    const CameraModel& cam = s.camera;
    const Eigen::Matrix3d R = s.T_world_cam.linear();
    const int tiles_x = (cam.width + 3) / 4, bands = (cam.height + 3) / 4;
    for (int band = 0; band < bands; ++band)
      for (int tx = 0; tx < tiles_x; ++tx)
        for (int i = 0; i < 16; ++i) {
          const int x = tx * 4 + i % 4, y = band * 4 + i / 4;
          const Eigen::Vector3f d =
              (R * cam.ray_direction(std::min(x, cam.width - 1), std::min(y, cam.height - 1)))
                  .cast<float>();
          t.dx.push_back(d.x());
          t.dy.push_back(d.y());
          t.dz.push_back(d.z());
          t.valid.push_back((x < cam.width && y < cam.height) ? -1 : 0);
        }
    return t;
  }();
  return rays;
}

/// One band of 4 image rows in 4x4 tiles, each tile one coherent 16-ray packet, from the
/// precomputed directions: one rtcIntersect16 (width 16), or two 4x2 halves as rtcIntersect8
/// (width 8), as raycast::intersect16 traces on hosts without 16-wide Embree kernels; width 1:
/// the same rays one rtcIntersect1 at a time (the issue's "single rays"); width 2: the band's
/// rays as one rtcIntersect1M stream of RTCRayHit records in an incoherent context, as Open3D's
/// RaycastingScene::CastRays calls Embree (its ROBUST scene flag aside).
std::size_t trace_band(const Setup& s, int band, int width) {
  const CameraModel& cam = s.camera;
  const TileRays& tr = tile_rays(s);
  const Eigen::Vector3f o = (s.T_world_cam * cam.center()).cast<float>();
  if (width == 2) {
    thread_local std::vector<RTCRayHit> stream;
    const std::size_t begin = static_cast<std::size_t>(band) * ((cam.width + 3) / 4) * 16;
    const std::size_t end = begin + static_cast<std::size_t>((cam.width + 3) / 4) * 16;
    stream.clear();
    for (std::size_t i = begin; i < end; ++i) {
      if (!tr.valid[i]) continue;
      RTCRayHit r{};
      r.ray.org_x = o.x();
      r.ray.org_y = o.y();
      r.ray.org_z = o.z();
      r.ray.dir_x = tr.dx[i];
      r.ray.dir_y = tr.dy[i];
      r.ray.dir_z = tr.dz[i];
      r.ray.tfar = 1e30f;
      r.ray.mask = 0xFFFFFFFFu;
      r.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      stream.push_back(r);
    }
    RTCIntersectContext incoherent;
    rtcInitIntersectContext(&incoherent);
    rtcIntersect1M(s.world->rtc_scene(), &incoherent, stream.data(),
                   static_cast<unsigned>(stream.size()), sizeof(RTCRayHit));
    std::size_t hits = 0;
    for (const RTCRayHit& r : stream) hits += r.hit.geomID != RTC_INVALID_GEOMETRY_ID;
    return hits;
  }
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRayHit16 rh;
  alignas(64) int valid[16];
  std::size_t hits = 0;
  const int tiles_x = (cam.width + 3) / 4;
  for (int tx = 0; tx < tiles_x; ++tx) {
    const std::size_t base = (static_cast<std::size_t>(band) * tiles_x + tx) * 16;
    for (int i = 0; i < 16; ++i) {
      valid[i] = tr.valid[base + i];
      const Eigen::Vector3f d(tr.dx[base + i], tr.dy[base + i], tr.dz[base + i]);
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
    if (width == 1) {
      for (int i = 0; i < 16; ++i) {
        if (!valid[i]) continue;
        RTCRayHit r;
        r.ray.org_x = rh.ray.org_x[i];
        r.ray.org_y = rh.ray.org_y[i];
        r.ray.org_z = rh.ray.org_z[i];
        r.ray.dir_x = rh.ray.dir_x[i];
        r.ray.dir_y = rh.ray.dir_y[i];
        r.ray.dir_z = rh.ray.dir_z[i];
        r.ray.tnear = 0.f;
        r.ray.tfar = 1e30f;
        r.ray.mask = 0xFFFFFFFFu;
        r.ray.time = 0.f;
        r.ray.flags = 0;
        r.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(s.world->rtc_scene(), &ctx, &r);
        hits += r.hit.geomID != RTC_INVALID_GEOMETRY_ID;
      }
      continue;
    }
    raycast::intersect16(valid, s.world->rtc_scene(), &ctx, rh, width);
    for (int i = 0; i < 16; ++i) hits += valid[i] && rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
  }
  return hits;
}

/// The packet width of the bare loop that BM_Render interleaves: the faster of 16 and the
/// native width, as measured by the BM_BarePrimary benchmarks before it (16 until then).
std::map<int, int> g_bare_width;

/// One bare frame: every band of the image on `nthreads` threads. Returns the hits.
std::size_t bare_frame(const Setup& s, int nthreads, int width) {
  const int bands = (s.camera.height + 3) / 4;
  std::atomic<int> next{0};
  std::atomic<std::size_t> hit_count{0};
  auto work = [&] {
    raycast::TracingThreadScope ftz;
    std::size_t h = 0;
    for (int b = next++; b < bands; b = next++) h += trace_band(s, b, width);
    hit_count += h;
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < nthreads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  return hit_count;
}

// The bare loop, args: threads, packet width (16 = rtcIntersect16 always, 0 = the host's
// native width, World::packet_width(), 1 = single rays, 2 = Open3D's call pattern). The ratios
// of the later benchmarks are against the fastest at each thread count.
void BM_BarePrimary(benchmark::State& state) {
  const Setup& s = setup();
  const int nthreads = thread_arg(state, 0);
  const int width =
      state.range(1) != 0 ? static_cast<int>(state.range(1)) : s.world->packet_width();
  std::size_t hits = 0;
  tile_rays(s);  // made before the timing
  Timer timer;
  for (auto _ : state) timer.run([&] { hits = bare_frame(s, nthreads, width); });
  record(state, timer, nthreads);  // against the faster bare loop so far, if any
  const double ms = timer.wall_ms / timer.n, cpu_ms = timer.cpu_ms / timer.n;
  if (!g_bare_ms.count(nthreads) || ms < g_bare_ms[nthreads]) {
    g_bare_ms[nthreads] = ms;
    g_bare_cpu_ms[nthreads] = cpu_ms;
    g_bare_width[nthreads] = width;
  }
  const double rays = static_cast<double>(s.camera.width) * s.camera.height;
  state.counters["width"] = width;
  state.counters["Mrays/s"] = rays * 1e-3 / ms;
  state.counters["Mrays/cpu_s"] = rays * 1e-3 / cpu_ms;
  state.counters["hit_frac"] = static_cast<double>(hits) / rays;
  state.counters["triangles"] = static_cast<double>(s.world->triangle_count());
}

void BM_BarePrimaryWorld(benchmark::State& state) {
  Setup& s = setup();
  const int nthreads = thread_arg(state, 0);
  const render::Renderer renderer(*s.world);
  cv::Mat depth;
  Timer timer;
  for (auto _ : state)
    timer.run([&] { renderer.trace_depth_only(s.camera, s.T_world_cam, depth, nthreads); });
  record(state, timer, nthreads);
}

void BM_Render(benchmark::State& state) {
  Setup& s = setup();
  render::RenderSettings settings;
  settings.shadows = state.range(0) != 0;
  const int nthreads = thread_arg(state, 1);
  const render::Renderer renderer(*s.world, settings);
  double trace = 0, shade = 0, develop = 0;
  Timer timer;
  // Frame after frame into the same buffers, as a renderer in a loop would.
  const render::PoseAt pose = [&](double) { return s.T_world_cam; };
  render::RenderOutput out;
  renderer.render(s.camera, pose, 0.0, 1, out, nthreads);  // untimed: buffers, direction table
  // A bare frame before each render, timed apart: x_bare_cpu_interleaved compares the two under
  // the same machine state (on a shared machine the CPU time per frame drifts with the load on
  // the other hardware thread of the core).
  Timer bare;
  for (auto _ : state) {
    const int bare_width = g_bare_width.count(nthreads) ? g_bare_width[nthreads] : 16;
    bare.run([&] { bare_frame(s, nthreads, bare_width); });
    timer.run([&] { renderer.render(s.camera, pose, 0.0, 1, out, nthreads); });
    trace += out.timings.trace_s * 1e3;
    shade += out.timings.shade_s * 1e3;
    develop += out.timings.develop_s * 1e3;
  }
  record(state, timer, nthreads);
  state.counters["bare_cpu_ms"] = bare.cpu_ms / bare.n;
  state.counters["x_bare_interleaved"] = timer.wall_ms / bare.wall_ms;
  state.counters["x_bare_cpu_interleaved"] = timer.cpu_ms / bare.cpu_ms;
  state.counters["trace_ms"] = trace / timer.n;
  state.counters["shade_ms"] = shade / timer.n;
  state.counters["develop_ms"] = develop / timer.n;
}

/// The baseline ZIP encoder: OpenEXR's C++ writer (zlib inside) at deflate level 1, into
/// memory, float32 channels "Y" or "B", "G", "R". Returns the file size.
std::size_t encode_exr_imf_zip(const cv::Mat& img) {
  class Sink final : public Imf::OStream {
   public:
    Sink() : Imf::OStream("memory") {}
    void write(const char c[], int n) override {
      if (pos_ + static_cast<std::size_t>(n) > data_.size()) data_.resize(pos_ + n);
      std::memcpy(&data_[pos_], c, static_cast<std::size_t>(n));
      pos_ += static_cast<std::size_t>(n);
    }
    uint64_t tellp() override { return pos_; }
    void seekp(uint64_t pos) override { pos_ = static_cast<std::size_t>(pos); }
    std::size_t size() const { return data_.size(); }

   private:
    std::string data_;
    std::size_t pos_ = 0;
  } sink;
  Imf::Header header(img.cols, img.rows);
  header.compression() = Imf::ZIP_COMPRESSION;
  header.zipCompressionLevel() = 1;
  const char* names3[] = {"B", "G", "R"};
  Imf::FrameBuffer fb;
  const int C = img.channels();
  char* base = const_cast<char*>(reinterpret_cast<const char*>(img.ptr<float>(0)));
  for (int c = 0; c < C; ++c) {
    const char* name = C == 1 ? "Y" : names3[c];
    header.channels().insert(name, Imf::Channel(Imf::FLOAT));
    fb.insert(name,
              Imf::Slice(Imf::FLOAT, base + sizeof(float) * c, sizeof(float) * C, img.step[0]));
  }
  {
    Imf::OutputFile file(sink, header, 0);  // the line offset table is written on destruction
    file.setFrameBuffer(fb);
    file.writePixels(img.rows);
  }
  return sink.size();
}

// The full render with its shadow rays traced packet by packet (CALIBENCH_PACKETS) instead
// of as 64-ray streams: the same bytes, for comparison in the same run.
void BM_RenderPackets(benchmark::State& state) {
  setenv("CALIBENCH_PACKETS", "1", 1);
  BM_Render(state);
  unsetenv("CALIBENCH_PACKETS");
}

/// Encoders of the ground truth on one rendered 1242x375 frame of the 1M-triangle street:
/// arg 0 selects depth EXR, normals EXR, a 16-bit mask PNG or the 8-bit image PNG; arg 1 the
/// variant (EXR: none, zip, rle, piz, and 4: ZIP through OpenEXR's C++ writer, whose deflate
/// is zlib's, at level 1 -- the generator's path before its libdeflate chunks, the baseline
/// for "zip", 5: ZIP whose zlib streams match at fixed distances, ZlibCoder::kRuns, and 6: ZIP
/// whose zlib streams are Huffman coded alone, ZlibCoder::kHuffman; PNG:
/// OpenCV's default, level 1, level 1 + RLE strategy, and 4, 5, 6: calibench's encoder,
/// render::encode_png, with the filter Sub, Up or Paeth, 7: Up with Huffman coding only, and 8:
/// Up with fixed-distance runs). Single-threaded, as
/// each frame's encoding is in generation.
void BM_Encode(benchmark::State& state) {
  Setup& s = setup();
  static const render::RenderOutput frame = [&] {
    render::RenderOutput out = render::Renderer(*s.world).render(s.camera, s.T_world_cam, 1, 0);
    // CALIBENCH_BENCH_IMAGE=file.png keeps the frame, to look at.
    if (const char* path = std::getenv("CALIBENCH_BENCH_IMAGE")) cv::imwrite(path, out.image);
    return out;
  }();
  const int what = static_cast<int>(state.range(0)), variant = static_cast<int>(state.range(1));
  const render::ExrCompression exr[] = {render::ExrCompression::kNone, render::ExrCompression::kZip,
                                        render::ExrCompression::kRle, render::ExrCompression::kPiz};
  const std::vector<int> png[] = {
      {},
      {cv::IMWRITE_PNG_COMPRESSION, 1},
      {cv::IMWRITE_PNG_COMPRESSION, 1, cv::IMWRITE_PNG_STRATEGY, cv::IMWRITE_PNG_STRATEGY_RLE},
      {cv::IMWRITE_PNG_COMPRESSION, 0}};
  std::size_t bytes = 0;
  Timer timer;
  for (auto _ : state)
    timer.run([&] {
      if (what < 2 && variant == 4) {
        bytes = encode_exr_imf_zip(what == 0 ? frame.depth : frame.normals);
      } else if (what < 2 && (variant == 5 || variant == 6)) {
        bytes = render::encode_exr_fast(
                    what == 0 ? frame.depth : frame.normals, render::ExrCompression::kZip,
                    variant == 5 ? render::ZlibCoder::kRuns : render::ZlibCoder::kHuffman)
                    .size();
      } else if (what < 2) {
        bytes =
            render::encode_exr_fast(what == 0 ? frame.depth : frame.normals, exr[variant]).size();
      } else if (variant >= 4) {
        // calibench's encoder: Sub, Up, Paeth; Up + Huffman only; Up + fixed-distance runs
        const render::PngFilter filters[] = {render::PngFilter::kSub, render::PngFilter::kUp,
                                             render::PngFilter::kPaeth, render::PngFilter::kUp,
                                             render::PngFilter::kUp};
        bytes = render::encode_png(what == 2 ? frame.instance : frame.image, filters[variant - 4],
                                   variant == 7   ? render::PngCoder::kHuffman
                                   : variant == 8 ? render::PngCoder::kRuns
                                                  : render::PngCoder::kDeflate)
                    .size();
      } else {
        std::vector<unsigned char> buf;
        cv::imencode(".png", what == 2 ? frame.instance : frame.image, buf, png[variant]);
        bytes = buf.size();
      }
    });
  state.SetLabel(what < 2 ? std::string(what == 0 ? "depth exr " : "normals exr ") +
                                (variant == 4   ? std::string("zip (OpenEXR C++, zlib)")
                                 : variant == 5 ? std::string("zip (fixed-distance runs)")
                                 : variant == 6 ? std::string("zip (Huffman only)")
                                                : render::to_string(exr[variant]))
                          : std::string(what == 2 ? "instance png " : "image png ") +
                                std::to_string(variant));
  state.counters["ms"] = timer.wall_ms / timer.n;
  state.counters["cpu_ms"] = timer.cpu_ms / timer.n;
  state.counters["MB"] = static_cast<double>(bytes) * 1e-6;
  state.counters["load1"] = load_average();
}

void BM_WholeFrame(benchmark::State& state) {
  // Frames go through generate_sequence's own worker pool: one frame per core.
  const fs::path dir = fs::temp_directory_path() / "calibench_bench_render";
  render::GenerateSettings settings;
  settings.frames = static_cast<std::size_t>(state.range(0));
  settings.threads = thread_arg(state, 1);
  settings.exr_compression = state.range(2) != 0 ? "zip" : "none";  // depth and normals EXR
  settings.out_dir = dir;
  settings.force = true;
  render::GenerateResult r;
  double frames = 0, seconds = 0;
  render::FrameTimings sum;
  Timer timer;
  for (auto _ : state) {
    timer.run([&] { r = render::generate_sequence(settings); });
    frames += static_cast<double>(r.frames_written);
    seconds += r.seconds;
    sum += r.timings;
  }
  fs::remove_all(dir);
  // The sequence's one-off setup (scene generation, Embree build), timed alone and taken out
  // of the per-frame CPU time.
  Timer setup_timer;
  setup_timer.run([&] { const render::SequenceGenerator gen(settings); });
  timer.cpu_ms -= setup_timer.cpu_ms * timer.n;
  state.counters["setup_cpu_ms"] = setup_timer.cpu_ms;
  state.counters["frames/s"] = frames / seconds;
  // Stage times are thread-seconds of wall time; on a loaded machine every stage stretches,
  // so the *_ms counters are scaled to the process CPU time per frame (their sum = cpu_ms).
  const double cpu_per_frame = timer.cpu_ms / frames;
  const double per = cpu_per_frame / std::max(1e-12, sum.total());
  state.counters["cpu_ms/frame"] = cpu_per_frame;
  state.counters["lidar_ms"] = sum.lidar_s * per;
  state.counters["trace_ms"] = sum.trace_s * per;
  state.counters["shade_ms"] = sum.shade_s * per;
  state.counters["develop_ms"] = sum.develop_s * per;
  state.counters["encode_ms"] = sum.encode_s * per;
  state.counters["write_ms"] = sum.write_s * per;
  state.counters["cpu_frames/s"] = 1e3 * settings.threads / cpu_per_frame;
  state.counters["threads"] = r.threads;
  state.counters["load1"] = load_average();
  state.SetLabel("exr " + settings.exr_compression);
}

}  // namespace

// Thread counts: 1, and 0 = all hardware threads (2 on the development machine).
BENCHMARK(BM_BarePrimary)
    ->ArgsProduct({{1, 0}, {16, 0, 1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_BarePrimaryWorld)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Render)
    ->ArgsProduct({{1, 0}, {1, 0}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();
BENCHMARK(BM_RenderPackets)
    ->Args({1, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();
BENCHMARK(BM_Encode)
    ->ArgsProduct({{0, 1}, {0, 1, 2, 3, 4, 5, 6}})
    ->ArgsProduct({{2, 3}, {0, 1, 2, 4, 5, 6, 7, 8}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_WholeFrame)
    ->Args({20, 1, 1})
    ->Args({20, 0, 1})
    ->Args({20, 0, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime()
    ->Iterations(1);
BENCHMARK_MAIN();
