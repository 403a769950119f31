#pragma once
// Helpers shared by the KITTI and dataset test files of test_core: the shared KITTI samples'
// folders, a temporary folder per test, the DataError check, and a frame found by its id.
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include <gtest/gtest.h>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"

namespace calibench {

inline const fs::path kShared = CALIBENCH_SHARED_DATA;
inline const fs::path kObject = kShared / "kitti-object";
inline const fs::path kRawDay = kShared / "kitti-raw-calib" / "2011_09_26";

/// A fresh folder under the system temp dir, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> counter{0};
    path_ = fs::temp_directory_path() / ("calibench_test_kitti_" + std::to_string(::getpid()) +
                                         "_" + std::to_string(counter++));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

/// Expects `body` to throw DataError whose message contains every one of `parts`.
template <typename F>
void expect_data_error(F&& body, const std::vector<std::string>& parts) {
  try {
    body();
    ADD_FAILURE() << "expected a DataError";
  } catch (const DataError& e) {
    for (const std::string& part : parts)
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos)
          << "message '" << e.what() << "' lacks '" << part << "'";
  }
}

inline std::size_t find_frame(const Dataset& d, const std::string& id) {
  for (std::size_t i = 0; i < d.size(); ++i)
    if (d.frame_id(i) == id) return i;
  ADD_FAILURE() << "no frame " << id;
  return 0;
}

}  // namespace calibench
