#include "model.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "calibench/core/decalibration.hpp"

namespace calibench::reports {

double json_number(const json& j, const std::string& key) {
  if (!j.is_object()) return kNaN;
  auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return kNaN;
  return it->get<double>();
}

std::string json_string(const json& j, const std::string& key) {
  if (!j.is_object()) return {};
  auto it = j.find(key);
  if (it == j.end() || !it->is_string()) return {};
  return it->get<std::string>();
}

std::string GroupRef::dataset() const {
  return json_string(*g, "dataset");
}
std::string GroupRef::domain() const {
  return json_string(*g, "domain");
}
std::string GroupRef::method() const {
  return json_string(*g, "method");
}
std::string GroupRef::range() const {
  return json_string(*g, "range");
}
std::string GroupRef::protocol() const {
  return json_string(*g, "protocol");
}
bool GroupRef::varied() const {
  return !varied_param().empty();
}
std::string GroupRef::varied_param() const {
  return json_string(*g, "varied_param");
}
double GroupRef::varied_value() const {
  return json_number(*g, "varied_value");
}

double GroupRef::stat(const std::string& metric, const std::string& field) const {
  if (!g->contains(metric)) return kNaN;
  return json_number((*g)[metric], field);
}

double GroupRef::ci(const std::string& metric, const std::string& field, int end) const {
  if (!g->contains(metric) || !(*g)[metric].is_object()) return kNaN;
  const json& s = (*g)[metric];
  auto it = s.find(field);
  if (it == s.end() || !it->is_array() || it->size() != 2 || !(*it)[end].is_number()) return kNaN;
  return (*it)[end].get<double>();
}

namespace {

int method_rank(const std::string& m) {
  static const std::vector<std::string> order{"identity", "perturbed-oracle", "regnet",
                                              "calibnet", "lccnet",           "calib-anything"};
  auto it = std::find(order.begin(), order.end(), m);
  return it == order.end() ? static_cast<int>(order.size()) : static_cast<int>(it - order.begin());
}

std::pair<double, double> range_size(const std::string& label) {
  try {
    const DecalibRange r = DecalibRange::parse(label);
    return {r.max_rotation_rad, r.max_translation_m};
  } catch (const std::exception&) {
    return {1e9, 1e9};
  }
}

}  // namespace

std::size_t ReportModel::method_index(const std::string& method) const {
  auto it = std::find(methods.begin(), methods.end(), method);
  return static_cast<std::size_t>(it - methods.begin());
}

std::string ReportModel::label(const std::string& method, const std::string& run) const {
  return multi_run() ? method + " (" + run + ")" : method;
}

const GroupRef* ReportModel::pooled_group(const std::string& run, const std::string& method,
                                         const std::string& range, const std::string& protocol,
                                         const std::string& domain) const {
  for (const GroupRef& g : pooled)
    if (!g.varied() && g.run == run && g.method() == method && g.range() == range &&
        g.protocol() == protocol && g.domain() == domain)
      return &g;
  return nullptr;
}

std::pair<double, double> ReportModel::trained_range(const std::string& run,
                                                    const std::string& method) const {
  for (const RecordRef& r : records) {
    if (r.run != run || json_string(*r.r, "method") != method) continue;
    const json& d = r.r->value("diagnostics", json::object());
    const double rot = json_number(d, "trained_max_rotation_deg");
    const double trans = json_number(d, "trained_max_translation_m");
    if (std::isfinite(rot) && std::isfinite(trans)) return {rot, trans};
  }
  return {kNaN, kNaN};
}

bool ReportModel::starts_outside_trained_range(const std::string& run, const std::string& method,
                                               const std::string& range) const {
  const auto [rot, trans] = trained_range(run, method);
  if (!std::isfinite(rot)) return false;
  try {
    const DecalibRange r = DecalibRange::parse(range);
    return r.max_rotation_rad * 180.0 / M_PI > rot + 1e-9 || r.max_translation_m > trans + 1e-9;
  } catch (const std::exception&) {
    return false;
  }
}

ReportModel build_model(const std::vector<const ResultsFolder*>& runs) {
  ReportModel m;
  m.runs = runs;
  for (const ResultsFolder* run : runs) {
    auto pooled = std::make_shared<const json>(summarize_by_domain(run->records, run->manifest));
    if (pooled->contains("groups"))
      for (const json& g : (*pooled)["groups"]) m.pooled.push_back({run->label, &g});
    m.pooled_summaries.push_back(std::move(pooled));
  }
  std::set<std::string> methods, ranges, domains;
  for (const ResultsFolder* run : runs) {
    for (const json& g : run->summary["groups"]) {
      GroupRef ref{run->label, &g};
      m.groups.push_back(ref);
      methods.insert(ref.method());
      ranges.insert(ref.range());
      domains.insert(ref.domain());
    }
    for (const json& r : run->records) {
      m.records.push_back({run->label, &r});
      methods.insert(json_string(r, "method"));
      ranges.insert(json_string(r, "range"));
      domains.insert(json_string(r, "domain"));
    }
  }
  methods.erase("");
  ranges.erase("");
  domains.erase("");
  m.methods.assign(methods.begin(), methods.end());
  std::stable_sort(
      m.methods.begin(), m.methods.end(),
      [](const std::string& a, const std::string& b) { return method_rank(a) < method_rank(b); });
  m.ranges.assign(ranges.begin(), ranges.end());
  std::stable_sort(
      m.ranges.begin(), m.ranges.end(),
      [](const std::string& a, const std::string& b) { return range_size(a) < range_size(b); });
  for (const char* d : {"sim", "real"}) {
    if (domains.count(d)) m.domains.push_back(d);
  }
  for (const std::string& d : domains) {
    if (d != "sim" && d != "real") m.domains.push_back(d);
  }
  auto run_rank = [&](const std::string& run) {
    for (std::size_t i = 0; i < runs.size(); ++i)
      if (runs[i]->label == run) return i;
    return runs.size();
  };
  auto index_of = [](const std::vector<std::string>& v, const std::string& s) {
    return static_cast<std::size_t>(std::find(v.begin(), v.end(), s) - v.begin());
  };
  const auto order = [&](const GroupRef& a, const GroupRef& b) {
    return std::make_tuple(run_rank(a.run), a.varied(), a.varied_param(),
                           index_of(m.methods, a.method()), index_of(m.ranges, a.range()),
                           a.protocol(), index_of(m.domains, a.domain()), a.varied_value()) <
           std::make_tuple(run_rank(b.run), b.varied(), b.varied_param(),
                           index_of(m.methods, b.method()), index_of(m.ranges, b.range()),
                           b.protocol(), index_of(m.domains, b.domain()), b.varied_value());
  };
  std::stable_sort(m.groups.begin(), m.groups.end(), order);
  std::stable_sort(m.pooled.begin(), m.pooled.end(), order);
  return m;
}

double sorted_quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return kNaN;
  const double h = (static_cast<double>(sorted.size()) - 1.0) * std::clamp(q, 0.0, 1.0);
  const auto lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (h - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

}  // namespace calibench::reports
