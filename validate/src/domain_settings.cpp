// Domain-statistics settings (their check), and the names and units of the statistics.
#include "calibench/validate/domain_stats.hpp"

#include <map>

#include <fmt/format.h>

#include "calibench/core/error.hpp"

namespace calibench::validate {

void DomainStatsSettings::validate() const {
  auto fail = [](const std::string& field, const std::string& expected) {
    throw ConfigError(fmt::format("domain statistics settings: '{}' must be {}", field, expected));
  };
  if (intensity_bins < 2) fail("intensity_bins", ">= 2");
  if (!(range_max_m > 0)) fail("range_max_m", "> 0");
  if (range_bins < 2) fail("range_bins", ">= 2");
  if (!(zero_intensity >= 0 && zero_intensity < 1)) fail("zero_intensity", "in [0, 1)");
  if (ring_elevations_deg.empty()) fail("ring_elevations_deg", "non-empty");
  if (!(firings_per_revolution > 0)) fail("firings_per_revolution", "> 0");
  if (azimuth_bins < 1) fail("azimuth_bins", ">= 1");
  if (!(min_azimuth_coverage >= 0 && min_azimuth_coverage <= 1))
    fail("min_azimuth_coverage", "in [0, 1]");
  if (!(canny_low >= 0 && canny_low <= canny_high)) fail("canny_low/high", "0 <= low <= high");
  if (colour_bins < 2 || colour_bins > 256) fail("colour_bins", "in [2, 256]");
  if (!(depth_edge_jump_m > 0)) fail("depth_edge_jump_m", "> 0");
  if (!(depth_edge_jump_rel >= 0)) fail("depth_edge_jump_rel", ">= 0");
  if (edge_tolerance_px < 0) fail("edge_tolerance_px", ">= 0");
  if (mi_bins < 2) fail("mi_bins", ">= 2");
  if (!(mi_intensity_max > 0)) fail("mi_intensity_max", "> 0");
}

const std::vector<std::string>& scalar_statistic_names() {
  static const std::vector<std::string> names = {"points",
                                                 "intensity_mean",
                                                 "zero_intensity_share",
                                                 "range_median_m",
                                                 "range_p95_m",
                                                 "return_share",
                                                 "azimuth_coverage",
                                                 "in_image_share",
                                                 "grey_mean",
                                                 "grey_std",
                                                 "gradient_energy",
                                                 "laplacian_var",
                                                 "edge_density",
                                                 "noise_sigma",
                                                 "saturation_share",
                                                 "black_share",
                                                 "depth_edge_on_image_edge",
                                                 "image_edge_base_rate",
                                                 "intensity_grey_mi_bits"};
  return names;
}

const std::vector<std::string>& histogram_statistic_names() {
  static const std::vector<std::string> names = {
      "intensity", "range_m", "returns_per_ring", "drops_azimuth_deg", "drops_ring", "grey", "blue",
      "green",     "red"};
  return names;
}

std::string statistic_unit(const std::string& name) {
  static const std::map<std::string, std::string> units = {
      {"points", "points per scan"},
      {"intensity_mean", "reflectance [0, 1]"},
      {"zero_intensity_share", "share of returns"},
      {"range_median_m", "m"},
      {"range_p95_m", "m"},
      {"return_share", "returns / (rings x firings)"},
      {"azimuth_coverage", "share of 5 degree cells with returns"},
      {"in_image_share", "share of points"},
      {"grey_mean", "grey level"},
      {"grey_std", "grey level"},
      {"gradient_energy", "(grey levels / px)^2"},
      {"laplacian_var", "grey levels^2"},
      {"edge_density", "share of pixels (Canny)"},
      {"noise_sigma", "grey levels (Immerkaer)"},
      {"saturation_share", "share of pixels at 255"},
      {"black_share", "share of pixels at 0"},
      {"depth_edge_on_image_edge", "share of depth edges"},
      {"image_edge_base_rate", "share of projected points"},
      {"intensity_grey_mi_bits", "bits"},
      {"intensity", "reflectance"},
      {"range_m", "m"},
      {"returns_per_ring", "ring (0 = top)"},
      {"drops_azimuth_deg", "azimuth (deg)"},
      {"drops_ring", "ring (0 = top)"},
      {"grey", "grey level"},
      {"blue", "blue level"},
      {"green", "green level"},
      {"red", "red level"}};
  const auto it = units.find(name);
  return it == units.end() ? std::string() : it->second;
}

}  // namespace calibench::validate
