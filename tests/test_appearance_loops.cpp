// Appearance loop detection between submaps, on synthetic records: ORB at
// given pixels (local/frontend/orb_appearance.hpp), the LSH appearance index (common/
// appearance_index.hpp), and the mapper's appearance candidates through Sim(3) RANSAC and the
// χ² gate (global/mapper/global_mapper.hpp). Descriptors are random bytes with noisy copies (a true
// revisit) and fresh random ones (another place); all seeded, a few seconds in all.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <random>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "common/appearance_index.hpp"
#include "global/mapper/global_mapper.hpp"
#include "global/loops/sim3_ransac.hpp"
#include "datasets/synthetic_world.hpp"
#include "local/features/map_management.hpp"
#include "local/frontend/orb_appearance.hpp"

namespace srslam {
namespace {

BinaryDescriptor random_descriptor(std::mt19937_64& rng) {
  BinaryDescriptor d;
  for (auto& b : d) b = static_cast<std::uint8_t>(rng() & 0xff);
  return d;
}

// `bits` distinct bits flipped: a descriptor of the same point seen again.
BinaryDescriptor noisy_copy(BinaryDescriptor d, int bits, std::mt19937_64& rng) {
  std::vector<int> order(256);
  for (int k = 0; k < 256; ++k) order[k] = k;
  for (int k = 0; k < bits; ++k) {
    std::swap(order[k], order[k + static_cast<int>(rng() % static_cast<std::uint64_t>(256 - k))]);
    d[static_cast<size_t>(order[k] >> 3)] ^= static_cast<std::uint8_t>(1u << (order[k] & 7));
  }
  return d;
}

std::vector<BinaryDescriptor> random_descriptors(int n, std::mt19937_64& rng) {
  std::vector<BinaryDescriptor> out;
  for (int k = 0; k < n; ++k) out.push_back(random_descriptor(rng));
  return out;
}

TEST(AppearanceIndex, HammingDistanceCountsBits) {
  BinaryDescriptor a{}, b{};
  EXPECT_EQ(hamming_distance(a, b), 0);
  b[0] = 0x0f;
  b[31] = 0x80;
  EXPECT_EQ(hamming_distance(a, b), 5);
  b.fill(0xff);
  EXPECT_EQ(hamming_distance(a, b), 256);
}

TEST(AppearanceIndex, FindsTheRevisitedSubmapAmongAThousandDecoys) {
  std::mt19937_64 rng(11);
  AppearanceIndex index;
  const int kSubmaps = 1000, kPerSubmap = 50, kTrue = 437;
  std::vector<BinaryDescriptor> truth;
  for (int s = 0; s < kSubmaps; ++s) {
    std::vector<BinaryDescriptor> d = random_descriptors(kPerSubmap, rng);
    if (s == kTrue) truth = d;
    index.add(s, d);
  }
  ASSERT_EQ(index.size(), kSubmaps * kPerSubmap);
  // 30 of the true submap's points seen again (0–24 bits changed), 20 never seen before.
  std::vector<BinaryDescriptor> query;
  for (int k = 0; k < 30; ++k) query.push_back(noisy_copy(truth[static_cast<size_t>(k)], static_cast<int>(rng() % 25), rng));
  for (const BinaryDescriptor& d : random_descriptors(20, rng)) query.push_back(d);

  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<AppearanceCandidate> c = index.query(query, {}, 5, 3);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("appearance query: %d descriptors against %ld in %.2f ms\n", static_cast<int>(query.size()), index.size(), ms);
  ASSERT_EQ(c.size(), 1u);  // random descriptors are ~128 bits apart: no decoy reaches 5 matches
  EXPECT_EQ(c[0].submap, kTrue);
  EXPECT_GE(c[0].matches.size(), 26u);
  for (const AppearanceMatch& m : c[0].matches) {
    EXPECT_LT(m.query, 30);
    EXPECT_EQ(m.entry, m.query);  // the copy of entry k is query k
  }
  // Its speed against the number of submaps: bench_global's BM_AppearanceNeighbours.

  // Skipped: the true submap is left out, and nothing else qualifies.
  std::vector<char> skipped(kSubmaps, 0);
  skipped[kTrue] = 1;
  EXPECT_TRUE(index.query(query, skipped, 5, 3).empty());
}

// neighbours() against the oracle, an exhaustive scan: everything it returns is a stored entry
// at exactly the distance it says, within the limit, nearest first (ties in insertion order);
// and of the planted near copies it misses no more than the hashing's odds allow. A copy at
// d ≤ 24 bits shares a 10-bit key with probability ≥ (1 − 24/256)^10 = 0.37 per table, so all
// 16 tables miss it with probability ≤ 6e-4: of 400 copies, more than 3 missed would be a bug.
TEST(AppearanceIndex, NeighboursAreExactlyTheScannedEntriesTheHashingReaches) {
  std::mt19937_64 rng(21);
  AppearanceIndex index;
  std::vector<std::vector<BinaryDescriptor>> stored;
  for (int s = 0; s < 200; ++s) {
    stored.push_back(random_descriptors(30, rng));
    index.add(s, stored.back());
  }
  const int kLimit = 50;
  int planted = 0, found_planted = 0;
  for (int q = 0; q < 400; ++q) {
    const int s = static_cast<int>(rng() % 200), e = static_cast<int>(rng() % 30);
    const BinaryDescriptor query = noisy_copy(stored[static_cast<size_t>(s)][static_cast<size_t>(e)],
                                              static_cast<int>(rng() % 25), rng);
    const std::vector<AppearanceNeighbour> n = index.neighbours(query, kLimit);
    int scanned_within = 0;  // the oracle: every entry within the limit
    for (const auto& sub : stored)
      for (const BinaryDescriptor& d : sub) scanned_within += hamming_distance(query, d) <= kLimit;
    EXPECT_LE(static_cast<int>(n.size()), scanned_within);
    for (size_t k = 0; k < n.size(); ++k) {
      const BinaryDescriptor& d = stored[static_cast<size_t>(n[k].submap)][static_cast<size_t>(n[k].entry)];
      EXPECT_EQ(n[k].distance, hamming_distance(query, d));
      EXPECT_LE(n[k].distance, kLimit);
      if (k > 0)
        EXPECT_TRUE(n[k - 1].distance < n[k].distance ||
                    (n[k - 1].distance == n[k].distance &&
                     std::make_pair(n[k - 1].submap, n[k - 1].entry) < std::make_pair(n[k].submap, n[k].entry)));
    }
    ++planted;
    for (const AppearanceNeighbour& x : n) found_planted += x.submap == s && x.entry == e;
  }
  EXPECT_GE(found_planted, planted - 3);
  // Random descriptors are ~128 bits apart: at a limit of 50 the oracle finds nothing else.
  EXPECT_TRUE(index.neighbours(random_descriptor(rng), kLimit).empty());
}

TEST(AppearanceIndex, RanksByMatchCountAndIsDeterministic) {
  std::mt19937_64 rng(5);
  AppearanceIndex index;
  const std::vector<BinaryDescriptor> a = random_descriptors(40, rng), b = random_descriptors(40, rng);
  index.add(0, random_descriptors(40, rng));
  index.add(1, a);
  index.add(2, b);
  std::vector<BinaryDescriptor> query;
  for (int k = 0; k < 10; ++k) query.push_back(noisy_copy(a[static_cast<size_t>(k)], 8, rng));
  for (int k = 0; k < 25; ++k) query.push_back(noisy_copy(b[static_cast<size_t>(k)], 8, rng));
  const std::vector<AppearanceCandidate> c = index.query(query, {}, 5, 5);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0].submap, 2);
  EXPECT_EQ(c[1].submap, 1);
  EXPECT_EQ(index.query(query, {}, 5, 1).size(), 1u);  // max_candidates
  const std::vector<AppearanceCandidate> again = index.query(query, {}, 5, 5);
  ASSERT_EQ(again.size(), c.size());
  for (size_t k = 0; k < c.size(); ++k) {
    ASSERT_EQ(again[k].matches.size(), c[k].matches.size());
    for (size_t m = 0; m < c[k].matches.size(); ++m) EXPECT_EQ(again[k].matches[m].entry, c[k].matches[m].entry);
  }
}

