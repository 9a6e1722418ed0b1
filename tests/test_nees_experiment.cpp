// The consistency experiment at reduced size (5 runs × 200 frames), on both scenarios: the
// UKF ≡ SRUKF identity holds through the whole feature life cycle (features added as inverse
// depth, converted and deleted by the map manager, in lockstep), no filter fails, and the
// bounds are the χ² interval of the run count. The full-size figures are `srslam nees`'s.
#include <gtest/gtest.h>

#include <cmath>

#include "apps/experiments/nees_experiment.hpp"
#include "common/chi_squared.hpp"
#include "common/error.hpp"

namespace srslam {
namespace {

class ReducedNees : public ::testing::TestWithParam<std::string> {};

TEST_P(ReducedNees, IdentityHoldsAndNoFilterFails) {
  NeesOptions o;
  o.scenario = GetParam();
  o.runs = 5;
  o.frames = 200;
  o.threads = 2;
  const NeesResult r = run_nees_experiment(o);
  ASSERT_EQ(r.per_filter.size(), 3u);
  std::printf("%s: ukf_srukf_max_norm_diff %.3g, max N %ld, matched per frame %.1f\n", o.scenario.c_str(),
              r.ukf_srukf_max_norm_diff, r.max_state_dim, r.mean_visible_features);
  EXPECT_GE(r.ukf_srukf_max_norm_diff, 0.0);
  EXPECT_LE(r.ukf_srukf_max_norm_diff, 1e-6);
  for (size_t f = 0; f < r.filters.size(); ++f) {
    const NeesFilterResult& fr = r.per_filter[f];
    EXPECT_EQ(fr.failures, 0) << r.filters[f] << ": " << (fr.failure_reasons.empty() ? "" : fr.failure_reasons[0]);
    ASSERT_EQ(fr.anees.size(), 200u);
    for (size_t k = 0; k < fr.anees.size(); ++k) ASSERT_TRUE(std::isfinite(fr.anees[k])) << r.filters[f] << " frame " << k;
    std::printf("  %-6s mean ANEES %.3f, in bounds %.2f, recoveries %ld\n", r.filters[f].c_str(), fr.mean_anees,
                fr.fraction_in_bounds, fr.recoveries);
  }
  // The map manager kept features in view and the state bounded (60 features, 6 entries each).
  EXPECT_GE(r.mean_visible_features, 8.0);
  EXPECT_LE(r.max_state_dim, 12 + 6 * 60);
  EXPECT_NEAR(r.lower_bound * 5, chi_squared_quantile(0.025, 30), 1e-9);
  EXPECT_NEAR(r.upper_bound * 5, chi_squared_quantile(0.975, 30), 1e-9);
}

INSTANTIATE_TEST_SUITE_P(Scenarios, ReducedNees, ::testing::Values("grid", "tumble"));

TEST(NeesExperiment, ResultsDoNotDependOnTheThreadCount) {
  NeesOptions o;
  o.scenario = "tumble";
  o.runs = 3;
  o.frames = 40;
  o.filters = {"ekf", "srukf"};
  o.threads = 1;
  const NeesResult a = run_nees_experiment(o);
  o.threads = 2;
  const NeesResult b = run_nees_experiment(o);
  for (size_t f = 0; f < 2; ++f) EXPECT_EQ(a.per_filter[f].anees, b.per_filter[f].anees);
}

TEST(NeesExperiment, RejectsBadOptions) {
  NeesOptions o;
  o.scenario = "loop";
  EXPECT_THROW(run_nees_experiment(o), InputError);
  o.scenario = "grid";
  o.runs = 0;
  EXPECT_THROW(run_nees_experiment(o), InputError);
  o.runs = 1;
  o.filters = {"ekf", "kf"};
  EXPECT_THROW(run_nees_experiment(o), InputError);
  o.filters = {"ekf", "ekf"};
  EXPECT_THROW(run_nees_experiment(o), InputError);
}

}  // namespace
}  // namespace srslam
