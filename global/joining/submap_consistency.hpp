#pragma once
// Is a closed submap's exported information honest? Its export is a Gaussian likelihood over
// [features | end pose | velocities] in the submap's own base frame; against the truth in that
// frame the whitened residual |R·e + b|² must be χ²-distributed with one degree of freedom per
// row, less the gauge. A monocular submap's likelihood leaves its scale free (the inherited prior
// that fixed it is subtracted), so the truth is compared at the scale that fits best, and that
// scale is one degree of freedom fewer. The velocities enter when their truth is given (a
// derivative of the ground-truth path); without features they are what ties the end pose to the
// base, since this submap's own pixels start one frame after it.
#include <map>
#include <optional>

#include <Eigen/Core>

#include "common/se3.hpp"
#include "common/submap.hpp"

namespace srslam {

struct SubmapConsistency {
  long submap = 0;
  double chi2 = 0;     // |R·e + b|² at the best-fitting scale
  long dof = 0;        // rows of the factor compared, less the scale
  bool inside = false;  // within the two-sided 95 % χ² bounds of dof
  double scale = 1;    // the truth's scale in the submap's units
  bool with_features = false;  // features compared (else the end pose alone)
};

// The truth of one submap: its base and end camera poses in the world (camera → world); when
// known, the world positions of landmarks by id, and the camera's velocities in its own frame
// [v (m/s) | ω (rad/s)] at the close and at the start (the base), which the motion model
// carries from one submap to the next.
struct SubmapTruth {
  SE3 T_W_B, T_W_C_end;
  const std::map<long, Eigen::Vector3d>* points_world = nullptr;
  std::optional<Eigen::Matrix<double, 6, 1>> end_velocity, start_velocity;
};

// With points, every exported feature must have one; otherwise only the end pose (and the
// velocities) are compared, the features marginalised. A velocity the record exports is
// compared when its truth is given, else marginalised. false when the record has no usable
// information on what is compared.
bool submap_consistency(const Submap& s, const SubmapTruth& truth, SubmapConsistency* out);

}  // namespace srslam
