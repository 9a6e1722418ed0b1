// UKF ≡ SRUKF survives the feature life cycle: features start as inverse depth inside the
// filters (several at once), are measured, and are deleted, all in lockstep, and the three
// unscented filters keep one mean and covariance. The EKF runs the same schedule.
#include <gtest/gtest.h>

#include <set>

#include "apps/experiments/filter_experiment.hpp"
#include "local/filter/feature_conversion.hpp"
#include "datasets/synthetic_world.hpp"

namespace srslam {
namespace {

// With the paper's weights the W0 term of an initialisation can sit at the edge of
// indefiniteness (measured: one SRUKF passed and its twin, 1e-12 away, failed at row 99 of the
// extended factor), so which filter needs the recovery is decided by rounding; lockstep cannot
// force a follower through a downdate its own factor refuses. The identity is therefore
// checked with the semidefinite schemes; the paper scheme's behaviour belongs to the
// consistency experiments.
class LifecycleIdentity : public ::testing::TestWithParam<std::string> {};

TEST_P(LifecycleIdentity, AddMeasureAndDeleteInLockstep) {
  SyntheticOptions so;
  so.frames = 240;
  so.seed = 6;
  const Dataset data = simulate_scenario("tumble", so);
  const PinholeRadTanCamera camera(data.calibration);
  XyzMapOptions mo;
  mo.feature_count = 20;
  const ExperimentStart start = build_xyz_start(data, mo);
  FilterOptions fo;
  fo.sigma_pixel_px = 0.5;
  fo.sigma_scheme = parse_sigma_scheme(GetParam());
  std::vector<std::unique_ptr<Filter>> owned;
  for (const char* name : {"srukf", "srukf_dense", "ukf", "ekf"}) {
    owned.push_back(make_filter(name, camera, fo));
    owned.back()->initialise(start.state, start.covariance);
  }
  std::vector<Filter*> all;
  for (auto& f : owned) all.push_back(f.get());
  LockstepRunner runner(all);
  Filter& ref = *all[0];
  double max_mean = 0, max_cov = 0;
  long added = 0, deleted = 0, converted = 0;
  std::set<long> known_ids;
  for (const Landmark& k : data.known_points) known_ids.insert(k.id);
  for (long f = 1; f < so.frames; ++f) {
    const double dt = data.groundtruth[f].timestamp_s - data.groundtruth[f - 1].timestamp_s;
    step_frame(runner, dt, frame_measurements(data, f, ref.state().layout, 12));
    if (f % 40 == 0) {
      // Three landmarks seen now and not in the state start as inverse depth, in one batch.
      std::set<long> in_state;
      for (const MapEntry& e : ref.state().layout.entries) in_state.insert(e.id);
      std::vector<NewFeature> batch;
      const auto [lo, hi] = data.observations_of_frame(f);
      for (size_t i = lo; i < hi && batch.size() < 3; ++i)
        if (!in_state.count(data.observations[i].landmark_id) && !known_ids.count(data.observations[i].landmark_id))
          batch.push_back({data.observations[i].landmark_id, data.observations[i].uv});
      const FeatureStatus r = ref.add_inverse_depth_features(batch, false);
      const bool central = !r.ok;
      if (central) {
        const FeatureStatus rc = ref.add_inverse_depth_features(batch, true);
        ASSERT_TRUE(rc.ok) << "frame " << f << ": " << r.what << "; central: " << rc.what;
      }
      for (size_t k = 1; k < all.size(); ++k) {
        const FeatureStatus rk = all[k]->add_inverse_depth_features(batch, central);
        ASSERT_TRUE(rk.ok) << all[k]->name() << " frame " << f << ": " << rk.what;
      }
      added += static_cast<long>(batch.size());
    }
    if (f % 60 == 50) {
      // The inverse-depth feature with the lowest linearity index becomes XYZ once that index
      // is below the default 0.1, in lockstep like the other operations. (Converting a fresh
      // feature, ρ = 1 ± 1, fails under cubature's γ = √N: its sigma points cross ρ = 0.)
      long id = -1;
      double lowest = 1e300;
      const Eigen::MatrixXd P = ref.covariance();
      for (size_t k = 0; k < ref.state().layout.entries.size(); ++k) {
        const MapEntry& e = ref.state().layout.entries[k];
        if (e.kind != MapEntryKind::inverse_depth) continue;
        const double L = linearity_index(ref.state(), k, P.block<6, 6>(e.offset, e.offset));
        if (L < lowest) lowest = L, id = e.id;
      }
      if (id >= 0 && lowest < ConversionOptions{}.linearity_threshold) {
        std::printf("frame %ld: converting %ld, linearity index %.3g\n", f, id, lowest);
        const FeatureStatus r = ref.convert_to_xyz(id, false);
        const bool central = !r.ok;
        if (central) {
          const FeatureStatus rc = ref.convert_to_xyz(id, true);
          ASSERT_TRUE(rc.ok) << "frame " << f << ": " << r.what << "; central: " << rc.what;
        }
        for (size_t k = 1; k < all.size(); ++k) {
          const FeatureStatus rk = all[k]->convert_to_xyz(id, central);
          ASSERT_TRUE(rk.ok) << all[k]->name() << " frame " << f << ": " << rk.what;
        }
        ++converted;
      }
    }
    if (f % 60 == 30) {
      // The first and a middle feature go.
      const auto& e = ref.state().layout.entries;
      const std::vector<long> ids = {e.front().id, e[e.size() / 2].id};
      for (Filter* flt : all) ASSERT_TRUE(flt->delete_features(ids).ok);
      deleted += 2;
    }
    for (size_t k = 1; k < 3; ++k) {
      const double dm = relative_mean_difference(*all[k], ref), dc = relative_covariance_difference(*all[k], ref);
      if (dc > 1e-9 && max_cov <= 1e-9)
        std::printf("first split at frame %ld: %s mean %.3g cov %.3g, recoveries %ld\n", f, all[k]->name().c_str(), dm,
                    dc, all[k]->recoveries());
      max_mean = std::max(max_mean, dm);
      max_cov = std::max(max_cov, dc);
    }
    ASSERT_EQ(all[3]->state().layout.state_dim(), ref.state().layout.state_dim());
  }
  std::printf("added %ld, converted %ld, deleted %ld, final N %ld: max mean %.3g, max covariance %.3g, recoveries %ld\n",
              added, converted, deleted, static_cast<long>(ref.state().x.size()), max_mean, max_cov, ref.recoveries());
  EXPECT_GT(added, 10);
  EXPECT_GE(converted, 2);
  EXPECT_LE(max_mean, 1e-9);
  EXPECT_LE(max_cov, 1e-9);
  // The inverse-depth features were measured: their depth uncertainty shrank from σ_ρ = 1.
  const Eigen::MatrixXd P = ref.covariance();
  bool some_measured = false;
  for (const MapEntry& e : ref.state().layout.entries)
    if (e.kind == MapEntryKind::inverse_depth && P(e.offset + 2, e.offset + 2) < 0.5) some_measured = true;
  EXPECT_TRUE(some_measured);
}

INSTANTIATE_TEST_SUITE_P(Schemes, LifecycleIdentity, ::testing::Values("central", "cubature"));

}  // namespace
}  // namespace srslam
