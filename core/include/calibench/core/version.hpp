#pragma once
#include <string>

namespace calibench {
/// The calibench version string (from CMake's project version), for provenance records.
std::string version();
/// A short description of the machine (host, cores, compiler), for provenance records.
std::string machine_description();
}  // namespace calibench
