// A sweep results folder: the input is records.jsonl, and again manifest.json; both readers
// must answer with records or a DataError.
#include "calibench/validate/record.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calibench;
  const auto dir = fuzz::scratch("results");
  std::filesystem::create_directories(dir);
  fuzz::write_scratch("results/records.jsonl", data, size);
  fuzz::write_scratch("results/manifest.json", data, size);
  fuzz::expect_result_or_calibench_error([&] { validate::read_records(dir); });
  fuzz::expect_result_or_calibench_error([&] { validate::read_records(dir, true); });
  fuzz::expect_result_or_calibench_error([&] { validate::read_manifest(dir); });
  return 0;
}
