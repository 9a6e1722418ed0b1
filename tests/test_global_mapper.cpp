// The global mapper on synthetic Submap records built directly (no filter): a circular path
// that comes back to its start, landmarks seen by several consecutive submaps, features and
// end poses with noise drawn from exactly the covariance their sqrt_information states, and a
// random-walk scale per submap (monocular drift the odometry cannot see). Checked: the edge
// weights against their definitions, the loop, accuracy against dead reckoning, wrong
// associations (RANSAC and the χ² gate), a lost track linked back, determinism, the inverted
// index against brute force, and the per-frame assembly. All seeded.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "global/mapper/edge_information.hpp"
#include "global/mapper/global_mapper.hpp"
#include "global/mapper/submap_joiner.hpp"
#include "global/graph/sim3_ceres.hpp"
#include "global/graph/trajectory_assembly.hpp"
#include "tests/support/numeric_support.hpp"

namespace srslam {
namespace {

constexpr long kFreshIdOffset = 100000;

Eigen::Vector3d gaussian3(std::mt19937_64& rng, double sigma) {
  std::normal_distribution<double> g(0.0, sigma);
  return Eigen::Vector3d(g(rng), g(rng), g(rng));
}

Eigen::MatrixXd upper_factor_of(const Eigen::MatrixXd& information) {
  const Eigen::LLT<Eigen::MatrixXd> llt(information);
  return llt.matrixU();
}

double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return max_abs_diff(a, b) / std::max(1e-300, b.cwiseAbs().maxCoeff());
}

struct SceneOptions {
  int submaps = 40;
  int per_lap = 36;  // so submaps 36… revisit where 0… were
  double radius_m = 10.0;
  int landmarks = 600;
  double visibility_m = 4.5;
  double feature_sigma_m = 0.01;
  double shared_sigma_m = 0.01;  // one error shared by all of a submap's features and its end position
  double position_sigma_m = 0.02;
  double rotation_sigma_rad = 0.003;
  double scale_drift_sigma = 0.02;
  int frames_per_submap = 4;
  std::uint64_t seed = 7;
  // Wrong associations: submap fake_at also holds fake_count ids of landmarks only submap
  // fake_from sees, at positions that do not belong to fake_at (random, or coherent: where
  // they are in fake_from's base, as if the two bases were one).
  int fake_at = -1, fake_from = -1, fake_count = 15;
  bool fake_coherent = false;
  // That submap starts after a lost track (previous_id −1, the one before closed by it with
  // a junk end pose); from it on, landmarks get fresh ids except those near the start.
  int lost_at = -1;
};

struct Scene {
  std::vector<Sim3> truth;  // T_W_B of each submap's base, plus the last one's end
  std::vector<Submap> submaps;
  std::map<long, Eigen::Vector3d> landmark_world;  // by feature id, the genuine ones
};

Scene make_scene(const SceneOptions& o) {
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  Scene scene;
  double log_scale = 0.0;
  for (int k = 0; k <= o.submaps; ++k) {
    const double a = 2.0 * kPi * k / o.per_lap;
    const Eigen::Vector3d t(o.radius_m * std::cos(a), o.radius_m * std::sin(a), 0.3 * std::sin(2.0 * a));
    const SO3 R = SO3::exp(Eigen::Vector3d(0.0, 0.0, a + 0.5 * kPi)) * SO3::exp(Eigen::Vector3d(0.05 * std::sin(a), 0.0, 0.0));
    if (k > 0) log_scale += o.scale_drift_sigma * g(rng);
    scene.truth.emplace_back(R, t, std::exp(log_scale));
  }
  std::vector<Eigen::Vector3d> landmarks;
  for (int j = 0; j < o.landmarks; ++j) {
    const double a = 2.0 * kPi * u01(rng);
    const double r = o.radius_m + (u01(rng) < 0.5 ? -1.0 : 1.0) * (1.5 + 2.5 * u01(rng));
    landmarks.emplace_back(r * std::cos(a), r * std::sin(a), -1.0 + 3.0 * u01(rng));
  }
  const auto visible = [&](int k) {
    std::vector<int> v;
    for (int j = 0; j < o.landmarks; ++j)
      if ((landmarks[j] - scene.truth[k].translation()).norm() < o.visibility_m) v.push_back(j);
    return v;
  };
  std::set<int> near_start;
  for (int k = 0; k <= 5; ++k)
    for (const int j : visible(k)) near_start.insert(j);

  for (int k = 0; k < o.submaps; ++k) {
    Submap s;
    s.id = k;
    s.previous_id = (k == 0 || k == o.lost_at) ? -1 : k - 1;
    s.closed_by_lost_track = k + 1 == o.lost_at;
    const Sim3 B_inv = scene.truth[k].inverse();
    for (const int j : visible(k)) {
      SubmapFeature f;
      const bool fresh = o.lost_at >= 0 && k >= o.lost_at && near_start.count(j) == 0;
      f.id = fresh ? j + kFreshIdOffset : j;
      f.position_base = B_inv * landmarks[j];  // the truth; noise below
      f.inherited = k > 0;
      s.features.push_back(f);
      scene.landmark_world[f.id] = landmarks[j];
    }
    if (k == o.fake_at) {
      const std::vector<int> own = visible(k);
      int added = 0;
      for (const int j : visible(o.fake_from)) {
        if (added == o.fake_count) break;
        if (std::find(own.begin(), own.end(), j) != own.end()) continue;
        SubmapFeature f;
        f.id = j;
        f.position_base = o.fake_coherent ? Eigen::Vector3d(scene.truth[o.fake_from].inverse() * landmarks[j])
                                          : Eigen::Vector3d(B_inv * (scene.truth[k].translation() + gaussian3(rng, 2.0)));
        s.features.push_back(f);
        ++added;
      }
    }

    // Covariance of e = [δX… | δr | δφ]: independent per-feature noise, a shared offset c in
    // every feature and in δr, independent rotation noise. R is the upper factor of P⁻¹.
    const Eigen::Index m = static_cast<Eigen::Index>(s.features.size()), n = 3 * m + 6;
    Eigen::MatrixXd P = Eigen::MatrixXd::Zero(n, n);
    const double sf2 = o.feature_sigma_m * o.feature_sigma_m, sc2 = o.shared_sigma_m * o.shared_sigma_m;
    for (Eigen::Index a = 0; a <= m; ++a)
      for (Eigen::Index b = 0; b <= m; ++b) P.block<3, 3>(3 * a, 3 * b) = sc2 * Eigen::Matrix3d::Identity();
    for (Eigen::Index a = 0; a < m; ++a) P.block<3, 3>(3 * a, 3 * a).diagonal().array() += sf2;
    P.block<3, 3>(3 * m, 3 * m).diagonal().array() += o.position_sigma_m * o.position_sigma_m;
    P.block<3, 3>(3 * m + 3, 3 * m + 3) = o.rotation_sigma_rad * o.rotation_sigma_rad * Eigen::Matrix3d::Identity();
    s.sqrt_information = upper_factor_of(P.llt().solve(Eigen::MatrixXd::Identity(n, n)));

    const Eigen::Vector3d c = gaussian3(rng, o.shared_sigma_m);
    for (SubmapFeature& f : s.features) f.position_base -= c + gaussian3(rng, o.feature_sigma_m);  // X̂ = X − δX
    const Sim3 rel = scene.truth[k].inverse() * scene.truth[k + 1];
    const Eigen::Vector3d dr = c + gaussian3(rng, o.position_sigma_m);
    const Eigen::Vector3d dphi = gaussian3(rng, o.rotation_sigma_rad);
    s.end_pose_base = SE3(rel.rotation() * SO3::exp(-dphi), rel.translation() - dr);
    if (s.closed_by_lost_track) s.end_pose_base = SE3(SO3::exp(Eigen::Vector3d(0.3, -0.5, 1.0)), Eigen::Vector3d(3, -2, 1));

    // Frames from the base (u = 0) to the true end (u = 1); the last one is the next submap's first.
    const SE3 rel_se3(rel.rotation(), rel.translation());
    s.first_frame = static_cast<long>(k) * o.frames_per_submap;
    s.last_frame = s.first_frame + o.frames_per_submap;
    for (int f = 0; f <= o.frames_per_submap; ++f) {
      s.frame_timestamps_s.push_back(0.1 * static_cast<double>(s.first_frame + f));
      s.frame_poses_base.push_back(SE3::exp(rel_se3.log() * (static_cast<double>(f) / o.frames_per_submap)));
    }
    scene.submaps.push_back(std::move(s));
  }
  return scene;
}

struct MapperRun {
  std::vector<GlobalUpdate> updates;
  std::vector<Sim3> bases;
};

MapperRun run_mapper(GlobalMapper& mapper, const Scene& scene) {
  MapperRun r;
  for (const Submap& s : scene.submaps) r.updates.push_back(mapper.add_submap(s));
  for (const Submap& s : scene.submaps) r.bases.push_back(*mapper.base_pose(s.id));
  return r;
}

// RMS of base positions after the best similarity onto the truth (monocular: up to Sim(3)).
double aligned_rms(const std::vector<Sim3>& estimate, const std::vector<Sim3>& truth) {
  const Eigen::Index n = static_cast<Eigen::Index>(estimate.size());
  Eigen::Matrix3Xd e(3, n), t(3, n);
  for (Eigen::Index k = 0; k < n; ++k) {
    e.col(k) = estimate[k].translation();
    t.col(k) = truth[k].translation();
  }
  const Eigen::Matrix4d S = Eigen::umeyama(e, t, true);
  const Eigen::Matrix3Xd mapped = (S.topLeftCorner<3, 3>() * e).colwise() + S.topRightCorner<3, 1>();
  return std::sqrt((mapped - t).squaredNorm() / static_cast<double>(n));
}

std::vector<Sim3> dead_reckoning(const Scene& scene) {
  std::vector<Sim3> T{Sim3()};
  for (std::size_t k = 0; k + 1 < scene.submaps.size(); ++k)
    T.push_back(T.back() * Sim3::from_se3(scene.submaps[k].end_pose_base));
  return T;
}

bool has_loop(const GlobalMapper& mapper, long old_max, long new_min) {
  for (const LoopEdge& l : mapper.accepted_loop_edges())
    if (l.old_id <= old_max && l.new_id >= new_min) return true;
  return false;
}

const LoopCandidateResult* find_candidate(const GlobalUpdate& u, long old_id) {
  for (const LoopCandidateResult& c : u.candidates)
    if (c.candidate.old_id == old_id) return &c;
  return nullptr;
}

// --- edge weights ------------------------------------------------------------------------

TEST(EdgeInformation, MarginalIsTheInverseOfThePoseCovarianceBlock) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  const long m = 7;
  const Eigen::Index n = 3 * m + 6;
  Eigen::MatrixXd A(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) A(i, j) = g(rng);
  const Eigen::MatrixXd P = A * A.transpose() + 0.1 * Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd R = upper_factor_of(P.llt().solve(Eigen::MatrixXd::Identity(n, n)));
  const Matrix6d expected = P.bottomRightCorner<6, 6>().inverse();

