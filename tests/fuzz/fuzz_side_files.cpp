// The simulator's ground-truth side files as a dataset reads them back with a frame:
// depth_2/NNNNNN.exr (one float channel), normals_2/NNNNNN.exr (three), instance_2/ and
// semantic_2/NNNNNN.png (16-bit). The harness keeps a one-frame odometry sequence with a
// 32x12 camera (the seeds were written by `calibench generate --preset fixture --frames 1
// --camera 32,12,20,20,16,6 --exr-compression zip|none|piz|rle`) and puts the input in the
// side file the first byte picks; the frame must load or fail with a DataError.
#include <opencv2/core.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/dataset.hpp"
#include "fuzz_common.hpp"

namespace {

const std::filesystem::path& sequence() {
  static const std::filesystem::path dir = [] {
    using namespace calibench;
    const std::filesystem::path d = fuzz::scratch("sequence");
    Eigen::Matrix<double, 3, 4> P;
    P << 20.0, 0.0, 16.0, 0.0, 0.0, 20.0, 6.0, 0.0, 0.0, 0.0, 1.0, 0.0;
    const CameraModel camera = CameraModel::from_P(P, 32, 12);
    kitti::Calibration calib;
    for (auto& Pi : calib.P) Pi = P;
    OdometryWriter writer(d, calib);
    cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar(90, 120, 150));
    PointCloud cloud;
    for (int i = 0; i < 8; ++i) cloud.points.push_back({10.0f, 0.5f * static_cast<float>(i), 0.0f, 0.5f});
    writer.write_frame(0, image, cloud);
    writer.write_metadata({0.0}, {});
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calibench;
  if (size < 1) return 0;
  static const char* const files[4] = {"depth_2/000000.exr", "normals_2/000000.exr",
                                       "instance_2/000000.png", "semantic_2/000000.png"};
  const std::filesystem::path side = sequence() / files[data[0] % 4];
  std::filesystem::create_directories(side.parent_path());
  {
    std::ofstream out(side, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data + 1), static_cast<std::streamsize>(size - 1));
  }
  fuzz::expect_result_or_calibench_error([&] {
    const auto dataset = open_dataset(sequence());
    const Frame frame = dataset->load(0);
    if (data[0] % 4 == 0 && frame.depth.empty()) std::abort();  // read, not skipped
  });
  std::filesystem::remove(side);
  return 0;
}
