#pragma once
// Typed errors. Libraries throw these with a message a user can act on: which file, which
// field or line, and what was expected. They never print or exit.
#include <stdexcept>
#include <string>

namespace calibench {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Bad input data: names the file and, where known, the field or line.
class DataError : public Error {
 public:
  DataError(const std::string& file, const std::string& what);
  DataError(const std::string& file, int line, const std::string& field, const std::string& what);
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

/// Bad configuration (settings, specs, CLI option combinations).
class ConfigError : public Error {
 public:
  using Error::Error;
};

}  // namespace calibench