  MarginalisationReport rep;
  const Matrix6d shortcut = marginal_end_pose_information(R, m, 1e-9, &rep);
  EXPECT_TRUE(rep.valid && rep.shortcut && !rep.degenerate);
  EXPECT_LT(relative_error(shortcut, expected), 1e-8);

  // The same information behind a factor that is not triangular takes the Schur path.
  Eigen::MatrixXd G(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) G(i, j) = g(rng);
  const Eigen::MatrixXd Q = Eigen::HouseholderQR<Eigen::MatrixXd>(G).householderQ();
  const Matrix6d schur = marginal_end_pose_information(Q * R, m, 1e-9, &rep);
  EXPECT_TRUE(rep.valid && !rep.shortcut && !rep.degenerate);
  EXPECT_LT(relative_error(schur, expected), 1e-8);

  marginal_end_pose_information(R.leftCols(n - 3), m, 1e-9, &rep);
  EXPECT_FALSE(rep.valid);
}

TEST(EdgeInformation, FeatureWithoutInformationIsRegularisedAndCounted) {
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g(0.0, 1.0);
  const long m = 4;
  const Eigen::Index n = 3 * m + 6;
  Eigen::MatrixXd A(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) A(i, j) = g(rng);
  const Eigen::MatrixXd R = upper_factor_of(A.transpose() * A + Eigen::MatrixXd::Identity(n, n));
  const Matrix6d expected = marginal_end_pose_information(R, m, 1e-9, nullptr);

  // A fifth feature, inserted second, that nothing measured: three zero columns.
  Eigen::MatrixXd R5 = Eigen::MatrixXd::Zero(n, n + 3);
  R5.leftCols(3) = R.leftCols(3);
  R5.rightCols(n - 3) = R.rightCols(n - 3);
  MarginalisationReport rep;
  const Matrix6d got = marginal_end_pose_information(R5, m + 1, 1e-9, &rep);
  EXPECT_TRUE(rep.valid && rep.degenerate && !rep.shortcut);
  // The regularisation (1e-9 of the largest diagonal) lands on every feature, not only the
  // empty one, so the answer moves by about that much.
  EXPECT_LT(relative_error(got, expected), 1e-7);
}

