#pragma once
// The Embree 3 world built from a Scene: the one geometry that the LiDAR simulator and the
// camera renderer both trace, so points and pixels line up exactly.
//
// Embree handles are owned RAII-style; one device error callback is set, and it turns Embree
// errors into calibench::Error. Every ray is traced with mask 0xFFFFFFFF (Debian's Embree is
// built with ray masks on). Each call that traces sets FTZ/DAZ for its thread for the duration
// of the call (TracingThreadScope), as Embree requires.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>

#include <embree3/rtcore.h>
#include <Eigen/Core>

#include "calibench/scenes/scene.hpp"

namespace calibench::raycast {

using Vec3f = Eigen::Vector3f;
using Vec2f = Eigen::Vector2f;

/// A ray. `direction` need not be unit; hit distances are in units of |direction|.
struct Ray {
  Vec3f origin = Vec3f::Zero();
  Vec3f direction = Vec3f::UnitX();
  float tnear = 0.0f;
  float tfar = std::numeric_limits<float>::infinity();
};

/// What a ray hit. Normals are unit vectors in the world frame. The geometric normal follows
/// the triangle's counter-clockwise winding (it may face away from the ray; see facing()).
struct Hit {
  float t = std::numeric_limits<float>::infinity();  ///< distance along the ray
  Vec3f normal_geometric = Vec3f::UnitZ();
  Vec3f normal_shading = Vec3f::UnitZ();    ///< interpolated vertex normals, else geometric
  float u = 0.0f, v = 0.0f;                 ///< Embree barycentrics: p = (1-u-v) p0 + u p1 + v p2
  Vec2f uv = Vec2f::Zero();                 ///< interpolated texture coordinates (0 if none)
  std::uint32_t object = kNone;             ///< scene object index (= Embree geometry id)
  std::uint32_t primitive = kNone;          ///< triangle index within the object
  std::uint32_t instance_geometry = kNone;  ///< Embree instance id (no instancing yet: kNone)

  static constexpr std::uint32_t kNone = 0xFFFFFFFFu;
  bool valid() const { return object != kNone; }
  /// Cosine of the incidence angle: |n_geometric . -dir| for a unit direction.
  float cos_incidence(const Vec3f& unit_direction) const {
    const float c = -normal_geometric.dot(unit_direction);
    return c < 0.0f ? -c : c;
  }
  /// The geometric normal flipped, if needed, to face the incoming ray.
  Vec3f facing(const Vec3f& direction) const {
    return normal_geometric.dot(direction) > 0.0f ? Vec3f(-normal_geometric) : normal_geometric;
  }
};

/// What an object is, looked up from Hit::object.
struct ObjectInfo {
  int material = 0;
  scenes::SemanticClass semantic = scenes::SemanticClass::kUnlabeled;
  std::uint32_t instance = 0;
};

/// Ray coherence hint for the batch API. Camera rays and LiDAR rays of one laser at
/// consecutive azimuths are coherent (Embree's COHERENT flag makes packets 3x faster then).
enum class Coherence { kIncoherent, kCoherent };

struct WorldSettings {
  /// Embree build quality: "low", "medium" or "high". HIGH traces 0-7% faster than MEDIUM and
  /// builds 1.9x slower (SENSORS.md), so MEDIUM is the default.
  std::string build_quality = "medium";
  /// RTC_SCENE_FLAG_ROBUST: watertight traversal, 10-18% slower. Off by default.
  bool robust = false;
};

/// Sets FTZ and DAZ on the calling thread and restores the previous flags on destruction.
/// Put one at the top of every thread that calls Embree directly.
class TracingThreadScope {
 public:
  TracingThreadScope();
  ~TracingThreadScope();
  TracingThreadScope(const TracingThreadScope&) = delete;
  TracingThreadScope& operator=(const TracingThreadScope&) = delete;

