#pragma once
// A closed submap's information export (docs/algorithm.md §11).
// The export is the information the submap's own measurements added:
//   Λ_lik = Λ_post − Λ_prior over
//   [features (XYZ) | end pose (r, δφ) | end velocity (v, ω) | start velocity (v_s, ω_s)],
// Λ_post the posterior information of that vector and Λ_prior the information the submap was
// given at its start on what it inherited (handoff.hpp's InheritedPrior): the features that the
// previous submap exported and that are still present at the close, and the start velocity.
// The global layer makes "end velocity of i = start velocity of i + 1" one variable. A submap
// that inherited nothing (the first, or after a lost track) keeps its start prior in the export:
// it is nobody else's information. Nor is the prior of an inherited feature that the previous
// export left out (one started in its closing frame, or one it could not convert): no export
// holds it yet.
//
// Features handed off in inverse depth. Their prior is in six coordinates (θ, φ, ρ, anchor),
// the export's in three (X). One still inverse depth at the close stays so in the export's copy
// of the filter: the subtraction is made there, between two Gaussians of the filter in the same
// coordinates, and only its result, the likelihood of this submap's pixels (a function of X
// alone, so flat along the three directions that keep X), is mapped to X, linearised at the
// posterior with the anchor held. One the map manager converted during the submap has its prior
// pushed into X by the Jacobian at the posterior point, J·P·Jᵀ (the anchor's uncertainty
// included). Subtracting after a push-forward instead, for a feature whose depth is still mostly
// its prior's, measured worse than not subtracting at all (docs/findings.md).
//
// Λ_lik is only semidefinite, and prior and posterior are linearised at different points, so
// its symmetric eigen-decomposition keeps the directions above a relative threshold and counts
// the rest. The prior of an inherited feature deleted before the close marginalises with it.
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "local/filter/filter.hpp"
#include "local/submap/handoff.hpp"

namespace srslam {

// The filter as the export sees it at a close.
struct ExportCopy {
  std::unique_ptr<Filter> filter;
  std::vector<long> converted_from_inverse_depth;  // converted to XYZ for the export
  std::vector<long> unconvertible_deleted;         // could not be converted: marginalised
};

// A copy of `filter` with every inverse-depth feature converted to XYZ (deleted where it cannot
// be) and the features `leave_out` removed. With keep_inherited_inverse_depth, the inherited
// inverse-depth features whose prior is subtracted stay as they are (deleted only when they have
// no point, ρ ≤ 0): the subtraction is exact in the coordinates the prior is in.
ExportCopy export_copy(const Filter& filter, const std::vector<long>& leave_out, const InheritedPrior& prior,
                       bool keep_inherited_inverse_depth);

struct InformationExportOptions {
  // The export holds the end velocity (and the start velocity's copy when the state has it).
  // false: the velocities are marginalised and their inherited prior left in (a double count).
  bool handoff_velocity = true;
  double relative_eigen_floor = 1e-10;  // Λ_lik directions below this × λ_max are dropped
};

// R over the exported columns [features (3 each, in `ids` order) | end pose | end velocity |
// start velocity], and R·(μ_lik − μ_post) in *offset; *dropped counts the directions below the
// floor. `post` is an export_copy; start_velocity_in_state says its state holds the copy.
Eigen::MatrixXd export_sqrt_information(const Filter& post, const std::vector<long>& ids, const InheritedPrior& prior,
                                        bool start_velocity_in_state, const InformationExportOptions& options,
                                        long* dropped, Eigen::VectorXd* offset);

// The upper square root of the end pose's information as the filter has it (its marginal, the
// inherited prior included). false, leaving *R alone, when the marginal is not positive definite.
bool end_pose_sqrt_information(const Filter& post, Eigen::MatrixXd* R);

}  // namespace srslam