TEST(EdgeInformation, OdometryWeightIsTheRecordErrorSeenInTheGraphTangent) {
  Submap s;
  s.end_pose_base = SE3(SO3::exp(Eigen::Vector3d(0.4, -0.9, 1.3)), Eigen::Vector3d(1.0, -0.5, 0.2));
  Vector6d sigma;
  sigma << 0.01, 0.05, 0.2, 0.002, 0.004, 0.03;  // anisotropic, so the rotation into ρ matters
  s.sqrt_information = sigma.cwiseInverse().asDiagonal();
  const Matrix6d lambda_e = s.sqrt_information.transpose() * s.sqrt_information;
  OdometryWeighting w;
  const OdometryInformation info = odometry_sqrt_information(s, w);
  EXPECT_FALSE(info.fallback);
  EXPECT_EQ(info.jitter_rounds, 0);
  const Matrix7d lambda = info.sqrt_information.transpose() * info.sqrt_information;
  EXPECT_NEAR(lambda(6, 6), 1.0 / (w.log_scale_sigma * w.log_scale_sigma), 1e-6);
  EXPECT_LT((lambda.block<6, 1>(0, 6).cwiseAbs().maxCoeff()), 1e-9);

  // For small record errors e, the graph's residual ξ = Log(Z⁻¹·M) of the perturbed pose M
  // must have ξᵀΛξ = eᵀΛ_e e to first order.
  const Sim3 Z = Sim3::from_se3(s.end_pose_base);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int trial = 0; trial < 5; ++trial) {
    Vector6d e;
    for (int k = 0; k < 6; ++k) e(k) = 1e-6 * sigma(k) * g(rng) / sigma.minCoeff();
    const Sim3 M(s.end_pose_base.rotation() * SO3::exp(e.tail<3>()), s.end_pose_base.translation() + e.head<3>(), 1.0);
    const Vector7d xi = sim3_relative_residual(Z, Sim3(), M, nullptr, nullptr);
    const double record = e.dot(lambda_e * e), graph = xi.dot(lambda * xi);
    EXPECT_NEAR(graph / record, 1.0, 1e-3);
  }

  s.sqrt_information = Eigen::MatrixXd::Identity(5, 5);  // wrong shape
  EXPECT_TRUE(odometry_sqrt_information(s, w).fallback);
}

