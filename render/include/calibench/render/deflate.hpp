#pragma once
// Deflate coders made for the ground-truth images (png.cpp, exr.cpp), beside libdeflate:
//
// - zlib_huffman_only: one dynamic-Huffman block of literals, for noisy images, where string
//   matching finds little.
// - zlib_fixed_distances: string matching only at the few distances the caller names (the
//   previous byte, the previous pixel, the previous row), then one dynamic-Huffman block.
//   Image-like data repeat at those distances. Checking only them needs no hash table, and a
//   long repeat costs one comparison per 8 bytes.
//
// Every stream is a complete zlib stream (RFC 1950 and 1951), which zlib decodes.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace calibench::render {

/// How a zlib stream is made: libdeflate at level 1 (string matching at any distance, for
/// data whose repeats can lie anywhere), Huffman coding of the bytes alone, or string matching
/// at the fixed distances of the image layout (runs, the previous pixel, the row above).
enum class ZlibCoder { kDeflate, kHuffman, kRuns };

/// Appends the zlib stream of data[0 .. n) to `out`: literals only.
void zlib_huffman_only(const unsigned char* data, std::size_t n, std::string& out);

/// Appends the zlib stream of data[0 .. n) to `out`: greedy matches of 4 to 258 bytes at the
/// given distances only (each in 1 .. 32768; the longest match wins, the first listed on a
/// tie), literals elsewhere.
void zlib_fixed_distances(const unsigned char* data, std::size_t n,
                          const std::vector<std::uint32_t>& distances, std::string& out);

/// Huffman code lengths for symbol frequencies (0: unused), none above max_len. The code is
/// complete (Kraft sum exactly 1, as zlib requires) unless a single symbol is used, which
/// gets one 1-bit code.
std::vector<int> huffman_code_lengths(const std::vector<std::uint64_t>& freq, int max_len);

}  // namespace calibench::render
