// The mutual-information objective (Pandey et al. 2015) over SE(3): every frame's points
// pooled into one Parzen histogram, maximised with Ceres's GradientProblemSolver (L-BFGS),
// coarse to fine over blurred images.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include <ceres/ceres.h>
#include <ceres/cubic_interpolation.h>
#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "calibench/methods/ceres_pose.hpp"
#include "calibench/methods/rolling_sweep.hpp"
#include "calibench/mutual_info/mutual_info.hpp"

namespace calibench::mutual_info {

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr int kPad = 2;  // replicated border: points just outside see the border grey level
using Grid = ceres::Grid2D<double, 1>;
using Interpolator = ceres::BiCubicInterpolator<Grid>;
using Jet = ceres::Jet<double, 6>;

// The optimiser works on x = theta / scale (10 cm and 1 degree per unit), so that L-BFGS's
// first steps are of a sensible size on both halves of the twist.
constexpr double kScale[6] = {0.1, 0.1, 0.1, kDeg, kDeg, kDeg};

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double level_blur(const MutualInfoSettings& s, int level) {
  if (level >= s.levels - 1) return 0.0;
  return s.coarse_blur_px / std::pow(2.0, level);
}

methods::Estimate failed(const SE3& T_init, const std::string& reason) {
  methods::Estimate est;
  est.T_est = T_init;
  est.ok = false;
  est.converged = false;
  est.failure_reason = "mutual_info: " + reason;
  return est;
}

}  // namespace

struct MutualInfoObjective::FrameData {
  struct Level {
    std::vector<double> values;
    std::unique_ptr<Grid> grid;
    std::unique_ptr<Interpolator> interpolator;
  };
  CameraModel camera;
  std::vector<Vec3> p0;  // camera frame at T_init
  std::vector<std::unique_ptr<Level>> levels;
};

MutualInfoObjective::MutualInfoObjective(const std::vector<const Frame*>& frames,
                                         const SE3& T_init, const MutualInfoSettings& settings)
    : T_init_(T_init), settings_(settings) {
  std::vector<double> reflectivity;
  for (const Frame* frame : frames) {
    auto data = std::make_unique<FrameData>();
    data->camera = frame->camera;
    std::vector<Vec3> p0s;
    std::vector<double> refl;
    const bool deskew = settings_.ego_motion == "known" && frame->velocity_cam.has_value();
    for (const LidarPoint& p : frame->cloud.points) {
      const Vec3 pl(p.x, p.y, p.z);
      const double r = pl.norm();
      if (r < settings_.min_range_m || r > settings_.max_range_m) continue;
      Vec3 p0 = T_init * pl;
      if (deskew)
        p0 += methods::sweep_correction(pl, *frame->velocity_cam, settings_.sweep_period_s);
      Eigen::Vector2d uv;
      if (!frame->camera.project(p0, uv, 0.5) || !frame->camera.in_image(uv.x(), uv.y()))
        continue;
      p0s.push_back(p0);
      refl.push_back(p.intensity);
    }
    n_in_view_ += p0s.size();
    // A fixed stride keeps the sample spread over the whole scan (and deterministic).
    const std::size_t max = static_cast<std::size_t>(settings_.max_points_per_frame);
    const std::size_t stride = p0s.size() > max ? (p0s.size() + max - 1) / max : 1;
    for (std::size_t i = 0; i < p0s.size(); i += stride) {
      data->p0.push_back(p0s[i]);
      reflectivity.push_back(refl[i]);
    }
    n_points_ += data->p0.size();

    cv::Mat grey;
    if (frame->image.channels() == 3)
      cv::cvtColor(frame->image, grey, cv::COLOR_BGR2GRAY);
    else
      grey = frame->image;
    grey.convertTo(grey, CV_64F, 1.0 / 255.0);
    for (int l = 0; l < settings_.levels; ++l) {
      // A fresh output: GaussianBlur into a header sharing grey's pixels would blur grey
      // itself, level after level.
      cv::Mat blurred;
      const double sigma = level_blur(settings_, l);
      if (sigma > 0)
        cv::GaussianBlur(grey, blurred, cv::Size(0, 0), sigma);
      else
        blurred = grey;
      cv::Mat padded;
      cv::copyMakeBorder(blurred, padded, kPad, kPad, kPad, kPad, cv::BORDER_REPLICATE);
      auto level = std::make_unique<FrameData::Level>();
      level->values.assign(padded.begin<double>(), padded.end<double>());
      level->grid = std::make_unique<Grid>(level->values.data(), 0, padded.rows, 0, padded.cols);
      level->interpolator = std::make_unique<Interpolator>(*level->grid);
      data->levels.push_back(std::move(level));
    }
    frames_.push_back(std::move(data));
  }
  if (n_in_view_ < static_cast<std::size_t>(settings_.min_points)) {
    failure_ = fmt::format(
        "too little overlap: {} LiDAR points project into the image at T_init ({} frame(s)), "
        "at least {} needed",
        n_in_view_, frames.size(), settings_.min_points);
    return;
  }
  // Reflectivity as ranks (histogram equalisation of the fixed samples: MI is invariant to
  // monotonic maps, and KITTI's reflectance crowds into a few low bins otherwise).
  std::vector<std::size_t> order(reflectivity.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t i, std::size_t j) { return reflectivity[i] < reflectivity[j]; });
  a_.assign(reflectivity.size(), 0.0);
  const double hi = settings_.bins - 1;
  for (std::size_t r = 0; r < order.size();) {
    std::size_t e = r;  // ties share their mean rank
    while (e + 1 < order.size() && reflectivity[order[e + 1]] == reflectivity[order[r]]) ++e;
    const double rank = 0.5 * static_cast<double>(r + e) / static_cast<double>(order.size() - 1);
    for (std::size_t k = r; k <= e; ++k) a_[order[k]] = rank * hi;
    r = e + 1;
  }
}