// With the filter's end-pose information in the record, that is what the edge carries (seen
// through the same tangent map); without it, or with one of the wrong shape, the export's.
TEST(EdgeInformation, OdometryWeightFromTheFiltersEndPoseWhenTheRecordHasIt) {
  Submap s;
  s.end_pose_base = SE3(SO3::exp(Eigen::Vector3d(0.4, -0.9, 1.3)), Eigen::Vector3d(1.0, -0.5, 0.2));
  Vector6d sigma_export, sigma_filter;
  sigma_export << 0.01, 0.05, 0.2, 0.002, 0.004, 0.03;
  sigma_filter << 0.004, 0.02, 0.1, 0.001, 0.003, 0.01;
  s.sqrt_information = sigma_export.cwiseInverse().asDiagonal();
  s.end_pose_sqrt_information = sigma_filter.cwiseInverse().asDiagonal();
  Matrix6d J = Matrix6d::Identity();
  J.topLeftCorner<3, 3>() = s.end_pose_base.rotation().matrix();
  const auto pose_block = [&](const OdometryWeighting& w) {
    const OdometryInformation info = odometry_sqrt_information(s, w);
    EXPECT_FALSE(info.fallback);
    return Matrix6d((info.sqrt_information.transpose() * info.sqrt_information).topLeftCorner<6, 6>());
  };
  const auto expected = [&](const Vector6d& sigma) {
    return Matrix6d(J.transpose() * sigma.cwiseInverse().cwiseAbs2().asDiagonal() * J);
  };
  OdometryWeighting w;
  EXPECT_LT(relative_error(pose_block(w), expected(sigma_filter)), 1e-12);
  w.from_filter_end_pose = false;
  EXPECT_LT(relative_error(pose_block(w), expected(sigma_export)), 1e-12);
  w.from_filter_end_pose = true;
  s.end_pose_sqrt_information = Eigen::MatrixXd::Identity(5, 5);
  EXPECT_LT(relative_error(pose_block(w), expected(sigma_export)), 1e-12);
  s.end_pose_sqrt_information.resize(0, 0);
  EXPECT_LT(relative_error(pose_block(w), expected(sigma_export)), 1e-12);
}

TEST(EdgeInformation, SingularSevenBySevenGetsACountedJitter) {
  Matrix7d A = Matrix7d::Identity();
  A(2, 2) = 0.0;
  Matrix7d S;
  const int rounds = robust_upper_cholesky(A, &S);
  EXPECT_GT(rounds, 0);
  EXPECT_LT(max_abs_diff(S.transpose() * S, A), 1e-6);
  EXPECT_EQ(robust_upper_cholesky(Matrix7d::Identity() * 4.0, &S), 0);
  EXPECT_LT(max_abs_diff(S, Matrix7d::Identity() * 2.0), 1e-15);
}

// --- the mapper ----------------------------------------------------------------------------

