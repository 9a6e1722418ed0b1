#include "local/rank_m_downdate.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "local/rank_one_update.hpp"

namespace srslam {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

void check_shapes(const char* who, const Eigen::Ref<MatrixXd>& S, Index other_rows) {
  if (S.rows() != S.cols() || other_rows != S.rows()) {
    throw std::invalid_argument(std::string(who) + ": S must be square and the downdate have S's row count (S is " +
                                std::to_string(S.rows()) + "x" + std::to_string(S.cols()) + ", got " +
                                std::to_string(other_rows) + " rows)");
  }
}

// The generators of T: T_jj = delta(j), T_ji = Z.row(j)·A.row(i)ᵀ for i > j.
struct SemiseparableFactor {
  VectorXd delta;
  MatrixXd Z;
};

// The M×M factor is kept transposed, L = Fᵀ (lower, column-major), so that the rows of F the
// rotations work on are contiguous columns. M is 12–60: the work per row of A is O(M²) but
// made of short dependent chains (substitutions, rotation angles), so the code below is
// written to keep divisions, square roots and reductions off those chains.

// w = F⁻ᵀa = L⁻¹a by forward substitution (axpy on the columns of L).
void solve_lower(const MatrixXd& L, const VectorXd& inverse_diagonal, VectorXd& w) {
  const Index m = L.rows();
  for (Index i = 0; i < m; ++i) {
    w(i) *= inverse_diagonal(i);
    const Index below = m - i - 1;
    if (below > 0) w.segment(i + 1, below) -= w(i) * L.col(i).segment(i + 1, below);
  }
}

// z = F⁻¹w = L⁻ᵀw by back substitution, eliminating along the rows of L: independent strided
// loads instead of a chain of horizontal reductions.
void solve_lower_transposed(const MatrixXd& L, const VectorXd& inverse_diagonal, VectorXd& z) {
  const Index m = L.rows();
  for (Index i = m - 1; i >= 0; --i) {
    z(i) *= inverse_diagonal(i);
    const double z_i = z(i);
    for (Index k = 0; k < i; ++k) z(k) -= L(i, k) * z_i;
  }
}

// Downdates F = Lᵀ by a (FᵀF ← FᵀF − aaᵀ) from the already solved w = F⁻ᵀa and δ = √(1 − wᵀw)
// > 0, LINPACK's dchdd: rotations in the planes (i, M) for i = M−1 … 0 take [w; δ] to e_M and
// [F; 0] to [F'; aᵀ]. Each rotated diagonal is c_i·F_ii with c_i > 0, so F stays positive:
// once δ > 0 this step cannot fail, and it reuses w instead of solving again.
// The rotation i leaves α_i = √(δ² + Σ_{k≥i} w_k²) in the last entry, so all angles follow
// from suffix sums at once (c_i = α_{i+1}/α_i, s_i = w_i/α_i) instead of a chain of square
// roots; α stays in (0, 1], so no hypot is needed.
void downdate_small_factor(MatrixXd& L, const VectorXd& w, double delta, VectorXd& cosines, VectorXd& sines,
                           VectorXd& spill) {
  const Index m = L.rows();
  double suffix = delta * delta;
  for (Index i = m - 1; i >= 0; --i) {
    suffix += w(i) * w(i);
    sines(i) = suffix;
  }
  sines = sines.cwiseSqrt();  // α_i
  cosines.head(m - 1) = sines.tail(m - 1).cwiseQuotient(sines.head(m - 1));
  cosines(m - 1) = delta / sines(m - 1);
  sines = w.cwiseQuotient(sines);
  // Each rotation runs over the whole column although entries above i are zero in both L
  // and spill (0·c − 0·s stays exactly 0): with the same aligned range every time, each load
  // of spill meets the previous rotation's store whole, where the shrinking range [i, m) made
  // every load straddle two stores and stall store forwarding (measured 20 % of the pass).
  spill.setZero();
  for (Index i = m - 1; i >= 0; --i) {
    const double c = cosines(i);
    const double s = sines(i);
    double* f = L.col(i).data();
    double* x = spill.data();
    for (Index k = 0; k < m; ++k) {
      const double f_k = f[k];
      const double x_k = x[k];
      f[k] = c * f_k - s * x_k;
      x[k] = s * f_k + c * x_k;
    }
  }
}

// Forward pass of ALGORITHM.md §4 item 6. Keeps F rather than Ω = F⁻¹F⁻ᵀ: updating Ω as a
// matrix loses digits and fails at a 100× larger measurement noise (measured).
FactorStatus semiseparable_generators(const MatrixXd& A, SemiseparableFactor* out) {
  const Index n = A.rows();
  const Index m = A.cols();
  out->delta.resize(n);
  out->Z.resize(n, m);
  MatrixXd L = MatrixXd::Identity(m, m);
  VectorXd w(m);
  VectorXd z(m);
  VectorXd spill(m);
  VectorXd inverse_diagonal(m);
  VectorXd cosines(m);
  VectorXd sines(m);
  for (Index j = 0; j < n; ++j) {
    inverse_diagonal = L.diagonal().cwiseInverse();
    w = A.row(j).transpose();
    solve_lower(L, inverse_diagonal, w);
    const double w_norm = w.norm();
    // (1 − ‖w‖)(1 + ‖w‖) keeps the relative accuracy of δ² near the failure point.
    const double delta2 = (1.0 - w_norm) * (1.0 + w_norm);
    if (!(delta2 > 0.0) || !std::isfinite(delta2)) return FactorStatus::failure(j);
    const double delta = std::sqrt(delta2);
    z = w;
    solve_lower_transposed(L, inverse_diagonal, z);
    out->delta(j) = delta;
    out->Z.row(j) = (-1.0 / delta) * z.transpose();
    downdate_small_factor(L, w, delta, cosines, sines, spill);
  }
  return FactorStatus::success();
}

}  // namespace

