#include "calibench/learning/reference.hpp"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <memory>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <openssl/evp.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/learning/architecture.hpp"
#include "calibench/learning/checkpoint.hpp"

#ifndef CALIBENCH_WEIGHTS_DIR
#define CALIBENCH_WEIGHTS_DIR ""
#endif

namespace calibench::learning {

using nlohmann::json;

std::string sha256_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw DataError(file.string(), "cannot open the file to compute its sha256");
  std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx(EVP_MD_CTX_new(), EVP_MD_CTX_free);
  if (!ctx || EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) != 1) {
    throw Error("sha256: OpenSSL could not start a digest");
  }
  std::vector<char> buffer(1 << 20);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    const std::streamsize n = in.gcount();
    if (n > 0 && EVP_DigestUpdate(ctx.get(), buffer.data(), static_cast<std::size_t>(n)) != 1) {
      throw Error("sha256: OpenSSL digest update failed");
    }
  }
  if (in.bad()) throw DataError(file.string(), "read error while computing its sha256");
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  if (EVP_DigestFinal_ex(ctx.get(), digest, &length) != 1) {
    throw Error("sha256: OpenSSL digest final failed");
  }
  std::string hex;
  for (unsigned int i = 0; i < length; ++i) hex += fmt::format("{:02x}", digest[i]);
  return hex;
}

namespace {

bool has_manifest(const fs::path& dir) {
  std::error_code ec;
  return !dir.empty() && fs::is_regular_file(dir / "manifest.json", ec);
}

fs::path executable_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : exe.parent_path();
}

fs::path resolve_dir(const fs::path& dir) {
  const fs::path d = dir.empty() ? reference_weights_dir() : dir;
  if (d.empty()) {
    throw ConfigError(
        "no reference weights found: set CALIBENCH_WEIGHTS to the folder holding "
        "manifest.json (weights/ in calibench's source tree), or give the method 'weights: "
        "PATH'");
  }
  return d;
}

json read_manifest_json(const fs::path& file) {
  try {
    json j = json::parse(read_file(file));
    if (!j.is_object()) throw DataError(file.string(), "expected a JSON object");
    if (j.value("format", 0) != 1) {
      throw DataError(file.string(), 0, "format", "expected 1 (a calibench weights manifest)");
    }
    if (!j.contains("ladders") || !j["ladders"].is_object()) {
      throw DataError(file.string(), 0, "ladders", "expected an object of method -> ladder");
    }
    return j;
  } catch (const json::exception& e) {
    throw DataError(file.string(), std::string("not a valid weights manifest: ") + e.what());
  }
}

std::string relative_name(const fs::path& file, const fs::path& dir) {
  return fs::absolute(file).lexically_normal().lexically_relative(
                                                  fs::absolute(dir).lexically_normal())
      .generic_string();
}

}  // namespace

fs::path reference_weights_dir() {
  if (const char* env = std::getenv("CALIBENCH_WEIGHTS"); env != nullptr && *env != '\0') {
    return has_manifest(env) ? fs::absolute(env) : fs::path();
  }
  for (const fs::path& candidate :
       {fs::path(CALIBENCH_WEIGHTS_DIR), executable_dir() / ".." / "share" / "calibench" / "weights"}) {
    if (has_manifest(candidate)) return fs::absolute(candidate).lexically_normal();
  }
  return {};
}

std::vector<std::string> reference_methods(const fs::path& dir_in) {
  const fs::path dir = dir_in.empty() ? reference_weights_dir() : dir_in;
  std::vector<std::string> out;
  if (!has_manifest(dir)) return out;
  const json j = read_manifest_json(dir / "manifest.json");
  for (const auto& [method, entry] : j["ladders"].items()) {
    (void)entry;
    out.push_back(method);
  }
  return out;
}

ReferenceLadder reference_ladder(const std::string& method, const fs::path& dir_in) {
  const fs::path dir = resolve_dir(dir_in);
  const fs::path file = dir / "manifest.json";
  const json j = read_manifest_json(file);
  if (!j["ladders"].contains(method)) {
    std::string known;
    for (const auto& [m, e] : j["ladders"].items()) {
      (void)e;
      known += (known.empty() ? "" : ", ") + m;
    }
    throw ConfigError(fmt::format(
        "method '{}': no reference weights ship for it ({} lists {}); give 'weights: PATH' "
        "(a checkpoint or a ladder manifest), e.g. from calibench train-ladder",
        method, file.string(), known.empty() ? "none" : known));
  }
  const json& e = j["ladders"][method];
  ReferenceLadder r;
  r.method = method;
  const std::string field = "ladders." + method;
  try {
    r.ladder = fs::absolute(dir / e.at("ladder").get<std::string>()).lexically_normal();
    r.preset = e.value("preset", std::string());
    r.precision = e.value("precision", std::string());
    r.info_json = e.value("info", json::object()).dump();
    for (const auto& [name, f] : e.at("files").items()) {
      const std::string expected = f.at("sha256").get<std::string>();
      const auto size = f.at("bytes").get<std::uintmax_t>();
      const fs::path path = dir / name;
      std::error_code ec;
      if (!fs::is_regular_file(path, ec)) {
        throw DataError(path.string(), fmt::format("missing: {} lists it for '{}'",
                                                   file.string(), method));
      }
      const auto actual_size = fs::file_size(path);
      if (actual_size != size) {
        throw DataError(path.string(),
                        fmt::format("is {} bytes but {} says {} (a Git LFS pointer or a damaged "
                                    "copy? restore it with git checkout)",
                                    actual_size, file.string(), size));
      }
      const std::string actual = sha256_file(path);
      if (actual != expected) {
        throw DataError(path.string(),
                        fmt::format("sha256 is {} but {} says {}: the file was changed or "
                                    "damaged (restore it with git checkout)",
                                    actual, file.string(), expected));
      }
      r.sha256[name] = actual;
    }
  } catch (const json::exception& ex) {
    throw DataError(file.string(), 0, field, ex.what());
  }
  const std::string ladder_name = relative_name(r.ladder, dir);
  if (!r.sha256.count(ladder_name)) {
    throw DataError(file.string(), 0, field + ".files",
                    "must list the ladder manifest " + ladder_name + " with its sha256");
  }
  const LadderManifest ladder = LadderManifest::read(r.ladder);
  for (const LadderStageSpec& s : ladder.stages) {
    const fs::path stage = s.checkpoint.is_absolute() ? s.checkpoint : r.ladder.parent_path() / s.checkpoint;
    for (const fs::path& f : {stage, metadata_path(stage)}) {
      if (!r.sha256.count(relative_name(f, dir))) {
        throw DataError(file.string(), 0, field + ".files",
                        "does not list " + relative_name(f, dir) + ", a file of its ladder");
      }
    }
  }
  return r;
}

