#pragma once
// Helpers shared by the renderer's test files (one executable, test_render): a temporary folder
// per name, and render settings without lighting or camera effects.
#include <unistd.h>

#include <filesystem>
#include <string>

#include "calibench/core/io_util.hpp"
#include "calibench/render/settings.hpp"

namespace calibench::render {

inline fs::path temp_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() /
                     ("calibench_test_render_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  return p;
}

/// Settings that make pixel values proportional to albedo (no lighting or camera effects).
inline RenderSettings flat_settings(int supersampling) {
  RenderSettings s;
  s.supersampling = supersampling;
  s.shading = false;
  s.shadows = false;
  s.haze = false;
  s.sensor_noise = false;
  s.vignetting = false;
  s.filmic = false;
  s.gamma = 1.0;
  s.exposure_ev = 0.0;
  return s;
}

}  // namespace calibench::render
