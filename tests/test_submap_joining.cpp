// Submap joining (global/joining/submap_joining.hpp).
//
// Linear oracles first: with rotations and scales held exact the problem is linear in the
// translations and landmarks, and the joined estimate and covariance must equal the closed-form
// weighted least squares built independently here from the same informations (joining ≡ adding
// informations, docs/algorithm.md §11). Then the analytic Jacobians against central differences,
// the marginalisation of a submap with no next base, a 20-submap monocular loop with scale
// drift started from the pose graph's estimates, determinism and bad input. All seeded.
#include <gtest/gtest.h>

#include <ceres/cost_function.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/QR>

#include "global/mapper/global_mapper.hpp"
#include "global/graph/sim3_ceres.hpp"
#include "global/joining/submap_factor.hpp"
#include "global/joining/submap_joining.hpp"
#include "global/joining/submap_joining_cost.hpp"
#include "tests/support/joining_scenes.hpp"
#include "tests/support/numeric_support.hpp"

namespace srslam {
namespace {

// The made-up loops (tests/support/joining_scenes.hpp) change the scale from one base to the next, which
// a real hand-off cannot (it is a rigid change of frame, held by the joining's log-scale row):
// they are joined with that row off, as format 2 did.
JoiningOptions without_scale_row(JoiningOptions o = {}) {
  o.handoff_log_scale_sigma = 0.0;
  return o;
}


// --- 1. linear oracles ---------------------------------------------------------------------

// Three submaps 0 → 1 → 2, random bases whose rotation and scale are exact and held, so that
// every residual is affine in (t_1, t_2, landmarks). Dense correlated informations over
// [features | end pose]; submap 2 has no next base, so in the oracle its end pose is a free
// nuisance vector p (minimising over p is what marginalising does). Shared ids chain the
// submaps and close the loop (submap 2 sees landmarks 0, 1).
TEST(SubmapJoiningLinear, TranslationOnlyJoiningEqualsWeightedLeastSquares) {
  std::mt19937_64 rng(5);
  const int L = 12;
  std::vector<Sim3> T;
  for (int i = 0; i < 3; ++i)
    T.emplace_back(random_rotation(rng), i == 0 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(3.0 * i, 0.5, 0.2 * i),
                   std::exp(0.3 * i - 0.2));
  std::vector<Eigen::Vector3d> X(L);
  for (auto& x : X) x = 4.0 * normal_vector(rng, 3);
  const std::vector<std::vector<long>> seen = {{0, 1, 2, 3, 4, 5}, {3, 4, 5, 6, 7, 8}, {6, 7, 8, 9, 10, 11, 0, 1}};
  const SE3 last_end(random_rotation(rng), Eigen::Vector3d(1.0, 2.0, 3.0));

  std::vector<Submap> submaps(3);
  const int N = 6 + 3 * L + 6;  // [t_1 t_2 | X_0 … X_11 | p]
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(N, N);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(N);
  const auto t_col = [](int i) { return 3 * (i - 1); };
  const auto X_col = [](long j) { return 6 + 3 * static_cast<int>(j); };
  for (int i = 0; i < 3; ++i) {
    Submap& s = submaps[i];
    s.id = i;
    s.previous_id = i - 1;
    const int m = static_cast<int>(seen[i].size());
    std::vector<Eigen::Vector3d> base;
    for (const long j : seen[i]) base.push_back(T[i].inverse() * X[j]);
    const SE3 end = i < 2 ? rigid_part(T[i].inverse() * T[i + 1]) : last_end;
    const CorrelatedError err = correlated_error(rng, 3 * m + 6, 0.05);
    fill_submap(&s, seen[i], base, end, err.draw);
    s.sqrt_information = err.sqrt_information;

    // residual = b − A·x with h_X = G·(X − t_i), r_h = G·(t_next − t_i), G = s_i⁻¹R_iᵀ.
    const Eigen::Matrix3d G = T[i].inverse().scale() * T[i].inverse().rotation().matrix();
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * m + 6, N);
    Eigen::VectorXd b(3 * m + 6);
    const Eigen::Index p = 3 * m;
    // Base 0 is the gauge: its (known) translation moves to the right-hand side.
    Eigen::Vector3d shift = Eigen::Vector3d::Zero();
    if (i == 0) shift = G * T[0].translation();
    for (int q = 0; q < m; ++q) {
      A.block<3, 3>(3 * q, X_col(seen[i][q])) = G;
      if (i > 0) A.block<3, 3>(3 * q, t_col(i)) = -G;
      b.segment<3>(3 * q) = s.features[q].position_base + shift;
    }
    if (i < 2) {
      A.block<3, 3>(p, t_col(i + 1)) = G;
      if (i > 0) A.block<3, 3>(p, t_col(i)) = -G;
      b.segment<3>(p) = s.end_pose_base.translation() + shift;
      const SO3 R_h = T[i].inverse().rotation() * T[i + 1].rotation();
      b.segment<3>(p + 3) = (R_h.inverse() * s.end_pose_base.rotation()).log();
    } else {
      A.block<6, 6>(p, N - 6).setIdentity();
      b.segment<3>(p) = s.end_pose_base.translation();
      b.segment<3>(p + 3) = s.end_pose_base.rotation().log();
    }
    const Eigen::MatrixXd Lambda = s.sqrt_information.transpose() * s.sqrt_information;
    H += A.transpose() * Lambda * A;
    g += A.transpose() * Lambda * b;
  }
  const Eigen::MatrixXd cov = Eigen::LDLT<Eigen::MatrixXd>(H).solve(Eigen::MatrixXd::Identity(N, N));
  const Eigen::VectorXd x = cov * g;

