#pragma once
// Factors of symmetric matrices through their eigen-decomposition, for the places where a
// covariance or an information matrix may be singular or nearly so (a submap's export, the
// hand-off's change of frame) and a Cholesky factor would fail or lose the null directions.
#include <Eigen/Core>

namespace srslam {

// P⁺ over the eigen-directions whose eigenvalue exceeds relative_floor · max|λ|; the others
// (null or numerically meaningless) get zero.
Eigen::MatrixXd floored_pseudo_inverse(const Eigen::MatrixXd& P, double relative_floor);

// S with S·Sᵀ = P for a symmetric positive semidefinite P: V·diag(√max(λ, 0)), which keeps
// exact zero directions instead of failing on them.
Eigen::MatrixXd semidefinite_square_root(const Eigen::MatrixXd& P);

}  // namespace srslam
