#include "calibench/calib_anything/search.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include <fmt/format.h>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/random.hpp"

namespace calibench::calib_anything {
namespace {

constexpr double kDeg = M_PI / 180.0;

bool better(const Score& a, const Score& b) {
  if (!a.valid) return false;
  if (!b.valid) return true;
  return a.objective > b.objective;
}

// State shared by the stages: the current best pose and its score.
struct Searcher {
  const BatchEvaluator& evaluate;
  const SearchSettings& settings;
  const std::atomic<bool>* cancel;
  SearchResult result;
  SE3 current;
  Score current_score;
  double margin = 0.0;  // min_improvement / frames

  bool cancelled() const { return cancel != nullptr && cancel->load(); }

  // Scores corrections around the current pose and moves to the best one if it improves.
  void stage(const std::string& name, const std::vector<Vec6>& vars, bool pyramid) {
    if (cancelled()) {
      result.cancelled = true;
      return;
    }
    const auto start = std::chrono::steady_clock::now();
    std::vector<SE3> poses(vars.size());
    for (std::size_t k = 0; k < vars.size(); ++k) poses[k] = delta_transform(vars[k]) * current;
    std::vector<std::size_t> order(poses.size());
    std::iota(order.begin(), order.end(), 0);
    std::vector<Score> scores;
    std::size_t evaluations = 0;
    const int stride = settings.pyramid_stride;
    if (pyramid && stride > 1 && poses.size() > static_cast<std::size_t>(settings.pyramid_keep)) {
      // Coarse level: every stride-th point; keep the best poses, rescore them on all points.
      const std::vector<Score> coarse = evaluate(poses, stride);
      evaluations += poses.size();
      std::stable_sort(order.begin(), order.end(),
                       [&](std::size_t a, std::size_t b) { return better(coarse[a], coarse[b]); });
      order.resize(settings.pyramid_keep);
      std::sort(order.begin(), order.end());
      std::vector<SE3> kept;
      for (std::size_t k : order) kept.push_back(poses[k]);
      scores = evaluate(kept, 1);
      evaluations += kept.size();
    } else {
      scores = evaluate(poses, 1);
      evaluations += poses.size();
    }
    std::size_t best = scores.size();
    for (std::size_t k = 0; k < scores.size(); ++k) {
      if (better(scores[k], best == scores.size() ? current_score : scores[best])) best = k;
    }
    // Move only on a gain beyond the noise margin (min_improvement / frames).
    if (best < scores.size() && better(scores[best], current_score) &&
        (!current_score.valid || scores[best].objective > current_score.objective + margin)) {
      current = poses[order[best]];
      current_score = scores[best];
    }
    SearchStage st;
    st.name = name;
    st.T_best = current;
    st.best = current_score;
    st.evaluations = evaluations;
    st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    result.evaluations += evaluations;
    result.stages.push_back(st);
  }
};

std::vector<Vec6> random_vars(int n, double rot, double trans, Rng& rng) {
  std::vector<Vec6> vars(n);
  for (Vec6& v : vars) {
    for (int k = 0; k < 3; ++k) v[k] = rng.uniform(-rot, rot);
    for (int k = 3; k < 6; ++k) v[k] = rng.uniform(-trans, trans);
  }
  return vars;
}

// A (2 half_steps + 1)^3 grid over three of the six parameters, from `first` (0: rotation,
// 3: translation), the others zero.
std::vector<Vec6> axis_grid(int first, int half_steps, double step) {
  std::vector<Vec6> vars;
  vars.reserve(static_cast<std::size_t>(std::pow(2 * half_steps + 1, 3)));
  for (int i = -half_steps; i <= half_steps; ++i)
    for (int j = -half_steps; j <= half_steps; ++j)
      for (int k = -half_steps; k <= half_steps; ++k) {
        Vec6 v = Vec6::Zero();
        v[first] = i * step;
        v[first + 1] = j * step;
        v[first + 2] = k * step;
        vars.push_back(v);
      }
  return vars;
}

std::vector<Vec6> translation_grid(int half_steps, double step_m) {
  return axis_grid(3, half_steps, step_m);
}

// `rounds` random rounds named PREFIX-random-R around the searcher's current pose, their ranges
// halving from rot / trans; round r draws from mix_seed(seed, stream, base + r).
void halving_rounds(Searcher& search, const std::string& prefix, int rounds, int samples,
                    double rot, double trans, std::uint64_t seed, std::uint64_t stream,
                    std::uint64_t base) {
  for (int r = 0; r < rounds && !search.result.cancelled; ++r) {
    Rng rng(mix_seed(seed, stream, base + static_cast<std::uint64_t>(r)));
    search.stage(fmt::format("{}-random-{}", prefix, r), random_vars(samples, rot, trans, rng),
                 false);
    rot /= 2.0;
    trans /= 2.0;
  }
}

// schedule: coarse-to-fine (see SearchSettings and README, "Search").
void coarse_to_fine(Searcher& search, double rotation_range_rad, double translation_range_m,
                    const SearchSettings& s, std::uint64_t seed) {
  const auto start = std::chrono::steady_clock::now();
  const double step = s.c2f_rotation_step_deg * kDeg;
  const double range = std::max(rotation_range_rad, s.c2f_rotation_range_deg * kDeg);
  const int half = std::max(1, static_cast<int>(std::ceil(range / step - 1e-9)));
  const std::vector<Vec6> grid = rotation_grid(half, step);
  std::vector<SE3> poses(grid.size());
  for (std::size_t k = 0; k < grid.size(); ++k) poses[k] = delta_transform(grid[k]) * search.current;
  const std::vector<Score> coarse = search.evaluate(poses, s.c2f_stride);
  std::vector<std::size_t> order(poses.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return better(coarse[a], coarse[b]); });
  // The best c2f_keep coarse poses that are pairwise at least c2f_min_separation_deg apart.
  std::vector<SE3> hypotheses;
  for (std::size_t k : order) {
    if (static_cast<int>(hypotheses.size()) >= s.c2f_keep || !coarse[k].valid) break;
    bool distinct = true;
    for (const SE3& h : hypotheses)
      if (rotation_distance(h.linear(), poses[k].linear()) < s.c2f_min_separation_deg * kDeg)
        distinct = false;
    if (distinct) hypotheses.push_back(poses[k]);
  }
  SearchStage st;
  st.name = fmt::format("c2f-coarse-{}", hypotheses.size());
  st.T_best = hypotheses.empty() ? search.current : hypotheses.front();
  st.best = search.current_score;
  st.evaluations = poses.size();
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  search.result.evaluations += poses.size();
  search.result.stages.push_back(st);
  if (hypotheses.empty()) return;