  // Start off the answer: translations and landmarks perturbed, rotations and scales exact.
  std::map<long, Sim3> bases;
  std::map<long, Eigen::Vector3d> landmarks;
  for (int i = 0; i < 3; ++i)
    bases[i] = Sim3(T[i].rotation(), T[i].translation() + (i > 0 ? 1.0 : 0.0) * Eigen::Vector3d(0.3, -0.2, 0.1), T[i].scale());
  for (int j = 0; j < L; ++j) landmarks[j] = X[j] + 0.2 * normal_vector(rng, 3);
  JoiningOptions options = tight_options();
  options.base_freedom = BaseFreedom::kTranslation;
  options.compute_landmark_covariances = true;
  const JoiningResult r = join_submaps(submaps, bases, landmarks, options);
  ASSERT_EQ(r.status, JoiningStatus::kConverged) << r.message;
  ASSERT_TRUE(r.covariances_computed) << r.message;
  EXPECT_EQ(r.submaps_with_end_pose, 2);
  EXPECT_EQ(r.submaps_marginalised, 1);
  EXPECT_EQ(r.fixed_base_ids, std::vector<long>{0});

  double worst_x = 0.0, worst_cov = 0.0, correction = 0.0;
  for (int j = 0; j < L; ++j) {
    const Eigen::Vector3d oracle = x.segment<3>(X_col(j));
    correction = std::max(correction, (oracle - X[j]).cwiseAbs().maxCoeff());
    worst_x = std::max(worst_x, max_abs_diff(r.landmarks.at(j), oracle));
    worst_cov = std::max(worst_cov, relative_max_diff(r.landmark_covariances.at(j), cov.block<3, 3>(X_col(j), X_col(j))));
  }
  for (int i = 1; i < 3; ++i)
    worst_x = std::max(worst_x, max_abs_diff(r.bases.at(i).translation(), x.segment<3>(t_col(i))));
  std::printf("  linear oracle: |x − x*| = %.2e (noise-sized correction %.2e), covariance rel %.2e\n", worst_x,
              correction, worst_cov);
  EXPECT_LT(worst_x, 1e-9 * correction);
  EXPECT_LT(worst_cov, 1e-9);
}

// Bases held (structure only): each submap is an independent Gaussian estimate of the same
// landmarks, and joining two of them adds their informations, landmark by landmark.
TEST(SubmapJoiningLinear, LandmarksOnlyJoiningAddsInformations) {
  std::mt19937_64 rng(8);
  const std::vector<Sim3> T = {Sim3(random_rotation(rng), Eigen::Vector3d(1, 2, 3), 0.7),
                               Sim3(random_rotation(rng), Eigen::Vector3d(-2, 1, 0), 1.6)};
  const std::vector<long> ids = {0, 1, 2, 3, 4};
  std::vector<Eigen::Vector3d> X;
  for (std::size_t j = 0; j < ids.size(); ++j) X.push_back(3.0 * normal_vector(rng, 3));
  std::vector<Submap> submaps(2);
  std::vector<std::vector<Eigen::Vector3d>> world_estimate(2);
  std::vector<std::vector<Eigen::Matrix3d>> world_information(2);
  for (int i = 0; i < 2; ++i) {
    Submap& s = submaps[i];
    s.id = i;
    s.previous_id = i - 1;
    Eigen::MatrixXd R = Eigen::MatrixXd::Zero(21, 21);
    Eigen::VectorXd delta(21);
    for (int q = 0; q < 6; ++q) {  // a block per landmark and one for the end pose
      const CorrelatedError err = correlated_error(rng, 3, 0.05 + 0.02 * q);
      R.block<3, 3>(3 * q, 3 * q) = err.sqrt_information;
      delta.segment<3>(3 * q) = err.draw;
    }
    std::vector<Eigen::Vector3d> base;
    for (const Eigen::Vector3d& x : X) base.push_back(T[i].inverse() * x);
    fill_submap(&s, ids, base, rigid_part(T[0].inverse() * T[1]), delta);
    s.sqrt_information = R;
    // X_W = T_i·X̂: Λ_W = GᵀΛ_B·G with G = s⁻¹Rᵀ the linear part of T_i⁻¹.
    const Eigen::Matrix3d G = T[i].inverse().scale() * T[i].inverse().rotation().matrix();
    for (int q = 0; q < 5; ++q) {
      const Eigen::Matrix3d Rq = R.block<3, 3>(3 * q, 3 * q);
      world_estimate[i].push_back(T[i] * s.features[q].position_base);
      world_information[i].push_back(G.transpose() * Rq.transpose() * Rq * G);
    }
  }
  std::map<long, Eigen::Vector3d> start;
  for (int q = 0; q < 5; ++q) start[q] = X[q] + normal_vector(rng, 3);
  JoiningOptions options = tight_options();
  options.base_freedom = BaseFreedom::kConstant;
  options.compute_landmark_covariances = true;
  const JoiningResult r = join_submaps(submaps, {{0, T[0]}, {1, T[1]}}, start, options);
  ASSERT_EQ(r.status, JoiningStatus::kConverged) << r.message;
  ASSERT_TRUE(r.covariances_computed);
  double worst_x = 0.0, worst_cov = 0.0;
  for (int q = 0; q < 5; ++q) {
    const Eigen::Matrix3d info = world_information[0][q] + world_information[1][q];
    const Eigen::Vector3d x =
        info.ldlt().solve(world_information[0][q] * world_estimate[0][q] + world_information[1][q] * world_estimate[1][q]);
    worst_x = std::max(worst_x, max_abs_diff(r.landmarks.at(q), x) / (x - X[q]).norm());
    worst_cov = std::max(worst_cov, relative_max_diff(r.landmark_covariances.at(q), info.inverse()));
  }
  std::printf("  information sum: landmark rel %.2e, covariance rel %.2e\n", worst_x, worst_cov);
  EXPECT_LT(worst_x, 1e-9);
  EXPECT_LT(worst_cov, 1e-9);
}

// --- the residual's Jacobians ------------------------------------------------------------

// Each block's analytic Jacobian (in the tangent, for the first `bases` blocks, which are Sim3)
// against central differences of the residual.
void expect_jacobians_match_central_differences(const ceres::CostFunction& cost,
                                                const std::vector<std::vector<double>>& blocks, std::size_t bases,
                                                const std::string& what) {
  const Eigen::Index rows = cost.num_residuals();
  const auto evaluate = [&](const std::vector<std::vector<double>>& at, double** jac) {
    std::vector<const double*> ptrs;
    for (const auto& b : at) ptrs.push_back(b.data());
    Eigen::VectorXd res(rows);
    EXPECT_TRUE(cost.Evaluate(ptrs.data(), res.data(), jac));
    return res;
  };
  std::vector<std::vector<double>> jac_storage;
  std::vector<double*> jac_ptrs;
  for (const auto& b : blocks) jac_storage.emplace_back(rows * static_cast<Eigen::Index>(b.size()));
  for (auto& j : jac_storage) jac_ptrs.push_back(j.data());
  evaluate(blocks, jac_ptrs.data());

  Sim3Manifold manifold;
  const double h = 1e-6;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const bool is_base = b < bases;
    const int ambient = static_cast<int>(blocks[b].size()), tangent = is_base ? 7 : ambient;
    const Eigen::MatrixXd J = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        jac_storage[b].data(), rows, ambient);
    // Both factors dynamic: a dynamic × fixed 8×7 product instantiates a kernel in which GCC 12
    // reports a false -Wuninitialized inside its AVX-512 intrinsics.
    const Eigen::MatrixXd plus_jacobian =
        is_base ? Eigen::MatrixXd(sim3_plus_jacobian(blocks[b].data())) : Eigen::MatrixXd::Identity(ambient, ambient);
    const Eigen::MatrixXd J_tangent = J * plus_jacobian;
    Eigen::MatrixXd J_numeric(rows, tangent);
    for (int d = 0; d < tangent; ++d) {
      std::vector<std::vector<double>> plus = blocks, minus = blocks;
      Eigen::VectorXd step = Eigen::VectorXd::Zero(tangent);
      step(d) = h;
      if (is_base) {
        manifold.Plus(blocks[b].data(), step.data(), plus[b].data());
        step(d) = -h;
        manifold.Plus(blocks[b].data(), step.data(), minus[b].data());
      } else {
        plus[b][d] += h;
        minus[b][d] -= h;
      }
      J_numeric.col(d) = (evaluate(plus, nullptr) - evaluate(minus, nullptr)) / (2.0 * h);
    }
    EXPECT_LT(relative_max_diff(J_tangent, J_numeric), 1e-7) << "block " << b << " " << what;
  }
}

