#pragma once
// The report's inline stylesheet (no external fonts or files).
#include <string>

namespace calibench::reports {

inline std::string report_css() {
  return R"CSS(
:root { --ink: #1d2330; --muted: #5b6475; --line: #dfe3ea; --accent: #0072B2; --bg: #ffffff; --soft: #f5f7fa; }
* { box-sizing: border-box; }
body { margin: 0; font: 14px/1.45 -apple-system, "Segoe UI", "DejaVu Sans", Helvetica, Arial, sans-serif;
       color: var(--ink); background: var(--bg); }
header { padding: 22px 36px 8px; border-bottom: 3px solid var(--accent); background: linear-gradient(#f7f9fc, #fff); }
h1 { margin: 0 0 4px; font-size: 26px; letter-spacing: -0.3px; }
h2 { font-size: 20px; margin: 34px 0 10px; padding-bottom: 4px; border-bottom: 1px solid var(--line); }
h3 { font-size: 15px; margin: 22px 0 6px; color: #2b3445; }
main { padding: 0 36px 40px; max-width: 1500px; }
.runs, .lede { margin: 2px 0; color: var(--muted); }
.lede { color: var(--ink); font-size: 15px; }
nav ol { display: flex; flex-wrap: wrap; gap: 4px 18px; padding: 0; margin: 10px 0 6px; list-style: none; }
nav a { color: var(--accent); text-decoration: none; font-weight: 600; }
.partial-tag { background: #c0392b; color: #fff; font-size: 14px; padding: 2px 8px; border-radius: 4px; vertical-align: middle; }
.partial { border: 2px solid #c0392b; background: #fdf0ee; padding: 8px 14px; margin: 10px 0; border-radius: 6px; }
.partial ul { margin: 4px 0 0 18px; padding: 0; }
.metrics, .notes { border: 1px solid #c9d3e0; background: #f4f7fb; padding: 6px 12px; margin: 8px 0; border-radius: 6px; font-size: 13px; }
.notes ul { margin: 4px 0 0 18px; padding: 0; }
.tablewrap { overflow-x: auto; }
table.data { border-collapse: collapse; font-size: 12.5px; margin: 4px 0; }
table.data th, table.data td { padding: 4px 8px; border-bottom: 1px solid var(--line); text-align: left; white-space: nowrap; }
table.data thead th { background: var(--soft); border-bottom: 2px solid #c9ced8; font-weight: 600; }
table.data thead th.grp { text-align: center; border-left: 2px solid #fff; color: var(--accent); }
table.data tbody tr:nth-child(even) { background: #fafbfd; }
table.data td.num { text-align: right; font-variant-numeric: tabular-nums; }
table.data td.litnum { color: #6b4e16; }
table.data td.lit { color: #6b4e16; white-space: normal; min-width: 200px; font-size: 12px; }
table.data td.sig { font-weight: 700; color: #b03a2e; }
.ci { color: var(--muted); font-size: 10.5px; display: block; line-height: 1.1; }
.caption, figcaption { color: var(--muted); font-size: 12.5px; max-width: 1100px; margin: 4px 0 8px; }
.files { color: var(--muted); font-size: 11.5px; margin: 0 0 6px; }
.files a { color: var(--muted); }
.note { color: #7a5d00; background: #fff8e1; padding: 6px 10px; border-radius: 4px; }
.figrow { display: flex; flex-wrap: wrap; gap: 14px 22px; }
.figrow figure { flex: 1 1 560px; max-width: 720px; }
.figrow figure.wide { max-width: 100%; flex-basis: 100%; }
figure { margin: 6px 0; max-width: 100%; }
figure img { max-width: 100%; height: auto; border: 1px solid var(--line); border-radius: 4px; }
.gridwrap { overflow-x: auto; }
table.grid { border-collapse: separate; border-spacing: 4px; }
table.grid th { font-weight: 600; font-size: 12.5px; text-align: center; vertical-align: bottom; }
table.grid th.rowh { text-align: right; padding-right: 6px; vertical-align: middle; white-space: nowrap; }
table.grid td { vertical-align: top; text-align: center; }
table.grid img { width: 100%; max-width: 620px; min-width: 200px; display: block; border-radius: 3px; }
table.grid td.missing { color: var(--muted); background: var(--soft); min-width: 200px; }
.cap { font-size: 11.5px; color: var(--muted); }
.sub { font-weight: 400; color: var(--muted); font-size: 11px; }
.sources ol { font-size: 12px; color: var(--muted); padding-left: 18px; list-style: none; }
pre { background: var(--soft); padding: 10px; font-size: 12px; overflow-x: auto; max-height: 420px; }
details { margin: 6px 0; }
details.more { border: 1px solid var(--line); border-radius: 6px; padding: 4px 12px; margin: 8px 0; }
details.more > summary { cursor: pointer; font-weight: 600; font-size: 15px; padding: 4px 0; color: #2b3445; }
section#answer h2 { margin-top: 14px; }
.headwrap { max-width: 100%; }
table.headline { border-collapse: collapse; width: 100%; table-layout: fixed; font-size: 12.5px; margin: 2px 0 4px; }
table.headline th, table.headline td { border: 1px solid #e3e7ee; padding: 3px 5px; vertical-align: top; }
table.headline thead th { background: var(--soft); font-weight: 600; text-align: center; }
table.headline thead th.rg { color: var(--accent); }
table.headline thead th.dom { font-weight: 500; font-size: 11.5px; }
table.headline th.method { text-align: left; white-space: nowrap; overflow: hidden; text-overflow: ellipsis; }
table.headline td.lit { color: #6b4e16; }
table.headline td.lit .v { white-space: normal; }
table.headline td.cell { text-align: right; font-variant-numeric: tabular-nums; }
table.headline .v { font-weight: 600; font-size: 13px; white-space: nowrap; }
table.headline .s { color: #4a5366; font-size: 10px; line-height: 1.25; white-space: nowrap; overflow: hidden; text-overflow: ellipsis; }
table.headline col.c-method { width: 10%; }
table.headline col.c-lit { width: 9.5%; }
ul.defs { font-size: 13px; }
footer { color: var(--muted); font-size: 12px; padding: 14px 36px 30px; border-top: 1px solid var(--line); }
)CSS";
}

}  // namespace calibench::reports
