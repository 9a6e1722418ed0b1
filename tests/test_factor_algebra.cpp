// Factor algebra of the local layer: rank-one and rank-M modifications of an upper factor,
// canonical QR factors and the semidefinite Cholesky. Every result is checked against the
// dense covariance it must represent (SᵀS against P ± vvᵀ), and, where the factor is unique
// (positive diagonal, zero rows for zero pivots), against an independently computed factor.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <ostream>
#include <random>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include "local/sqrt/factor_status.hpp"
#include "local/sqrt/rank_m_downdate.hpp"
#include "local/sqrt/rank_one_update.hpp"
#include "local/sqrt/upper_factor.hpp"

namespace srslam {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

MatrixXd gaussian(Index rows, Index cols, std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  MatrixXd X(rows, cols);
  for (Index j = 0; j < cols; ++j)
    for (Index i = 0; i < rows; ++i) X(i, j) = normal(rng);
  return X;
}

// The upper Cholesky factor of I + XXᵀ/n: condition number below ~5 at every size, so the
// tolerances below measure the algorithms, not the conditioning.
MatrixXd random_factor(Index n, std::mt19937& rng) {
  const MatrixXd X = gaussian(n, n, rng);
  const MatrixXd P = MatrixXd::Identity(n, n) + X * X.transpose() / static_cast<double>(n);
  return P.llt().matrixU();
}

double relative(const MatrixXd& a, const MatrixXd& b) { return (a - b).norm() / b.norm(); }

MatrixXd gram(const MatrixXd& S) { return S.transpose() * S; }

bool is_canonical_upper(const MatrixXd& S) {
  for (Index j = 0; j < S.cols(); ++j)
    for (Index i = j + 1; i < S.rows(); ++i)
      if (S(i, j) != 0.0) return false;
  return (S.diagonal().array() > 0.0).all();
}

double largest_singular_value(const MatrixXd& A) {
  const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(A.transpose() * A, Eigen::EigenvaluesOnly);
  return std::sqrt(eig.eigenvalues().maxCoeff());
}

MatrixXd with_largest_singular_value(const MatrixXd& A, double sigma) {
  return A * (sigma / largest_singular_value(A));
}

// ---------------------------------------------------------------- rank one

class RankOneSizes : public ::testing::TestWithParam<int> {};

TEST_P(RankOneSizes, UpdateMatchesDenseCovariance) {
  const Index n = GetParam();
  std::mt19937 rng(11 + n);
  MatrixXd S = random_factor(n, rng);
  const VectorXd v = gaussian(n, 1, rng);
  const MatrixXd expected = gram(S) + v * v.transpose();
  VectorXd work = v;
  update_rank1(S, work);
  EXPECT_LT(relative(gram(S), expected), 1e-12);
  EXPECT_TRUE(is_canonical_upper(S));
  EXPECT_LT(relative(S, expected.llt().matrixU()), 1e-12);
}

TEST_P(RankOneSizes, DowndateMatchesDenseCovariance) {
  const Index n = GetParam();
  std::mt19937 rng(23 + n);
  MatrixXd S = random_factor(n, rng);
  // v = Sᵀu with ‖u‖ = 0.9: P − vvᵀ = Sᵀ(I − uuᵀ)S stays positive definite by a margin.
  VectorXd u = gaussian(n, 1, rng);
  u *= 0.9 / u.norm();
  const VectorXd v = S.transpose() * u;
  const MatrixXd expected = gram(S) - v * v.transpose();
  VectorXd work = v;
  const FactorStatus status = downdate_rank1(S, work);
  ASSERT_TRUE(status.ok);
  EXPECT_EQ(status.failed_index, -1);
  EXPECT_LT(relative(gram(S), expected), 1e-12);
  EXPECT_TRUE(is_canonical_upper(S));
  EXPECT_LT(relative(S, expected.llt().matrixU()), 1e-11);
}

INSTANTIATE_TEST_SUITE_P(Sizes, RankOneSizes, ::testing::Values(5, 50, 300));

TEST(RankOne, LeadingZerosLeaveEarlierRowsBitIdentical) {
  const Index n = 60;
  const Index camera = 12;
  std::mt19937 rng(5);
  const MatrixXd S0 = random_factor(n, rng);
  VectorXd v = VectorXd::Zero(n);
  v.tail(camera) = 0.3 * S0.bottomRightCorner(camera, camera).transpose() * gaussian(camera, 1, rng) / std::sqrt(12.0);

  MatrixXd S = S0;
  VectorXd work = v;
  update_rank1(S, work);
  EXPECT_TRUE((S.topRows(n - camera).array() == S0.topRows(n - camera).array()).all());
  EXPECT_LT(relative(gram(S), gram(S0) + v * v.transpose()), 1e-13);

  S = S0;
  work = v;
  ASSERT_TRUE(downdate_rank1(S, work).ok);
  EXPECT_TRUE((S.topRows(n - camera).array() == S0.topRows(n - camera).array()).all());
  EXPECT_LT(relative(gram(S), gram(S0) - v * v.transpose()), 1e-13);
}

TEST(RankOne, DowndateFailureReportsTheFirstIndefiniteRow) {
  const Index n = 50;
  std::mt19937 rng(7);
  const MatrixXd S0 = random_factor(n, rng);
  // u = 0.6 e₃ + 0.9 e₁₀: the leading minors of I − uuᵀ are 1 − 0.36 up to row 9 and
  // 1 − 1.17 from row 10 on, so the downdate by v = Sᵀu must stop exactly at row 10.
  VectorXd u = VectorXd::Zero(n);
  u(3) = 0.6;
  u(10) = 0.9;
  MatrixXd S = S0;
  VectorXd v = S0.transpose() * u;
  const FactorStatus status = downdate_rank1(S, v);
  EXPECT_FALSE(status.ok);
  EXPECT_EQ(status.failed_index, 10);
  EXPECT_TRUE(S.topRows(10).allFinite());
}

// A pivot left with 1e-7 of its diagonal (relative pivot² 1e-14) loses more digits than the
// factor has and is refused (kMinRelativePivotSquared); one with 1e-3 of it (1e-6) passes.
TEST(RankOne, NearlySingularPivotIsRefused) {
  const Index n = 30;
  std::mt19937 rng(8);
  const MatrixXd S0 = random_factor(n, rng);
  for (const double left2 : {1e-14, 1e-6}) {
    VectorXd u = VectorXd::Zero(n);
    u(12) = std::sqrt(1.0 - left2);  // the leading minor of I − uuᵀ at row 12 is left2
    MatrixXd S = S0;
    VectorXd v = S0.transpose() * u;
    const FactorStatus status = downdate_rank1(S, v);
    EXPECT_EQ(status.ok, left2 > kMinRelativePivotSquared) << left2;
    if (!status.ok) EXPECT_EQ(status.failed_index, 12);
  }
}

TEST(RankOne, NonFiniteInputFailsInsteadOfPropagating) {
  std::mt19937 rng(8);
  MatrixXd S = random_factor(20, rng);
  VectorXd v = VectorXd::Zero(20);
  v(4) = std::numeric_limits<double>::quiet_NaN();
  const FactorStatus status = downdate_rank1(S, v);
  EXPECT_FALSE(status.ok);
  EXPECT_EQ(status.failed_index, 4);

  VectorXd w = VectorXd::Ones(20);
  EXPECT_FALSE(update_weighted_rank1(S, w, std::numeric_limits<double>::infinity()).ok);
}

TEST(RankOne, WeightedScalesByRootOfWeightOnce) {
  const Index n = 40;
  std::mt19937 rng(9);
  const MatrixXd S0 = random_factor(n, rng);
  VectorXd u = gaussian(n, 1, rng);
  u *= 0.8 / u.norm();
  const VectorXd v = S0.transpose() * u;
  for (const double weight : {-0.7, -1.0, 0.3, 2.5}) {
    MatrixXd S = S0;
    VectorXd work = v;
    ASSERT_TRUE(update_weighted_rank1(S, work, weight).ok) << weight;
    EXPECT_LT(relative(gram(S), gram(S0) + weight * v * v.transpose()), 1e-12) << weight;
    EXPECT_TRUE(is_canonical_upper(S)) << weight;
  }
  // ‖√2·u‖ > 1: a weight of −2 is not representable and must say so.
  MatrixXd S = S0;
  VectorXd work = v;
  EXPECT_FALSE(update_weighted_rank1(S, work, -2.0).ok);
  S = S0;
  work = v;
  ASSERT_TRUE(update_weighted_rank1(S, work, 0.0).ok);
  EXPECT_TRUE((S.array() == S0.array()).all());
}

// A factor of rank n − 3 whose last three columns copy the first three, the shape of an
// inverse-depth initialisation (T_FO = r, docs/algorithm.md §5).
MatrixXd factor_with_trailing_copies(Index n, std::mt19937& rng) {
  MatrixXd B = gaussian(2 * n, n, rng);
  B.rightCols(3) = B.leftCols(3);
  return qr_upper_factor(B);
}

TEST(RankOne, SemidefiniteDowndateStopsBeforeTheZeroRows) {
  const Index n = 30;
  std::mt19937 rng(10);
  const MatrixXd S0 = factor_with_trailing_copies(n, rng);
  ASSERT_TRUE((S0.bottomRows(3).array() == 0.0).all());
  VectorXd u = gaussian(n, 1, rng);
  u *= 0.7 / u.norm();
  const VectorXd v = S0.transpose() * u;

  MatrixXd S = S0;
  VectorXd work = v;
  ASSERT_TRUE(downdate_rank1_semidefinite(S, work, n - 3).ok);
  EXPECT_LT(relative(gram(S), gram(S0) - v * v.transpose()), 1e-12);
  EXPECT_TRUE((S.bottomRows(3).array() == 0.0).all());
  EXPECT_TRUE((S.topLeftCorner(n - 3, n - 3).diagonal().array() > 0.0).all());

  // Without the stop, the rounding left in v meets the zero rows; the plain downdate takes
  // it as rounding (below kZeroRowRoundingRelTol·‖v‖) and gives the same factor, while a real
  // component still fails, at the zero row that carries it.
  const MatrixXd S_stopped = S;
  S = S0;
  work = v;
  ASSERT_TRUE(downdate_rank1(S, work).ok);
  EXPECT_LT(relative(S, S_stopped), 1e-14);
  EXPECT_TRUE((S.bottomRows(3).array() == 0.0).all());
  S = S0;
  work = v;
  work(n - 1) += 1e-3 * v.norm();
  const FactorStatus plain = downdate_rank1(S, work);
  EXPECT_FALSE(plain.ok);
  EXPECT_EQ(plain.failed_index, n - 1);

  // A component along a direction the factor does not have cannot be downdated.
  S = S0;
  work = v;
  work(n - 1) += 1e-3 * v.norm();
  const FactorStatus outside = downdate_rank1_semidefinite(S, work, n - 3);
  EXPECT_FALSE(outside.ok);
  EXPECT_EQ(outside.failed_index, n - 3);
}

// ---------------------------------------------------------------- rank M

struct RankMCase {
  int n;
  int m;
};

void PrintTo(const RankMCase& c, std::ostream* os) { *os << "n=" << c.n << " M=" << c.m; }

constexpr DowndateGenerators kBothPasses[] = {DowndateGenerators::kRowRotations, DowndateGenerators::kBlockGram};

const char* name(DowndateGenerators generators) {
  return generators == DowndateGenerators::kRowRotations ? "rows" : "block-gram";
}

class RankMDowndate : public ::testing::TestWithParam<RankMCase> {};

TEST_P(RankMDowndate, BlockedEqualsSequential) {
  const auto [n, m] = GetParam();
  std::mt19937 rng(100 * n + m);
  const MatrixXd S0 = random_factor(n, rng);
  const MatrixXd A = with_largest_singular_value(gaussian(n, m, rng), 0.8);
  const MatrixXd expected = S0.transpose() * (MatrixXd::Identity(n, n) - A * A.transpose()) * S0;

  MatrixXd sequential = S0;
  ASSERT_TRUE(downdate_rank_m_sequential(sequential, S0.transpose() * A).ok);
  EXPECT_LT(relative(gram(sequential), expected), 1e-12);
  EXPECT_TRUE(is_canonical_upper(sequential));

  for (const auto generators : kBothPasses) {
    for (const Index block : {1, 7, 32, 64, 1000}) {
      MatrixXd blocked = S0;
      const FactorStatus status = downdate_rank_m_blocked(blocked, A, block, generators);
      ASSERT_TRUE(status.ok) << "block " << block << " " << name(generators);
      EXPECT_LT(relative(gram(blocked), expected), 1e-12) << "block " << block << " " << name(generators);
      EXPECT_TRUE(is_canonical_upper(blocked)) << "block " << block << " " << name(generators);
      EXPECT_LT(relative(blocked, sequential), 1e-10) << "block " << block << " " << name(generators);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Sizes, RankMDowndate,
                         ::testing::Values(RankMCase{37, 1}, RankMCase{37, 24}, RankMCase{37, 40},
                                           RankMCase{300, 1}, RankMCase{300, 24}, RankMCase{300, 40},
                                           RankMCase{400, 1}, RankMCase{400, 24}, RankMCase{400, 40}));

TEST(RankMDowndate, BlockedAndSequentialFailAtTheSameScale) {
  const Index n = 120;
  const Index m = 24;
  std::mt19937 rng(31);
  const MatrixXd S0 = random_factor(n, rng);
  const MatrixXd A0 = gaussian(n, m, rng);
  // I − AAᵀ is definite exactly when σ_max(A) < 1: both forms must switch there.
  for (const double sigma : {0.9, 0.999, 0.99999, 1.00001, 1.001, 1.1}) {
    const MatrixXd A = with_largest_singular_value(A0, sigma);
    MatrixXd sequential = S0;
    const bool sequential_ok = downdate_rank_m_sequential(sequential, S0.transpose() * A).ok;
    EXPECT_EQ(sequential_ok, sigma < 1.0) << sigma;
    for (const auto generators : kBothPasses) {
      MatrixXd blocked = S0;
      const FactorStatus status = downdate_rank_m_blocked(blocked, A, 16, generators);
      EXPECT_EQ(status.ok, sigma < 1.0) << sigma << " " << name(generators);
      if (!status.ok) {
        EXPECT_TRUE((blocked.array() == S0.array()).all()) << sigma << " " << name(generators);
      }
    }
  }
}

// One row of A that leaves its pivot δ² = 1e-14 of its scale (definite, but with no digits to
// spare) is refused by both forms at that row (kMinRelativePivotSquared); at 1e-6 both pass.
TEST(RankMDowndate, BothFormsRefuseANearlySingularRow) {
  const Index n = 60;
  const Index m = 8;
  std::mt19937 rng(32);
  const MatrixXd S0 = random_factor(n, rng);
  for (const double left2 : {1e-14, 1e-6}) {
    MatrixXd A = 0.01 * gaussian(n, m, rng);
    A.row(20).setZero();
    for (Index r = 0; r < 20; ++r) A.row(r).setZero();  // nothing before it: its δ² is 1 − |a|²
    A.col(3).setZero();  // and nothing after it in its direction
    A(20, 3) = std::sqrt(1.0 - left2);
    const bool expected = left2 > kMinRelativePivotSquared;
    MatrixXd sequential = S0;
    const FactorStatus s_status = downdate_rank_m_sequential(sequential, S0.transpose() * A);
    EXPECT_EQ(s_status.ok, expected) << left2;
    if (!s_status.ok) EXPECT_EQ(s_status.failed_index, 20) << left2;
    for (const auto generators : kBothPasses) {
      MatrixXd blocked = S0;
      const FactorStatus b_status = downdate_rank_m_blocked(blocked, A, 16, generators);
      EXPECT_EQ(b_status.ok, expected) << left2 << " " << name(generators);
      if (!b_status.ok) EXPECT_EQ(b_status.failed_index, 20) << left2 << " " << name(generators);
    }
  }
}

// A real Kalman update: U = K·S_yᵀ, i.e. A = S Hᵀ S_y⁻¹ with S_yᵀS_y = HPHᵀ + r²I. The downdated
// covariance is positive definite for every r > 0, but as r shrinks it loses M directions and
// rounding decides; both forms must give up at the same noise level, not 100× apart (which is
// what keeping Ω = F⁻¹F⁻ᵀ as a matrix did, docs/algorithm.md §4).
TEST(RankMDowndate, BlockedAndSequentialFailAtTheSameMeasurementNoise) {
  const Index n = 150;
  const Index m = 24;
  std::mt19937 rng(33);
  const MatrixXd S0 = random_factor(n, rng);
  const MatrixXd H = gaussian(m, n, rng);
  const MatrixXd P = gram(S0);
  double first_sequential_failure = 0.0;
  double first_blocked_failure[2] = {0.0, 0.0};
  for (double noise = 1.0; noise > 1e-11; noise /= std::sqrt(10.0)) {
    const MatrixXd Pyy = H * P * H.transpose() + noise * noise * MatrixXd::Identity(m, m);
    const MatrixXd Sy = Pyy.llt().matrixU();
    const MatrixXd A = Sy.transpose().triangularView<Eigen::Lower>().solve(H * S0.transpose()).transpose();
    MatrixXd sequential = S0;
    const bool sequential_ok = downdate_rank_m_sequential(sequential, S0.transpose() * A).ok;
    if (!sequential_ok && first_sequential_failure == 0.0) first_sequential_failure = noise;
    const MatrixXd K = P * H.transpose() * Pyy.llt().solve(MatrixXd::Identity(m, m));
    const MatrixXd expected = P - K * Pyy * K.transpose();
    if (noise >= 1e-4) {
      ASSERT_TRUE(sequential_ok) << noise;
      EXPECT_LT(relative(gram(sequential), expected), 1e-12) << noise;
    }
    for (int pass = 0; pass < 2; ++pass) {
      MatrixXd blocked = S0;
      const bool blocked_ok = downdate_rank_m_blocked(blocked, A, 32, kBothPasses[pass]).ok;
      if (!blocked_ok && first_blocked_failure[pass] == 0.0) first_blocked_failure[pass] = noise;
      if (noise >= 1e-4) {
        ASSERT_TRUE(blocked_ok) << noise << " " << name(kBothPasses[pass]);
        EXPECT_LT(relative(gram(blocked), expected), 1e-12) << noise << " " << name(kBothPasses[pass]);
      }
    }
  }
  std::printf("first failing noise: sequential %.3g, rows %.3g, block-gram %.3g\n", first_sequential_failure,
              first_blocked_failure[0], first_blocked_failure[1]);
  ASSERT_GT(first_sequential_failure, 0.0);
  for (const double first_failure : first_blocked_failure) {
    ASSERT_GT(first_failure, 0.0);
    EXPECT_LE(std::max(first_sequential_failure, first_failure) / std::min(first_sequential_failure, first_failure),
              10.0 + 1e-9);
  }
}

TEST(RankMDowndate, BlockedFailureIndexIsTheFirstIndefiniteLeadingBlock) {
  const Index n = 200;
  const Index m = 12;
  std::mt19937 rng(37);
  const MatrixXd A = with_largest_singular_value(gaussian(n, m, rng), 1.3);
  // The leading (j+1)-block of I − AAᵀ is indefinite once σ_max(A_{0..j}) ≥ 1.
  Index expected = -1;
  for (Index j = 0; j < n && expected < 0; ++j) {
    if (largest_singular_value(A.topRows(j + 1)) >= 1.0) expected = j;
  }
  ASSERT_GT(expected, 0);
  ASSERT_LT(largest_singular_value(A.topRows(expected)), 1.0 - 1e-6);  // a clean crossing
  std::mt19937 rng_s(38);
  const MatrixXd S0 = random_factor(n, rng_s);
  for (const auto generators : kBothPasses) {
    for (const Index block : {7, 64}) {
      MatrixXd S = S0;
      const FactorStatus status = downdate_rank_m_blocked(S, A, block, generators);
      EXPECT_FALSE(status.ok) << block << " " << name(generators);
      EXPECT_EQ(status.failed_index, expected) << block << " " << name(generators);
      EXPECT_TRUE((S.array() == S0.array()).all()) << block << " " << name(generators);
    }
  }
}

// ---------------------------------------------------------------- canonical factors

TEST(UpperFactor, QrOfFullRankMatchesCholesky) {
  std::mt19937 rng(41);
  const MatrixXd B = gaussian(60, 20, rng);
  const MatrixXd R = qr_upper_factor(B);
  EXPECT_TRUE(is_canonical_upper(R));
  const MatrixXd BtB = B.transpose() * B;
  EXPECT_LT(relative(R, BtB.llt().matrixU()), 1e-12);
}

TEST(UpperFactor, QrOfShortMatrixPadsZeroRows) {
  std::mt19937 rng(42);
  const MatrixXd B = gaussian(5, 8, rng);
  const MatrixXd R = qr_upper_factor(B);
  EXPECT_TRUE((R.bottomRows(3).array() == 0.0).all());
  EXPECT_TRUE((R.topLeftCorner(5, 5).diagonal().array() > 0.0).all());
  EXPECT_LT(relative(gram(R), B.transpose() * B), 1e-12);
}

TEST(UpperFactor, QrOfTrailingDuplicatesHasExactZeroRows) {
  std::mt19937 rng(43);
  MatrixXd B = gaussian(80, 25, rng);
  B.rightCols(3) = B.leftCols(3);
  const MatrixXd R = qr_upper_factor(B);
  EXPECT_TRUE((R.bottomRows(3).array() == 0.0).all());
  EXPECT_TRUE((R.topLeftCorner(22, 22).diagonal().array() > 0.0).all());
  EXPECT_LT(relative(gram(R), B.transpose() * B), 1e-12);
}

TEST(UpperFactor, QrMovesTheResidueOfAnInteriorZeroPivot) {
  std::mt19937 rng(44);
  MatrixXd B = gaussian(50, 12, rng);
  B.col(5) = B.col(2) - 0.5 * B.col(0);
  const MatrixXd R = qr_upper_factor(B);
  EXPECT_TRUE((R.row(5).array() == 0.0).all());
  EXPECT_LT(relative(gram(R), B.transpose() * B), 1e-12);
  // Householder alone leaves a row of order ‖R‖ there; the canonical factor is the one the
  // semidefinite Cholesky of BᵀB produces.
  const Eigen::HouseholderQR<MatrixXd> raw(B);
  EXPECT_GT(raw.matrixQR().row(5).tail(6).norm(), 1e-3 * R.norm());
  MatrixXd C;
  ASSERT_TRUE(cholesky_upper_semidefinite(B.transpose() * B, &C).ok);
  EXPECT_TRUE((C.row(5).array() == 0.0).all());
  EXPECT_LT(relative(C, R), 1e-10);
}

class CholeskySizes : public ::testing::TestWithParam<int> {};

TEST_P(CholeskySizes, AgreesWithLlt) {
  const Index n = GetParam();
  std::mt19937 rng(50 + n);
  const MatrixXd X = gaussian(n + 5, n, rng);
  MatrixXd P = X.transpose() * X;
  P.triangularView<Eigen::StrictlyUpper>().setConstant(1e30);  // only the lower triangle counts
  MatrixXd S;
  ASSERT_TRUE(cholesky_upper_semidefinite(P, &S).ok);
  EXPECT_TRUE(is_canonical_upper(S));
  EXPECT_LT(relative(S, P.llt().matrixU()), 1e-12);
}

INSTANTIATE_TEST_SUITE_P(Sizes, CholeskySizes, ::testing::Values(1, 5, 50, 64, 65, 300));

TEST(UpperFactor, SemidefiniteCholeskyMatchesCanonicalQr) {
  std::mt19937 rng(60);
  for (const Index n : {10, 100, 200}) {
    MatrixXd B = gaussian(2 * n, n, rng);
    B.rightCols(3) = B.leftCols(3);
    B.col(n / 2) = B.col(1) + B.col(4);  // and one in the middle, inside a panel
    const MatrixXd P = B.transpose() * B;
    MatrixXd S;
    ASSERT_TRUE(cholesky_upper_semidefinite(P, &S).ok) << n;
    const MatrixXd R = qr_upper_factor(B);
    EXPECT_TRUE((S.bottomRows(3).array() == 0.0).all()) << n;
    EXPECT_TRUE((S.row(n / 2).array() == 0.0).all()) << n;
    EXPECT_TRUE((R.bottomRows(3).array() == 0.0).all()) << n;
    EXPECT_TRUE((R.row(n / 2).array() == 0.0).all()) << n;
    EXPECT_LT(relative(S, R), 1e-10) << n;
    EXPECT_LT(relative(gram(S), P), 1e-12) << n;
  }
}

TEST(UpperFactor, CholeskyFailsOnIndefiniteMatrix) {
  std::mt19937 rng(70);
  const Index n = 150;
  const MatrixXd X = gaussian(n + 10, n, rng);
  MatrixXd P = X.transpose() * X;
  // Breaking definiteness at row 97 only: subtract more than the Schur pivot there.
  MatrixXd C;
  ASSERT_TRUE(cholesky_upper_semidefinite(P, &C).ok);
  P(97, 97) -= 1.5 * C(97, 97) * C(97, 97);
  const FactorStatus status = cholesky_upper_semidefinite(P, &C);
  EXPECT_FALSE(status.ok);
  EXPECT_EQ(status.failed_index, 97);

  MatrixXd Q = MatrixXd::Identity(4, 4);
  Q(2, 2) = std::numeric_limits<double>::quiet_NaN();
  const FactorStatus nan_status = cholesky_upper_semidefinite(Q, &C);
  EXPECT_FALSE(nan_status.ok);
  EXPECT_EQ(nan_status.failed_index, 2);
}

}  // namespace
}  // namespace srslam
