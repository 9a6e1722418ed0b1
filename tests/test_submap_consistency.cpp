// The consistency check of a submap's export against the truth (global/joining/
// submap_consistency.hpp), on made-up records whose estimates are drawn from their own
// information: R·e + b = w with w ~ N(0, I), so |R·e + b|² is χ² of the rows, less the one the
// fitted scale takes. Wrong signs, a wrong frame or a wrong scale fit move the mean away.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "common/so3.hpp"
#include "global/joining/submap_consistency.hpp"

namespace srslam {
namespace {

struct MadeUp {
  Submap s;
  SE3 T_W_B, T_W_C_end;
  std::map<long, Eigen::Vector3d> points_world;
  Eigen::Matrix<double, 6, 1> end_velocity, start_velocity;  // truth, camera frame, metric
  SubmapTruth truth(bool with_points, bool with_velocities) const {
    SubmapTruth t;
    t.T_W_B = T_W_B;
    t.T_W_C_end = T_W_C_end;
    if (with_points) t.points_world = &points_world;
    if (with_velocities) {
      t.end_velocity = end_velocity;
      t.start_velocity = start_velocity;
    }
    return t;
  }
};

// A record of m features (and the hand-off velocities, with_velocities) whose estimates are the
// truth (in units `units` per metre) moved by a draw from its information.
MadeUp made_up(std::mt19937_64& rng, int m, double units, bool with_velocities = false) {
  std::normal_distribution<double> n01(0.0, 1.0);
  const auto vec = [&](double sd) { return Eigen::Vector3d(sd * n01(rng), sd * n01(rng), sd * n01(rng)); };
  MadeUp u;
  u.T_W_B = SE3(SO3::exp(vec(0.5)), vec(3.0));
  u.T_W_C_end = u.T_W_B * SE3(SO3::exp(vec(0.2)), vec(1.0));
  const Eigen::Index n = 3 * m + 6 + (with_velocities ? 12 : 0);
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    R(i, i) = 5.0 + 20.0 * std::abs(n01(rng));
    for (Eigen::Index j = i + 1; j < n; ++j) R(i, j) = 2.0 * n01(rng);
  }
  Eigen::VectorXd b(n), w(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    b(i) = n01(rng);
    w(i) = n01(rng);
  }
  // e = truth − estimate with R·e + b = w.
  const Eigen::VectorXd e = R.triangularView<Eigen::Upper>().solve(w - b);
  const SE3 T_B_W = u.T_W_B.inverse();
  for (int k = 0; k < m; ++k) {
    const Eigen::Vector3d X = u.T_W_B * (vec(2.0) + Eigen::Vector3d(0, 0, 4));
    u.points_world[100 + k] = X;
    SubmapFeature f;
    f.id = 100 + k;
    f.position_base = units * (T_B_W * X) - e.segment<3>(3 * k);
    u.s.features.push_back(f);
  }
  const SE3 T_B_C = T_B_W * u.T_W_C_end;
  const Eigen::Vector3d r = units * T_B_C.translation() - e.segment<3>(3 * m);
  const Eigen::Matrix3d Rot = T_B_C.rotation().matrix() * SO3::exp(-e.segment<3>(3 * m + 3)).matrix();
  u.s.end_pose_base = SE3(SO3(Rot), r);
  if (with_velocities) {
    u.s.exports_end_velocity = u.s.exports_start_velocity = true;
    for (auto* v : {&u.end_velocity, &u.start_velocity}) *v << vec(1.0), vec(0.3);
    const auto estimate = [&](const Eigen::Matrix<double, 6, 1>& v, Eigen::Index at) {
      Eigen::Matrix<double, 6, 1> x;
      x.head<3>() = units * v.head<3>() - e.segment<3>(at);
      x.tail<3>() = v.tail<3>() - e.segment<3>(at + 3);
      return x;
    };
    u.s.end_velocity = estimate(u.end_velocity, 3 * m + 6);
    u.s.start_velocity = estimate(u.start_velocity, 3 * m + 12);
  }
  u.s.sqrt_information = R;
  u.s.sqrt_information_offset = b;
  u.s.id = 7;
  return u;
}

void expect_chi2_distribution(bool with_points, double units, bool with_velocities = false) {
  std::mt19937_64 rng(11);
  const int draws = 300, m = 10;
  double sum = 0;
  long inside = 0, dof = 0;
  for (int d = 0; d < draws; ++d) {
    const MadeUp u = made_up(rng, m, units, with_velocities);
    SubmapConsistency c;
    ASSERT_TRUE(submap_consistency(u.s, u.truth(with_points, with_velocities), &c));
    EXPECT_EQ(c.with_features, with_points);
    EXPECT_EQ(c.submap, 7);
    dof = c.dof;
    sum += c.chi2;
    inside += c.inside;
    if (with_points) EXPECT_NEAR(c.scale, units, 0.1 * units);  // the noise is some 5 % of the points
  }
  const double mean = sum / draws;
  EXPECT_EQ(dof, (with_points ? 3 * m : 0) + (with_velocities ? 18 : 6) - 1);
  // The mean of 300 χ²(k) draws has σ = √(2k/300): 4σ either side.
  EXPECT_NEAR(mean, static_cast<double>(dof), 4.0 * std::sqrt(2.0 * dof / draws));
  EXPECT_GT(static_cast<double>(inside) / draws, 0.9);
  std::printf("%s%s, %.1f units/m: mean chi2 %.2f on %ld dof, %ld of %d inside\n", with_points ? "features" : "end pose",
              with_velocities ? " and velocities" : "", units, mean, dof, inside, draws);
}

TEST(SubmapConsistency, ExportDrawnFromItsInformationIsChiSquaredWithFeatures) { expect_chi2_distribution(true, 1.0); }

TEST(SubmapConsistency, TheScaleIsTheGauge) { expect_chi2_distribution(true, 0.3); }

TEST(SubmapConsistency, EndPoseAloneWhenThePointsAreUnknown) { expect_chi2_distribution(false, 1.0); }

TEST(SubmapConsistency, WithTheHandOffVelocities) { expect_chi2_distribution(true, 0.5, true); }

TEST(SubmapConsistency, EndPoseAndVelocitiesWithoutThePoints) { expect_chi2_distribution(false, 0.5, true); }

TEST(SubmapConsistency, AnOverConfidentExportFallsOutside) {
  std::mt19937_64 rng(5);
  long inside = 0;
  for (int d = 0; d < 50; ++d) {
    MadeUp u = made_up(rng, 10, 1.0);
    u.s.sqrt_information *= 3.0;  // claims 9× the information it has
    u.s.sqrt_information_offset *= 3.0;
    SubmapConsistency c;
    ASSERT_TRUE(submap_consistency(u.s, u.truth(true, false), &c));
    inside += c.inside;
  }
  EXPECT_LT(inside, 3);
}

TEST(SubmapConsistency, ARecordWithoutInformationIsRefused) {
  std::mt19937_64 rng(3);
  MadeUp u = made_up(rng, 4, 1.0);
  u.s.sqrt_information = Eigen::MatrixXd(0, 18);
  SubmapConsistency c;
  EXPECT_FALSE(submap_consistency(u.s, u.truth(true, false), &c));
}

}  // namespace
}  // namespace srslam
