// World: the Embree scene of a scenes::Scene (device, geometries, instances), its single-ray
// and batched tracing, and TracingThreadScope. The packet functions are in packets.cpp.
#include "calibench/raycast/world.hpp"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <mutex>
#include <string>

#include <fmt/format.h>
#include <pmmintrin.h>
#include <xmmintrin.h>

#include "calibench/core/error.hpp"

namespace calibench::raycast {

TracingThreadScope::TracingThreadScope() : saved_csr_(_mm_getcsr()) {
  // Embree's traversal assumes denormals are flushed (FTZ) and treated as zero (DAZ).
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
}

TracingThreadScope::~TracingThreadScope() {
  _mm_setcsr(saved_csr_);
}

namespace {

struct DeviceDeleter {
  void operator()(RTCDeviceTy* device) const { rtcReleaseDevice(device); }
};
struct SceneDeleter {
  void operator()(RTCSceneTy* scene) const { rtcReleaseScene(scene); }
};

// Embree reports errors through one callback per device; we keep the first message and raise
// it as calibench::Error after the call that caused it (exceptions cannot cross Embree).
struct ErrorSink {
  std::mutex mutex;
  std::string message;
};

void on_embree_error(void* user, RTCError code, const char* text) {
  auto* sink = static_cast<ErrorSink*>(user);
  const std::lock_guard<std::mutex> lock(sink->mutex);
  if (sink->message.empty())
    sink->message = fmt::format("Embree error {}: {}", static_cast<int>(code), text ? text : "");
}

RTCBuildQuality parse_quality(const std::string& name) {
  if (name == "low") return RTC_BUILD_QUALITY_LOW;
  if (name == "medium") return RTC_BUILD_QUALITY_MEDIUM;
  if (name == "high") return RTC_BUILD_QUALITY_HIGH;
  throw ConfigError(fmt::format("build_quality must be low, medium or high, got '{}'", name));
}

}  // namespace

struct World::Impl {
  const scenes::Scene* scene = nullptr;
  std::unique_ptr<ErrorSink> errors = std::make_unique<ErrorSink>();
  std::unique_ptr<RTCDeviceTy, DeviceDeleter> device;
  std::unique_ptr<RTCSceneTy, SceneDeleter> rtc;
  std::vector<ObjectInfo> objects;
  std::size_t triangles = 0;
  int packet_width = 16;

  void check(const char* what) const {
    const std::lock_guard<std::mutex> lock(errors->mutex);
    if (!errors->message.empty())
      throw Error(fmt::format("raycast: {} failed: {}", what, errors->message));
  }
};

World::World(const scenes::Scene& scene, const WorldSettings& settings)
    : impl_(std::make_unique<Impl>()) {
  const RTCBuildQuality quality = parse_quality(settings.build_quality);
  Impl& w = *impl_;
  w.scene = &scene;
  // CALIBENCH_EMBREE_CONFIG adds to Embree's device configuration, e.g. "max_isa=avx2" (the
  // golden-digest tests pin the kernels so that their bits do not depend on the host's ISA).
  std::string config = "verbose=0";
  if (const char* extra = std::getenv("CALIBENCH_EMBREE_CONFIG"); extra && *extra)
    config += std::string(",") + extra;
  w.device.reset(rtcNewDevice(config.c_str()));
  if (!w.device)
    throw Error(fmt::format("raycast: cannot create an Embree device (error {})",
                            static_cast<int>(rtcGetDeviceError(nullptr))));
  rtcSetDeviceErrorFunction(w.device.get(), on_embree_error, w.errors.get());
  w.packet_width = native_packet_width(w.device.get());
  w.rtc.reset(rtcNewScene(w.device.get()));
  rtcSetSceneFlags(w.rtc.get(), settings.robust ? RTC_SCENE_FLAG_ROBUST : RTC_SCENE_FLAG_NONE);
  rtcSetSceneBuildQuality(w.rtc.get(), quality);
  w.objects.reserve(scene.objects.size());
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const scenes::Object& object = scene.objects[i];
    if (object.material < 0 || static_cast<std::size_t>(object.material) >= scene.materials.size())
      throw Error(fmt::format("raycast: object {} ('{}') has material index {} of {}", i,
                              object.name, object.material, scene.materials.size()));
    w.objects.push_back({object.material, object.semantic, object.instance});
    const scenes::Mesh& mesh = object.mesh;
    if (mesh.empty()) continue;  // no geometry with this id: rays never report it
    RTCGeometry geometry = rtcNewGeometry(w.device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(geometry, quality);
    // New (Embree-owned) buffers are padded as Embree's SSE loads need.
    auto* vertices = static_cast<float*>(
        rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                3 * sizeof(float), std::max<std::size_t>(mesh.vertices.size(), 1)));
    auto* indices = static_cast<std::uint32_t*>(
        rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                3 * sizeof(std::uint32_t), mesh.triangles.size()));
    w.check("allocating geometry buffers");
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
      for (int k = 0; k < 3; ++k)
        vertices[3 * v + static_cast<std::size_t>(k)] = mesh.vertices[v][k];
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t index = mesh.triangles[t][k];
        if (index >= mesh.vertices.size()) {
          rtcReleaseGeometry(geometry);
          throw Error(fmt::format("raycast: object '{}' triangle {} uses vertex {} of {}",
                                  object.name, t, index, mesh.vertices.size()));
        }
        indices[3 * t + static_cast<std::size_t>(k)] = index;
      }
    rtcCommitGeometry(geometry);
    rtcAttachGeometryByID(w.rtc.get(), geometry, static_cast<unsigned>(i));
    rtcReleaseGeometry(geometry);  // the scene holds it now
    w.triangles += mesh.triangles.size();
  }
  rtcCommitScene(w.rtc.get());
  w.check("building the scene");
}

