#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "common/calibration_io.hpp"
#include "common/error.hpp"
#include "datasets/image_sequence_source.hpp"
#include "datasets/layout_sources.hpp"

namespace srslam {

namespace fs = std::filesystem;

std::unique_ptr<FrameSource> open_tum_folder(const std::string& dir,
                                             const FrameSourceOptions& options) {
  SourceInfo info;
  info.kind = SourceKind::tum;
  info.path = dir;
  info.timestamps = TimestampOrigin::listing;
  const std::string listing = (fs::path(dir) / "rgb.txt").string();
  std::ifstream in(listing);
  if (!in) throw InputError(listing + ": cannot open");

  std::vector<ImageEntry> entries;
  std::string line;
  long line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    std::istringstream fields(line);
    std::string stamp, file, extra;
    if (!(fields >> stamp)) continue;  // blank or comment
    const std::string at = where(listing, line_number);
    if (!(fields >> file) || (fields >> extra)) {
      throw InputError(at + ": expected 'timestamp filename'");
    }
    char* end = nullptr;
    const double t = std::strtod(stamp.c_str(), &end);
    if (end == stamp.c_str() || *end != '\0' || !std::isfinite(t)) {
      throw InputError(at + ": timestamp '" + stamp + "' is not a finite number");
    }
    if (!entries.empty() && !(t > entries.back().timestamp_s)) {
      throw InputError(at + ": timestamp " + stamp + " does not increase");
    }
    const std::string image = (fs::path(dir) / file).string();
    // Checked now, not at decode time, so a broken listing fails before any processing.
    if (!fs::is_regular_file(image)) throw InputError(at + ": image '" + file + "' not found");
    entries.push_back({image, t, at});
  }
  if (entries.empty()) throw InputError(listing + ": lists no images");

  const std::string groundtruth = (fs::path(dir) / "groundtruth.txt").string();
  if (fs::is_regular_file(groundtruth)) {
    info.groundtruth_path = groundtruth;
    info.groundtruth_format = GroundTruthFormat::tum;
  }
  // TUM ships intrinsics on its web page, not in the folder; a calib.yaml placed there is used.
  const std::string calib = (fs::path(dir) / "calib.yaml").string();
  if (fs::is_regular_file(calib)) {
    info.calibration = read_calibration(calib);
    info.calibration_path = calib;
  }
  info.fps = options.fps > 0 ? options.fps : (info.calibration ? info.calibration->fps : 30.0);
  return open_image_sequence(std::move(entries), std::move(info), options.rescale_calibration);
}

}  // namespace srslam
