#pragma once
// The inverse depth a new feature should start at, read from what is known of the scene: the
// known points of a start target, and optionally the map's determined features.
//
// A fixed prior ρ0 = 1/m says nothing about the scene and is not harmless: on the synthetic
// loops (points 2.5–4.5 m away) it made the camera's first motion 4× too short, and the first
// submap's export, which keeps that start, was 13–2 000× more confident than its errors against
// the truth. The start target's depth removed that (docs/findings.md). The map's own features
// were measured too and made the open loops worse, so MapManagementOptions leaves them out.
#include <vector>

#include <Eigen/Core>

#include "local/filter/filter.hpp"

namespace srslam {

struct SceneDepthOptions {
  // An inverse-depth feature counts once σ_ρ/ρ is below this (its depth known to within a
  // factor of about 1.5 at 1σ); XYZ features always count.
  double max_relative_sigma_inverse_depth = 0.5;
  int min_features = 3;  // fewer such features: no scene depth
  bool count_map_features = true;  // false: the known points alone
};

// The median of 1/distance from the current camera, in 1/(map unit), over the map's determined
// features and the known points (metric points outside the state, in the map's frame, as a
// MonoSLAM start target gives them) that lie in front of the camera. 0 when fewer than
// min_features count (the caller keeps its prior).
double scene_inverse_depth(const Filter& filter, const std::vector<Eigen::Vector3d>& known_points = {},
                           const SceneDepthOptions& options = {});

}  // namespace srslam
