#include "calibench/validate/records_file.hpp"

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"

namespace calibench::validate {

RecordLines read_record_lines(const std::filesystem::path& file) {
  RecordLines out;
  if (!std::filesystem::exists(file)) return out;
  const std::string text = read_file(file);
  std::size_t start = 0;
  int line_no = 0;
  while (start < text.size()) {
    ++line_no;
    const std::size_t end = text.find('\n', start);
    if (end == std::string::npos) {  // a partial last line: a run killed mid-write
      if (text.find_first_not_of(" \t\r", start) != std::string::npos) out.cut_off_line = line_no;
      break;
    }
    const std::string line = text.substr(start, end - start);
    start = end + 1;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const nlohmann::json::exception& e) {
      throw DataError(file.string(), line_no, "record",
                      fmt::format("not valid JSON: {}", e.what()));
    }
    if (!j.is_object())
      throw DataError(
          file.string(), line_no, "record",
          fmt::format("expected a JSON object (one trial record), got {}", j.type_name()));
    out.records.push_back(std::move(j));
    out.line_numbers.push_back(line_no);
  }
  return out;
}

}  // namespace calibench::validate
