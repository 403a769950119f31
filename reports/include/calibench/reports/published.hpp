#pragma once
// Numbers from the literature, read from reports/data/published.yaml: what each method's
// authors published and what independent re-runs measured, each with its source.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace calibench::reports {

namespace fs = std::filesystem;

struct PublishedEntry {
  std::string method;     ///< calibench method name ("lccnet")
  std::string kind;       ///< "published" or "rerun"
  std::string range;      ///< decalibration range label, "20deg/1.5m"
  double rot_deg = 0.0;   ///< mean rotation error (degrees)
  double trans_cm = 0.0;  ///< mean translation error (centimetres)
  std::string source;     ///< key into PublishedNumbers::sources
  std::string note;
};

/// The source key of the seed study, whose Table 2 the report's first table reproduces.
inline constexpr const char* kSeedStudySource = "seed-study";

struct PublishedNumbers {
  std::map<std::string, std::string> sources;  ///< key -> full citation
  std::vector<PublishedEntry> entries;
  std::vector<const PublishedEntry*> for_method(const std::string& method,
                                                const std::string& kind) const;
  /// The seed study's Table 2 entry of a method ("published" or "rerun"), or nullptr.
  const PublishedEntry* table2(const std::string& method, const std::string& kind) const;
};

/// Reads the file; throws DataError naming the file and entry on unknown keys, a missing
/// field, a bad kind or a source key that is not listed under `sources`.
PublishedNumbers read_published(const fs::path& path);

/// The copy in the source tree (reports/data/published.yaml).
fs::path default_published_path();

}  // namespace calibench::reports
