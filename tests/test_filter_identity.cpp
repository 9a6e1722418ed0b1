// The paper's central claim, made exact (docs/algorithm.md §7): over a 500-frame tumble run in
// lockstep, the structured SRUKF, the dense-QR SRUKF and the plain UKF keep the same mean and
// covariance. The map is in the state from the start (test_filter_lifecycle_identity adds and removes features).
#include <gtest/gtest.h>

#include <cmath>

#include "apps/experiments/filter_experiment.hpp"
#include "datasets/synthetic_world.hpp"
#include "local/filter/srukf.hpp"
#include "local/filter/ukf.hpp"

namespace srslam {
namespace {

struct IdentityFigures {
  double max_mean = 0, max_cov = 0, max_nees = 0;
  long recoveries = 0;
  bool all_ok = true;
  double final_nees = 0;
};

IdentityFigures run_identity(const std::string& scheme, long frames, size_t features) {
  SyntheticOptions so;
  so.frames = frames;
  so.seed = 4;
  const Dataset data = simulate_scenario("tumble", so);
  const PinholeRadTanCamera camera(data.calibration);
  XyzMapOptions mo;
  mo.feature_count = features;
  const ExperimentStart start = build_xyz_start(data, mo);
  FilterOptions fo;
  fo.sigma_scheme = parse_sigma_scheme(scheme);
  fo.sigma_pixel_px = 0.5;
  std::unique_ptr<Filter> srukf = make_filter("srukf", camera, fo), dense = make_filter("srukf_dense", camera, fo),
                          ukf = make_filter("ukf", camera, fo);
  for (Filter* f : {srukf.get(), dense.get(), ukf.get()}) f->initialise(start.state, start.covariance);
  LockstepRunner runner({srukf.get(), dense.get(), ukf.get()});
  IdentityFigures fig;
  for (long f = 1; f < frames; ++f) {
    const double dt = data.groundtruth[f].timestamp_s - data.groundtruth[f - 1].timestamp_s;
    const LockstepStep s = step_frame(runner, dt, frame_measurements(data, f, start.state.layout, 12));
    for (const auto* list : {&s.predict, &s.update})
      for (const StepResult& r : *list) fig.all_ok = fig.all_ok && r.ok;
    for (const Filter* other : {dense.get(), ukf.get()}) {
      fig.max_mean = std::max(fig.max_mean, relative_mean_difference(*other, *srukf));
      fig.max_cov = std::max(fig.max_cov, relative_covariance_difference(*other, *srukf));
      const double a = camera_pose_nees(*other, data.groundtruth[f]), b = camera_pose_nees(*srukf, data.groundtruth[f]);
      fig.max_nees = std::max(fig.max_nees, std::abs(a - b) / b);
    }
    fig.final_nees = camera_pose_nees(*srukf, data.groundtruth[f]);
  }
  fig.recoveries = srukf->recoveries();
  return fig;
}

class IdentityPerScheme : public ::testing::TestWithParam<std::string> {};

TEST_P(IdentityPerScheme, UkfSrukfDenseAndStructuredAgreeOverATumble) {
  const IdentityFigures fig = run_identity(GetParam(), 500, 30);
  RecordProperty("max_rel_diff_mean", std::to_string(fig.max_mean));
  RecordProperty("max_rel_diff_cov", std::to_string(fig.max_cov));
  RecordProperty("recoveries", std::to_string(fig.recoveries));
  std::printf("scheme %s: max mean %.3g, max cov %.3g, max NEES diff %.3g, recoveries %ld, final NEES %.3g\n",
              GetParam().c_str(), fig.max_mean, fig.max_cov, fig.max_nees, fig.recoveries, fig.final_nees);
  EXPECT_TRUE(fig.all_ok);
  EXPECT_LE(fig.max_mean, 1e-9);
  EXPECT_LE(fig.max_cov, 1e-9);
  EXPECT_LE(fig.max_nees, 1e-6);
}

INSTANTIATE_TEST_SUITE_P(Schemes, IdentityPerScheme, ::testing::Values("paper", "central", "cubature"));

}  // namespace
}  // namespace srslam
