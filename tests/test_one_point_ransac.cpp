// 1-point RANSAC on a synthetic frame: gross outliers that each pass the χ² gate (the prior is
// wide enough to let them in) are rejected by the consensus, every inlier is kept (in the
// low-innovation set or rescued), and the gate alone would have used the outliers.
#include <gtest/gtest.h>

#include <random>
#include <set>

#include "common/so3.hpp"
#include "local/models/measurement_model.hpp"
#include "local/features/one_point_ransac.hpp"
#include "local/features/tracker.hpp"
#include "tests/support/plane_scene.hpp"

namespace srslam {
namespace {

using plane_scene::intrinsics;

struct Frame {
  FilterState x0;
  Eigen::MatrixXd P0;
  FrameObservations seen;
  std::set<long> outliers, inliers;
};

// 30 XYZ points 2–4 m ahead; the estimate is off the truth by a draw from its own prior
// (camera 4 cm and 0.02 rad per axis, points 1 cm); pixels carry 1 px noise; `outlier_ids`
// are moved by 20 px in a random direction.
Frame make_frame(const PinholeRadTanCamera& cam, uint64_t seed, int n_outliers) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 30;
  Frame f;
  f.x0.x.setZero(3 * n + kCameraDim);
  f.P0.setZero(3 * n + kCameraDim, 3 * n + kCameraDim);
  std::vector<Eigen::Vector3d> truth;
  for (int i = 0; i < n; ++i) {
    const double z = 2.0 + 2.0 * (0.5 * (u(rng) + 1));
    const Eigen::Vector3d X(u(rng) * 0.5 * z, u(rng) * 0.35 * z, z);
    truth.push_back(X);
    f.x0.layout.entries.push_back({i, MapEntryKind::xyz, 3 * i});
    for (int a = 0; a < 3; ++a) {
      f.x0.x(3 * i + a) = X(a) + 0.01 * g(rng);
      f.P0(3 * i + a, 3 * i + a) = 0.01 * 0.01;
    }
  }
  const Eigen::Index c = 3 * n;
  Eigen::Vector3d r_true, phi_true;
  for (int a = 0; a < 3; ++a) {
    r_true(a) = 0.04 * g(rng);
    phi_true(a) = 0.02 * g(rng);
    f.P0(c + kCamPos + a, c + kCamPos + a) = 0.04 * 0.04;
    f.P0(c + kCamRot + a, c + kCamRot + a) = 0.02 * 0.02;
    f.P0(c + kCamVel + a, c + kCamVel + a) = 0.01 * 0.01;
    f.P0(c + kCamAngVel + a, c + kCamAngVel + a) = 0.01 * 0.01;
  }
  const Eigen::Matrix3d R_true = SO3::exp(phi_true).matrix();
  for (int i = 0; i < n; ++i) {
    Eigen::Vector2d uv;
    if (!cam.project(R_true.transpose() * (truth[i] - r_true), &uv)) continue;
    uv += Eigen::Vector2d(g(rng), g(rng));
    if (i < n_outliers) {
      const double a = M_PI * u(rng);
      uv += 20.0 * Eigen::Vector2d(std::cos(a), std::sin(a));
      f.outliers.insert(i);
    } else {
      f.inliers.insert(i);
    }
    f.seen[i] = uv;
  }
  return f;
}

TrackerFrameReport run_frame(const PinholeRadTanCamera& cam, const Frame& f, bool ransac) {
  FilterOptions fo;
  fo.sigma_pixel_px = 1.0;
  std::unique_ptr<Filter> filter = make_filter("srukf", cam, fo);
  filter->initialise(f.x0, f.P0);
  TrackerOptions to;
  to.one_point_ransac = ransac;
  Tracker tracker({filter.get()}, to, 640, 480);
  tracker.predict_targets(f.seen);
  return tracker.update(1, f.seen);
}

TEST(OnePointRansac, RejectsGrossOutliersThatPassTheGateAndKeepsEveryInlier) {
  const PinholeRadTanCamera cam(intrinsics());
  for (uint64_t seed : {1, 2, 3}) {
    SCOPED_TRACE(seed);
    const Frame f = make_frame(cam, seed, 6);
    ASSERT_EQ(f.seen.size(), 30u);
    // The gate alone lets most outliers in (the prior's innovations are about 10 px a side):
    // those are the consensus step's job.
    const TrackerFrameReport gate_only = run_frame(cam, f, false);
    long passed_gate = 0;
    for (long id : gate_only.matches.matched) passed_gate += f.outliers.count(id);
    EXPECT_GE(passed_gate, 4);
    EXPECT_EQ(gate_only.gated_out, static_cast<long>(f.outliers.size()) - passed_gate);

    const TrackerFrameReport r = run_frame(cam, f, true);
    const std::set<long> used(r.matches.matched.begin(), r.matches.matched.end());
    for (long id : f.outliers) EXPECT_FALSE(used.count(id)) << "outlier " << id << " was used";
    for (long id : f.inliers) EXPECT_TRUE(used.count(id)) << "inlier " << id << " was dropped";
    EXPECT_EQ(r.ransac_rejected, passed_gate);
    EXPECT_EQ(r.measured, static_cast<long>(f.inliers.size()));
    EXPECT_GE(r.hypotheses, 1);
    EXPECT_LE(r.hypotheses, OnePointRansacOptions().max_hypotheses);
  }
}

TEST(OnePointRansac, AFrameWithoutOutliersLosesNothing) {
  const PinholeRadTanCamera cam(intrinsics());
  const Frame f = make_frame(cam, 9, 0);
  const TrackerFrameReport r = run_frame(cam, f, true);
  EXPECT_EQ(r.measured, 30);
  EXPECT_EQ(r.ransac_rejected, 0);
}

TEST(OnePointRansac, HypothesisCountFollowsTheInlierRatio) {
  EXPECT_EQ(hypotheses_needed(0.5, 0.99, 100), 7);   // log 0.01 / log 0.5 = 6.64
  EXPECT_EQ(hypotheses_needed(0.9, 0.99, 100), 2);   // 2.0
  EXPECT_EQ(hypotheses_needed(0.1, 0.99, 30), 30);   // 43.7, capped
  EXPECT_EQ(hypotheses_needed(1.0, 0.99, 30), 1);
  EXPECT_EQ(hypotheses_needed(0.0, 0.99, 30), 30);
}

TEST(OnePointRansac, TooFewMatchesSkipTheConsensus) {
  const PinholeRadTanCamera cam(intrinsics());
  const Frame f = make_frame(cam, 4, 0);
  FilterOptions fo;
  std::unique_ptr<Filter> filter = make_filter("srukf", cam, fo);
  filter->initialise(f.x0, f.P0);
  std::vector<MeasurementTarget> targets(3);
  for (size_t k = 0; k < 3; ++k) targets[k].entry = k;
  const PredictedMeasurements p = filter->predict_measurements(targets);
  const OnePointConsensus c =
      select_low_innovation_inliers(*filter, p, {0, 1, 2}, {f.seen.at(0), f.seen.at(1), f.seen.at(2)}, {}, 1);
  EXPECT_TRUE(c.skipped);
  EXPECT_EQ(c.low_innovation.size(), 3u);
  EXPECT_EQ(c.hypotheses, 0);
}

}  // namespace
}  // namespace srslam
