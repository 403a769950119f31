#include "calibench/calib_anything/calib_anything.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "calibench/calib_anything/edge_refine.hpp"
#include "calibench/calib_anything/preprocess.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"

namespace calibench::calib_anything {
namespace {

constexpr double kDeg = M_PI / 180.0;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

methods::Estimate failure(const SE3& T_init, const std::string& reason) {
  methods::Estimate est;
  est.T_est = T_init;
  est.ok = false;
  est.converged = false;
  est.failure_reason = reason;
  return est;
}

}  // namespace

void search_ranges(const SearchSettings& s, const methods::Context& context, double& rotation_rad,
                   double& translation_m) {
  rotation_rad =
      context.max_rotation_rad > 0 ? context.max_rotation_rad : s.rotation_range_deg * kDeg;
  translation_m = context.max_translation_m > 0 ? context.max_translation_m : s.translation_range_m;
  // The coarse-to-fine schedule's first grid spans at least c2f_rotation_range_deg: the crop
  // must cover it.
  if (s.schedule == Schedule::kCoarseToFine)
    rotation_rad = std::max(rotation_rad, s.c2f_rotation_range_deg * kDeg);
}

Problem prepare_problem(const std::vector<const Frame*>& frames, const SE3& T_init,
                        double rotation_range_rad, double translation_range_m,
                        const CalibAnythingSettings& settings, const MaskProvider& provider) {
  Problem problem;
  problem.rotation_range_rad = rotation_range_rad;
  problem.translation_range_m = translation_range_m;
  for (const Frame* frame : frames) {
    const std::string which = frames.size() > 1 ? fmt::format("frame {}: ", frame->id) : "";
    auto start = std::chrono::steady_clock::now();
    MaskSet masks;
    try {
      masks = provider.masks(*frame);
    } catch (const Error& e) {
      problem.failure = which + "no masks: " + e.what();
      return problem;
    }
    problem.seconds_masks += seconds_since(start);
    if (masks.empty()) {
      problem.failure = which + fmt::format("the {} mask provider gave no masks", provider.name());
      return problem;
    }
    if (masks.width() != frame->camera.width || masks.height() != frame->camera.height) {
      problem.failure = which + "masks and camera differ in size";
      return problem;
    }
    start = std::chrono::steady_clock::now();
    const PreparedCloud cloud =
        preprocess_cloud(frame->cloud, frame->camera, T_init, rotation_range_rad,
                         translation_range_m, settings.preprocess);
    problem.seconds_preprocess += seconds_since(start);
    if (!cloud.ok()) {
      problem.failure = which + cloud.failure;
      return problem;
    }
    ScoreFrame sf =
        make_score_frame(frame->camera, std::move(masks), cloud, T_init, settings.score);
    int usable = 0;
    for (int count : sf.masks.pixel_count) usable += count >= sf.min_mask_pixels ? 1 : 0;
    if (usable == 0) {
      problem.failure = which + fmt::format("no mask has the {} pixels a mask needs to be scored",
                                            sf.min_mask_pixels);
      return problem;
    }
    if (sf.projected_init == 0) {
      problem.failure = which + "no LiDAR point projects into the image at T_init";
      return problem;
    }
    problem.points += sf.points.size();
    problem.masks += sf.masks.size();
    problem.segments += static_cast<std::size_t>(sf.n_segments);
    problem.frames.push_back(std::move(sf));
  }
  return problem;
}

CalibAnythingMethod::CalibAnythingMethod(CalibAnythingSettings settings)
    : settings_(std::move(settings)), masks_(make_mask_provider(settings_)) {}

methods::Estimate CalibAnythingMethod::estimate(const Frame& frame, const SE3& T_init,
                                                const methods::Context& context) {
  double rot = 0, trans = 0;
  search_ranges(settings_.search, context, rot, trans);
  std::vector<const Frame*> frames{&frame};
  for (const Frame* f : context.extra_frames)
    if (f != nullptr && f != &frame) frames.push_back(f);

  Problem problem = prepare_problem(frames, T_init, rot, trans, settings_, *masks_);
  if (!problem.failure.empty()) return failure(T_init, problem.failure);

  const auto start = std::chrono::steady_clock::now();
  const Scorer scorer(std::move(problem.frames), settings_.score, settings_.search.threads);
  const BatchEvaluator evaluate = [&scorer](const std::vector<SE3>& poses, int stride) {
    return scorer.evaluate_batch(poses, false, stride);
  };
  const SearchResult result =
      search_extrinsic(T_init, rot, trans, settings_.search, context.seed, evaluate, context.cancel,
                       static_cast<int>(scorer.frames().size()));
  if (!result.best.valid) {
    return failure(T_init,
                   "no candidate pose projects enough points into the masks to be "
                   "scored (empty projections)");
  }
  methods::Estimate est;
  est.T_est = result.T_best;
  est.ok = !result.cancelled;
  est.converged = !result.cancelled;
  if (result.cancelled) est.failure_reason = "cancelled";
  est.iterations = static_cast<int>(result.evaluations);
  for (const SearchStage& st : result.stages)
    est.stages.push_back({st.name, st.T_best, st.seconds});
  auto& d = est.diagnostics;
  d["edge_refine"] = settings_.edge_refine.enabled ? 1.0 : 0.0;
  if (settings_.edge_refine.enabled && !result.cancelled) {
    // calibench's edge refinement (edge_refine.hpp): from the search's result, over rotation
    // and the translation across the optical axis.
    const auto refine_start = std::chrono::steady_clock::now();
    std::vector<EdgeFrame> edge_frames;
    for (const Frame* f : frames) edge_frames.push_back(make_edge_frame(*f, settings_.edge_refine));
    const EdgeRefineResult refined =
        edge_refine(edge_frames, result.T_best, settings_.edge_refine,
                    mix_seed(context.seed, 12, 0), context.cancel, settings_.search.threads);
    est.T_est = refined.T;
    est.iterations += static_cast<int>(refined.evaluations);
    est.stages.push_back({"edge-refine", refined.T, seconds_since(refine_start)});
    d["edge_contrast_start"] = refined.start.valid ? refined.start.contrast : std::nan("");
    d["edge_contrast"] = refined.best.valid ? refined.best.contrast : std::nan("");
    d["edge_points_in_view"] = static_cast<double>(refined.best.edges_in_view);
    d["edge_moves"] = refined.moves;
    d["seconds_edge_refine"] = seconds_since(refine_start);
    if (refined.cancelled) {
      est.ok = est.converged = false;
      est.failure_reason = "cancelled";
    }
  }
  d["score"] = result.best.value;
  d["score_init"] = result.initial.valid ? result.initial.value : std::nan("");
  d["normal"] = result.best.normal;
  d["intensity"] = result.best.intensity;
  d["segment"] = result.best.segment;
  d["cluster"] = result.best.cluster;
  d["coverage"] = result.best.coverage;
  // Which objective and schedule ran (enum values, see settings.hpp: form 0 paper, 1 code,
  // 2 balanced; segment_term 0 paper, 1 nmi; schedule 0 paper, 1 random-rounds,
  // 2 coarse-to-fine), and the coverage exponent (0: the paper's score).
  d["profile"] = static_cast<double>(settings_.profile);  // 0 calibench, 1 paper
  d["score_form"] = static_cast<double>(settings_.score.form);
  d["segment_term"] = static_cast<double>(settings_.score.segment_term);
  d["coverage_exponent"] = settings_.score.coverage_exponent;
  d["schedule"] = static_cast<double>(settings_.search.schedule);
  d["masks_scored"] = result.best.masks_scored;
  d["frames"] = static_cast<double>(frames.size());
  d["points"] = static_cast<double>(problem.points);
  d["masks"] = static_cast<double>(problem.masks);
  d["segments"] = static_cast<double>(problem.segments);
  d["evaluations"] = static_cast<double>(result.evaluations);
  d["seconds_masks"] = problem.seconds_masks;
  d["seconds_preprocess"] = problem.seconds_preprocess;
  d["seconds_search"] = seconds_since(start);
  return est;
}

void register_calib_anything_method(methods::MethodRegistry& registry) {
  registry.add("calib-anything",
               "Calib-Anything (Luo et al. 2023): mask consistency of normals, intensity and 3D "
               "segments; masks: builtin | sam | gt",
               [](const YAML::Node& config) {
                 return std::make_unique<CalibAnythingMethod>(settings_from_yaml(config));
               });
}

}  // namespace calibench::calib_anything
