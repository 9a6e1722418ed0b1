#pragma once
// OUT/frame_times.csv: one row per frame, to see whether and why the time per frame grows along
// a run (the state size, the features in view, the global layer's work done inline).
#include <string>

#include "common/submap.hpp"
#include <vector>

namespace srslam {

struct FrameTime {
  long frame = 0;
  double ms = 0;              // the whole frame, inline global work included
  long state_size = 0;        // the filter's state dimension after the frame
  long visible_features = 0;  // features predicted inside the image (searched for)
  long submap = 0;            // the submap the frame went to
  double global_ms = 0;       // the global layer's work done inline in this frame (0: none)
};

std::vector<double> frame_ms(const std::vector<FrameTime>& times);

// The submap a frame went to: one of those its processing closed, if it covers the frame (a
// submap closes after its last frame), else the one now open.
long submap_of_frame(long frame, const std::vector<Submap>& closed, long current_submap);

// Atomic, like every output.
void write_frame_times_csv(const std::string& path, const std::vector<FrameTime>& times);

}  // namespace srslam
