#pragma once
// Helpers shared by the raycast test files (one executable, test_raycast): a temporary folder
// per name, and a scene of a single object.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <utility>

#include "calibench/core/io_util.hpp"
#include "calibench/scenes/scene.hpp"

namespace calibench::raycast {

inline constexpr double kDeg = M_PI / 180.0;

inline fs::path temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() /
                       ("calibench_test_raycast_" + name + "_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

/// A scene of one object (instance 3) of one material of the given reflectivity.
inline scenes::Scene single_object_scene(
    scenes::Mesh mesh, float reflectivity = 0.5f,
    scenes::SemanticClass cls = scenes::SemanticClass::kBuilding) {
  scenes::Scene scene;
  scenes::Material m;
  m.name = "test";
  m.reflectivity = reflectivity;
  scene.materials.push_back(m);
  scene.objects.push_back({"object", std::move(mesh), 0, cls, 3});
  return scene;
}

}  // namespace calibench::raycast