MutualInfoObjective::~MutualInfoObjective() = default;

int MutualInfoObjective::levels() const {
  return settings_.levels;
}

double MutualInfoObjective::cost(const double x[6], int level, double gradient[6]) const {
  const std::size_t n = a_.size();
  std::vector<double> b(n);
  std::vector<Eigen::Matrix<double, 6, 1>> db(gradient ? n : 0);
  const double hi = settings_.bins - 1;
  Jet xj[6];
  for (int k = 0; k < 6; ++k) xj[k] = Jet(x[k], k);
  std::size_t i = 0;
  for (const auto& f : frames_) {
    const Interpolator& image = *f->levels[static_cast<std::size_t>(level)]->interpolator;
    for (const Vec3& p0 : f->p0) {
      if (gradient) {
        const Eigen::Matrix<Jet, 3, 1> p = methods::apply_twist(xj, p0);
        Eigen::Matrix<Jet, 2, 1> uv;
        Jet g(0.5);
        if (f->camera.project(p, uv, 0.1))
          image.Evaluate(uv.y() + Jet(kPad), uv.x() + Jet(kPad), &g);
        b[i] = g.a * hi;
        db[i] = g.v * hi;
      } else {
        const Eigen::Vector3d p = methods::apply_twist(x, p0);
        Eigen::Vector2d uv;
        double g = 0.5;
        if (f->camera.project(p, uv, 0.1)) image.Evaluate(uv.y() + kPad, uv.x() + kPad, &g);
        b[i] = g * hi;
      }
      ++i;
    }
  }
  const bool nid = settings_.objective == Objective::kNormalisedDistance;
  std::vector<double> d_mi, d_h;
  const HistogramStats st = parzen_mutual_information(a_, b, settings_.bins,
                                                      gradient ? &d_mi : nullptr,
                                                      gradient && nid ? &d_h : nullptr);
  const double h = std::max(st.joint_entropy, 1e-12);
  const double value = nid ? 1.0 - st.mi / h : -st.mi;
  if (gradient) {
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    for (std::size_t k = 0; k < n; ++k) {
      // NID = 1 - MI / H:  dNID = -(dMI H - MI dH) / H^2.
      const double dv = nid ? -(d_mi[k] * h - st.mi * d_h[k]) / (h * h) : -d_mi[k];
      g += dv * db[k];
    }
    for (int k = 0; k < 6; ++k) gradient[k] = g[k];
  }
  return value;
}

double MutualInfoObjective::cost(const SE3& T_cam_lidar, int level) const {
  double x[6];
  methods::twist_from_pose(T_cam_lidar, T_init_, x);
  return cost(x, level);
}

namespace {

// Ceres's first-order function on the scaled twist.
class ScaledCost final : public ceres::FirstOrderFunction {
 public:
  ScaledCost(const MutualInfoObjective& objective, int level)
      : objective_(objective), level_(level) {}
  bool Evaluate(const double* parameters, double* cost, double* gradient) const override {
    double theta[6];
    for (int k = 0; k < 6; ++k) theta[k] = parameters[k] * kScale[k];
    double g[6];
    *cost = objective_.cost(theta, level_, gradient ? g : nullptr);
    if (gradient)
      for (int k = 0; k < 6; ++k) gradient[k] = g[k] * kScale[k];
    return std::isfinite(*cost);
  }
  int NumParameters() const override { return 6; }

