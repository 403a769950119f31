// Section 6, the visual grid: for the best, median and worst trial of each method, the camera
// image with the scan projected through T_init (decalibrated), T_est (predicted) and T_gt
// (ground truth), points coloured by depth. One column per method, one grid per domain and pick.
#include <algorithm>
#include <map>
#include <numeric>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "context.hpp"
#include "overlays.hpp"

namespace calibench::reports {

namespace {

struct Pick {
  const char* name;
  double quantile;
};
constexpr Pick kPicks[] = {{"best", 0.0}, {"median", 0.5}, {"worst", 1.0}};

// Trials of one method and domain, ordered by the sum of their rotation-error rank and
// translation-error rank (so "best" is good in both).
std::vector<const RecordRef*> ranked(const ReportModel& m, const std::string& run,
                                     const std::string& method, const std::string& domain) {
  std::vector<const RecordRef*> v;
  for (const RecordRef& r : m.records) {
    const json& j = *r.r;
    if (r.run != run || json_string(j, "method") != method || json_string(j, "domain") != domain)
      continue;
    if (!j.value("ok", true) || std::isnan(json_number(j, "rot_err_deg")) || !j.contains("T_est"))
      continue;
    if (!json_string(j, "varied_param").empty()) continue;
    v.push_back(&r);
  }
  auto rank_of = [&](const char* field) {
    std::vector<std::size_t> idx(v.size());
    std::iota(idx.begin(), idx.end(), std::size_t{0});
    std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) {
      return json_number(*v[a]->r, field) < json_number(*v[b]->r, field);
    });
    std::vector<std::size_t> rank(v.size());
    for (std::size_t i = 0; i < idx.size(); ++i) rank[idx[i]] = i;
    return rank;
  };
  const auto rr = rank_of("rot_err_deg");
  const auto tr = rank_of("trans_err_cm");
  std::vector<std::size_t> order(v.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return rr[a] + tr[a] < rr[b] + tr[b]; });
  std::vector<const RecordRef*> out;
  for (std::size_t i : order) out.push_back(v[i]);
  return out;
}

std::string err_text(const json& j, const char* rot, const char* trans) {
  return fmt::format("{}° / {} cm", format_number(json_number(j, rot)),
                     format_number(json_number(j, trans)));
}

}  // namespace