std::vector<double> sim3_block(std::mt19937_64& rng, double log_scale) {
  std::vector<double> b(8);
  sim3_to_parameters(Sim3(random_rotation(rng), normal_vector(rng, 3), std::exp(log_scale)), b.data());
  return b;
}

std::vector<double> euclidean_block(const Eigen::VectorXd& x) { return std::vector<double>(x.data(), x.data() + x.size()); }

TEST(SubmapJoiningCost, JacobiansMatchCentralDifferences) {
  std::mt19937_64 rng(3);
  const int m = 4;
  for (const bool with_next : {true, false}) {
    Submap s;
    for (int q = 0; q < m; ++q) s.features.push_back({q, normal_vector(rng, 3), false});
    s.end_pose_base = SE3(random_rotation(rng), normal_vector(rng, 3));
    const Eigen::Index cols = 3 * m + (with_next ? 6 : 0);
    const Eigen::MatrixXd R = correlated_error(rng, cols, 0.1).sqrt_information;
    const std::unique_ptr<ceres::CostFunction> cost(make_submap_joining_cost(s, R, with_next));
    std::vector<std::vector<double>> blocks;
    for (int b = 0; b < (with_next ? 2 : 1); ++b) blocks.push_back(sim3_block(rng, 0.5 * b - 0.3));
    for (int q = 0; q < m; ++q) blocks.push_back(euclidean_block(2.0 * normal_vector(rng, 3)));
    expect_jacobians_match_central_differences(*cost, blocks, with_next ? 2 : 1,
                                               with_next ? "with next" : "without next");
  }
}

// The same with every block format 3 adds: the hand-off velocity to the next submap and from
// the previous one (6 each), the log-scale row of the hand-off and the likelihood's offset.
TEST(SubmapJoiningCost, VelocityLinkAndScaleRowJacobiansMatchCentralDifferences) {
  std::mt19937_64 rng(5);
  const int m = 3;
  Submap s;
  for (int q = 0; q < m; ++q) s.features.push_back({q, normal_vector(rng, 3), false});
  s.end_pose_base = SE3(random_rotation(rng), normal_vector(rng, 3));
  s.exports_end_velocity = s.exports_start_velocity = true;
  s.end_velocity = normal_vector(rng, 6);
  s.start_velocity = normal_vector(rng, 6);
  const Eigen::Index cols = s.exported_columns();
  ASSERT_EQ(cols, 3 * m + 18);
  const Eigen::MatrixXd R = correlated_error(rng, cols, 0.1).sqrt_information;
  const Eigen::VectorXd offset = normal_vector(rng, R.rows());
  const std::unique_ptr<ceres::CostFunction> cost(make_submap_joining_cost(s, R, true, true, true, 1e-2, offset));
  ASSERT_EQ(cost->num_residuals(), R.rows() + 1);  // the scale row
  std::vector<std::vector<double>> blocks{sim3_block(rng, -0.3), sim3_block(rng, 0.2)};
  for (int b = 0; b < 2; ++b) blocks.push_back(euclidean_block(normal_vector(rng, 6)));
  for (int q = 0; q < m; ++q) blocks.push_back(euclidean_block(2.0 * normal_vector(rng, 3)));
  expect_jacobians_match_central_differences(*cost, blocks, 2, "velocity links");
}