 private:
  const MutualInfoObjective& objective_;
  int level_;
};

}  // namespace

methods::Estimate MutualInfoObjective::solve(const methods::Context& context) const {
  if (!failure_.empty()) return failed(T_init_, failure_);
  methods::Estimate est;
  double theta[6] = {0, 0, 0, 0, 0, 0};
  const double c0 = cost(theta, 0);
  double change = 0.0;
  for (int k = 0; k < 6; ++k)
    for (double sign : {-1.0, 1.0}) {
      double probe[6] = {0, 0, 0, 0, 0, 0};
      probe[k] = sign * (k < 3 ? 0.05 : 1.0 * kDeg);
      change = std::max(change, std::abs(cost(probe, 0) - c0));
    }
  // MI is in nats (order 0.1 to 1): the tolerance is absolute below 1.
  if (!(change > settings_.flat_tolerance * std::max(std::abs(c0), 1.0)))
    return failed(T_init_, fmt::format("flat cost: it changes by {:.3g} (of {:.3g}) when the "
                                       "pose moves by 5 cm or 1 deg (constant reflectivity or "
                                       "image?)",
                                       change, c0));
  est.diagnostics["cost_init"] = c0;

  double x[6] = {0, 0, 0, 0, 0, 0};
  int iterations = 0;
  double final_cost = c0;
  for (int l = 0; l < settings_.levels; ++l) {
    if (context.cancelled()) return failed(T_init_, "cancelled");
    const auto start = std::chrono::steady_clock::now();
    ceres::GradientProblem problem(new ScaledCost(*this, l));
    ceres::GradientProblemSolver::Options options;
    options.line_search_direction_type = ceres::LBFGS;
    options.max_num_iterations = settings_.max_iterations;
    options.logging_type = ceres::SILENT;
    options.function_tolerance = 1e-7;
    ceres::GradientProblemSolver::Summary summary;
    ceres::Solve(options, problem, x, &summary);
    iterations += static_cast<int>(summary.iterations.size());
    final_cost = summary.final_cost;
    for (int k = 0; k < 6; ++k) theta[k] = x[k] * kScale[k];
    const double sigma = level_blur(settings_, l);
    est.stages.push_back({sigma > 0 ? fmt::format("mutual_info-blur{:g}px", sigma) : "mutual_info",
                          methods::pose_from_twist(theta, T_init_), seconds_since(start)});
    if (!summary.IsSolutionUsable())
      return failed(T_init_, fmt::format("Ceres failed at level {}: {}", l, summary.message));
    if (l == settings_.levels - 1 && summary.termination_type != ceres::CONVERGENCE)
      return failed(T_init_, fmt::format("Ceres did not converge in {} iterations: {}",
                                         settings_.max_iterations, summary.message));
  }
  const double rot = Vec3(theta[3], theta[4], theta[5]).norm();
  const double trans = Vec3(theta[0], theta[1], theta[2]).norm();
  const double f = settings_.max_correction_factor * std::sqrt(3.0);
  const double max_rot = context.max_rotation_rad > 0 ? f * context.max_rotation_rad
                                                      : settings_.max_correction_deg * kDeg;
  const double max_trans = context.max_translation_m > 0 ? f * context.max_translation_m
                                                         : settings_.max_correction_m;
  if (rot > max_rot || trans > max_trans)
    return failed(T_init_,
                  fmt::format("diverged: the correction ({:.2f} deg, {:.1f} cm) exceeds what "
                              "the method accepts (max_correction_factor times the range, or "
                              "max_correction_deg / max_correction_m)",
                              rot / kDeg, trans * 100));
  est.T_est = methods::pose_from_twist(theta, T_init_);
  est.iterations = iterations;
  est.diagnostics["cost_final"] = final_cost;
  est.diagnostics["points_in_view"] = static_cast<double>(n_in_view_);
  est.diagnostics["frames"] = static_cast<double>(frames_.size());
  est.diagnostics["correction_rot_deg"] = rot / kDeg;
  est.diagnostics["correction_trans_cm"] = trans * 100;
  return est;
}

}  // namespace calibench::mutual_info
