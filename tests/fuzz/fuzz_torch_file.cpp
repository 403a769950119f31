// The torch.save reader (methods/learning/torch_file.hpp), both formats: the zip archive of
// torch >= 1.6 and the legacy pickle stream of torch <= 1.5, as `calibench import` and a
// learned method's `weights:` read them.
#include "calibench/learning/torch_file.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calibench;
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  fuzz::expect_result_or_calibench_error(
      [&] { learning::read_torch_bytes(bytes, "fuzz.pth"); });
  return 0;
}