std::string section_visual_grid(ReportContext& ctx, const ProgressCallback& progress) {
  const ReportModel& m = ctx.model;
  if (!ctx.settings.visual_grid)
    return "<p class=\"note\">The visual grid was switched off for this report.</p>\n";
  std::map<std::string, FrameLoader> loaders;
  for (const ResultsFolder* run : m.runs)
    loaders.emplace(run->label, FrameLoader(run->manifest, run->dir));
  OverlayStyle style;
  style.width_px = ctx.settings.grid_cell_width_px;
  std::string html =
      "<p>Each cell is the camera image with the LiDAR scan projected through one extrinsic, "
      "points "
      "coloured by depth (red near, blue at 50 m and beyond). Rows: the decalibrated start T_init, "
      "the "
      "method's estimate T_est, and the ground truth T_gt. Columns: methods; each column shows "
      "that "
      "method's own best, median or worst trial (ranked by the sum of its rotation and translation "
      "error ranks). Click a cell for the full-size image.</p>\n";
  std::size_t done = 0;
  const std::size_t total =
      m.runs.size() * m.domains.size() * 3 *
      std::min<std::size_t>(m.methods.size(),
                            static_cast<std::size_t>(ctx.settings.max_grid_methods));
  std::vector<std::string> failures;
  for (const ResultsFolder* run : m.runs) {
    for (const std::string& domain : m.domains) {
      std::vector<std::string> methods;
      for (const std::string& method : m.methods) {
        if (!ranked(m, run->label, method, domain).empty()) methods.push_back(method);
      }
      if (methods.size() > static_cast<std::size_t>(ctx.settings.max_grid_methods))
        methods.resize(ctx.settings.max_grid_methods);
      if (methods.empty()) continue;
      for (const Pick& pick : kPicks) {
        // cells[row][col]: file (relative) and caption; rows: init, est, gt.
        std::vector<std::vector<std::pair<std::string, std::string>>> cells(3);
        std::vector<std::string> headers;
        for (const std::string& method : methods) {
          const auto trials = ranked(m, run->label, method, domain);
          const std::size_t k = static_cast<std::size_t>(
              std::lround(pick.quantile * static_cast<double>(trials.size() - 1)));
          const json& j = *trials[k]->r;
          const std::string frame_label = fmt::format("{} #{}", json_string(j, "dataset"),
                                                      j.value("frame", json("")).is_string()
                                                          ? j["frame"].get<std::string>()
                                                          : j.value("frame", json("")).dump());
          headers.push_back(fmt::format(
              "<b>{}</b><br><span class=\"sub\">{} · {} · trial {}</span>",
              html_escape(m.label(method, run->label)), html_escape(json_string(j, "range")),
              html_escape(frame_label), html_escape(j.value("trial", json(0)).dump())));
          const std::string stem =
              fmt::format("{}_{}_{}_{}", run->label, domain, pick.name, method);
          const char* rows[3][3] = {{"T_init", "init_rot_err_deg", "init_trans_err_cm"},
                                    {"T_est", "rot_err_deg", "trans_err_cm"},
                                    {"T_gt", "", ""}};
          try {
            const Frame& frame =
                loaders.at(run->label)
                    .load(json_string(j, "dataset"), j.value("frame_index", std::size_t{0}));
            for (int r = 0; r < 3; ++r) {
              const cv::Mat img =
                  draw_projection(frame, transform_from_json(j.at(rows[r][0])), style);
              const std::string file = fmt::format("overlays/{}_{}.jpg", stem,
                                                   r == 0   ? "init"
                                                   : r == 1 ? "est"
                                                            : "gt");
              write_image_atomic(ctx.result.html.parent_path() / file, img);
              ctx.result.overlay_images.push_back(ctx.result.html.parent_path() / file);
              cells[r].push_back({file, r == 2 ? std::string("ground truth")
                                               : err_text(j, rows[r][1], rows[r][2])});
            }
          } catch (const std::exception& e) {
            failures.push_back(fmt::format("{} {} {}: {}", run->label, domain, method, e.what()));
            for (int r = 0; r < 3; ++r)
              cells[r].push_back({"", r == 2 ? "" : err_text(j, rows[r][1], rows[r][2])});
          }
          if (progress) progress(++done, total, "visual grid");
        }
        html += fmt::format(
            "<h3>{} trial per method, {} data{}</h3>\n<div class=\"gridwrap\"><table "
            "class=\"grid\"><thead><tr><th></th>",
            pick.name == std::string("best")     ? "Best"
            : pick.name == std::string("median") ? "Median"
                                                 : "Worst",
            domain == "sim"    ? "synthetic"
            : domain == "real" ? "real KITTI"
                               : domain,
            m.multi_run() ? ", " + run->label : std::string());
        for (const std::string& h : headers) html += "<th>" + h + "</th>";
        html += "</tr></thead><tbody>\n";
        const char* row_names[] = {"Decalibrated<br><span class=\"sub\">T_init</span>",
                                   "Predicted<br><span class=\"sub\">T_est</span>",
                                   "Ground truth<br><span class=\"sub\">T_gt</span>"};
        for (int r = 0; r < 3; ++r) {
          html += fmt::format("<tr><th class=\"rowh\">{}</th>", row_names[r]);
          for (const auto& [file, caption] : cells[r]) {
            html +=
                file.empty()
                    ? "<td class=\"missing\">frame not available</td>"
                    : fmt::format(
                          "<td><a href=\"{0}\"><img src=\"{0}\" alt=\"{1}\" loading=\"eager\"></a>"
                          "<div class=\"cap\">{1}</div></td>",
                          file, html_escape(caption));
          }
          html += "</tr>\n";
        }
        html += "</tbody></table></div>\n";
      }
    }
  }
  for (const std::string& f : failures) ctx.result.warnings.push_back("visual grid: " + f);
  if (!failures.empty()) {
    html +=
        "<p class=\"note\">Some frames could not be loaded: " + html_escape(failures.front()) +
        (failures.size() > 1 ? fmt::format(" (and {} more)", failures.size() - 1) : std::string()) +
        "</p>\n";
  }
  return html;
}

}  // namespace calibench::reports