 private:
  unsigned int saved_csr_;
};

/// Embree's widest native ray packet on this host: 16 where it has AVX-512 kernels, 8 with
/// AVX/AVX2, 4 with SSE, 1 without packet kernels (RTC_DEVICE_PROPERTY_NATIVE_RAY*_SUPPORTED).
int native_packet_width(RTCDevice device);

/// Embree's SOA packet types of K lanes (4, 8 or 16) and their packet calls.
template <class RayHitK, class RayK,
          void (*Intersect)(const int*, RTCScene, RTCIntersectContext*, RayHitK*),
          void (*Occluded)(const int*, RTCScene, RTCIntersectContext*, RayK*)>
struct PacketCalls {
  using RayHit = RayHitK;
  using Ray = RayK;
  static void intersect(const int* v, RTCScene s, RTCIntersectContext* c, RayHitK& p) {
    Intersect(v, s, c, &p);
  }
  static void occluded(const int* v, RTCScene s, RTCIntersectContext* c, RayK& p) {
    Occluded(v, s, c, &p);
  }
};
template <int K>
struct NativePacket;
template <>
struct NativePacket<4> : PacketCalls<RTCRayHit4, RTCRay4, rtcIntersect4, rtcOccluded4> {};
template <>
struct NativePacket<8> : PacketCalls<RTCRayHit8, RTCRay8, rtcIntersect8, rtcOccluded8> {};
template <>
struct NativePacket<16> : PacketCalls<RTCRayHit16, RTCRay16, rtcIntersect16, rtcOccluded16> {};

/// Lanes [first, first + n) of an SOA ray packet (RTCRayK): [tnear, tfar], id (id0 for the
/// first lane, counting up), and the fields every calibench ray shares (time 0, mask
/// 0xFFFFFFFF, flags 0). One loop per field run over whole packets vectorises.
template <class RayK>
inline void set_ray_lanes_common(RayK& r, int first, int n, float tnear, float tfar, unsigned id0) {
  for (int j = first; j < first + n; ++j) {
    r.tnear[j] = tnear;
    r.tfar[j] = tfar;
    r.time[j] = 0.0f;
    r.mask[j] = 0xFFFFFFFFu;
    r.id[j] = id0 + static_cast<unsigned>(j - first);
    r.flags[j] = 0;
  }
}
/// Lanes [first, first + n) of an SOA ray-hit packet (RTCRayHitK): the hit reset to none.
template <class RayHitK>
inline void reset_hit_lanes(RayHitK& rh, int first, int n) {
  for (int j = first; j < first + n; ++j) {
    rh.hit.geomID[j] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][j] = RTC_INVALID_GEOMETRY_ID;
  }
}

/// Sets lane j of an SOA ray packet (RTCRayK): origin, direction, [tnear, tfar], id, and the
/// fields every calibench ray shares (set_ray_lanes_common).
template <class RayK>
inline void set_ray_lane(RayK& r, int j, float ox, float oy, float oz, float dx, float dy, float dz,
                         float tnear, float tfar, unsigned id) {
  r.org_x[j] = ox;
  r.org_y[j] = oy;
  r.org_z[j] = oz;
  r.dir_x[j] = dx;
  r.dir_y[j] = dy;
  r.dir_z[j] = dz;
  set_ray_lanes_common(r, j, 1, tnear, tfar, id);
}
/// The same for a ray-hit packet (RTCRayHitK), with its hit reset to none.
template <class RayHitK>
inline void set_rayhit_lane(RayHitK& rh, int j, float ox, float oy, float oz, float dx, float dy,
                            float dz, float tnear, float tfar, unsigned id) {
  set_ray_lane(rh.ray, j, ox, oy, oz, dx, dy, dz, tnear, tfar, id);
  reset_hit_lanes(rh, j, 1);
}

/// A 16-ray packet traced with the host's native width (`width` from native_packet_width, or
/// 16, or 4; 8 only where it is native, since that path uses AVX):
/// one rtcIntersect16 where Embree has 16-wide kernels, else two rtcIntersect8 halves (four
/// rtcIntersect4 quarters on SSE hosts). Without 16-wide kernels Embree runs rtcIntersect16
/// through an emulation that is slower than 8-ray packets (by 1.1-1.5x on an AVX2 EPYC, see
/// raycast/README.md) and traces masked-off lanes too. Parts whose lanes are all masked off
/// are not traced. The result is the same as rtcIntersect16's: tfar and the hit fields of
/// every valid lane. `valid` must be 64-byte aligned, as Embree requires (Error otherwise, on
/// every host; the packet types carry their alignment).
void intersect16(const int* valid, RTCScene scene, RTCIntersectContext* context,
                 RTCRayHit16& packet, int width);
