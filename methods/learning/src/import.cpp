#include "calibench/learning/import.hpp"

#include <cmath>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/version.hpp"
#include "calibench/learning/architecture.hpp"
#include "calibench/learning/checkpoint.hpp"
#include "calibench/learning/ladder.hpp"

namespace calibench::learning {

ImportResult import_official_weights(const ImportJob& job) {
  const Architecture& arch = ArchitectureRegistry::instance().get(job.architecture);
  if (!arch.official_key_map) {
    throw ConfigError("import-weights: architecture '" + arch.name +
                      "' has no loader for published weights");
  }
  check_preset(arch, job.preset);
  if (job.files.empty()) throw ConfigError("import-weights: no weight files given");
  std::vector<DecalibRange> ranges = job.ranges;
  if (ranges.empty()) {
    const auto ladder = default_ladder_ranges();
    if (job.files.size() > ladder.size()) {
      throw ConfigError(
          fmt::format("import-weights: {} files but the default ladder has {} "
                      "stages; give --ranges",
                      job.files.size(), ladder.size()));
    }
    ranges.assign(ladder.begin(), ladder.begin() + static_cast<std::ptrdiff_t>(job.files.size()));
  }
  if (ranges.size() != job.files.size()) {
    throw ConfigError(
        fmt::format("import-weights: {} files but {} ranges", job.files.size(), ranges.size()));
  }
  if (job.out_dir.empty()) throw ConfigError("import-weights: --out is required");
  if (fs::exists(job.out_dir) && !fs::is_empty(job.out_dir) && !job.force) {
    throw ConfigError("import-weights: output folder " + job.out_dir.string() +
                      " exists and is not empty (use --force to write into it)");
  }
  const std::string options = resolve_architecture_options(arch, YAML::Load(arch.official_options));
  const PreprocessSettings pre = preprocess_settings(arch, job.preset, options);

  // Read and fit every file before writing anything.
  ImportResult result;
  std::vector<std::shared_ptr<CalibrationNet>> nets;
  for (const fs::path& file : job.files) {
    const TorchFile torch_file = read_torch_file(file);
    auto net = create_network(arch, job.preset, YAML::Load(options));
    ImportedStage stage;
    stage.source = file;
    stage.format = torch_file.format;
    stage.epoch = torch_file.epoch;
    stage.report =
        apply_state_dict(*net, torch_file.state, arch.official_key_map, true, "", file.string());
    result.stages.push_back(stage);
    nets.push_back(net);
  }

  fs::create_directories(job.out_dir);
  LadderManifest manifest;
  manifest.architecture = arch.name;
  manifest.preset = job.preset;
  for (std::size_t k = 0; k < job.files.size(); ++k) {
    const DecalibRange& range = ranges[k];
    const LadderStageSpec spec = ladder_stage(k, range);
    ImportedStage& stage = result.stages[k];
    CheckpointMeta meta;
    meta.architecture = arch.name;
    meta.preset = job.preset;
    meta.input_width = pre.input_width;
    meta.input_height = pre.input_height;
    meta.range = range;
    meta.protocol = DecalibProtocol::kUniformPerAxis;
    meta.training_data = {"published weights: " + fs::absolute(stage.source).string()};
    meta.calibench_version = calibench::version();
    meta.torch_version = TORCH_VERSION;
    meta.created_utc = utc_timestamp();
    meta.architecture_options = options;
    if (stage.epoch) meta.epochs_planned = meta.epochs_done = static_cast<int>(*stage.epoch);
    nlohmann::json settings = {
        {"imported_from", fs::absolute(stage.source).string()},
        {"format",
         stage.format == TorchFileFormat::kLegacy ? "legacy (torch <= 1.5)" : "zip (torch >= 1.6)"},
        {"loaded_keys", stage.report.loaded.size()},
        {"ignored_keys", stage.report.ignored}};
    meta.settings_json = settings.dump();
    stage.checkpoint = job.out_dir / spec.checkpoint;
    save_checkpoint(stage.checkpoint, *nets[k], meta);
    manifest.stages.push_back(spec);
  }
  result.manifest = job.out_dir / "ladder.json";
  manifest.write(result.manifest);
  return result;
}

}  // namespace calibench::learning
