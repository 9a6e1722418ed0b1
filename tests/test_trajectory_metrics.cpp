// The evaluation's oracles: a trajectory moved by a known similarity must align back exactly,
// and noise of known sigma must give the expected ATE.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include "common/error.hpp"
#include "common/trajectory_io.hpp"
#include "common/trajectory_metrics.hpp"

namespace srslam {
namespace {

// A curved, non-planar path: alignment to a line or a plane would be (partly) degenerate.
Trajectory helix(int n) {
  Trajectory t;
  for (int i = 0; i < n; ++i) {
    StampedPose p;
    p.timestamp_s = i / 30.0;
    const double a = 0.02 * i;
    p.position = Eigen::Vector3d(3 * std::cos(a), 3 * std::sin(a), 0.01 * i);
    p.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()));
    t.push_back(p);
  }
  return t;
}

Trajectory transformed(const Trajectory& in, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double s) {
  Trajectory out = in;
  for (StampedPose& p : out) {
    p.position = s * R * p.position + t;
    p.orientation = Eigen::Quaterniond(R * p.orientation.toRotationMatrix());
  }
  return out;
}

TEST(TrajectoryMetrics, KnownSimilarityIsUndoneExactly) {
  const Trajectory gt = helix(400);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const double s = 0.37;
  // est = S⁻¹(gt): the alignment must find S itself, so its scale is s.
  const Trajectory est = transformed(gt, R.transpose(), -R.transpose() * Eigen::Vector3d(1, -2, 5) / s, 1.0 / s);
  const TrajectoryMetrics m = evaluate_trajectory(gt, est, {});
  EXPECT_LT(m.ate_rmse_m, 1e-9);
  EXPECT_LT(m.ate_max_m, 1e-9);
  EXPECT_NEAR(m.scale, s, 1e-9);
  EXPECT_LT(m.rpe_trans_rmse_m, 1e-9);
  EXPECT_LT(m.rpe_rot_rmse_deg, 1e-6);
  EXPECT_EQ(m.matched_poses, 400u);
}

TEST(TrajectoryMetrics, Se3AlignmentDoesNotFixScale) {
  const Trajectory gt = helix(300);
  const Trajectory est = transformed(gt, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 2.0);
  TrajectoryMetricsOptions o;
  o.alignment = AlignmentKind::se3;
  const TrajectoryMetrics m = evaluate_trajectory(gt, est, o);
  EXPECT_DOUBLE_EQ(m.scale, 1.0);
  EXPECT_GT(m.ate_rmse_m, 0.5);
}

TEST(TrajectoryMetrics, NoiseOfKnownSigmaGivesExpectedRmse) {
  const Trajectory gt = helix(20000);
  Trajectory est = gt;
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 0.05);
  for (StampedPose& p : est) p.position += Eigen::Vector3d(n(rng), n(rng), n(rng));
  TrajectoryMetricsOptions o;
  o.alignment = AlignmentKind::none;
  const TrajectoryMetrics m = evaluate_trajectory(gt, est, o);
  // E|e|² = 3σ² for isotropic noise; 20000 samples give the RMSE to about 0.5 %.
  EXPECT_NEAR(m.ate_rmse_m, 0.05 * std::sqrt(3.0), 0.002);
  // Alignment can only lower the error, by a few degrees of freedom out of 60000.
  o.alignment = AlignmentKind::sim3;
  const TrajectoryMetrics aligned = evaluate_trajectory(gt, est, o);
  EXPECT_LE(aligned.ate_rmse_m, m.ate_rmse_m + 1e-12);
  EXPECT_NEAR(aligned.ate_rmse_m, m.ate_rmse_m, 1e-3);
}

TEST(TrajectoryMetrics, StraightLineAlignsThroughOrientations) {
  Trajectory gt;
  for (int i = 0; i < 50; ++i) {
    StampedPose p;
    p.timestamp_s = i * 0.1;
    p.position = Eigen::Vector3d(0.1 * i, 0, 2);
    gt.push_back(p);
  }
  const Eigen::Matrix3d R = Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -1, 0.2).normalized()).toRotationMatrix();
  const Trajectory est = transformed(gt, R, Eigen::Vector3d(4, 5, 6), 3.0);
  const TrajectoryMetrics m = evaluate_trajectory(gt, est, {});
  EXPECT_LT(m.ate_rmse_m, 1e-9);
  EXPECT_NEAR(m.scale, 1.0 / 3.0, 1e-9);
}

