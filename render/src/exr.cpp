#include "calibench/render/exr.hpp"

#include "calibench/core/kitti.hpp"

#include <cstring>
#include <vector>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"

namespace calibench::render {

namespace {

/// An Imf::OStream into a std::string.
class MemoryOStream final : public Imf::OStream {
 public:
  /// `expected` bytes are reserved up front: no reallocation and copy as the file grows
  /// (untouched reserved pages cost nothing).
  explicit MemoryOStream(std::size_t expected) : Imf::OStream("memory") { data_.reserve(expected); }
  void write(const char c[], int n) override {
    const std::size_t count = static_cast<std::size_t>(n);
    if (pos_ == data_.size()) {
      data_.append(c, count);  // the usual case: at the end
    } else {
      if (pos_ + count > data_.size()) data_.resize(pos_ + count);
      std::memcpy(&data_[pos_], c, count);
    }
    pos_ += count;
  }
  uint64_t tellp() override { return pos_; }
  void seekp(uint64_t pos) override { pos_ = static_cast<std::size_t>(pos); }
  std::string& data() { return data_; }

 private:
  std::string data_;
  std::size_t pos_ = 0;
};

Imf::Compression imf_compression(ExrCompression c) {
  switch (c) {
    case ExrCompression::kNone:
      return Imf::NO_COMPRESSION;
    case ExrCompression::kZip:
      return Imf::ZIP_COMPRESSION;
    case ExrCompression::kPiz:
      return Imf::PIZ_COMPRESSION;
    case ExrCompression::kRle:
      return Imf::RLE_COMPRESSION;
  }
  return Imf::ZIP_COMPRESSION;
}

}  // namespace

std::string to_string(ExrCompression c) {
  switch (c) {
    case ExrCompression::kNone:
      return "none";
    case ExrCompression::kZip:
      return "zip";
    case ExrCompression::kPiz:
      return "piz";
    case ExrCompression::kRle:
      return "rle";
  }
  return "zip";
}

ExrCompression parse_exr_compression(const std::string& name) {
  for (ExrCompression c :
       {ExrCompression::kNone, ExrCompression::kZip, ExrCompression::kPiz, ExrCompression::kRle})
    if (to_string(c) == name) return c;
  throw ConfigError(
      fmt::format("unknown EXR compression '{}': expected none, zip, piz or rle", name));
}

std::string encode_exr(const cv::Mat& image, ExrCompression compression) {
  if (image.empty() || (image.type() != CV_32FC1 && image.type() != CV_32FC3))
    throw Error("encode_exr: expected a non-empty CV_32F or CV_32FC3 image");
  const cv::Mat img = image.isContinuous() ? image : image.clone();
  const int channels = img.channels();
  Imf::Header header(img.cols, img.rows);
  header.compression() = imf_compression(compression);
  // Deflate level 1: ground truth is written at frame rate, and level 1 costs a fraction of
  // the default's time for files a few percent larger.
  header.zipCompressionLevel() = 1;
  const char* names3[] = {"B", "G", "R"};
  Imf::FrameBuffer fb;
  const std::size_t xs = sizeof(float) * static_cast<std::size_t>(channels);
  const std::size_t ys = xs * static_cast<std::size_t>(img.cols);
  char* base = const_cast<char*>(reinterpret_cast<const char*>(img.ptr<float>(0)));
  for (int c = 0; c < channels; ++c) {
    const char* name = channels == 1 ? "Y" : names3[c];
    header.channels().insert(name, Imf::Channel(Imf::FLOAT));
    fb.insert(name, Imf::Slice(Imf::FLOAT, base + sizeof(float) * c, xs, ys));
  }
  // Uncompressed pixels, line offsets and the header: a bound for every compression here.
  MemoryOStream stream(ys * static_cast<std::size_t>(img.rows) +
                       16 * static_cast<std::size_t>(img.rows) + 65536);
  try {
    Imf::OutputFile file(stream, header, /*numThreads=*/0);
    file.setFrameBuffer(fb);
    file.writePixels(img.rows);
  } catch (const std::exception& e) {
    throw Error(fmt::format("encode_exr: OpenEXR failed: {}", e.what()));
  }
  return std::move(stream.data());
}

void write_exr_atomic(const std::filesystem::path& path, const cv::Mat& image,
                      ExrCompression compression) {
  write_file_atomic(path, encode_exr(image, compression));
}

// Reading is core's job (the dataset readers use it too); one implementation serves both.
cv::Mat read_exr(const std::filesystem::path& path) {
  return kitti::read_exr(path);
}

}  // namespace calibench::render
