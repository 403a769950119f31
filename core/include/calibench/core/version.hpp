#pragma once
#include <string>

namespace calibench {
/// The calibench version string (from CMake's project version), for provenance records.
std::string version();
/// A short description of the machine (host, cores, compiler), for provenance records.
std::string machine_description();
/// The current time in UTC as ISO 8601 ("2026-12-21T02:50:00Z"), for provenance records.
std::string utc_now();
}  // namespace calibench
