#include "calibench/reports/published.hpp"

#include <set>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "calibench/core/error.hpp"

#ifndef CALIBENCH_REPORTS_DATA_DIR
#define CALIBENCH_REPORTS_DATA_DIR "reports/data"
#endif

namespace calibench::reports {

std::vector<const PublishedEntry*> PublishedNumbers::for_method(const std::string& method,
                                                                const std::string& kind) const {
  std::vector<const PublishedEntry*> out;
  for (const PublishedEntry& e : entries) {
    if (e.method == method && e.kind == kind) out.push_back(&e);
  }
  return out;
}

const PublishedEntry* PublishedNumbers::table2(const std::string& method,
                                              const std::string& kind) const {
  for (const PublishedEntry& e : entries)
    if (e.method == method && e.kind == kind && e.source == kSeedStudySource) return &e;
  return nullptr;
}

fs::path default_published_path() {
  return fs::path(CALIBENCH_REPORTS_DATA_DIR) / "published.yaml";
}

PublishedNumbers read_published(const fs::path& path) {
  const std::string file = path.string();
  YAML::Node root;
  try {
    root = YAML::LoadFile(file);
  } catch (const YAML::Exception& e) {
    throw DataError(file, e.mark.line + 1, "", e.msg);
  }
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    if (key != "sources" && key != "entries") {
      throw DataError(file, kv.first.Mark().line + 1, key,
                      "unknown key (expected 'sources' and 'entries')");
    }
  }
  PublishedNumbers out;
  for (const auto& kv : root["sources"]) {
    out.sources[kv.first.as<std::string>()] = kv.second.as<std::string>();
  }
  static const std::set<std::string> known{"method",   "kind",   "range", "rot_deg",
                                           "trans_cm", "source", "note"};
  for (const YAML::Node& node : root["entries"]) {
    const int line = node.Mark().line + 1;
    for (const auto& kv : node) {
      const std::string key = kv.first.as<std::string>();
      if (!known.count(key)) throw DataError(file, line, key, "unknown key in an entry");
    }
    for (const char* required : {"method", "kind", "range", "rot_deg", "trans_cm", "source"}) {
      if (!node[required]) throw DataError(file, line, required, "missing in an entry");
    }
    PublishedEntry e;
    try {
      e.method = node["method"].as<std::string>();
      e.kind = node["kind"].as<std::string>();
      e.range = node["range"].as<std::string>();
      e.rot_deg = node["rot_deg"].as<double>();
      e.trans_cm = node["trans_cm"].as<double>();
      e.source = node["source"].as<std::string>();
      if (node["note"]) e.note = node["note"].as<std::string>();
    } catch (const YAML::Exception& ex) {
      throw DataError(file, line, "", ex.msg);
    }
    if (e.kind != "published" && e.kind != "rerun") {
      throw DataError(file, line, "kind",
                      fmt::format("'{}' (expected published or rerun)", e.kind));
    }
    if (!out.sources.count(e.source)) {
      throw DataError(file, line, "source",
                      fmt::format("'{}' is not listed under sources", e.source));
    }
    out.entries.push_back(std::move(e));
  }
  return out;
}

}  // namespace calibench::reports
