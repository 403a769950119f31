// Synthetic ground-truth side files (velodyne_labels, EXR depth and normals) and image headers.
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <utility>

#include <Imath/ImathBox.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/exr.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"

namespace calibench::kitti {

namespace {

/// One velodyne_labels record, exactly as on disk.
struct LabelRecord {
  std::uint16_t semantic;
  std::uint16_t pad;
  std::uint32_t instance;
  float range_true;
  float time;
};
static_assert(sizeof(LabelRecord) == 16, "velodyne_labels records are 16 bytes");

/// In-memory OpenEXR output stream, so the file can be written atomically afterwards.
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

/// Maps EXR channel names to Mat channels in OpenCV's order (see kitti.hpp).
int channel_slot(const std::string& name, int n_channels) {
  if (n_channels == 1) return 0;
  static const char* const bgr[3] = {"B", "G", "R"};
  static const char* const xyz[3] = {"X", "Y", "Z"};
  for (int i = 0; i < 3; ++i)
    if (name == bgr[i] || name == xyz[i]) return i;
  return -1;
}

std::uint32_t read_be32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         std::uint32_t{p[3]};
}

std::uint32_t read_le32(const unsigned char* p) {
  return std::uint32_t{p[0]} | (std::uint32_t{p[1]} << 8) | (std::uint32_t{p[2]} << 16) |
         (std::uint32_t{p[3]} << 24);
}

/// Most pixels read_exr decodes (8192 x 8192; a KITTI frame has 0.47 M): a data window beyond
/// it is a corrupt header, not a side file, and is refused before anything is allocated.
constexpr std::int64_t kMaxExrPixels = std::int64_t{1} << 26;

/// Checks the header of an OpenEXR file's bytes before OpenEXR reads it. OpenEXR 3.1 allocates
/// what an attribute's size field and the data window say before it finds that the file is
/// shorter (a 400-byte file can make it allocate and clear hundreds of megabytes), so every
/// attribute must fit in the file, the data window must be sane, and a scan-line file must hold
/// its chunk offset table. Throws DataError naming the file and what is wrong.
cv::Size check_exr_header(const fs::path& path, const std::string& bytes) {
  auto fail = [&](const std::string& what) {
    throw DataError(path.string(), "cannot read OpenEXR image: " + what);
  };
  const auto* b = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::size_t size = bytes.size();
  if (size < 8 || read_le32(b) != 20000630u) fail("no OpenEXR magic number");
  const std::uint32_t version = read_le32(b + 4);
  if ((version & 0xffu) != 2u) fail(fmt::format("file format version {}, expected 2", version & 0xffu));
  if (version & 0x800u) fail("deep data, expected a flat image");
  if (version & 0x1000u) fail("a multi-part file, expected a single image");
  const bool tiled = (version & 0x200u) != 0;
  const std::size_t max_name = (version & 0x400u) ? 255 : 31;
  std::size_t pos = 8;
  auto read_name = [&](const char* what) {
    const std::size_t start = pos;
    while (pos < size && b[pos] != 0) ++pos;
    if (pos >= size) fail(fmt::format("the header ends inside an attribute {}", what));
    if (pos - start > max_name) fail(fmt::format("an attribute {} longer than {} characters", what, max_name));
    return std::string(bytes.data() + start, bytes.data() + pos++);
  };
  bool have_window = false;
  std::int64_t width = 0, height = 0;
  int lines_per_chunk = 1;
  while (true) {
    if (pos >= size) fail("the header has no end");
    if (b[pos] == 0) {
      ++pos;
      break;
    }
    const std::string name = read_name("name");
    const std::string type = read_name("type");
    if (size - pos < 4) fail(fmt::format("attribute '{}' has no size", name));
    const std::uint32_t n = read_le32(b + pos);
    pos += 4;
    if (n > size - pos)
      fail(fmt::format("attribute '{}' claims {} bytes, the file has {} left", name, n, size - pos));
    // OpenEXR reads a value of a fixed-size type whatever the size field says, and a channel
    // list or preview by its own content: a size that disagrees puts the rest of its reading
    // out of step with the file, so each must agree.
    static const std::pair<const char*, std::uint32_t> fixed[] = {
        {"box2i", 16},   {"box2f", 16},   {"v2i", 8},      {"v2f", 8},       {"v2d", 16},
        {"v3i", 12},     {"v3f", 12},     {"v3d", 24},     {"int", 4},       {"float", 4},
        {"double", 8},   {"compression", 1}, {"lineOrder", 1}, {"envmap", 1},
        {"deepImageState", 1}, {"m33f", 36}, {"m33d", 72},  {"m44f", 64},     {"m44d", 128},
        {"chromaticities", 32}, {"keycode", 28}, {"timecode", 8}, {"rational", 8},
        {"tiledesc", 9}};
    for (const auto& [fixed_type, fixed_size] : fixed)
      if (type == fixed_type && n != fixed_size)
        fail(fmt::format("attribute '{}' of type {} has {} bytes, expected {}", name, type, n,
                         fixed_size));
    if (type == "chlist") {
      // Channels: a name, 16 bytes (pixel type, pLinear and 3 reserved, x and y sampling), and
      // an empty name at the end of the attribute.
      std::size_t c = pos;
      const std::size_t end = pos + n;
      while (c < end && b[c] != 0) {
        while (c < end && b[c] != 0) ++c;
        c += 1 + 16;
      }
      if (c + 1 != end) fail(fmt::format("the channel list '{}' does not fill its {} bytes", name, n));
    } else if (type == "preview") {
      if (n < 8 || (n - 8) % 4 != 0 ||
          std::uint64_t{read_le32(b + pos)} * read_le32(b + pos + 4) != (n - 8) / 4)
        fail(fmt::format("the preview image '{}' does not fill its {} bytes", name, n));
    }
    if (name == "dataWindow") {
      if (type != "box2i" || n != 16) fail("the dataWindow attribute is not a box2i");
      const auto at = [&](int i) {
        return static_cast<std::int64_t>(static_cast<std::int32_t>(read_le32(b + pos + 4 * i)));
      };
      width = at(2) - at(0) + 1;
      height = at(3) - at(1) + 1;
      have_window = true;
    } else if (name == "compression" && type == "compression" && n == 1) {
      // Scan lines per chunk (OpenEXR's file layout): ZIP and PXR24 16, PIZ, B44(A), DWAA 32,
      // DWAB 256; none, RLE and ZIPS 1.
      static const int lines[10] = {1, 1, 1, 16, 32, 16, 32, 32, 32, 256};
      lines_per_chunk = b[pos] < 10 ? lines[b[pos]] : 1;
    }
    pos += n;
  }
  if (!have_window) fail("the header has no dataWindow");
  if (width < 1 || height < 1 || width > kMaxExrPixels || height > kMaxExrPixels ||
      width * height > kMaxExrPixels)
    fail(fmt::format("a data window of {} x {} pixels (expected at least 1 x 1 and at most {} "
                     "pixels)",
                     width, height, kMaxExrPixels));
  const std::int64_t chunks = (height + lines_per_chunk - 1) / lines_per_chunk;
  if (!tiled && chunks * 8 > static_cast<std::int64_t>(size - pos))
    fail(fmt::format("{} scan-line chunks need a {}-byte offset table, the file has {} bytes left",
                     chunks, chunks * 8, size - pos));
  return {static_cast<int>(width), static_cast<int>(height)};
}

}  // namespace