/// The same for occlusion rays (tfar set to -inf where blocked, as rtcOccluded16).
void occluded16(const int* valid, RTCScene scene, RTCIntersectContext* context, RTCRay16& packet,
                int width);

/// Rays that Embree traverses together: whether to trace groups of packets as one coherent
/// stream (rtcIntersectNM / rtcOccludedNM over native-width packets), as the LiDAR simulator
/// and the renderer's shadow rays do by default. CALIBENCH_PACKETS=1 in the environment
/// traces them packet by packet instead: the same results (tested), kept so that the two can
/// be measured against each other in one run.
bool use_streams();

/// Up to kStreamPackets 16-ray packets (`count`; valid[16 p + k] for lane k of packet p) traced
/// in one rtcIntersectNM call as packets of the native `width`: with the COHERENT flag Embree
/// traverses their rays together as one stream. The same results per lane as intersect16;
/// masked-off lanes are left alone. `valid` 64-byte aligned, as for intersect16.
constexpr int kStreamPackets = 4;
void intersect16_stream(const int* valid, RTCScene scene, RTCIntersectContext* context,
                        RTCRayHit16* packets, int count, int width);

/// Occlusion of `count` rays that share one direction (toward a distant light, such as the
/// sun): ray i runs from origins[i] along `direction` over [tnear, tfar]; blocked[i] is set to
/// 1 if anything lies on it, else 0. Traced as coherent streams of 64 rays in packets of the
/// native `width` (see use_streams).
void occluded_toward(RTCScene scene, RTCIntersectContext* context, const Eigen::Vector3f* origins,
                     std::size_t count, const Eigen::Vector3f& direction, float tnear, float tfar,
                     std::uint8_t* blocked, int width);

/// The Embree device + committed scene for one calibench Scene. Immutable after construction;
/// every const member is safe to call from many threads at once. The World keeps a reference
/// to the Scene (for materials, textures and vertex normals): the Scene must outlive it.
class World {
 public:
  explicit World(const scenes::Scene& scene, const WorldSettings& settings = {});
  /// A World keeps a reference to its Scene, so it cannot be built from a temporary one.
  World(scenes::Scene&& scene, const WorldSettings& settings = {}) = delete;
  ~World();
  World(World&&) noexcept;
  World& operator=(World&&) noexcept;
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  /// The closest hit, or nothing.
  std::optional<Hit> intersect1(const Ray& ray) const;
  /// True if anything lies on the ray between tnear and tfar (shadow rays).
  bool occluded1(const Ray& ray) const;

  /// Many rays at once: traced as rtcIntersect16 packets of 16 consecutive rays, so put
  /// neighbouring rays next to each other. hits[i] is left invalid() where ray i misses.
  void intersect(const Ray* rays, Hit* hits, std::size_t count,
                 Coherence coherence = Coherence::kCoherent) const;
  /// occluded[i] = 1 where ray i is blocked, else 0.
  void occluded(const Ray* rays, std::uint8_t* occluded, std::size_t count,
                Coherence coherence = Coherence::kCoherent) const;

  /// Fill a hit's normals and texture coordinates from (object, primitive, u, v). The batch
  /// calls above already do this; it is public for code that calls Embree directly.
  void complete_hit(Hit& hit) const;

  std::size_t object_count() const;
  const ObjectInfo& object(std::uint32_t index) const;
  const scenes::Material& material(std::uint32_t object_index) const;
  const scenes::Scene& scene() const;
  std::size_t triangle_count() const;

  /// Raw Embree handles for callers that trace with their own ray layout (benchmarks, the
  /// LiDAR inner loop). Owned by the World; valid for its lifetime.
  RTCScene rtc_scene() const;
  RTCDevice rtc_device() const;
  /// native_packet_width(rtc_device()), read once.
  int packet_width() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace calibench::raycast