TEST(GlobalMapper, ClosesTheLoopAndBeatsDeadReckoning) {
  const Scene scene = make_scene({});
  GlobalMapper mapper;
  const MapperRun r = run_mapper(mapper, scene);
  for (const GlobalUpdate& u : r.updates) {
    EXPECT_EQ(u.status, GlobalUpdateStatus::kOk) << u.message;
    EXPECT_EQ(u.odometry_linked, u.submap_id > 0);
  }
  EXPECT_TRUE(has_loop(mapper, 3, 36)) << "no loop from the revisit back to the start";

  const std::vector<Sim3> truth(scene.truth.begin(), scene.truth.end() - 1);
  const double dr = aligned_rms(dead_reckoning(scene), truth), opt = aligned_rms(r.bases, truth);
  EXPECT_LT(opt, 0.5 * dr) << "dead reckoning " << dr << " m, optimised " << opt << " m";

  const GlobalMapperStats& st = mapper.stats();
  EXPECT_EQ(st.submaps, 40);
  EXPECT_EQ(st.solves, 40);
  EXPECT_GE(st.loops_closed, 1);
  EXPECT_EQ(st.loops_rejected_by_gate, 0);
  EXPECT_EQ(st.marginalisation_degenerate + st.odometry_jitter + st.odometry_fallbacks, 0);
  EXPECT_GT(st.total_solve_ms, 0.0);
  EXPECT_GE(st.total_solve_ms, st.max_solve_ms);
  EXPECT_EQ(mapper.base_ids().size(), 40u);
  EXPECT_FALSE(mapper.base_pose(99).has_value());

  // Landmarks: the mean over submaps in the optimised world, against the truth after the
  // similarity that aligns the bases.
  Eigen::Matrix3Xd e(3, 40), t(3, 40);
  for (int k = 0; k < 40; ++k) {
    e.col(k) = r.bases[k].translation();
    t.col(k) = truth[k].translation();
  }
  const Eigen::Matrix4d S = Eigen::umeyama(e, t, true);
  const std::vector<WorldLandmark> landmarks = mapper.world_landmarks();
  ASSERT_GT(landmarks.size(), 100u);
  double sum2 = 0.0;
  for (const WorldLandmark& l : landmarks) {
    ASSERT_EQ(scene.landmark_world.count(l.id), 1u);
    const Eigen::Vector3d& x_true = scene.landmark_world.at(l.id);
    const Eigen::Vector3d mapped = S.topLeftCorner<3, 3>() * l.position_world + S.topRightCorner<3, 1>();
    sum2 += (mapped - x_true).squaredNorm();
  }
  EXPECT_LT(std::sqrt(sum2 / static_cast<double>(landmarks.size())), 2.0 * opt + 0.1);
}

TEST(GlobalMapper, RansacRejectsAWrongAssociation) {
  SceneOptions o;
  o.fake_at = 20;
  o.fake_from = 5;
  const Scene scene = make_scene(o);
  GlobalMapper mapper;
  const MapperRun r = run_mapper(mapper, scene);
  const LoopCandidateResult* c = find_candidate(r.updates[20], 5);
  ASSERT_NE(c, nullptr) << "the injected ids did not make a candidate";
  EXPECT_EQ(c->outcome, LoopOutcome::kRansacFailed);
  EXPECT_GE(mapper.stats().loop_candidates_rejected, 1);
  for (const LoopEdge& l : mapper.accepted_loop_edges()) EXPECT_FALSE(l.old_id == 5 && l.new_id == 20);
  EXPECT_TRUE(has_loop(mapper, 3, 36));
  const std::vector<Sim3> truth(scene.truth.begin(), scene.truth.end() - 1);
  EXPECT_LT(aligned_rms(r.bases, truth), 0.5 * aligned_rms(dead_reckoning(scene), truth));
}

// A genuine revisit that also shares a few wrong ids: the loop is accepted, its RANSAC leaves
// the wrong ones out, and the join does not make them one landmark with the old submap's copy.
TEST(GlobalMapper, LoopInliersAloneMergeLandmarksInTheJoin) {
  Scene scene = make_scene({});
  // Submap 39 revisits where submap 3 was, next to 2. A point that 39 sees and 2 does not, and a
  // point that 2 sees and 39 does not, get one new id, in every submap of their lap: a wrong match that
  // the hand-offs carry along as a real one would be.
  const auto ids_of = [&](int k) {
    std::set<long> ids;
    for (const SubmapFeature& f : scene.submaps[static_cast<std::size_t>(k)].features) ids.insert(f.id);
    return ids;
  };
  const std::set<long> seen39 = ids_of(39), seen2 = ids_of(2);
  std::vector<long> only39, only2;
  for (const long id : seen39) if (!seen2.count(id)) only39.push_back(id);
  for (const long id : seen2) if (!seen39.count(id)) only2.push_back(id);
  std::set<long> wrong;
  for (std::size_t i = 0; i < std::min<std::size_t>({3, only39.size(), only2.size()}); ++i) {
    const long id = 1000000 + static_cast<long>(i);
    for (std::size_t k = 0; k < scene.submaps.size(); ++k)
      for (SubmapFeature& f : scene.submaps[k].features)
        if ((k >= 30 && f.id == only39[i]) || (k <= 8 && f.id == only2[i])) f.id = id;
    wrong.insert(id);
  }
  ASSERT_GE(wrong.size(), 1u) << "no point for a wrong match";
  GlobalMapper mapper;
  run_mapper(mapper, scene);
  bool loop_to_2 = false;
  for (const LoopEdge& l : mapper.accepted_loop_edges()) {
    if (l.new_id != 39) continue;
    loop_to_2 = loop_to_2 || l.old_id == 2;
    EXPECT_EQ(static_cast<long>(l.inlier_ids.size()), l.inliers);
    EXPECT_TRUE(std::is_sorted(l.inlier_ids.begin(), l.inlier_ids.end()));
    for (const long id : l.inlier_ids) EXPECT_EQ(wrong.count(id), 0u) << "wrong id " << id << " kept by the fit";
  }
  ASSERT_TRUE(loop_to_2);

  SubmapJoiner joiner{JoiningOptions{}};
  for (const Submap& s : scene.submaps) joiner.add(s);
  const JoinedMap& joined = joiner.join(mapper);
  ASSERT_TRUE(joined.usable) << joined.solve.message;
  std::map<long, int> landmarks_of;
  for (const JoinedLandmark& l : joined.landmarks) ++landmarks_of[l.id];
  for (const long id : wrong) EXPECT_GE(landmarks_of[id], 2) << "wrong id " << id << " merged";
}