void read_velodyne_labels(const fs::path& path, PointCloud& cloud) {
  if (!fs::is_regular_file(path)) throw DataError(path.string(), "file not found");
  const std::string bytes = read_file(path);
  if (bytes.size() % sizeof(LabelRecord) != 0)
    throw DataError(path.string(),
                    fmt::format("size {} bytes is not a multiple of 16 (label records are "
                                "uint16 semantic, uint16 pad, uint32 instance, float32 range, "
                                "float32 time)",
                                bytes.size()));
  const std::size_t n = bytes.size() / sizeof(LabelRecord);
  if (n != cloud.size())
    throw DataError(path.string(),
                    fmt::format("has {} label records for a scan of {} points", n, cloud.size()));
  std::vector<LabelRecord> records(n);
  if (n > 0) std::memcpy(records.data(), bytes.data(), bytes.size());
  cloud.label.resize(n);
  cloud.instance.resize(n);
  cloud.range_true.resize(n);
  cloud.time.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    cloud.label[i] = records[i].semantic;
    cloud.instance[i] = records[i].instance;
    cloud.range_true[i] = records[i].range_true;
    cloud.time[i] = records[i].time;
  }
}

void write_velodyne_labels(const fs::path& path, const PointCloud& cloud) {
  cloud.check_consistent();
  // Reused from call to call: a frame loop then writes without fresh pages.
  thread_local std::vector<LabelRecord> records;
  records.assign(cloud.size(), LabelRecord{0, 0, 0, 0.0f, 0.0f});
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!cloud.label.empty()) records[i].semantic = cloud.label[i];
    if (!cloud.instance.empty()) records[i].instance = cloud.instance[i];
    if (!cloud.range_true.empty()) records[i].range_true = cloud.range_true[i];
    if (!cloud.time.empty()) records[i].time = cloud.time[i];
  }
  write_file_atomic(path, records.data(), records.size() * sizeof(LabelRecord));
}

cv::Mat read_exr(const fs::path& path) { return read_exr(path, cv::Size()); }

