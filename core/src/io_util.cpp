#include "calibench/core/io_util.hpp"

#include <fcntl.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <unistd.h>
#include <opencv2/imgcodecs.hpp>

#include "calibench/core/error.hpp"

namespace calibench {

namespace {
fs::path temp_path_for(const fs::path& path) {
  static std::atomic<unsigned> counter{0};
  return path.parent_path() / fmt::format(".{}.tmp.{}.{}", path.filename().string(),
                                          static_cast<long>(::getpid()), counter++);
}
}  // namespace

void write_file_atomic(const fs::path& path, const void* data, std::size_t size) {
  if (!path.parent_path().empty()) fs::create_directories(path.parent_path());
  const fs::path tmp = temp_path_for(path);
  {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (f == nullptr) throw Error(fmt::format("{}: cannot open for writing", tmp.string()));
    const bool ok = size == 0 || std::fwrite(data, 1, size, f) == size;
    const bool flushed = std::fflush(f) == 0;
    std::fclose(f);
    if (!ok || !flushed) {
      fs::remove(tmp);
      throw Error(fmt::format("{}: write failed (disk full?)", path.string()));
    }
  }
  fs::rename(tmp, path);
}

void write_file_atomic(const fs::path& path, const std::string& bytes) {
  write_file_atomic(path, bytes.data(), bytes.size());
}

void write_image_atomic(const fs::path& path, const cv::Mat& image) {
  std::vector<unsigned char> buffer;
  if (!cv::imencode(path.extension().string(), image, buffer))
    throw Error(
        fmt::format("{}: cannot encode image as '{}'", path.string(), path.extension().string()));
  write_file_atomic(path, buffer.data(), buffer.size());
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError(path.string(), "cannot open file for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void append_line(const fs::path& path, const std::string& line) {
  if (!path.parent_path().empty()) fs::create_directories(path.parent_path());
  // One write(2) of the whole line on an O_APPEND descriptor (not stdio, whose buffer would
  // split a long record into several writes): a process killed at any point leaves the line
  // either complete or absent, never torn.
  const int fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw Error(fmt::format("{}: cannot open for appending: {}", path.string(),
                                      std::strerror(errno)));
  const std::string text = line + "\n";
  const off_t before = ::lseek(fd, 0, SEEK_END);
  std::size_t written = 0;
  while (written < text.size()) {
    const ssize_t n = ::write(fd, text.data() + written, text.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    written += static_cast<std::size_t>(n);
  }
  const int saved = errno;
  // A short write (a full disk) would leave a torn line: cut the file back to what it was.
  if (written != text.size() && before >= 0) static_cast<void>(::ftruncate(fd, before));
  ::fsync(fd);
  ::close(fd);
  if (written != text.size())
    throw Error(fmt::format("{}: append failed: {}", path.string(), std::strerror(saved)));
}

}  // namespace calibench
