#include "local/upper_factor.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Householder>
#include <Eigen/QR>

#include "local/rank_one_update.hpp"

namespace srslam {

using Eigen::Index;
using Eigen::MatrixXd;

void canonicalize_upper_factor(Eigen::Ref<Eigen::MatrixXd> R, double rel_tol) {
  const Index n = R.rows();
  if (R.cols() != n) {
    throw std::invalid_argument("canonicalize_upper_factor: R must be square (is " + std::to_string(n) + "x" +
                                std::to_string(R.cols()) + ")");
  }
  if (n == 0) return;
  for (Index k = 0; k < n; ++k) {
    if (R(k, k) < 0.0) R.row(k).tail(n - k) *= -1.0;
  }
  // Pivots only grow under the rank-one updates below, so the threshold from the initial
  // pivots is never too small for the rows it is applied to.
  const double tol = rel_tol * R.diagonal().maxCoeff();
  Eigen::VectorXd residue(n);
  for (Index k = 0; k < n; ++k) {
    if (!(R(k, k) <= tol)) continue;
    const Index rest = n - k - 1;
    if (rest > 0) {
      auto residue_k = residue.head(rest);
      residue_k = R.row(k).tail(rest).transpose();
      update_rank1(R.bottomRightCorner(rest, rest), residue_k);
    }
    R.row(k).tail(n - k).setZero();
  }
}

MatrixXd qr_upper_factor(const Eigen::Ref<const Eigen::MatrixXd>& B, double rel_tol) {
  const Index m = B.rows();
  const Index n = B.cols();
  MatrixXd R = MatrixXd::Zero(n, n);
  if (m > 0 && n > 0) {
    const Eigen::HouseholderQR<MatrixXd> qr(B);
    const Index k = std::min(m, n);
    R.topRows(k) = qr.matrixQR().topRows(k).triangularView<Eigen::Upper>();
  }
  canonicalize_upper_factor(R, rel_tol);
  return R;
}

FactorStatus cholesky_upper_semidefinite(const Eigen::Ref<const Eigen::MatrixXd>& P, Eigen::MatrixXd* S,
                                         double rel_tol) {
  if (S == nullptr) throw std::invalid_argument("cholesky_upper_semidefinite: S is null");
  const Index n = P.rows();
  if (P.cols() != n) {
    throw std::invalid_argument("cholesky_upper_semidefinite: P must be square (is " + std::to_string(n) + "x" +
                                std::to_string(P.cols()) + ")");
  }
  MatrixXd& U = *S;
  // The upper triangle of Pᵀ is P's lower triangle; only the upper triangle of U is read below.
  U = P.transpose();
  if (n == 0) return FactorStatus::success();
  const double tol = rel_tol * std::max(0.0, P.diagonal().maxCoeff());

  for (Index k0 = 0; k0 < n; k0 += kCholeskyPanel) {
    const Index k1 = std::min(n, k0 + kCholeskyPanel);
    // Inside the panel, rank-one Schur updates reach only the panel's own rows; the trailing
    // rows wait for one SYRK. The update writes the full rectangle, so entries left of the
    // diagonal in panel rows become scratch; they are never read and are zeroed at the end.
    for (Index k = k0; k < k1; ++k) {
      const double d = U(k, k);
      if (!std::isfinite(d) || d < -tol) return FactorStatus::failure(k);
      if (d <= tol) {
        U.row(k).tail(n - k).setZero();
        continue;
      }
      const double pivot = std::sqrt(d);
      U(k, k) = pivot;
      const Index right = n - k - 1;
      if (right == 0) continue;
      U.row(k).tail(right) /= pivot;
      const Index panel_below = k1 - k - 1;
      if (panel_below > 0) {
        U.block(k + 1, k + 1, panel_below, right).noalias() -=
            U.row(k).segment(k + 1, panel_below).transpose() * U.row(k).tail(right);
      }
    }
    const Index trailing = n - k1;
    if (trailing > 0) {
      U.bottomRightCorner(trailing, trailing)
          .selfadjointView<Eigen::Upper>()
          .rankUpdate(U.block(k0, k1, k1 - k0, trailing).transpose(), -1.0);
    }
  }
  U.triangularView<Eigen::StrictlyLower>().setZero();
  return FactorStatus::success();
}

}  // namespace srslam