World::~World() = default;
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;

void World::complete_hit(Hit& hit) const {
  const scenes::Mesh& mesh = impl_->scene->objects[hit.object].mesh;
  const auto& tri = mesh.triangles[hit.primitive];
  const float n = hit.normal_geometric.norm();
  hit.normal_geometric = n > 0.0f ? Vec3f(hit.normal_geometric / n) : Vec3f::UnitZ();
  const float w0 = 1.0f - hit.u - hit.v;
  if (!mesh.normals.empty()) {
    const Vec3f s =
        w0 * mesh.normals[tri[0]] + hit.u * mesh.normals[tri[1]] + hit.v * mesh.normals[tri[2]];
    hit.normal_shading = s.norm() > 0.0f ? Vec3f(s.normalized()) : hit.normal_geometric;
  } else {
    hit.normal_shading = hit.normal_geometric;
  }
  if (!mesh.uvs.empty())
    hit.uv = w0 * mesh.uvs[tri[0]] + hit.u * mesh.uvs[tri[1]] + hit.v * mesh.uvs[tri[2]];
  else
    hit.uv = Vec2f::Zero();
}

std::optional<Hit> World::intersect1(const Ray& ray) const {
  const TracingThreadScope ftz;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  rh.ray.org_x = ray.origin.x();
  rh.ray.org_y = ray.origin.y();
  rh.ray.org_z = ray.origin.z();
  rh.ray.dir_x = ray.direction.x();
  rh.ray.dir_y = ray.direction.y();
  rh.ray.dir_z = ray.direction.z();
  rh.ray.tnear = ray.tnear;
  rh.ray.tfar = ray.tfar;
  rh.ray.time = 0.0f;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->rtc.get(), &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
  Hit hit;
  hit.t = rh.ray.tfar;
  hit.normal_geometric = Vec3f(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  hit.u = rh.hit.u;
  hit.v = rh.hit.v;
  hit.object = rh.hit.geomID;
  hit.primitive = rh.hit.primID;
  hit.instance_geometry = rh.hit.instID[0];
  complete_hit(hit);
  return hit;
}

bool World::occluded1(const Ray& ray) const {
  const TracingThreadScope ftz;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay r;
  r.org_x = ray.origin.x();
  r.org_y = ray.origin.y();
  r.org_z = ray.origin.z();
  r.dir_x = ray.direction.x();
  r.dir_y = ray.direction.y();
  r.dir_z = ray.direction.z();
  r.tnear = ray.tnear;
  r.tfar = ray.tfar;
  r.time = 0.0f;
  r.mask = 0xFFFFFFFFu;
  r.id = 0;
  r.flags = 0;
  rtcOccluded1(impl_->rtc.get(), &context, &r);
  return r.tfar < 0.0f;  // Embree sets tfar to -inf on an occlusion
}

namespace {

void fill_packet(RTCRay16& r, int valid[16], const Ray* rays, std::size_t n) {
  for (std::size_t k = 0; k < 16; ++k) {
    const Ray& ray = rays[k < n ? k : 0];
    valid[k] = k < n ? -1 : 0;
    r.org_x[k] = ray.origin.x();
    r.org_y[k] = ray.origin.y();
    r.org_z[k] = ray.origin.z();
    r.dir_x[k] = ray.direction.x();
    r.dir_y[k] = ray.direction.y();
    r.dir_z[k] = ray.direction.z();
    r.tnear[k] = ray.tnear;
    r.tfar[k] = ray.tfar;
    r.time[k] = 0.0f;
    r.mask[k] = 0xFFFFFFFFu;
    r.id[k] = static_cast<unsigned>(k);
    r.flags[k] = 0;
  }
}

}  // namespace

void World::intersect(const Ray* rays, Hit* hits, std::size_t count, Coherence coherence) const {
  const TracingThreadScope ftz;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = coherence == Coherence::kCoherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT
                                                    : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  alignas(64) RTCRayHit16 packet;
  alignas(64) int valid[16];
  for (std::size_t start = 0; start < count; start += 16) {
    const std::size_t n = std::min<std::size_t>(16, count - start);
    fill_packet(packet.ray, valid, rays + start, n);
    for (std::size_t k = 0; k < 16; ++k) {
      packet.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      packet.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    intersect16(valid, impl_->rtc.get(), &context, packet, impl_->packet_width);
    for (std::size_t k = 0; k < n; ++k) {
      Hit& hit = hits[start + k];
      hit = Hit{};
      if (packet.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
      hit.t = packet.ray.tfar[k];
      hit.normal_geometric = Vec3f(packet.hit.Ng_x[k], packet.hit.Ng_y[k], packet.hit.Ng_z[k]);
      hit.u = packet.hit.u[k];
      hit.v = packet.hit.v[k];
      hit.object = packet.hit.geomID[k];
      hit.primitive = packet.hit.primID[k];
      hit.instance_geometry = packet.hit.instID[0][k];
      complete_hit(hit);
    }
  }
}

void World::occluded(const Ray* rays, std::uint8_t* out, std::size_t count,
                     Coherence coherence) const {
  const TracingThreadScope ftz;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = coherence == Coherence::kCoherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT
                                                    : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  alignas(64) RTCRay16 packet;
  alignas(64) int valid[16];
  for (std::size_t start = 0; start < count; start += 16) {
    const std::size_t n = std::min<std::size_t>(16, count - start);
    fill_packet(packet, valid, rays + start, n);
    occluded16(valid, impl_->rtc.get(), &context, packet, impl_->packet_width);
    for (std::size_t k = 0; k < n; ++k) out[start + k] = packet.tfar[k] < 0.0f ? 1 : 0;
  }
}

std::size_t World::object_count() const {
  return impl_->objects.size();
}
const ObjectInfo& World::object(std::uint32_t index) const {
  return impl_->objects.at(index);
}
const scenes::Material& World::material(std::uint32_t object_index) const {
  return impl_->scene
      ->materials[static_cast<std::size_t>(impl_->objects.at(object_index).material)];
}
const scenes::Scene& World::scene() const {
  return *impl_->scene;
}
std::size_t World::triangle_count() const {
  return impl_->triangles;
}
RTCScene World::rtc_scene() const {
  return impl_->rtc.get();
}
RTCDevice World::rtc_device() const {
  return impl_->device.get();
}
int World::packet_width() const {
  return impl_->packet_width;
}

int native_packet_width(RTCDevice device) {
  if (rtcGetDeviceProperty(device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED)) return 16;
  if (rtcGetDeviceProperty(device, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED)) return 8;
  if (rtcGetDeviceProperty(device, RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED)) return 4;
  return 1;
}

}  // namespace calibench::raycast
