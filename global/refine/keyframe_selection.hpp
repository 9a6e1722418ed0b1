#pragma once
// Which frames of a submap the offline bundle adjustment (srslam refine) keeps: the frames
// where the view has changed enough to add parallax, and at least one every so many frames, so
// that a long submap gets as many keyframes as its motion needs and a still camera few.
#include <cstddef>
#include <vector>

#include "common/submap.hpp"

namespace srslam {

struct KeyframeOptions {
  // A frame becomes a keyframe when the median pixel displacement of the features it shares with
  // the last keyframe reaches this, or when it keeps fewer than min_shared_fraction of them.
  double min_parallax_px = 20.0;
  double min_shared_fraction = 0.6;
  int max_frames_between = 20;  // and at the latest this many frames after the last one
  int min_observations = 6;     // a frame with fewer measured features is never a keyframe
};

// Indices into the submap's frames (frame_observations order), ascending. The first frame with
// enough observations is one; so is the last such frame, which links to the next submap.
std::vector<std::size_t> select_keyframes(const Submap& submap, const KeyframeOptions& options);

}  // namespace srslam
