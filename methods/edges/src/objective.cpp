// The edge-alignment objective of Levinson & Thrun (RSS 2013, eq. 2): the inverse distance
// transform summed at the projected LiDAR edge points, over every frame fitted jointly,
// written as Ceres residuals r = sqrt(w) (1 - D(pi(T p))) under a Cauchy loss and minimised
// coarse to fine by Levenberg-Marquardt.
#include <chrono>
#include <cmath>

#include <ceres/ceres.h>
#include <ceres/cubic_interpolation.h>
#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "calibench/edges/edges.hpp"
#include "calibench/methods/ceres_pose.hpp"

namespace calibench::edges {

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr int kPad = 3;  // replicated border: a point leaving the image keeps the border's D

using Grid = ceres::Grid2D<double, 1>;
using Interpolator = ceres::BiCubicInterpolator<Grid>;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// One residual per edge point, templated so that Ceres's Jets run through the camera model
// and the bicubic interpolation (automatic derivatives). The point is first moved by s times
// its displacement per unit of its frame's s (EdgeSettings: the rolling sweep), then by the
// twist x. "known": s = 1 (held) and the displacement is dt * velocity_cam; "fit": s is the
// forward speed and the displacement dt times the LiDAR's x axis at T_init; "none": s = 0.
struct EdgeResidual {
  const CameraModel* camera;
  const Interpolator* idt;
  Vec3 p0;  // the point in the camera frame at T_init
  Vec3 forward_dt;  // the point's displacement per unit of s (above)
  double sqrt_w;
  template <typename T>
  bool operator()(const T* x, const T* v, T* residual) const {
    const Eigen::Matrix<T, 3, 1> p =
        methods::apply_twist(x, p0.cast<T>() + forward_dt.cast<T>() * v[0]);
    Eigen::Matrix<T, 2, 1> uv;
    if (!camera->project(p, uv, 0.1)) {
      residual[0] = T(sqrt_w);  // behind the camera: as far from any edge as can be
      return true;
    }
    T d;
    idt->Evaluate(uv.y() + T(kPad), uv.x() + T(kPad), &d);
    residual[0] = T(sqrt_w) * (T(1.0) - d);
    return true;
  }
};

double level_blur(const EdgeSettings& s, int level) {
  if (level >= s.levels - 1) return s.fine_blur_px;
  return std::max(s.coarse_blur_px / std::pow(2.0, level), s.fine_blur_px);
}

methods::Estimate failed(const SE3& T_init, const std::string& reason) {
  methods::Estimate est;
  est.T_est = T_init;
  est.ok = false;
  est.converged = false;
  est.failure_reason = "edges: " + reason;
  return est;
}

}  // namespace

struct EdgeObjective::FrameData {
  struct Level {
    std::vector<double> values;
    std::unique_ptr<Grid> grid;
    std::unique_ptr<Interpolator> interpolator;
  };
  CameraModel camera;
  std::vector<Vec3> p0;
  std::vector<Vec3> forward_dt;
  std::vector<double> sqrt_w;
  double speed = 0.0;        // s at the start of a solve (EdgeResidual)
  double known_speed = 0.0;  // |velocity_cam| (m/s), 0 where the dataset has none
  std::vector<std::unique_ptr<Level>> levels;
};

