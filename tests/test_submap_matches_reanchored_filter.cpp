// The hand-off's claim, frame by frame (local/submap/handoff.hpp): after a close, the
// next submap's filter is the single filter over the same frames re-expressed in the new base,
// so everything both hold relative to the current camera (the features in the camera's frame,
// the velocities) has the same estimate and covariance in both, at every frame.
//
// Oracle: the single filter (the builder in single-map mode, same frames, the known points up to
// the close only) re-anchored at the close with reanchor_at_camera() (tests/support), the
// hand-off's own change of frame applied to every feature. The bounded builder and the oracle
// then run side by side. Nothing else makes the two agree: the oracle keeps the features the
// hand-off dropped (not visible at the close) and the old camera pose, so the check also covers
// that dropping them is a marginalisation.
//
// Why the oracle is re-anchored. The same single filter left in the first base's frame drifts
// e^0.08 away after the first update and e^0.2–0.26 by the end (this test prints it): an update of many XYZ points about a state that also carries the
// uncertainty of where the base is linearises differently (one XYZ point alone: e^0.01; the
// same frames with every feature kept in inverse depth: e^0.004). That is the world-frame
// filter's own linearisation, not the hand-off's, which is why the joining test
// (tests/test_joining_matches_single_filter.cpp) measures against the re-anchored filter.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cstdio>
#include <map>
#include <set>
#include <vector>

#include "common/so3.hpp"
#include "datasets/synthetic_world.hpp"
#include "local/filter/feature_initialisation.hpp"
#include "local/models/measurement_model.hpp"
#include "local/submap/submap_builder.hpp"
#include "tests/support/builder_runs.hpp"
#include "tests/support/numeric_support.hpp"

namespace srslam {
namespace {

// The camera-relative form of `ids` (XYZ: the point in the camera frame; inverse depth: the ray
// in the camera frame, ρ, the anchor in the camera frame) and [v ω] (already camera-relative).
Eigen::VectorXd relative(const FilterState& st, const Eigen::VectorXd& x, const std::vector<long>& ids) {
  std::map<long, MapEntry> by_id;
  for (const MapEntry& e : st.layout.entries) by_id[e.id] = e;
  const Eigen::Index c = st.layout.camera_offset();
  const Eigen::Vector3d r = x.segment<3>(c + kCamPos);
  const Eigen::Matrix3d Rt = (st.R_E * SO3::exp(x.segment<3>(c + kCamRot)).matrix()).transpose();
  std::vector<double> out;
  for (const long id : ids) {
    const MapEntry& e = by_id.at(id);
    const Eigen::Index o = e.offset;
    if (e.kind == MapEntryKind::xyz) {
      const Eigen::Vector3d p = Rt * (x.segment<3>(o) - r);
      out.insert(out.end(), {p.x(), p.y(), p.z()});
    } else {
      const Eigen::Vector3d m = Rt * inverse_depth_ray(x(o), x(o + 1));
      const Eigen::Vector3d a = Rt * (x.segment<3>(o + 3) - r);
      out.insert(out.end(), {m.x(), m.y(), m.z(), x(o + 2), a.x(), a.y(), a.z()});
    }
  }
  for (int k = 0; k < 6; ++k) out.push_back(x(c + kCamVel + k));
  return Eigen::Map<Eigen::VectorXd>(out.data(), static_cast<Eigen::Index>(out.size()));
}

struct RelativeEstimate {
  Eigen::VectorXd mean;
  Eigen::MatrixXd covariance;  // linearised at the mean
};

RelativeEstimate relative_estimate(const Filter& f, const std::vector<long>& ids) {
  const FilterState& st = f.state();
  RelativeEstimate e;
  const auto y = [&](const Eigen::VectorXd& x) { return relative(st, x, ids); };
  e.mean = y(st.x);
  e.covariance = linearised_covariance(y, st.x, f.covariance());
  return e;
}

struct FrameAgreement {
  double covariance_log_ratio = 0;  // max |log λ| of Σ_oracle⁻¹·Σ_submap
  double estimate_sigmas = 0;       // max |Δ| / σ_oracle over the components
  long features = 0;
};

// Features both hold in the same form (a conversion to XYZ may fall one frame apart).
std::vector<long> common_features(const FilterState& a, const FilterState& b) {
  std::map<long, MapEntryKind> ka;
  for (const MapEntry& e : a.layout.entries) ka[e.id] = e.kind;
  std::vector<long> ids;
  for (const MapEntry& e : b.layout.entries)
    if (e.id >= 0 && ka.count(e.id) && ka.at(e.id) == e.kind) ids.push_back(e.id);
  return ids;
}

FrameAgreement agreement(const Filter& oracle, const Filter& submap) {
  const std::vector<long> ids = common_features(oracle.state(), submap.state());
  const RelativeEstimate o = relative_estimate(oracle, ids), s = relative_estimate(submap, ids);
  FrameAgreement a;
  a.features = static_cast<long>(ids.size());
  // A ray is a unit vector: one zero-variance direction per inverse-depth feature in both.
  const Eigen::Index n = o.covariance.rows();
  const Eigen::MatrixXd floor = 1e-12 * Eigen::MatrixXd::Identity(n, n);
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> g(s.covariance + floor, o.covariance + floor);
  for (Eigen::Index i = 0; i < n; ++i) a.covariance_log_ratio = std::max(a.covariance_log_ratio, std::abs(std::log(g.eigenvalues()(i))));
  for (Eigen::Index i = 0; i < n; ++i) {
    const double sigma = std::sqrt(o.covariance(i, i));
    if (sigma > 1e-9) a.estimate_sigmas = std::max(a.estimate_sigmas, std::abs(s.mean(i) - o.mean(i)) / sigma);
  }
  return a;
}

TEST(SubmapMatchesReanchoredFilter, EveryFrameAfterTheClose) {
  SyntheticOptions so;
  so.frames = 400;
  so.seed = 3;
  so.pixel_sigma_px = 0.5;
  const Dataset data = simulate_scenario("loop", so);
  SubmapBuilderOptions o;
  o.filter_options.sigma_pixel_px = so.pixel_sigma_px;
  o.handoff_features_started_at_close = true;
  // A fixed ρ0 prior: from the scene's depths, a feature started after the close would read a
  // different scene in the submap (only what it inherited, no known points) than in the single
  // filter.
  o.tracker.map.inverse_depth_from_known_points = false;
  o.tracker.map.inverse_depth_from_map = false;
  SubmapBuilderOptions single = o, bounded = o;
  single.single_map = true;
  bounded.max_features = 30;
  const PinholeRadTanCamera camera(data.calibration);
  SubmapBuilder oracle(camera, single), submaps(camera, bounded), world(camera, single);
  std::set<long> known_ids;
  const std::vector<KnownPoint> known = known_points_in_first_base(data, &known_ids);
  for (SubmapBuilder* b : {&oracle, &submaps, &world})
    b->start(0, data.groundtruth[0].timestamp_s, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), known);

