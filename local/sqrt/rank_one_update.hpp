#pragma once
// Rank-one modifications of an upper triangular square-root factor (docs/algorithm.md §1:
// P = SᵀS, S upper, rows are square-root directions).
//
// Every routine skips the leading zero entries of v: rows before the first non-zero of v are
// not read or written, so a v that is non-zero only in its last c entries costs O(c²) (the
// structured predict of §3 relies on this). Rows whose entry of v is zero when reached are
// left untouched too, since their rotation is the identity.
//
// v is consumed as workspace. Shapes are the caller's contract (S square, v of S's size);
// a mismatch throws std::invalid_argument.
#include <Eigen/Core>

#include "local/sqrt/factor_status.hpp"

namespace srslam {

// SᵀS ← SᵀS + vvᵀ by Givens rotations. Every rotated row ends with a positive diagonal.
void update_rank1(Eigen::Ref<Eigen::MatrixXd> S, Eigen::Ref<Eigen::VectorXd> v);

// A v entry at an exactly zero row of S up to this fraction of ‖v‖ is taken as rounding.
constexpr double kZeroRowRoundingRelTol = 1e-10;

// SᵀS ← SᵀS − vvᵀ by mixed hyperbolic rotations (the stable form of Bojanczyk, Brent, Van
// Dooren and de Hoog). Needs positive diagonals on the rows it reaches. Returns failure(j) at
// the first row j whose pivot would be ≤ 0 or non-finite (or whose diagonal already is); S is
// then partly modified and its content unspecified, so callers that recover keep a copy.
FactorStatus downdate_rank1(Eigen::Ref<Eigen::MatrixXd> S, Eigen::Ref<Eigen::VectorXd> v);

// SᵀS ← SᵀS + weight·vvᵀ. v is scaled by √|weight| and then updated or downdated by the sign;
// the weight is not applied a second time (the bug of public SR-UKF code, §2). A non-finite
// weight returns failure(0) without touching S; a zero weight is a no-op.
FactorStatus update_weighted_rank1(Eigen::Ref<Eigen::MatrixXd> S, Eigen::Ref<Eigen::VectorXd> v,
                                   double weight);

// downdate_rank1 on a rank-deficient factor whose rows [active_rows, n) are exactly zero
// (inverse-depth initialisation, §5: Higham's semidefinite stopping rule). Only the active rows
// are rotated. The downdate is representable only if what is left of v in the trailing
// entries vanishes; a leftover norm above kSemidefiniteLeftoverRelTol·‖v_initial‖ returns
// failure(active_rows). The trailing rows are not touched.
constexpr double kSemidefiniteLeftoverRelTol = 1e-8;
FactorStatus downdate_rank1_semidefinite(Eigen::Ref<Eigen::MatrixXd> S, Eigen::Ref<Eigen::VectorXd> v,
                                         Eigen::Index active_rows);

}  // namespace srslam
