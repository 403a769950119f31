// Golden digests of generated sequences (issue #25: "behaviour is unchanged; generated sequences
// are byte-identical before and after, and a test shows that"). Two small sequences that cover
// the generator's paths (the kitti preset at full size with domain randomisation; the fixture
// with motion blur and 2x2 supersampling) are generated and every file but the manifest (which
// holds times and the host) is hashed. A refactor must leave every digest as it is; a change
// that means to change the output updates the table from the failure message and says why in
// its commit.
//
// The bits are fixed per instruction set and CPU vendor: Embree's kernels and calibench's
// target clones round differently at different vector widths. The test therefore pins both to
// AVX2 (Embree's max_isa through CALIBENCH_EMBREE_CONFIG, calibench's own kernels through
// CALIBENCH_NO_AVX512), which every x86-64 host of this project has; on a CPU without AVX2 it
// says so and skips. At the same ISA, Intel and AMD hosts still differ in the ray casts' last
// bits (measured 2026-12-21: an AMD EPYC host gave other depth maps and scans than the Intel
// Xeon that recorded the tables, and in the kitti sequence other images, while masks, normals,
// calib, poses and times agreed; Embree's kernels use the approximate reciprocal instructions,
// whose results are the vendor's own). So each vendor has its own tables; a vendor without
// tables skips, printing the table to record.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#if defined(__x86_64__) || defined(__i386__)
#include <cpuid.h>
#endif

#include "calibench/core/io_util.hpp"
#include "calibench/core/simd.hpp"
#include "calibench/render/generate.hpp"
#include "render_fixtures.hpp"

namespace calibench::render {
namespace {

using Digests = std::map<std::string, std::string>;    // file (relative) -> FNV-1a 64, hex
using VendorDigests = std::map<std::string, Digests>;  // CPUID vendor -> table

/// CPUID's vendor string ("GenuineIntel", "AuthenticAMD", ...), "" off x86.
std::string cpu_vendor() {
#if defined(__x86_64__) || defined(__i386__)
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (__get_cpuid(0, &a, &b, &c, &d) == 0) return "";
  char v[13] = {};
  std::memcpy(v, &b, 4);
  std::memcpy(v + 4, &d, 4);
  std::memcpy(v + 8, &c, 4);
  return v;
#else
  return "";
#endif
}

/// FNV-1a, 64 bits: enough to notice any changed byte; not a security hash.
std::string fnv1a64(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return fmt::format("{:016x}", h);
}

Digests digests_of(const fs::path& dir) {
  Digests out;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (!entry.is_regular_file() || entry.path().filename() == "manifest.json") continue;
    out[fs::relative(entry.path(), dir).generic_string()] = fnv1a64(read_file(entry.path()));
  }
  return out;
}

/// The table as C++ source, for updating kGolden* after an intended change.
std::string as_source(const Digests& d) {
  std::string s;
  for (const auto& [file, hash] : d) s += fmt::format("    {{\"{}\", \"{}\"}},\n", file, hash);
  return s;
}

/// Sets an environment variable for one scope and restores what was there.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    ::setenv(name, value, 1);
  }
  ~ScopedEnv() {
    if (old_.empty())
      ::unsetenv(name_);
    else
      ::setenv(name_, old_.c_str(), 1);
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::string old_;
};

void expect_golden(GenerateSettings settings, const std::string& name,
                   const VendorDigests& tables) {
  if (!use_avx2()) GTEST_SKIP() << "the golden digests are AVX2's; this CPU has no AVX2";
  const ScopedEnv embree("CALIBENCH_EMBREE_CONFIG", "max_isa=avx2");
  const ScopedEnv kernels("CALIBENCH_NO_AVX512", "1");
  const fs::path dir = temp_dir("golden_" + name);
  settings.out_dir = dir;
  settings.threads = 2;
  generate_sequence(settings);
  const Digests got = digests_of(dir);
  fs::remove_all(dir);
  const std::string vendor = cpu_vendor();
  const auto table = tables.find(vendor);
  if (table == tables.end())
    GTEST_SKIP() << name << ": no golden digests recorded for CPU vendor '" << vendor
                 << "'; this host's table, to record in test_golden.cpp:\n"
                 << as_source(got);
  EXPECT_EQ(got, table->second) << name << ": generated files differ from the golden digests of "
                                << vendor
                                << ". If the change means to change the output, the new table is:\n"
                                << as_source(got);
}

// Recorded 2026-12-21 (Intel Xeon with AVX-512, pinned to AVX2 as above). The two images were
// re-recorded the same day when the kitti preset gained texture contrast 3 and texture detail
// 1.5 and the randomisation their factors (issue #27); every other file kept its digest. All
// but calib.txt, poses.txt and times.txt re-recorded again the same day when the kitti street
// gained its edge content in geometry (leaf clusters, hedges, railings, bollards, wires: new
// meshes, so depth, normals, masks and scans change too) and the road wear (issue #27); the
// two images once more with the road's wider sealed cracks and road wear 0.4, and once more
// when the kitti preset turned on auto-exposure (the randomised exposure is then a
// compensation after metering). The fixture's digests below kept theirs.
const Digests kGoldenKittiRandomizedIntel = {
    {"calib.txt", "fb2a2e4d3a460e58"},
    {"depth_2/000000.exr", "4e06f3b8d844a8ee"},
    {"depth_2/000001.exr", "a3f921f77a217df7"},
    {"image_2/000000.png", "691f5d22153ea64f"},
    {"image_2/000001.png", "f2fbbf060301ced1"},
    {"instance_2/000000.png", "33f81339e87ec0b5"},
    {"instance_2/000001.png", "df862e74ee71db82"},
    {"normals_2/000000.exr", "20df5c92ffbbefbd"},
    {"normals_2/000001.exr", "bd8c02547da10f17"},
    {"poses.txt", "23ec3a87a5208b3d"},
    {"semantic_2/000000.png", "023478101519c059"},
    {"semantic_2/000001.png", "bdd0bbdfcabae6ac"},
    {"times.txt", "8318ea0fa93b5c2f"},
    {"velodyne/000000.bin", "9eab2e0480eece7d"},
    {"velodyne/000001.bin", "4fbcc0df1e52ba1e"},
    {"velodyne_labels/000000.bin", "677b7b22d9889ca2"},
    {"velodyne_labels/000001.bin", "ca2c8da6f52458bc"},
};

