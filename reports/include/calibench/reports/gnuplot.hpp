#pragma once
// A small adapter around the gnuplot executable: calibench draws no plots itself. A figure is
// a gnuplot script file plus its data files; run_gnuplot() runs `gnuplot SCRIPT` in the
// script's folder as a subprocess, waits for it with a timeout, and throws calibench::Error
// with gnuplot's own error output when it fails. Nothing is printed.
#include <filesystem>
#include <string>

namespace calibench::reports {

namespace fs = std::filesystem;

struct GnuplotSettings {
  std::string executable = "gnuplot";  ///< looked up on PATH unless it contains a '/'
  double timeout_s = 120.0;            ///< the subprocess is killed after this (seconds)
};

/// Runs gnuplot on `script` with the script's folder as working directory. Throws Error
/// naming the script and quoting gnuplot's stderr on a non-zero exit, a crash or a timeout.
void run_gnuplot(const fs::path& script, const GnuplotSettings& settings = {});

/// True when the executable can be started and knows the pngcairo and svg terminals.
bool gnuplot_available(const GnuplotSettings& settings = {});

/// Quote a string as a gnuplot single-quoted literal ('' escapes a quote).
std::string gnuplot_quote(const std::string& text);

}  // namespace calibench::reports
