// Tests of calibench's own file encoders: PNG through libpng, deflate streams through zlib's
// inflate (the reference decoder), Huffman code lengths, and EXR through OpenEXR's reader.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <zlib.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/render/deflate.hpp"
#include "calibench/render/exr.hpp"
#include "calibench/render/png.hpp"
#include "render_fixtures.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::render;

// calibench's PNG encoder: both coders, every filter, every supported type, odd sizes (1 x 1, a
// single row, a single column), random and flat content, decoded by OpenCV's libpng reader to
// exactly the pixels written; colour stays BGR in memory (RGB in the file); unsupported types
// are refused.
TEST(Png, EncoderRoundTripsThroughLibpngForEveryFilterAndType) {
  cv::RNG rng(5);
  std::vector<cv::Mat> images;
  for (const int type : {CV_8UC1, CV_8UC3, CV_16UC1})
    for (const cv::Size size :
         {cv::Size(1, 1), cv::Size(17, 1), cv::Size(1, 9), cv::Size(53, 37)}) {
      cv::Mat random(size, type), flat(size, type, cv::Scalar::all(type == CV_16UC1 ? 65535 : 200));
      rng.fill(random, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 65536 : 256);
      images.push_back(random);
      images.push_back(flat);
    }
  cv::Mat gradient(40, 64, CV_8UC3);  // compressible: the file must be far smaller than raw
  for (int y = 0; y < gradient.rows; ++y)
    for (int x = 0; x < gradient.cols; ++x)
      gradient.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uchar>(x), static_cast<uchar>(2 * y), 9);
  images.push_back(gradient);
  for (const PngCoder coder : {PngCoder::kDeflate, PngCoder::kHuffman, PngCoder::kRuns})
    for (const PngFilter filter : {PngFilter::kSub, PngFilter::kUp, PngFilter::kPaeth})
      for (std::size_t i = 0; i < images.size(); ++i) {
        SCOPED_TRACE(::testing::Message() << "coder " << static_cast<int>(coder) << " filter "
                                          << static_cast<int>(filter) << " image " << i);
        const cv::Mat& img = images[i];
        const std::string png = encode_png(img, filter, coder);
        const cv::Mat back = cv::imdecode(
            cv::Mat(1, static_cast<int>(png.size()), CV_8U, const_cast<char*>(png.data())),
            cv::IMREAD_UNCHANGED);
        ASSERT_EQ(back.type(), img.type());
        ASSERT_EQ(back.size(), img.size());
        EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0.0);
      }
  EXPECT_LT(encode_png(gradient).size(), gradient.total() * 3 / 4);
  // Huffman coding alone: Gaussian noise of 3 grey levels (as in a rendered image), Up-filtered
  // (sigma 4.2, entropy about 4.1 bits), packs to under 5 of its 8 bits per byte.
  cv::Mat noisy(64, 64, CV_8UC3);
  rng.fill(noisy, cv::RNG::NORMAL, 128, 3);
  EXPECT_LT(encode_png(noisy, PngFilter::kUp, PngCoder::kHuffman).size(),
            noisy.total() * 3 * 5 / 8);
  const cv::Mat blue(2, 2, CV_8UC3, cv::Scalar(255, 0, 0));  // BGR: pure blue
  const std::string ours = encode_png(blue);
  const cv::Mat back =
      cv::imdecode(cv::Mat(1, static_cast<int>(ours.size()), CV_8U, const_cast<char*>(ours.data())),
                   cv::IMREAD_COLOR);
  EXPECT_EQ(back.at<cv::Vec3b>(1, 1), cv::Vec3b(255, 0, 0));
  // Skewed histograms make Huffman trees deeper than deflate's 15 bits; the limited codes
  // must still be complete, or zlib refuses the stream ("invalid literal/lengths set"). One row
  // each, so that the Up filter leaves the bytes as they are: Fibonacci counts (a tree 24
  // levels deep), then random heavy-tailed ones (byte v with weight ~ 2^-(v/k) for random k).
  std::vector<std::vector<uchar>> rows(1);
  for (std::uint64_t v = 0, a = 1, b = 1; v < 25; ++v, b = a + b, a = b - a)
    rows[0].insert(rows[0].end(), static_cast<std::size_t>(a), static_cast<uchar>(v * 7));
  std::mt19937 gen(17);
  for (int trial = 0; trial < 60; ++trial) {
    std::vector<double> weight(256);
    const double k = std::uniform_real_distribution<double>(0.3, 3.0)(gen);
    for (int v = 0; v < 256; ++v) weight[static_cast<std::size_t>(v)] = std::exp2(-v / k);
    std::discrete_distribution<int> pick(weight.begin(), weight.end());
    std::vector<uchar> row(static_cast<std::size_t>(2000 + 500 * trial));
    for (uchar& x : row) x = static_cast<uchar>(pick(gen));
    rows.push_back(std::move(row));
  }
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const cv::Mat row(1, static_cast<int>(rows[r].size()), CV_8UC1, rows[r].data());
    const std::string png = encode_png(row, PngFilter::kUp, PngCoder::kHuffman);
    const cv::Mat decoded =
        cv::imdecode(cv::Mat(1, static_cast<int>(png.size()), CV_8U, const_cast<char*>(png.data())),
                     cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(decoded.empty()) << "row " << r;
    EXPECT_EQ(cv::norm(decoded, row, cv::NORM_INF), 0.0) << "row " << r;
  }
  EXPECT_THROW(encode_png(cv::Mat(2, 2, CV_32F)), Error);
  EXPECT_THROW(encode_png(cv::Mat(2, 2, CV_8UC4)), Error);
  EXPECT_THROW(encode_png(cv::Mat()), Error);
}