TEST(GlobalMapper, GateRejectsACoherentWrongAssociation) {
  SceneOptions o;
  o.fake_at = 20;
  o.fake_from = 5;
  o.fake_coherent = true;  // RANSAC verifies it: the geometry is right, the place is not
  const Scene scene = make_scene(o);
  GlobalMapper mapper;
  const MapperRun r = run_mapper(mapper, scene);
  const LoopCandidateResult* c = find_candidate(r.updates[20], 5);
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->ransac_status, Sim3RansacStatus::kOk);
  EXPECT_EQ(c->outcome, LoopOutcome::kRejectedByGate);
  EXPECT_GE(mapper.stats().loops_rejected_by_gate, 1);
  EXPECT_GE(mapper.stats().loop_candidates_rejected, mapper.stats().loops_rejected_by_gate);
  for (const LoopEdge& l : mapper.accepted_loop_edges()) EXPECT_FALSE(l.old_id == 5 && l.new_id == 20);
  EXPECT_TRUE(has_loop(mapper, 3, 36));
  const std::vector<Sim3> truth(scene.truth.begin(), scene.truth.end() - 1);
  EXPECT_LT(aligned_rms(r.bases, truth), 0.5 * aligned_rms(dead_reckoning(scene), truth));
}

TEST(GlobalMapper, LostTrackIsLinkedBackByALoop) {
  SceneOptions o;
  o.lost_at = 25;
  const Scene scene = make_scene(o);
  GlobalMapper mapper;
  const MapperRun r = run_mapper(mapper, scene);
  EXPECT_FALSE(r.updates[25].odometry_linked);
  EXPECT_EQ(mapper.stats().broken_odometry_links, 0);  // −1 is a lost track, not a broken link
  // Before the revisit the graph has two parts, each with its own gauge; after it, one.
  EXPECT_EQ(r.updates[28].solve.fixed_node_ids.size(), 2u);
  EXPECT_EQ(r.updates.back().solve.fixed_node_ids.size(), 1u);
  EXPECT_GE(mapper.stats().components_reseated, 1);
  EXPECT_TRUE(has_loop(mapper, 5, 30));

  // The part after the loss sits where it belongs, not at the junk end pose.
  const std::vector<Sim3> truth(scene.truth.begin(), scene.truth.end() - 1);
  const double rms = aligned_rms(r.bases, truth);
  EXPECT_LT(rms, 0.35) << rms;  // 0.22 m here: the part after the loss hangs on loops at its end only
}

TEST(GlobalMapper, SameInputGivesBitIdenticalPoses) {
  SceneOptions o;
  o.fake_at = 20;
  o.fake_from = 5;
  o.fake_coherent = true;
  o.lost_at = 25;
  const Scene scene = make_scene(o);
  GlobalMapper a, b;
  const MapperRun ra = run_mapper(a, scene), rb = run_mapper(b, scene);
  for (std::size_t k = 0; k < ra.bases.size(); ++k) {
    const Eigen::Matrix4d ma = ra.bases[k].matrix(), mb = rb.bases[k].matrix();
    EXPECT_EQ(std::memcmp(ma.data(), mb.data(), sizeof(double) * 16), 0) << "base " << k;
  }
  ASSERT_EQ(a.loop_edges().size(), b.loop_edges().size());
  for (std::size_t k = 0; k < a.loop_edges().size(); ++k) {
    const Eigen::Matrix4d ma = a.loop_edges()[k].T_old_new.matrix(), mb = b.loop_edges()[k].T_old_new.matrix();
    EXPECT_EQ(std::memcmp(ma.data(), mb.data(), sizeof(double) * 16), 0);
    EXPECT_EQ(a.loop_edges()[k].rejected, b.loop_edges()[k].rejected);
  }
}

