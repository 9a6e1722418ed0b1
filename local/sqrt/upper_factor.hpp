#pragma once
// Upper square-root factors in canonical form (docs/algorithm.md §5): positive pivots on the
// diagonal, and a row whose pivot is zero is exactly zero. That makes the factor of a
// semidefinite covariance unique, the same from a QR of deviations (SRUKF) as from a
// semidefinite Cholesky of the covariance (UKF), which the UKF ≡ SRUKF identity needs:
// Householder alone leaves up to 5 % of ‖S‖ in zero-pivot rows, a valid but different root
// that moves the next sigma points.
#include <Eigen/Core>

#include "local/sqrt/factor_status.hpp"

namespace srslam {

// Zero-pivot threshold of the QR path, relative to the largest |R_jj|. Householder puts
// rounding of order √m·ε·‖B‖ (≤ 5e-15 relative measured, §5) in the pivot of a dependent
// column; 1e-13 sits well above that and far below any pivot a double-precision filter can
// resolve (a pivot of 1e-13 is a 1e-26 variance ratio).
constexpr double kZeroPivotRelTol = 1e-13;

// Makes an upper factor canonical in place without changing RᵀR beyond rounding: rows with a
// negative pivot change sign; top-down, a row with |R_kk| ≤ rel_tol·max|R_jj| has its entries
// right of the diagonal rotated into the rows below it (a rank-one update of the trailing
// block, which preserves RᵀR) and is then set exactly to zero. The dropped pivot itself is
// below the threshold. Rows that receive a residue get positive pivots from the rotation.
void canonicalize_upper_factor(Eigen::Ref<Eigen::MatrixXd> R, double rel_tol = kZeroPivotRelTol);

// The canonical n×n upper R with RᵀR = BᵀB, for B m×n with any m (Householder QR; when m < n
// the missing rows are zero). Cost O(m·n²) plus O(n²) per zero pivot not in the last rows.
Eigen::MatrixXd qr_upper_factor(const Eigen::Ref<const Eigen::MatrixXd>& B, double rel_tol = kZeroPivotRelTol);

// Upper S with SᵀS = P for a symmetric positive semidefinite P, reading P's lower triangle
// only (as Eigen::LLT does, so for a positive definite P the result is LLT's Lᵀ to rounding).
// Blocked right-looking Cholesky: unblocked panels of ~n/8 columns, then a symmetric rank-k
// (SYRK) update of the trailing block, O(n³/3) flops, mostly level 3.
//
// Pivots are the diagonal of the running Schur complement and are compared with
// tol = rel_tol·max(diag P, 0): a pivot in [−tol, tol] gives an exactly zero row (Higham's
// semidefinite Cholesky without pivoting: the rest of the Schur complement is left as is,
// its entries in that row being rounding), a pivot < −tol or non-finite returns failure(k)
// and leaves *S unspecified. Note the scale: tol is on a variance, so rows of S are resolved
// only down to about √rel_tol·max|S| ≈ 3e-7·max|S|, coarser than the QR path.
// P must be square and S non-null, otherwise std::invalid_argument.
FactorStatus cholesky_upper_semidefinite(const Eigen::Ref<const Eigen::MatrixXd>& P, Eigen::MatrixXd* S,
                                         double rel_tol = 1e-13);

}  // namespace srslam
