#pragma once
// `srslam run --map RUN_DIR --localise --input VIDEO --out OUT`: a new video tracked in a saved
// map's frame (local/frontend/map_localiser.hpp). The saved run is only read.
#include <string>

namespace srslam {

struct LocaliseOptions {
  std::string map_dir;     // a completed srslam run (video input), read only
  std::string input;       // video file, image folder, TUM or EuRoC layout
  std::string calib_path;  // default: the input's own
  double fps = 0;          // > 0 replaces the container's rate
  std::string out_dir;
  std::string gt_path;     // optional; else the input's own ground truth, if any
  long max_frames = 0;     // 0: all
  bool progress = true;
  // A map feature is used only when its submap saw it from directions this far apart.
  double min_parallax_deg = 2.0;
};

// OUT/trajectory.txt (the localised frames only, in the map's world frame, timestamps from the
// video's first frame) and OUT/summary.json (frames_localised always). Returns 0.
int run_localise(const LocaliseOptions& options);

}  // namespace srslam
