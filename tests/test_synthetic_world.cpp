// Properties the synthetic worlds promise, checked on their output.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "apps/commands/commands.hpp"
#include "common/error.hpp"
#include "common/so3.hpp"
#include "datasets/synthetic_world.hpp"

namespace srslam {
namespace {

std::map<long, int> observations_per_frame(const Dataset& d) {
  std::map<long, int> n;
  for (long f = 0; f < static_cast<long>(d.groundtruth.size()); ++f) n[f] = 0;
  for (const Observation& o : d.observations) ++n[o.frame];
  return n;
}

class EveryScenario : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryScenario, DeterministicForASeedAndDifferentAcrossSeeds) {
  SyntheticOptions o;
  o.frames = 120;
  o.seed = 11;
  const Dataset a = simulate_scenario(GetParam(), o), b = simulate_scenario(GetParam(), o);
  ASSERT_EQ(a.observations.size(), b.observations.size());
  for (size_t i = 0; i < a.observations.size(); ++i) {
    EXPECT_EQ(a.observations[i].landmark_id, b.observations[i].landmark_id);
    EXPECT_EQ(a.observations[i].uv, b.observations[i].uv);
  }
  o.seed = 12;
  const Dataset c = simulate_scenario(GetParam(), o);
  bool differs = c.observations.size() != a.observations.size();
  for (size_t i = 0; !differs && i < a.observations.size(); ++i) differs = a.observations[i].uv != c.observations[i].uv;
  EXPECT_TRUE(differs);
}

TEST_P(EveryScenario, AtLeastFifteenPointsInEveryFrame) {
  for (uint64_t seed : {1, 2, 3}) {
    SyntheticOptions o;
    o.seed = seed;
    o.frames = GetParam() == "tumble" || GetParam() == "grid" ? 500 : 0;
    const Dataset d = simulate_scenario(GetParam(), o);
    for (const auto& [frame, count] : observations_per_frame(d)) ASSERT_GE(count, 15) << "frame " << frame;
  }
}

TEST_P(EveryScenario, ObservationsAreNoisyProjectionsOfTheTruth) {
  SyntheticOptions o;
  o.frames = 200;
  o.lens_distortion = true;
  const Dataset d = simulate_scenario(GetParam(), o);
  const PinholeRadTanCamera cam(d.calibration);
  std::map<long, Eigen::Vector3d> truth;
  for (const Landmark& l : d.landmarks) truth[l.id] = l.position;
  double sum2 = 0;
  for (const Observation& ob : d.observations) {
    const StampedPose& p = d.groundtruth[static_cast<size_t>(ob.frame)];
    Eigen::Vector2d uv;
    ASSERT_TRUE(cam.project(p.orientation.conjugate() * (truth.at(ob.landmark_id) - p.position), &uv));
    sum2 += (uv - ob.uv).squaredNorm();
  }
  // Per-axis sigma 0.5 px: the RMS over both axes is 0.5 to within sampling error.
  EXPECT_NEAR(std::sqrt(sum2 / (2.0 * d.observations.size())), 0.5, 0.02);
}

TEST_P(EveryScenario, KnownPointsAreLandmarksSeenInTheFirstFrame) {
  const Dataset d = simulate_scenario(GetParam(), SyntheticOptions{});
  ASSERT_EQ(d.known_points.size(), 4u);
  std::set<long> first;
  for (const Observation& o : d.observations)
    if (o.frame == 0) first.insert(o.landmark_id);
  for (const Landmark& k : d.known_points) EXPECT_TRUE(first.count(k.id)) << k.id;
}

TEST_P(EveryScenario, SimulateThenEvalAgainstItsOwnGroundTruth) {
  const std::string dir =
      std::filesystem::temp_directory_path() / ("srslam_sim_" + GetParam() + "_" + std::to_string(::getpid()));
  SimulateCommandOptions so;
  so.scenario = GetParam();
  so.frames = GetParam() == "grid" || GetParam() == "tumble" ? 500 : 0;
  so.seed = 9;
  so.out_dir = dir;
  ASSERT_EQ(run_simulate(so), 0);
  EvalCommandOptions eo;
  eo.gt_path = dir + "/groundtruth.txt";
  eo.est_path = dir + "/groundtruth.txt";
  eo.json_path = dir + "/eval.json";
  ASSERT_EQ(run_eval(eo), 0);
  std::ifstream in(eo.json_path);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_LE(j["ate_rmse"].get<double>(), 1e-9);
  EXPECT_NEAR(j["scale"].get<double>(), 1.0, 1e-9);
  const Dataset back = read_dataset(dir);
  EXPECT_EQ(static_cast<long>(back.groundtruth.size()), so.frames > 0 ? so.frames : static_cast<long>(back.groundtruth.size()));
  std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Synthetic, EveryScenario, ::testing::Values("grid", "tumble", "loop", "figure8"));

TEST(SyntheticWorld, GridMovesAtConstantVelocityWithoutRotation) {
  const Dataset d = simulate_scenario("grid", SyntheticOptions{});
  for (size_t i = 1; i < d.groundtruth.size(); ++i) {
    EXPECT_NEAR(d.groundtruth[i].orientation.angularDistance(Eigen::Quaterniond::Identity()), 0.0, 1e-15);
    if (i >= 2) {
      const Eigen::Vector3d a = d.groundtruth[i].position - d.groundtruth[i - 1].position;
      const Eigen::Vector3d b = d.groundtruth[i - 1].position - d.groundtruth[i - 2].position;
      EXPECT_LT((a - b).norm(), 1e-12);
    }
  }
}

TEST(SyntheticWorld, TumbleAccelerationsHaveTheRequestedSpread) {
  SyntheticOptions o;
  o.frames = 3000;
  SyntheticReport report;
  const Dataset d = simulate_scenario("tumble", o, &report);
  // Recover the velocity impulses from the positions: r_{k+1} − r_k = R_k (v_k + n_k/2) δt, so the
  // second difference in the camera frame isolates the accelerations (up to the rotation's small effect).
  const double dt = 1.0 / 30;
  double sum2 = 0;
  int n = 0;
  for (size_t k = 1; k + 1 < d.groundtruth.size(); ++k) {
    const Eigen::Matrix3d R0 = d.groundtruth[k - 1].orientation.toRotationMatrix();
    const Eigen::Matrix3d R1 = d.groundtruth[k].orientation.toRotationMatrix();
    const Eigen::Vector3d s0 = R0.transpose() * (d.groundtruth[k].position - d.groundtruth[k - 1].position) / dt;
    const Eigen::Vector3d s1 = R1.transpose() * (d.groundtruth[k + 1].position - d.groundtruth[k].position) / dt;
    // s_k = v_k + n_k/2, v_{k+1} = v_k + n_k: the difference of successive s is (n_{k-1} + n_k)/2.
    sum2 += (s1 - s0).squaredNorm();
    n += 3;
  }
  const double impulse_sigma = std::sqrt(sum2 / n / 0.5);  // Var((a+b)/2) = σ²/2
  EXPECT_NEAR(impulse_sigma / dt, 0.5, 0.05);
  EXPECT_EQ(report.forced_impulses, 0);
}

TEST(SyntheticWorld, LoopsCloseAndRunTwoLaps) {
  for (const std::string name : {"loop", "figure8"}) {
    const Dataset d = simulate_scenario(name, SyntheticOptions{});
    double length = 0;
    for (size_t i = 1; i < d.groundtruth.size(); ++i)
      length += (d.groundtruth[i].position - d.groundtruth[i - 1].position).norm();
    EXPECT_GT(length, 40.0) << name;
    // After one lap (half the frames) the camera is back where it started.
    const size_t lap = d.groundtruth.size() / 2;
    EXPECT_LT((d.groundtruth[lap].position - d.groundtruth[0].position).norm(), 0.1) << name;
  }
}

TEST(SyntheticWorld, OutlierFractionsAreHonoured) {
  SyntheticOptions o;
  o.frames = 300;
  const Dataset clean = simulate_scenario("loop", o);
  o.gross_outlier_fraction = 0.03;
  o.wrong_association_fraction = 0.02;
  const Dataset dirty = simulate_scenario("loop", o);
  ASSERT_EQ(clean.observations.size(), dirty.observations.size());
  size_t gross = 0, relabelled = 0;
  for (size_t i = 0; i < clean.observations.size(); ++i) {
    if (clean.observations[i].landmark_id != dirty.observations[i].landmark_id) ++relabelled;
    else if ((clean.observations[i].uv - dirty.observations[i].uv).norm() > 1e-12) ++gross;
  }
  const double n = static_cast<double>(clean.observations.size());
  EXPECT_NEAR(gross / n, 0.03, 0.006);
  EXPECT_NEAR(relabelled / n, 0.02 * 0.97, 0.006);
}

TEST(SyntheticWorld, UnknownScenarioListsTheKnownOnes) {
  try {
    simulate_scenario("spiral", SyntheticOptions{});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("figure8"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("spiral"), std::string::npos);
  }
}

}  // namespace
}  // namespace srslam
