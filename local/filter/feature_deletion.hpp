#pragma once
// Deleting features is marginalising them (docs/algorithm.md §5): their rows of the mean and their
// rows and columns of the covariance go; what remains is the exact marginal. Later entries
// move up in the state (their offsets shift), every entry keeps its id.
//
// Both forms are transactional: on failure the state and covariance are untouched.
#include <Eigen/Core>
#include <vector>

#include "local/models/feature_status.hpp"
#include "local/filter/filter.hpp"

namespace srslam {

// Factor form (SRUKF). The columns of each deleted entry are dropped from S; the rows at and
// after it then have one extra row per dropped column above an upper triangle, which Givens
// rotations fold back in (a rank-one update each): O(d·(N − offset)²) per entry of dimension
// d, never a dense QR of the trailing block. The result is canonical: positive pivots, and an
// exactly zero row where the marginal has a zero pivot.
FeatureStatus delete_features_factor(const std::vector<long>& ids, FilterState* state, Eigen::MatrixXd* S);

// Dense form (EKF, UKF): drop the rows and columns. The kept indices stay in order, so a P of
// which only the lower triangle is valid (the EKF's) keeps a valid lower triangle.
FeatureStatus delete_features_dense(const std::vector<long>& ids, FilterState* state, Eigen::MatrixXd* P);

// The factor operation on its own: S's columns [offset, offset + dim) marginalised out.
// offset and dim must lie inside S (the caller's contract; std::invalid_argument otherwise).
void marginalise_factor_columns(Eigen::MatrixXd* S, Eigen::Index offset, Eigen::Index dim);

}  // namespace srslam
