#pragma once
// Mutual information between LiDAR reflectivity and image grey level (Pandey, McBride,
// Savarese, Eustice, "Automatic extrinsic calibration of vision and lidar by maximizing mutual
// information", JFR 2015) as a calibench method: `mutual_info`.
//
// Each LiDAR point that projects into the image is a sample (reflectivity, grey level). The
// joint histogram is a kernel density estimate: cubic B-spline Parzen windows on both axes
// (a partition of unity, so the marginal of reflectivity does not move with the pose and the
// estimate is twice differentiable in the grey level). The extrinsic maximises the mutual
// information (or minimises the normalised information distance) of every frame's samples
// pooled into one histogram, over SE(3), with Ceres's GradientProblemSolver (L-BFGS), coarse
// to fine over blurred images. Grey levels are sampled with ceres::BiCubicInterpolator and
// their derivatives come from Jets through CameraModel::project.
//
// Failures (ok = false with the reason): too few points in the image (too little overlap), a
// flat cost (constant reflectivity or image), a Ceres solve that did not converge, a
// correction far outside the decalibration range.
#include <memory>
#include <string>
#include <vector>

#include "calibench/core/frame.hpp"
#include "calibench/methods/method.hpp"

namespace calibench::mutual_info {

enum class Objective { kMutualInformation, kNormalisedDistance };

struct MutualInfoSettings {
  Objective objective = Objective::kMutualInformation;  ///< `mi` or `nid`
  int bins = 32;              ///< histogram bins per axis (reflectivity and grey level)
  double min_range_m = 2.0;   ///< closer points are ignored (the ego vehicle)
  double max_range_m = 60.0;  ///< further points are ignored
  int min_points = 500;       ///< fewer points in the image at T_init: too little overlap
  int max_points_per_frame = 20000;  ///< a fixed-stride subsample above this (run time)
  /// Coarse to fine: the image blurred by coarse_blur_px, then halved per level (the last 0).
  int levels = 3;
  double coarse_blur_px = 4.0;
  int max_iterations = 100;  ///< L-BFGS iterations per level
  double flat_tolerance = 1e-9;  ///< relative cost change under a probe that counts as flat
  double max_correction_factor = 3.0;  ///< see EdgeSettings::max_correction_factor
  double max_correction_deg = 6.0;     ///< see EdgeSettings::max_correction_deg
  double max_correction_m = 0.6;
  /// The rolling sweep (methods/rolling_sweep.hpp): "known" moves each point by its firing
  /// time times the frame's Frame::velocity_cam where the dataset gives one (an odometry
  /// sequence with poses.txt); "none" uses the scan as it is.
  std::string ego_motion = "known";
  double sweep_period_s = 0.1;  ///< one revolution of the head (s): HDL-64E at 10 Hz
};

MutualInfoSettings mutual_info_settings_from_yaml(const YAML::Node& config);
YAML::Node to_yaml(const MutualInfoSettings& s);

/// Mutual information and joint entropy (nats) of a joint histogram of samples (a_i, b_i),
/// both in bin units [0, bins - 1], with cubic B-spline Parzen windows; and the derivative of
/// each with respect to every b_i when d_mi / d_h are given.
struct HistogramStats {
  double mi = 0.0;
  double joint_entropy = 0.0;
  double entropy_a = 0.0, entropy_b = 0.0;
};
HistogramStats parzen_mutual_information(const std::vector<double>& a,
                                         const std::vector<double>& b, int bins,
                                         std::vector<double>* d_mi = nullptr,
                                         std::vector<double>* d_h = nullptr);

/// The objective over several frames at one pose, for tests and diagnostics.
class MutualInfoObjective {
 public:
  MutualInfoObjective(const std::vector<const Frame*>& frames, const SE3& T_init,
                      const MutualInfoSettings& settings);
  ~MutualInfoObjective();
  MutualInfoObjective(const MutualInfoObjective&) = delete;
  MutualInfoObjective& operator=(const MutualInfoObjective&) = delete;

  const std::string& failure() const { return failure_; }
  std::size_t points() const { return n_points_; }
  std::size_t points_in_view() const { return n_in_view_; }

  /// What is minimised (-MI, or NID) at twist x = (rho, phi) of T = [R(phi) | rho] * T_init,
  /// at level l, with its gradient when asked.
  double cost(const double x[6], int level, double gradient[6] = nullptr) const;
  double cost(const SE3& T_cam_lidar, int level) const;
  int levels() const;

  methods::Estimate solve(const methods::Context& context) const;

 private:
  struct FrameData;
  std::vector<std::unique_ptr<FrameData>> frames_;
  std::vector<double> a_;  ///< reflectivity of every point, in bins, frame after frame
  SE3 T_init_;
  MutualInfoSettings settings_;
  std::string failure_;
  std::size_t n_points_ = 0, n_in_view_ = 0;
};

class MutualInfoMethod : public methods::Method {
 public:
  explicit MutualInfoMethod(MutualInfoSettings settings) : settings_(settings) {}
  std::string name() const override { return "mutual_info"; }
  YAML::Node settings() const override { return to_yaml(settings_); }
  methods::Estimate estimate(const Frame& frame, const SE3& T_init,
                             const methods::Context& context) override;

 private:
  MutualInfoSettings settings_;
};

/// Registers `mutual_info`.
void register_mutual_info_method(methods::MethodRegistry& registry);

}  // namespace calibench::mutual_info