TEST(TrajectoryMetrics, AssociationRespectsMaxDt) {
  const Trajectory gt = helix(100);
  Trajectory est = gt;
  for (size_t i = 0; i < est.size(); ++i) est[i].timestamp_s += (i % 2 ? 0.02 : 0.001);
  const std::vector<PosePair> pairs = associate_by_timestamp(gt, est, 0.01);
  EXPECT_EQ(pairs.size(), 50u);
  for (const PosePair& p : pairs) EXPECT_EQ(p.gt_index, p.est_index);
  EXPECT_THROW(evaluate_trajectory(gt, est, TrajectoryMetricsOptions{AlignmentKind::sim3, 0.0001, 1.0}), InputError);
}

TEST(TrajectoryMetrics, PathLengthAndPercent) {
  const Trajectory gt = helix(101);
  double expected = 0;
  for (size_t i = 1; i < gt.size(); ++i) expected += (gt[i].position - gt[i - 1].position).norm();
  Trajectory est = gt;
  est[10].position.x() += 1.0;
  TrajectoryMetricsOptions o;
  o.alignment = AlignmentKind::none;
  const TrajectoryMetrics m = evaluate_trajectory(gt, est, o);
  EXPECT_NEAR(m.path_length_m, expected, 1e-12);
  EXPECT_NEAR(m.ate_percent_of_path, 100 * m.ate_rmse_m / expected, 1e-12);
  EXPECT_NEAR(m.ate_max_m, 1.0, 1e-12);
  EXPECT_NEAR(m.ate_rmse_m, std::sqrt(1.0 / 101), 1e-12);
  EXPECT_DOUBLE_EQ(m.ate_median_m, 0.0);
}

TEST(TrajectoryIo, RoundTripIsExactAndCommentsAreSkipped) {
  const std::string dir = std::filesystem::temp_directory_path() / ("srslam_tum_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const Trajectory t = helix(50);
  write_tum_trajectory(dir + "/t.txt", t);
  const Trajectory back = read_tum_trajectory(dir + "/t.txt");
  ASSERT_EQ(back.size(), t.size());
  for (size_t i = 0; i < t.size(); ++i) {
    EXPECT_NEAR(back[i].timestamp_s, t[i].timestamp_s, 1e-9);
    EXPECT_EQ(back[i].position, t[i].position);
    EXPECT_NEAR(back[i].orientation.angularDistance(t[i].orientation), 0.0, 1e-15);
  }
  for (const auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  {
    std::FILE* f = std::fopen((dir + "/bad.txt").c_str(), "w");
    std::fputs("# comment\n\n0 0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n", f);
    std::fclose(f);
  }
  try {
    read_tum_trajectory(dir + "/bad.txt");
    ADD_FAILURE() << "malformed line accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.txt:4"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

// Found by fuzz_trajectory: a timestamp the reader accepts (any finite value) overflowed the
// writer's line buffer, and the truncated line did not read back. And: the
// smallest subnormal was written as 4.9406564584124654e-324, which strtod flags ERANGE, and the
// reader refused its own output.
TEST(TrajectoryIo, ExtremeFiniteValuesReadBack) {
  Trajectory t(2);
  t[0].timestamp_s = -1.7976931348623157e308;
  t[0].position = Eigen::Vector3d(-1.7976931348623157e308, -2.2250738585072014e-308, 0.0);
  t[1].position = Eigen::Vector3d(4.9406564584124654e-324, -1e-310, 2.2250738585072009e-308);
  t[1].timestamp_s = 1e301;
  const std::string dir = std::filesystem::temp_directory_path() / ("srslam_tum_big_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  write_tum_trajectory(dir + "/t.txt", t);
  const Trajectory back = read_tum_trajectory(dir + "/t.txt");
  std::filesystem::remove_all(dir);
  ASSERT_EQ(back.size(), t.size());
  for (size_t i = 0; i < t.size(); ++i) {
    EXPECT_EQ(back[i].timestamp_s, t[i].timestamp_s);  // %.9f is exact for these
    EXPECT_EQ(back[i].position, t[i].position);
  }
}

}  // namespace
}  // namespace srslam
