#pragma once
// PNG plots through gnuplot (Debian's gnuplot-nox, installed by scripts/setup). The data and
// the script go to a private temporary folder; the PNG is written beside the target and
// renamed over it, so a failed plot never leaves half a file.
#include <string>
#include <utility>
#include <vector>

namespace srslam {

struct PlotSeries {
  std::string title;
  std::vector<std::pair<double, double>> points;  // a non-finite point breaks the line
  std::string style = "linespoints";  // gnuplot "with" clause
};

struct PlotOptions {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;
  bool equal_axes = false;  // one metre is as long on both axes (top views)
  int width_px = 900, height_px = 600;
  std::vector<double> horizontal_lines_y;  // dashed reference levels, e.g. χ² bounds
};

// Throws InputError naming the path when gnuplot is missing or fails.
void write_plot_png(const std::string& path, const std::vector<PlotSeries>& series, const PlotOptions& options);

}  // namespace srslam
