#pragma once
// The lines of a records.jsonl, read the one way calibench reads them: the sweep's resume and
// merge, the summaries and the reports all come through read_record_lines, so a file gives the
// same records, and the same errors, wherever it is read.
#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

namespace calibench::validate {

/// What read_record_lines found.
struct RecordLines {
  std::vector<nlohmann::json> records;  ///< one JSON object per complete, non-blank line
  std::vector<int> line_numbers;        ///< the 1-based line of each record
  /// The line of a final line without its newline, skipped (a run killed mid-write leaves one;
  /// the next append cuts it back); 0 when the file ends with a newline.
  int cut_off_line = 0;
};

/// Reads the records file `file` (a missing file has no records). Blank lines are skipped; a
/// final line without its newline is skipped and named in cut_off_line; any complete line that
/// is not a JSON object is a DataError naming the file and the line.
RecordLines read_record_lines(const std::filesystem::path& file);

}  // namespace calibench::validate