  // Refine each hypothesis on all points; the best refined one wins (ties: the earlier one).
  const int half_t = std::max(1, static_cast<int>(std::lround(translation_range_m /
                                                              s.c2f_translation_step_m)));
  SE3 best_pose = search.current;
  Score best_score = search.current_score;
  for (std::size_t h = 0; h < hypotheses.size() && !search.result.cancelled; ++h) {
    Searcher sub{search.evaluate, s, search.cancel, {}, hypotheses[h], {}};
    sub.current_score = search.evaluate({hypotheses[h]}, 1).front();
    sub.margin = search.margin;
    sub.stage(fmt::format("c2f-{}-translation", h),
              translation_grid(half_t, s.c2f_translation_step_m), false);
    const double fine = step / 3.0;
    sub.stage(fmt::format("c2f-{}-rotation", h), rotation_grid(3, fine), false);
    halving_rounds(sub, fmt::format("c2f-{}", h), s.c2f_rounds, s.c2f_samples, fine,
                   s.c2f_translation_step_m / 2.0, seed, 5, h * 1000);
    search.result.evaluations += sub.result.evaluations + 1;
    for (const SearchStage& x : sub.result.stages) search.result.stages.push_back(x);
    if (sub.result.cancelled) search.result.cancelled = true;
    if (better(sub.current_score, best_score)) {
      best_pose = sub.current;
      best_score = sub.current_score;
    }
  }
  search.current = best_pose;
  search.current_score = best_score;
  if (s.c2f_polish_step_m <= 0 || search.result.cancelled) return;
  // Polish the winner: a fine translation grid at its rotation, a fine rotation grid, two
  // random rounds.
  search.stage("c2f-polish-translation",
               translation_grid(s.c2f_polish_half_steps, s.c2f_polish_step_m), false);
  const double fine = step / 9.0;
  search.stage("c2f-polish-rotation", rotation_grid(3, fine), false);
  halving_rounds(search, "c2f-polish", 2, s.c2f_samples, fine, s.c2f_polish_step_m / 2.0, seed,
                 6, 0);
}

}  // namespace