// A record's factor with the velocity columns marginalised is the Schur complement over the rest,
// and the offset goes through the same transformation (the minimum over the dropped columns of
// |R·e + b|² is |R'·e' + b'|² plus a constant).
TEST(SubmapJoiningMarginalisation, JoiningFactorCarriesTheOffset) {
  std::mt19937_64 rng(8);
  Submap s;
  for (int q = 0; q < 3; ++q) s.features.push_back({q, normal_vector(rng, 3), false});
  s.exports_end_velocity = s.exports_start_velocity = true;
  const Eigen::Index n = s.exported_columns(), kept = 9 + 6;
  s.sqrt_information = correlated_error(rng, n, 1.0).sqrt_information;
  s.sqrt_information_offset = normal_vector(rng, n);
  Eigen::VectorXd b;
  const Eigen::MatrixXd M = joining_factor(s, true, false, false, &b);
  ASSERT_EQ(M.cols(), kept);
  ASSERT_EQ(b.size(), M.rows());
  // Information: Λ' = Schur complement of the velocity block.
  const Eigen::MatrixXd L = s.sqrt_information.transpose() * s.sqrt_information;
  const Eigen::MatrixXd Lvv = L.bottomRightCorner(n - kept, n - kept);
  const Eigen::MatrixXd schur = L.topLeftCorner(kept, kept) -
                                L.topRightCorner(kept, n - kept) * Lvv.ldlt().solve(L.bottomLeftCorner(n - kept, kept));
  EXPECT_LT(relative_max_diff(M.transpose() * M, schur), 1e-10);
  // Gradient at e' = 0: R'ᵀb' equals the reduced gradient of the full problem.
  const Eigen::VectorXd g = s.sqrt_information.transpose() * s.sqrt_information_offset;
  const Eigen::VectorXd reduced = g.head(kept) - L.topRightCorner(kept, n - kept) * Lvv.ldlt().solve(g.tail(n - kept));
  EXPECT_LT(relative_max_diff(M.transpose() * b, reduced), 1e-10);
  // Nothing marginalised: the record's own factor and offset.
  const Eigen::MatrixXd all = joining_factor(s, true, true, true, &b);
  EXPECT_EQ(max_abs_diff(all, s.sqrt_information), 0.0);
  EXPECT_EQ(max_abs_diff(b, s.sqrt_information_offset), 0.0);
}

// --- 3. marginalisation ------------------------------------------------------------------

Eigen::MatrixXd schur_features(const Eigen::MatrixXd& R, Eigen::Index f) {
  const Eigen::MatrixXd Lambda = R.transpose() * R;
  const Eigen::MatrixXd pp_pinv = Lambda.bottomRightCorner(6, 6).completeOrthogonalDecomposition().pseudoInverse();
  return Lambda.topLeftCorner(f, f) - Lambda.topRightCorner(f, 6) * pp_pinv * Lambda.bottomLeftCorner(6, f);
}

TEST(SubmapJoiningMarginalisation, FactorIsTheSchurComplement) {
  std::mt19937_64 rng(21);
  const Eigen::Index f = 15;
  // Full rank, dense coupling.
  const Eigen::MatrixXd R = correlated_error(rng, f + 6, 1.0).sqrt_information;
  Eigen::MatrixXd M = marginalise_end_pose(R, 5);
  ASSERT_EQ(M.cols(), f);
  EXPECT_LE(M.rows(), f);
  EXPECT_TRUE(M.isUpperTriangular(0.0));
  EXPECT_LT(relative_max_diff(M.transpose() * M, schur_features(R, f)), 1e-12);
  // A rank-3 pose block (only three rows touch it), as a degenerate export would give.
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(f + 2, f + 6);
  D.topLeftCorner(f, f) = R.topLeftCorner(f, f);
  for (int k = 0; k < 3; ++k) D.row(f - 1 + k).tail(6) = normal_vector(rng, 6).transpose();
  M = marginalise_end_pose(D, 5);
  EXPECT_LE(M.rows(), f);
  EXPECT_LT(relative_max_diff(M.transpose() * M, schur_features(D, f)), 1e-10);
  // Wrong shape, non-finite: empty, no throw.
  EXPECT_EQ(marginalise_end_pose(R.leftCols(f), 5).size(), 0);
  Eigen::MatrixXd bad = R;
  bad(0, 0) = std::nan("");
  EXPECT_EQ(marginalise_end_pose(bad, 5).size(), 0);
}

