// The submap system's central claim, on the real models (local/submap/handoff.hpp):
// joining two submaps of one simulated run gives the same estimate and covariance as one
// filter over the same frames, up to linearisation.
//
// One synthetic loop run, frames [0, K), observed twice: by the submap builder in single-map
// mode (one SRUKF, no state bound) and by the builder with a bound that closes one submap in
// between and the second exactly at frame K − 1. The two submaps (plus an empty record after them, so that the second
// one's end pose is a variable rather than marginalised) are joined by join_submaps; the
// joined estimate of the end camera and of the landmarks both runs hold is compared with the
// single filter's, and so is their covariance, taken from the joined information (JᵀJ at the
// solution, the first base fixed) and from the single filter's export (its R has nothing
// subtracted: the first submap inherits no prior).
//
// Why the same measurements reach both: the known points (gauge and scale) are constants of
// the first base only, so the single run is given them only up to the close; without outliers
// every visible feature is matched, so both runs make the same map decisions up to the close
// and nearly the same after it (measured: the same features started and deleted in the same
// frames at every noise level, `same_decisions`; at 0.5 px two conversions to XYZ one frame
// apart).
//
// What "up to linearisation" means here, and the tolerance. The differences that are allowed
// come from linearising at different points (the filter at each frame's prediction, the join at
// its solution; the hand-off's unscented change of frame), so measured in units of the
// single filter's own standard deviations they shrink with the noise. An error of information
// bookkeeping (a prior counted twice, a wrong frame) does not shrink: it is a fixed fraction of
// the information at every noise level. So the second test runs the same scene with the pixel
// noise (data and filter alike; the same draws, scaled; the ID → XYZ threshold with it) at 0.5
// and 0.25 px and requires the differences to fall with it.
//
// Which single filter. Two are compared: the builder in single-map mode kept in the first
// base's frame (the "world-frame" filter), and the same filter re-anchored at the close
// (reanchor_at_camera() (tests/support/reanchored_filter.hpp): from there on it works in the second submap's
// coordinates, the old camera pose kept in its state). The second is the oracle: from the close
// on it is the second submap's filter to e^0.005 in every camera-relative covariance at every
// frame (tests/test_submap_matches_reanchored_filter.cpp), while the world-frame filter linearises
// its XYZ updates about a state that also carries the base's uncertainty and is e^0.2–0.27 from
// both by the end, a linearisation error of its own that does not shrink with the noise (the
// figures below: e^0.41 at both levels). Landmarks still inverse depth at the first close are
// left out of the oracle comparison (see at_noise).
#include <gtest/gtest.h>

#include <ceres/cost_function.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "datasets/synthetic_world.hpp"
#include "global/graph/sim3_ceres.hpp"
#include "global/joining/submap_factor.hpp"
#include "global/joining/submap_joining.hpp"
#include "global/joining/submap_joining_cost.hpp"
#include "common/so3.hpp"
#include "local/submap/submap_builder.hpp"
#include "tests/support/builder_runs.hpp"
#include "tests/support/joining_scenes.hpp"
#include "tests/support/numeric_support.hpp"