FactorStatus downdate_rank_m_sequential(Eigen::Ref<Eigen::MatrixXd> S, Eigen::MatrixXd U) {
  check_shapes("downdate_rank_m_sequential", S, U.rows());
  for (Index k = 0; k < U.cols(); ++k) {
    const FactorStatus status = downdate_rank1(S, U.col(k));
    if (!status.ok) return status;
  }
  return FactorStatus::success();
}

FactorStatus downdate_rank_m_blocked(Eigen::Ref<Eigen::MatrixXd> S, const Eigen::MatrixXd& A,
                                     Eigen::Index block_rows) {
  check_shapes("downdate_rank_m_blocked", S, A.rows());
  const Index n = S.rows();
  const Index m = A.cols();
  if (m == 0 || n == 0) return FactorStatus::success();

  SemiseparableFactor T;
  const FactorStatus status = semiseparable_generators(A, &T);
  if (!status.ok) return status;

  // Backward over row blocks B = [j0, j1): S'_B = T_BB·S_B + Z_B·G, where G = Σ_{i≥j1} a_iᵀS_i
  // holds what the rows below contribute. Rows of S_B are zero left of j0 and G is zero left
  // of j1, so every product runs on those columns only. G is advanced with the old S_B, which
  // is why the new block is built aside and written last.
  const Index b = std::max<Index>(1, std::min(block_rows, n));
  MatrixXd G = MatrixXd::Zero(m, n);
  MatrixXd T_block(b, b);
  MatrixXd new_rows(b, n);
  for (Index j1 = n; j1 > 0;) {
    const Index j0 = std::max<Index>(0, j1 - b);
    const Index rows = j1 - j0;
    const Index cols = n - j0;
    const Index below = n - j1;
    auto S_B = S.block(j0, j0, rows, cols);
    const auto Z_B = T.Z.middleRows(j0, rows);
    const auto A_B = A.middleRows(j0, rows);

    auto T_BB = T_block.topLeftCorner(rows, rows);
    T_BB.noalias() = Z_B * A_B.transpose();
    T_BB.diagonal() = T.delta.segment(j0, rows);
    auto S_new = new_rows.topLeftCorner(rows, cols);
    S_new.noalias() = T_BB.triangularView<Eigen::Upper>() * S_B;
    if (below > 0) S_new.rightCols(below).noalias() += Z_B * G.rightCols(below);

    G.middleCols(j0, cols).noalias() += A_B.transpose() * S_B;
    S_B = S_new;
    // Below the diagonal the products hold 0·x terms only; write the zeros anyway so that a
    // non-finite entry elsewhere cannot leave anything but exact zeros there.
    S_B.leftCols(rows).triangularView<Eigen::StrictlyLower>().setZero();
    j1 = j0;
  }
  return FactorStatus::success();
}

}  // namespace srslam