const Digests kGoldenFixtureBlurIntel = {
    {"calib.txt", "75aeb8c8aeb4e54c"},
    {"depth_2/000000.exr", "e9e719c9697bfa10"},
    {"depth_2/000001.exr", "979d977999b8a62e"},
    {"depth_2/000002.exr", "126147ae422b9f2a"},
    {"image_2/000000.png", "eb1abffa969e8bda"},
    {"image_2/000001.png", "e912a6790d4ac415"},
    {"image_2/000002.png", "253dacf90b1056da"},
    {"instance_2/000000.png", "ce75e3dffa199009"},
    {"instance_2/000001.png", "37c3afb11804911a"},
    {"instance_2/000002.png", "e514639842f27601"},
    {"normals_2/000000.exr", "b63dbd0d2d9f4d7f"},
    {"normals_2/000001.exr", "c05b4b015dd46c6f"},
    {"normals_2/000002.exr", "e3eb478c668448d6"},
    {"poses.txt", "d7f685dbc601a62e"},
    {"semantic_2/000000.png", "c0bef9fa7ceff50f"},
    {"semantic_2/000001.png", "ea7b5d7d84ea8ab8"},
    {"semantic_2/000002.png", "d871e83df86c55de"},
    {"times.txt", "59389b84af68b677"},
    {"velodyne/000000.bin", "9204603a99c72543"},
    {"velodyne/000001.bin", "9c75781151630559"},
    {"velodyne/000002.bin", "92a8a7ce0e6e258e"},
    {"velodyne_labels/000000.bin", "191dfdb3f738a916"},
    {"velodyne_labels/000001.bin", "d36cc6289b677f35"},
    {"velodyne_labels/000002.bin", "531f5af62da0920c"},
};

/// `base` with the files of `changes` replaced.
Digests with(Digests base, const Digests& changes) {
  for (const auto& [file, hash] : changes) base.at(file) = hash;
  return base;
}

// Recorded 2026-12-21 on an AMD EPYC host (AVX-512, pinned to AVX2 as above), from the same
// generator code as the Intel tables: only the files below differ from Intel's (depth, scans and
// the kitti images); masks, normals, calib, poses and times agree.
const Digests kGoldenKittiRandomizedAmd =
    with(kGoldenKittiRandomizedIntel, {
                                          {"depth_2/000000.exr", "f8546fd9a056f114"},
                                          {"depth_2/000001.exr", "cd7fff0f4c1917da"},
                                          {"image_2/000000.png", "9abe85155b066c48"},
                                          {"image_2/000001.png", "2b663949b73c4948"},
                                          {"velodyne/000000.bin", "f303608997f7da9e"},
                                          {"velodyne/000001.bin", "7136b72f06e95fc2"},
                                          {"velodyne_labels/000000.bin", "fd5ac9989d0968dd"},
                                          {"velodyne_labels/000001.bin", "5df1d5cc1a6cc356"},
                                      });

const Digests kGoldenFixtureBlurAmd =
    with(kGoldenFixtureBlurIntel, {
                                      {"depth_2/000000.exr", "69234001bea2071c"},
                                      {"depth_2/000001.exr", "80eff809fe3c87b5"},
                                      {"depth_2/000002.exr", "10818c3f31430208"},
                                      {"velodyne/000000.bin", "da15a6958e399ffd"},
                                      {"velodyne/000001.bin", "aa7deb0b1f95ab5c"},
                                      {"velodyne_labels/000000.bin", "cebc17389a188bcb"},
                                      {"velodyne_labels/000001.bin", "1e9531223dcabc49"},
                                      {"velodyne_labels/000002.bin", "eba67faa1a04c325"},
                                  });

const VendorDigests kGoldenKittiRandomized = {{"GenuineIntel", kGoldenKittiRandomizedIntel},
                                              {"AuthenticAMD", kGoldenKittiRandomizedAmd}};
const VendorDigests kGoldenFixtureBlur = {{"GenuineIntel", kGoldenFixtureBlurIntel},
                                          {"AuthenticAMD", kGoldenFixtureBlurAmd}};

TEST(Golden, KittiPresetWithDomainRandomizationIsByteIdentical) {
  GenerateSettings s = generate_preset("kitti");
  s.frames = 2;
  s.seed = 7;
  s.randomization.enabled = true;
  expect_golden(s, "kitti", kGoldenKittiRandomized);
}

TEST(Golden, FixtureWithMotionBlurAndSupersamplingIsByteIdentical) {
  GenerateSettings s = generate_preset("fixture");
  s.seed = 42;
  s.render.motion_blur = true;
  s.render.supersampling = 2;
  expect_golden(s, "fixture", kGoldenFixtureBlur);
}

}  // namespace
}  // namespace calibench::render
