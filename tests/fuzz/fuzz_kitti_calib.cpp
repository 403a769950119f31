// KITTI calibration files: object calib/NNNNNN.txt, odometry calib.txt, and a raw day folder's
// calib_cam_to_cam.txt + calib_velo_to_cam.txt (the input split at a NUL byte). The first
// byte picks the reader.
#include <cstring>

#include "calibench/core/kitti.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calibench;
  if (size < 1) return 0;
  const int which = data[0] % 3;
  ++data;
  --size;
  fuzz::expect_result_or_calibench_error([&] {
    if (which == 0) {
      kitti::read_object_calib(fuzz::write_scratch("object.txt", data, size));
    } else if (which == 1) {
      kitti::read_odometry_calib(fuzz::write_scratch("calib.txt", data, size));
    } else {
      const void* nul = std::memchr(data, 0, size);
      const std::size_t first = nul ? static_cast<const std::uint8_t*>(nul) - data : size;
      const auto day = fuzz::scratch("raw");
      std::filesystem::create_directories(day);
      fuzz::write_scratch("raw/calib_cam_to_cam.txt", data, first);
      const std::size_t rest = first < size ? size - first - 1 : 0;
      fuzz::write_scratch("raw/calib_velo_to_cam.txt", data + size - rest, rest);
      kitti::read_raw_calib(day);
    }
  });
  return 0;
}