TEST(GlobalMapper, InvertedIndexGivesTheBruteForceCandidates) {
  SceneOptions o;
  o.fake_at = 20;
  o.fake_from = 5;
  o.lost_at = 25;
  const Scene scene = make_scene(o);
  const GlobalMapperOptions options;
  GlobalMapper mapper(options);
  std::map<long, const Submap*> by_id;
  long compared = 0;
  for (const Submap& s : scene.submaps) {
    // Brute force: every older submap outside the skipped odometry chain, by set intersection.
    std::set<long> skipped;
    for (long p = s.previous_id; p >= 0 && static_cast<int>(skipped.size()) < options.skip_recent_submaps;
         p = by_id.at(p)->previous_id)
      skipped.insert(p);
    std::set<long> mine;
    for (const SubmapFeature& f : s.features) mine.insert(f.id);
    std::vector<std::pair<int, long>> counted;  // (−shared, id): older first among ties
    for (const auto& [id, old] : by_id) {
      if (skipped.count(id) != 0) continue;
      std::set<long> theirs;
      for (const SubmapFeature& f : old->features) theirs.insert(f.id);
      std::vector<long> both;
      std::set_intersection(mine.begin(), mine.end(), theirs.begin(), theirs.end(), std::back_inserter(both));
      if (static_cast<int>(both.size()) >= options.min_shared_features)
        counted.emplace_back(-static_cast<int>(both.size()), id);
    }
    std::sort(counted.begin(), counted.end());
    if (counted.size() > static_cast<std::size_t>(options.max_candidates_per_submap))
      counted.resize(options.max_candidates_per_submap);

    const std::vector<LoopCandidate> before = mapper.loop_candidates(s);
    const GlobalUpdate u = mapper.add_submap(s);
    ASSERT_EQ(before.size(), counted.size()) << "submap " << s.id;
    ASSERT_EQ(u.candidates.size(), counted.size());
    for (std::size_t k = 0; k < counted.size(); ++k) {
      EXPECT_EQ(before[k].old_id, counted[k].second);
      EXPECT_EQ(before[k].shared_features, -counted[k].first);
      EXPECT_EQ(u.candidates[k].candidate.old_id, counted[k].second);
      ++compared;
    }
    by_id[s.id] = &s;
  }
  EXPECT_GT(compared, 20);
}

TEST(GlobalMapper, RefusesARepeatedIdAndANonFiniteEndPose) {
  const Scene scene = make_scene({});
  GlobalMapper mapper;
  ASSERT_EQ(mapper.add_submap(scene.submaps[0]).status, GlobalUpdateStatus::kOk);
  EXPECT_EQ(mapper.add_submap(scene.submaps[0]).status, GlobalUpdateStatus::kDuplicateId);
  Submap bad = scene.submaps[1];
  bad.end_pose_base = SE3(SO3(), Eigen::Vector3d(std::nan(""), 0.0, 0.0));
  EXPECT_EQ(mapper.add_submap(bad).status, GlobalUpdateStatus::kInvalidSubmap);
  EXPECT_EQ(mapper.stats().submaps, 1);
  // A previous_id nobody has: a new part of the graph, counted.
  Submap orphan = scene.submaps[2];
  orphan.previous_id = 77;
  EXPECT_FALSE(mapper.add_submap(orphan).odometry_linked);
  EXPECT_EQ(mapper.stats().broken_odometry_links, 1);
}

// --- trajectory assembly ---------------------------------------------------------------------

// Every submap's frames, and its true base.
void frames_at_truth(const Scene& scene, std::vector<SubmapFrames>* frames, std::map<long, Sim3>* bases) {
  for (const Submap& s : scene.submaps) {
    frames->push_back(submap_frames(s));
    (*bases)[s.id] = scene.truth[static_cast<std::size_t>(s.id)];
  }
}

