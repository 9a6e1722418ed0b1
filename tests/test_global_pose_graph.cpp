// The global layer's Sim(3) pose graph and loop verifier.
//
// The manifold and the residual are checked against central differences; the graph on
// synthetic loops whose truth is known (noise-free: the truth to 1e-9; noisy with scale
// drift: better than dead reckoning), a false loop among good ones (the χ² gate), and the
// gauge. RANSAC on correspondences generated from a known similarity. All seeded.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "global/graph/sim3_ceres.hpp"
#include "global/graph/sim3_pose_graph.hpp"
#include "global/loops/sim3_ransac.hpp"
#include "tests/support/numeric_support.hpp"

namespace srslam {
namespace {


Vector7d gaussian7(std::mt19937_64& rng, const Vector7d& sigma) {
  std::normal_distribution<double> g(0.0, 1.0);
  Vector7d v;
  for (int k = 0; k < 7; ++k) v(k) = sigma(k) * g(rng);
  return v;
}

Vector7d sigmas(double rho, double phi, double sigma) {
  Vector7d s;
  s << rho, rho, rho, phi, phi, phi, sigma;
  return s;
}

Matrix7d sqrt_information_of(const Vector7d& sigma) { return sigma.cwiseInverse().asDiagonal(); }

// How far an estimate is from the truth, as the size of the error's logarithm.
double pose_error(const Sim3& truth, const Sim3& estimate) {
  return (truth.inverse() * estimate).log().norm();
}

// Bases on `laps` turns of a circle of radius 10 m with some height and a scale that varies
// along the way, as a monocular run's submaps would have.
std::vector<Sim3> circle_truth(int nodes, int laps) {
  std::vector<Sim3> T;
  for (int k = 0; k < nodes; ++k) {
    const double a = 2.0 * kPi * laps * k / nodes;
    const Eigen::Vector3d t(10.0 * std::cos(a), 10.0 * std::sin(a), 0.5 * std::sin(3.0 * a));
    const SO3 R = SO3::exp(Eigen::Vector3d(0.05 * std::sin(a), 0.1, a + 0.5 * kPi));
    T.emplace_back(R, t, std::exp(0.3 * std::sin(a)));
  }
  return T;
}

Sim3 relative(const std::vector<Sim3>& T, int i, int j) { return T[i].inverse() * T[j]; }

PoseGraphEdge make_edge(int i, int j, const Sim3& Z, const Vector7d& sigma, PoseGraphEdgeKind kind) {
  PoseGraphEdge e;
  e.from_id = i;
  e.to_id = j;
  e.measurement = Z;
  e.sqrt_information = sqrt_information_of(sigma);
  e.kind = kind;
  return e;
}

// Dead reckoning from the first true base through the measured odometry.
std::vector<Sim3> chain(const Sim3& first, const std::vector<Sim3>& odometry) {
  std::vector<Sim3> T{first};
  for (const Sim3& Z : odometry) T.push_back(T.back() * Z);
  return T;
}

// --- manifold and residual -------------------------------------------------------------

std::vector<Sim3> sample_poses() {
  std::mt19937_64 rng(11);
  std::vector<Sim3> out;
  for (int k = 0; k < 8; ++k) out.push_back(Sim3::exp(gaussian7(rng, sigmas(2.0, 1.0, 0.5))));
  out.push_back(Sim3(SO3::exp(Eigen::Vector3d(0.0, 0.0, kPi - 1e-3)), Eigen::Vector3d(1, 2, 3), 0.2));
  return out;
}

TEST(Sim3Manifold, PlusAndMinusAreInverse) {
  const Sim3Manifold manifold;
  std::mt19937_64 rng(5);
  for (const Sim3& T : sample_poses()) {
    double x[8], y[8], back[8];
    sim3_to_parameters(T, x);
    const Vector7d delta = gaussian7(rng, sigmas(0.5, 0.4, 0.3));
    ASSERT_TRUE(manifold.Plus(x, delta.data(), y));
    // Plus is T·Exp(δ).
    EXPECT_LT(max_abs_diff(sim3_from_parameters(y).matrix(), (T * Sim3::exp(delta)).matrix()), 1e-12);
    Vector7d d;
    ASSERT_TRUE(manifold.Minus(y, x, d.data()));
    EXPECT_LT(max_abs_diff(d, delta), 1e-12);
    ASSERT_TRUE(manifold.Plus(x, d.data(), back));
    EXPECT_LT(max_abs_diff(Eigen::Map<Eigen::Matrix<double, 8, 1>>(back),
                           Eigen::Map<Eigen::Matrix<double, 8, 1>>(y)), 1e-12);
    const Vector7d zero = Vector7d::Zero();
    ASSERT_TRUE(manifold.Plus(x, zero.data(), y));
    EXPECT_LT(max_abs_diff(Eigen::Map<Eigen::Matrix<double, 8, 1>>(y),
                           Eigen::Map<Eigen::Matrix<double, 8, 1>>(x)), 1e-15);
  }
}

TEST(Sim3Manifold, JacobiansMatchCentralDifferences) {
  const Sim3Manifold manifold;
  constexpr double h = 1e-6;
  for (const Sim3& T : sample_poses()) {
    double x[8];
    sim3_to_parameters(T, x);
    Eigen::Matrix<double, 8, 7, Eigen::RowMajor> plus_J;
    Eigen::Matrix<double, 7, 8, Eigen::RowMajor> minus_J;
    ASSERT_TRUE(manifold.PlusJacobian(x, plus_J.data()));
    ASSERT_TRUE(manifold.MinusJacobian(x, minus_J.data()));

    Matrix87d plus_numeric;
    for (int k = 0; k < 7; ++k) {
      Vector7d d = Vector7d::Zero();
      double xp[8], xm[8];
      d(k) = h;
      ASSERT_TRUE(manifold.Plus(x, d.data(), xp));
      d(k) = -h;
      ASSERT_TRUE(manifold.Plus(x, d.data(), xm));
      for (int r = 0; r < 8; ++r) plus_numeric(r, k) = (xp[r] - xm[r]) / (2.0 * h);
    }
    EXPECT_LT(max_abs_diff(plus_J, plus_numeric), 1e-8);

    // Minus in every ambient direction, including the quaternion's radial one, where the
    // exact derivative is zero because a block is read through its normalised quaternion.
    Matrix78d minus_numeric;
    for (int k = 0; k < 8; ++k) {
      double yp[8], ym[8];
      std::copy(x, x + 8, yp);
      std::copy(x, x + 8, ym);
      yp[k] += h;
      ym[k] -= h;
      Vector7d dp, dm;
      ASSERT_TRUE(manifold.Minus(yp, x, dp.data()));
      ASSERT_TRUE(manifold.Minus(ym, x, dm.data()));
      minus_numeric.col(k) = (dp - dm) / (2.0 * h);
    }
    EXPECT_LT(max_abs_diff(minus_J, minus_numeric), 1e-8);
    EXPECT_LT(max_abs_diff(minus_J * plus_J, Matrix7d::Identity()), 1e-14);
  }
}

TEST(Sim3Manifold, RefusesInvalidBlocks) {
  const Sim3Manifold manifold;
  double x[8] = {0, 0, 0, 0, 0, 0, 1, -1.0};  // negative scale
  double y[8];
  const Vector7d zero = Vector7d::Zero();
  EXPECT_FALSE(manifold.Plus(x, zero.data(), y));
  x[7] = 1.0;
  x[6] = 0.0;  // zero quaternion
  EXPECT_FALSE(manifold.Plus(x, zero.data(), y));
  x[6] = 1.0;
  Vector7d bad = Vector7d::Zero();
  bad(2) = std::nan("");
  EXPECT_FALSE(manifold.Plus(x, bad.data(), y));
}

TEST(Sim3Residual, RightJacobianInvertsTheLogarithmToFirstOrder) {
  std::mt19937_64 rng(17);
  constexpr double h = 1e-6;
  for (const Sim3& T : sample_poses()) {
    const Vector7d zeta = T.log();
    const Matrix7d Jr_inv = sim3_right_jacobian(zeta).inverse();
    Matrix7d numeric;
    for (int k = 0; k < 7; ++k) {
      Vector7d e = Vector7d::Zero();
      e(k) = h;
      numeric.col(k) = ((T * Sim3::exp(e)).log() - (T * Sim3::exp(-e)).log()) / (2.0 * h);
    }
    EXPECT_LT(max_abs_diff(Jr_inv, numeric), 1e-7) << zeta.transpose();
  }
  // At ζ = 0 it is the identity.
  EXPECT_LT(max_abs_diff(sim3_right_jacobian(Vector7d::Zero()), Matrix7d::Identity()), 1e-15);
}

TEST(Sim3Residual, InverseJacobianSeriesAgreesWithTheQuadratureAcrossItsBoundary) {
  std::mt19937_64 rng(19);
  for (int k = 0; k < 40; ++k) {
    // Rotation and log-scale up to and beyond the series' radius of 0.5, translation up to
    // metres: the series must not lose accuracy with ρ, which enters ad(ζ) off the diagonal.
    Vector7d zeta = gaussian7(rng, sigmas(3.0, 1.0, 1.0));
    const double radius = std::sqrt(zeta(6) * zeta(6) + zeta.segment<3>(3).squaredNorm());
    const double target = 0.02 + 0.6 * k / 40.0;
    zeta.tail<4>() *= target / radius;
    const Matrix7d by_quadrature = sim3_right_jacobian(zeta).inverse();
    const Matrix7d chosen = sim3_right_jacobian_inverse(zeta);
    EXPECT_LT(max_abs_diff(chosen, by_quadrature), 1e-11 * std::max(1.0, zeta.head<3>().norm()))
        << "radius " << target;
    EXPECT_LT(max_abs_diff(chosen * sim3_right_jacobian(zeta), Matrix7d::Identity()), 1e-11 * std::max(1.0, zeta.head<3>().norm()));
  }
  // ad(ζ) generates the adjoint: Ad(Exp(ζ)) = exp(ad ζ), checked on a small ζ by its series.
  Vector7d zeta;
  zeta << 0.3, -0.2, 0.5, 0.05, -0.04, 0.03, 0.02;
  const Matrix7d ad = sim3_small_adjoint(zeta);
  Matrix7d expm = Matrix7d::Identity(), term = Matrix7d::Identity();
  for (int n = 1; n < 30; ++n) {
    term = term * ad / n;
    expm += term;
  }
  EXPECT_LT(max_abs_diff(expm, Sim3::exp(zeta).adjoint()), 1e-14);
}

TEST(Sim3Residual, CostJacobiansMatchCentralDifferencesThroughPlus) {
  const std::vector<Sim3> poses = sample_poses();
  const Sim3Manifold manifold;
  std::mt19937_64 rng(23);
  constexpr double h = 1e-6;
  for (std::size_t p = 0; p + 1 < poses.size(); ++p) {
    const Sim3 Z = poses[p].inverse() * poses[p + 1] * Sim3::exp(gaussian7(rng, sigmas(0.3, 0.2, 0.1)));
    Matrix7d L = Matrix7d::Zero();
    for (int r = 0; r < 7; ++r)
      for (int c = r; c < 7; ++c) L(r, c) = (r == c ? 2.0 : 0.3) + 0.1 * r;
    const std::unique_ptr<ceres::CostFunction> cost(Sim3RelativePoseCost::Create(Z, L));
    double xi[8], xj[8];
    sim3_to_parameters(poses[p], xi);
    sim3_to_parameters(poses[p + 1], xj);
    double* blocks[2] = {xi, xj};
    Vector7d r;
    Eigen::Matrix<double, 7, 8, Eigen::RowMajor> Ji, Jj;
    double* jac[2] = {Ji.data(), Jj.data()};
    ASSERT_TRUE(cost->Evaluate(blocks, r.data(), jac));
    EXPECT_LT(max_abs_diff(r, L * (Z.inverse() * poses[p].inverse() * poses[p + 1]).log()), 1e-12);

    for (int b = 0; b < 2; ++b) {
      Eigen::Matrix<double, 8, 7, Eigen::RowMajor> P;
      ASSERT_TRUE(manifold.PlusJacobian(blocks[b], P.data()));
      const Matrix7d tangent = (b == 0 ? Ji : Jj) * P;
      Matrix7d numeric;
      for (int k = 0; k < 7; ++k) {
        double moved[8];
        double* saved = blocks[b];
        Vector7d d = Vector7d::Zero(), rp, rm;
        blocks[b] = moved;
        d(k) = h;
        ASSERT_TRUE(manifold.Plus(saved, d.data(), moved));
        ASSERT_TRUE(cost->Evaluate(blocks, rp.data(), nullptr));
        d(k) = -h;
        ASSERT_TRUE(manifold.Plus(saved, d.data(), moved));
        ASSERT_TRUE(cost->Evaluate(blocks, rm.data(), nullptr));
        blocks[b] = saved;
        numeric.col(k) = (rp - rm) / (2.0 * h);
      }
      EXPECT_LT(max_abs_diff(tangent, numeric), 1e-6 * std::max(1.0, numeric.cwiseAbs().maxCoeff()))
          << "block " << b;
    }
  }
}

// --- pose graph ------------------------------------------------------------------------

TEST(Sim3PoseGraph, NoiseFreeOdometryAndLoopGiveTheTruth) {
  const int N = 50;
  const std::vector<Sim3> truth = circle_truth(N, 1);
  std::mt19937_64 rng(3);
  Sim3PoseGraph graph;
  // Start away from the truth so the solver has work to do.
  for (int k = 0; k < N; ++k)
    ASSERT_TRUE(graph.add_node(k, k == 0 ? truth[0] : truth[k] * Sim3::exp(gaussian7(rng, sigmas(0.3, 0.05, 0.05)))));
  const Vector7d s = sigmas(0.05, 0.01, 0.01);
  for (int k = 0; k + 1 < N; ++k)
    ASSERT_GE(graph.add_edge(make_edge(k, k + 1, relative(truth, k, k + 1), s, PoseGraphEdgeKind::kOdometry)), 0);
  ASSERT_GE(graph.add_edge(make_edge(N - 1, 0, relative(truth, N - 1, 0), s, PoseGraphEdgeKind::kLoop)), 0);

  const PoseGraphReport report = graph.optimize();
  ASSERT_EQ(report.status, PoseGraphStatus::kConverged) << report.message;
  EXPECT_TRUE(report.rejected_loop_edges.empty());
  EXPECT_EQ(report.solves, 1);
  for (int k = 0; k < N; ++k)
    EXPECT_LT(max_abs_diff(graph.pose(k)->matrix(), truth[k].matrix()), 1e-9) << "node " << k;
}

TEST(Sim3PoseGraph, LoopClosureUndoesScaleDrift) {
  const int N = 50;
  const std::vector<Sim3> truth = circle_truth(N, 1);
  std::mt19937_64 rng(7);
  const Vector7d s_odo = sigmas(0.02, 0.005, 0.01);
  Vector7d drift = Vector7d::Zero();
  drift(6) = 0.008;  // the log-scale grows by 0.008 per submap: 40 % over the loop
  std::vector<Sim3> odometry;
  for (int k = 0; k + 1 < N; ++k)
    odometry.push_back(relative(truth, k, k + 1) * Sim3::exp(drift + gaussian7(rng, s_odo)));
  const std::vector<Sim3> dead_reckoning = chain(truth[0], odometry);

  Sim3PoseGraph graph;
  for (int k = 0; k < N; ++k) ASSERT_TRUE(graph.add_node(k, dead_reckoning[k]));
  for (int k = 0; k + 1 < N; ++k)
    graph.add_edge(make_edge(k, k + 1, odometry[k], s_odo, PoseGraphEdgeKind::kOdometry));
  const Sim3 Z_loop = relative(truth, N - 1, 0);
  const long loop = graph.add_edge(make_edge(N - 1, 0, Z_loop, s_odo / 10.0, PoseGraphEdgeKind::kLoop));
  ASSERT_GE(loop, 0);

  const auto closing_error = [&](const Sim3& last, const Sim3& first) {
    return (Z_loop.inverse() * last.inverse() * first).log().norm();
  };
  const double closing_before = closing_error(dead_reckoning[N - 1], dead_reckoning[0]);
  const PoseGraphReport report = graph.optimize();
  ASSERT_EQ(report.status, PoseGraphStatus::kConverged) << report.message;
  EXPECT_FALSE(graph.is_rejected(static_cast<std::size_t>(loop)));
  EXPECT_LT(report.final_cost, report.initial_cost);
  const double closing_after = closing_error(*graph.pose(N - 1), *graph.pose(0));
  EXPECT_LT(closing_after, 0.05 * closing_before) << closing_before << " → " << closing_after;

  double error_dead_reckoning = 0.0, error_optimised = 0.0, scale_dr = 0.0, scale_opt = 0.0;
  for (int k = 0; k < N; ++k) {
    error_dead_reckoning += pose_error(truth[k], dead_reckoning[k]);
    error_optimised += pose_error(truth[k], *graph.pose(k));
    scale_dr = std::max(scale_dr, std::abs(std::log(dead_reckoning[k].scale() / truth[k].scale())));
    scale_opt = std::max(scale_opt, std::abs(std::log(graph.pose(k)->scale() / truth[k].scale())));
  }
  EXPECT_LT(error_optimised, 0.5 * error_dead_reckoning);
  EXPECT_LT(scale_opt, 0.5 * scale_dr);
  // The gauge: the lowest id is held exactly.
  EXPECT_EQ(graph.pose(0)->matrix(), dead_reckoning[0].matrix());
  ASSERT_EQ(report.fixed_node_ids.size(), 1u);
  EXPECT_EQ(report.fixed_node_ids[0], 0);
}

// Two laps of 30 bases: base k and k + 30 are at the same place, which gives true loops.
struct TwoLapScene {
  static constexpr int N = 60;
  std::vector<Sim3> truth = circle_truth(N, 2);
  Vector7d s_odo = sigmas(0.02, 0.005, 0.005);
  Vector7d s_loop = sigmas(0.05, 0.01, 0.01);
  Sim3PoseGraph graph;
  std::vector<long> good_loops;