TEST(Deflate, OwnCodersInflateToTheirInputThroughZlib) {
  // zlib's inflate is the reference decoder: every stream must inflate to its input exactly,
  // whatever the data and the distances, and compress what repeats at those distances.
  std::mt19937 gen(23);
  std::vector<std::vector<unsigned char>> inputs;
  inputs.push_back({});
  inputs.push_back({7});
  inputs.push_back({1, 2, 3});
  inputs.push_back({9, 9, 9, 9});
  std::vector<unsigned char> noise(20000);
  for (unsigned char& b : noise) b = static_cast<unsigned char>(gen());
  inputs.push_back(noise);
  inputs.push_back(std::vector<unsigned char>(100000, 128));  // one long run
  std::vector<unsigned char> periodic(50000);                 // period 3: "abcabc..."
  for (std::size_t i = 0; i < periodic.size(); ++i) periodic[i] = static_cast<unsigned char>(i % 3);
  inputs.push_back(periodic);
  // Image-like rows of 300 bytes: each row the one above with a few bytes changed.
  constexpr std::size_t kRow = 300;
  std::vector<unsigned char> rows(kRow * 200);
  for (std::size_t i = 0; i < kRow; ++i) rows[i] = static_cast<unsigned char>(gen());
  for (std::size_t i = kRow; i < rows.size(); ++i)
    rows[i] = gen() % 50 == 0 ? static_cast<unsigned char>(gen()) : rows[i - kRow];
  inputs.push_back(rows);
  // Skewed bytes (codes deeper than 15 bits before limiting) with runs in between.
  std::vector<unsigned char> skewed;
  for (std::uint64_t v = 0, a = 1, b = 1; v < 25; ++v, b = a + b, a = b - a) {
    skewed.insert(skewed.end(), static_cast<std::size_t>(a), static_cast<unsigned char>(v * 7));
    skewed.push_back(static_cast<unsigned char>(gen()));
  }
  inputs.push_back(skewed);
  const std::vector<std::vector<std::uint32_t>> distance_sets = {
      {}, {1}, {1, 2}, {3}, {1, 2, static_cast<std::uint32_t>(kRow)}, {32768, 5, 1}};
  const auto inflate = [](const std::string& z, std::size_t n) {
    std::vector<unsigned char> back(n + 1);
    uLongf size = static_cast<uLongf>(back.size());
    const int rc = uncompress(back.data(), &size, reinterpret_cast<const Bytef*>(z.data()),
                              static_cast<uLong>(z.size()));
    back.resize(rc == Z_OK ? size : 0);
    return std::make_pair(rc, back);
  };
  for (std::size_t k = 0; k < inputs.size(); ++k) {
    const std::vector<unsigned char>& in = inputs[k];
    std::string z;
    zlib_huffman_only(in.data(), in.size(), z);
    auto [rc, back] = inflate(z, in.size());
    EXPECT_EQ(rc, Z_OK) << "input " << k << ", Huffman only";
    EXPECT_EQ(back, in) << "input " << k << ", Huffman only";
    for (std::size_t d = 0; d < distance_sets.size(); ++d) {
      z.clear();
      zlib_fixed_distances(in.data(), in.size(), distance_sets[d], z);
      std::tie(rc, back) = inflate(z, in.size());
      EXPECT_EQ(rc, Z_OK) << "input " << k << ", distances " << d;
      EXPECT_EQ(back, in) << "input " << k << ", distances " << d;
      // Noise does not grow by more than its Huffman header and a bit per 100 bytes.
      EXPECT_LT(z.size(), in.size() + in.size() / 800 + 700) << "input " << k << ", set " << d;
    }
  }
  const auto packed = [](const std::vector<unsigned char>& in, std::vector<std::uint32_t> d) {
    std::string z;
    zlib_fixed_distances(in.data(), in.size(), d, z);
    return z.size();
  };
  EXPECT_LT(packed(inputs[5], {1}), 1000u);           // 100 kB of one byte: ~390 matches of 258
  EXPECT_LT(packed(periodic, {3}), 1000u);            // period 3 at distance 3
  EXPECT_GT(packed(periodic, {2}), 10000u);           // and no matches at distance 2
  EXPECT_LT(packed(rows, {kRow}), rows.size() / 8);   // the row above
  EXPECT_GT(packed(noise, {1, 2, 3}), noise.size());  // nothing to find in noise
  // The same data always give the same stream.
  std::string a, b;
  zlib_fixed_distances(rows.data(), rows.size(), {1, kRow}, a);
  zlib_fixed_distances(rows.data(), rows.size(), {1, kRow}, b);
  EXPECT_EQ(a, b);
  std::string z;
  EXPECT_THROW(zlib_fixed_distances(rows.data(), rows.size(), {0}, z), Error);
  EXPECT_THROW(zlib_fixed_distances(rows.data(), rows.size(), {32769}, z), Error);
  EXPECT_THROW(zlib_fixed_distances(rows.data(), rows.size(), std::vector<std::uint32_t>(17, 1), z),
               Error);
}

