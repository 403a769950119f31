// Method configurations as a sweep spec's `settings:` (or a method's config file) hands them
// over: Calib-Anything's nested settings, the edges and mutual-information settings, the
// external method's settings, a learned method's config (weights, preset, device, ...) and a
// learned architecture's settings file (calibench train --settings / --set, read through
// merge_options and OptionReader as the architectures read theirs). The first byte picks the
// reader; the rest is the YAML text. (The learned method's config is replayed, not fuzzed: see
// tests/fuzz/CMakeLists.txt.)
#include <yaml-cpp/yaml.h>

#include "calibench/calib_anything/settings.hpp"
#include "calibench/edges/edges.hpp"
#include "calibench/external/external.hpp"
#ifndef CALIBENCH_FUZZ_BUILD
#include "calibench/learning/learned_method.hpp"
#endif
#include "calibench/learning/options.hpp"
#include "calibench/mutual_info/mutual_info.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calibench;
  if (size < 1) return 0;
  const std::uint8_t reader = data[0] % 6;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  fuzz::expect_result_or_calibench_error([&] {
    if (reader == 5) {
      // A settings file as `calibench train --settings FILE --set k=v` reads it.
      const auto file = fuzz::write_scratch("settings.yaml", data + 1, size - 1);
      const YAML::Node options = learning::merge_options(file.string(), {"dropout=0.25"});
      learning::OptionReader r(options, "lccnet");
      double lambda = 1.0, dropout = 0.0;
      int layers = 2;
      bool official = false;
      r.read("lambda_T", lambda);
      r.read("dropout", dropout);
      r.read("layers", layers);
      r.read("official_io", official);
      r.finish();
      return;
    }
    YAML::Node node;
    try {
      node = YAML::Load(text);
    } catch (const YAML::Exception&) {
      return;  // not YAML: the spec or config file reader reports the line as a ConfigError
    }
    switch (reader) {
      case 0: {
        const auto s = calib_anything::settings_from_yaml(node);
        calib_anything::settings_from_yaml(calib_anything::settings_to_yaml(s));
        break;
      }
      case 1:
        edges::edge_settings_from_yaml(edges::to_yaml(edges::edge_settings_from_yaml(node)));
        break;
      case 2:
        mutual_info::mutual_info_settings_from_yaml(
            mutual_info::to_yaml(mutual_info::mutual_info_settings_from_yaml(node)));
        break;
      case 3:
        external::to_yaml(external::parse_external_settings(node));
        break;
      default:
#ifndef CALIBENCH_FUZZ_BUILD
        // Replayed only: the fuzz build leaves out the LibTorch-heavy learning library (this
        // reader is one loop under a YAML::Exception -> ConfigError catch).
        learning::LearnedMethodSettings::from_yaml(node, "lccnet").to_yaml();
#endif
        break;
    }
  });
  return 0;
}