SE3 delta_transform(const Vec6& var) {
  return make_transform(rotation_from_euler(var[0], var[1], var[2]), Vec3(var[3], var[4], var[5]));
}

std::vector<Vec6> rotation_grid(int half_steps, double step_rad) {
  return axis_grid(0, half_steps, step_rad);
}

SearchResult search_extrinsic(const SE3& T_init, double rotation_range_rad,
                              double translation_range_m, const SearchSettings& s,
                              std::uint64_t seed, const BatchEvaluator& evaluate,
                              const std::atomic<bool>* cancel, int frames) {
  Searcher search{evaluate, s, cancel, {}, T_init, {}};
  search.current_score = evaluate({T_init}, 1).front();
  search.margin = s.min_improvement / std::max(1, frames);
  search.result.initial = search.current_score;
  search.result.evaluations = 1;
  if (s.schedule == Schedule::kPaper) {
    // Stage 1 (paper): brute force over rotation, +-range in range / n steps (5 deg, 0.5 deg).
    const double coarse = std::max(rotation_range_rad, 1e-6) / s.coarse_half_steps;
    search.stage("rotation-grid", rotation_grid(s.coarse_half_steps, coarse), true);
    // Stage 2: a finer rotation grid around it (+-0.9 deg in 0.15 deg for a 0.5 deg step).
    const double fine = s.fine_step * coarse;
    const int fine_half = static_cast<int>(std::lround(s.fine_half_width / s.fine_step));
    search.stage("fine-grid", rotation_grid(fine_half, fine), true);
    // Stage 3: random refinement of all six parameters. The translation range starts at the
    // decalibration range and halves down to the paper's +-0.1 m (rotation +-random_rotation
    // coarse steps); then both halve together down to random_min_translation_m, each round
    // centred on the best pose so far.
    double rot = s.random_rotation * coarse;
    int round = 0;
    double trans = std::max(translation_range_m, s.random_translation_m);
    while (!search.result.cancelled) {
      Rng rng(mix_seed(seed, 3, round));
      search.stage(fmt::format("random-{:.3f}m", trans),
                   random_vars(s.random_samples, rot, trans, rng), false);
      ++round;
      if (trans <= s.random_min_translation_m * 1.0001) break;
      if (trans <= s.random_translation_m * 1.0001) rot /= 2.0;
      trans = trans > s.random_translation_m * 1.0001
                  ? std::max(trans / 2.0, s.random_translation_m)
                  : std::max(trans / 2.0, s.random_min_translation_m);
    }
    if (s.final_rotation_grid) search.stage("final-grid", rotation_grid(fine_half, fine), false);
  } else if (s.schedule == Schedule::kCoarseToFine) {
    coarse_to_fine(search, rotation_range_rad, translation_range_m, s, seed);
  } else {
    // The public code's schedule: random rounds, range + 0.5 deg / + 0.05 m, shrinking.
    double rot = rotation_range_rad + 0.5 * kDeg;
    double trans = translation_range_m + 0.05;
    int round = 0;
    do {
      Rng rng(mix_seed(seed, 4, round));
      search.stage(fmt::format("round-{}", round), random_vars(s.rounds_samples, rot, trans, rng),
                   false);
      rot /= s.rounds_rotation_shrink;
      trans /= s.rounds_translation_shrink;
      ++round;
    } while (rot > s.rounds_stop_rotation_deg * kDeg && !search.result.cancelled);
  }
  search.result.T_best = search.current;
  search.result.best = search.current_score;
  return search.result;
}

}  // namespace calibench::calib_anything
