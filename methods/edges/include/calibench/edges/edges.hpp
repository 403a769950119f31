#pragma once
// Edge alignment (Levinson & Thrun, "Automatic Online Calibration of Cameras and Lasers",
// RSS 2013) as a calibench method: `edges`.
//
// Image edges become an inverse distance transform (IDT); LiDAR depth discontinuities along
// each ring become weighted edge points; the extrinsic maximises the IDT summed at the
// projected edge points over 1..N frames (Context::extra_frames), solved with Ceres
// (Levenberg-Marquardt, automatic derivatives through CameraModel::project and
// ceres::BiCubicInterpolator, a Cauchy loss), coarse to fine over Gaussian-blurred IDTs.
//
// Failures (ok = false with the reason, never a throw): too few edge points in view, an image
// without edges or a cost that does not change with the pose (flat), a Ceres solve that did
// not converge, a correction far outside the decalibration range.
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/point_cloud.hpp"
#include "calibench/core/transform.hpp"
#include "calibench/methods/method.hpp"

namespace ceres {
class Problem;
class LossFunction;
}  // namespace ceres

namespace calibench::edges {

struct EdgeSettings {
  // LiDAR edges (L&T eq. 1: X_i = max(r_{i-1} - r_i, r_{i+1} - r_i, 0)^gamma).
  double min_discontinuity_m = 0.5;   ///< range step (m) that makes a point a depth edge
  double discontinuity_gamma = 0.5;   ///< L&T's exponent on the range step (weight)
  double max_azimuth_gap_deg = 0.8;   ///< consecutive points further apart are not neighbours
  /// Same, in elevation: where one ring ends and the next starts (HDL-64E rings are 0.33 to
  /// 0.5 deg apart; KITTI's start in front of the car, so a wider gap joins two rings there).
  double max_elevation_gap_deg = 0.2;
  double min_range_m = 2.0;           ///< closer points are ignored (the ego vehicle)
  double max_range_m = 60.0;          ///< further points are ignored
  int min_edge_points = 60;           ///< fewer edge points in view at T_init: failure
  /// Where an edge point sits. true: halfway (in angle) between the foreground return and its
  /// further ring neighbour, at the foreground range, one point per such neighbour (the
  /// object's outline lies between the two rays). false: at the foreground return, as L&T,
  /// up to one azimuth step inside the outline (a bias that pulls a fit's translation).
  bool edge_between_rays = true;
  // Image edges and the IDT (L&T eq. 3: D = alpha E + (1 - alpha) max E gamma^dist).
  double image_blur_px = 1.0;  ///< Gaussian pre-smoothing of the grey image (sigma, px)
  /// Edge height 1 from this fraction of the 99.5th-percentile gradient up (see image_edges).
  double edge_saturation = 0.3;
  double idt_alpha = 1.0 / 3;  ///< weight of the edge itself against its spread
  double idt_gamma = 0.98;     ///< decay of the spread per pixel (L1 distance)
  // Coarse to fine: the IDT blurred by coarse_blur_px, then halved per level; the last level
  // keeps fine_blur_px (an edge point is known to half an azimuth step, so a pixel-sharp
  // transform would weigh sub-pixel offsets; 0.5 px lets 10 of 16 sim fits stall).
  int levels = 4;
  double coarse_blur_px = 12.0;
  double fine_blur_px = 1.0;
  /// The first levels solve for the rotation alone: on the most blurred level a free
  /// translation ran away in 2 of 16 sim fits (to 35-59 cm, ending in a wrong basin).
  int rotation_only_levels = 1;
  // The rolling sweep (methods/rolling_sweep.hpp): a raw scan's points were fired up to half
  // a turn from the image time while the rig moved; uncorrected, the shear this makes (up to
  // |v| T / 2 at the image's sides) pulls the fitted translation sideways by a few
  // centimetres at street speeds (methods/edges/README.md). `ego_motion` says what v is:
  //  - "known": the frame's Frame::velocity_cam where the dataset gives one (an odometry
  //    sequence with poses.txt), no correction where it does not;
  //  - "fit": one forward speed per frame along the LiDAR's x axis, from 0, fitted with the
  //    pose on the last ego_speed_levels levels (no ego-motion needed, but the speed trades
  //    off against the lateral translation and roll: some fits end in a wrong basin);
  //  - "none": no correction (L&T's model of a motion-compensated scan).
  std::string ego_motion = "known";
  int ego_speed_levels = 2;
  double sweep_period_s = 0.1;  ///< one revolution of the head (s): HDL-64E at 10 Hz
  double max_ego_speed_mps = 40.0;  ///< "fit": bound on the fitted speed's magnitude
  double loss_scale = 0.5;    ///< Cauchy loss scale on the residual sqrt(w) (1 - D)
  int max_iterations = 50;    ///< Levenberg-Marquardt iterations per level
  double flat_tolerance = 1e-9;  ///< relative cost change under a probe that counts as flat
  /// A correction beyond this multiple of the decalibration range (when the context gives it)
  /// is refused as a divergence; without a range, one beyond max_correction_deg or
  /// max_correction_m is.
  double max_correction_factor = 3.0;
  double max_correction_deg = 6.0;
  double max_correction_m = 0.6;
  int threads = 1;
};

/// Settings from YAML (flat keys as in EdgeSettings); unknown keys are ConfigErrors.
EdgeSettings edge_settings_from_yaml(const YAML::Node& config);
YAML::Node to_yaml(const EdgeSettings& s);

/// A LiDAR edge point in the LiDAR frame with its weight.
struct EdgePoint {
  Vec3 p_lidar = Vec3::Zero();
  double weight = 0.0;
  double dt = 0.0;  ///< firing time minus the image time (s): methods::sweep_time_offset
};

/// Depth discontinuities along each ring. Rings are runs of consecutive points in storage
/// order (KITTI and the simulator store points laser by laser, in firing order); two stored
/// neighbours are ring neighbours when they are close in azimuth and elevation.
std::vector<EdgePoint> lidar_edge_points(const PointCloud& cloud, const EdgeSettings& s);

/// Edge map of a BGR or grey image in [0, 1], CV_64F: Sobel magnitude of the blurred grey
/// image, thinned by non-maximum suppression, relative to edge_saturation times its 99.5th
/// percentile and clipped at 1.
cv::Mat image_edges(const cv::Mat& image, const EdgeSettings& s);

/// L&T's inverse distance transform of an edge image (CV_64F in [0, 1]): alpha E + (1 - alpha)
/// max over pixels of E gamma^(|dx| + |dy|), by two passes per axis.
cv::Mat inverse_distance_transform(const cv::Mat& edges, double alpha, double gamma);

/// The edge-alignment objective of several frames at one pose: what the solver minimises,
/// exposed for tests and diagnostics.
class EdgeObjective {
 public:
  /// Prepares every frame (edge points and IDT pyramids) around T_init. `failure()` is
  /// non-empty when the frames cannot be used.
  EdgeObjective(const std::vector<const Frame*>& frames, const SE3& T_init,
                const EdgeSettings& settings);
  ~EdgeObjective();
  EdgeObjective(const EdgeObjective&) = delete;
  EdgeObjective& operator=(const EdgeObjective&) = delete;

