#include "local/sqrt/rank_m_downdate.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "local/sqrt/rank_one_update.hpp"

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

// Forward pass of docs/algorithm.md §4. Keeps F rather than Ω = F⁻¹F⁻ᵀ: updating Ω as a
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
    if (!(delta2 > kMinRelativePivotSquared) || !std::isfinite(delta2)) return FactorStatus::failure(j);
    const double delta = std::sqrt(delta2);
    z = w;
    solve_lower_transposed(L, inverse_diagonal, z);
    out->delta(j) = delta;
    out->Z.row(j) = (-1.0 / delta) * z.transpose();
    downdate_small_factor(L, w, delta, cosines, sines, spill);
  }
  return FactorStatus::success();
}

// The first `pivots` columns of the lower Cholesky factor of a (pivots + r)×(pivots + r)
// matrix whose first `pivots` columns P holds (only its lower part is read), in place,
// left-looking by columns so each step is one GEMV. The rows below the pivots come out as
// P_XB L_BB⁻ᵀ: that is how the block pass gets its Z without a separate triangular solve
// (which, at b = 32, cost more than the rest of the pass put together). Returns the first k
// whose pivot is not positive or not finite (−1 if none): that pivot is δ_k² of the whole
// downdate, so the failure index is the same as the row-by-row pass's.
Index cholesky_columns_in_place(Eigen::Ref<MatrixXd> P) {
  const Index pivots = P.cols();
  const Index rows = P.rows();
  for (Index k = 0; k < pivots; ++k) {
    const Index below = rows - k - 1;
    if (k > 0) {
      P(k, k) -= P.row(k).head(k).squaredNorm();
      P.col(k).tail(below).noalias() -= P.bottomLeftCorner(below, k) * P.row(k).head(k).transpose();
    }
    const double pivot = P(k, k);
    if (!(pivot > kMinRelativePivotSquared) || !std::isfinite(pivot)) return k;
    P.col(k).tail(below) *= 1.0 / std::sqrt(pivot);
    P(k, k) = std::sqrt(pivot);
  }
  return -1;
}

// The block pass works on b×M and M×M matrices (b = 32, M = 24 at the paper's sizes), where
// Eigen's blocked TRSM and TRMM and the LLT of an Upper view spend more on packing, dispatch
// and strided access than on arithmetic (a third of the whole downdate's instructions were
// in this pass). Here the two triangular solves are column axpys on b-long contiguous
// columns, the products plain GEMMs and the M×M factor a column-major (Lower) LLT: measured
// at n = 400, M = 24, one thread, the whole downdate went from 0.37 to 0.32 ms.

// W ← W F⁻¹ for upper F (solving X F = W), right-looking: column k is final once the columns
// before it have been eliminated from it.
void solve_upper_from_the_right(const MatrixXd& F, Eigen::Ref<MatrixXd> W) {
  const Index m = F.rows();
  for (Index k = 0; k < m; ++k) {
    W.col(k) *= 1.0 / F(k, k);
    for (Index j = k + 1; j < m; ++j) W.col(j) -= F(k, j) * W.col(k);
  }
}

// W ← W F⁻ᵀ for upper F (solving X Fᵀ = W), the same from the last column back.
void solve_upper_transposed_from_the_right(const MatrixXd& F, Eigen::Ref<MatrixXd> W) {
  for (Index k = F.rows() - 1; k >= 0; --k) {
    W.col(k) *= 1.0 / F(k, k);
    for (Index i = 0; i < k; ++i) W.col(i) -= F(i, k) * W.col(k);
  }
}