// Two submaps; the second has no next base. With its factor block-diagonal, whatever its
// end-pose block holds must not change the result (the columns are dropped); with a dense
// factor, the result equals that of the block-diagonal factor [M 0; 0 I] built from the
// Schur complement M, i.e. the marginal is what is used.
TEST(SubmapJoiningMarginalisation, SubmapWithoutNextBaseUsesTheMarginal) {
  std::mt19937_64 rng(13);
  const Sim3 T1(random_rotation(rng), Eigen::Vector3d(2, 0, 1), 1.3);
  std::vector<Submap> submaps(2);
  std::map<long, Eigen::Vector3d> X;
  for (long j = 0; j < 8; ++j) X[j] = 3.0 * normal_vector(rng, 3);
  for (int i = 0; i < 2; ++i) {
    const Sim3 T = i == 0 ? Sim3() : T1;
    std::vector<long> ids;
    std::vector<Eigen::Vector3d> base;
    for (long j = 4 * i; j < 4 * i + 6 && j < 8; ++j) {  // submap 0 sees 0–5, submap 1 sees 4–7
      ids.push_back(j);
      base.push_back(T.inverse() * X[j]);
    }
    const CorrelatedError err = correlated_error(rng, 3 * static_cast<Eigen::Index>(ids.size()) + 6, 0.03);
    fill_submap(&submaps[i], ids, base, rigid_part(i == 0 ? T1 : Sim3()), err.draw);
    submaps[i].id = i;
    submaps[i].previous_id = i - 1;
    submaps[i].sqrt_information = err.sqrt_information;
  }
  const std::map<long, Sim3> bases = {{0, Sim3()}, {1, Sim3(T1.rotation(), T1.translation() + Eigen::Vector3d(0.1, 0.1, 0), 1.2)}};
  const JoiningOptions options = tight_options();
  const auto join = [&](const Eigen::MatrixXd& R_last) {
    std::vector<Submap> s = submaps;
    s[1].sqrt_information = R_last;
    return join_submaps(s, bases, {}, options);
  };
  const auto compare = [](const JoiningResult& a, const JoiningResult& b) {
    double d = 0.0;
    for (const auto& [id, x] : a.landmarks) d = std::max(d, max_abs_diff(x, b.landmarks.at(id)));
    for (const auto& [id, T] : a.bases) d = std::max(d, (T.inverse() * b.bases.at(id)).log().cwiseAbs().maxCoeff());
    return d;
  };
  const Eigen::MatrixXd dense = submaps[1].sqrt_information;  // 12 + 6 columns
  Eigen::MatrixXd block_a = Eigen::MatrixXd::Zero(18, 18), block_b = block_a;
  block_a.topLeftCorner(12, 12) = dense.topLeftCorner(12, 12);
  block_b.topLeftCorner(12, 12) = dense.topLeftCorner(12, 12);
  block_a.bottomRightCorner(6, 6) = dense.bottomRightCorner(6, 6);
  block_b.bottomRightCorner(6, 6) = 10.0 * correlated_error(rng, 6, 1.0).sqrt_information;
  const JoiningResult a = join(block_a), b = join(block_b);
  ASSERT_EQ(a.status, JoiningStatus::kConverged) << a.message;
  EXPECT_EQ(a.submaps_marginalised, 1);
  // The same cost function twice, minimised: the minimiser can only tell points apart by their
  // cost, which rounding resolves to ~ε·cost, so the answers agree to ~√ε (1.5e-8), not to ε.
  // The bound is a few √ε: the ASan build (no FMA) measured 3.6e-8 where the native one stays
  // under 1e-8; columns that were not dropped would move the answer by the noise, ~1e-2.
  const double dropped = compare(a, b);
  EXPECT_LT(dropped, 1e-7);
  // Directly: the last submap's contribution at the solution is |R_ff·e_f|², the features alone.
  Eigen::VectorXd e_f(12);
  for (int q = 0; q < 4; ++q) {
    const SubmapFeature& f = submaps[1].features[q];
    e_f.segment<3>(3 * q) = f.position_base - a.bases.at(1).inverse() * a.landmarks.at(f.id);
  }
  const double chi2_features = (dense.topLeftCorner(12, 12) * e_f).squaredNorm();
  EXPECT_LT(std::abs(a.submap_chi2.at(1) - chi2_features), 1e-12 * chi2_features);

  Eigen::MatrixXd from_marginal = Eigen::MatrixXd::Zero(18, 18);
  const Eigen::MatrixXd M = marginalise_end_pose(dense, 4);
  from_marginal.topLeftCorner(M.rows(), 12) = M;
  from_marginal.bottomRightCorner(6, 6).setIdentity();
  const JoiningResult c = join(dense), d = join(from_marginal);
  ASSERT_EQ(c.status, JoiningStatus::kConverged) << c.message;
  const double marginal = compare(c, d);
  EXPECT_LT(marginal, 1e-8);
  EXPECT_GT(compare(c, a), 1e-6);  // the coupling mattered: dropping columns alone would be wrong
  std::printf("  marginal: block-diagonal pose block ignored to %.2e, dense ≡ its marginal to %.2e\n", dropped, marginal);
}

// --- 2. a monocular loop of 20 submaps (tests/support/joining_scenes.hpp) -----------------------

TEST(SubmapJoiningLoop, NoiseFreeLoopRecoversTheTruth) {
  const LoopScene scene = make_loop(20, 0.0, 1);
  long loops = 0;
  const Estimate start = pose_graph_estimate(scene, &loops);
  const JoiningResult r = join_submaps(scene.submaps, start.bases, start.landmarks, without_scale_row(tight_options()));
  ASSERT_EQ(r.status, JoiningStatus::kConverged) << r.message;
  const Errors before = errors_of(scene, start.bases, start.landmarks), after = errors_of(scene, r.bases, r.landmarks);
  std::printf("  noise-free: landmarks %.2e → %.2e m, positions %.2e → %.2e m, %d iterations\n", before.landmark,
              after.landmark, before.position, after.position, r.iterations);
  EXPECT_LT(after.position, 1e-8);
  EXPECT_LT(after.rotation, 1e-9);
  EXPECT_LT(after.log_scale, 1e-9);
  EXPECT_LT(after.landmark, 1e-8);
}

