#pragma once
// Searching the extrinsic that maximises the consistency score.
//
// Candidates are corrections applied in the camera frame, T = Delta(var) * T_current, with
// var = (roll, pitch, yaw, x, y, z) and Delta = [Rz(yaw) Ry(pitch) Rx(roll) | (x, y, z)]: the
// same frame calibench's decalibration uses (T_init = T_delta * T_gt), so the search ranges
// mean the same as the decalibration range.
#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "calibench/calib_anything/score.hpp"
#include "calibench/calib_anything/settings.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::calib_anything {

using Vec6 = Eigen::Matrix<double, 6, 1>;

/// Delta(var) as above.
SE3 delta_transform(const Vec6& var);

/// Scores many poses at once; stride > 1 asks for a pyramid (subsampled) evaluation.
using BatchEvaluator = std::function<std::vector<Score>(const std::vector<SE3>& poses, int stride)>;

struct SearchStage {
  std::string name;
  SE3 T_best = SE3::Identity();
  Score best;
  std::size_t evaluations = 0;
  double seconds = 0.0;
};

struct SearchResult {
  SE3 T_best = SE3::Identity();
  Score best;
  Score initial;
  std::size_t evaluations = 0;
  std::vector<SearchStage> stages;
  bool cancelled = false;
};

/// Runs the schedule in `settings` from T_init over +-rotation_range_rad / +-translation_range_m.
/// Random samples are drawn from `seed` (calibench::Rng), so results are reproducible; ties
/// go to the earliest candidate, so they do not depend on the number of threads. `frames` is
/// the number of frames the evaluator scores jointly (it divides settings.min_improvement).
SearchResult search_extrinsic(const SE3& T_init, double rotation_range_rad,
                              double translation_range_m, const SearchSettings& settings,
                              std::uint64_t seed, const BatchEvaluator& evaluate,
                              const std::atomic<bool>* cancel = nullptr, int frames = 1);

/// Rotation-only grid of (2 n + 1)^3 corrections, +-n steps of `step_rad` per axis.
std::vector<Vec6> rotation_grid(int half_steps, double step_rad);

}  // namespace calibench::calib_anything
