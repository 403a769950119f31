#pragma once
// The reference weights calibench ships (weights/ in the source tree): one ladder per learned
// method, each file listed with its sha256 in weights/manifest.json beside how it was made
// (commands, seeds) and its held-out figures. A learned method given no `weights` (or
// `weights: reference`) runs its reference ladder, after every file's sha256 is checked.
//
//   weights/manifest.json            {"format": 1, "ladders": {"lccnet": {...}, ...}}
//   weights/lccnet/ladder.json       the ladder manifest (learning/ladder.hpp)
//   weights/lccnet/stage1_*.pt(.json) fp16 checkpoints and their sidecars
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "calibench/core/decalibration.hpp"
#include "calibench/learning/ladder.hpp"

namespace calibench::learning {

namespace fs = std::filesystem;

/// Lower-case hex SHA-256 of a file's bytes (OpenSSL). Throws DataError naming the file when it
/// cannot be read.
std::string sha256_file(const fs::path& file);

/// The folder of reference weights, the first of: $CALIBENCH_WEIGHTS; the source tree's
/// weights/ (where this calibench was built from); <executable>/../share/calibench/weights.
/// Only folders holding a manifest.json count; empty when there is none.
fs::path reference_weights_dir();

/// One shipped ladder, as weights/manifest.json lists it.
struct ReferenceLadder {
  std::string method;
  fs::path ladder;                            ///< absolute path of its ladder.json
  std::map<std::string, std::string> sha256;  ///< file (relative to the weights folder) -> hash
  std::string preset;
  std::string precision;
  std::string info_json = "{}";  ///< how it was made and its figures, as written (JSON object)
};

/// The reference ladder of `method` in `dir` (default: reference_weights_dir()), with the
/// sha256 of every file it lists checked. Throws ConfigError when no reference ladder ships for
/// the method (naming what to do instead), DataError naming the file whose hash or size differs.
ReferenceLadder reference_ladder(const std::string& method, const fs::path& dir = {});

/// The methods that have a reference ladder in `dir` (default: reference_weights_dir()).
std::vector<std::string> reference_methods(const fs::path& dir = {});

/// The checkpoint of a reference ladder to fine-tune from for `range`: the stage trained for
/// exactly that range, else the first stage (the widest). `chosen` receives a line saying which.
fs::path reference_stage_for(const ReferenceLadder& ladder, const DecalibRange& range,
                             std::string* chosen = nullptr);

/// Copy a trained ladder (or a single checkpoint) into `out_dir` with its weights stored in
/// `precision` ("fp16" or "fp32"): one checkpoint and sidecar per stage and a ladder.json.
/// Returns the written ladder manifest's path.
fs::path export_ladder(const fs::path& weights, const std::string& precision,
                       const fs::path& out_dir);

/// Add (or replace) `method`'s entry in `weights_dir`/manifest.json for the ladder in
/// `weights_dir`/`method`/ladder.json: every file of the ladder with its sha256 and size, and
/// `info_json` (a JSON object: commands, seeds, figures). Written atomically.
void register_reference_ladder(const fs::path& weights_dir, const std::string& method,
                               const std::string& info_json);

}  // namespace calibench::learning