TEST(Deflate, HuffmanCodeLengthsAreCompleteOptimalAndLimited) {
  const auto kraft = [](const std::vector<int>& len, int max_len) {
    std::uint64_t sum = 0;
    for (int l : len)
      if (l > 0) sum += std::uint64_t{1} << (max_len - l);
    return sum;
  };
  // Uniform over 256 symbols: 8 bits each.
  const std::vector<int> uniform = huffman_code_lengths(std::vector<std::uint64_t>(256, 7), 15);
  for (int l : uniform) EXPECT_EQ(l, 8);
  // Two symbols: one bit each; one symbol: one bit; none: no codes.
  EXPECT_EQ(huffman_code_lengths({5, 0, 9}, 15), (std::vector<int>{1, 0, 1}));
  EXPECT_EQ(huffman_code_lengths({0, 3}, 15), (std::vector<int>{0, 1}));
  EXPECT_EQ(huffman_code_lengths({0, 0}, 15), (std::vector<int>{0, 0}));
  // Dyadic frequencies 8:4:2:1:1 have the exact Huffman lengths 1, 2, 3, 4, 4.
  EXPECT_EQ(huffman_code_lengths({8, 4, 2, 1, 1}, 15), (std::vector<int>{1, 2, 3, 4, 4}));
  // Fibonacci frequencies make a tree 29 levels deep: limited to 15 and to 7 bits, the code
  // must stay complete (Kraft sum exactly 1), and rarer symbols never get shorter codes.
  std::vector<std::uint64_t> fib(30);
  fib[0] = fib[1] = 1;
  for (std::size_t i = 2; i < fib.size(); ++i) fib[i] = fib[i - 1] + fib[i - 2];
  for (const int max_len : {15, 7, 5}) {
    const std::vector<int> len = huffman_code_lengths(fib, max_len);
    EXPECT_EQ(kraft(len, max_len), std::uint64_t{1} << max_len) << max_len;
    for (std::size_t i = 0; i < len.size(); ++i) {
      EXPECT_GE(len[i], 1);
      EXPECT_LE(len[i], max_len);
      if (i > 0) {
        EXPECT_LE(len[i], len[i - 1]) << "symbol " << i;
      }
    }
  }
  // Random heavy-tailed histograms over 19, 30 and 286 symbols (deflate's alphabets), some
  // symbols unused: every code complete and within its limit.
  std::mt19937 gen(41);
  for (int trial = 0; trial < 300; ++trial) {
    const std::size_t n = trial % 3 == 0 ? 19 : trial % 3 == 1 ? 30 : 286;
    const int max_len = n == 19 ? 7 : 15;
    std::vector<std::uint64_t> f(n);
    const double k = std::uniform_real_distribution<double>(0.2, 4.0)(gen);
    for (std::size_t i = 0; i < n; ++i)
      f[i] = gen() % 4 == 0 ? 0 : static_cast<std::uint64_t>(std::exp2(40.0 - i / k * 0.5)) + 1;
    if (std::count_if(f.begin(), f.end(), [](std::uint64_t v) { return v > 0; }) < 2) continue;
    const std::vector<int> len = huffman_code_lengths(f, max_len);
    EXPECT_EQ(kraft(len, max_len), std::uint64_t{1} << max_len) << "trial " << trial;
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_EQ(len[i] > 0, f[i] > 0) << "trial " << trial;
      EXPECT_LE(len[i], max_len);
    }
  }
}

