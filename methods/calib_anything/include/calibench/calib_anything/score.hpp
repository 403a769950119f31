#pragma once
// The Calib-Anything consistency score (paper eq. 1-4; public code Calibrator::CalScore).
//
// For a candidate extrinsic T, every preprocessed point is projected into the image and
// collected by the masks its pixel belongs to. Per mask with enough points:
//   normal consistency    N_m = mean over point pairs of (n_i . n_j)^2 (or |n_i . n_j|),
//   intensity consistency I_m = 1 - std(intensity),
//   segment consistency   S_m = sum_k c_k 0.5^k / sum_k c_k over the sorted 3D-segment counts.
// N and I are averaged over masks weighted by their point count, S weighted by its segmented
// point count. The paper maximises w_n N + w_i I + w_s S; the public code minimises
// 2 - w_n N - w_i I - w_s S - w_m #masks. Joint scoring over frames averages the frames.
//
// Two evaluators compute the same numbers: `evaluate` is the fast one (per-point outer
// products and intensity moments precomputed, each mask's normal scatter matrix accumulated in
// O(N), early rejection, all cores); `evaluate_direct` is the unoptimised reference that builds
// each mask's point lists and its N x N Gram matrix, as the public code does.
#include <cstddef>
#include <string>
#include <vector>

#include "calibench/calib_anything/masks.hpp"
#include "calibench/calib_anything/preprocess.hpp"
#include "calibench/calib_anything/settings.hpp"
#include "calibench/core/camera.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::calib_anything {

/// One frame ready to be scored: its preprocessed points, its masks, and the statistics the
/// public code takes at T_init (points per pixel, the bottom-band requirement).
struct ScoreFrame {
  CameraModel camera;
  MaskSet masks;
  std::vector<LabelledPoint> points;
  int n_segments = 0;
  int n_planes = 0;                ///< segments 0..n_planes-1 are planes, the rest clusters
  double points_per_pixel = 0.0;   ///< at T_init, over the point_range rows
  std::size_t projected_init = 0;  ///< points in the image at T_init
  std::size_t scored_init = 0;     ///< points in scored masks at T_init
  int min_mask_pixels = 0;
  /// Per point, precomputed for the fast evaluator: the normal's outer product (xx, yy, zz,
  /// xy, xz, yz) and the intensity and its square.
  struct PointStats {
    float nn[6];
    float intensity, intensity2;
  };
  std::vector<PointStats> stats;
};

/// Builds a ScoreFrame. `T_init` fixes the points-per-pixel reference, as in the public code.
ScoreFrame make_score_frame(const CameraModel& camera, MaskSet masks, const PreparedCloud& cloud,
                            const SE3& T_init, const ScoreSettings& settings);

/// The score of one pose, with its parts.
struct Score {
  bool valid = false;       ///< false: rejected (too few points, no scorable mask) in all frames
  double objective = -1e9;  ///< higher is better (paper score, or minus the code's loss)
  double value = 0.0;       ///< the paper score (maximised) or the code loss (minimised)
  double normal = 0.0, intensity = 0.0, segment = 0.0;  ///< mean over valid frames
  double cluster = 0.0;  ///< cluster-to-mask consistency (form: balanced), mean over frames
  double coverage = 1.0;  ///< the coverage factor (score.coverage_exponent), mean over frames
  int masks_scored = 0;
  std::size_t points_in_image = 0;
  std::size_t points_scored = 0;  ///< points in scored masks (a point in two masks counts twice)
  int frames_valid = 0;
};

class Scorer {
 public:
  Scorer(std::vector<ScoreFrame> frames, ScoreSettings settings, int threads = 0);
  ~Scorer();
  Scorer(const Scorer&) = delete;
  Scorer& operator=(const Scorer&) = delete;

  /// Fast evaluation of one pose (stride > 1 scores every stride-th point: the pyramid).
  Score evaluate(const SE3& T_cam_lidar, int stride = 1) const;
  /// Direct, unoptimised evaluation of the same score (O(N^2) per mask in the normal term).
  Score evaluate_direct(const SE3& T_cam_lidar) const;
  /// Many poses, in parallel over poses (results in the order of `poses`).
  std::vector<Score> evaluate_batch(const std::vector<SE3>& poses, bool direct = false,
                                    int stride = 1) const;

  const std::vector<ScoreFrame>& frames() const { return frames_; }
  const ScoreSettings& settings() const { return settings_; }

 private:
  std::vector<ScoreFrame> frames_;
  ScoreSettings settings_;
  int threads_;
};

/// Pixel of a LiDAR point under T (rounded to the nearest pixel as the public code), or false
/// when it is behind the camera or outside the image. Shared by both evaluators.
bool project_to_pixel(const CameraModel& camera, const Mat3& R, const Vec3& t,
                      const LabelledPoint& p, int& u, int& v);

}  // namespace calibench::calib_anything
