// Scene files, the procedural street's settings included.
#include "calibench/scenes/scene_file.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calibench;
  const std::string text(reinterpret_cast<const char*>(data), size);
  fuzz::expect_result_or_calibench_error(
      [&] { scenes::parse_scene(text, fuzz::scratch("scene.yaml"), std::uint64_t{0}); });
  return 0;
}
