#pragma once
// A closed submap's record exported as one factor of the joining problem: the square-root
// information R (common/submap.hpp) over [features | end pose | end velocity? | start
// velocity?], with the columns that no partner in the problem shares marginalised out in
// square-root form. The pose graph's edge weighting (global/mapper/edge_information.hpp) uses the
// same marginal over [features | end pose].
#include <vector>

#include <Eigen/Core>

#include "common/submap.hpp"

namespace srslam {

// The feature-only square-root information of a record's factor R over [features | end pose]
// (3m + 6 columns): an upper factor M (rows ≤ 3m) with MᵀM the Schur complement
// Λ_ff − Λ_fp·Λ_pp⁺·Λ_pf of Λ = RᵀR. Computed in square-root form, never forming Λ: a
// column-pivoted QR of the pose columns, Q = [Q₁ Q₂] with Q₁ spanning them, leaves Q₂ᵀ·R_f,
// whose Gram matrix is that complement (min over δp of |R_p·δp + R_f·δf|² = |Q₂ᵀR_f·δf|²), then a
// QR makes it upper. A singular pose block (rank < 6) is handled by the pivoting. Returns an
// empty matrix for a wrong shape or non-finite input.
Eigen::MatrixXd marginalise_end_pose(const Eigen::MatrixXd& sqrt_information, long num_features);

// The same for any set of columns: the upper factor over the columns with keep[c] true (in
// their order) of the Schur complement that marginalises the others. Empty for a wrong shape
// or non-finite input.
Eigen::MatrixXd marginalise_columns(const Eigen::MatrixXd& sqrt_information, const std::vector<bool>& keep);

// The factor a record contributes: its exported R with the end pose marginalised unless
// with_next, the end velocity unless end_link (which needs with_next) and the start velocity
// unless start_link. Columns: [features | end pose? | end velocity? | start velocity?]. With all
// three false it is [features | end pose]'s marginal over the features; with_next only, the
// [features | end pose] marginal the pose graph uses. Empty for a record of the wrong shape.
// *offset (if given) gets the record's sqrt_information_offset carried through the same
// marginalisation, one per row of the result.
Eigen::MatrixXd joining_factor(const Submap& submap, bool with_next, bool end_link, bool start_link,
                               Eigen::VectorXd* offset = nullptr);

}  // namespace srslam
