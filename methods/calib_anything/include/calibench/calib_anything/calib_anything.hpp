#pragma once
// Calib-Anything (Luo, Yan, Li 2023) as a calibench method: `calib-anything`.
//
// estimate() is pure: masks come from the provider the configuration built (a SAM folder is
// read when the method is created), the point cloud from the frame. Thin or degenerate input
// (no points in the image, no masks, no 3D segments, no pose with enough points) gives an
// Estimate with ok = false and the reason; it never throws for those.
#include <memory>
#include <string>
#include <vector>

#include "calibench/calib_anything/masks.hpp"
#include "calibench/calib_anything/score.hpp"
#include "calibench/calib_anything/search.hpp"
#include "calibench/calib_anything/settings.hpp"
#include "calibench/methods/method.hpp"

namespace calibench::calib_anything {

/// The frames of one calibration, ready to score, or the reason they are not.
struct Problem {
  std::vector<ScoreFrame> frames;
  std::string failure;  ///< empty when usable
  double rotation_range_rad = 0.0;
  double translation_range_m = 0.0;
  std::size_t points = 0, masks = 0, segments = 0;
  double seconds_masks = 0.0, seconds_preprocess = 0.0;
};

/// Search ranges: the context's decalibration range where it is known, else the settings'.
void search_ranges(const SearchSettings& settings, const methods::Context& context,
                   double& rotation_rad, double& translation_m);

/// Masks and preprocessing of `frames` (the first is the frame being calibrated).
Problem prepare_problem(const std::vector<const Frame*>& frames, const SE3& T_init,
                        double rotation_range_rad, double translation_range_m,
                        const CalibAnythingSettings& settings, const MaskProvider& masks);

class CalibAnythingMethod : public methods::Method {
 public:
  explicit CalibAnythingMethod(CalibAnythingSettings settings);
  std::string name() const override { return "calib-anything"; }
  YAML::Node settings() const override { return settings_to_yaml(settings_); }
  methods::Estimate estimate(const Frame& frame, const SE3& T_init,
                             const methods::Context& context) override;
  const CalibAnythingSettings& config() const { return settings_; }

 private:
  CalibAnythingSettings settings_;
  std::shared_ptr<const MaskProvider> masks_;
};

/// Registers `calib-anything` (config: the YAML of CalibAnythingSettings).
void register_calib_anything_method(methods::MethodRegistry& registry);

}  // namespace calibench::calib_anything
