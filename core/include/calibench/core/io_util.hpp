#pragma once
// Small file helpers. Writes are atomic: data goes to a temporary file beside the target and
// is renamed over it, so a killed run never leaves a half-written file.
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace calibench {

namespace fs = std::filesystem;

void write_file_atomic(const fs::path& path, const std::string& bytes);
void write_file_atomic(const fs::path& path, const void* data, std::size_t size);
/// Encode with OpenCV by the file's extension, then write atomically. Throws on failure.
void write_image_atomic(const fs::path& path, const cv::Mat& image);
std::string read_file(const fs::path& path);
/// Append one line (with '\n') and flush, for append-only logs.
void append_line(const fs::path& path, const std::string& line);

}  // namespace calibench
