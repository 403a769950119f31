// The generator's settings as users hand them: `calibench generate --settings FILE` (a JSON
// merge patch on a preset's settings, read as run_generate reads it) and a manifest's
// "settings" object (what --resume and the sweep's generated datasets read back). The first
// byte picks the route (and the preset); the rest is the JSON text.
#include <nlohmann/json.hpp>

#include "calibench/render/generate.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calibench;
  if (size < 1) return 0;
  const std::uint8_t route = data[0] % 4;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  fuzz::expect_result_or_calibench_error([&] {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception&) {
      return;  // run_generate and the manifest reader turn this into a ConfigError / DataError
    }
    render::GenerateSettings s;
    if (route == 3) {
      s = render::settings_from_json(j, "manifest.settings");
    } else {
      static const char* const presets[3] = {"default", "kitti", "fixture"};
      s = render::apply_settings_patch(render::generate_preset(presets[route]), j,
                                       "settings.json");
    }
    s.out_dir = fuzz::scratch("out");
    s.validate();
    if (!s.camera.empty()) render::parse_camera_spec(s.camera);
  });
  return 0;
}