TEST(AppearanceIndex, AmbiguousMatchesWithinASubmapFailTheRatioTest) {
  std::mt19937_64 rng(9);
  AppearanceIndex index;
  const BinaryDescriptor d = random_descriptor(rng);
  // The submap holds two near-copies of one descriptor (a repeated texture): neither is kept.
  index.add(0, {noisy_copy(d, 4, rng), noisy_copy(d, 5, rng)});
  EXPECT_TRUE(index.query({d}, {}, 1, 3).empty());
  // In two different submaps the same place is a match in each (the ratio is per submap).
  AppearanceIndex two;
  two.add(0, {noisy_copy(d, 4, rng)});
  two.add(1, {noisy_copy(d, 5, rng)});
  EXPECT_EQ(two.query({d}, {}, 1, 3).size(), 2u);
}

// --- the mapper -------------------------------------------------------------------------------

constexpr long kOldId = 0;

struct Place {
  std::vector<Eigen::Vector3d> points;  // in the base of the submap that mapped it first
  std::vector<BinaryDescriptor> descriptors;
};

Place random_place(int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Place p;
  for (int k = 0; k < n; ++k) {
    p.points.emplace_back(2.0 * u(rng), u(rng), 4.0 + 2.0 * u(rng));
    p.descriptors.push_back(random_descriptor(rng));
  }
  return p;
}