TEST(SubmapJoiningLoop, JoiningBeatsThePoseGraphOnANoisyLoop) {
  const LoopScene scene = make_loop(20, 1.0, 2);
  long loops = 0;
  const Estimate start = pose_graph_estimate(scene, &loops);
  const JoiningResult r = join_submaps(scene.submaps, start.bases, start.landmarks, without_scale_row());
  ASSERT_EQ(r.status, JoiningStatus::kConverged) << r.message;
  EXPECT_EQ(r.submaps_with_end_pose, 19);
  EXPECT_EQ(r.submaps_marginalised, 1);
  EXPECT_EQ(r.fixed_base_ids, std::vector<long>{0});
  const Errors before = errors_of(scene, start.bases, start.landmarks), after = errors_of(scene, r.bases, r.landmarks);
  std::printf("  20 submaps (%ld loop(s) in the pose graph), RMS pose graph → joined:\n"
              "    positions %.4f → %.4f m, rotations %.5f → %.5f rad, log-scale %.4f → %.4f,"
              " landmarks %.4f → %.4f m\n    cost %.1f → %.1f in %d iterations, %.1f ms\n",
              loops, before.position, after.position, before.rotation, after.rotation, before.log_scale,
              after.log_scale, before.landmark, after.landmark, r.initial_cost, r.final_cost, r.iterations,
              r.solve_time_ms);
  RecordProperty("solve_time_ms", std::to_string(r.solve_time_ms));
  EXPECT_LT(after.position, before.position);
  EXPECT_LT(after.rotation, before.rotation);
  EXPECT_LT(after.log_scale, before.log_scale);
  EXPECT_LT(after.landmark, before.landmark);
  // What is left is the drift of a 20-step chain (a few mrad per hand-off, 10 m radius), and it
  // should be what the joined covariance predicts, not more.
  JoiningOptions with_covariance;
  with_covariance.compute_landmark_covariances = true;
  const JoiningResult rc = join_submaps(scene.submaps, start.bases, start.landmarks, without_scale_row(with_covariance));
  ASSERT_TRUE(rc.covariances_computed) << rc.message;
  double trace = 0.0;
  for (const auto& [id, C] : rc.landmark_covariances) trace += C.trace();
  const double predicted = std::sqrt(trace / static_cast<double>(rc.landmark_covariances.size()));
  // Each whitened residual is a χ² with as many DoF as rows; the total should be near their sum.
  double chi2 = 0.0, dof = 0.0;
  for (const Submap& s : scene.submaps) dof += static_cast<double>(s.sqrt_information.rows());
  for (const auto& [id, c] : r.submap_chi2) chi2 += c;
  dof -= 7.0 * 19 + 3.0 * static_cast<double>(r.landmarks.size()) + 6.0;  // minus the estimated ones
  std::printf("    predicted landmark RMS %.4f m; χ² %.1f for %.0f DoF\n", predicted, chi2, dof);
  EXPECT_LT(after.landmark, 3.0 * predicted);
  EXPECT_LT(chi2, dof + 5.0 * std::sqrt(2.0 * dof));
}

// The last submap's end is marginalised in the problem, then estimated from its own factor with
// the solution held: on a noise-free loop it is the true end; on a noisy one no small move of it
// lowers that factor's cost (the optimality of a least-squares solution, checked numerically).
TEST(SubmapJoiningLoop, FreeEndOfTheLastSubmapIsItsFactorsBest) {
  for (const double noise : {0.0, 1.0}) {
    LoopScene scene = make_loop(20, noise, 3);
    if (noise > 0.0) {
      // The scene's exports are diagonal, where the end pose shares nothing with the features
      // and stays where the filter put it; a correlated one (as a filter's is) lets it move.
      std::mt19937_64 rng(5);
      Submap& last = scene.submaps.back();
      last.sqrt_information = correlated_error(rng, last.sqrt_information.cols(), 0.02).sqrt_information;
    }
    long loops = 0;
    const Estimate start = pose_graph_estimate(scene, &loops);
    const JoiningOptions o = without_scale_row(tight_options());
    const JoiningResult r = join_submaps(scene.submaps, start.bases, start.landmarks, o);
    ASSERT_EQ(r.status, JoiningStatus::kConverged) << r.message;
    ASSERT_EQ(r.free_end_poses.size(), 1u);
    const Submap& last = scene.submaps.back();
    const Sim3 end = r.free_end_poses.at(last.id);
    if (noise == 0.0) {
      const Sim3 truth = scene.truth.back() * Sim3::from_se3(last.end_pose_base);
      EXPECT_LT(max_abs_diff(end.translation(), truth.translation()), 1e-7);
      EXPECT_LT(max_abs_diff(end.rotation().matrix(), truth.rotation().matrix()), 1e-8);
      continue;
    }
    Eigen::VectorXd offset;
    const Eigen::MatrixXd F = joining_factor(last, true, false, false, &offset);
    std::unique_ptr<ceres::CostFunction> cost(make_submap_joining_cost(last, F, true, false, false, 0.0, offset));
    double base[8], next[8];
    sim3_to_parameters(r.bases.at(last.id), base);
    std::vector<Eigen::Vector3d> landmarks;
    for (const SubmapFeature& f : last.features) landmarks.push_back(r.landmarks.at(f.id));
    const auto cost_at = [&](const Sim3& T) {
      sim3_to_parameters(T, next);
      std::vector<const double*> blocks{base, next};
      for (const Eigen::Vector3d& X : landmarks) blocks.push_back(X.data());
      Eigen::VectorXd residual(F.rows());
      EXPECT_TRUE(cost->Evaluate(blocks.data(), residual.data(), nullptr));
      return residual.squaredNorm();
    };
    const double best = cost_at(end);
    std::mt19937_64 rng(9);
    for (int trial = 0; trial < 20; ++trial) {
      Vector7d step = 1e-3 * normal_vector(rng, 7);
      step(6) = 0.0;  // the end's own scale is not measured (no scale row here)
      EXPECT_GE(cost_at(end * Sim3::exp(step)), best * (1.0 - 1e-9)) << trial;
    }
    // Rigidly attached, the end would sit where the filter put it: a worse fit.
    EXPECT_GT(cost_at(r.bases.at(last.id) * Sim3::from_se3(last.end_pose_base)), best);
  }
}

