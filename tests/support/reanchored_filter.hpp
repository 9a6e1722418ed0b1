#pragma once
// The joining tests' oracle: one filter in the coordinates the submaps use. It re-expresses the
// builder's whole state in the current camera's frame by the hand-off's change of frame (every
// feature, not only the visible ones) and keeps the camera's pose in the old frame as two static
// entries no measurement touches: kOldCameraPositionId holds r and kOldCameraRotationId δφ, the
// rotation being R_ref·Exp(δφ). The filter, the tracker and the submap record go on (the
// record's later poses are in the new frame).
//
// Why a world-frame single filter is not the oracle: it linearises every update about a state
// that also carries the uncertainty of where the submap base is, and on the joining test's scene
// that alone moves it e^0.2–0.27 away from the same filter re-anchored, which the next submap
// matches to e^0.005 (tests/test_submap_matches_reanchored_filter.cpp).
#include <Eigen/Core>
#include <vector>

#include "local/submap/handoff.hpp"
#include "local/submap/state_blocks.hpp"
#include "local/submap/submap_builder.hpp"

namespace srslam {

// Only for a submap that inherited nothing (the first, or after a lost track): an inherited
// prior, and the start velocity's copy, are in the old base's coordinates, and the export would
// subtract them from a posterior in the new ones. Returns false, changing nothing, for any
// other. *R_ref gets the old rotation reference.
inline bool reanchor_at_camera(SubmapBuilder& b, Eigen::Matrix3d* R_ref) {
  if (b.inherited_anything()) return false;
  std::vector<long> all;
  for (const MapEntry& e : b.filter_state().layout.entries)
    if (is_feature(e.id)) all.push_back(e.id);
  *R_ref = b.filter_state().R_E;
  FilterState x0;
  Eigen::MatrixXd P0;
  change_of_frame(b.filter(), all, true, &x0, &P0);
  b.restart_filter(x0, P0);
  return true;
}

}  // namespace srslam