TEST(TrajectoryAssembly, CarriesEveryFrameIntoTheWorldOnce) {
  const Scene scene = make_scene({});
  std::vector<SubmapFrames> frames;
  std::map<long, Sim3> bases;
  frames_at_truth(scene, &frames, &bases);
  AssemblyReport rep;
  const std::vector<WorldFramePose> out = assemble_trajectory(frames, bases, &rep);
  const long n = static_cast<long>(scene.submaps.size()), per = SceneOptions{}.frames_per_submap;
  EXPECT_EQ(rep.frames, n * per + 1);
  EXPECT_EQ(rep.duplicate_frames, n - 1);
  ASSERT_EQ(static_cast<long>(out.size()), rep.frames);
  for (std::size_t k = 1; k < out.size(); ++k) EXPECT_LT(out[k - 1].timestamp_s, out[k].timestamp_s);
  // A submap's first frame is its base; its scale is the base's.
  for (long k = 0; k < n; ++k) {
    const WorldFramePose& f = out[static_cast<std::size_t>(k * per)];
    EXPECT_EQ(f.submap_id, k);
    EXPECT_LT(max_abs_diff(f.T_W_C.translation(), scene.truth[k].translation()), 1e-9);
    EXPECT_LT(max_abs_diff(f.T_W_C.rotation().matrix(), scene.truth[k].rotation().matrix()), 1e-9);
    EXPECT_DOUBLE_EQ(f.scale, scene.truth[k].scale());
  }
  // The last frame is the last submap's true end, reached through a scaled T_B_C.
  EXPECT_LT(max_abs_diff(out.back().T_W_C.translation(), scene.truth[n].translation()), 1e-9);
  EXPECT_EQ(to_trajectory(out).size(), out.size());

  bases.erase(3);
  assemble_trajectory(frames, bases, &rep);
  EXPECT_EQ(rep.submaps_without_pose, 1);
  EXPECT_EQ(rep.frames, n * per + 1 - (per - 1));  // submap 3's frames but those it shares
}

TEST(TrajectoryAssembly, FramesFollowTheNextBase) {
  const Scene scene = make_scene({});
  std::vector<SubmapFrames> frames;
  std::map<long, Sim3> bases;
  frames_at_truth(scene, &frames, &bases);
  AssemblyOptions bend;
  bend.frames_follow_next_base = true;
  const long per = SceneOptions{}.frames_per_submap;
  // Bases where the frames end: nothing to correct, the same trajectory.
  const std::vector<WorldFramePose> rigid = assemble_trajectory(frames, bases);
  const std::vector<WorldFramePose> same = assemble_trajectory(frames, bases, nullptr, bend);
  ASSERT_EQ(rigid.size(), same.size());
  for (std::size_t k = 0; k < rigid.size(); ++k)
    EXPECT_LT(max_abs_diff(rigid[k].T_W_C.translation(), same[k].T_W_C.translation()), 1e-9) << k;

  // Base 2 moved (as a global layer would): rigid frames of submap 1 jump at the hand-off, bent
  // ones start where they did and reach base 2 with the true frame-to-frame steps, about.
  const Sim3 moved = bases[2] * Sim3(SO3::exp(Eigen::Vector3d(0.0, 0.05, 0.02)), Eigen::Vector3d(0.3, -0.2, 0.1), 1.03);
  std::map<long, Sim3> shifted = bases;
  shifted[2] = moved;
  const std::vector<WorldFramePose> jumped = assemble_trajectory(frames, shifted);
  const std::vector<WorldFramePose> bent = assemble_trajectory(frames, shifted, nullptr, bend);
  const std::size_t first1 = static_cast<std::size_t>(per), first2 = static_cast<std::size_t>(2 * per);
  EXPECT_LT(max_abs_diff(bent[first1].T_W_C.translation(), bases[1].translation()), 1e-12);
  EXPECT_LT(max_abs_diff(bent[first2].T_W_C.translation(), moved.translation()), 1e-12);
  const auto step_error = [&](const std::vector<WorldFramePose>& t, std::size_t k) {
    return ((t[k].T_W_C.translation() - t[k - 1].T_W_C.translation()) -
            (rigid[k].T_W_C.translation() - rigid[k - 1].T_W_C.translation())).norm();
  };
  const double shift = (moved.translation() - bases[2].translation()).norm();
  EXPECT_GT(step_error(jumped, first2), 0.9 * shift);
  for (std::size_t k = first1 + 1; k <= first2; ++k) EXPECT_LT(step_error(bent, k), 0.6 * shift) << k;
  // Other submaps' frames are untouched.
  for (std::size_t k = 0; k <= first1; ++k)
    EXPECT_LT(max_abs_diff(bent[k].T_W_C.translation(), rigid[k].T_W_C.translation()), 1e-12) << k;

  // The last submap has no next base; given where its end goes, its last frame is put there.
  const long last = scene.submaps.back().id;
  AssemblyOptions with_end = bend;
  with_end.end_poses[last] = scene.truth[static_cast<std::size_t>(last + 1)] * Sim3(SO3(), Eigen::Vector3d(0.2, 0, 0), 1.0);
  const std::vector<WorldFramePose> ended = assemble_trajectory(frames, bases, nullptr, with_end);
  EXPECT_LT(max_abs_diff(ended.back().T_W_C.translation(), with_end.end_poses[last].translation()), 1e-9);
}

}  // namespace
}  // namespace srslam