// A loop whose shared points carry different ids in the two submaps (as a descriptor match
// gives them): without ties the copies stay apart; tied, they meet and the bases are the join
// by id's; one wrong tie, metres off, barely moves them (the Cauchy loss).
TEST(SubmapJoiningLoop, TiesCloseALoopBetweenDifferentIds) {
  const LoopScene scene = make_loop(20, 1.0, 6);
  long loops = 0;
  const Estimate start = pose_graph_estimate(scene, &loops);
  const JoiningOptions o = without_scale_row();
  const JoiningResult by_id = join_submaps(scene.submaps, start.bases, start.landmarks, o);
  ASSERT_EQ(by_id.status, JoiningStatus::kConverged) << by_id.message;
  // The last submap sees submap 0's points (ids 0…11) again: rename its copies.
  std::vector<Submap> renamed = scene.submaps;
  std::vector<LandmarkTie> ties;
  for (SubmapFeature& f : renamed.back().features)
    if (f.id < 100) {
      ties.push_back({f.id, f.id + 100000, 0.02});
      f.id += 100000;
    }
  ASSERT_EQ(ties.size(), 12u);
  const JoiningResult open = join_submaps(renamed, start.bases, start.landmarks, o);
  const JoiningResult tied = join_submaps(renamed, start.bases, start.landmarks, o, ties);
  ASSERT_EQ(tied.status, JoiningStatus::kConverged) << tied.message;
  const double e_id = errors_of(scene, by_id.bases, by_id.landmarks).position;
  const double e_open = errors_of(scene, open.bases, start.landmarks).position;
  const double e_tied = errors_of(scene, tied.bases, by_id.landmarks).position;
  std::printf("  base RMS: by id %.4f, ids renamed %.4f, renamed and tied %.4f m\n", e_id, e_open, e_tied);
  // Tied, the two copies of each point sit together and the bases are the join by id's.
  double gap_open = 0.0, gap_tied = 0.0;
  for (const LandmarkTie& t : ties) {
    gap_open = std::max(gap_open, (open.landmarks.at(t.a) - open.landmarks.at(t.b)).norm());
    gap_tied = std::max(gap_tied, (tied.landmarks.at(t.a) - tied.landmarks.at(t.b)).norm());
  }
  std::printf("  largest gap between tied copies: %.4f m untied, %.4f m tied\n", gap_open, gap_tied);
  EXPECT_GT(gap_open, 2.0 * gap_tied);
  EXPECT_NEAR(e_tied, e_id, 0.05 * e_id);
  EXPECT_GT(std::abs(e_tied - e_open), 0.05 * e_open);
  // A wrong tie between two points metres apart.
  std::vector<LandmarkTie> with_wrong = ties;
  with_wrong.push_back({100 * 10 + 3, 100000 + 5, 0.02});
  const JoiningResult wrong = join_submaps(renamed, start.bases, start.landmarks, o, with_wrong);
  ASSERT_EQ(wrong.status, JoiningStatus::kConverged) << wrong.message;
  EXPECT_NEAR(errors_of(scene, wrong.bases, by_id.landmarks).position, e_tied, 0.05 * e_tied);
}

// The same renamed loop closed by the pose graph's own loop edge between the two bases
// (BaseEdge), as the join takes a descriptor loop by default: the loop closes, the edge's χ²
// at the solution passes the pose graph's gate, and an edge naming no submap of the problem is
// skipped and counted, leaving the solve as it was without it.
TEST(SubmapJoiningLoop, BaseEdgeClosesALoopBetweenDifferentIds) {
  const LoopScene scene = make_loop(20, 1.0, 6);
  GlobalMapper mapper;
  for (const Submap& s : scene.submaps) mapper.add_submap(s);
  const std::vector<LoopEdge> loops = mapper.accepted_loop_edges();
  // Submap 19 sees submap 0's points, which submap 1 also holds (its hand-off): two loops.
  ASSERT_EQ(loops.size(), 2u);
  long closed = 0;
  const Estimate start = pose_graph_estimate(scene, &closed);
  const JoiningOptions o = without_scale_row();
  std::vector<Submap> renamed = scene.submaps;
  for (SubmapFeature& f : renamed.back().features)
    if (f.id < 100) f.id += 100000;
  std::vector<BaseEdge> edge;
  for (const LoopEdge& e : loops) edge.push_back({e.old_id, e.new_id, e.T_old_new, e.sqrt_information});
  const JoiningResult open = join_submaps(renamed, start.bases, start.landmarks, o);
  const JoiningResult closed_by_edge = join_submaps(renamed, start.bases, start.landmarks, o, {}, edge);
  ASSERT_EQ(closed_by_edge.status, JoiningStatus::kConverged) << closed_by_edge.message;
  EXPECT_EQ(closed_by_edge.base_edges, 2);
  ASSERT_EQ(closed_by_edge.base_edge_chi2.size(), 2u);
  const double e_open = errors_of(scene, open.bases, start.landmarks).position;
  const double e_edge = errors_of(scene, closed_by_edge.bases, start.landmarks).position;
  const double e_graph = errors_of(scene, start.bases, start.landmarks).position;
  std::printf("  base RMS: pose graph %.4f, ids renamed %.4f, renamed with the loop edge %.4f m; edge χ² %.2f\n",
              e_graph, e_open, e_edge, closed_by_edge.base_edge_chi2[0].chi2);
  double gap_open = 0.0, gap_edge = 0.0;
  for (long id = 0; id < 12; ++id) {
    gap_open = std::max(gap_open, (open.landmarks.at(id) - open.landmarks.at(id + 100000)).norm());
    gap_edge = std::max(gap_edge, (closed_by_edge.landmarks.at(id) - closed_by_edge.landmarks.at(id + 100000)).norm());
  }
  std::printf("  largest gap between the two copies of a point: %.4f m open, %.4f m with the edge\n", gap_open, gap_edge);
  EXPECT_GT(gap_open, 2.0 * gap_edge);
  EXPECT_LT(e_edge, e_graph);
  for (const JoiningResult::BaseEdgeChi2& c : closed_by_edge.base_edge_chi2)
    EXPECT_LT(c.chi2, 18.48);  // χ²₇(0.99), the pose graph's gate
  // Against a wrong edge (the loop's relative pose a metre off) the χ² tells.
  std::vector<BaseEdge> wrong = edge;
  wrong[0].T_from_to = Sim3(SO3(), Eigen::Vector3d(1.0, 0.0, 0.0), 1.0) * wrong[0].T_from_to;
  const JoiningResult bent = join_submaps(renamed, start.bases, start.landmarks, o, {}, wrong);
  ASSERT_EQ(bent.base_edge_chi2.size(), 2u);
  EXPECT_GT(bent.base_edge_chi2[0].chi2, 10.0 * closed_by_edge.base_edge_chi2[0].chi2);
  std::vector<BaseEdge> unknown{edge[0]};
  unknown[0].to_id = 999;
  const JoiningResult skipped = join_submaps(renamed, start.bases, start.landmarks, o, {}, unknown);
  EXPECT_EQ(skipped.base_edges, 0);
  EXPECT_EQ(skipped.base_edges_skipped, 1);
  for (const auto& [id, T] : open.bases)
    EXPECT_EQ(max_abs_diff(skipped.bases.at(id).translation(), T.translation()), 0.0) << id;
}

