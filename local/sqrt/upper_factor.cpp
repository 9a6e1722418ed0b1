#include "local/sqrt/upper_factor.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Householder>
#include <Eigen/QR>

#include "local/sqrt/rank_one_update.hpp"

namespace srslam {

using Eigen::Index;
using Eigen::MatrixXd;

namespace {

// Eigen's LLT choice: panels of about n/8, a multiple of 16, between 8 and 128. Narrow panels
// keep the unblocked rank-one part small; wide ones make the trailing SYRK efficient.
Index cholesky_panel_width(Index n) { return std::max<Index>(8, std::min<Index>(128, (n / 8) / 16 * 16)); }

}  // namespace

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
  // Column-oriented on the lower triangle, as LLT works: every access below runs down a
  // contiguous column. The factor is transposed into place at the end.
  MatrixXd& L = *S;
  L = P;
  if (n == 0) return FactorStatus::success();
  const double tol = rel_tol * std::max(0.0, P.diagonal().maxCoeff());
  const Index panel = cholesky_panel_width(n);

  for (Index k0 = 0; k0 < n; k0 += panel) {
    const Index k1 = std::min(n, k0 + panel);
    // Inside the panel, rank-one Schur updates reach only the panel's own columns; the
    // trailing block waits for one SYRK. The update writes whole rectangles, so entries above
    // the diagonal in panel columns become scratch; they are never read and are zeroed at the end.
    for (Index k = k0; k < k1; ++k) {
      const double d = L(k, k);
      if (!std::isfinite(d) || d < -tol) return FactorStatus::failure(k);
      if (d <= tol) {
        L.col(k).tail(n - k).setZero();
        continue;
      }
      const double pivot = std::sqrt(d);
      L(k, k) = pivot;
      const Index below = n - k - 1;
      if (below == 0) continue;
      L.col(k).tail(below) /= pivot;
      const Index panel_right = k1 - k - 1;
      if (panel_right > 0) {
        L.block(k + 1, k + 1, below, panel_right).noalias() -=
            L.col(k).tail(below) * L.col(k).segment(k + 1, panel_right).transpose();
      }
    }
    const Index trailing = n - k1;
    if (trailing > 0) {
      L.bottomRightCorner(trailing, trailing)
          .selfadjointView<Eigen::Lower>()
          .rankUpdate(L.block(k1, k0, trailing, k1 - k0), -1.0);
    }
  }
  L.triangularView<Eigen::StrictlyUpper>().setZero();
  L.transposeInPlace();
  return FactorStatus::success();
}

}  // namespace srslam
