// A new feature's inverse-depth prior read from the map (local/features/scene_depth.hpp), and
// its use by every filter's initialisation: the median is over the determined features and the
// known points in front of the camera, undetermined inverse-depth entries do not count, and a
// feature's own ρ0 keeps the configured prior's shape σ_ρ/ρ0 in the EKF, the UKF and the SRUKF.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "datasets/synthetic_world.hpp"
#include "local/features/map_management.hpp"
#include "local/features/scene_depth.hpp"
#include "local/models/measurement_model.hpp"

namespace srslam {
namespace {

struct Point {
  Eigen::Vector3d position;
  bool inverse_depth = false;
  double sigma_rho = 0.0;  // inverse depth only
};

// An EKF at the origin looking along +z holding the given points (ids 10, 11, …).
std::unique_ptr<Filter> filter_holding(const std::vector<Point>& points) {
  FilterState s;
  Eigen::Index offset = 0;
  for (std::size_t k = 0; k < points.size(); ++k) {
    MapEntry e;
    e.id = 10 + static_cast<long>(k);
    e.kind = points[k].inverse_depth ? MapEntryKind::inverse_depth : MapEntryKind::xyz;
    e.offset = offset;
    offset += points[k].inverse_depth ? 6 : 3;
    s.layout.entries.push_back(e);
  }
  s.x.setZero(s.layout.state_dim());
  Eigen::MatrixXd P = Eigen::MatrixXd::Identity(s.x.size(), s.x.size()) * 1e-6;
  for (std::size_t k = 0; k < points.size(); ++k) {
    const MapEntry& e = s.layout.entries[k];
    const Eigen::Vector3d& X = points[k].position;
    if (!points[k].inverse_depth) {
      s.x.segment<3>(e.offset) = X;
      continue;
    }
    // Anchored at the origin: θ, φ of the ray, ρ = 1/|X|.
    s.x(e.offset) = std::atan2(X.x(), X.z());
    s.x(e.offset + 1) = std::atan2(-X.y(), std::hypot(X.x(), X.z()));
    s.x(e.offset + 2) = 1.0 / X.norm();
    P(e.offset + 2, e.offset + 2) = points[k].sigma_rho * points[k].sigma_rho;
  }
  auto f = make_filter("ekf", PinholeRadTanCamera(synthetic_camera(false)), {});
  f->initialise(s, P);
  return f;
}

TEST(SceneDepth, MedianOverDeterminedFeaturesInFront) {
  std::vector<Point> points = {{{0, 0, 2}}, {{0.5, 0, 3}}, {{0, -1, 4}}, {{0, 0, -3}}};
  // The entry reproduces its point (the anchor ray at depth 1/ρ).
  const auto f0 = filter_holding({{{0.3, -0.2, 5}, true, 0.01}});
  const MapEntry& e0 = f0->state().layout.entries[0];
  EXPECT_LT((entry_to_point(e0.kind, f0->state().x.data() + e0.offset) - Eigen::Vector3d(0.3, -0.2, 5)).norm(), 1e-12);

  // Three XYZ points in front (2, √9.25, √17 away) and one behind: the median is the middle one.
  EXPECT_DOUBLE_EQ(scene_inverse_depth(*filter_holding(points)), 1.0 / std::sqrt(9.25));
  // An inverse-depth point known to 2 % counts; one whose σ_ρ is ρ does not.
  points.push_back({{0, 0, 1.5}, true, 0.02 / 1.5});
  points.push_back({{0, 0, 10}, true, 0.1});
  // {1/1.5, 1/2, 1/√9.25, 1/√17} count: the upper middle, 1/2.
  EXPECT_DOUBLE_EQ(scene_inverse_depth(*filter_holding(points)), 0.5);
  // Too few: no scene depth, the caller keeps its prior.
  EXPECT_EQ(scene_inverse_depth(*filter_holding({{{0, 0, 2}}, {{0, 0, 3}}})), 0.0);
  // Known points count too, those behind the camera do not.
  const std::vector<Eigen::Vector3d> known = {{0, 0, 6}, {1, 0, 8}, {0, 0, -2}};
  EXPECT_DOUBLE_EQ(scene_inverse_depth(*filter_holding({{{0, 0, 2}}}), known), 1.0 / 6.0);
}

TEST(SceneDepth, ManagerHandsTheSceneDepthToNewFeatures) {
  const auto f = filter_holding({{{0, 0, 2}}, {{0, 0, 4}}, {{0, 0, 5}}});
  const std::vector<Eigen::Vector3d> known = {{0, 0, 8}, {0, 1, 10}, {0, 0, 12}};
  const std::vector<FeatureCandidate> c = {{1, {500, 400}}};
  const auto first_prior = [&](const MapManagementOptions& o, const std::vector<Eigen::Vector3d>& points) {
    MapManager m(o, 640, 480);
    m.record(3, {{10, 11, 12}, {}});  // searched, none matched: room for new features
    const MapDecisions d = m.decide(3, *f, {}, c, points);
    EXPECT_EQ(d.add.size(), 1u);
    return d.add.empty() ? -1.0 : d.add[0].inverse_depth;
  };
  MapManagementOptions o;  // the default: the known points alone
  EXPECT_DOUBLE_EQ(first_prior(o, known), 1.0 / std::sqrt(101.0));
  EXPECT_EQ(first_prior(o, {}), 0.0);  // none: the configured prior
  o.inverse_depth_from_map = true;
  EXPECT_DOUBLE_EQ(first_prior(o, {}), 1.0 / 4.0);
  EXPECT_DOUBLE_EQ(first_prior(o, known), 1.0 / 5.0);  // {1/2, 1/4, 1/5, 1/8, 1/√101, 1/12}
  o.inverse_depth_from_known_points = false;
  o.inverse_depth_from_map = false;
  EXPECT_EQ(first_prior(o, known), 0.0);
}

TEST(SceneDepth, OwnPriorKeepsTheConfiguredShapeInEveryFilter) {
  FilterOptions fo;
  fo.initial_inverse_depth_per_m = 1.0;
  fo.sigma_inverse_depth_per_m = 0.8;
  const PinholeRadTanCamera camera(synthetic_camera(false));
  FilterState s;
  s.x.setZero(s.layout.state_dim());
  const Eigen::MatrixXd P0 = Eigen::MatrixXd::Identity(s.x.size(), s.x.size()) * 1e-4;
  for (const char* name : {"ekf", "ukf", "srukf"}) {
    auto f = make_filter(name, camera, fo);
    f->initialise(s, P0);
    NewFeature own{5, {300, 200}, 0.25}, configured{6, {100, 50}};
    const FeatureStatus st = f->add_inverse_depth_features({own, configured}, false);
    ASSERT_TRUE(st.ok) << name << ": " << st.what;
    const FilterState& after = f->state();
    ASSERT_EQ(after.layout.entries.size(), 2u);
    const Eigen::Index a = after.layout.entries[0].offset, b = after.layout.entries[1].offset;
    EXPECT_EQ(after.x(a + 2), 0.25) << name;
    EXPECT_EQ(after.x(b + 2), 1.0) << name;
    // ρ is independent of everything else at its start: its variance is the prior's alone.
    EXPECT_NEAR(f->marginal_covariance(a + 2, 1)(0, 0), std::pow(0.8 * 0.25, 2), 1e-12) << name;
    EXPECT_NEAR(f->marginal_covariance(b + 2, 1)(0, 0), std::pow(0.8, 2), 1e-12) << name;
    NewFeature broken{7, {320, 240}, std::nan("")};
    EXPECT_FALSE(f->add_inverse_depth_features({broken}, false).ok) << name;
  }
}

}  // namespace
}  // namespace srslam