// --- 4. determinism and bad input -------------------------------------------------------

TEST(SubmapJoiningLoop, BitIdenticalForTheSameInput) {
  const LoopScene scene = make_loop(20, 1.0, 4);
  long loops = 0;
  const Estimate start = pose_graph_estimate(scene, &loops);
  const JoiningResult a = join_submaps(scene.submaps, start.bases, start.landmarks, without_scale_row());
  const JoiningResult b = join_submaps(scene.submaps, start.bases, start.landmarks, without_scale_row());
  ASSERT_EQ(a.status, JoiningStatus::kConverged);
  EXPECT_EQ(std::memcmp(&a.final_cost, &b.final_cost, sizeof(double)), 0);
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_TRUE(a.bases.at(0).matrix() == start.bases.at(0).matrix());  // the gauge, exactly as given
  for (const auto& [id, T] : a.bases) {
    double x[8], y[8];
    sim3_to_parameters(T, x);
    sim3_to_parameters(b.bases.at(id), y);
    EXPECT_EQ(std::memcmp(x, y, sizeof(x)), 0) << id;
  }
  for (const auto& [id, X] : a.landmarks) EXPECT_EQ(std::memcmp(X.data(), b.landmarks.at(id).data(), 3 * sizeof(double)), 0) << id;
}

TEST(SubmapJoiningInput, BadSubmapsAreSkippedAndPartsGetTheirOwnGauge) {
  EXPECT_EQ(join_submaps({}, {}, {}).status, JoiningStatus::kInvalidInput);
  LoopScene scene = make_loop(6, 1.0, 9);
  // Submap 3 starts after a lost track and shares nothing with 0–2 (neither the hand-off nor,
  // in 5, the loop): two parts, two gauges.
  scene.submaps[3].previous_id = -1;
  for (SubmapFeature& f : scene.submaps[3].features)
    if (f.id / 100 == 2) f.id += 10000;
  for (SubmapFeature& f : scene.submaps[5].features)
    if (f.id / 100 == 0) f.id += 20000;
  std::map<long, Sim3> bases;
  for (std::size_t k = 0; k < scene.truth.size(); ++k) bases[static_cast<long>(k)] = scene.truth[k];
  std::vector<Submap> submaps = scene.submaps;
  Submap no_base = submaps[5];
  no_base.id = 42;
  Submap bad_shape = submaps[4];
  bad_shape.id = 43;
  bad_shape.sqrt_information.conservativeResize(Eigen::NoChange, bad_shape.sqrt_information.cols() - 1);
  Submap not_finite = submaps[4];
  not_finite.id = 44;
  not_finite.features[0].position_base.x() = std::nan("");
  bases[43] = bases[44] = Sim3();
  submaps.insert(submaps.end(), {no_base, bad_shape, not_finite});
  std::map<long, Eigen::Vector3d> landmarks = {{0, Eigen::Vector3d::Constant(std::nan(""))}};
  const JoiningResult r = join_submaps(submaps, bases, landmarks, without_scale_row());
  ASSERT_EQ(r.status, JoiningStatus::kConverged) << r.message;
  EXPECT_EQ(r.skipped_submap_ids, (std::vector<long>{42, 43, 44}));
  EXPECT_EQ(r.fixed_base_ids, (std::vector<long>{0, 3}));
  EXPECT_EQ(r.submaps_marginalised, 2);  // 2 (its successor lost track) and 5 (the last)
  EXPECT_EQ(r.landmarks_initialised_from_submap, static_cast<long>(r.landmarks.size()));
  JoiningOptions bad;
  bad.solver.threads = 0;
  EXPECT_EQ(join_submaps(scene.submaps, bases, {}, bad).status, JoiningStatus::kInvalidInput);
}

}  // namespace
}  // namespace srslam
