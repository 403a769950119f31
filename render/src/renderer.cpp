#include "calibench/render/renderer.hpp"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <map>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"

namespace calibench::render {

using Eigen::Vector3f;
using raycast::Hit;
using raycast::Ray;
using scenes::SemanticClass;

namespace {

constexpr int kTile = 4;  // 4x4 pixels = one 16-ray packet

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

int resolve_threads(int threads) {
  if (threads > 0) return threads;
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool starts_with(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

/// A pattern named by a material or texture name: its last path component ("street/facade-3"
/// -> "facade-3") starting with a known word.
bool pattern_from_name(const std::string& raw, Pattern& out, float& scale) {
  std::string name = lower(raw);
  if (const auto slash = name.rfind('/'); slash != std::string::npos) name = name.substr(slash + 1);
  struct Entry {
    const char* prefix;
    Pattern pattern;
    float scale;
  };
  static const Entry table[] = {
      {"checker", Pattern::kChecker, 1.f},    {"facade", Pattern::kFacade, 1.f},
      {"asphalt", Pattern::kAsphalt, 1.f},    {"road", Pattern::kAsphalt, 1.f},
      {"concrete", Pattern::kConcrete, 1.f},  {"kerb", Pattern::kConcrete, 1.f},
      {"sidewalk", Pattern::kConcrete, 0.5f}, {"paving", Pattern::kConcrete, 0.5f},
      {"foliage", Pattern::kFoliage, 1.f},    {"leaves", Pattern::kFoliage, 1.f},
      {"grass", Pattern::kFoliage, 1.f},      {"bark", Pattern::kBark, 1.f},
      {"trunk", Pattern::kBark, 1.f},         {"lane", Pattern::kLaneMarking, 1.f},
      {"paint", Pattern::kLaneMarking, 1.f},  {"plain", Pattern::kPlain, 1.f},
      {"glass", Pattern::kPlain, 1.f},        {"window", Pattern::kPlain, 1.f},
  };
  for (const Entry& e : table)
    if (starts_with(name, e.prefix)) {
      out = e.pattern;
      scale = e.scale;
      return true;
    }
  return false;
}

bool is_glass(const std::string& material_name) {
  const std::string n = lower(material_name);
  return n.find("glass") != std::string::npos || n.find("window") != std::string::npos;
}

Pattern pattern_of_class(SemanticClass c) {
  switch (c) {
    case SemanticClass::kRoad:
    case SemanticClass::kParking:
      return Pattern::kAsphalt;
    case SemanticClass::kSidewalk:
    case SemanticClass::kOtherGround:
      return Pattern::kConcrete;
    case SemanticClass::kBuilding:
      return Pattern::kFacade;
    case SemanticClass::kVegetation:
    case SemanticClass::kTerrain:
      return Pattern::kFoliage;
    case SemanticClass::kTrunk:
      return Pattern::kBark;
    case SemanticClass::kLaneMarking:
      return Pattern::kLaneMarking;
    default:
      return Pattern::kPlain;
  }
}

std::shared_ptr<const ImageTexture> to_image_texture(const cv::Mat& bgr) {
  cv::Mat bgr8 = bgr;
  if (bgr8.type() == CV_8UC1) cv::cvtColor(bgr, bgr8, cv::COLOR_GRAY2BGR);
  if (bgr8.type() == CV_8UC4) cv::cvtColor(bgr, bgr8, cv::COLOR_BGRA2BGR);
  if (bgr8.type() != CV_8UC3) throw Error("scene texture: expected an 8-bit image");
  cv::Mat rgb, lin;
  cv::cvtColor(bgr8, rgb, cv::COLOR_BGR2RGB);
  rgb.convertTo(lin, CV_32FC3, 1.0 / 255.0);
  cv::pow(lin, 2.2, lin);
  return std::make_shared<const ImageTexture>(lin);
}

inline Vector3f to_f(const Vec3& v) {
  return v.cast<float>();
}

/// Pixel coordinates of ray i of a band of rows starting at y0, in tile order.
inline void tile_pixel(int i, int y0, int& x, int& y) {
  const int tile = i / (kTile * kTile), k = i % (kTile * kTile);
  x = tile * kTile + k % kTile;
  y = y0 + k / kTile;
}

/// One pass = one camera pose and sub-pixel offset over every pixel.
struct Pass {
  SE3 T_world_cam;
  double ox = 0, oy = 0;  // sub-pixel offset
  bool ground_truth = false;
  bool shade = false;
};

/// Scratch buffers of one thread.
struct Scratch {
  std::vector<Ray> rays;
  std::vector<Hit> hits;
  std::vector<Eigen::Vector3d> dirs_cam;  // unit directions in the camera frame
  std::vector<Ray> shadow_rays;
  std::vector<int> shadow_owner;
  std::vector<std::uint8_t> shadow_hit;
  std::vector<Vector3f> albedo, normal;
  std::vector<float> ndots;
  double trace_s = 0, shade_s = 0;
  std::size_t rays_traced = 0, shadow_traced = 0;
};

}  // namespace

Texture resolve_texture(const scenes::Scene& scene, std::uint32_t object_index) {
  const scenes::Object& obj = scene.objects.at(object_index);
  const scenes::Material& mat = scene.materials.at(static_cast<std::size_t>(obj.material));
  Texture t;
  t.albedo = mat.albedo;
  t.seed = static_cast<std::uint32_t>(scene.seed * 2654435761ULL) ^
           (object_index * 0x9E3779B9u + obj.instance * 0x85EBCA6Bu);
  const scenes::Texture* tex =
      mat.texture >= 0 && mat.texture < static_cast<int>(scene.textures.size())
          ? &scene.textures[static_cast<std::size_t>(mat.texture)]
          : nullptr;
  // Procedural patterns, named by the material (the procedural street's "street/asphalt",
  // "street/facade-2", ...), win over the scene's image textures: they carry detail at every
  // scale and filter it by the pixel footprint. Other image textures are used as they are.
  Pattern p;
  float scale = 1.f;
  if (pattern_from_name(mat.name, p, scale)) {
    t.pattern = p;
  } else if (tex && !tex->image.empty()) {
    t.pattern = Pattern::kImage;
    t.albedo = Vector3f(0.5f, 0.5f, 0.5f);  // the image alone sets the colour
  } else if (tex && pattern_from_name(tex->name, p, scale)) {
    t.pattern = p;
  } else {
    t.pattern = pattern_of_class(obj.semantic);
  }
  t.scale_m = scale;
  if (t.pattern == Pattern::kChecker) t.albedo2 = t.albedo * 0.04f;
  if (t.pattern == Pattern::kFacade) {
    t.albedo2 = Vector3f(0.015f, 0.02f, 0.028f);
    // A building whose mesh has real windows (objects of the same instance in glass) gets a
    // plain wall pattern rather than painted windows.
    if (obj.instance != 0)
      for (const scenes::Object& other : scene.objects)
        if (other.instance == obj.instance &&
            is_glass(scene.materials.at(static_cast<std::size_t>(other.material)).name)) {
          t.windows = false;
          break;
        }
  }
  return t;
}

Renderer::Renderer(const raycast::World& world, RenderSettings settings)
    : world_(world), settings_(std::move(settings)) {
  settings_.validate();
  const scenes::Scene& scene = world.scene();
  sky_.sun_direction = to_f(scene.sun.direction).normalized();
  sky_.sun_colour = scene.sun.color;
  sky_.zenith = scene.sky.zenith;
  sky_.horizon = scene.sky.horizon;
  sun_intensity_ = scene.sun.intensity;
  sky_intensity_ = scene.sky.intensity;
  std::map<int, std::shared_ptr<const ImageTexture>> images;
  textures_.reserve(scene.objects.size());
  for (std::uint32_t i = 0; i < scene.objects.size(); ++i) {
    Texture t = resolve_texture(scene, i);
    if (t.pattern == Pattern::kImage) {
      const int ti = scene.materials[static_cast<std::size_t>(scene.objects[i].material)].texture;
      auto& img = images[ti];
      if (!img) img = to_image_texture(scene.textures[static_cast<std::size_t>(ti)].image);
      t.image = img;
    }
    textures_.push_back(std::move(t));
    roughness_.push_back(
        scene.materials[static_cast<std::size_t>(scene.objects[i].material)].roughness);
  }
}

RenderOutput Renderer::render(const CameraModel& camera, const SE3& T_world_cam,
                              std::uint64_t noise_seed, int threads) const {
  return render(
      camera, [&](double) { return T_world_cam; }, 0.0, noise_seed, threads);
}

RenderOutput Renderer::render(const CameraModel& camera, const PoseAt& pose_at, double time_s,
                              std::uint64_t noise_seed, int threads) const {
  camera.validate();
  const RenderSettings& s = settings_;
  const int W = camera.width, H = camera.height;
  const int n = s.supersampling;
  const int time_samples = s.motion_blur ? s.motion_samples : 1;

  // The ground-truth pass traces pixel centres at the image time; when there is one sample
  // per pixel and no motion blur it is also the only shaded pass.
  std::vector<Pass> passes;
  const bool single = n == 1 && time_samples == 1;
  passes.push_back({pose_at(time_s), 0.0, 0.0, true, single});
  if (!single) {
    for (int j = 0; j < time_samples; ++j) {
      const double t = time_samples == 1
                           ? time_s
                           : time_s + s.exposure_time_s * ((j + 0.5) / time_samples - 0.5);
      const SE3 T = pose_at(t);
      for (int sy = 0; sy < n; ++sy)
        for (int sx = 0; sx < n; ++sx)
          passes.push_back({T, (sx + 0.5) / n - 0.5, (sy + 0.5) / n - 0.5, false, true});
    }
  }
  const int image_samples = single ? 1 : n * n * time_samples;
  const float sample_weight = 1.0f / static_cast<float>(image_samples);

  RenderOutput out;
  out.depth = cv::Mat::zeros(H, W, CV_32F);
  out.normals = cv::Mat::zeros(H, W, CV_32FC3);
  out.instance = cv::Mat::zeros(H, W, CV_16U);
  out.semantic = cv::Mat::zeros(H, W, CV_16U);
  cv::Mat radiance = cv::Mat::zeros(H, W, CV_32FC3);

  const int tiles_x = (W + kTile - 1) / kTile;
  const int bands = (H + kTile - 1) / kTile;
  const int band_rays = tiles_x * kTile * kTile;
  const int nthreads = std::min(resolve_threads(threads), bands);
  const float fx = static_cast<float>(camera.fx);
  const Vec3 centre = camera.center();
  const Vector3f sun = sky_.sun_direction;
  const Vector3f sun_e = sky_.sun_colour * sun_intensity_;
  const Vector3f sky_e = sky_.ambient() * sky_intensity_;
  const Vector3f haze_colour = sky_.horizon * sky_intensity_;
  const float haze_k = static_cast<float>(1.0 / s.haze_distance_m);
  const float tfar = static_cast<float>(s.max_distance_m);
  const float bias = static_cast<float>(s.shadow_bias_m);
  const float ground_bounce = static_cast<float>(s.ground_bounce);

  std::vector<Scratch> scratch(static_cast<std::size_t>(nthreads));
  std::atomic<int> next_band{0};
  const auto t0 = Clock::now();

  auto worker = [&](int tid) {
    raycast::TracingThreadScope ftz;
    Scratch& sc = scratch[static_cast<std::size_t>(tid)];
    sc.rays.resize(static_cast<std::size_t>(band_rays));
    sc.hits.resize(static_cast<std::size_t>(band_rays));
    sc.dirs_cam.resize(static_cast<std::size_t>(band_rays));
    sc.albedo.resize(static_cast<std::size_t>(band_rays));
    sc.normal.resize(static_cast<std::size_t>(band_rays));
    sc.ndots.resize(static_cast<std::size_t>(band_rays));
    for (int band = next_band++; band < bands; band = next_band++) {
      const int y0 = band * kTile;
      for (const Pass& pass : passes) {
        auto ts = Clock::now();
        const Eigen::Matrix3d R = pass.T_world_cam.linear();
        const Vector3f origin = to_f(pass.T_world_cam * centre);
        for (int i = 0; i < band_rays; ++i) {
          int x, y;
          tile_pixel(i, y0, x, y);
          // Rays past the image edge duplicate the last pixel (their results are dropped).
          x = std::min(x, W - 1);
          y = std::min(y, H - 1);
          const Eigen::Vector3d d = camera.ray_direction(x + pass.ox, y + pass.oy);
          sc.dirs_cam[static_cast<std::size_t>(i)] = d;
          Ray& r = sc.rays[static_cast<std::size_t>(i)];
          r.origin = origin;
          r.direction = (R * d).cast<float>();
          r.tnear = 0.0f;
          r.tfar = tfar;
        }
        world_.intersect(sc.rays.data(), sc.hits.data(), sc.rays.size(),
                         raycast::Coherence::kCoherent);
        sc.rays_traced += sc.rays.size();
        sc.trace_s += seconds_since(ts);

        ts = Clock::now();
        sc.shadow_rays.clear();
        sc.shadow_owner.clear();
        for (int i = 0; i < band_rays; ++i) {
          int x, y;
          tile_pixel(i, y0, x, y);
          if (x >= W || y >= H) continue;
          const Hit& h = sc.hits[static_cast<std::size_t>(i)];
          const Ray& r = sc.rays[static_cast<std::size_t>(i)];
          if (!h.valid()) continue;
          const Vector3f ng = h.facing(r.direction);
          if (pass.ground_truth) {
            const Eigen::Vector3d& dc = sc.dirs_cam[static_cast<std::size_t>(i)];
            out.depth.at<float>(y, x) = static_cast<float>(h.t * dc.z());
            const Eigen::Vector3f nc = (R.transpose().cast<float>() * ng).normalized();
            out.normals.at<cv::Vec3f>(y, x) = cv::Vec3f(nc.x(), nc.y(), nc.z());
            const raycast::ObjectInfo& info = world_.object(h.object);
            out.instance.at<std::uint16_t>(y, x) =
                static_cast<std::uint16_t>(std::min<std::uint32_t>(info.instance, 65535u));
            out.semantic.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(info.semantic);
          }
          if (!pass.shade) continue;
          Vector3f ns = h.normal_shading;
          if (ns.dot(ng) < 0.f) ns = -ns;
          const Vector3f p = r.origin + h.t * r.direction;
          if (s.textures) {
            SurfacePoint sp;
            sp.position = p;
            sp.normal = ng;
            sp.uv = h.uv;
            sp.has_uv = true;
            const float cosv = std::max(0.1f, std::abs(ng.dot(r.direction)));
            sp.footprint_m = h.t / (fx * static_cast<float>(n)) / cosv;
            sc.albedo[static_cast<std::size_t>(i)] = evaluate(textures_[h.object], sp);
          } else {
            sc.albedo[static_cast<std::size_t>(i)] = world_.material(h.object).albedo;
          }
          sc.normal[static_cast<std::size_t>(i)] = ns;
          const float nds = s.shading ? ns.dot(sun) : 0.f;
          sc.ndots[static_cast<std::size_t>(i)] = nds;
          if (s.shading && s.shadows && nds > 0.f && ng.dot(sun) > 0.f) {
            Ray sr;
            sr.origin = p + ng * (bias + 1e-4f * h.t);
            sr.direction = sun;
            sr.tnear = 0.0f;
            sr.tfar = std::numeric_limits<float>::infinity();
            sc.shadow_rays.push_back(sr);
            sc.shadow_owner.push_back(i);
          }
        }
        sc.shade_s += seconds_since(ts);
        if (!pass.shade) continue;

        ts = Clock::now();
        sc.shadow_hit.assign(sc.shadow_rays.size(), 0);
        if (!sc.shadow_rays.empty())
          world_.occluded(sc.shadow_rays.data(), sc.shadow_hit.data(), sc.shadow_rays.size(),
                          raycast::Coherence::kCoherent);
        sc.shadow_traced += sc.shadow_rays.size();
        sc.trace_s += seconds_since(ts);

        ts = Clock::now();
        // Sun visibility: 1 unless a shadow ray was blocked (or the surface faces away).
        for (std::size_t k = 0; k < sc.shadow_owner.size(); ++k)
          if (sc.shadow_hit[k]) sc.ndots[static_cast<std::size_t>(sc.shadow_owner[k])] = 0.f;
        if (s.shadows && s.shading)  // lit pixels that got no shadow ray face away from the sun
          for (int i = 0; i < band_rays; ++i) {
            const Hit& h = sc.hits[static_cast<std::size_t>(i)];
            if (h.valid() &&
                h.facing(sc.rays[static_cast<std::size_t>(i)].direction).dot(sun) <= 0.f)
              sc.ndots[static_cast<std::size_t>(i)] = 0.f;
          }
        for (int i = 0; i < band_rays; ++i) {
          int x, y;
          tile_pixel(i, y0, x, y);
          if (x >= W || y >= H) continue;
          const Hit& h = sc.hits[static_cast<std::size_t>(i)];
          const Ray& r = sc.rays[static_cast<std::size_t>(i)];
          Vector3f L;
          if (!h.valid()) {
            L = s.sky ? Vector3f(sky_.radiance(r.direction) * sky_intensity_) : Vector3f::Zero();
          } else {
            const Vector3f& a = sc.albedo[static_cast<std::size_t>(i)];
            if (!s.shading) {
              L = a;
            } else {
              const Vector3f& nn = sc.normal[static_cast<std::size_t>(i)];
              const float up = nn.z();
              const float sky_w = 0.5f + 0.5f * up + ground_bounce * (0.5f - 0.5f * up);
              const float nds = std::max(0.f, sc.ndots[static_cast<std::size_t>(i)]);
              L = a.cwiseProduct(sun_e * nds + sky_e * sky_w);
              // Glossy materials (roughness below 0.55) reflect the sky: Schlick's Fresnel.
              const float gloss = 1.f - roughness_[h.object];
              if (gloss > 0.45f && s.sky) {  // car paint, glass, signs; not matte surfaces
                const float c = std::max(0.f, -nn.dot(r.direction));
                const float m = 1.f - c, m2 = m * m;
                const float f = 0.04f + 0.96f * m2 * m2 * m;
                const Vector3f refl = r.direction + 2.f * c * nn;
                L += gloss * gloss * f * sky_.radiance(refl.normalized()).cwiseMin(4.f) *
                     sky_intensity_;
              }
            }
            if (s.haze) {
              const float f = 1.f - std::exp(-h.t * haze_k);
              L = L * (1.f - f) + haze_colour * f;
            }
          }
          cv::Vec3f& acc = radiance.at<cv::Vec3f>(y, x);
          acc[0] += sample_weight * L.x();
          acc[1] += sample_weight * L.y();
          acc[2] += sample_weight * L.z();
        }
        sc.shade_s += seconds_since(ts);
      }
    }
  };
  if (nthreads == 1) {
    worker(0);
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < nthreads; ++t) pool.emplace_back(worker, t);
    for (auto& th : pool) th.join();
  }
  const double wall = seconds_since(t0);
  double trace = 0, shade = 0;
  for (const Scratch& sc : scratch) {
    trace += sc.trace_s;
    shade += sc.shade_s;
    out.rays += sc.rays_traced;
    out.shadow_rays += sc.shadow_traced;
  }
  // Split the wall time of the parallel part in the proportion of the threads' busy time.
  const double busy = std::max(1e-12, trace + shade);
  out.timings.trace_s = wall * trace / busy;
  out.timings.shade_s = wall * shade / busy;

  const auto td = Clock::now();
  out.image = develop(radiance, camera, s, noise_seed, nthreads);
  out.timings.develop_s = seconds_since(td);
  return out;
}

std::size_t Renderer::trace_depth_only(const CameraModel& camera, const SE3& T_world_cam,
                                       cv::Mat& depth, int threads) const {
  camera.validate();
  const int W = camera.width, H = camera.height;
  depth = cv::Mat::zeros(H, W, CV_32F);
  const int tiles_x = (W + kTile - 1) / kTile;
  const int bands = (H + kTile - 1) / kTile;
  const int band_rays = tiles_x * kTile * kTile;
  const int nthreads = std::min(resolve_threads(threads), bands);
  const Eigen::Matrix3d R = T_world_cam.linear();
  const Vector3f origin = to_f(T_world_cam * camera.center());
  std::atomic<int> next_band{0};
  std::atomic<std::size_t> hits_total{0};
  auto worker = [&]() {
    raycast::TracingThreadScope ftz;
    std::vector<Ray> rays(static_cast<std::size_t>(band_rays));
    std::vector<Hit> hits(static_cast<std::size_t>(band_rays));
    std::vector<float> dz(static_cast<std::size_t>(band_rays));
    std::size_t n_hits = 0;
    for (int band = next_band++; band < bands; band = next_band++) {
      const int y0 = band * kTile;
      for (int i = 0; i < band_rays; ++i) {
        int x, y;
        tile_pixel(i, y0, x, y);
        const Eigen::Vector3d d = camera.ray_direction(std::min(x, W - 1), std::min(y, H - 1));
        dz[static_cast<std::size_t>(i)] = static_cast<float>(d.z());
        rays[static_cast<std::size_t>(i)] =
            Ray{origin, (R * d).cast<float>(), 0.0f, std::numeric_limits<float>::infinity()};
      }
      world_.intersect(rays.data(), hits.data(), rays.size(), raycast::Coherence::kCoherent);
      for (int i = 0; i < band_rays; ++i) {
        int x, y;
        tile_pixel(i, y0, x, y);
        const Hit& h = hits[static_cast<std::size_t>(i)];
        if (x >= W || y >= H || !h.valid()) continue;
        depth.at<float>(y, x) = h.t * dz[static_cast<std::size_t>(i)];
        ++n_hits;
      }
    }
    hits_total += n_hits;
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < nthreads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  return hits_total;
}

}  // namespace calibench::render
