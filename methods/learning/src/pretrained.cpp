#include "calibench/learning/pretrained.hpp"

#include <map>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/learning/torch_file.hpp"

namespace calibench::learning {

namespace {

std::string shape_string(const torch::Tensor& t) {
  std::string s = "[";
  for (std::int64_t d = 0; d < t.dim(); ++d) s += (d ? ", " : "") + std::to_string(t.size(d));
  return s + "]";
}

}  // namespace

StateDict read_state_dict(const fs::path& file) { return read_torch_file(file).state; }

void write_state_dict(const fs::path& file, const StateDict& state, const std::string& wrap_key) {
  c10::impl::GenericDict dict(c10::StringType::get(), c10::TensorType::get());
  for (const auto& [key, tensor] : state) dict.insert(key, tensor.detach().cpu());
  c10::IValue top(dict);
  if (!wrap_key.empty()) {
    c10::impl::GenericDict outer(c10::StringType::get(), c10::AnyType::get());
    outer.insert(wrap_key, c10::IValue(dict));
    outer.insert("epoch", c10::IValue(static_cast<std::int64_t>(0)));
    top = c10::IValue(outer);
  }
  const std::vector<char> bytes = torch::pickle_save(top);
  write_file_atomic(file, bytes.data(), bytes.size());
}

StateDict module_state(torch::nn::Module& module) {
  StateDict out;
  for (const auto& p : module.named_parameters(true)) out.emplace_back(p.key(), p.value());
  for (const auto& b : module.named_buffers(true)) out.emplace_back(b.key(), b.value());
  return out;
}

PretrainedReport apply_state_dict(torch::nn::Module& module, const StateDict& state,
                                  const KeyMap& map, bool strict,
                                  const std::string& required_prefix, const std::string& file) {
  std::map<std::string, torch::Tensor> ours;
  for (auto& [name, tensor] : module_state(module)) ours.emplace(name, tensor);
  PretrainedReport report;
  std::map<std::string, bool> loaded;
  torch::NoGradGuard no_grad;
  for (const auto& [key, tensor] : state) {
    const std::optional<std::string> name = map ? map(key) : std::optional<std::string>(key);
    if (!name) {
      report.ignored.push_back(key);
      continue;
    }
    const auto it = ours.find(*name);
    if (it == ours.end()) {
      report.unexpected.push_back(key + " -> " + *name);
      continue;
    }
    if (it->second.sizes() != tensor.sizes()) {
      throw DataError(file, 0, key,
                      fmt::format("shape {} does not fit our {} of shape {}", shape_string(tensor),
                                  *name, shape_string(it->second)));
    }
    it->second.copy_(tensor.to(it->second.device(), it->second.scalar_type()));
    report.loaded.push_back(*name);
    loaded[*name] = true;
  }
  for (const auto& [name, tensor] : ours) {
    if (name.rfind(required_prefix, 0) == 0 && !loaded.count(name)) report.missing.push_back(name);
  }
  if (strict && (!report.unexpected.empty() || !report.missing.empty())) {
    std::string what =
        fmt::format("{} unexpected, {} missing", report.unexpected.size(), report.missing.size());
    if (!report.unexpected.empty()) what += "; first unexpected: " + report.unexpected.front();
    if (!report.missing.empty()) what += "; first missing: " + report.missing.front();
    throw DataError(file, "state dict does not match the network: " + what);
  }
  return report;
}

KeyMap torchvision_resnet_map(const std::string& prefix) {
  return [prefix](const std::string& key) -> std::optional<std::string> {
    if (key.rfind("fc.", 0) == 0) return std::nullopt;
    return prefix + key;
  };
}

}  // namespace calibench::learning
