// Section 3, the visual grid (the seed study's Table 3): per method, the camera image with the
// LiDAR scan projected through T_init (decalibrated), T_est (predicted) and T_gt (ground
// truth), on the same real frame and the same synthetic frame for every method, with a zoomed
// crop of each on the spot where misalignment shows best (LiDAR depth edges on image edges:
// poles, car edges).
#include <algorithm>
#include <cctype>
#include <map>
#include <set>
#include <tuple>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "context.hpp"
#include "overlays.hpp"

namespace calibench::reports {

namespace {

// One input (dataset, frame, range, protocol, trial): the same T_init for every method.
struct Input {
  std::string dataset, range, protocol;
  std::size_t frame_index = 0;
  long trial = 0;
  bool operator<(const Input& o) const {
    return std::tie(dataset, frame_index, range, protocol, trial) <
           std::tie(o.dataset, o.frame_index, o.range, o.protocol, o.trial);
  }
};

Input input_of(const json& r) {
  return {json_string(r, "dataset"), json_string(r, "range"), json_string(r, "protocol"),
          r.value("frame_index", std::size_t{0}), r.value("trial", 0L)};
}

// The input of `domain` that the most methods ran on, at the largest range among those; ties go
// to the first in key order. Its records by method.
std::map<std::string, const json*> pick_input(const ReportModel& m, const std::string& run,
                                              const std::string& domain, Input& chosen) {
  std::map<Input, std::map<std::string, const json*>> by_input;
  for (const RecordRef& r : m.records) {
    const json& j = *r.r;
    if (r.run != run || json_string(j, "domain") != domain) continue;
    if (!json_string(j, "varied_param").empty() || !j.contains("T_est") || !j.contains("T_init"))
      continue;
    by_input[input_of(j)][json_string(j, "method")] = &j;
  }
  const auto range_rank = [&](const std::string& range) {
    return static_cast<long>(std::find(m.ranges.begin(), m.ranges.end(), range) - m.ranges.begin());
  };
  const std::map<std::string, const json*>* best = nullptr;
  for (const auto& [input, methods] : by_input) {
    if (!best || methods.size() > best->size() ||
        (methods.size() == best->size() && range_rank(input.range) > range_rank(chosen.range))) {
      best = &methods;
      chosen = input;
    }
  }
  return best ? *best : std::map<std::string, const json*>{};
}

std::string file_stem(const std::string& s) {
  std::string out;
  for (char c : s) out += std::isalnum(static_cast<unsigned char>(c)) || c == '-' ? c : '_';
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
  const int zoom_width = ctx.settings.grid_cell_width_px;
  std::string html =
      "<p>The camera image with the LiDAR scan projected through the decalibrated start "
      "T_init, the method's estimate T_est and the ground truth T_gt, points coloured by depth "
      "(red near, blue at 50 m and beyond). Every method on the same frame and the same start. "
      "Below each row, the same three enlarged on the spot where misalignment shows best (LiDAR "
      "depth edges on image edges: a pole, a car edge). Click an image for the full size.</p>\n";
  std::vector<std::string> failures;
  std::size_t done = 0;
  const std::size_t total = m.runs.size() * m.domains.size();
  for (const ResultsFolder* run : m.runs) {
    for (const std::string& domain : m.domains) {
      Input input;
      const auto records = pick_input(m, run->label, domain, input);
      if (records.empty()) continue;
      std::vector<std::string> methods;
      for (const std::string& method : m.methods)
        if (records.count(method)) methods.push_back(method);
      if (methods.size() > static_cast<std::size_t>(ctx.settings.max_grid_methods))
        methods.resize(static_cast<std::size_t>(ctx.settings.max_grid_methods));
      html += fmt::format(
          "<h3>{} data{}: {} frame {}, {} start, trial {}</h3>\n",
          domain == "sim" ? "Synthetic" : domain == "real" ? "Real KITTI" : domain,
          m.multi_run() ? " (" + run->label + ")" : std::string(), html_escape(input.dataset),
          input.frame_index, html_escape(input.range), input.trial);
      try {
        const Frame& frame = loaders.at(run->label).load(input.dataset, input.frame_index);
        const json& any = *records.begin()->second;
        const SE3 T_gt = transform_from_json(any.at("T_gt"));
        const cv::Rect crop = find_edge_crop(
            frame, T_gt,
            cv::Size(std::max(120, frame.image.cols / 5), std::max(60, frame.image.rows / 3)));
        html += "<div class=\"gridwrap\"><table class=\"grid\"><thead><tr><th></th>"
                "<th>Decalibrated <span class=\"sub\">T_init</span></th>"
                "<th>Predicted <span class=\"sub\">T_est</span></th>"
                "<th>Ground truth <span class=\"sub\">T_gt</span></th></tr></thead><tbody>\n";
        for (const std::string& method : methods) {
          const json& j = *records.at(method);
          const std::string stem = file_stem(run->label + "_" + domain + "_" + method);
          const SE3 poses[3] = {transform_from_json(j.at("T_init")),
                                transform_from_json(j.at("T_est")), T_gt};
          const char* names[3] = {"init", "est", "gt"};
          const std::string captions[3] = {
              err_text(j, "init_rot_err_deg", "init_trans_err_cm"),
              j.value("ok", true) ? err_text(j, "rot_err_deg", "trans_err_cm")
                                  : "failed: " + json_string(j, "failure_reason"),
              "ground truth"};
          std::string full_row = fmt::format(
              "<tr><th class=\"rowh\" rowspan=\"2\">{}</th>", html_escape(m.label(method, run->label)));
          std::string zoom_row = "<tr class=\"zoom\">";
          for (int k = 0; k < 3; ++k) {
            const std::string file = fmt::format("overlays/{}_{}.jpg", stem, names[k]);
            const std::string zoom = fmt::format("overlays/{}_{}_zoom.jpg", stem, names[k]);
            write_image_atomic(ctx.result.html.parent_path() / file,
                               draw_projection(frame, poses[k], style));
            write_image_atomic(ctx.result.html.parent_path() / zoom,
                               draw_crop(frame, poses[k], crop, zoom_width, style));
            ctx.result.overlay_images.push_back(ctx.result.html.parent_path() / file);
            ctx.result.overlay_images.push_back(ctx.result.html.parent_path() / zoom);
            full_row += fmt::format(
                "<td><a href=\"{0}\"><img src=\"{0}\" alt=\"{1}\" loading=\"eager\"></a>"
                "<div class=\"cap\">{1}</div></td>",
                file, html_escape(captions[k]));
            zoom_row += fmt::format(
                "<td><a href=\"{0}\"><img src=\"{0}\" alt=\"zoom: {1}\" loading=\"eager\"></a></td>",
                zoom, html_escape(captions[k]));
          }
          html += full_row + "</tr>\n" + zoom_row + "</tr>\n";
        }
        html += "</tbody></table></div>\n";
        html += fmt::format(
            "<p class=\"caption\">Zoomed crop: {}x{} pixels at ({}, {}) of the full image.</p>\n",
            crop.width, crop.height, crop.x, crop.y);
      } catch (const std::exception& e) {
        failures.push_back(fmt::format("{} {}: {}", run->label, domain, e.what()));
        html += "<p class=\"note\">This frame could not be drawn: " + html_escape(e.what()) +
                "</p>\n";
      }
      if (progress) progress(++done, total, "visual grid");
    }
  }
  for (const std::string& f : failures) ctx.result.warnings.push_back("visual grid: " + f);
  return html;
}

}  // namespace calibench::reports
