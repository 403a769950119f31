#include "calibench/learning/checkpoint.hpp"

#include <ctime>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/learning/architecture.hpp"

namespace calibench::learning {

std::string utc_timestamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

using nlohmann::json;

namespace {

json errors_to_json(const ErrorSummary& e) {
  return {{"n", e.n},
          {"rot_deg_mean", e.rot_deg_mean},
          {"rot_deg_median", e.rot_deg_median},
          {"trans_cm_mean", e.trans_cm_mean},
          {"trans_cm_median", e.trans_cm_median}};
}

ErrorSummary errors_from_json(const json& j) {
  ErrorSummary e;
  e.n = j.at("n").get<std::size_t>();
  e.rot_deg_mean = j.at("rot_deg_mean").get<double>();
  e.rot_deg_median = j.at("rot_deg_median").get<double>();
  e.trans_cm_mean = j.at("trans_cm_mean").get<double>();
  e.trans_cm_median = j.at("trans_cm_median").get<double>();
  return e;
}

std::string serialize(const std::function<void(torch::serialize::OutputArchive&)>& fill) {
  torch::serialize::OutputArchive archive;
  fill(archive);
  std::ostringstream os;
  archive.save_to(os);
  return os.str();
}

}  // namespace

std::string CheckpointMeta::to_json() const {
  json j = {{"format", format},
            {"architecture", architecture},
            {"preset", preset},
            {"input_width", input_width},
            {"input_height", input_height},
            {"range",
             {{"label", range.label()},
              {"max_rotation_rad", range.max_rotation_rad},
              {"max_translation_m", range.max_translation_m}}},
            {"protocol", calibench::to_string(protocol)},
            {"training_data", training_data},
            {"validation_data", validation_data},
            {"seed", seed},
            {"epochs_planned", epochs_planned},
            {"epochs_done", epochs_done},
            {"calibench_version", calibench_version},
            {"torch_version", torch_version},
            {"created_utc", created_utc},
            {"storage_precision", storage_precision},
            {"initial_errors", errors_to_json(initial)},
            {"final_errors", errors_to_json(final_errors)}};
  j["settings"] = settings_json.empty() ? json::object() : json::parse(settings_json);
  j["architecture_options"] =
      architecture_options.empty() ? json::object() : json::parse(architecture_options);
  return j.dump(2) + "\n";
}

CheckpointMeta CheckpointMeta::from_json(const std::string& text, const std::string& file) {
  CheckpointMeta m;
  const char* field = "(document)";
  try {
    const json j = json::parse(text);
    field = "format";
    m.format = j.at("format").get<int>();
    if (m.format != 1) throw DataError(file, fmt::format("unsupported format {}", m.format));
    field = "architecture";
    m.architecture = j.at("architecture").get<std::string>();
    field = "preset";
    m.preset = j.at("preset").get<std::string>();
    field = "input_width";
    m.input_width = j.at("input_width").get<int>();
    field = "input_height";
    m.input_height = j.at("input_height").get<int>();
    field = "range";
    m.range.max_rotation_rad = j.at("range").at("max_rotation_rad").get<double>();
    m.range.max_translation_m = j.at("range").at("max_translation_m").get<double>();
    field = "protocol";
    m.protocol = parse_protocol(j.at("protocol").get<std::string>());
    field = "training_data";
    m.training_data = j.at("training_data").get<std::vector<std::string>>();
    field = "validation_data";
    m.validation_data = j.at("validation_data").get<std::vector<std::string>>();
    field = "seed";
    m.seed = j.at("seed").get<std::uint64_t>();
    field = "epochs_planned";
    m.epochs_planned = j.at("epochs_planned").get<int>();
    field = "epochs_done";
    m.epochs_done = j.at("epochs_done").get<int>();
    field = "calibench_version";
    m.calibench_version = j.at("calibench_version").get<std::string>();
    field = "torch_version";
    m.torch_version = j.value("torch_version", std::string());
    field = "created_utc";
    m.created_utc = j.value("created_utc", std::string());
    field = "storage_precision";  // absent before export existed: fp32
    m.storage_precision = j.value("storage_precision", std::string("fp32"));
    if (m.storage_precision != "fp32" && m.storage_precision != "fp16") {
      throw DataError(file, 0, field,
                      "expected \"fp32\" or \"fp16\", not \"" + m.storage_precision + "\"");
    }
    field = "initial_errors";
    m.initial = errors_from_json(j.at("initial_errors"));
    field = "final_errors";
    m.final_errors = errors_from_json(j.at("final_errors"));
    field = "settings";
    m.settings_json = j.value("settings", json::object()).dump();
    field = "architecture_options";  // absent in checkpoints written before it existed
    m.architecture_options = j.value("architecture_options", json::object()).dump();
  } catch (const DataError&) {
    throw;
  } catch (const std::exception& e) {
    throw DataError(file, 0, field, std::string("checkpoint metadata: ") + e.what());
  }
  return m;
}

fs::path metadata_path(const fs::path& checkpoint) {
  return checkpoint.string() + ".json";
}
fs::path optimizer_path(const fs::path& checkpoint) {
  return checkpoint.string() + ".optim";
}

void save_checkpoint(const fs::path& file, CalibrationNet& net, const CheckpointMeta& meta,
                     torch::optim::Optimizer* optimizer) {
  if (file.has_parent_path()) fs::create_directories(file.parent_path());
  write_file_atomic(file, serialize([&](auto& archive) { net.save(archive); }));
  if (optimizer != nullptr) {
    write_file_atomic(optimizer_path(file),
                      serialize([&](auto& archive) { optimizer->save(archive); }));
  }
  write_file_atomic(metadata_path(file), meta.to_json());
}

namespace {

// The keys of the resume state (FILE.optim as save_training_state writes it).
constexpr const char* kStateNet = "calibench_state_net";
constexpr const char* kStateOptimizer = "calibench_state_optimizer";
constexpr const char* kStateMeta = "calibench_state_meta";

// FILE.optim read whole, or nullopt when it is absent or holds the optimizer state alone
// (written by save_checkpoint or before save_training_state existed).
std::optional<torch::serialize::InputArchive> read_state_archive(const fs::path& file,
                                                                 const torch::Device& device) {
  const fs::path state = optimizer_path(file);
  if (!fs::exists(state)) return std::nullopt;
  torch::serialize::InputArchive archive;
  try {
    std::istringstream is(read_file(state));
    archive.load_from(is, device);
    c10::IValue meta;
    if (!archive.try_read(kStateMeta, meta)) return std::nullopt;
  } catch (const c10::Error& e) {
    throw DataError(state.string(),
                    std::string("cannot read the training state: ") + e.what_without_backtrace());
  }
  return archive;
}

}  // namespace

void save_training_state(const fs::path& file, CalibrationNet& net, const CheckpointMeta& meta,
                         torch::optim::Optimizer& optimizer) {
  if (file.has_parent_path()) fs::create_directories(file.parent_path());
  const std::string meta_json = meta.to_json();
  write_file_atomic(optimizer_path(file), serialize([&](auto& archive) {
                      torch::serialize::OutputArchive weights, state;
                      net.save(weights);
                      optimizer.save(state);
                      archive.write(kStateNet, weights);
                      archive.write(kStateOptimizer, state);
                      archive.write(kStateMeta, c10::IValue(meta_json));
                    }));
  write_file_atomic(file, serialize([&](auto& archive) { net.save(archive); }));
  write_file_atomic(metadata_path(file), meta_json);
}

std::optional<CheckpointMeta> read_resume_meta(const fs::path& file) {
  if (auto archive = read_state_archive(file, torch::kCPU)) {
    c10::IValue meta;
    archive->read(kStateMeta, meta);
    return CheckpointMeta::from_json(meta.toStringRef(), optimizer_path(file).string());
  }
  if (fs::exists(metadata_path(file))) return read_checkpoint_meta(file);
  return std::nullopt;
}

CheckpointMeta load_training_state(const fs::path& file, CalibrationNet& net, int input_width,
                                   int input_height, torch::optim::Optimizer& optimizer) {
  torch::Device device = torch::kCPU;
  const auto params = net.parameters();
  if (!params.empty()) device = params.front().device();
  auto archive = read_state_archive(file, device);
  if (!archive) return load_checkpoint(file, net, input_width, input_height, &optimizer);
  const std::string where = optimizer_path(file).string();
  c10::IValue meta_text;
  archive->read(kStateMeta, meta_text);
  const CheckpointMeta meta = CheckpointMeta::from_json(meta_text.toStringRef(), where);
  check_compatible(meta, net, input_width, input_height, file);
  try {
    torch::serialize::InputArchive weights, state;
    archive->read(kStateNet, weights);
    archive->read(kStateOptimizer, state);
    net.load(weights);
    optimizer.load(state);
  } catch (const c10::Error& e) {
    throw DataError(where, std::string("cannot read the training state: ") +
                               e.what_without_backtrace());
  }
  write_file_atomic(file, serialize([&](auto& a) { net.save(a); }));
  write_file_atomic(metadata_path(file), meta_text.toStringRef());
  return meta;
}

void export_checkpoint(const fs::path& file, CalibrationNet& net, CheckpointMeta meta,
                       const std::string& precision) {
  if (precision != "fp32" && precision != "fp16") {
    throw ConfigError("export: precision must be fp32 or fp16, not '" + precision + "'");
  }
  meta.storage_precision = precision;
  if (file.has_parent_path()) fs::create_directories(file.parent_path());
  std::string bytes;
  if (precision == "fp16") {
    // Module::save writes each tensor as it is, so the half copy goes through a network of the
    // same kind converted in place; integer buffers (batch-norm counters) stay as they are.
    // The round trip through half would round the network's own values, so they are kept
    // aside and put back exactly.
    const torch::Dtype original = net.parameters().empty()
                                      ? torch::kFloat
                                      : net.parameters().front().scalar_type();
    std::vector<torch::Tensor> tensors = net.parameters();
    for (const torch::Tensor& b : net.buffers()) tensors.push_back(b);
    std::vector<torch::Tensor> kept;
    kept.reserve(tensors.size());
    for (const torch::Tensor& t : tensors) kept.push_back(t.detach().clone());
    const auto restore = [&] {
      net.to(original);
      torch::NoGradGuard no_grad;
      std::vector<torch::Tensor> now = net.parameters();
      for (const torch::Tensor& b : net.buffers()) now.push_back(b);
      for (std::size_t i = 0; i < now.size(); ++i) now[i].copy_(kept[i]);
    };
    net.to(torch::kHalf);
    try {
      bytes = serialize([&](auto& archive) { net.save(archive); });
    } catch (...) {
      restore();
      throw;
    }
    restore();
  } else {
    bytes = serialize([&](auto& archive) { net.save(archive); });
  }
  write_file_atomic(file, bytes);
  write_file_atomic(metadata_path(file), meta.to_json());
}

CheckpointMeta read_checkpoint_meta(const fs::path& file) {
  const fs::path sidecar = metadata_path(file);
  if (!fs::exists(sidecar)) {
    throw DataError(sidecar.string(),
                    "checkpoint metadata sidecar missing (every calibench checkpoint FILE has "
                    "FILE.json beside it)");
  }
  return CheckpointMeta::from_json(read_file(sidecar), sidecar.string());
}

void check_compatible(const CheckpointMeta& meta, const CalibrationNet& net, int input_width,
                      int input_height, const fs::path& file) {
  std::string problems;
  auto mismatch = [&](const std::string& field, const std::string& file_value,
                      const std::string& expected) {
    problems += fmt::format("{}{} is '{}' but the network expects '{}'",
                            problems.empty() ? "" : "; ", field, file_value, expected);
  };
  if (meta.architecture != net.architecture()) {
    mismatch("architecture", meta.architecture, net.architecture());
  }
  if (meta.preset != net.preset()) mismatch("preset", meta.preset, net.preset());
  if (meta.input_width != input_width || meta.input_height != input_height) {
    mismatch("input size", fmt::format("{}x{}", meta.input_width, meta.input_height),
             fmt::format("{}x{}", input_width, input_height));
  }
  if (!problems.empty()) {
    throw DataError(metadata_path(file).string(), "checkpoint does not match: " + problems);
  }
}

CheckpointMeta load_checkpoint(const fs::path& file, CalibrationNet& net, int input_width,
                               int input_height, torch::optim::Optimizer* optimizer) {
  const CheckpointMeta meta = read_checkpoint_meta(file);
  check_compatible(meta, net, input_width, input_height, file);
  if (!fs::exists(file)) throw DataError(file.string(), "checkpoint weights file missing");
  torch::Device device = torch::kCPU;
  const auto params = net.parameters();
  if (!params.empty()) device = params.front().device();
  try {
    std::istringstream is(read_file(file));
    torch::serialize::InputArchive archive;
    archive.load_from(is, device);
    if (meta.storage_precision == "fp16") {
      // Loading replaces each tensor by the file's; the network goes to half for the load and
      // back to its own precision after it (the fp16 values are exact in fp32).
      const torch::Dtype original = net.parameters().empty()
                                        ? torch::kFloat
                                        : net.parameters().front().scalar_type();
      net.to(torch::kHalf);
      try {
        net.load(archive);
      } catch (...) {
        net.to(original);
        throw;
      }
      net.to(original);
    } else {
      net.load(archive);
    }
  } catch (const c10::Error& e) {
    throw DataError(file.string(),
                    std::string("cannot read the weights: ") + e.what_without_backtrace());
  }
  if (optimizer != nullptr && fs::exists(optimizer_path(file))) {
    try {
      std::istringstream is(read_file(optimizer_path(file)));
      torch::serialize::InputArchive archive;
      archive.load_from(is, device);
      optimizer->load(archive);
    } catch (const c10::Error& e) {
      throw DataError(
          optimizer_path(file).string(),
          std::string("cannot read the optimizer state: ") + e.what_without_backtrace());
    }
  }
  return meta;
}

LoadedNetwork load_network(const fs::path& file, const torch::Device& device,
                           const std::string& expected_architecture,
                           const std::string& expected_preset) {
  LoadedNetwork out;
  out.meta = read_checkpoint_meta(file);
  if (!expected_architecture.empty() && out.meta.architecture != expected_architecture) {
    throw DataError(metadata_path(file).string(),
                    fmt::format("checkpoint is for architecture '{}', not '{}'",
                                out.meta.architecture, expected_architecture));
  }
  if (!expected_preset.empty() && out.meta.preset != expected_preset) {
    throw DataError(metadata_path(file).string(), fmt::format("checkpoint is preset '{}', not '{}'",
                                                              out.meta.preset, expected_preset));
  }
  const Architecture& arch = ArchitectureRegistry::instance().get(out.meta.architecture);
  check_preset(arch, out.meta.preset);
  try {
    out.net = create_network(arch, out.meta.preset, YAML::Load(out.meta.architecture_options));
  } catch (const ConfigError& e) {
    throw DataError(metadata_path(file).string(), 0, "architecture_options", e.what());
  }
  out.net->to(device);
  const PreprocessSettings pre =
      preprocess_settings(arch, out.meta.preset, out.meta.architecture_options);
  load_checkpoint(file, *out.net, pre.input_width, pre.input_height);
  out.net->eval();
  return out;
}

}  // namespace calibench::learning
