// Numerical faults injected on purpose (FilterOptions::inject_update_failure_every, the test
// hooks RunOptions::faults of `srslam run`): each is recovered, counted, and leaves the
// estimate sane.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "apps/experiments/nees_experiment.hpp"
#include "apps/pipeline/run_pipeline.hpp"
#include "datasets/dataset.hpp"
#include "datasets/synthetic_world.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

// With the paper's weights the central-form recovery changes the covariance of the step it
// redoes, so consistency after recoveries is a real question: every 10th update of the UKF and
// the SRUKF is forced to fail. Each failure is recovered in both filters alike (they stay
// identical), counted, and the ANEES stays near the run without faults.
TEST(FaultInjection, ForcedDowndateFailuresAreRecoveredAndNeesStaysSane) {
  NeesOptions o;
  o.scenario = "grid";
  o.runs = 4;
  o.frames = 150;
  o.filters = {"ukf", "srukf"};
  o.sigma_scheme = parse_sigma_scheme("paper");
  o.threads = 2;
  const NeesResult clean = run_nees_experiment(o);
  o.inject_update_failure_every = 10;
  const NeesResult faulty = run_nees_experiment(o);
  for (size_t f = 0; f < 2; ++f) {
    SCOPED_TRACE(faulty.filters[f]);
    const NeesFilterResult& c = clean.per_filter[f];
    const NeesFilterResult& r = faulty.per_filter[f];
    EXPECT_EQ(r.failures, 0);
    // One injected failure per 10 updates (an update per frame after the first).
    EXPECT_GE(r.recoveries, c.recoveries + o.runs * ((o.frames - 1) / 10));
    std::printf("  %-6s mean ANEES %.3f without faults, %.3f with %ld recoveries\n", faulty.filters[f].c_str(),
                c.mean_anees, r.mean_anees, r.recoveries);
    EXPECT_LT(std::abs(r.mean_anees / c.mean_anees - 1.0), 0.2);
    for (double a : r.anees) ASSERT_TRUE(std::isfinite(a));
  }
  EXPECT_LE(faulty.ukf_srukf_max_norm_diff, 1e-6);
}

class RunFaults : public TempDirTest {};

// A whole run with a forced downdate failure every 25 updates and 2 % of the observations
// replaced by NaN: it completes, counts every recovery, and its ATE stays near the clean run's.
TEST_F(RunFaults, RunWithInjectedFaultsCompletesAndCountsThem) {
  SyntheticOptions so;
  so.frames = 1500;
  so.seed = 3;
  const std::string data = (dir_ / "data").string();
  write_dataset(data, simulate_scenario("loop", so));
  const auto run = [&](const std::string& name, const RunFaultOptions& faults) {
    RunOptions r;
    r.input_dir = data;
    r.out_dir = (dir_ / name).string();
    r.deterministic = true;
    r.progress = false;
    r.faults = faults;
    EXPECT_EQ(run_slam(r), 0);
    std::ifstream in(r.out_dir + "/summary.json");
    return nlohmann::json::parse(in);
  };
  RunFaultOptions faults;
  faults.update_failure_every = 25;
  faults.nan_observation_fraction = 0.02;
  const nlohmann::json clean = run("clean", RunFaultOptions{});
  const nlohmann::json faulty = run("faulty", faults);
  EXPECT_TRUE(faulty["completed"].get<bool>());
  EXPECT_GT(faulty["faults_injected"]["nan_observations"].get<long>(), 1000);
  const long updates = faulty["frames_tracked"].get<long>();
  EXPECT_GE(faulty["numerical_recoveries"].get<long>(), updates / 25 - faulty["submaps"].get<long>());
  EXPECT_EQ(clean["numerical_recoveries"].get<long>(), 0);
  EXPECT_GE(faulty["frames_tracked"].get<long>(), clean["frames_tracked"].get<long>() - 5);
  const double ate_clean = clean["ate"]["ate_rmse"].get<double>(), ate = faulty["ate"]["ate_rmse"].get<double>();
  std::printf("  ATE %.4f m clean, %.4f m with faults (%ld recoveries)\n", ate_clean, ate,
              faulty["numerical_recoveries"].get<long>());
  // Every 25th update is lost to a forced failure (the tracker recovers with the frame's
  // prediction) and 2 % of the pixels are gone, so the faulty run is less accurate by a factor:
  // measured 2026-12-22 0.089 against 0.054 m with a fixed ρ0 prior, 0.048 against 0.024 m with
  // the start target's (the default). Twice the clean ATE plus 1 cm still catches a recovery
  // that loses the track or corrupts the map (metres off).
  EXPECT_LT(ate, 2.0 * ate_clean + 0.01);
}

}  // namespace
}  // namespace srslam
