#pragma once
// The inverse depth a new feature should start at, read from the map the filter already holds.
//
// A monocular map has no metric unit: its unit is whatever the start fixed. A fixed prior
// ρ0 = 1 per unit therefore says something different in every scene and every submap, and it
// is not harmless: on the synthetic loops (scenes 2.5–4.5 m away, about 1.2 units per metre)
// the first submap's export, which keeps its features' priors, was 13–2 000× more confident
// than its errors against the truth (docs/findings.md). A prior taken from the depths the map
// already knows is in the map's own unit, so it means the same thing in every scene.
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