void set_appearance(Submap* s, const std::vector<BinaryDescriptor>& d) {
  s->appearance.descriptor_bytes = kAppearanceDescriptorBytes;
  for (size_t k = 0; k < d.size(); ++k) {
    s->appearance.feature_ids.push_back(s->features[k].id);
    s->appearance.descriptors.insert(s->appearance.descriptors.end(), d[k].begin(), d[k].end());
  }
}

// A submap with the given features (fresh ids from `*next_id`) and an end pose one step on.
Submap make_submap(long id, long previous, const std::vector<Eigen::Vector3d>& points,
                   const std::vector<BinaryDescriptor>& descriptors, const SE3& end, long* next_id) {
  Submap s;
  s.id = id;
  s.previous_id = previous;
  s.end_pose_base = end;
  for (const Eigen::Vector3d& p : points) {
    SubmapFeature f;
    f.id = (*next_id)++;
    f.position_base = p;
    s.features.push_back(f);
  }
  set_appearance(&s, descriptors);
  return s;
}

// Old submap 0 maps a place; `between` submaps of other places follow along a chain of end
// poses; the last submap sees 40 of the old points again under new ids, with noisy copies of
// their descriptors, plus 20 points of its own. The chain's poses are the truth, so the loop
// agrees with the odometry and passes the gate.
struct RevisitScene {
  std::vector<Submap> submaps;
  Sim3 T_old_new;  // the truth
};

RevisitScene make_revisit(int between, bool copy_descriptors, bool copy_geometry, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  RevisitScene scene;
  long next_id = 1;
  const SE3 step(SO3::exp(Eigen::Vector3d(0.02, 0.35, -0.03)), Eigen::Vector3d(0.4, 0.05, 0.1));
  const Place old = random_place(60, rng);
  scene.submaps.push_back(make_submap(kOldId, -1, old.points, old.descriptors, step, &next_id));
  SE3 T_old_cur = step;
  for (int k = 1; k <= between; ++k) {
    const Place other = random_place(50, rng);
    scene.submaps.push_back(make_submap(k, k - 1, other.points, other.descriptors, step, &next_id));
    T_old_cur = T_old_cur * step;
  }
  scene.T_old_new = Sim3::from_se3(T_old_cur);
  const Sim3 T_new_old = scene.T_old_new.inverse();
  std::vector<Eigen::Vector3d> points;
  std::vector<BinaryDescriptor> descriptors;
  const Place fresh = random_place(60, rng);
  for (int k = 0; k < 40; ++k) {
    const Eigen::Vector3d p = copy_geometry ? Eigen::Vector3d(T_new_old * old.points[static_cast<size_t>(k)])
                                            : fresh.points[static_cast<size_t>(k)];
    points.push_back(p + 0.003 * Eigen::Vector3d(g(rng), g(rng), g(rng)));
    descriptors.push_back(copy_descriptors ? noisy_copy(old.descriptors[static_cast<size_t>(k)], 12, rng)
                                           : random_descriptor(rng));
  }
  for (int k = 40; k < 60; ++k) {
    points.push_back(fresh.points[static_cast<size_t>(k)]);
    descriptors.push_back(random_descriptor(rng));
  }
  scene.submaps.push_back(make_submap(between + 1, between, points, descriptors, step, &next_id));
  return scene;
}