namespace srslam {
namespace {

constexpr long kSceneFrames = 400;  // more than the two submaps need
constexpr int kBoundFeatures = 30;
constexpr uint64_t kSeed = 3;
// The map manager's ID → XYZ linearity threshold per pixel of noise: 0.1 (the default) at 0.5 px.
// A linearisation size like any other, so it scales with the noise here (see the second test).
constexpr double kConversionThresholdPerPixel = 0.2;

// An estimate of [end camera (r, δφ) | landmarks] in the first base's frame with its covariance,
// in the filter's error convention (r_true = r̂ + δr, R_true = R̂·Exp(δφ), X_true = X̂ + δX).
struct PoseAndMap {
  SE3 end_camera;
  std::map<long, Eigen::Vector3d> landmarks;
  std::map<long, Eigen::Index> column;  // landmark id → first of its 3 columns in `covariance`
  Eigen::MatrixXd covariance;           // [δr δφ | landmarks in `column` order]
};

PoseAndMap single_filter_estimate(const Submap& s) {
  PoseAndMap e;
  e.end_camera = s.end_pose_base;
  const Eigen::Index f = 3 * static_cast<Eigen::Index>(s.features.size());
  const Eigen::Index cols = s.exported_columns();  // the velocities, if any, are marginalised below
  const Eigen::MatrixXd info = s.sqrt_information.transpose() * s.sqrt_information;
  const Eigen::MatrixXd full = info.ldlt().solve(Eigen::MatrixXd::Identity(cols, cols));
  std::vector<Eigen::Index> order;  // record columns in the order [pose | features]
  for (Eigen::Index i = 0; i < 6; ++i) order.push_back(f + i);
  for (std::size_t q = 0; q < s.features.size(); ++q) {
    e.landmarks[s.features[q].id] = s.features[q].position_base;
    e.column[s.features[q].id] = 6 + 3 * static_cast<Eigen::Index>(q);
    for (Eigen::Index a = 0; a < 3; ++a) order.push_back(3 * static_cast<Eigen::Index>(q) + a);
  }
  e.covariance.resize(f + 6, f + 6);
  for (Eigen::Index i = 0; i < f + 6; ++i)
    for (Eigen::Index j = 0; j < f + 6; ++j) e.covariance(i, j) = full(order[i], order[j]);
  return e;
}

// The single filter re-anchored at the close (reanchor_at_camera() (tests/support/reanchored_filter.hpp)), as the export
// would see it after the last frame: [features (XYZ, in the close camera's frame) | that
// camera's pose in the first base (r, δφ about `R_ref`) | camera (in the close camera's frame)].
// Mapped to the first base's frame, linearised at the mean: X = R_wb·X_b + r_wb, and the end
// camera r = R_wb·r_bc + r_wb, R = R_wb·R_bc.
PoseAndMap reanchored_single_estimate(const Filter& filter, const Eigen::Matrix3d& R_ref) {
  const FilterState& st = filter.state();
  const Eigen::Index c = st.layout.camera_offset();
  Eigen::Index base_r = -1, base_phi = -1;
  std::vector<std::pair<long, Eigen::Index>> features;  // id, offset
  for (const MapEntry& e : st.layout.entries) {
    if (e.id == kOldCameraPositionId) base_r = e.offset;
    else if (e.id == kOldCameraRotationId) base_phi = e.offset;
    else if (e.id >= 0 && e.kind == MapEntryKind::xyz) features.push_back({e.id, e.offset});
  }
  EXPECT_GE(base_r, 0);
  EXPECT_GE(base_phi, 0);
  PoseAndMap out;
  if (base_r < 0 || base_phi < 0) return out;
  const auto rotation_wc = [&](const Eigen::VectorXd& x) {
    return SO3(R_ref * SO3::exp(x.segment<3>(base_phi)).matrix() * st.R_E * SO3::exp(x.segment<3>(c + kCamRot)).matrix());
  };
  const SO3 R_hat = rotation_wc(st.x);
  const auto y = [&](const Eigen::VectorXd& x) {
    const Eigen::Matrix3d R_wb = R_ref * SO3::exp(x.segment<3>(base_phi)).matrix();
    const Eigen::Vector3d r_wb = x.segment<3>(base_r);
    Eigen::VectorXd v(6 + 3 * static_cast<Eigen::Index>(features.size()));
    v.head<3>() = R_wb * x.segment<3>(c + kCamPos) + r_wb;
    v.segment<3>(3) = (R_hat.inverse() * rotation_wc(x)).log();
    for (std::size_t q = 0; q < features.size(); ++q)
      v.segment<3>(6 + 3 * static_cast<Eigen::Index>(q)) = R_wb * x.segment<3>(features[q].second) + r_wb;
    return v;
  };
  const Eigen::VectorXd y0 = y(st.x);
  out.end_camera = SE3(R_hat, y0.head<3>());
  for (std::size_t q = 0; q < features.size(); ++q) {
    out.landmarks[features[q].first] = y0.segment<3>(6 + 3 * static_cast<Eigen::Index>(q));
    out.column[features[q].first] = 6 + 3 * static_cast<Eigen::Index>(q);
  }
  out.covariance = linearised_covariance(y, st.x, filter.covariance());
  return out;
}

// The joined estimate: submaps 0 → 1 → (empty record 2, whose base is the end camera), base 0
// fixed. The covariance is the inverse of JᵀJ at the solution over [base 1 (7) | base 2 (7) |
// the 0 → 1 hand-off velocity (6) | landmarks], built from the same factors and costs
// join_submaps uses, mapped to the filter's convention: base 2 moves by T·Exp(δ), so its centre
// moves by s·R·δρ and its rotation by Exp(δφ) on the right.
PoseAndMap joined_estimate(const std::vector<Submap>& two, JoiningResult* result) {
  std::vector<Submap> submaps = two;
  Submap end;
  end.id = 2;
  end.previous_id = 1;
  end.sqrt_information = Eigen::MatrixXd(0, 6);
  submaps.push_back(end);
  std::map<long, Sim3> initial;
  initial[0] = Sim3();
  initial[1] = Sim3::from_se3(two[0].end_pose_base);
  initial[2] = initial[1] * Sim3::from_se3(two[1].end_pose_base);
  *result = join_submaps(submaps, initial, {}, tight_options());

  // Tangent columns: [base 1 (7) | base 2 (7) | the 0 → 1 link velocity (6, when the submaps
  // export it) | landmarks].
  const bool link = result->link_velocities.count(0) > 0;
  const Eigen::Index vel_cols = link ? 6 : 0;
  std::map<long, Eigen::Index> landmark_col;
  Eigen::Index n = 14 + vel_cols;
  for (const auto& [id, X] : result->landmarks) {
    landmark_col[id] = n;
    n += 3;
  }
  std::array<std::array<double, kSim3AmbientSize>, 3> base{};
  for (long k = 0; k < 3; ++k) sim3_to_parameters(result->bases.at(k), base[k].data());
  std::map<long, std::array<double, 3>> point;
  for (const auto& [id, X] : result->landmarks) point[id] = {X.x(), X.y(), X.z()};
  std::array<double, 6> u{};
  if (link)
    for (int a = 0; a < 6; ++a) u[a] = result->link_velocities.at(0)(a);

  Eigen::MatrixXd information = Eigen::MatrixXd::Zero(n, n);
  for (long k = 0; k < 2; ++k) {
    const Submap& s = two[static_cast<size_t>(k)];
    // The factor join_submaps used: submap 0's end velocity and submap 1's start velocity are
    // the link; submap 1's end velocity leads to the empty record, which has none: marginalised.
    const bool end_link = link && k == 0, start_link = link && k == 1;
    Eigen::VectorXd b;
    const Eigen::MatrixXd L = joining_factor(s, true, end_link, start_link, &b);
    std::unique_ptr<ceres::CostFunction> cost(
        make_submap_joining_cost(s, L, true, end_link, start_link, tight_options().handoff_log_scale_sigma, b));
    const Eigen::Index rows = cost->num_residuals();
    std::vector<const double*> params{base[k].data(), base[k + 1].data()};
    std::vector<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> jac;
    jac.emplace_back(rows, 8);
    jac.emplace_back(rows, 8);
    if (end_link || start_link) {
      params.push_back(u.data());
      jac.emplace_back(rows, 6);
    }
    const std::size_t first_landmark = jac.size();
    for (const SubmapFeature& f : s.features) {
      params.push_back(point.at(f.id).data());
      jac.emplace_back(rows, 3);
    }
    std::vector<double*> jac_ptr;
    for (auto& J : jac) jac_ptr.push_back(J.data());
    Eigen::VectorXd r(rows);
    EXPECT_TRUE(cost->Evaluate(params.data(), r.data(), jac_ptr.data()));
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(rows, n);
    // Bases in the tangent: J_ambient·PlusJacobian. Base 0 is the gauge. Base 2's scale is seen
    // only by the hand-off's scale row, which it absorbs when marginalised.
    for (long b = 0; b < 2; ++b) {
      const long id = k + b;
      if (id == 0) continue;
      J.middleCols(7 * (id - 1), 7) += jac[b] * sim3_plus_jacobian(base[id].data());
    }
    if (end_link || start_link) J.middleCols(14, 6) += jac[2];
    for (std::size_t q = 0; q < s.features.size(); ++q)
      J.middleCols(landmark_col.at(s.features[q].id), 3) += jac[first_landmark + q];
    information += J.transpose() * J;
  }
  const Eigen::MatrixXd cov_tangent = information.ldlt().solve(Eigen::MatrixXd::Identity(n, n));

  PoseAndMap e;
  const Sim3& T_end = result->bases.at(2);
  e.end_camera = SE3(T_end.rotation(), T_end.translation());
  const Eigen::Index first_landmark_col = 14 + vel_cols;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(6 + n - first_landmark_col, n);  // [δr δφ | landmarks]
  A.block<3, 3>(0, 7) = T_end.scale() * T_end.rotation().matrix();
  A.block<3, 3>(3, 10).setIdentity();
  A.bottomRightCorner(n - first_landmark_col, n - first_landmark_col).setIdentity();
  e.covariance = A * cov_tangent * A.transpose();
  for (const auto& [id, X] : result->landmarks) {
    e.landmarks[id] = X;
    e.column[id] = landmark_col.at(id) - first_landmark_col + 6;
  }
  return e;
}

struct Agreement {
  double estimate_sigmas = 0;       // max over compared components of |joined − single| / σ_single
  double pose_estimate_sigmas = 0;  // the same over the end camera's 6 components only
  double covariance_log_ratio = 0;  // max |log λ|, λ the eigenvalues of Σ_single⁻¹·Σ_joined
  double pose_covariance_log_ratio = 0;  // the same on the end camera's 6×6 block
  long landmarks = 0;
  // The worst direction of the covariance ratio, by landmark: the share of its per-landmark
  // weights (v_bᵀ·Σ_single,bb·v_b, v the generalised eigenvector) on the landmarks in `late`.
  double worst_direction_late_share = 0;
};

// `late`: the landmarks of interest for worst_direction_late_share.
Agreement compare(const PoseAndMap& single, const PoseAndMap& joined, const std::set<long>& late = {},
                  const std::set<long>& excluded = {}) {
  std::vector<long> compared;
  std::vector<Eigen::Index> cs, cj;  // matching columns
  for (Eigen::Index i = 0; i < 6; ++i) {
    cs.push_back(i);
    cj.push_back(i);
  }
  Eigen::VectorXd d(6);
  d.head<3>() = joined.end_camera.translation() - single.end_camera.translation();
  d.tail<3>() = (single.end_camera.rotation().inverse() * joined.end_camera.rotation()).log();
  Agreement a;
  for (const auto& [id, X] : single.landmarks) {
    if (joined.landmarks.count(id) == 0 || excluded.count(id)) continue;
    ++a.landmarks;
    compared.push_back(id);
    d.conservativeResize(d.size() + 3);
    d.tail<3>() = joined.landmarks.at(id) - X;
    for (Eigen::Index k = 0; k < 3; ++k) {
      cs.push_back(single.column.at(id) + k);
      cj.push_back(joined.column.at(id) + k);
    }
  }
  const Eigen::Index m = static_cast<Eigen::Index>(cs.size());
  Eigen::MatrixXd Ps(m, m), Pj(m, m);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index j = 0; j < m; ++j) {
      Ps(i, j) = single.covariance(cs[i], cs[j]);
      Pj(i, j) = joined.covariance(cj[i], cj[j]);
    }
  for (Eigen::Index i = 0; i < m; ++i) {
    const double z = std::abs(d(i)) / std::sqrt(Ps(i, i));
    a.estimate_sigmas = std::max(a.estimate_sigmas, z);
    if (i < 6) a.pose_estimate_sigmas = std::max(a.pose_estimate_sigmas, z);
  }
  const auto worst_log_ratio = [](const Eigen::MatrixXd& S, const Eigen::MatrixXd& J) {
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> g(J, S);  // J v = λ S v
    double w = 0;
    for (Eigen::Index i = 0; i < g.eigenvalues().size(); ++i) w = std::max(w, std::abs(std::log(g.eigenvalues()(i))));
    return w;
  };
  a.covariance_log_ratio = worst_log_ratio(Ps, Pj);
  {
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> g(Pj, Ps);
    Eigen::Index worst = 0;
    for (Eigen::Index i = 0; i < g.eigenvalues().size(); ++i)
      if (std::abs(std::log(g.eigenvalues()(i))) > std::abs(std::log(g.eigenvalues()(worst)))) worst = i;
    const Eigen::VectorXd v = g.eigenvectors().col(worst);
    double all = 0, in_late = 0;
    for (std::size_t q = 0; q < compared.size(); ++q) {
      const Eigen::Index o = 6 + 3 * static_cast<Eigen::Index>(q);
      const double w = v.segment<3>(o).dot(Ps.block<3, 3>(o, o) * v.segment<3>(o));
      all += w;
      if (late.count(compared[q])) in_late += w;
    }
    a.worst_direction_late_share = all > 0 ? in_late / all : 0;
  }
  a.pose_covariance_log_ratio = worst_log_ratio(Ps.topLeftCorner(6, 6), Pj.topLeftCorner(6, 6));
  return a;
}

struct NoiseLevelResult {
  Agreement agreement;        // against the single filter re-anchored at the close (the oracle)
  Agreement agreement_world;  // against the single filter kept in the first base's frame
  long close_frame = -1;  // the last frame of the first submap
  long frames = 0;        // K
  long inverse_depth_at_handoff = 0;
  long inherited = 0;
  // The two runs started and deleted the same features in the same frames.
  bool same_decisions = false;
  long converted_after_close = 0;  // compared landmarks the single filter made XYZ after the close
  long left_out = 0;  // landmarks left out of the comparison with the oracle (see at_noise)
  // |R·e|² of each submap at the joined solution, and its rows: how far the join had to move
  // each submap from its own estimate, in its own information (about its rows when the two are
  // consistent with one another).
  std::array<double, 2> submap_chi2{};
  std::array<long, 2> submap_rows{};
};

// What a run may change from the defaults of at_noise().
struct RunVariant {
  double linearity_threshold = -1;  // < 0: kConversionThresholdPerPixel × the noise
  bool subtract_inverse_depth_handoff_prior = true;
};

NoiseLevelResult at_noise(double sigma_px, const RunVariant& variant = RunVariant()) {
  SyntheticOptions so;
  so.frames = kSceneFrames;
  so.seed = kSeed;
  so.pixel_sigma_px = sigma_px;
  const Dataset data = simulate_scenario("loop", so);
  SubmapBuilderOptions o;
  o.handoff_features_started_at_close = true;  // the hand-off this test found (see the guard below)
  o.filter_options.sigma_pixel_px = sigma_px;
  o.record_close_diagnostics = true;
  o.tracker.map.linearity_threshold =
      variant.linearity_threshold < 0 ? kConversionThresholdPerPixel * sigma_px : variant.linearity_threshold;
  o.subtract_inverse_depth_handoff_prior = variant.subtract_inverse_depth_handoff_prior;
  // One fixed ρ0 prior: from the scene's depths, the prior of a feature started after the close
  // reads a scene that differs between the submap and the single filter (the submap holds only
  // what it inherited, and the known points only reach the first submap), so the two would not
  // start the same features alike.
  o.tracker.map.inverse_depth_from_known_points = false;
  o.tracker.map.inverse_depth_from_map = false;

  // The bounded run's first two submaps are what a run over [0, K) gives, K the frame after
  // the second close (the run is causal), so that is the single filter's span.
  NoiseLevelResult out;
  SubmapBuilderOptions bounded = o;
  bounded.max_features = kBoundFeatures;
  const BuiltRun bounded_run = run_builder(data, bounded);
  std::vector<Submap> two = bounded_run.submaps;
  EXPECT_GE(two.size(), 3u) << "the bound must close two submaps inside the scene";
  if (two.size() < 3) return out;
  two.resize(2);
  EXPECT_EQ(two[1].previous_id, 0);
  out.close_frame = two[0].last_frame;
  out.frames = two[1].last_frame + 1;
  for (const uint8_t kind : two[0].handoff.entry_kinds) out.inverse_depth_at_handoff += kind == 1;
  for (const SubmapFeature& f : two[1].features) out.inherited += f.inherited;

  SubmapBuilderOptions single = o;
  single.single_map = true;
  BuilderFeed feed;
  feed.frames = out.frames;
  feed.known_until = out.close_frame;
  const BuiltRun single_run = run_builder(data, single, feed);
  const std::vector<Submap>& one = single_run.submaps;
  EXPECT_EQ(one.size(), 1u);
  if (one.size() != 1) return out;
  // The map decisions of the two runs, and which landmarks became XYZ after the close (in the
  // run or at the export): before it, the single filter and the first submap are the same
  // filter, so only those can have been converted in different states.
  const SubmapCloseDiagnostics& ds = single_run.close_diagnostics.at(0);
  std::map<long, long> started, deleted;
  bool restarted = false;  // a feature the second submap started again (the first one had it)
  for (long k = 0; k < 2; ++k) {
    const SubmapCloseDiagnostics& d = bounded_run.close_diagnostics.at(k);
    for (const auto& [id, frame] : d.started) restarted = !started.emplace(id, frame).second || restarted;
    deleted.insert(d.deleted.begin(), d.deleted.end());
  }
  out.same_decisions = !restarted && started == ds.started && deleted == ds.deleted;
  std::set<long> late(ds.converted_from_inverse_depth.begin(), ds.converted_from_inverse_depth.end());
  for (const auto& [id, frame] : ds.converted)
    if (frame > out.close_frame) late.insert(id);
  EXPECT_EQ(one[0].null_directions_dropped, 0) << "the single filter's export must be invertible";

  // The oracle: the same single filter re-anchored at the close, so that from there on it works
  // in the coordinates the second submap works in.
  BuilderFeed reanchored_feed = feed;
  reanchored_feed.reanchor_after = out.close_frame;
  const BuiltRun reanchored_run = run_builder(data, single, reanchored_feed);
  EXPECT_TRUE(reanchored_run.reanchored);
  EXPECT_TRUE(reanchored_run.final_export != nullptr);
  if (!reanchored_run.final_export) return out;
  const SubmapCloseDiagnostics& dr = reanchored_run.close_diagnostics.at(0);
  out.same_decisions = out.same_decisions && dr.started == ds.started && dr.deleted == ds.deleted;

  JoiningResult result;
  const PoseAndMap joined = joined_estimate(two, &result);
  EXPECT_EQ(result.velocity_links, 1) << "the hand-off velocity must be a joining variable";
  EXPECT_EQ(result.status, JoiningStatus::kConverged) << result.message;
  out.agreement_world = compare(single_filter_estimate(one[0]), joined, late);
  // Landmarks still inverse depth at the first close are made XYZ in different states by the two:
  // by the first submap's export at the close, by the single filter at the end (a conversion of a
  // depth its prior still dominates, the same kind of linearisation as the world frame's), so the
  // comparison with the oracle leaves them out (marginalises them).
  const SubmapCloseDiagnostics& d0 = bounded_run.close_diagnostics.at(0);
  const std::set<long> unconverted_at_close(d0.converted_from_inverse_depth.begin(), d0.converted_from_inverse_depth.end());
  out.left_out = static_cast<long>(unconverted_at_close.size());
  out.agreement = compare(reanchored_single_estimate(*reanchored_run.final_export, reanchored_run.reanchor_rotation_reference),
                          joined, late, unconverted_at_close);
  for (const long id : late) out.converted_after_close += joined.landmarks.count(id) > 0;
  for (long k = 0; k < 2; ++k) {
    out.submap_chi2[static_cast<size_t>(k)] = result.submap_chi2.count(k) ? result.submap_chi2.at(k) : -1.0;
    out.submap_rows[static_cast<size_t>(k)] = static_cast<long>(two[static_cast<size_t>(k)].sqrt_information.rows());
  }
  const auto line = [](const char* name, const Agreement& a) {
    std::printf("  against the %s: estimate diff max %.3g sigma (end camera %.3g); covariance max |log ratio| %.3g "
                "(end camera %.3g); %.2f of the worst direction's weight on the landmarks converted after the close\n",
                name, a.estimate_sigmas, a.pose_estimate_sigmas, a.covariance_log_ratio, a.pose_covariance_log_ratio,
                a.worst_direction_late_share);
  };
  std::printf("pixel sigma %.5f px, frames [0, %ld): close after frame %ld, %ld inherited (%ld inverse depth at the "
              "hand-off), %ld landmarks compared (%ld inverse depth at the close left out of the oracle's), %ld made "
              "XYZ after the close; same decisions %d; joined chi2 %.1f / %ld and %.1f / %ld rows\n",
              sigma_px, out.frames, out.close_frame, out.inherited, out.inverse_depth_at_handoff, out.agreement_world.landmarks,
              out.left_out, out.converted_after_close, static_cast<int>(out.same_decisions), out.submap_chi2[0],
              out.submap_rows[0], out.submap_chi2[1], out.submap_rows[1]);
  line("single filter re-anchored at the close", out.agreement);
  line("single filter in the first base's frame", out.agreement_world);
  return out;
}

// Same scene, same decisions: the comparison is only meaningful when both runs made the same
// map decisions, which the span and the close frame witness.
void expect_same_scene(const NoiseLevelResult& a, const NoiseLevelResult& b) {
  EXPECT_EQ(a.close_frame, b.close_frame);
  EXPECT_EQ(a.frames, b.frames);
  EXPECT_EQ(a.inherited, b.inherited);
  EXPECT_EQ(a.inverse_depth_at_handoff, b.inverse_depth_at_handoff);
}

// A guard at the runs' own noise (0.5 px), not the linearisation claim: bounds a little above
// what it measures, so that a change that makes the hand-off, the export or the join
// worse is seen. Against the oracle: 0.124 σ in the estimates (end camera 0.112 σ), covariance
// within e^0.29 (end camera e^0.032). Against the world-frame filter: 0.098 σ (0.091 σ), e^0.41
// (e^0.080). Without the closing-frame hand-off, against the world-frame filter: 0.27 σ, e^0.43;
// without the velocity link (export_handoff_velocity off) 1.12 σ, e^0.46.
TEST(JoiningMatchesSingleFilter, AgreesAsMeasuredAtTheRunsNoise) {
  const NoiseLevelResult r = at_noise(0.5);
  ASSERT_GT(r.agreement.landmarks, 20);
  EXPECT_TRUE(r.same_decisions);
  EXPECT_EQ(r.inverse_depth_at_handoff, 4);  // the features started in the closing frame
  EXPECT_LT(r.agreement.estimate_sigmas, 0.2);
  EXPECT_LT(r.agreement.pose_estimate_sigmas, 0.2);
  EXPECT_LT(r.agreement.covariance_log_ratio, 0.4);
  EXPECT_LT(r.agreement.pose_covariance_log_ratio, 0.08);
  EXPECT_LT(r.agreement_world.estimate_sigmas, 0.15);
  EXPECT_LT(r.agreement_world.covariance_log_ratio, 0.5);
  EXPECT_LT(r.agreement_world.pose_covariance_log_ratio, 0.15);
}

// The property that could fail: against the oracle, halving the noise (0.5 → 0.25 px, the same
// scene: K = 199, close after frame 114, the same decisions) must shrink both differences below
// 0.7 of what they were. Every linearisation must shrink with the noise for that to be the
// claim, so the ID → XYZ threshold does too (kConversionThresholdPerPixel: 0.1 at 0.5 px, the
// default; 0.05 at 0.25 px): at a fixed threshold a feature becomes XYZ at the same relative
// depth uncertainty at every noise level, a non-linearity that does not shrink.
// Measured 2026-12-17: estimate 0.124 → 0.041 σ (×0.33), covariance e^0.29 → e^0.079 (×0.27);
// joined χ² 8.7 + 20.1 and 8.1 + 20.3 over 96 + 99 rows. Between them, 0.42 / 0.35 / 0.30 px:
// 0.090 / 0.067 / 0.054 σ, e^0.18 / 0.13 / 0.10; 0.21 and 0.177 px (close after 112): 0.049 and
// 0.040 σ, e^0.081 and 0.073. The world-frame filter does not shrink (0.098 → 0.068 σ, e^0.41 →
// e^0.19, its worst direction 0.96 on the landmarks made XYZ after the close).
// With the threshold left at 0.1: ×0.32 and ×0.57 (e^0.29 → e^0.17), then flat (e^0.15 at 0.30
// px); at 0.15 and 0.125 px (another scene, K = 196) e^0.68 and e^0.91, and there the two
// submaps no longer agree with one another: joined χ² 55 + 50 and 121 + 82 (the join moves
// inherited points by χ² 20–38 each from the first submap's estimate, against about 1 at 0.5
// px). With the threshold scaled, that scene gives 0.118 σ, e^0.20 and χ² 15 + 27.
TEST(JoiningMatchesSingleFilter, DifferenceShrinksWithTheNoise) {
  std::vector<NoiseLevelResult> r;
  for (const double sigma : {0.5, 0.25}) r.push_back(at_noise(sigma));
  for (const NoiseLevelResult& x : r) {
    ASSERT_GT(x.agreement.landmarks, 0);
    EXPECT_TRUE(x.same_decisions);
  }
  for (std::size_t k = 1; k < r.size(); ++k) {
    SCOPED_TRACE(k);
    expect_same_scene(r[0], r[k]);
    EXPECT_LT(r[k].agreement.estimate_sigmas, 0.7 * r[k - 1].agreement.estimate_sigmas);
    EXPECT_LT(r[k].agreement.covariance_log_ratio, 0.7 * r[k - 1].agreement.covariance_log_ratio);
  }
}

// The hand-off prior of a feature inherited in inverse depth is subtracted once (header of
// local/submap/information_export.hpp). At 0.1 px with the scaled threshold the first submap closes after
// frame 92 with every one of its 15 hand-off features still inverse depth, so without the
// subtraction the join counts all their priors twice. Measured 2026-12-17 against the oracle:
// without it 0.53 σ (end camera 0.50 σ), e^0.61 (end camera e^0.60); with it 0.057 σ, e^0.29
// (end camera e^0.093). With the threshold at 1e-6 (nothing converted during the run, every
// feature's depth mostly its prior's) at 0.5 px: 0.42 σ, e^0.61 without, 0.16 σ, e^0.19 with
// (subtracting after pushing the prior into X instead gives 0.60 σ, e^1.48).
TEST(JoiningMatchesSingleFilter, InverseDepthHandOffPriorCountedOnce) {
  struct Case {
    double sigma_px;
    RunVariant variant;
  };
  RunVariant nothing_converted;
  nothing_converted.linearity_threshold = 1e-6;
  for (const Case& c : {Case{0.1, RunVariant()}, Case{0.5, nothing_converted}}) {
    SCOPED_TRACE(c.sigma_px);
    RunVariant without = c.variant;
    without.subtract_inverse_depth_handoff_prior = false;
    const NoiseLevelResult a = at_noise(c.sigma_px, c.variant);
    const NoiseLevelResult b = at_noise(c.sigma_px, without);
    ASSERT_GT(a.agreement.landmarks, 12);  // 16 at 1e-6: those still inverse depth at the first close are left out
    EXPECT_TRUE(a.same_decisions);
    expect_same_scene(a, b);
    EXPECT_EQ(a.inverse_depth_at_handoff, 15);  // every hand-off feature
    EXPECT_LT(a.agreement.estimate_sigmas, 0.25);
    EXPECT_LT(a.agreement.covariance_log_ratio, 0.4);
    EXPECT_LT(a.agreement.pose_covariance_log_ratio, 0.15);
    // And the double count it removes is what the oracle sees.
    EXPECT_LT(a.agreement.estimate_sigmas, 0.5 * b.agreement.estimate_sigmas);
    EXPECT_LT(a.agreement.covariance_log_ratio, 0.7 * b.agreement.covariance_log_ratio);
  }
}

}  // namespace
}  // namespace srslam
