#pragma once
// Rank-M downdates of an upper square-root factor: the covariance step of the SRUKF update
// (docs/algorithm.md §4), where the time of the whole filter goes.
#include <Eigen/Core>

#include "local/sqrt/factor_status.hpp"

namespace srslam {

// SᵀS ← SᵀS − UUᵀ (U is n×M) by M rank-one downdates, column by column. The reference for the
// blocked form. On failure, failed_index is the row of the failing rank-one downdate and S's
// content is unspecified.
FactorStatus downdate_rank_m_sequential(Eigen::Ref<Eigen::MatrixXd> S, Eigen::MatrixXd U);

// SᵀS ← Sᵀ(I − AAᵀ)S for A n×M, i.e. the downdate by U = SᵀA without forming U: S ← T·S with
// T the upper factor of I − AAᵀ (TᵀT = I − AAᵀ, positive diagonal), never formed either.
//
// T is diagonal plus a rank-M semiseparable upper part, T_jj = δ_j, T_ji = z_jᵀa_iᵀ (i > j, a_i
// row i of A). A forward pass over j computes δ and Z in O(nM²) from an M×M upper factor F with
// FᵀF = I − Σ_{i<j} a_iᵀa_i; a backward pass over row blocks applies T as GEMMs restricted to
// the non-zero columns, ≈ 2n²M flops plus block_rows·n²/2 for the triangles inside the blocks.
// block_rows < 1 is taken as 1. The default 32 was the fastest measured at n = 400–1000,
// M = 24–40 (24–32 within 2 %; 64 is 7–14 % slower, 128 up to 45 %): smaller blocks make the
// GEMMs too thin, larger ones pay for the triangles.
//
// Since T and S have positive diagonals, the result is the Cholesky factor of the downdated
// covariance itself, the same factor as M sequential downdates to rounding. Failure is found
// in the forward pass: failed_index is the first j at which the leading (j+1)×(j+1) block of
// I − AAᵀ is not positive definite (δ_j² ≤ 0 or non-finite), and S is left bit-identical.
// (kBlockGram can also fail on chol(I − W_BᵀW_B) when rounding disagrees with the pivots just
// taken; it then reports the first row after the block, whose pivot would be ≤ 0 too.)
//
// Two forward passes compute the same T (to rounding), selected by `generators`:
// - kBlockGram (default): per block B of rows, W_B = A_B F⁻¹, T_BB = chol(I − W_B W_Bᵀ)ᵀ and
//   F ← chol(I − W_BᵀW_B)·F, level-3 products on b×M and M×M matrices. Measured (one thread,
//   n = 400, M = 24, b = 32) 0.72× the time of the row pass and 0.87–0.95× the whole downdate;
//   as accurate (‖SᵀS − P'‖/‖P'‖ 0.5–0.7× the row pass's) and, in the Kalman test, still
//   succeeding at a measurement noise 1.3–2.4× smaller than the row pass.
// - kRowRotations: row by row, downdating F by one row of A with M Givens rotations (dchdd),
//   O(nM²) in short dependent scalar chains; kept for comparison.
enum class DowndateGenerators { kRowRotations, kBlockGram };

// The backward pass sums a_iᵀS_i over all rows, so it ends with AᵀS₀ = Uᵀ for the factor S₀
// before the downdate; with prior_AtS given it is returned there (M×n, untouched on failure).
// The SRUKF's mean increment S₀ᵀA t = (AᵀS₀)ᵀt is then an M×n product instead of another
// pass over the n×n factor.
FactorStatus downdate_rank_m_blocked(Eigen::Ref<Eigen::MatrixXd> S, const Eigen::MatrixXd& A,
                                     Eigen::Index block_rows = 32,
                                     DowndateGenerators generators = DowndateGenerators::kBlockGram,
                                     Eigen::MatrixXd* prior_AtS = nullptr);

}  // namespace srslam
