#include "calibench/core/error.hpp"

#include <fmt/format.h>

namespace calibench {

DataError::DataError(const std::string& file, const std::string& what)
    : Error(fmt::format("{}: {}", file, what)), file_(file) {}

DataError::DataError(const std::string& file, int line, const std::string& field,
                     const std::string& what)
    : Error(line > 0 ? fmt::format("{}:{}: '{}': {}", file, line, field, what)
                     : fmt::format("{}: '{}': {}", file, field, what)),
      file_(file) {}

}  // namespace calibench