cv::Mat read_exr(const fs::path& path, const cv::Size& expected) {
  if (!fs::is_regular_file(path)) throw DataError(path.string(), "file not found");
  const cv::Size size = check_exr_header(path, read_file(path));
  if (!expected.empty() && size != expected)
    throw DataError(path.string(), fmt::format("is {}x{} but the image is {}x{}", size.width,
                                               size.height, expected.width, expected.height));
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int width = dw.max.x - dw.min.x + 1;
    const int height = dw.max.y - dw.min.y + 1;
    const Imf::ChannelList& channels = file.header().channels();
    std::vector<std::string> names;
    for (auto it = channels.begin(); it != channels.end(); ++it) names.emplace_back(it.name());
    const int n = static_cast<int>(names.size());
    if (n != 1 && n != 3)
      throw DataError(path.string(),
                      fmt::format("has {} channels, expected 1 (depth) or 3 (normals)", n));
    cv::Mat image(height, width, n == 1 ? CV_32F : CV_32FC3);
    Imf::FrameBuffer buffer;
    const std::size_t x_stride = sizeof(float) * static_cast<std::size_t>(n);
    const std::size_t y_stride = image.step[0];
    for (const std::string& name : names) {
      const int slot = channel_slot(name, n);
      if (slot < 0)
        throw DataError(path.string(),
                        fmt::format("channel '{}' is not one of B, G, R or X, Y, Z", name));
      char* base = reinterpret_cast<char*>(image.ptr<float>(0)) + slot * sizeof(float) -
                   static_cast<std::ptrdiff_t>(dw.min.x) * static_cast<std::ptrdiff_t>(x_stride) -
                   static_cast<std::ptrdiff_t>(dw.min.y) * static_cast<std::ptrdiff_t>(y_stride);
      buffer.insert(name, Imf::Slice(Imf::FLOAT, base, x_stride, y_stride));
    }
    file.setFrameBuffer(buffer);
    file.readPixels(dw.min.y, dw.max.y);
    return image;
  } catch (const DataError&) {
    throw;
  } catch (const std::exception& e) {
    throw DataError(path.string(), fmt::format("cannot read OpenEXR image: {}", e.what()));
  }
}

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
  if (image.empty() || (image.type() != CV_32F && image.type() != CV_32FC3))
    throw Error("encode_exr: expected a non-empty CV_32F or CV_32FC3 image");
  const cv::Mat pixels = image.isContinuous() ? image : image.clone();
  const int n = pixels.channels();
  Imf::Header header(pixels.cols, pixels.rows);
  header.compression() = imf_compression(compression);
  static const char* const names3[3] = {"B", "G", "R"};
  Imf::FrameBuffer buffer;
  const std::size_t x_stride = sizeof(float) * static_cast<std::size_t>(n);
  for (int c = 0; c < n; ++c) {
    const char* name = n == 1 ? "Y" : names3[c];
    header.channels().insert(name, Imf::Channel(Imf::FLOAT));
    char* base =
        const_cast<char*>(reinterpret_cast<const char*>(pixels.ptr<float>(0))) + c * sizeof(float);
    buffer.insert(name, Imf::Slice(Imf::FLOAT, base, x_stride, pixels.step[0]));
  }
  // Uncompressed pixels, line offsets and the header: a bound for every compression here.
  MemoryOStream stream(pixels.step[0] * static_cast<std::size_t>(pixels.rows) +
                       16 * static_cast<std::size_t>(pixels.rows) + 65536);
  try {
    Imf::OutputFile file(stream, header, /*numThreads=*/0);
    file.setFrameBuffer(buffer);
    file.writePixels(pixels.rows);
  } catch (const std::exception& e) {
    throw Error(fmt::format("encode_exr: OpenEXR failed: {}", e.what()));
  }
  return std::move(stream.data());
}

void write_exr(const fs::path& path, const cv::Mat& image) {
  std::string bytes;
  try {
    bytes = encode_exr(image, ExrCompression::kZip);
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", path.string(), e.what()));
  }
  write_file_atomic(path, bytes);
}

cv::Size image_size(const fs::path& path) {
  if (!fs::is_regular_file(path)) throw DataError(path.string(), "image not found");
  {
    std::ifstream in(path, std::ios::binary);
    unsigned char head[24] = {};
    in.read(reinterpret_cast<char*>(head), sizeof(head));
    static const unsigned char png_signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (in.gcount() == sizeof(head) && std::memcmp(head, png_signature, 8) == 0 &&
        std::memcmp(head + 12, "IHDR", 4) == 0) {
      const std::uint32_t w = read_be32(head + 16), h = read_be32(head + 20);
      if (w == 0 || h == 0 || w > static_cast<std::uint32_t>(std::numeric_limits<int>::max()) ||
          h > static_cast<std::uint32_t>(std::numeric_limits<int>::max()))
        throw DataError(path.string(), fmt::format("PNG header gives a size of {}x{}", w, h));
      return {static_cast<int>(w), static_cast<int>(h)};
    }
  }
  const cv::Mat image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  if (image.empty())
    throw DataError(path.string(), "cannot decode image (corrupt or not an image format)");
  return image.size();
}

}  // namespace calibench::kitti
