#include "calibench/render/renderer.hpp"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>

#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/parallel.hpp"
#include "calibench/core/simd.hpp"

namespace calibench::render {

using Eigen::Vector3f;
using raycast::Hit;
using raycast::Ray;
using scenes::SemanticClass;

namespace {

constexpr int kTile = 4;  // 4x4 pixels = one 16-ray packet
/// Material names of the procedural street (scenes/src/street.cpp).
constexpr const char* kStreetPrefix = "street/";

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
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

/// True when some vertex normal differs from its triangle's face normal: only then is the
/// shading normal worth interpolating (flat quads and boxes shade with the face normal).
bool has_smooth_normals(const scenes::Mesh& mesh) {
  if (mesh.normals.size() != mesh.vertices.size() || mesh.normals.empty()) return false;
  for (const auto& tri : mesh.triangles) {
    const Vector3f& a = mesh.vertices[tri[0]];
    const Vector3f face = (mesh.vertices[tri[1]] - a).cross(mesh.vertices[tri[2]] - a);
    const float len = face.norm();
    if (!(len > 0.f)) continue;
    for (int k = 0; k < 3; ++k)
      if (mesh.normals[tri[k]].dot(face) < 0.99999f * len * mesh.normals[tri[k]].norm())
        return true;
  }
  return false;
}

/// Asks for the cache lines of [p, p + bytes) ahead of use (for writing when `write`).
template <bool write>
inline void prefetch_bytes(const void* p, std::size_t bytes) {
  const auto* c = static_cast<const char*>(p);
  const auto* end = c + bytes;
  for (c = reinterpret_cast<const char*>(reinterpret_cast<std::uintptr_t>(c) & ~std::uintptr_t{63});
       c < end; c += 64)
    __builtin_prefetch(c, write ? 1 : 0, 3);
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

/// What shading keeps of one primary ray (a band's rays in tile order).
struct RayRecord {
  Vector3f direction;  // world, unit
  float t;             // hit distance; infinity for a miss
  Vector3f ng;         // geometric normal, unit, facing the ray
  Vector3f ns;         // shading normal, same side as ng
  Vector3f albedo;
  Eigen::Vector2f uv;  // mesh texture coordinates (image textures only)
  float sun_cos;       // max(0, ns . sun) times sun visibility
  std::uint32_t object;
};

/// Scratch buffers of one thread, sized once per render (no allocation per band).
struct Scratch {
  std::vector<RayRecord> rays;
  std::vector<float> dir_z;       // camera-frame z of each primary direction (depth = t * dir_z)
  std::vector<FbmQuery> queries;  // the textures' fbm noise of each ray's hit, and its value
  std::vector<float> noise;
  std::vector<float> haze;           // e^(-t / haze distance) of each ray's hit
  std::vector<SurfacePoint> points;  // the hit of each ray, for its texture
  std::vector<Vector3f> shadow_origin;
  std::vector<int> shadow_owner;
  std::vector<std::uint8_t> shadow_blocked;
  double trace_s = 0, shade_s = 0;
  std::size_t rays_traced = 0, shadow_traced = 0;
};

RTCIntersectContext coherent_context() {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  return context;
}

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
  // The procedural street's own materials ("street/asphalt", "street/facade-2", ...) are drawn
  // with the procedural pattern their name gives: it carries detail at every scale and filters
  // it by the pixel footprint, where the street's small image textures are stand-ins. Any
  // other material with an image texture shows that image, whatever its name.
  Pattern p;
  float scale = 1.f;
  const bool street_material = starts_with(mat.name, kStreetPrefix);
  const bool has_image = tex && !tex->image.empty();
  if ((street_material || !has_image) && pattern_from_name(mat.name, p, scale)) {
    t.pattern = p;
  } else if (has_image) {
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

/// Pixel-centre directions (row-major) of one camera, and the camera they belong to.
struct Renderer::DirectionCache {
  struct Table {
    CameraModel camera;
    std::vector<Vector3f> directions;
    /// The same directions in the renderer's tile order (band, 4x4 tile, lane; pixels past
    /// the image edge clamped to it), one array per axis, so that a tile's 16 directions are
    /// contiguous and the packet set-up runs in vector registers.
    std::vector<float> tile_x, tile_y, tile_z;
  };
  std::mutex mutex;
  std::shared_ptr<const Table> table;

  static bool same_rays(const CameraModel& a, const CameraModel& b) {
    return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
           a.cx == b.cx && a.cy == b.cy && a.distortion == b.distortion;
  }
  std::shared_ptr<const Table> get(const CameraModel& camera) {
    const std::lock_guard<std::mutex> lock(mutex);
    if (!table || !same_rays(table->camera, camera)) {
      auto t = std::make_shared<Table>();
      t->camera = camera;
      t->directions.resize(static_cast<std::size_t>(camera.width) * camera.height);
      for (int y = 0; y < camera.height; ++y)
        for (int x = 0; x < camera.width; ++x)
          t->directions[static_cast<std::size_t>(y) * camera.width + x] =
              camera.ray_direction(x, y).cast<float>();
      const int tiles_x = (camera.width + kTile - 1) / kTile;
      const int bands = (camera.height + kTile - 1) / kTile;
      const std::size_t n = static_cast<std::size_t>(bands) * tiles_x * kTile * kTile;
      t->tile_x.resize(n);
      t->tile_y.resize(n);
      t->tile_z.resize(n);
      for (int band = 0; band < bands; ++band)
        for (int tile = 0; tile < tiles_x; ++tile)
          for (int k = 0; k < kTile * kTile; ++k) {
            const int x = std::min(tile * kTile + k % kTile, camera.width - 1);
            const int y = std::min(band * kTile + k / kTile, camera.height - 1);
            const Vector3f& d = t->directions[static_cast<std::size_t>(y) * camera.width + x];
            const std::size_t i =
                (static_cast<std::size_t>(band) * tiles_x + tile) * kTile * kTile + k;
            t->tile_x[i] = d.x();
            t->tile_y[i] = d.y();
            t->tile_z[i] = d.z();
          }
      table = std::move(t);
    }
    return table;
  }
};

/// Up to kSize sets of output buffers; a set is free again when the pool holds the only
/// reference to each of its Mats (the caller has dropped its RenderOutput).
struct Renderer::BufferPool {
  static constexpr std::size_t kSize = 4;
  std::mutex mutex;
  std::vector<RenderOutput> sets;
  std::vector<std::unique_ptr<Scratch>> scratch;  // per-thread ray records of finished renders

  std::unique_ptr<Scratch> take_scratch() {
    const std::lock_guard<std::mutex> lock(mutex);
    if (scratch.empty()) return std::make_unique<Scratch>();
    std::unique_ptr<Scratch> sc = std::move(scratch.back());
    scratch.pop_back();
    return sc;
  }
  void give_back(std::vector<std::unique_ptr<Scratch>>& used) {
    const std::lock_guard<std::mutex> lock(mutex);
    for (auto& sc : used)
      if (scratch.size() < 2 * kSize) scratch.push_back(std::move(sc));
  }

  static bool released(const cv::Mat& m) {
    // The reference count is changed atomically by other threads: read it the same way.
    return m.u == nullptr || CV_XADD(&m.u->refcount, 0) == 1;
  }
  static bool released(const RenderOutput& o) {
    return released(o.image) && released(o.depth) && released(o.normals) && released(o.instance) &&
           released(o.semantic) && released(o.radiance);
  }
  static RenderOutput share(const RenderOutput& o) {
    RenderOutput out;
    out.image = o.image;
    out.depth = o.depth;
    out.normals = o.normals;
    out.instance = o.instance;
    out.semantic = o.semantic;
    out.radiance = o.radiance;
    return out;
  }
  /// Buffers for a W x H frame: a released set of that size, else a new set (pooled while the
  /// pool has room). render() sizes them.
  RenderOutput take(int W, int H) {
    const std::lock_guard<std::mutex> lock(mutex);
    for (const RenderOutput& set : sets)
      if (set.depth.cols == W && set.depth.rows == H && released(set)) return share(set);
    if (sets.size() == kSize) {
      // Replace a released set of another size, if any; else the caller gets its own.
      auto it = std::find_if(sets.begin(), sets.end(),
                             [](const RenderOutput& set) { return released(set); });
      if (it == sets.end()) return {};
      sets.erase(it);
    }
    RenderOutput set;
    set.image.create(H, W, CV_8UC3);
    set.depth.create(H, W, CV_32F);
    set.normals.create(H, W, CV_32FC3);
    set.instance.create(H, W, CV_16U);
    set.semantic.create(H, W, CV_16U);
    set.radiance.create(H, W, CV_32FC3);
    sets.push_back(set);
    return share(set);
  }
};

Renderer::Renderer(const raycast::World& world, RenderSettings settings)
    : world_(world),
      settings_(std::move(settings)),
      directions_(std::make_shared<DirectionCache>()),
      buffers_(std::make_shared<BufferPool>()) {
  settings_.validate();
  const scenes::Scene& scene = world.scene();
  sky_.sun_direction = to_f(scene.sun.direction).normalized();
  sky_.sun_colour = scene.sun.color;
  sky_.zenith = scene.sky.zenith;
  sky_.horizon = scene.sky.horizon;
  sun_intensity_ = scene.sun.intensity;
  sky_intensity_ = scene.sky.intensity;
  std::map<int, std::shared_ptr<const ImageTexture>> images;
  objects_.reserve(scene.objects.size());
  for (std::uint32_t i = 0; i < scene.objects.size(); ++i) {
    const scenes::Object& obj = scene.objects[i];
    const scenes::Material& mat = scene.materials[static_cast<std::size_t>(obj.material)];
    ObjectLook look;
    look.texture = resolve_texture(scene, i);
    if (look.texture.pattern != Pattern::kImage)
      look.texture.scale_m *= static_cast<float>(settings_.texture_scale);
    look.texture.contrast = static_cast<float>(settings_.texture_contrast);
    look.texture.detail = static_cast<float>(settings_.texture_detail);
    look.texture.wear = static_cast<float>(settings_.road_wear);
    prepare(look.texture);
    look.fbm = fbm_rule(look.texture);
    if (look.texture.pattern == Pattern::kImage) {
      auto& img = images[mat.texture];
      if (!img) img = to_image_texture(scene.textures[static_cast<std::size_t>(mat.texture)].image);
      look.texture.image = img;
      look.uv = obj.mesh.uvs.size() == obj.mesh.vertices.size() && !obj.mesh.uvs.empty();
    }
    look.albedo = mat.albedo;
    look.gloss = 1.f - mat.roughness;
    look.instance = static_cast<std::uint16_t>(std::min<std::uint32_t>(obj.instance, 65535u));
    look.semantic = static_cast<std::uint16_t>(obj.semantic);
    look.smooth_normals = has_smooth_normals(obj.mesh);
    objects_.push_back(std::move(look));
  }
}

/// What every thread of one render() shares.
struct Renderer::FrameJob {
  const CameraModel* camera;
  const std::vector<Pass>* passes;
  bool single;
  float sample_weight;
  RenderOutput* out;
  float footprint_per_m;
  const DirectionCache::Table* centres;
  std::vector<std::unique_ptr<Scratch>>* scratch;
  struct Band;
};

/// One band of rows on one worker: what its stages share, named as the stages use it, and the
/// stages in the order trace_band runs them for each pass: primary rays, hit completion (with
/// the ground truth), textures and shadow-ray origins, shadow rays, lighting. Every stage is
/// inlined into trace_band, so its AVX2 clone holds them all, as when they were one function.
struct Renderer::FrameJob::Band {
  const RenderSettings& s;
  const CameraModel& camera;
  const int W, H;
  const bool single;
  const float sample_weight;
  RenderOutput& out;
  cv::Mat& radiance;
  const int band, y0, tiles_x, band_rays;
  const float footprint_per_m;
  const Vec3 centre;
  const Sky& sky_;
  const float sky_intensity_;
  const std::vector<ObjectLook>& objects_;
  const Vector3f sun, sun_e, sky_e, haze_colour;
  const float haze_k, tfar, bias, ground_bounce;
  const bool cast_shadows;
  const RTCScene rtc;
  const int width;
  const scenes::Scene& scene;
  const DirectionCache::Table* centres;
  Scratch& sc;
  const bool streams;
  RTCIntersectContext context;
  alignas(64) RTCRayHit16 packets[raycast::kStreamPackets];
  alignas(64) int valids[raycast::kStreamPackets * 16];
  // Of the current pass (begin_pass).
  Eigen::Matrix3f Rf, Rt;
  Vector3f origin;
  bool at_centres = false, textured = false;
  float* gt_depth[kTile];
  float* gt_normals[kTile];
  std::uint16_t* gt_instance[kTile];
  std::uint16_t* gt_semantic[kTile];

  Band(const Renderer& r, const FrameJob& job, int band_index, int tid)
      : s(r.settings_),
        camera(*job.camera),
        W(camera.width),
        H(camera.height),
        single(job.single),
        sample_weight(job.sample_weight),
        out(*job.out),
        radiance(out.radiance),
        band(band_index),
        y0(band_index * kTile),
        tiles_x((W + kTile - 1) / kTile),
        band_rays(tiles_x * kTile * kTile),
        footprint_per_m(job.footprint_per_m),
        centre(camera.center()),
        sky_(r.sky_),
        sky_intensity_(r.sky_intensity_),
        objects_(r.objects_),
        sun(r.sky_.sun_direction),
        sun_e(r.sky_.sun_colour * r.sun_intensity_),
        sky_e(r.sky_.ambient() * r.sky_intensity_),
        haze_colour(r.sky_.horizon * r.sky_intensity_),
        haze_k(static_cast<float>(1.0 / s.haze_distance_m)),
        tfar(static_cast<float>(s.max_distance_m)),
        bias(static_cast<float>(s.shadow_bias_m)),
        ground_bounce(static_cast<float>(s.ground_bounce)),
        cast_shadows(s.shading && s.shadows),
        rtc(r.world_.rtc_scene()),
        width(r.world_.packet_width()),
        scene(r.world_.scene()),
        centres(job.centres),
        sc(*(*job.scratch)[static_cast<std::size_t>(tid)]),
        streams(raycast::use_streams()),
        context(coherent_context()) {
    sc.rays.resize(static_cast<std::size_t>(band_rays));
    sc.dir_z.resize(static_cast<std::size_t>(band_rays));
    sc.queries.resize(static_cast<std::size_t>(band_rays));
    sc.noise.resize(static_cast<std::size_t>(band_rays));
    sc.haze.resize(static_cast<std::size_t>(band_rays));
    sc.points.resize(static_cast<std::size_t>(band_rays));
    sc.shadow_origin.resize(static_cast<std::size_t>(band_rays));
    sc.shadow_owner.resize(static_cast<std::size_t>(band_rays));
    // Hit completion reads every lane's normal, also where Embree wrote none (a miss): zeros,
    // never indeterminate values.
    std::memset(packets, 0, sizeof packets);
  }

  /// The pass's rotation and camera centre, and the band's rows of the ground-truth images.
  __attribute__((always_inline)) void begin_pass(const Pass& pass) {
    const Eigen::Matrix3d R = pass.T_world_cam.linear();
    Rf = R.cast<float>();
    Rt = Rf.transpose();
    origin = to_f(pass.T_world_cam * centre);
    at_centres = pass.ox == 0.0 && pass.oy == 0.0;
    textured = pass.shade && s.textures;
    // The band's rows of the ground-truth images, looked up once (rows past the image are
    // never written: their lanes are masked off).
    for (int row = 0; row < kTile; ++row) {
      const int y = std::min(y0 + row, H - 1);
      gt_depth[row] = out.depth.ptr<float>(y);
      gt_normals[row] = out.normals.ptr<float>(y);
      gt_instance[row] = out.instance.ptr<std::uint16_t>(y);
      gt_semantic[row] = out.semantic.ptr<std::uint16_t>(y);
    }
  }

  /// Prefetches for the stream after the one starting at tile0.
  __attribute__((always_inline)) void prefetch_next_stream(const Pass& pass, int tile0) {
    // The next stream's direction-table entries and ground-truth pixels, asked for while
    // Embree traces this one: between two streams its traversal has swept them out of the
    // caches, and the hardware prefetchers lose the 19 sequential streams (perf: a load
    // of the table was the band loop's most expensive line).
    if (const int next = tile0 + raycast::kStreamPackets; next < tiles_x) {
      const int n_tiles = std::min(raycast::kStreamPackets, tiles_x - next);
      if (at_centres) {
        const std::size_t base = static_cast<std::size_t>(band * tiles_x + next) * kTile * kTile;
        const std::size_t bytes = sizeof(float) * n_tiles * kTile * kTile;
        prefetch_bytes<false>(centres->tile_x.data() + base, bytes);
        prefetch_bytes<false>(centres->tile_y.data() + base, bytes);
        prefetch_bytes<false>(centres->tile_z.data() + base, bytes);
      }
      if (pass.ground_truth) {
        const int x0 = next * kTile, nx = std::min(W, x0 + n_tiles * kTile) - x0;
        for (int row = 0; row < kTile && y0 + row < H; ++row) {
          prefetch_bytes<true>(gt_depth[row] + x0, sizeof(float) * nx);
          prefetch_bytes<true>(gt_normals[row] + 3 * x0, 3 * sizeof(float) * nx);
          prefetch_bytes<true>(gt_instance[row] + x0, sizeof(std::uint16_t) * nx);
          prefetch_bytes<true>(gt_semantic[row] + x0, sizeof(std::uint16_t) * nx);
        }
      }
    }
  }

  /// Primary rays: one coherent 16-ray packet per 4x4 tile of the stream tile0 .. tile0 + group;
  /// lanes past the image edge are masked off.
  __attribute__((always_inline)) void primary_rays(const Pass& pass, int tile0, int group) {
    for (int g = 0; g < group; ++g) {
      const int tile = tile0 + g;
      RTCRayHit16& packet = packets[g];
      int* const valid = valids + 16 * g;
      const bool interior = tile * kTile + kTile <= W && y0 + kTile <= H;
      if (interior && at_centres) {
        // The tile's directions from the tile-order table, rotated into the world as
        // Eigen's Rf * d does it (r0 d0 + (r1 d1 + r2 d2): the same bits), field by field
        // in loops the compiler vectorises (set_rayhit_lane per lane keeps them scalar:
        // callgrind, 3% more instructions per frame).
        const std::size_t base = static_cast<std::size_t>(band * tiles_x + tile) * kTile * kTile;
        const float* __restrict cx = centres->tile_x.data() + base;
        const float* __restrict cy = centres->tile_y.data() + base;
        const float* __restrict cz = centres->tile_z.data() + base;
        float* __restrict dz_cam = sc.dir_z.data() + tile * kTile * kTile;
        for (int k = 0; k < kTile * kTile; ++k) {
          const float dx = cx[k], dy = cy[k], dz = cz[k];
          packet.ray.org_x[k] = origin.x();
          packet.ray.org_y[k] = origin.y();
          packet.ray.org_z[k] = origin.z();
          packet.ray.dir_x[k] = Rf(0, 0) * dx + (Rf(0, 1) * dy + Rf(0, 2) * dz);
          packet.ray.dir_y[k] = Rf(1, 0) * dx + (Rf(1, 1) * dy + Rf(1, 2) * dz);
          packet.ray.dir_z[k] = Rf(2, 0) * dx + (Rf(2, 1) * dy + Rf(2, 2) * dz);
          valid[k] = -1;
          dz_cam[k] = dz;
        }
        raycast::set_ray_lanes_common(packet.ray, 0, kTile * kTile, 0.0f, tfar, 0u);
        raycast::reset_hit_lanes(packet, 0, kTile * kTile);
        for (int k = 0; k < kTile * kTile; ++k)
          sc.rays[static_cast<std::size_t>(tile * kTile * kTile + k)].direction =
              Vector3f(packet.ray.dir_x[k], packet.ray.dir_y[k], packet.ray.dir_z[k]);
        continue;
      }
      for (int k = 0; k < kTile * kTile; ++k) {
        const int kx = tile * kTile + (k & (kTile - 1)), ky = y0 + k / kTile;
        const int x = interior ? kx : std::min(kx, W - 1);
        const int y = interior ? ky : std::min(ky, H - 1);
        valid[k] = interior || (kx < W && ky < H) ? -1 : 0;
        const Vector3f d =
            at_centres ? centres->directions[static_cast<std::size_t>(y) * W + x]
                       : Vector3f(camera.ray_direction(x + pass.ox, y + pass.oy).cast<float>());
        const Vector3f dw = Rf * d;
        RayRecord& r = sc.rays[static_cast<std::size_t>(tile * kTile * kTile + k)];
        r.direction = dw;
        sc.dir_z[static_cast<std::size_t>(tile * kTile * kTile + k)] = d.z();
        raycast::set_rayhit_lane(packet, k, origin.x(), origin.y(), origin.z(), dw.x(), dw.y(),
                                 dw.z(), 0.0f, tfar, static_cast<unsigned>(k));
      }
    }
  }

  /// The stream through Embree at its native width (CALIBENCH_PACKETS=1: tile by tile).
  __attribute__((always_inline)) void intersect(int group) {
    if (streams)
      raycast::intersect16_stream(valids, rtc, &context, packets, group, width);
    else
      for (int g = 0; g < group; ++g)
        raycast::intersect16(valids + 16 * g, rtc, &context, packets[g], width);
  }

  /// Hit completion of the stream: ray records, ground truth, texture queries.
  __attribute__((always_inline)) void complete_hits(const Pass& pass, int tile0, int group) {
    for (int g = 0; g < group; ++g) {
      const int tile = tile0 + g;
      const RTCRayHit16& packet = packets[g];
      const int* const valid = valids + 16 * g;
      // Hit completion, only what shading and the ground truth need. First, for all 16
      // lanes in loops the compiler vectorises: the geometric normals, unit and facing the
      // ray; the ground truth (depth, camera-frame normal); the surface point and pixel
      // footprint of the textures, and the surface coordinates of their noise. The
      // arithmetic follows Eigen's operation order (dot products, norms and 3x3 products:
      // x0 y0 + (x1 y1 + x2 y2)), so the bits are those of the per-hit expressions.
      // Missed lanes compute values nothing reads.
      alignas(64) float gx[kTile * kTile], gy[kTile * kTile], gz[kTile * kTile];
      for (int k = 0; k < kTile * kTile; ++k) {
        float nx = packet.hit.Ng_x[k], ny = packet.hit.Ng_y[k], nz = packet.hit.Ng_z[k];
        const float len = std::sqrt(nx * nx + (ny * ny + nz * nz));
        const bool ok = len > 0.f;
        nx = ok ? nx / len : 0.f;
        ny = ok ? ny / len : 0.f;
        nz = ok ? nz / len : 1.f;
        const float facing =
            nx * packet.ray.dir_x[k] + (ny * packet.ray.dir_y[k] + nz * packet.ray.dir_z[k]);
        gx[k] = facing > 0.f ? -nx : nx;
        gy[k] = facing > 0.f ? -ny : ny;
        gz[k] = facing > 0.f ? -nz : nz;
      }
      alignas(64) float depth[kTile * kTile], cam_x[kTile * kTile], cam_y[kTile * kTile],
          cam_z[kTile * kTile];
      alignas(64) float px[kTile * kTile], py[kTile * kTile], pz[kTile * kTile],
          foot[kTile * kTile], su[kTile * kTile], sv[kTile * kTile];
      const float* const dz_cam = sc.dir_z.data() + tile * kTile * kTile;
      for (int k = 0; k < kTile * kTile; ++k) {
        const float t = packet.ray.tfar[k];
        const float dx = packet.ray.dir_x[k], dy = packet.ray.dir_y[k], dz = packet.ray.dir_z[k];
        const float nx = gx[k], ny = gy[k], nz = gz[k];
        depth[k] = t * dz_cam[k];
        cam_x[k] = Rt(0, 0) * nx + (Rt(0, 1) * ny + Rt(0, 2) * nz);
        cam_y[k] = Rt(1, 0) * nx + (Rt(1, 1) * ny + Rt(1, 2) * nz);
        cam_z[k] = Rt(2, 0) * nx + (Rt(2, 1) * ny + Rt(2, 2) * nz);
        px[k] = origin.x() + t * dx;
        py[k] = origin.y() + t * dy;
        pz[k] = origin.z() + t * dz;
        const float cosv = std::max(0.1f, std::abs(nx * dx + (ny * dy + nz * dz)));
        foot[k] = t * footprint_per_m / cosv;
        const bool floor = is_floor(nz);
        const float along = along_wall(px[k], py[k], nx, ny);
        su[k] = floor ? px[k] : along;
        sv[k] = floor ? py[k] : pz[k];
      }
      for (int k = 0; k < kTile * kTile; ++k) {
        const int i = tile * kTile * kTile + k;
        RayRecord& r = sc.rays[static_cast<std::size_t>(i)];
        const std::uint32_t object = packet.hit.geomID[k];
        const int x = tile * kTile + (k & (kTile - 1)), row = k / kTile;
        if (!valid[k] || object == RTC_INVALID_GEOMETRY_ID) {
          r.object = Hit::kNone;
          r.t = std::numeric_limits<float>::infinity();
          sc.queries[static_cast<std::size_t>(i)].octaves = 0;
          if (valid[k] && pass.ground_truth) {
            gt_depth[row][x] = 0.f;
            float* np = gt_normals[row] + 3 * x;
            np[0] = np[1] = np[2] = 0.f;
            gt_instance[row][x] = 0;
            gt_semantic[row][x] = 0;
          }
          continue;
        }
        r.object = object;
        r.t = packet.ray.tfar[k];
        const Vector3f ng(gx[k], gy[k], gz[k]);
        r.ng = ng;
        r.ns = ng;
        const ObjectLook& look = objects_[object];
        if (look.smooth_normals || look.uv) {
          const scenes::Mesh& mesh = scene.objects[object].mesh;
          const auto& tri = mesh.triangles[packet.hit.primID[k]];
          const float u = packet.hit.u[k], v = packet.hit.v[k], w0 = 1.f - u - v;
          if (look.smooth_normals) {
            const Vector3f sn =
                w0 * mesh.normals[tri[0]] + u * mesh.normals[tri[1]] + v * mesh.normals[tri[2]];
            const float sl = sn.norm();
            if (sl > 0.f) r.ns = sn.dot(ng) < 0.f ? Vector3f(-sn / sl) : Vector3f(sn / sl);
          }
          if (look.uv)  // texture coordinates only for image textures
            r.uv = w0 * mesh.uvs[tri[0]] + u * mesh.uvs[tri[1]] + v * mesh.uvs[tri[2]];
        }
        if (pass.ground_truth) {
          gt_depth[row][x] = depth[k];
          float* np = gt_normals[row] + 3 * x;  // a rotation of a unit vector
          np[0] = cam_x[k];
          np[1] = cam_y[k];
          np[2] = cam_z[k];
          gt_instance[row][x] = look.instance;
          gt_semantic[row][x] = look.semantic;
        }
        FbmQuery& query = sc.queries[static_cast<std::size_t>(i)];
        if (textured) {
          SurfacePoint& sp = sc.points[static_cast<std::size_t>(i)];
          sp.position = Vector3f(px[k], py[k], pz[k]);
          sp.normal = ng;
          sp.has_uv = look.uv;
          if (look.uv) sp.uv = r.uv;
          sp.footprint_m = foot[k];
          const FbmRule::Side& side = is_floor(gz[k]) ? look.fbm.floor : look.fbm.wall;
          query.x = su[k] * side.scale;
          query.y = sv[k] * side.scale;
          query.footprint = foot[k];
          query.octaves = side.octaves;
          query.seed = side.seed;
        } else {
          query.octaves = 0;
        }
      }
    }
  }

  /// Textures and the shadow rays that lit surfaces need. The textures' fbm noise, asked for in
  /// hit completion, is evaluated for the whole band at once (fbm_batch: eight pixels at a time
  /// in AVX2), then each pattern with its value. Returns the number of shadow rays.
  __attribute__((always_inline)) std::size_t shade(const Pass& pass) {
    if (textured)
      fbm_batch(sc.queries.data(), static_cast<std::size_t>(band_rays), sc.noise.data());
    std::size_t n_shadow = 0;
    for (int i = 0; pass.shade && i < band_rays; ++i) {
      RayRecord& r = sc.rays[static_cast<std::size_t>(i)];
      if (r.object == Hit::kNone) continue;
      const ObjectLook& look = objects_[r.object];
      r.albedo = textured ? evaluate(look.texture, sc.points[static_cast<std::size_t>(i)],
                                     sc.noise[static_cast<std::size_t>(i)])
                          : look.albedo;
      const float nds = s.shading ? r.ns.dot(sun) : 0.f;
      r.sun_cos = std::max(0.f, nds);
      // A surface facing away from the sun (by its geometric normal) is in its own shadow.
      if (cast_shadows && r.ng.dot(sun) <= 0.f) r.sun_cos = 0.f;
      if (cast_shadows && r.sun_cos > 0.f) {
        const Vector3f p = origin + r.t * r.direction;
        sc.shadow_origin[n_shadow] = p + r.ng * (bias + 1e-4f * r.t);
        sc.shadow_owner[n_shadow++] = i;
      }
    }
    return n_shadow;
  }

  /// Shadow rays toward the sun, compacted and in tile order: coherent streams of 64.
  __attribute__((always_inline)) void trace_shadows(std::size_t n_shadow) {
    sc.shadow_blocked.resize(n_shadow);
    raycast::occluded_toward(rtc, &context, sc.shadow_origin.data(), n_shadow, sun, 0.0f,
                             std::numeric_limits<float>::infinity(), sc.shadow_blocked.data(),
                             width);
    for (std::size_t k = 0; k < n_shadow; ++k)
      if (sc.shadow_blocked[k]) sc.rays[static_cast<std::size_t>(sc.shadow_owner[k])].sun_cos = 0.f;
    sc.shadow_traced += n_shadow;
  }

  /// Lighting: sun + sky (+ Fresnel sky reflection on glossy materials), haze.
  __attribute__((always_inline)) void light() {
    float* rad_row[kTile];
    for (int row = 0; row < kTile; ++row)
      rad_row[row] = radiance.ptr<float>(std::min(y0 + row, H - 1));
    // The haze's e^(-t / haze distance) in a loop of its own: a libm call in the lighting
    // loop spilled all of its vector registers at every hit.
    if (s.haze)
      for (int i = 0; i < band_rays; ++i) {
        const RayRecord& r = sc.rays[static_cast<std::size_t>(i)];
        if (r.object != Hit::kNone) sc.haze[static_cast<std::size_t>(i)] = std::exp(-r.t * haze_k);
      }
    for (int i = 0; i < band_rays; ++i) {
      const int x = (i / (kTile * kTile)) * kTile + (i & (kTile - 1));
      const int row = (i / kTile) & (kTile - 1);
      if (x >= W || y0 + row >= H) continue;
      const RayRecord& r = sc.rays[static_cast<std::size_t>(i)];
      Vector3f L;
      if (r.object == Hit::kNone) {
        L = s.sky ? Vector3f(sky_.radiance(r.direction) * sky_intensity_) : Vector3f::Zero();
      } else if (!s.shading) {
        L = r.albedo;
      } else {
        const Vector3f& nn = r.ns;
        const float up = nn.z();
        const float sky_w = 0.5f + 0.5f * up + ground_bounce * (0.5f - 0.5f * up);
        L = r.albedo.cwiseProduct(sun_e * r.sun_cos + sky_e * sky_w);
        // Glossy materials (roughness below 0.55) reflect the sky: Schlick's Fresnel.
        const float gloss = objects_[r.object].gloss;
        if (gloss > 0.45f && s.sky) {  // car paint, glass, signs; not matte surfaces
          const float c = std::max(0.f, -nn.dot(r.direction));
          const float m = 1.f - c, m2 = m * m;
          const float f = 0.04f + 0.96f * m2 * m2 * m;
          const Vector3f refl = r.direction + 2.f * c * nn;
          L += gloss * gloss * f * sky_.radiance(refl.normalized()).cwiseMin(4.f) * sky_intensity_;
        }
      }
      if (r.object != Hit::kNone && s.haze) {
        const float f = 1.f - sc.haze[static_cast<std::size_t>(i)];
        L = L * (1.f - f) + haze_colour * f;
      }
      float* acc = rad_row[row] + 3 * x;
      if (single) {
        acc[0] = L.x();
        acc[1] = L.y();
        acc[2] = L.z();
      } else {
        acc[0] += sample_weight * L.x();
        acc[1] += sample_weight * L.y();
        acc[2] += sample_weight * L.z();
      }
    }
  }
};

// The per-pixel work of a frame: primary rays, ground truth, textures, shadow rays, lighting.
// Compiled for AVX2 + FMA as well as for the baseline ISA and chosen when the program loads
// (CALIBENCH_CLONES): about 1.3x faster frames here. FMA contraction is off for these sources
// (render/CMakeLists.txt), so both versions compute the same bits.
CALIBENCH_CLONES
void Renderer::trace_band(const FrameJob& job, int band, int tid) const {
  raycast::TracingThreadScope ftz;
  FrameJob::Band b(*this, job, band, tid);
  for (const Pass& pass : *job.passes) {
    // Primary rays: four tiles side by side (16x4 pixels) are traced as one stream
    // (raycast::intersect16_stream), then their hits completed.
    auto ts = Clock::now();
    b.begin_pass(pass);
    for (int tile0 = 0; tile0 < b.tiles_x; tile0 += raycast::kStreamPackets) {
      const int group = std::min(raycast::kStreamPackets, b.tiles_x - tile0);
      b.prefetch_next_stream(pass, tile0);
      b.primary_rays(pass, tile0, group);
      b.intersect(group);
      b.complete_hits(pass, tile0, group);
    }
    b.sc.rays_traced += static_cast<std::size_t>(b.W * std::min(kTile, b.H - b.y0));
    b.sc.trace_s += seconds_since(ts);

    ts = Clock::now();
    const std::size_t n_shadow = b.shade(pass);
    b.sc.shade_s += seconds_since(ts);
    if (!pass.shade) continue;

    ts = Clock::now();
    b.trace_shadows(n_shadow);
    b.sc.trace_s += seconds_since(ts);

    ts = Clock::now();
    b.light();
    b.sc.shade_s += seconds_since(ts);
  }
}

RenderOutput Renderer::render(const CameraModel& camera, const SE3& T_world_cam,
                              std::uint64_t noise_seed, int threads) const {
  return render(
      camera, [&](double) { return T_world_cam; }, 0.0, noise_seed, threads);
}

RenderOutput Renderer::render(const CameraModel& camera, const PoseAt& pose_at, double time_s,
                              std::uint64_t noise_seed, int threads) const {
  RenderOutput out = buffers_->take(camera.width, camera.height);
  render(camera, pose_at, time_s, noise_seed, out, threads);
  return out;
}

void Renderer::render(const CameraModel& camera, const PoseAt& pose_at, double time_s,
                      std::uint64_t noise_seed, RenderOutput& out, int threads) const {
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

  // The ground-truth pass writes every pixel (zeros where rays miss), and a single pass
  // every radiance pixel; several passes accumulate into zeros.
  out.depth.create(H, W, CV_32F);
  out.normals.create(H, W, CV_32FC3);
  out.instance.create(H, W, CV_16U);
  out.semantic.create(H, W, CV_16U);
  out.radiance.create(H, W, CV_32FC3);
  if (!single) out.radiance.setTo(cv::Scalar::all(0));
  out.rays = out.shadow_rays = 0;
  out.timings = {};
  cv::Mat& radiance = out.radiance;

  const int bands = (H + kTile - 1) / kTile;
  const int nthreads = parallel_workers(static_cast<std::size_t>(bands), threads);
  // Width of a sample's footprint per metre of distance, head-on: 1 / (fx * n).
  const float footprint_per_m = 1.0f / (static_cast<float>(camera.fx) * static_cast<float>(n));
  const std::shared_ptr<const DirectionCache::Table> centres = directions_->get(camera);

  std::vector<std::unique_ptr<Scratch>> scratch(static_cast<std::size_t>(nthreads));
  for (auto& sc : scratch) {
    sc = buffers_->take_scratch();
    sc->trace_s = sc->shade_s = 0;
    sc->rays_traced = sc->shadow_traced = 0;
  }
  const auto t0 = Clock::now();

  const FrameJob job{&camera, &passes,         single,        sample_weight,
                     &out,    footprint_per_m, centres.get(), &scratch};
  parallel_for(static_cast<std::size_t>(bands), nthreads, [&](std::size_t band, int worker) {
    trace_band(job, static_cast<int>(band), worker);
  });
  const double wall = seconds_since(t0);
  double trace = 0, shade = 0;
  for (const auto& sc : scratch) {
    trace += sc->trace_s;
    shade += sc->shade_s;
    out.rays += sc->rays_traced;
    out.shadow_rays += sc->shadow_traced;
  }
  buffers_->give_back(scratch);
  // Split the wall time of the parallel part in the proportion of the threads' busy time.
  const double busy = std::max(1e-12, trace + shade);
  out.timings.trace_s = wall * trace / busy;
  out.timings.shade_s = wall * shade / busy;

  const auto td = Clock::now();
  develop(radiance, camera, s, noise_seed, out.image, nthreads);
  out.timings.develop_s = seconds_since(td);
}

std::size_t Renderer::trace_depth_only(const CameraModel& camera, const SE3& T_world_cam,
                                       cv::Mat& depth, int threads) const {
  camera.validate();
  const int W = camera.width, H = camera.height;
  depth = cv::Mat::zeros(H, W, CV_32F);
  const int tiles_x = (W + kTile - 1) / kTile;
  const int bands = (H + kTile - 1) / kTile;
  const int band_rays = tiles_x * kTile * kTile;
  const int nthreads = parallel_workers(static_cast<std::size_t>(bands), threads);
  const Eigen::Matrix3d R = T_world_cam.linear();
  const Vector3f origin = to_f(T_world_cam * camera.center());
  // Ray and hit buffers per worker; hits counted per worker and summed.
  struct Buffers {
    std::vector<Ray> rays;
    std::vector<Hit> hits;
    std::vector<float> dz;
    std::size_t n_hits = 0;
  };
  std::vector<Buffers> buffers(static_cast<std::size_t>(nthreads));
  for (Buffers& b : buffers) {
    b.rays.resize(static_cast<std::size_t>(band_rays));
    b.hits.resize(static_cast<std::size_t>(band_rays));
    b.dz.resize(static_cast<std::size_t>(band_rays));
  }
  parallel_for(static_cast<std::size_t>(bands), nthreads, [&](std::size_t band, int worker) {
    const raycast::TracingThreadScope ftz;
    Buffers& b = buffers[static_cast<std::size_t>(worker)];
    const int y0 = static_cast<int>(band) * kTile;
    for (int i = 0; i < band_rays; ++i) {
      int x, y;
      tile_pixel(i, y0, x, y);
      const Eigen::Vector3d d = camera.ray_direction(std::min(x, W - 1), std::min(y, H - 1));
      b.dz[static_cast<std::size_t>(i)] = static_cast<float>(d.z());
      b.rays[static_cast<std::size_t>(i)] =
          Ray{origin, (R * d).cast<float>(), 0.0f, std::numeric_limits<float>::infinity()};
    }
    world_.intersect(b.rays.data(), b.hits.data(), b.rays.size(), raycast::Coherence::kCoherent);
    for (int i = 0; i < band_rays; ++i) {
      int x, y;
      tile_pixel(i, y0, x, y);
      const Hit& h = b.hits[static_cast<std::size_t>(i)];
      if (x >= W || y >= H || !h.valid()) continue;
      depth.at<float>(y, x) = h.t * b.dz[static_cast<std::size_t>(i)];
      ++b.n_hits;
    }
  });
  std::size_t hits_total = 0;
  for (const Buffers& b : buffers) hits_total += b.n_hits;
  return hits_total;
}

}  // namespace calibench::render
