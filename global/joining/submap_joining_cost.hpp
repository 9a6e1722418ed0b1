#pragma once
// One submap's residual block in the joining problem (global/joining/submap_joining.hpp): the
// record's factor (global/joining/submap_factor.hpp) applied to "estimate minus model".
//
// e, in the record's error ordering (common/submap.hpp):
//   e = [X̂_j − T_W_Bi⁻¹·X_j  (j in `features` order) | r̂ − r_h | Log(R_hᵀ·R̂)],
// whitened as R·e + b with R = sqrt_information and b = sqrt_information_offset (the
// likelihood's mean, common/submap.hpp). T⁻¹·X is the Sim3 inverse action, scale
// included: the features are in base i's own (monocular, arbitrary) units.
//
// The end pose and the scale. (R̂, r̂) = end_pose_base is the camera at the close, which is
// the next submap's base, so it is compared with T_rel = T_W_Bi⁻¹·T_W_Bnext (next = the
// submap whose previous_id is i). T_rel is a similarity (R_rel, t_rel, s_next/s_i), while the
// filter's end pose is rigid. Its parts mean: t_rel = T_W_Bi⁻¹·(origin of B_next), the next
// origin in base i's units, which is exactly what r̂ measures; R_rel = R_iᵀR_next, which is
// what R̂ measures; and s_next/s_i, the ratio of the two submaps' units, which the filter does
// not observe (its end pose says nothing about the next submap's scale). So r_h = t_rel,
// R_h = R_rel, and the relative scale is not measured by the end pose but known: the hand-off
// is a rigid change of frame, so the next submap works in this one's units and s_next/s_i = 1.
// One more row holds it, log(s_i/s_next)/σ with σ = handoff_log_scale_sigma (tiny for one
// filter's exact information; by default the pose graph's scale drift, see JoiningOptions). Leaving
// it free (format 2) let the join spend the shared landmarks on a scale the single filter never
// had (tests/test_joining_matches_single_filter.cpp: with the row, the end camera's covariance
// went from e^0.32 to e^0.094 of the single filter's, its estimate from 0.96 σ to 0.77 σ). Monocular scale drift is still
// correctable at a loop: it lives in each submap's exported information (its weak direction),
// not in the units. A link after a lost track does not exist (previous_id = −1), so a fresh
// start keeps a free scale. Note r_h depends on s_i (base i's units) but not on s_next.
//
// The hand-off velocity (the constant-velocity model's v, ω) carries information from one
// submap to the next, so it is a variable of the problem: one 6-double block per link
// i → next, u = [s_i·v | ω] in world units (camera axes), shared by submap i's end-velocity
// rows [v̂_end − u_v/s_i ; ω̂_end − u_ω] and the next submap's start-velocity rows
// [v̂_start − u_v/s_next ; ω̂_start − u_ω] (its export has had the inherited velocity prior
// subtracted, local/submap/submap_builder.hpp).
#include <ceres/cost_function.h>

#include <Eigen/Core>

#include "common/submap.hpp"

namespace srslam {

// The residual of one submap as a Ceres cost (exposed for the Jacobian tests). Parameter
// blocks in order: base i (8), the next base (8, only when with_next), the link velocity to
// the next (6, only when end_link), the link velocity from the previous (6, only when
// start_link), then one landmark (3) per feature in `features` order. sqrt_information has the
// columns of joining_factor(submap, with_next, end_link, start_link). Jacobians are analytic in the tangent and handed over in ambient form
// (J_tangent·MinusJacobian), exact because the residual ignores the quaternion's norm.
ceres::CostFunction* make_submap_joining_cost(const Submap& submap, const Eigen::MatrixXd& sqrt_information,
                                              bool with_next, bool end_link = false, bool start_link = false,
                                              double handoff_log_scale_sigma = 0.0,
                                              const Eigen::VectorXd& offset = Eigen::VectorXd());

}  // namespace srslam
