#pragma once
// The camera renderer: traces the same Embree world as the LiDAR simulator through core's
// camera model, so that image, depth and projection can never disagree.
//
// Ray for pixel (u, v) (pixel centres at integer coordinates, as CameraModel::project):
// origin camera.center(), direction camera.ray_direction(u, v), both in the rectified
// camera-0 frame, then into the world with T_world_cam. Depth is z in the image camera's own
// frame (camera-0 coordinates plus CameraModel::offset), the same z that project() divides by.
//
// Primary rays go straight to Embree in 4x4 pixel tiles (one coherent rtcIntersect16 packet
// each); hits are completed only as far as shading needs (shading normals only for meshes
// with smooth vertex normals, UVs only for image textures). Shadow rays toward the sun are
// compacted in tile order and traced as coherent rtcOccluded16 packets.
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/transform.hpp"
#include "calibench/raycast/world.hpp"
#include "calibench/render/image_formation.hpp"
#include "calibench/render/settings.hpp"
#include "calibench/render/texture.hpp"

namespace calibench::render {

/// Where the time went, in seconds of wall time summed over the render's passes.
struct RenderTimings {
  double trace_s = 0;    ///< primary and shadow rays
  double shade_s = 0;    ///< textures, lighting, ground truth
  double develop_s = 0;  ///< exposure, noise, tone curve
};

/// One rendered view and its per-pixel ground truth (all width x height of the camera).
struct RenderOutput {
  cv::Mat image;     ///< CV_8UC3 BGR
  cv::Mat depth;     ///< CV_32F metres along the optical axis, 0 where no surface
  cv::Mat normals;   ///< CV_32FC3 unit normals in the camera frame, facing the camera; 0 if none
  cv::Mat instance;  ///< CV_16U instance ids (0 = background / stuff)
  cv::Mat semantic;  ///< CV_16U semantic classes (SemanticKITTI numbering)
  cv::Mat radiance;  ///< CV_32FC3 linear RGB scene radiance, before the camera response
  std::size_t rays = 0;         ///< primary rays traced
  std::size_t shadow_rays = 0;  ///< shadow rays traced
  RenderTimings timings;
};

/// The camera pose as a function of time: T_world_cam (rectified camera-0 frame).
using PoseAt = std::function<SE3(double time_s)>;

/// The texture a scene object is drawn with: the material's image texture when it has one
/// (except the procedural street's "street/..." materials, drawn with the procedural pattern
/// their name gives), else a procedural pattern named by the material or texture name
/// ("facade", "checker", ...), else the pattern of its semantic class (road: asphalt, ...).
Texture resolve_texture(const scenes::Scene& scene, std::uint32_t object_index);

class Renderer {
 public:
  /// `world` must outlive the renderer. Textures are resolved once here.
  Renderer(const raycast::World& world, RenderSettings settings = {});

  /// Render the view at `time_s`; motion blur (when on) samples the pose over the shutter.
  /// `noise_seed` seeds the sensor noise. `threads` = 0 uses all hardware threads; the result
  /// does not depend on it. The buffers come from a small pool that the renderer keeps: those
  /// of an earlier frame whose caller has released every one of them are reused, so a loop
  /// over frames does not pay for fresh pages (a page fault each) frame after frame.
  RenderOutput render(const CameraModel& camera, const PoseAt& T_world_cam, double time_s,
                      std::uint64_t noise_seed, int threads = 0) const;
  /// The same, into `out`, reusing its buffers when they already have the camera's size (a
  /// loop over frames then allocates nothing after the first: fresh pages cost a page fault
  /// each, a fifth of a frame's time on a VM). Every buffer is overwritten, so `out` must not
  /// share data that the caller still needs.
  void render(const CameraModel& camera, const PoseAt& T_world_cam, double time_s,
              std::uint64_t noise_seed, RenderOutput& out, int threads = 0) const;
  /// A static camera.
  RenderOutput render(const CameraModel& camera, const SE3& T_world_cam, std::uint64_t noise_seed,
                      int threads = 0) const;

  /// The primary rays of the same pixels in the same tiles through World::intersect (its hit
  /// completion included), depth only: the benchmark's measure of that API's cost. Returns
  /// the number of hits.
  std::size_t trace_depth_only(const CameraModel& camera, const SE3& T_world_cam, cv::Mat& depth,
                               int threads = 0) const;

  const RenderSettings& settings() const { return settings_; }
  const Sky& sky() const { return sky_; }

 private:
  const raycast::World& world_;
  RenderSettings settings_;
  Sky sky_;
  float sun_intensity_ = 3.0f;
  float sky_intensity_ = 1.0f;
  /// What shading needs of a scene object, resolved once.
  struct ObjectLook {
    Texture texture;
    FbmRule fbm;                               ///< fbm_rule(texture)
    Eigen::Vector3f albedo{0.5f, 0.5f, 0.5f};  ///< material albedo (textures off)
    float gloss = 0;                           ///< 1 - roughness
    std::uint16_t instance = 0, semantic = 0;  ///< for the ground-truth masks
    bool smooth_normals = false;  ///< vertex normals differ from face normals: interpolate them
    bool uv = false;              ///< an image texture on a mesh with texture coordinates
  };
  std::vector<ObjectLook> objects_;  // per scene object
  /// Camera-frame unit ray directions of the pixel centres, from CameraModel::ray_direction,
  /// for the last camera rendered (computed once, then read every frame; thread-safe).
  struct DirectionCache;
  std::shared_ptr<DirectionCache> directions_;
  /// Ground-truth and radiance buffers of earlier frames (see render()), and the per-thread
  /// ray records of finished renders.
  struct BufferPool;
  std::shared_ptr<BufferPool> buffers_;
  /// One frame's shared state, and the work of one band of rows on worker `tid` (its
  /// scratch buffers); render() runs the bands through calibench::parallel_for.
  struct FrameJob;
  void trace_band(const FrameJob& job, int band, int tid) const;
};

}  // namespace calibench::render
