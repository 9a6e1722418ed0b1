// The map manager's decisions, each against the rule it implements: new features only in
// empty cells and only when too few are matched; deletion after repeated match failures and
// not before; the state bound removes the features unmatched for longest and never one matched
// now; conversion by the linearity index, lowest first, bounded per frame.
#include <gtest/gtest.h>

#include <algorithm>

#include "datasets/synthetic_world.hpp"
#include "local/filter/feature_conversion.hpp"
#include "local/features/map_management.hpp"

namespace srslam {
namespace {

constexpr int kW = 320, kH = 240;

// An EKF holding `n` XYZ points with ids 100, 101, …: the manager only reads layouts and marginals.
std::unique_ptr<Filter> filter_with_points(const PinholeRadTanCamera& camera, int n) {
  FilterState s;
  for (int k = 0; k < n; ++k) {
    MapEntry e;
    e.id = 100 + k;
    e.offset = 3 * k;
    s.layout.entries.push_back(e);
  }
  s.x.setZero(s.layout.state_dim());
  for (int k = 0; k < n; ++k) s.x.segment<3>(3 * k) = Eigen::Vector3d(0.1 * k, 0, 3);
  auto f = make_filter("ekf", camera, {});
  f->initialise(s, Eigen::MatrixXd::Identity(s.x.size(), s.x.size()) * 1e-2);
  return f;
}

bool contains(const std::vector<long>& v, long id) { return std::find(v.begin(), v.end(), id) != v.end(); }

class MapManagement : public ::testing::Test {
 protected:
  PinholeRadTanCamera camera_{synthetic_camera(false)};
};

TEST_F(MapManagement, AddsOnlyInEmptyCellsWhenTooFewAreMatched) {
  MapManagementOptions o;
  o.max_new_per_frame = 10;
  MapManager m(o, kW, kH);
  const auto f = filter_with_points(camera_, 2);
  m.record(5, {{100, 101}, {100, 101}});
  // The two state features sit in the top-left cell (0..79 × 0..79).
  const std::vector<Eigen::Vector2d> predicted = {{20, 20}, {60, 60}};
  std::vector<FeatureCandidate> c = {
      {1, {40, 40}},    // top-left cell: occupied
      {2, {120, 40}},   // second cell
      {3, {130, 50}},   // second cell again: taken by 2 in the first pass, far enough for the second
      {4, {3, 200}},    // too close to the border
      {5, {300, 220}},  // bottom-right cell
      {100, {200, 120}} // already in the state
  };
  const MapDecisions d = m.decide(5, *f, predicted, c);
  std::vector<long> added;
  for (const NewFeature& a : d.add) added.push_back(a.id);
  EXPECT_TRUE(contains(added, 2));
  EXPECT_TRUE(contains(added, 5));
  EXPECT_FALSE(contains(added, 4));
  EXPECT_FALSE(contains(added, 100));
  // Empty cells first: 2 and 5 come before any candidate in an occupied cell.
  ASSERT_GE(added.size(), 2u);
  EXPECT_EQ(added[0], 2);
  EXPECT_EQ(added[1], 5);
  // The budget: at most max_visible − matched.
  o.max_new_per_frame = 1;
  MapManager one(o, kW, kH);
  one.record(5, {{100, 101}, {100, 101}});
  EXPECT_EQ(one.decide(5, *f, predicted, c).add.size(), 1u);
}

TEST_F(MapManagement, AddsNothingWhenEnoughAreMatched) {
  MapManagementOptions o;
  o.min_visible_features = 2;
  MapManager m(o, kW, kH);
  const auto f = filter_with_points(camera_, 2);
  m.record(3, {{100, 101}, {100, 101}});
  const MapDecisions d = m.decide(3, *f, {{20, 20}, {60, 60}}, {{7, {200, 200}}});
  EXPECT_TRUE(d.add.empty());
}

TEST_F(MapManagement, DeletesAfterRepeatedMatchFailuresOnly) {
  MapManagementOptions o;  // 10 attempts, half matched
  MapManager m(o, kW, kH);
  const auto f = filter_with_points(camera_, 3);
  // 100 always matched; 101 matched 4 of 9, then 4 of 10; 102 matched 5 of 10 (exactly half: kept).
  for (long k = 0; k < 10; ++k) {
    FrameMatchReport r;
    r.attempted = {100, 101, 102};
    r.matched = {100};
    if (k < 4) r.matched.push_back(101);
    if (k % 2 == 0) r.matched.push_back(102);
    m.record(k, r);
    const MapDecisions d = m.decide(k, *f, {}, {});
    if (k < 9) {
      EXPECT_TRUE(d.delete_ids.empty()) << "frame " << k;
    } else {
      EXPECT_EQ(d.delete_ids, std::vector<long>{101});
    }
  }
  m.forget({101});
  EXPECT_TRUE(m.decide(9, *filter_with_points(camera_, 1), {}, {}).delete_ids.empty());
}

TEST_F(MapManagement, StateBoundRemovesTheStalestAndNeverAMatchedOne) {
  MapManagementOptions o;
  o.max_features = 4;
  o.max_new_per_frame = 3;
  MapManager m(o, kW, kH);
  const auto f = filter_with_points(camera_, 4);  // ids 100..103
  m.record(1, {{100, 101, 102, 103}, {100, 101, 102, 103}});
  m.record(2, {{101, 102, 103}, {101, 102, 103}});
  m.record(3, {{102}, {102}});
  // Now 102 is the only one matched: three candidates want in, the bound is 4.
  const MapDecisions d =
      m.decide(3, *f, {{20, 20}, {25, 25}, {30, 30}, {35, 35}}, {{1, {200, 50}}, {2, {200, 200}}, {3, {50, 200}}});
  EXPECT_EQ(d.add.size(), 3u);
  ASSERT_EQ(d.delete_ids.size(), 3u);
  EXPECT_EQ(d.delete_ids[0], 100);  // last matched at frame 1
  EXPECT_FALSE(contains(d.delete_ids, 102));
}

TEST_F(MapManagement, ConvertsByLinearityIndexLowestFirst) {
  MapManagementOptions o;
  o.max_conversions_per_frame = 1;
  MapManager m(o, kW, kH);
  // Two inverse-depth entries seen from a camera moved sideways: the one with the smaller σ_ρ
  // has the lower index.
  FilterState s;
  for (int k = 0; k < 2; ++k) {
    MapEntry e;
    e.id = 7 + k;
    e.kind = MapEntryKind::inverse_depth;
    e.offset = 6 * k;
    s.layout.entries.push_back(e);
  }
  s.x.setZero(s.layout.state_dim());
  for (int k = 0; k < 2; ++k) s.x.segment<6>(6 * k) << 0.05 * k, 0.0, 0.5, 0, 0, 0;
  s.x.segment<3>(s.layout.camera_offset() + kCamPos) = Eigen::Vector3d(1.0, 0, 0);
  Eigen::MatrixXd P = Eigen::MatrixXd::Identity(s.x.size(), s.x.size()) * 1e-4;
  P(2, 2) = 1e-4;  // σ_ρ = 0.01 → L_d ≈ 0.08·|cos α|
  P(8, 8) = 4e-6;  // σ_ρ = 0.002
  auto f = make_filter("ekf", camera_, {});
  f->initialise(s, P);
  const double L0 = linearity_index(f->state(), 0, P.block<6, 6>(0, 0));
  const double L1 = linearity_index(f->state(), 1, P.block<6, 6>(6, 6));
  ASSERT_LT(L1, L0);
  ASSERT_LT(L0, o.linearity_threshold);
  const MapDecisions d = m.decide(0, *f, {}, {});
  EXPECT_EQ(d.convert_ids, std::vector<long>{8});
  o.max_conversions_per_frame = 2;
  EXPECT_EQ(MapManager(o, kW, kH).decide(0, *f, {}, {}).convert_ids, (std::vector<long>{8, 7}));
  o.linearity_threshold = 0.5 * (L0 + L1);
  EXPECT_EQ(MapManager(o, kW, kH).decide(0, *f, {}, {}).convert_ids, std::vector<long>{8});
}

}  // namespace
}  // namespace srslam
