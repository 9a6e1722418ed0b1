#include "apps/plots/gnuplot.hpp"

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "common/error.hpp"

namespace srslam {

namespace {

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

}  // namespace

void write_plot_png(const std::string& path, const std::vector<PlotSeries>& series, const PlotOptions& o) {
  namespace fs = std::filesystem;
  // The system's temporary folder (TMPDIR where set), not a fixed one.
  std::string dir_template = (fs::temp_directory_path() / "srslam_plot_XXXXXX").string();
  if (!::mkdtemp(dir_template.data())) throw InputError(path + ": cannot create a temporary folder for the plot");
  const fs::path dir(dir_template);
  const std::string tmp_png = path + ".tmp.png";
  std::ofstream script(dir / "plot.gp");
  script << "set terminal pngcairo size " << o.width_px << "," << o.height_px << " noenhanced\n"
         << "set output " << quoted(tmp_png) << "\n"
         << "set title " << quoted(o.title) << "\nset xlabel " << quoted(o.x_label) << "\nset ylabel "
         << quoted(o.y_label) << "\nset grid\nset key left top\n";
  if (o.log_x) script << "set logscale x\n";
  if (o.equal_axes) script << "set size ratio -1\n";
  if (o.log_y) script << "set logscale y\n";
  for (double y : o.horizontal_lines_y) {
    script << "set arrow from graph 0, first " << y << " to graph 1, first " << y << " nohead dt 2 lc rgb 'gray40'\n";
  }
  script << "plot ";
  for (size_t i = 0; i < series.size(); ++i) {
    const fs::path data = dir / ("s" + std::to_string(i) + ".dat");
    std::ofstream out(data);
    // A non-finite point is a break: gnuplot starts a new line segment after a blank line.
    for (const auto& [x, y] : series[i].points) {
      if (std::isfinite(x) && std::isfinite(y)) {
        out << x << " " << y << "\n";
      } else {
        out << "\n";
      }
    }
    script << (i ? ", " : "") << quoted(data.string()) << " using 1:2 with " << series[i].style << " title "
           << quoted(series[i].title);
  }
  script << "\n";
  script.close();
  const std::string cmd = "gnuplot " + quoted((dir / "plot.gp").string()) + " 2> " + quoted((dir / "err.txt").string());
  const int status = std::system(cmd.c_str());
  std::string err;
  {
    std::ifstream e(dir / "err.txt");
    std::getline(e, err);
  }
  fs::remove_all(dir);
  if (status != 0 || !fs::exists(tmp_png)) {
    std::remove(tmp_png.c_str());
    throw InputError(path + ": gnuplot failed" + (err.empty() ? std::string(" (is gnuplot installed?)") : ": " + err));
  }
  if (std::rename(tmp_png.c_str(), path.c_str()) != 0) throw InputError(path + ": cannot write the plot");
}

}  // namespace srslam
