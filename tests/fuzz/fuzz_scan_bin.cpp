// The .bin scan reader and velodyne_labels: the scan from the input, then the same bytes as its
// label file (a count mismatch must be a DataError, not a crash).
#include "calibench/core/kitti.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calibench;
  fuzz::expect_result_or_calibench_error([&] {
    PointCloud cloud = kitti::read_velodyne_bin(fuzz::write_scratch("scan.bin", data, size));
    kitti::read_velodyne_labels(fuzz::write_scratch("labels.bin", data, size), cloud);
  });
  return 0;
}