// The generators by row blocks, as the backward pass uses them: block B holds T_BB (upper,
// in rows B of `T_blocks`, columns [0, |B|)) and Z_B (rows B of `Z`), T_Bi = Z_B a_iᵀ for i
// after B. With W = A_B F⁻¹ the Schur complement of I − AAᵀ on the rows from j0 on is
// I − W Wᵀ (Woodbury), so its leading block's factor L_BB is T_BBᵀ and the rows below are
// L_iB = −a_i F⁻¹ Wᵀ L_BB⁻ᵀ, i.e. Z_Bᵀ = −F⁻¹Wᵀ L_BB⁻ᵀ: one Cholesky of the stacked
// [I − WWᵀ; −F⁻¹Wᵀ] gives both. Then F ← chol(I − WᵀW)·F. Level 3 throughout (≈ 3bM² + 2b²M
// + M³ flops per block, against the row pass's O(M²) dependent scalar steps per row).
// The blocks are [0, n mod b) (if not empty) then b rows each, the backward pass's partition.
FactorStatus block_gram_generators(const MatrixXd& A, Index b, MatrixXd* T_blocks, MatrixXd* Z) {
  const Index n = A.rows();
  const Index m = A.cols();
  T_blocks->resize(n, b);
  Z->resize(n, m);
  MatrixXd F = MatrixXd::Identity(m, m);  // upper with zeros below, FᵀF = I − Σ_{i<j0} a_iᵀa_i
  MatrixXd W(b, m);
  MatrixXd V(b, m);
  MatrixXd stacked(b + m, b);
  MatrixXd C(m, m);
  MatrixXd F_next(m, m);
  Index j0 = 0;
  while (j0 < n) {
    const Index rows = (j0 == 0 && n % b != 0) ? n % b : b;
    const Index j1 = j0 + rows;
    auto W_B = W.topRows(rows);
    W_B = A.middleRows(j0, rows);
    solve_upper_from_the_right(F, W_B);  // W = A_B F⁻¹
    auto P = stacked.topLeftCorner(rows + m, rows);
    auto P_BB = P.topRows(rows);
    auto P_XB = P.bottomRows(m);
    P_BB.noalias() = -W_B * W_B.transpose();  // I − WWᵀ (only the lower triangle is read)
    P_BB.diagonal().array() += 1.0;
    auto V_B = V.topRows(rows);
    V_B = -W_B;
    solve_upper_transposed_from_the_right(F, V_B);  // (−F⁻¹Wᵀ)ᵀ = −W F⁻ᵀ
    P_XB = V_B.transpose();
    const Index failed = cholesky_columns_in_place(P);
    if (failed >= 0) return FactorStatus::failure(j0 + failed);
    T_blocks->block(j0, 0, rows, rows) = P_BB.triangularView<Eigen::Lower>().transpose();
    Z->middleRows(j0, rows) = P_XB.transpose();
    if (j1 < n) {
      // I − WᵀW is definite iff I − WWᵀ is, to rounding: if this factor fails anyway, the
      // pivots of the next block would be ≤ 0 too, so the failure is reported at row j1.
      C.noalias() = -W_B.transpose() * W_B;
      C.diagonal().array() += 1.0;
      Eigen::LLT<Eigen::Ref<MatrixXd>, Eigen::Lower> llt(C);
      if (llt.info() != Eigen::Success || !C.allFinite()) return FactorStatus::failure(j1);
      // Both factors upper with zeros below, so the product is upper with exact zeros below.
      C.triangularView<Eigen::StrictlyUpper>().setZero();
      F_next.noalias() = C.transpose() * F;
      F.swap(F_next);
    }
    j0 = j1;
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
                                     Eigen::Index block_rows, DowndateGenerators generators, MatrixXd* prior_AtS) {
  check_shapes("downdate_rank_m_blocked", S, A.rows());
  const Index n = S.rows();
  const Index m = A.cols();
  if (m == 0 || n == 0) {
    if (prior_AtS) *prior_AtS = A.transpose() * S.triangularView<Eigen::Upper>();
    return FactorStatus::success();
  }
  const Index b = std::max<Index>(1, std::min(block_rows, n));

  // Both passes fail before S is touched. The block pass's partition, [0, n mod b) then b rows
  // each, is the one the loop below walks backwards.
  const bool by_blocks = generators == DowndateGenerators::kBlockGram;
  SemiseparableFactor T;
  MatrixXd T_blocks;
  const FactorStatus status =
      by_blocks ? block_gram_generators(A, b, &T_blocks, &T.Z) : semiseparable_generators(A, &T);
  if (!status.ok) return status;

  // Backward over row blocks B = [j0, j1): S'_B = T_BB·S_B + Z_B·G, where G = Σ_{i≥j1} a_iᵀS_i
  // holds what the rows below contribute. Rows of S_B are zero left of j0 and G is zero left
  // of j1, so every product runs on those columns only. G is advanced with the old S_B, which
  // is why the new block is built aside and written last.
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
    if (by_blocks) {
      T_BB = T_blocks.block(j0, 0, rows, rows);
    } else {
      T_BB.noalias() = Z_B * A_B.transpose();
      T_BB.diagonal() = T.delta.segment(j0, rows);
    }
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
  // After the last block G has summed a_iᵀS_i over every row: it is AᵀS of the old factor.
  if (prior_AtS) *prior_AtS = std::move(G);
  return FactorStatus::success();
}

}  // namespace srslam
