#pragma once
// Edge refinement after Calib-Anything's search (issue 26; calibench's addition, not the
// paper's; off in profile `paper`): the scan's depth edges (core/scan_rings.hpp) against the
// image's Canny edges, as a contrast, maximised by a derivative-free search over rotation and
// the translation across the optical axis, which a single frame's masks observe weakly.
//
// The contrast of a pose T is  mean G(pi(T p)) over depth-edge points p  -  mean G(pi(T q)) over
// a sample q of all points, with G = exp(-d^2 / 2 sigma^2) and d the pixel distance to the
// nearest Canny edge. The second mean removes what any point gains by landing on textured image
// regions (foliage): only the depth edges' alignment with image edges counts.
#include <atomic>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "calibench/calib_anything/settings.hpp"
#include "calibench/core/frame.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::calib_anything {

struct EdgeFrame {
  CameraModel camera;
  cv::Mat field;                        ///< CV_32F, G per pixel
  std::vector<Eigen::Vector3f> edges;   ///< depth-edge points, LiDAR frame
  std::vector<Eigen::Vector3f> sample;  ///< every sample_stride-th point, LiDAR frame
};

/// The image field and the scan's depth edges of one frame. Throws ConfigError for bad settings
/// and Error for an image that is not 8-bit BGR or grey.
EdgeFrame make_edge_frame(const Frame& frame, const EdgeRefineSettings& settings);

struct EdgeScore {
  bool valid = false;             ///< every frame had min_edge_points depth edges in the image
  double contrast = 0.0;          ///< mean over frames of (edge mean - sample mean)
  std::size_t edges_in_view = 0;  ///< depth-edge points in the image, all frames
};
EdgeScore edge_score(const std::vector<EdgeFrame>& frames, const SE3& T_cam_lidar,
                     int min_edge_points);

struct EdgeRefineResult {
  SE3 T = SE3::Identity();  ///< the refined pose (the start when nothing beat it)
  EdgeScore start, best;
  std::size_t evaluations = 0;
  int moves = 0;  ///< rounds whose best candidate was taken
  bool cancelled = false;
};
/// `rounds` random rounds of `settings.samples` corrections Delta * T (camera frame), ranges
/// halving every round from +-rotation_range_deg / +-translation_range_m, z (the optical axis)
/// held when hold_optical_axis; a round moves when its best beats the current contrast by
/// min_improvement. Deterministic under `seed` for any thread count.
EdgeRefineResult edge_refine(const std::vector<EdgeFrame>& frames, const SE3& T_start,
                             const EdgeRefineSettings& settings, std::uint64_t seed,
                             const std::atomic<bool>* cancel = nullptr, int threads = 0);

}  // namespace calibench::calib_anything