  const std::string& failure() const { return failure_; }
  int levels() const;
  std::size_t edge_points() const { return n_points_; }
  std::size_t edge_points_in_view() const { return n_in_view_; }

  /// Cost (0.5 sum of robust-loss residuals, as Ceres reports it) at T_cam_lidar, level l, and
  /// its gradient with respect to the twist x = (rho, phi) of T = [R(phi) | rho] * T_init.
  double cost(const SE3& T_cam_lidar, int level) const;
  double cost(const double x[6], int level, double gradient[6] = nullptr) const;

  /// Runs the coarse-to-fine solve from T_init; fills est (stages per level, diagnostics,
  /// with each frame's speed where ego_motion corrects the sweep).
  methods::Estimate solve(const methods::Context& context) const;

 private:
  struct FrameData;
  void add_residuals(ceres::Problem& problem, double* x, double* speeds, int level,
                     ceres::LossFunction* loss, bool fit_speeds) const;
  std::vector<std::unique_ptr<FrameData>> frames_;
  SE3 T_init_;
  EdgeSettings settings_;
  std::string failure_;
  std::size_t n_points_ = 0, n_in_view_ = 0;
};

class EdgeMethod : public methods::Method {
 public:
  explicit EdgeMethod(EdgeSettings settings) : settings_(settings) {}
  std::string name() const override { return "edges"; }
  YAML::Node settings() const override { return to_yaml(settings_); }
  methods::Estimate estimate(const Frame& frame, const SE3& T_init,
                             const methods::Context& context) override;

 private:
  EdgeSettings settings_;
};

/// Registers `edges`.
void register_edges_method(methods::MethodRegistry& registry);

}  // namespace calibench::edges