GlobalMapperOptions appearance_options() {
  GlobalMapperOptions o;
  o.appearance_skip_recent_submaps = 3;
  return o;
}

TEST(AppearanceLoops, TheRevisitIsAnAppearanceCandidateAndRansacRecoversTheSimilarity) {
  const RevisitScene scene = make_revisit(4, true, true, 21);
  GlobalMapper mapper(appearance_options());
  for (size_t k = 0; k + 1 < scene.submaps.size(); ++k) {
    const GlobalUpdate u = mapper.add_submap(scene.submaps[k]);
    ASSERT_EQ(u.status, GlobalUpdateStatus::kOk);
    EXPECT_TRUE(u.candidates.empty());  // other places: nothing looks alike
  }
  const std::vector<LoopCandidate> c = mapper.loop_candidates(scene.submaps.back());
  ASSERT_FALSE(c.empty());
  EXPECT_EQ(c[0].old_id, kOldId);
  EXPECT_EQ(c[0].source, LoopCandidateSource::kAppearance);
  EXPECT_GE(c[0].correspondences, 35);

  const GlobalUpdate u = mapper.add_submap(scene.submaps.back());
  ASSERT_EQ(u.status, GlobalUpdateStatus::kOk);
  ASSERT_EQ(u.candidates.size(), 1u);
  EXPECT_EQ(u.candidates[0].outcome, LoopOutcome::kAccepted);
  EXPECT_EQ(mapper.stats().loops_closed, 1);
  EXPECT_EQ(mapper.stats().appearance_candidates, 1);
  EXPECT_EQ(mapper.stats().appearance_loops_added, 1);
  const LoopEdge& loop = mapper.loop_edges().at(0);
  EXPECT_GE(loop.inliers, 35);
  const Sim3 error = scene.T_old_new.inverse() * loop.T_old_new;
  EXPECT_LT(error.translation().norm(), 0.01);
  EXPECT_LT(error.rotation().log().norm(), 0.005);
  EXPECT_LT(std::abs(std::log(error.scale())), 0.005);
}

TEST(AppearanceLoops, RansacRecoversAScaledSimilarityFromDescriptorMatches) {
  // The appearance index's matches, including its wrong ones, as RANSAC input under a
  // similarity with scale (monocular drift), as the mapper passes them.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  const Place old = random_place(80, rng);
  AppearanceIndex index;
  index.add(0, old.descriptors);
  const Sim3 T_old_new(SO3::exp(Eigen::Vector3d(0.1, -0.7, 0.2)), Eigen::Vector3d(1.0, -0.3, 0.5), 1.3);
  std::vector<Eigen::Vector3d> points_new;
  std::vector<BinaryDescriptor> query;
  for (int k = 0; k < 50; ++k) {
    points_new.push_back(T_old_new.inverse() * old.points[static_cast<size_t>(k)] + 0.002 * Eigen::Vector3d(g(rng), g(rng), g(rng)));
    query.push_back(noisy_copy(old.descriptors[static_cast<size_t>(k)], 15, rng));
  }
  // A quarter of the "matches" are wrong: descriptors copied to points elsewhere.
  for (int k = 0; k < 15; ++k) {
    points_new.push_back(random_place(1, rng).points[0]);
    query.push_back(noisy_copy(old.descriptors[static_cast<size_t>(50 + k)], 10, rng));
  }
  const std::vector<AppearanceCandidate> c = index.query(query, {}, 8, 1);
  ASSERT_EQ(c.size(), 1u);
  Eigen::Matrix3Xd a(3, static_cast<Eigen::Index>(c[0].matches.size())), b(3, a.cols());
  for (Eigen::Index k = 0; k < a.cols(); ++k) {
    a.col(k) = old.points[static_cast<size_t>(c[0].matches[static_cast<size_t>(k)].entry)];
    b.col(k) = points_new[static_cast<size_t>(c[0].matches[static_cast<size_t>(k)].query)];
  }
  const Sim3RansacResult fit = ransac_sim3(a, b, default_loop_ransac_options());
  ASSERT_EQ(fit.status, Sim3RansacStatus::kOk);
  EXPECT_GE(fit.inliers.size(), 45u);
  EXPECT_LE(fit.inliers.size(), 50u);
  const Sim3 error = T_old_new.inverse() * fit.T_A_B;
  EXPECT_LT(error.translation().norm(), 0.01);
  EXPECT_LT(error.rotation().log().norm(), 0.003);
  EXPECT_LT(std::abs(std::log(error.scale())), 0.003);
}