  explicit TwoLapScene(const Sim3PoseGraphOptions& options = {}) : graph(options) {
    std::mt19937_64 rng(29);
    std::vector<Sim3> odometry;
    for (int k = 0; k + 1 < N; ++k) odometry.push_back(relative(truth, k, k + 1) * Sim3::exp(gaussian7(rng, s_odo)));
    const std::vector<Sim3> start = chain(truth[0], odometry);
    for (int k = 0; k < N; ++k) graph.add_node(100 + k, start[k]);
    for (int k = 0; k + 1 < N; ++k)
      graph.add_edge(make_edge(100 + k, 101 + k, odometry[k], s_odo, PoseGraphEdgeKind::kOdometry));
    for (int k = 2; k < 30; k += 6) {
      const Sim3 Z = relative(truth, k, k + 30) * Sim3::exp(gaussian7(rng, s_loop));
      good_loops.push_back(graph.add_edge(make_edge(100 + k, 130 + k, Z, s_loop, PoseGraphEdgeKind::kLoop)));
    }
  }
};

TEST(Sim3PoseGraph, FalseLoopIsRejectedAndTrueOnesKept) {
  TwoLapScene scene;
  // A wrong place recognition: bases 10 and 47 are 13 m apart; it claims they nearly
  // coincide, with another heading and scale.
  Vector7d wrong;
  wrong << 0.3, -0.2, 0.1, 0.0, 0.0, 0.8, 0.4;
  const long false_loop =
      scene.graph.add_edge(make_edge(110, 147, Sim3::exp(wrong), scene.s_loop, PoseGraphEdgeKind::kLoop));
  ASSERT_GE(false_loop, 0);

  const PoseGraphReport report = scene.graph.optimize();
  ASSERT_EQ(report.status, PoseGraphStatus::kConverged) << report.message;
  EXPECT_NEAR(report.chi2_threshold, 18.475307, 1e-5);
  ASSERT_EQ(report.rejected_loop_edges.size(), 1u);
  EXPECT_EQ(report.rejected_loop_edges[0], static_cast<std::size_t>(false_loop));
  EXPECT_TRUE(scene.graph.is_rejected(static_cast<std::size_t>(false_loop)));
  EXPECT_EQ(report.solves, 2);
  for (const long e : scene.good_loops) {
    EXPECT_FALSE(scene.graph.is_rejected(static_cast<std::size_t>(e)));
    EXPECT_LE(scene.graph.edge_chi2(static_cast<std::size_t>(e)), report.chi2_threshold);
  }
  // Each round restarts from the initial estimates, so the result is the graph's as if the
  // false loop had never been added.
  TwoLapScene clean;
  ASSERT_EQ(clean.graph.optimize().status, PoseGraphStatus::kConverged);
  for (int k = 0; k < TwoLapScene::N; ++k)
    EXPECT_LT(max_abs_diff(scene.graph.pose(100 + k)->matrix(), clean.graph.pose(100 + k)->matrix()), 1e-9)
        << "node " << k;
}

TEST(Sim3PoseGraph, SeveralFalseLoopsGoInOneRoundWithCauchy) {
  Sim3PoseGraphOptions options;
  options.loop_loss = RobustLoss::kCauchy;
  options.loop_loss_scale_sigmas = 2.0;
  options.reject_all_failing_per_round = true;
  TwoLapScene scene(options);
  Vector7d wrong;
  wrong << 2.0, 1.0, -0.5, 0.3, -0.2, 1.5, -0.5;
  const long f1 = scene.graph.add_edge(make_edge(104, 151, Sim3::exp(wrong), scene.s_loop, PoseGraphEdgeKind::kLoop));
  const long f2 = scene.graph.add_edge(make_edge(118, 139, Sim3::exp(-wrong), scene.s_loop, PoseGraphEdgeKind::kLoop));
  const PoseGraphReport report = scene.graph.optimize();
  ASSERT_EQ(report.status, PoseGraphStatus::kConverged) << report.message;
  std::vector<std::size_t> rejected = report.rejected_loop_edges;
  std::sort(rejected.begin(), rejected.end());
  EXPECT_EQ(rejected, (std::vector<std::size_t>{static_cast<std::size_t>(f1), static_cast<std::size_t>(f2)}));
  EXPECT_EQ(report.solves, 2);
  for (const long e : scene.good_loops) EXPECT_FALSE(scene.graph.is_rejected(static_cast<std::size_t>(e)));
}

TEST(Sim3PoseGraph, ExplicitlyChosenNodeStaysExactlyFixed) {
  TwoLapScene scene;
  const Sim3 before = *scene.graph.pose(125);
  const Sim3 lowest_before = *scene.graph.pose(100);
  ASSERT_TRUE(scene.graph.set_fixed_node(125));
  EXPECT_FALSE(scene.graph.set_fixed_node(7));
  const PoseGraphReport report = scene.graph.optimize();
  ASSERT_EQ(report.status, PoseGraphStatus::kConverged) << report.message;
  EXPECT_EQ(scene.graph.pose(125)->matrix(), before.matrix());
  ASSERT_EQ(report.fixed_node_ids.size(), 1u);
  EXPECT_EQ(report.fixed_node_ids[0], 125);
  EXPECT_GT(max_abs_diff(scene.graph.pose(100)->matrix(), lowest_before.matrix()), 1e-6);  // now free
}

TEST(Sim3PoseGraph, EachDisconnectedPartGetsItsOwnGauge) {
  // A lost track splits the run: bases 0–4 and 10–14 with no edge between them.
  const std::vector<Sim3> truth = circle_truth(15, 1);
  Sim3PoseGraph graph;
  for (int k : {0, 1, 2, 3, 4, 10, 11, 12, 13, 14}) graph.add_node(k, truth[k]);
  const Vector7d s = sigmas(0.05, 0.01, 0.01);
  for (int k : {0, 1, 2, 3, 10, 11, 12, 13})
    graph.add_edge(make_edge(k, k + 1, relative(truth, k, k + 1), s, PoseGraphEdgeKind::kOdometry));
  const PoseGraphReport report = graph.optimize();
  ASSERT_EQ(report.status, PoseGraphStatus::kConverged) << report.message;
  ASSERT_EQ(report.fixed_node_ids.size(), 2u);
  EXPECT_EQ(report.fixed_node_ids[0], 0);
  EXPECT_EQ(report.fixed_node_ids[1], 10);
}

TEST(Sim3PoseGraph, IterationLimitIsAStatusWithUsableEstimates) {
  Sim3PoseGraphOptions options;
  options.max_iterations = 1;
  TwoLapScene scene(options);
  const double chi2_before = scene.graph.edge_chi2(static_cast<std::size_t>(scene.good_loops[0]));
  const PoseGraphReport report = scene.graph.optimize();
  EXPECT_EQ(report.status, PoseGraphStatus::kIterationLimit) << report.message;
  EXPECT_EQ(report.iterations, 1);
  EXPECT_LT(report.final_cost, report.initial_cost);
  EXPECT_LT(scene.graph.edge_chi2(static_cast<std::size_t>(scene.good_loops[0])), chi2_before);
}

TEST(Sim3PoseGraph, InvalidInputIsAStatusNotACrash) {
  Sim3PoseGraph graph;
  EXPECT_TRUE(graph.add_node(1, Sim3()));
  EXPECT_FALSE(graph.add_node(1, Sim3()));                                   // repeated id
  EXPECT_FALSE(graph.add_node(2, Sim3(SO3(), Eigen::Vector3d::Zero(), 0.0)));  // s = 0
  EXPECT_TRUE(graph.add_node(3, Sim3()));
  PoseGraphEdge e = make_edge(1, 9, Sim3(), sigmas(1, 1, 1), PoseGraphEdgeKind::kOdometry);
  EXPECT_EQ(graph.add_edge(e), -1);  // unknown node
  e.to_id = 1;
  EXPECT_EQ(graph.add_edge(e), -1);  // self-edge
  e.to_id = 3;
  e.sqrt_information(2, 2) = std::nan("");
  EXPECT_EQ(graph.add_edge(e), -1);
  EXPECT_FALSE(graph.pose(2).has_value());

  Sim3PoseGraphOptions bad;
  bad.chi2_gate_probability = 1.0;
  Sim3PoseGraph bad_graph(bad);
  bad_graph.add_node(0, Sim3());
  EXPECT_EQ(bad_graph.optimize().status, PoseGraphStatus::kInvalidInput);

  // Nothing to solve is not an error.
  EXPECT_EQ(graph.optimize().status, PoseGraphStatus::kConverged);
}

// --- RANSAC ----------------------------------------------------------------------------

struct Correspondences {
  Eigen::Matrix3Xd a, b;
  std::vector<int> outliers;
};

// Points of B in a box in front of its base; A = T_A_B·B, and a fraction of A replaced by
// unrelated points.
Correspondences make_correspondences(const Sim3& T_A_B, int n, double outlier_fraction, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Correspondences c;
  c.a.resize(3, n);
  c.b.resize(3, n);
  for (int k = 0; k < n; ++k) {
    c.b.col(k) = Eigen::Vector3d(2.0 * u(rng), 1.5 * u(rng), 5.0 + 3.0 * u(rng));
    c.a.col(k) = T_A_B * Eigen::Vector3d(c.b.col(k));
  }
  const int n_out = static_cast<int>(std::lround(outlier_fraction * n));
  std::vector<int> order(n);
  for (int k = 0; k < n; ++k) order[k] = k;
  std::shuffle(order.begin(), order.end(), rng);
  c.outliers.assign(order.begin(), order.begin() + n_out);
  std::sort(c.outliers.begin(), c.outliers.end());
  for (const int k : c.outliers) c.a.col(k) = Eigen::Vector3d(10.0 * u(rng), 10.0 * u(rng), 10.0 * u(rng));
  return c;
}

const Sim3 kTrueTAB(SO3::exp(Eigen::Vector3d(0.2, -0.7, 1.1)), Eigen::Vector3d(1.5, -0.4, 2.0), 1.7);

TEST(Sim3Ransac, RecoversASimilarityWithFortyPercentOutliers) {
  const Correspondences c = make_correspondences(kTrueTAB, 100, 0.4, 41);
  Sim3RansacOptions o;
  o.inlier_threshold_m = 0.01;
  const Sim3RansacResult r = ransac_sim3(c.a, c.b, o);
  ASSERT_EQ(r.status, Sim3RansacStatus::kOk);
  EXPECT_LT(max_abs_diff(r.T_A_B.matrix(), kTrueTAB.matrix()), 1e-9);
  EXPECT_NEAR(r.T_A_B.scale(), 1.7, 1e-9);
  std::vector<int> expected;
  for (int k = 0; k < 100; ++k)
    if (!std::binary_search(c.outliers.begin(), c.outliers.end(), k)) expected.push_back(k);
  EXPECT_EQ(r.inliers, expected);
  EXPECT_LT(r.rms_error_m, 1e-9);
  EXPECT_LE(r.iterations, o.max_iterations);
}

TEST(Sim3Ransac, DepthRelativeThresholdAcceptsFarPointsWithLargerErrors) {
  Correspondences c = make_correspondences(kTrueTAB, 60, 0.0, 43);
  // Every point in A moved by 1 % of its distance from A's base: an absolute 1 cm threshold
  // cannot hold them all, 2 % of depth can.
  std::mt19937_64 rng(44);
  std::normal_distribution<double> g(0.0, 1.0);
  for (Eigen::Index k = 0; k < c.a.cols(); ++k) {
    const Eigen::Vector3d dir = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    c.a.col(k) += 0.01 * c.a.col(k).norm() * dir;
  }
  Sim3RansacOptions o;
  o.inlier_threshold_m = 0.0;
  o.inlier_threshold_per_depth = 0.03;
  const Sim3RansacResult r = ransac_sim3(c.a, c.b, o);
  ASSERT_EQ(r.status, Sim3RansacStatus::kOk);
  EXPECT_EQ(r.inliers.size(), 60u);
  EXPECT_NEAR(r.T_A_B.scale(), 1.7, 0.05);
}

TEST(Sim3Ransac, TooFewInliersOrCorrespondencesIsAStatus) {
  // Five consistent pairs among 25 unrelated ones: a model exists but is not a loop.
  Correspondences c = make_correspondences(kTrueTAB, 30, 25.0 / 30.0, 47);
  Sim3RansacOptions o;
  o.inlier_threshold_m = 0.01;
  o.min_inliers = 10;
  const Sim3RansacResult r = ransac_sim3(c.a, c.b, o);
  EXPECT_EQ(r.status, Sim3RansacStatus::kTooFewInliers);
  EXPECT_LT(static_cast<int>(r.inliers.size()), o.min_inliers);

  EXPECT_EQ(ransac_sim3(c.a.leftCols(2), c.b.leftCols(2), o).status, Sim3RansacStatus::kTooFewCorrespondences);
  EXPECT_EQ(ransac_sim3(c.a.leftCols(8), c.b.leftCols(8), o).status, Sim3RansacStatus::kTooFewCorrespondences);
  EXPECT_EQ(ransac_sim3(c.a.leftCols(8), c.b.leftCols(9), o).status, Sim3RansacStatus::kInvalidInput);
  o.min_inliers = 2;
  EXPECT_EQ(ransac_sim3(c.a, c.b, o).status, Sim3RansacStatus::kInvalidInput);
}

TEST(Sim3Ransac, DeterministicForASeed) {
  Correspondences c = make_correspondences(kTrueTAB, 80, 0.5, 53);
  std::mt19937_64 rng(54);
  std::normal_distribution<double> g(0.0, 0.003);
  for (Eigen::Index k = 0; k < c.a.cols(); ++k) c.a.col(k) += Eigen::Vector3d(g(rng), g(rng), g(rng));
  Sim3RansacOptions o;
  o.inlier_threshold_m = 0.01;
  o.seed = 99;
  const Sim3RansacResult r1 = ransac_sim3(c.a, c.b, o);
  const Sim3RansacResult r2 = ransac_sim3(c.a, c.b, o);
  ASSERT_EQ(r1.status, Sim3RansacStatus::kOk);
  EXPECT_EQ(r1.T_A_B.matrix(), r2.T_A_B.matrix());
  EXPECT_EQ(r1.inliers, r2.inliers);
  EXPECT_EQ(r1.iterations, r2.iterations);
  EXPECT_NEAR(r1.T_A_B.scale(), 1.7, 1e-2);
}

}  // namespace
}  // namespace srslam