EdgeObjective::EdgeObjective(const std::vector<const Frame*>& frames, const SE3& T_init,
                             const EdgeSettings& settings)
    : T_init_(T_init), settings_(settings) {
  for (const Frame* frame : frames) {
    const std::string which = frames.size() > 1 ? fmt::format("frame {}: ", frame->id) : "";
    auto data = std::make_unique<FrameData>();
    data->camera = frame->camera;
    const std::vector<EdgePoint> points = lidar_edge_points(frame->cloud, settings_);
    // Keep the points in front of the camera and in the image at T_init. (Points outside it
    // would all be pulled into view, the cost being lower on any edge than off the image: a
    // 360-degree scan then rotates the camera towards its densest edges.)
    double weight_sum = 0.0;
    std::vector<double> weights;
    // The sweep's correction (EdgeResidual): the displacement per unit of s at dt = 1 s.
    Vec3 per_second = Vec3::Zero();
    if (settings_.ego_motion == "fit") per_second = T_init.rotation() * Vec3::UnitX();
    if (settings_.ego_motion == "known" && frame->velocity_cam) per_second = *frame->velocity_cam;
    data->speed = settings_.ego_motion == "known" && frame->velocity_cam ? 1.0 : 0.0;
    data->known_speed = frame->velocity_cam ? frame->velocity_cam->norm() : 0.0;
    for (const EdgePoint& e : points) {
      const Vec3 p0 = T_init * e.p_lidar;
      Eigen::Vector2d uv;
      if (!frame->camera.project(p0, uv, 0.5)) continue;
      if (!frame->camera.in_image(uv.x(), uv.y())) continue;
      ++n_in_view_;
      data->p0.push_back(p0);
      data->forward_dt.push_back(per_second * e.dt);
      weights.push_back(e.weight);
      weight_sum += e.weight;
    }
    n_points_ += data->p0.size();
    // Weights relative to their mean, so the loss scale means the same for every scan.
    const double mean = weights.empty() ? 1.0 : weight_sum / static_cast<double>(weights.size());
    for (double w : weights) data->sqrt_w.push_back(std::sqrt(w / mean));

    const cv::Mat edges = image_edges(frame->image, settings_);
    double max_edge = 0.0;
    cv::minMaxLoc(edges, nullptr, &max_edge);
    if (!(max_edge > 0)) {
      failure_ = which + "flat cost: the image has no edges";
      return;
    }
    const cv::Mat idt =
        inverse_distance_transform(edges, settings_.idt_alpha, settings_.idt_gamma);
    for (int l = 0; l < settings_.levels; ++l) {
      // A fresh output: GaussianBlur into a header sharing idt's pixels would blur idt
      // itself, level after level.
      cv::Mat blurred;
      const double sigma = level_blur(settings_, l);
      if (sigma > 0)
        cv::GaussianBlur(idt, blurred, cv::Size(0, 0), sigma);
      else
        blurred = idt;
      double peak = 0.0;
      cv::minMaxLoc(blurred, nullptr, &peak);
      cv::Mat padded;
      cv::copyMakeBorder(blurred, padded, kPad, kPad, kPad, kPad, cv::BORDER_REPLICATE);
      if (peak > 0) padded /= peak;
      auto level = std::make_unique<FrameData::Level>();
      level->values.assign(padded.begin<double>(), padded.end<double>());
      level->grid = std::make_unique<Grid>(level->values.data(), 0, padded.rows, 0, padded.cols);
      level->interpolator = std::make_unique<Interpolator>(*level->grid);
      data->levels.push_back(std::move(level));
    }
    frames_.push_back(std::move(data));
  }
  if (n_in_view_ < static_cast<std::size_t>(settings_.min_edge_points))
    failure_ = fmt::format(
        "too few edge points: {} LiDAR depth edges project into the image at T_init ({} "
        "frame(s)), at least {} needed",
        n_in_view_, frames.size(), settings_.min_edge_points);
}

EdgeObjective::~EdgeObjective() = default;

int EdgeObjective::levels() const {
  return settings_.levels;
}

// Adds every edge point of every frame at `level` as one residual block on x and on its
// frame's forward speed speeds[k], which stays constant unless fit_speeds.
void EdgeObjective::add_residuals(ceres::Problem& problem, double* x, double* speeds, int level,
                                  ceres::LossFunction* loss, bool fit_speeds) const {
  for (std::size_t k = 0; k < frames_.size(); ++k) {
    const FrameData& f = *frames_[k];
    const Interpolator* idt = f.levels[static_cast<std::size_t>(level)]->interpolator.get();
    for (std::size_t i = 0; i < f.p0.size(); ++i)
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<EdgeResidual, 1, 6, 1>(new EdgeResidual{
              &f.camera, idt, f.p0[i], f.forward_dt[i], f.sqrt_w[i]}),
          loss, x, &speeds[k]);
    if (f.p0.empty()) continue;
    if (fit_speeds) {
      problem.SetParameterLowerBound(&speeds[k], 0, -settings_.max_ego_speed_mps);
      problem.SetParameterUpperBound(&speeds[k], 0, settings_.max_ego_speed_mps);
    } else {
      problem.SetParameterBlockConstant(&speeds[k]);
    }
  }
}

double EdgeObjective::cost(const double x_in[6], int level, double gradient[6]) const {
  double x[6];
  std::copy(x_in, x_in + 6, x);
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  ceres::CauchyLoss loss(settings_.loss_scale);
  std::vector<double> speeds;  // as at the start of a solve
  for (const auto& f : frames_) speeds.push_back(f->speed);
  add_residuals(problem, x, speeds.data(), level, &loss, false);
  if (problem.NumResidualBlocks() == 0) return 0.0;
  double c = 0.0;
  std::vector<double> g;
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = {x};  // the gradient with respect to the twist alone
  problem.Evaluate(eo, &c, nullptr, gradient ? &g : nullptr, nullptr);
  if (gradient)
    for (int k = 0; k < 6; ++k) gradient[k] = g[static_cast<std::size_t>(k)];
  return c;
}

double EdgeObjective::cost(const SE3& T_cam_lidar, int level) const {
  double x[6];
  methods::twist_from_pose(T_cam_lidar, T_init_, x);
  return cost(x, level);
}