TEST(AppearanceLoops, RecentSubmapsAreSkipped) {
  // Three submaps between: the old one is the fourth back, outside a skip of 3.
  for (int between = 0; between <= 3; ++between) {
    const RevisitScene scene = make_revisit(between, true, true, 4);
    GlobalMapper mapper(appearance_options());
    for (size_t k = 0; k + 1 < scene.submaps.size(); ++k) mapper.add_submap(scene.submaps[k]);
    const std::vector<LoopCandidate> c = mapper.loop_candidates(scene.submaps.back());
    SCOPED_TRACE(between);
    if (between < 3)
      EXPECT_TRUE(c.empty());
    else
      ASSERT_EQ(c.size(), 1u);
  }
}

TEST(AppearanceLoops, AnotherPlaceOrAWrongGeometryClosesNoLoop) {
  {  // random descriptors: not even a candidate
    const RevisitScene scene = make_revisit(4, false, true, 8);
    GlobalMapper mapper(appearance_options());
    for (const Submap& s : scene.submaps) mapper.add_submap(s);
    EXPECT_EQ(mapper.stats().loop_candidates, 0);
    EXPECT_EQ(mapper.stats().loops_closed, 0);
  }
  {  // the descriptors match but the points are elsewhere (a look-alike): RANSAC refuses it
    const RevisitScene scene = make_revisit(4, true, false, 8);
    GlobalMapper mapper(appearance_options());
    GlobalUpdate last;
    for (const Submap& s : scene.submaps) last = mapper.add_submap(s);
    ASSERT_EQ(last.candidates.size(), 1u);
    EXPECT_EQ(last.candidates[0].outcome, LoopOutcome::kRansacFailed);
    EXPECT_EQ(mapper.stats().loops_closed, 0);
  }
  {  // appearance switched off: the same revisit is not found (ids differ)
    GlobalMapperOptions o = appearance_options();
    o.appearance_loops = false;
    GlobalMapper mapper(o);
    for (const Submap& s : make_revisit(4, true, true, 8).submaps) mapper.add_submap(s);
    EXPECT_EQ(mapper.stats().loop_candidates, 0);
  }
}

TEST(AppearanceLoops, MalformedAppearanceIsIgnoredNotFatal) {
  RevisitScene scene = make_revisit(4, true, true, 13);
  scene.submaps.back().appearance.descriptors.resize(17);  // not rows × 32
  GlobalMapper mapper(appearance_options());
  for (const Submap& s : scene.submaps) EXPECT_EQ(mapper.add_submap(s).status, GlobalUpdateStatus::kOk);
  EXPECT_EQ(mapper.stats().loop_candidates, 0);
}

// --- ORB at given pixels ----------------------------------------------------------------------

cv::Mat textured_image(int width, int height) {
  cv::Mat noise(height, width, CV_8UC1);
  cv::RNG rng(17);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat image;
  cv::GaussianBlur(noise, image, cv::Size(0, 0), 2.0);
  cv::normalize(image, image, 0, 255, cv::NORM_MINMAX);
  return image;
}

BinaryDescriptor as_binary(const OrbDescriptor& d) {
  BinaryDescriptor b;
  std::copy(d.begin(), d.end(), b.begin());
  return b;
}

