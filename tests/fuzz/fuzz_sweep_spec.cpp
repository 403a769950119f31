// Sweep specs, method entries (settings, weights, ranges, knows_range, refine) included.
#include <yaml-cpp/yaml.h>

#include "calibench/validate/spec.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calibench;
  const std::string text(reinterpret_cast<const char*>(data), size);
  fuzz::expect_result_or_calibench_error([&] {
    YAML::Node root;
    try {
      root = YAML::Load(text);
    } catch (const YAML::Exception&) {
      return;  // not YAML: load_sweep_spec turns this into a ConfigError naming the line
    }
    validate::parse_sweep_spec(root, "fuzz.yaml");
  });
  return 0;
}
