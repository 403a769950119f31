#pragma once
// Scene description files (YAML). See scenes/presets/street.yaml for a commented example.
// Errors name the file, the line and the key; unknown keys are errors.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "calibench/scenes/scene.hpp"

namespace calibench::scenes {

/// Changes applied while a scene file is read, so that a sequence generator (or a robustness
/// sweep) can vary a scene without editing its file.
struct SceneOverrides {
  std::uint64_t seed = 0;  ///< non-zero replaces the file's `seed`
  /// Replaces `street.density` (0..3: cars, poles, trees, signs). The scene must have a
  /// procedural `street:` block.
  std::optional<double> street_density;
};

/// Load a scene file: meshes (OBJ, PLY, glTF through Assimp, paths relative to the file),
/// primitives, materials, textures, the procedural street, sun, sky, trajectory and rig.
/// `seed_override`, when non-zero, replaces the file's `seed`.
Scene load_scene(const fs::path& path, std::uint64_t seed_override = 0);
/// The same from text; `source` names the file in error messages and anchors relative paths.
Scene parse_scene(const std::string& yaml_text, const fs::path& source,
                  std::uint64_t seed_override = 0);
/// The same two with every override.
Scene load_scene(const fs::path& path, const SceneOverrides& overrides);
Scene parse_scene(const std::string& yaml_text, const fs::path& source,
                  const SceneOverrides& overrides);
/// Path of a shipped preset ("street", "canyon", ...) or of an existing file. Throws
/// ConfigError listing the presets when neither exists.
fs::path resolve_scene_path(const std::string& name_or_path);
/// Directory holding the shipped presets (scenes/presets in the source tree).
fs::path presets_dir();

/// Load a mesh file through Assimp into one Mesh (all nodes flattened, their transforms
/// applied). Throws DataError naming the file when it is missing or unreadable.
Mesh load_mesh_file(const fs::path& path);

}  // namespace calibench::scenes