TEST(OrbAppearance, TheSamePointInAShiftedImageHasTheSameDescriptor) {
  const cv::Mat big = textured_image(360, 280);
  const cv::Mat a = big(cv::Rect(0, 0, 320, 240)).clone(), b = big(cv::Rect(7, 3, 320, 240)).clone();
  const std::vector<Eigen::Vector2d> pa{{100.0, 80.0}, {200.0, 150.0}, {60.0, 200.0}, {3.0, 120.0}};
  std::vector<Eigen::Vector2d> pb;
  for (const Eigen::Vector2d& p : pa) pb.push_back(p - Eigen::Vector2d(7.0, 3.0));
  const OrbDescriber orb;
  const std::vector<DescribedPixel> da = orb.describe(a, pa), db = orb.describe(b, pb);
  ASSERT_EQ(da.size(), 4u);
  ASSERT_EQ(db.size(), 4u);
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(da[static_cast<size_t>(k)].valid && db[static_cast<size_t>(k)].valid) << k;
    EXPECT_EQ(hamming_distance(as_binary(da[static_cast<size_t>(k)].descriptor), as_binary(db[static_cast<size_t>(k)].descriptor)), 0);
  }
  EXPECT_GT(hamming_distance(as_binary(da[0].descriptor), as_binary(da[1].descriptor)), 60);  // other points differ
  EXPECT_FALSE(da[3].valid);  // 3 px from the edge
  EXPECT_FALSE(db[3].valid);
  EXPECT_TRUE(orb.describe(cv::Mat(), pa)[0].valid == false);  // no image: a status, not a throw
}

// Recall (local/frontend/video_front_end.hpp): a candidate that matches an older submap's feature may
// start while enough are matched, up to its own bounds; a plain one may not.
TEST(RecalledFeatures, StartWhenEnoughAreMatchedUpToTheirOwnBounds) {
  const PinholeRadTanCamera camera{synthetic_camera(false)};
  const auto manager_decision = [&](int matched, const MapManagementOptions& o) {
    FilterState s;
    std::vector<long> ids;
    std::vector<Eigen::Vector2d> predicted;
    for (int k = 0; k < matched; ++k) {
      MapEntry e;
      e.id = 100 + k;
      e.offset = 3 * k;
      s.layout.entries.push_back(e);
      ids.push_back(e.id);
      predicted.push_back({20.0 + 20.0 * (k % 14), 20.0 + 40.0 * (k / 14)});  // top rows, apart
    }
    s.x.setZero(s.layout.state_dim());
    for (int k = 0; k < matched; ++k) s.x.segment<3>(3 * k) = Eigen::Vector3d(0.1 * k, 0, 3);
    auto f = make_filter("ekf", camera, {});
    f->initialise(s, Eigen::MatrixXd::Identity(s.x.size(), s.x.size()) * 1e-2);
    MapManager m(o, 320, 240);
    m.record(5, {ids, ids});
    const std::vector<FeatureCandidate> c = {
        {1, {60, 200}, true}, {2, {160, 200}, false}, {3, {260, 200}, true}, {4, {110, 150}, true}};
    std::vector<long> added;
    for (const NewFeature& a : m.decide(5, *f, predicted, c).add) added.push_back(a.id);
    return added;
  };
  MapManagementOptions o;
  o.min_visible_features = 12;
  o.max_visible_features = 20;
  o.max_visible_with_recalled = 25;
  o.max_recalled_per_frame = 2;
  // 14 matched: no plain start, the recalled ones within the per-frame bound, in order.
  EXPECT_EQ(manager_decision(14, o), (std::vector<long>{1, 3}));
  // 24 matched: room for one under max_visible_with_recalled.
  EXPECT_EQ(manager_decision(24, o), (std::vector<long>{1}));
  EXPECT_TRUE(manager_decision(25, o).empty());
  // Too few matched: plain candidates start as without recall, in the caller's order (the front end
  // puts the recalled ones first).
  o.max_new_per_frame = 4;
  o.max_recalled_per_frame = 4;
  EXPECT_EQ(manager_decision(6, o), (std::vector<long>{1, 2, 3, 4}));
}

}  // namespace
}  // namespace srslam