  long close = -1, compared = 0;
  FrameAgreement worst, worst_world;
  for (long f = 0; f < 400; ++f) {
    const double t = data.groundtruth[static_cast<size_t>(f)].timestamp_s;
    // The known points are constants of the first base only: the single filters get them up to
    // the close, like the first submap.
    const FrameInput all = frame_input(data, f, known_ids, true), after = frame_input(data, f, known_ids, close < 0);
    oracle.process(f, t, after.seen, after.candidates);
    world.process(f, t, after.seen, after.candidates);
    const bool closed = submaps.process(f, t, all.seen, all.candidates).closed;
    if (closed && close >= 0) break;  // the second close: the next submap is another comparison
    if (closed) {
      close = f;
      Eigen::Matrix3d R_ref;
      ASSERT_TRUE(reanchor_at_camera(oracle, &R_ref));
    }
    // Every 8th frame after the close and the one before the second close (the comparison
    // costs O(N) evaluations of the map per frame).
    if (close < 0 || (f - close) % 8 != 0) continue;
    const FrameAgreement a = agreement(oracle.filter(), submaps.filter());
    const FrameAgreement w = agreement(world.filter(), submaps.filter());
    std::printf("frame %ld: %ld features, re-anchored oracle e^%.4f (%.4f sigma), world-frame filter e^%.3f (%.3f sigma)\n",
                f, a.features, a.covariance_log_ratio, a.estimate_sigmas, w.covariance_log_ratio, w.estimate_sigmas);
    ++compared;
    EXPECT_GE(a.features, 10);
    worst.covariance_log_ratio = std::max(worst.covariance_log_ratio, a.covariance_log_ratio);
    worst.estimate_sigmas = std::max(worst.estimate_sigmas, a.estimate_sigmas);
    worst_world.covariance_log_ratio = std::max(worst_world.covariance_log_ratio, w.covariance_log_ratio);
  }
  ASSERT_GT(close, 0) << "the bound must close a submap";
  ASSERT_GE(compared, 8);
  std::printf("worst over %ld frames: re-anchored oracle e^%.4f, %.4f sigma; world-frame filter e^%.3f\n", compared,
              worst.covariance_log_ratio, worst.estimate_sigmas, worst_world.covariance_log_ratio);
  EXPECT_LT(worst.covariance_log_ratio, 0.02);
  EXPECT_LT(worst.estimate_sigmas, 0.02);
}

// A submap that inherited a prior is refused: the prior (and the start velocity's copy) would
// stay in the old base's coordinates while the posterior moved to the new ones.
TEST(SubmapMatchesReanchoredFilter, AnInheritedSubmapIsRefusedAndLeftAsItWas) {
  SyntheticOptions so;
  so.frames = 200;
  so.seed = 3;
  const Dataset data = simulate_scenario("loop", so);
  SubmapBuilderOptions o;
  o.filter_options.sigma_pixel_px = so.pixel_sigma_px;
  o.max_features = 30;
  const PinholeRadTanCamera camera(data.calibration);
  SubmapBuilder b(camera, o);
  std::set<long> known_ids;
  b.start(0, data.groundtruth[0].timestamp_s, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
          known_points_in_first_base(data, &known_ids));
  bool closed = false;
  for (long f = 0; f < 200 && !closed; ++f) {
    const FrameInput in = frame_input(data, f, known_ids, true);
    closed = b.process(f, data.groundtruth[static_cast<size_t>(f)].timestamp_s, in.seen, in.candidates).closed;
  }
  ASSERT_TRUE(closed);
  const Eigen::VectorXd x = b.filter().state().x;
  const Eigen::MatrixXd P = b.filter().covariance();
  Eigen::Matrix3d R_ref;
  EXPECT_FALSE(reanchor_at_camera(b, &R_ref));
  EXPECT_TRUE(b.filter().state().x == x);
  EXPECT_TRUE(b.filter().covariance() == P);
}

}  // namespace
}  // namespace srslam