fs::path reference_stage_for(const ReferenceLadder& ladder, const DecalibRange& range,
                             std::string* chosen) {
  const LadderManifest m = LadderManifest::read(ladder.ladder);
  const auto path_of = [&](const LadderStageSpec& s) {
    return s.checkpoint.is_absolute() ? s.checkpoint : ladder.ladder.parent_path() / s.checkpoint;
  };
  for (const LadderStageSpec& s : m.stages) {
    if (std::abs(s.range.max_rotation_rad - range.max_rotation_rad) < 1e-9 &&
        std::abs(s.range.max_translation_m - range.max_translation_m) < 1e-9) {
      if (chosen) *chosen = fmt::format("reference {} {} (trained for {})", ladder.method, s.name, s.range.label());
      return path_of(s);
    }
  }
  const LadderStageSpec& first = m.stages.front();
  if (chosen) {
    *chosen = fmt::format("reference {} {} (trained for {}; no stage was trained for {})",
                          ladder.method, first.name, first.range.label(), range.label());
  }
  return path_of(first);
}

fs::path export_ladder(const fs::path& weights, const std::string& precision,
                       const fs::path& out_dir) {
  if (precision != "fp16" && precision != "fp32") {
    throw ConfigError("export-weights: precision must be fp16 or fp32, not '" + precision + "'");
  }
  std::vector<fs::path> checkpoints;
  if (is_ladder_manifest(weights)) {
    const LadderManifest m = LadderManifest::read(weights);
    for (const LadderStageSpec& s : m.stages) {
      checkpoints.push_back(s.checkpoint.is_absolute() ? s.checkpoint
                                                       : weights.parent_path() / s.checkpoint);
    }
  } else {
    checkpoints.push_back(weights);
  }
  fs::create_directories(out_dir);
  std::vector<fs::path> written;
  for (std::size_t k = 0; k < checkpoints.size(); ++k) {
    LoadedNetwork n = load_network(checkpoints[k], torch::kCPU);
    const fs::path file = out_dir / ladder_stage(k, n.meta.range).checkpoint;
    export_checkpoint(file, *n.net, n.meta, precision);
    written.push_back(file);
  }
  const fs::path manifest = out_dir / "ladder.json";
  assemble_ladder(written, manifest);
  return manifest;
}

void register_reference_ladder(const fs::path& weights_dir, const std::string& method,
                               const std::string& info_json) {
  const fs::path file = weights_dir / "manifest.json";
  json j = fs::exists(file) ? read_manifest_json(file)
                            : json{{"format", 1}, {"ladders", json::object()}};
  const fs::path ladder_file = weights_dir / method / "ladder.json";
  const LadderManifest ladder = LadderManifest::read(ladder_file);
  json files = json::object();
  auto add = [&](const fs::path& f) {
    files[relative_name(f, weights_dir)] = {{"sha256", sha256_file(f)},
                                            {"bytes", fs::file_size(f)}};
  };
  add(ladder_file);
  std::string precision;
  for (const LadderStageSpec& s : ladder.stages) {
    const fs::path stage =
        s.checkpoint.is_absolute() ? s.checkpoint : ladder_file.parent_path() / s.checkpoint;
    add(stage);
    add(metadata_path(stage));
    precision = read_checkpoint_meta(stage).storage_precision;
  }
  json info;
  try {
    info = json::parse(info_json.empty() ? std::string("{}") : info_json);
  } catch (const json::exception& e) {
    throw ConfigError(std::string("reference weights info: not valid JSON: ") + e.what());
  }
  j["ladders"][method] = {{"ladder", relative_name(ladder_file, weights_dir)},
                          {"architecture", ladder.architecture},
                          {"preset", ladder.preset},
                          {"precision", precision},
                          {"files", files},
                          {"info", info}};
  write_file_atomic(file, j.dump(2) + "\n");
}

}  // namespace calibench::learning