methods::Estimate EdgeObjective::solve(const methods::Context& context) const {
  if (!failure_.empty()) return failed(T_init_, failure_);
  methods::Estimate est;
  est.T_est = T_init_;
  double x[6] = {0, 0, 0, 0, 0, 0};

  // A flat cost (nothing changes when the pose moves by 5 cm or 1 degree along any axis) has
  // no optimum to find.
  const double c0 = cost(x, 0);
  double change = 0.0;
  for (int k = 0; k < 6; ++k)
    for (double sign : {-1.0, 1.0}) {
      double probe[6] = {0, 0, 0, 0, 0, 0};
      probe[k] = sign * (k < 3 ? 0.05 : 1.0 * kDeg);
      change = std::max(change, std::abs(cost(probe, 0) - c0));
    }
  if (!(change > settings_.flat_tolerance * std::max(c0, 1e-300)))
    return failed(T_init_, fmt::format("flat cost: it changes by {:.3g} (of {:.3g}) when the "
                                       "pose moves by 5 cm or 1 deg",
                                       change, c0));
  est.diagnostics["cost_init"] = c0;
  est.diagnostics["edge_points"] = static_cast<double>(n_points_);
  est.diagnostics["edge_points_in_view"] = static_cast<double>(n_in_view_);
  est.diagnostics["frames"] = static_cast<double>(frames_.size());
  // A failure keeps what was learnt (diagnostics, the levels' stages) beside its reason.
  auto fail = [&](const std::string& reason) {
    methods::Estimate e = failed(T_init_, reason);
    e.diagnostics = est.diagnostics;
    e.stages = est.stages;
    return e;
  };
  const double f = settings_.max_correction_factor * std::sqrt(3.0);
  const double max_rot = context.max_rotation_rad > 0 ? f * context.max_rotation_rad
                                                      : settings_.max_correction_deg * kDeg;
  const double max_trans = context.max_translation_m > 0 ? f * context.max_translation_m
                                                         : settings_.max_correction_m;

  int iterations = 0;
  double final_cost = c0;
  std::vector<double> speeds;  // s per frame (EdgeResidual); the forward speed under "fit"
  for (const auto& frame : frames_) speeds.push_back(frame->speed);
  for (int l = 0; l < settings_.levels; ++l) {
    if (context.cancelled()) return failed(T_init_, "cancelled");
    const auto start = std::chrono::steady_clock::now();
    ceres::Problem::Options po;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    ceres::CauchyLoss loss(settings_.loss_scale);
    // Rotation first: on the blurred levels the translation (which moves distant points by
    // little) is held, and freed for the last rotation_only_levels; the speeds, which move
    // points much as a translation does, are fitted on the last ego_speed_levels levels
    // where the translation is.
    const bool rotation_only = l < settings_.rotation_only_levels;
    const bool fit_speeds = settings_.ego_motion == "fit" && !rotation_only &&
                            l >= settings_.levels - settings_.ego_speed_levels;
    add_residuals(problem, x, speeds.data(), l, &loss, fit_speeds);
    if (rotation_only) problem.SetManifold(x, new ceres::SubsetManifold(6, {0, 1, 2}));
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::DENSE_QR;
    options.max_num_iterations = settings_.max_iterations;
    options.num_threads = settings_.threads;
    options.logging_type = ceres::SILENT;
    options.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    iterations += static_cast<int>(summary.iterations.size());
    final_cost = summary.final_cost;
    const double sigma = level_blur(settings_, l);
    est.stages.push_back({l + 1 < settings_.levels ? fmt::format("edges-blur{:g}px", sigma) : "edges",
                          methods::pose_from_twist(x, T_init_), seconds_since(start)});
    est.diagnostics["cost_final"] = final_cost;
    if (summary.termination_type == ceres::FAILURE || !summary.IsSolutionUsable())
      return fail(fmt::format("Ceres failed at level {}: {}", l, summary.message));
    // Checked after every level: a fit that runs away on a blurred level does so because the
    // cost keeps falling away from the start, which the finer levels do not undo.
    const double rot = Vec3(x[3], x[4], x[5]).norm(), trans = Vec3(x[0], x[1], x[2]).norm();
    est.diagnostics["correction_rot_deg"] = rot / kDeg;
    est.diagnostics["correction_trans_cm"] = trans * 100;
    if (rot > max_rot || trans > max_trans)
      return fail(fmt::format(
          "diverged on level {} of {} (IDT blur {:g} px): the correction ({:.2f} deg, "
          "{:.1f} cm) exceeds what the method accepts (max_correction_factor times the range, "
          "or max_correction_deg / max_correction_m); the edge cost falls away from T_init, "
          "so the image's edges here are not the depth edges' (foliage, texture, edges beyond "
          "the LiDAR's field of view): fit more frames jointly",
          l + 1, settings_.levels, sigma, rot / kDeg, trans * 100));
    if (l == settings_.levels - 1 && summary.termination_type != ceres::CONVERGENCE)
      return fail(fmt::format("Ceres did not converge in {} iterations: {}",
                              settings_.max_iterations, summary.message));
  }
  est.T_est = methods::pose_from_twist(x, T_init_);
  est.iterations = iterations;
  // Each frame's speed: fitted, or the dataset's where "known" used it.
  for (std::size_t k = 0; k < frames_.size(); ++k) {
    const bool known = settings_.ego_motion == "known" && frames_[k]->speed > 0;
    if (settings_.ego_motion != "fit" && !known) continue;
    est.diagnostics[frames_.size() == 1 ? std::string("ego_speed_mps")
                                        : fmt::format("ego_speed_mps_{}", k)] =
        known ? frames_[k]->known_speed : speeds[k];
  }
  return est;
}

}  // namespace calibench::edges