TEST(Exr, RoundTripIsExactForEveryCompression) {
  cv::Mat depth(7, 5, CV_32F), normals(7, 5, CV_32FC3);
  cv::randu(depth, 0.0, 100.0);
  cv::randu(normals, -1.0, 1.0);
  for (ExrCompression c :
       {ExrCompression::kNone, ExrCompression::kZip, ExrCompression::kPiz, ExrCompression::kRle}) {
    const fs::path d = temp_dir("exr_" + to_string(c));
    fs::create_directories(d);
    write_exr_atomic(d / "d.exr", depth, c);
    write_exr_atomic(d / "n.exr", normals, c);
    EXPECT_EQ(cv::norm(kitti::read_exr(d / "d.exr"), depth, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(kitti::read_exr(d / "n.exr"), normals, cv::NORM_INF), 0.0);
    fs::remove_all(d);
  }
  EXPECT_THROW(kitti::read_exr("/nonexistent/x.exr"), DataError);
}

TEST(Exr, ZipBlocksReadBackBitExactThroughOpenExrsOwnReader) {
  // The ZIP path writes its own libdeflate chunks into OpenEXRCore's file; OpenEXR's C++
  // reader (read_exr) must give back every bit, including inf, NaN and -0, over blocks of 16
  // lines and a last partial block (37 rows), and the file must be smaller than the uncompressed
  // one.
  cv::Mat depth(37, 53, CV_32F), normals(37, 53, CV_32FC3);
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x) {
      depth.at<float>(y, x) = y < 5 ? std::numeric_limits<float>::infinity()
                                    : 3.0f + 0.01f * static_cast<float>(x * x + 7 * y);
      const float nz = x < 20 ? 1.0f : 0.6f;
      normals.at<cv::Vec3f>(y, x) = {0.0f, x < 20 ? 0.0f : 0.8f, nz};
    }
  depth.at<float>(10, 10) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(11, 11) = -0.0f;
  const auto same_bits = [](const cv::Mat& a, const cv::Mat& b) {
    return a.size() == b.size() && a.type() == b.type() &&
           std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
  };
  const fs::path d = temp_dir("exr_zip_blocks");
  fs::create_directories(d);
  for (const ZlibCoder coder : {ZlibCoder::kDeflate, ZlibCoder::kHuffman, ZlibCoder::kRuns})
    for (const cv::Mat* m : {&depth, &normals}) {
      SCOPED_TRACE(::testing::Message()
                   << "coder " << static_cast<int>(coder) << " channels " << m->channels());
      const std::string zip = encode_exr_fast(*m, ExrCompression::kZip, coder);
      const std::string none = encode_exr_fast(*m, ExrCompression::kNone);
      EXPECT_LT(static_cast<double>(zip.size()), 0.9 * static_cast<double>(none.size()));
      write_exr_atomic(d / "z.exr", *m, ExrCompression::kZip, coder);
      EXPECT_TRUE(same_bits(kitti::read_exr(d / "z.exr"), *m));
    }
  fs::remove_all(d);
}

