#pragma once
// `srslam run`: Source → Tracker (SubmapBuilder) → SubmapStore (OUT/submaps) → GlobalMapper →
// outputs (docs/architecture.md).
#include <string>
#include <vector>

#include "apps/pipeline/run_fault_options.hpp"

namespace srslam {

struct RunOptions {
  std::string input_dir;    // an on-disk dataset, or a video / image folder / TUM / EuRoC layout
  std::string calib_path;   // video inputs: overrides the layout's calibration
  double fps = 0;           // video inputs: > 0 replaces the container's rate and timestamps
  bool rescale_calib = false;  // video inputs: scale a calibration of another size to the frames
  std::vector<std::string> frame_faults;  // video inputs: injected faults, "KIND:FIRST:COUNT" (datasets/frame_faults.hpp)
  std::string out_dir;
  std::string gt_path;      // optional; else the dataset's own groundtruth.txt is the truth
  std::string config_path;  // optional YAML of tunables
  bool deterministic = false;     // the global layer inline, thread counts fixed
  bool no_loop_closure = false;
  bool single_map = false;        // one unbounded SRUKF map, no submaps (comparison)
  long max_frames = 0;            // 0: all
  bool progress = true;           // drawn only when stderr is a terminal
  bool resume = false;            // continue the interrupted run in out_dir (run_command reads its run.json)
  std::string viz_path;           // video inputs: the annotated video (.mp4); not part of a resume
  bool live = false;              // video inputs: a live window when a display exists
  RunFaultOptions faults;         // test hooks: faults injected on purpose (none by default)
};

// Writes every output (docs/architecture.md, "Outputs"); returns 0. Throws InputError for bad
// input; a run that stops early leaves summary.json with "completed": false (and, when it can
// still be written, "error": the message and the frames processed so far).
int run_slam(const RunOptions& options);

}  // namespace srslam
