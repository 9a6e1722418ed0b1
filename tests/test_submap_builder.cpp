// The submap builder against the rules it implements: the bound closes submaps, frames and
// links chain without gaps, the hand-off re-expresses the visible features in the new base
// (checked against the mean transformed directly), the export is an upper factor over
// [features | end pose], and a lost track starts an unlinked submap.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cstdio>
#include <map>
#include <set>

#include "datasets/synthetic_world.hpp"
#include "global/mapper/edge_information.hpp"
#include "local/submap/submap_builder.hpp"
#include "tests/support/builder_runs.hpp"

namespace srslam {
namespace {

// The run of `srslam run`'s noise (0.5 px); `blank` frames get no observations.
BuiltRun build(const Dataset& data, SubmapBuilderOptions o, const std::set<long>& blank = {}) {
  o.filter_options.sigma_pixel_px = 0.5;
  BuilderFeed feed;
  feed.blank = blank;
  return run_builder(data, o, feed);
}

Dataset loop_data(long frames, uint64_t seed) {
  SyntheticOptions so;
  so.frames = frames;
  so.seed = seed;
  return simulate_scenario("loop", so);
}

// 700 frames of loop seed 2 with a bound of 40 features: several submaps.
constexpr int kBoundedFeatures = 40;
BuiltRun bounded_loop_run() {
  SubmapBuilderOptions o;
  o.max_features = kBoundedFeatures;
  return build(loop_data(700, 2), o);
}

TEST(SubmapBuilder, BoundClosesSubmapsThatChainWithoutGaps) {
  const BuiltRun run = bounded_loop_run();
  const SubmapBuilderOptions o;
  ASSERT_GE(run.submaps.size(), 3u);
  EXPECT_GE(run.tracked, 690);
  for (size_t k = 0; k < run.submaps.size(); ++k) {
    const Submap& s = run.submaps[k];
    SCOPED_TRACE(k);
    EXPECT_EQ(s.id, static_cast<long>(k));
    EXPECT_EQ(s.previous_id, static_cast<long>(k) - 1);
    EXPECT_FALSE(s.closed_by_lost_track);
    EXPECT_EQ(static_cast<long>(s.frame_poses_base.size()), s.last_frame - s.first_frame + 1);
    EXPECT_EQ(s.frame_timestamps_s.size(), s.frame_poses_base.size());
    if (k > 0) {
      EXPECT_EQ(s.first_frame, run.submaps[k - 1].last_frame + 1);
    }
    // The end pose is the last frame's pose: the next submap's base.
    EXPECT_TRUE(s.end_pose_base.matrix().isApprox(s.frame_poses_base.back().matrix(), 0.0));
    // The state bound (checked on the exported points, which are at most the state's features).
    EXPECT_LE(static_cast<int>(s.features.size()), kBoundedFeatures + o.tracker.map.max_new_per_frame);
    // The export: upper triangular over [features | end pose | end velocity | start velocity
    // (inherited submaps only)], finite, no more rows than columns.
    const Eigen::MatrixXd& R = s.sqrt_information;
    EXPECT_TRUE(s.exports_end_velocity);
    EXPECT_EQ(s.exports_start_velocity, k > 0);
    EXPECT_EQ(R.cols(), 3 * static_cast<Eigen::Index>(s.features.size()) + 12 + (k > 0 ? 6 : 0));
    EXPECT_EQ(R.cols(), s.exported_columns());
    for (const SubmapFeature& f : s.features) EXPECT_GE(f.id, 0) << "the start-velocity copy is not a feature";
    EXPECT_EQ(s.sqrt_information_offset.size(), R.rows());
    EXPECT_TRUE(s.sqrt_information_offset.allFinite());
    if (k == 0) EXPECT_EQ(s.sqrt_information_offset.cwiseAbs().maxCoeff(), 0.0) << "nothing inherited, nothing subtracted";
    EXPECT_LE(R.rows(), R.cols());
    EXPECT_TRUE(R.allFinite());
    for (Eigen::Index i = 0; i < R.rows(); ++i)
      for (Eigen::Index j = 0; j < std::min(i, R.cols()); ++j) EXPECT_EQ(R(i, j), 0.0);
  }
  EXPECT_EQ(run.submaps.back().last_frame, 699);
}

TEST(SubmapBuilder, HandOffReexpressesTheVisibleFeaturesInTheNewBase) {
  const Dataset data = loop_data(500, 4);
  SubmapBuilderOptions o;
  o.max_features = 40;
  const BuiltRun run = build(data, o);
  ASSERT_GE(run.submaps.size(), 2u);
  for (size_t k = 0; k + 1 < run.submaps.size(); ++k) {
    const Submap& a = run.submaps[k];
    const Submap& b = run.submaps[k + 1];
    // The hand-off mean holds the inherited entries in the new base: an XYZ point X of the old
    // submap sits at R̂ᵀ(X − r̂) there, up to the unscented transform's second-order correction.
    std::map<long, Eigen::Vector3d> old_points;
    for (const SubmapFeature& f : a.features) old_points[f.id] = f.position_base;
    const SE3 base_inv = a.end_pose_base.inverse();
    long compared = 0;
    Eigen::Index off = 0;
    for (size_t e = 0; e < a.handoff.entry_ids.size(); ++e) {
      const bool xyz = a.handoff.entry_kinds[e] == 0;
      const auto it = old_points.find(a.handoff.entry_ids[e]);
      if (xyz && it != old_points.end()) {
        const Eigen::Vector3d expect = base_inv * it->second;
        EXPECT_LT((a.handoff.mean.segment<3>(off) - expect).norm(), 1e-2 * (1.0 + expect.norm()))
            << "feature " << a.handoff.entry_ids[e];
        ++compared;
      }
      off += xyz ? 3 : 6;
    }
    EXPECT_GT(compared, 0);
    // The camera starts at its base exactly; the inherited features keep their ids.
    EXPECT_EQ(a.handoff.mean.size(), off + 12);
    EXPECT_EQ(a.handoff.mean.segment<6>(off).norm(), 0.0);
    std::set<long> inherited;
    for (const SubmapFeature& f : b.features)
      if (f.inherited) inherited.insert(f.id);
    for (long id : inherited)
      EXPECT_NE(std::find(a.handoff.entry_ids.begin(), a.handoff.entry_ids.end(), id), a.handoff.entry_ids.end());
  }
}

// The end pose's information as the filter has it (Submap::end_pose_sqrt_information) against
// the same marginal taken from the export (the pose graph's two weightings,
// global/mapper/edge_information.hpp). The first submap inherited nothing, so its export is the
// posterior and the two must agree; every later one had its inherited prior subtracted, so
// the export may only have less information, never more.
TEST(SubmapBuilder, EndPoseInformationIsTheExportsWithTheInheritedPriorKept) {
  const BuiltRun run = bounded_loop_run();
  ASSERT_GE(run.submaps.size(), 3u);
  OdometryWeighting from_filter, from_export;
  from_export.from_filter_end_pose = false;
  for (size_t k = 0; k < run.submaps.size(); ++k) {
    const Submap& s = run.submaps[k];
    SCOPED_TRACE(k);
    ASSERT_EQ(s.end_pose_sqrt_information.rows(), 6);
    ASSERT_EQ(s.end_pose_sqrt_information.cols(), 6);
    const OdometryInformation a = odometry_sqrt_information(s, from_filter), b = odometry_sqrt_information(s, from_export);
    ASSERT_FALSE(a.fallback || b.fallback);
    const Matrix7d la = a.sqrt_information.transpose() * a.sqrt_information;
    const Matrix7d lb = b.sqrt_information.transpose() * b.sqrt_information;
    if (k == 0) {
      EXPECT_LT((la - lb).norm() / la.norm(), 1e-6);
      continue;
    }
    // Λ_filter − Λ_export ⪰ 0, up to the rounding of two inversions.
    const Eigen::SelfAdjointEigenSolver<Matrix7d> d(la - lb);
    EXPECT_GT(d.eigenvalues().minCoeff(), -1e-6 * la.norm());
  }
}

// A hand-off feature the map manager deletes is no longer inherited, even when the same id is
// started again in that submap (the synthetic feed offers every visible id as a candidate):
// the new copy is a new feature, and the old prior must not be subtracted from it. Gross
// outliers and a strict match ratio make the manager delete features.
TEST(SubmapBuilder, AnInheritedFeatureDeletedAndStartedAgainIsNew) {
  SyntheticOptions so;
  so.frames = 900;
  so.seed = 4;
  so.gross_outlier_fraction = 0.2;
  SubmapBuilderOptions o;
  o.max_features = 30;
  o.tracker.map.min_match_ratio = 0.9;  // so that outliers get features deleted often
  o.record_close_diagnostics = true;
  const BuiltRun run = build(simulate_scenario("loop", so), o);
  ASSERT_GE(run.submaps.size(), 3u);
  long restarted = 0, deleted = 0;
  for (size_t k = 1; k < run.submaps.size(); ++k) {
    const Submap& s = run.submaps[k];
    const SubmapCloseDiagnostics& d = run.close_diagnostics.at(s.id);
    const std::set<long> handed(run.submaps[k - 1].handoff.entry_ids.begin(), run.submaps[k - 1].handoff.entry_ids.end());
    for (const auto& [id, frame] : d.deleted) {
      if (!handed.count(id)) continue;
      ++deleted;
      const auto again = d.started.find(id);
      restarted += again != d.started.end() && again->second >= frame;
    }
    for (const SubmapFeature& f : s.features) {
      const auto del = d.deleted.find(f.id);
      if (f.inherited) {
        EXPECT_TRUE(handed.count(f.id)) << f.id;
        EXPECT_TRUE(del == d.deleted.end()) << "feature " << f.id << " was deleted in submap " << s.id;
      }
    }
  }
  std::printf("%ld hand-off features deleted, %ld of them started again\n", deleted, restarted);
  EXPECT_GT(restarted, 0) << "the case this test is about did not happen";
}

TEST(SubmapBuilder, LostTrackStartsAnUnlinkedSubmap) {
  const Dataset data = loop_data(300, 5);
  std::set<long> blank;
  for (long f = 120; f < 150; ++f) blank.insert(f);  // 30 dropped frames
  const BuiltRun run = build(data, SubmapBuilderOptions(), blank);
  bool lost = false, unlinked_after = false;
  for (size_t k = 0; k < run.submaps.size(); ++k) {
    if (run.submaps[k].closed_by_lost_track) {
      lost = true;
      if (k + 1 < run.submaps.size()) unlinked_after = run.submaps[k + 1].previous_id == -1;
    }
  }
  EXPECT_TRUE(lost);
  EXPECT_TRUE(unlinked_after);
  // Every frame is still covered once, in order.
  long next = 0;
  for (const Submap& s : run.submaps) {
    EXPECT_EQ(s.first_frame, next);
    next = s.last_frame + 1;
  }
  EXPECT_EQ(next, 300);
}

}  // namespace
}  // namespace srslam
