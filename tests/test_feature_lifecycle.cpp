// Adding inverse-depth features and deleting features (docs/algorithm.md §5), each against an
// oracle of feature_lifecycle_oracles.hpp: the plain dense unscented transform of the
// extended pdf in the final state order (SRUKF and UKF forms), a finite-difference Jacobian
// (EKF form), and the dropped rows and columns of P = SᵀS (deletion).
#include "tests/support/feature_lifecycle_oracles.hpp"

#include "common/numeric_runtime.hpp"

namespace srslam {
namespace lifecycle_test {
namespace {

const PinholeRadTanCamera& distorted_camera() {
  static const PinholeRadTanCamera camera(synthetic_camera(true));
  return camera;
}

// Rows that must be zero after an initialisation of k features (no predict in between):
// T_FO,2…k copy T_FO,1, and r copies T_FO,1.
std::vector<Index> expected_zero_rows(Index c, Index k) {
  std::vector<Index> rows;
  for (Index j = 1; j < k; ++j)
    for (Index q = 0; q < 3; ++q) rows.push_back(c + 6 * j + 3 + q);
  for (Index q = 0; q < 3; ++q) rows.push_back(c + 6 * k + kCamPos + q);
  return rows;
}

TEST(Initialisation, SrukfFormIsTheDenseUnscentedTransform) {
  const PinholeRadTanCamera& cam = distorted_camera();
  double worst_scaled = 0.0, worst_rel = 0.0;
  for (const NamedScheme& ns : schemes()) {
    for (const int k : {1, 3}) {
      SCOPED_TRACE(ns.label + ", k = " + std::to_string(k));
      std::mt19937_64 rng(7 + static_cast<uint64_t>(k));
      const Case cs = random_case(rng, 6, 2, 1.0);
      const InverseDepthInitOptions o = options_for(ns.scheme);
      const std::vector<NewFeature> f = random_features(rng, cam, k, 1);
      const Moments expected = oracle(cam, o, f, cs);
      FilterState st = cs.state;
      MatrixXd S = cs.S;
      const FeatureStatus status = add_inverse_depth_features_srukf(cam, o, f, &st, &S);
      ASSERT_TRUE(status.ok) << status.what;
      const Index c = cs.state.layout.camera_offset();
      worst_scaled = std::max(worst_scaled, scaled_diff(gram(S), expected.P));
      worst_rel = std::max(worst_rel, rel(gram(S), expected.P));
      EXPECT_LT(scaled_diff(gram(S), expected.P), 1e-11);
      EXPECT_LT(rel(gram(S), expected.P), 1e-12);
      EXPECT_LT((st.x - expected.mean).norm() / expected.mean.norm(), 1e-13);
      Index zero_rows = 0;
      EXPECT_TRUE(is_canonical(S, &zero_rows));
      EXPECT_EQ(zero_rows, 3 * k);
      for (Index row : expected_zero_rows(c, k)) EXPECT_EQ(S(row, row), 0.0) << "row " << row;
      ASSERT_EQ(st.layout.entries.size(), cs.state.layout.entries.size() + static_cast<size_t>(k));
      for (Index j = 0; j < k; ++j) {
        const MapEntry& e = st.layout.entries[cs.state.layout.entries.size() + static_cast<size_t>(j)];
        EXPECT_EQ(e.id, f[static_cast<size_t>(j)].id);
        EXPECT_EQ(e.kind, MapEntryKind::inverse_depth);
        EXPECT_EQ(e.offset, c + 6 * j);
        EXPECT_EQ(st.x(e.offset + 2), o.rho_initial);
        for (Index q = 0; q < 3; ++q) EXPECT_EQ(st.x(e.offset + 3 + q), cs.state.x(c + q));  // T_FO = r exactly
      }
      EXPECT_EQ(st.layout.state_dim(), st.x.size());
    }
  }
  std::printf("srukf init vs dense unscented oracle: SᵀS max rel %.2e, max scaled entry %.2e\n", worst_rel, worst_scaled);
}

TEST(Initialisation, TfoLastFactorHasExactlyZeroTrailingRows) {
  const PinholeRadTanCamera& cam = distorted_camera();
  for (const NamedScheme& ns : schemes()) {
    SCOPED_TRACE(ns.label);
    std::mt19937_64 rng(11);
    const Case cs = random_case(rng, 5, 2, 1.0);
    const InverseDepthInitOptions o = options_for(ns.scheme);
    const Index k = 4, N = cs.state.x.size(), c = cs.state.layout.camera_offset();
    const std::vector<NewFeature> f = random_features(rng, cam, static_cast<int>(k), 1);
    TfoLastExtension ext;
    const FeatureStatus status = extend_factor_tfo_last(cam, o, f, cs.state, cs.S, &ext);
    ASSERT_TRUE(status.ok) << status.what;
    for (Index i = N + 3 * k; i < N + 6 * k; ++i)
      for (Index j = 0; j < N + 6 * k; ++j) ASSERT_EQ(ext.factor(i, j), 0.0) << i << ", " << j;
    for (Index j = 0; j < ext.factor.cols(); ++j)
      for (Index i = j + 1; i < ext.factor.rows(); ++i) ASSERT_EQ(ext.factor(i, j), 0.0);
    EXPECT_TRUE(ext.factor.topLeftCorner(N, N) == cs.S);  // the old columns are S itself
    // The oracle's final order read in the T_FO-last order.
    std::vector<Index> final_index;
    for (Index i = 0; i < N; ++i) final_index.push_back(i < c ? i : i + 6 * k);
    for (Index j = 0; j < k; ++j)
      for (Index q = 0; q < 3; ++q) final_index.push_back(c + 6 * j + q);
    for (Index j = 0; j < k; ++j)
      for (Index q = 0; q < 3; ++q) final_index.push_back(c + 6 * j + 3 + q);
    const Moments expected = oracle(cam, o, f, cs);
    const MatrixXd P_pre = expected.P(final_index, final_index);
    EXPECT_LT(scaled_diff(gram(ext.factor), P_pre), 1e-11);
  }
}

TEST(Initialisation, UkfFormGivesTheSrukfFactorAndPlainLltDoesNot) {
  const PinholeRadTanCamera& cam = distorted_camera();
  int cases = 0, llt_failed = 0;
  double worst = 0.0;
  for (const NamedScheme& ns : schemes()) {
    for (uint64_t seed = 0; seed < 20; ++seed) {
      SCOPED_TRACE(ns.label + ", seed " + std::to_string(seed));
      std::mt19937_64 rng(100 + seed);
      const Case cs = random_case(rng, 4 + static_cast<int>(seed % 5), static_cast<int>(seed % 3), 1.0);
      const InverseDepthInitOptions o = options_for(ns.scheme);
      const std::vector<NewFeature> f = random_features(rng, cam, 1 + static_cast<int>(seed % 4), 1);
      FilterState st_sr = cs.state, st_ukf = cs.state;
      MatrixXd S_sr = cs.S, P = gram(cs.S), S_ukf;
      ASSERT_TRUE(cholesky_upper_semidefinite(P, &S_ukf).ok);
      ASSERT_TRUE(add_inverse_depth_features_srukf(cam, o, f, &st_sr, &S_sr).ok);
      const FeatureStatus status = add_inverse_depth_features_ukf(cam, o, f, &st_ukf, &P, &S_ukf);
      ASSERT_TRUE(status.ok) << status.what;
      worst = std::max(worst, rel(S_ukf, S_sr));
      EXPECT_LT(rel(S_ukf, S_sr), 1e-10);
      EXPECT_LT(scaled_diff(P, gram(S_sr)), 1e-11);
      // The UKF's S is chol(P), the SRUKF's the random S: equal to rounding, and so the means.
      EXPECT_LT((st_ukf.x - st_sr.x).norm() / st_sr.x.norm(), 1e-14);
      // A plain LLT stops at a zero pivot that rounding made ≤ 0, or it goes through one that
      // rounding made positive and leaves a row of rounding noise: never the canonical root.
      const Eigen::LLT<MatrixXd> llt(P);
      ++cases;
      if (llt.info() != Eigen::Success) {
        ++llt_failed;
      } else {
        Index zero_rows = 0;
        EXPECT_FALSE(is_canonical(MatrixXd(llt.matrixU()), &zero_rows) && zero_rows == 3 * static_cast<Index>(f.size()));
      }
    }
  }
  std::printf("ukf vs srukf initialisation: max rel factor difference %.2e over %d cases; plain LLT failed in %d\n",
              worst, cases, llt_failed);
}

TEST(Initialisation, EkfIsTheLinearisedTransformAndTheUkfsFirstOrder) {
  const PinholeRadTanCamera& cam = distorted_camera();
  std::mt19937_64 rng(21);
  const Case base = random_case(rng, 5, 2, 1.0);
  const std::vector<NewFeature> f = random_features(rng, cam, 3, 1);
  const Index k = 3, c = base.state.layout.camera_offset();
  InverseDepthInitOptions o = options_for(parse_sigma_scheme("paper"));
  // Against J P_ext Jᵀ with J by central differences of g.
  {
    FilterState st = base.state;
    MatrixXd P = gram(base.S);
    ASSERT_TRUE(add_inverse_depth_features_ekf(cam, o, f, &st, &P).ok);
    const Extended e = extended_pdf(o, f, base);
    MatrixXd J(st.x.size(), e.z.size());
    for (Index i = 0; i < e.z.size(); ++i) {
      const double hstep = 1e-6 * std::max(1.0, std::abs(e.z(i)));
      VectorXd zp = e.z, zm = e.z;
      zp(i) += hstep, zm(i) -= hstep;
      J.col(i) = (extension_function(cam, base.state, k, zp) - extension_function(cam, base.state, k, zm)) / (2 * hstep);
    }
    EXPECT_LT(scaled_diff(P, J * gram(e.S) * J.transpose()), 1e-6);
    std::printf("ekf init vs central-difference J P Jᵀ: max scaled entry %.2e\n",
                scaled_diff(P, J * gram(e.S) * J.transpose()));
    EXPECT_LT((st.x - extension_function(cam, base.state, k, e.z)).norm(), 1e-14 * st.x.norm());
  }
  // The UKF's covariance is J P Jᵀ + O(σ⁴): relative to σ², the difference shrinks as σ².
  std::vector<double> cov_diff, mean_diff;
  for (const double s : {1.0, 0.1, 0.01}) {
    Case cs = base;
    cs.S *= s;
    o.sigma_pixel_px = s;
    FilterState st_ekf = cs.state, st_ukf = cs.state;
    MatrixXd P_ekf = gram(cs.S), P_ukf = P_ekf, S_ukf = cs.S;
    ASSERT_TRUE(add_inverse_depth_features_ekf(cam, o, f, &st_ekf, &P_ekf).ok);
    ASSERT_TRUE(add_inverse_depth_features_ukf(cam, o, f, &st_ukf, &P_ukf, &S_ukf).ok);
    cov_diff.push_back(scaled_diff(P_ekf, P_ukf));
    double m = 0.0;  // angle means against their standard deviations
    for (Index j = 0; j < k; ++j)
      for (Index q = 0; q < 2; ++q) {
        const Index i = c + 6 * j + q;
        m = std::max(m, std::abs(st_ekf.x(i) - st_ukf.x(i)) / std::sqrt(P_ukf(i, i)));
      }
    mean_diff.push_back(m);
    std::printf("ekf vs ukf init at scale %.0e: covariance %.2e (scaled), angle means %.2e σ\n", s, cov_diff.back(), m);
  }
  EXPECT_LT(cov_diff[1], 0.03 * cov_diff[0]);
  EXPECT_LT(cov_diff[2], 0.03 * cov_diff[1]);
  EXPECT_LT(mean_diff[1], 0.2 * mean_diff[0]);
  EXPECT_LT(mean_diff[2], 0.2 * mean_diff[1]);
}

TEST(Initialisation, NeverFailsOver1000RandomCases) {
  const PinholeRadTanCamera& cam = distorted_camera();
  const std::vector<NamedScheme> all = schemes();
  const double rho0[] = {0.0, 1e-9, 1.0, 10.0, 100.0};  // at infinity … 1 cm from the camera
  const double sigma_rho[] = {1.0, 0.5, 5.0};
  double worst_pair = 0.0, worst_oracle = 0.0;
  for (uint64_t n = 0; n < 1000; ++n) {
    std::mt19937_64 rng(5000 + n);
    const NamedScheme& ns = all[n % all.size()];
    SCOPED_TRACE(ns.label + ", case " + std::to_string(n));
    Case cs = random_case(rng, static_cast<int>(n % 7), static_cast<int>(n % 3), n % 4 == 0 ? 5.0 : 1.0);
    InverseDepthInitOptions o = options_for(ns.scheme);
    o.rho_initial = rho0[n % 5];
    o.sigma_rho = sigma_rho[n % 3];
    const int k = 1 + static_cast<int>(n % 4);
    std::vector<NewFeature> f = random_features(rng, cam, k, 1);
    if (n % 10 == 3) f[0].pixel = Eigen::Vector2d(-0.5, -0.5);  // the corners, most distorted
    if (n % 10 == 7) f[0].pixel = Eigen::Vector2d(cam.width() - 0.5, cam.height() - 0.5);
    Index added = 0;
    if (n % 5 == 2) {
      // Start from a semidefinite factor: a batch just added, no predict since.
      const std::vector<NewFeature> before = random_features(rng, cam, 2, 100);
      ASSERT_TRUE(add_inverse_depth_features_srukf(cam, o, before, &cs.state, &cs.S).ok);
      added = 2;
    }
    FilterState st_sr = cs.state, st_ukf = cs.state, st_ekf = cs.state;
    MatrixXd S_sr = cs.S, P_ukf = gram(cs.S), S_ukf = cs.S, P_ekf = P_ukf;
    const FeatureStatus a = add_inverse_depth_features_srukf(cam, o, f, &st_sr, &S_sr);
    const FeatureStatus b = add_inverse_depth_features_ukf(cam, o, f, &st_ukf, &P_ukf, &S_ukf);
    const FeatureStatus e = add_inverse_depth_features_ekf(cam, o, f, &st_ekf, &P_ekf);
    ASSERT_TRUE(a.ok) << a.what;
    ASSERT_TRUE(b.ok) << b.what;
    ASSERT_TRUE(e.ok) << e.what;
    Index zero_rows = 0;
    EXPECT_TRUE(is_canonical(S_sr, &zero_rows));
    EXPECT_EQ(zero_rows, 3 * (k + added));
    worst_pair = std::max(worst_pair, rel(S_ukf, S_sr));
    EXPECT_LT(rel(S_ukf, S_sr), 1e-9);
    if (n % 10 == 0) {
      const Moments expected = oracle(cam, o, f, cs);
      worst_oracle = std::max(worst_oracle, scaled_diff(gram(S_sr), expected.P));
      EXPECT_LT(scaled_diff(gram(S_sr), expected.P), 1e-10);
    }
  }
  std::printf("1000 random initialisations: max rel |S_ukf − S_srukf| %.2e, max scaled |SᵀS − oracle| %.2e\n",
              worst_pair, worst_oracle);
}

// The unscented transform depends on which square root it moves along, beyond second order:
// after one feature the camera rows of the factor are re-triangularised with the feature's
// angles in front of them, so the next feature's sigma points differ from the batch's. Batch
// and one-at-a-time therefore agree in mean and covariance up to O(σ⁴), not exactly.
TEST(Initialisation, BatchAgreesWithOneAtATimeUpToFourthOrder) {
  const PinholeRadTanCamera& cam = distorted_camera();
  std::mt19937_64 rng(31);
  const Case base = random_case(rng, 4, 1, 1.0);
  const std::vector<NewFeature> f = random_features(rng, cam, 3, 1);
  const Index c = base.state.layout.camera_offset();
  const auto difference = [&](const Case& cs, const InverseDepthInitOptions& o, double* mean_diff) {
    FilterState batch = cs.state, seq = cs.state;
    MatrixXd P_b = gram(cs.S), S_b = cs.S, P_s = P_b, S_s = cs.S;
    EXPECT_TRUE(add_inverse_depth_features_ukf(cam, o, f, &batch, &P_b, &S_b).ok);
    for (const NewFeature& one : f) EXPECT_TRUE(add_inverse_depth_features_ukf(cam, o, {one}, &seq, &P_s, &S_s).ok);
    *mean_diff = (batch.x - seq.x).norm() / batch.x.norm();
    return scaled_diff(P_s, P_b);
  };
  for (const char* name : {"paper", "central", "cubature"}) {
    InverseDepthInitOptions o = options_for(parse_sigma_scheme(name));
    std::vector<double> d, m;
    for (const double s : {1.0, 0.1}) {
      Case cs = base;
      cs.S *= s;
      o.sigma_pixel_px = s;
      m.push_back(0.0);
      d.push_back(difference(cs, o, &m.back()));
      std::printf("%s: batch vs one at a time at scale %.0e: covariance %.2e (scaled), mean %.2e (relative)\n", name,
                  s, d.back(), m.back());
    }
    EXPECT_LT(d[1], 0.03 * d[0]);   // relative to σ²: O(σ²)
    EXPECT_LT(m[1], 3e-3 * m[0]);   // O(σ⁴)
  }
  // With no rotation uncertainty the features share nothing uncertain and the camera rows have
  // no δφ to mix in; then the central form (no W0 term, whose −d dᵀ would couple independent
  // outputs) is the same either way.
  Case cs = base;
  cs.S.middleRows<3>(c + kCamRot).setZero();
  cs.S.middleCols<3>(c + kCamRot).setZero();
  double m = 0.0;
  EXPECT_LT(difference(cs, options_for(parse_sigma_scheme("central")), &m), 1e-12);
  EXPECT_LT(m, 1e-14);
}

// θ is singular where the ray is the map's vertical (cos φ = 0). There the paper's negative W0
// can make the angles' covariance indefinite: both unscented forms refuse it, in the same way,
// so the lockstep recovery of docs/algorithm.md §6 (redo in the central form) applies, and the
// central form, semidefinite by construction, goes through.
TEST(Initialisation, NearTheVerticalThePaperWeightsFailInBothFormsAndTheCentralFormDoesNot) {
  const PinholeRadTanCamera& cam = distorted_camera();
  Case cs;
  MapEntry e;
  e.id = 1;
  cs.state.layout.entries.push_back(e);
  const Index N = cs.state.layout.state_dim(), c = cs.state.layout.camera_offset();
  cs.state.x = VectorXd::LinSpaced(N, 0.1, 1.0);
  cs.state.x.segment<3>(c + kCamRot).setZero();
  cs.state.R_E = SO3::exp(Eigen::Vector3d(M_PI / 2, 0.0, 0.0)).matrix();  // optical axis along the map's −y
  cs.S = 0.05 * MatrixXd::Identity(N, N);
  cs.S.diagonal().segment<3>(c + kCamRot).setConstant(0.01);
  const std::vector<NewFeature> f = {{7, cam.normalized_to_pixel(Eigen::Vector2d(std::tan(1e-3), 0.0))}};  // 0.06° off
  for (const char* name : {"paper", "central"}) {
    SCOPED_TRACE(name);
    const InverseDepthInitOptions o = options_for(parse_sigma_scheme(name));
    FilterState st_sr = cs.state, st_ukf = cs.state, st_ekf = cs.state;
    MatrixXd S_sr = cs.S, P = gram(cs.S), S_ukf = cs.S, P_ekf = P;
    const FeatureStatus a = add_inverse_depth_features_srukf(cam, o, f, &st_sr, &S_sr);
    const FeatureStatus b = add_inverse_depth_features_ukf(cam, o, f, &st_ukf, &P, &S_ukf);
    const FeatureStatus ekf = add_inverse_depth_features_ekf(cam, o, f, &st_ekf, &P_ekf);
    ASSERT_TRUE(ekf.ok);
    if (std::string(name) == "paper") {
      EXPECT_EQ(a.code, FeatureStatus::Code::downdate_failed);
      EXPECT_EQ(b.code, FeatureStatus::Code::not_semidefinite);
      EXPECT_TRUE(S_sr == cs.S && st_sr.x == cs.state.x && P == gram(cs.S));
    } else {
      ASSERT_TRUE(a.ok && b.ok);
      EXPECT_LT(rel(S_ukf, S_sr), 1e-10);
      std::printf("0.06° from the vertical: σθ unscented %.2f rad, EKF %.2f rad\n", std::sqrt(P(c, c)),
                  std::sqrt(P_ekf(c, c)));
    }
  }
}

TEST(Initialisation, FailuresAreReportedAndLeaveTheStateUntouched) {
  const PinholeRadTanCamera& cam = distorted_camera();
  std::mt19937_64 rng(41);
  const Case cs = random_case(rng, 3, 1, 1.0);
  const InverseDepthInitOptions o = options_for(parse_sigma_scheme("paper"));
  std::vector<NewFeature> f = random_features(rng, cam, 2, 1);
  f[1].pixel.x() = std::nan("");
  FilterState st = cs.state;
  MatrixXd S = cs.S, P = gram(cs.S), P_ekf = P;
  for (const FeatureStatus& s : {add_inverse_depth_features_srukf(cam, o, f, &st, &S),
                                 add_inverse_depth_features_ukf(cam, o, f, &st, &P, &S),
                                 add_inverse_depth_features_ekf(cam, o, f, &st, &P_ekf)}) {
    EXPECT_FALSE(s.ok);
    EXPECT_EQ(s.code, FeatureStatus::Code::not_unprojectable);
    EXPECT_EQ(s.failed_index, 1);
  }
  f = random_features(rng, cam, 1, cs.state.layout.entries[0].id);  // an id already in use
  EXPECT_EQ(add_inverse_depth_features_srukf(cam, o, f, &st, &S).code, FeatureStatus::Code::bad_input);
  EXPECT_TRUE(st.x == cs.state.x && S == cs.S && P == gram(cs.S) && P_ekf == P);
  EXPECT_EQ(st.layout.entries.size(), cs.state.layout.entries.size());
}

// ---------------------------------------------------------------------------------------------
// Deletion

// A factor with XYZ and inverse-depth entries and a batch of three just added: zero rows at
// T_FO,2, T_FO,3 and r, the hardest case for keeping the result canonical.
Case case_with_new_batch(uint64_t seed) {
  std::mt19937_64 rng(seed);
  Case cs = random_case(rng, 4, 2, 1.0);
  const std::vector<NewFeature> f = random_features(rng, distorted_camera(), 3, 1);
  EXPECT_TRUE(add_inverse_depth_features_srukf(distorted_camera(), options_for(parse_sigma_scheme("paper")), f,
                                               &cs.state, &cs.S).ok);
  return cs;
}

TEST(Deletion, FactorFormIsTheMarginalAndKeepsIds) {
  const Case cs = case_with_new_batch(51);
  const std::vector<MapEntry>& entries = cs.state.layout.entries;  // 6 old, then ids 1, 2, 3
  const std::vector<std::vector<long>> deletions = {
      {entries.front().id}, {entries[2].id}, {entries.back().id}, {1}, {2}, {entries[1].id, 1, entries.back().id}};
  for (const std::vector<long>& ids : deletions) {
    SCOPED_TRACE("deleting " + std::to_string(ids.size()) + " from id " + std::to_string(ids[0]));
    const MatrixXd P = gram(cs.S);
    std::vector<Index> keep;
    std::vector<long> kept_ids;
    for (const MapEntry& e : entries) {
      if (std::find(ids.begin(), ids.end(), e.id) != ids.end()) continue;
      kept_ids.push_back(e.id);
      for (Index q = 0; q < entry_dim(e.kind); ++q) keep.push_back(e.offset + q);
    }
    for (Index q = 0; q < kCameraDim; ++q) keep.push_back(cs.state.layout.camera_offset() + q);
    const MatrixXd P_marginal = P(keep, keep);
    const VectorXd x_marginal = cs.state.x(keep);

    FilterState st = cs.state, st_dense = cs.state;
    MatrixXd S = cs.S, P_dense = P;
    ASSERT_TRUE(delete_features_factor(ids, &st, &S).ok);
    ASSERT_TRUE(delete_features_dense(ids, &st_dense, &P_dense).ok);
    EXPECT_LT(rel(gram(S), P_marginal), 1e-13);
    EXPECT_LT(scaled_diff(gram(S), P_marginal), 1e-12);
    EXPECT_TRUE(P_dense == P_marginal);
    Index zero_rows = 0;
    EXPECT_TRUE(is_canonical(S, &zero_rows));
    MatrixXd S_chol;
    ASSERT_TRUE(cholesky_upper_semidefinite(P_marginal, &S_chol).ok);
    Index chol_zero_rows = 0;
    EXPECT_TRUE(is_canonical(S_chol, &chol_zero_rows));
    EXPECT_EQ(zero_rows, chol_zero_rows);
    EXPECT_LT(rel(S, S_chol), 1e-10);  // the unique canonical factor: what the UKF would get
    std::printf("delete %zu entries from id %ld: rel |SᵀS − P_marginal| %.2e, rel |S − chol(P_marginal)| %.2e\n",
                ids.size(), ids[0], rel(gram(S), P_marginal), rel(S, S_chol));
    for (const FilterState* s : {&st, &st_dense}) {
      EXPECT_TRUE(s->x == x_marginal);
      ASSERT_EQ(s->layout.entries.size(), kept_ids.size());
      Index offset = 0;
      for (size_t e = 0; e < kept_ids.size(); ++e) {
        EXPECT_EQ(s->layout.entries[e].id, kept_ids[e]);
        EXPECT_EQ(s->layout.entries[e].offset, offset);
        offset += entry_dim(s->layout.entries[e].kind);
      }
      EXPECT_EQ(s->layout.state_dim(), s->x.size());
    }
  }
}

TEST(Deletion, UnknownOrRepeatedIdsAreRefusedAndChangeNothing) {
  const Case cs = case_with_new_batch(52);
  for (const std::vector<long>& ids : {std::vector<long>{424242}, std::vector<long>{1, 2, 1}}) {
    FilterState st = cs.state;
    MatrixXd S = cs.S, P = gram(cs.S);
    const FeatureStatus a = delete_features_factor(ids, &st, &S), b = delete_features_dense(ids, &st, &P);
    EXPECT_FALSE(a.ok);
    EXPECT_FALSE(b.ok);
    EXPECT_EQ(a.code, FeatureStatus::Code::bad_input);
    EXPECT_TRUE(st.x == cs.state.x && S == cs.S && P == gram(cs.S));
  }
}

// Timing only, no assertion: the machine is shared. The SRUKF initialisation should grow
// like N·k² (plus an O(N²) copy), the UKF's like N³, deletion like d·(N − offset)².
TEST(Lifecycle, CostScaling) {
  // As the srslam binary runs (apps/main.cpp): no GEMM threads, large temporaries off mmap, so
  // that page faults of fresh allocations are not timed as the algorithm.
  configure_numeric_runtime();
  const PinholeRadTanCamera& cam = distorted_camera();
  using Clock = std::chrono::steady_clock;
  const auto ms = [](Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); };
  std::printf("   N   k  copy S   srukf init   ukf init   ekf init   delete first (factor)   delete last   [ms]\n");
  for (const int points : {30, 100, 130}) {
    for (const int k : {1, 4, 8}) {
      std::mt19937_64 rng(61);
      const Case cs = random_case(rng, points - points / 4, points / 4, 1.0);
      const std::vector<NewFeature> f = random_features(rng, cam, k, 1);
      const InverseDepthInitOptions o = options_for(parse_sigma_scheme("paper"));
      // The minimum of a few repetitions: first touches of fresh memory are not the algorithm.
      const auto best_of = [&](const auto& run) {
        double best = 1e300;
        for (int rep = 0; rep < 5; ++rep) {
          const auto t0 = Clock::now();
          run();
          best = std::min(best, ms(t0));
        }
        return best;
      };
      FilterState st_sr, st_ukf, st_ekf;
      MatrixXd S_sr, P_ukf, S_ukf, P_ekf;
      const MatrixXd P = gram(cs.S);
      const Index n = cs.state.x.size() + 6 * k;
      const double t_copy = best_of([&] {
        S_sr = MatrixXd::Zero(n, n);
        S_sr.topLeftCorner(cs.S.rows(), cs.S.cols()) = cs.S;
      });
      const double t_sr = best_of([&] {
        st_sr = cs.state, S_sr = cs.S;
        EXPECT_TRUE(add_inverse_depth_features_srukf(cam, o, f, &st_sr, &S_sr).ok);
      });
      const double t_ukf = best_of([&] {
        st_ukf = cs.state, P_ukf = P, S_ukf = cs.S;
        EXPECT_TRUE(add_inverse_depth_features_ukf(cam, o, f, &st_ukf, &P_ukf, &S_ukf).ok);
      });
      const double t_ekf = best_of([&] {
        st_ekf = cs.state, P_ekf = P;
        EXPECT_TRUE(add_inverse_depth_features_ekf(cam, o, f, &st_ekf, &P_ekf).ok);
      });
      FilterState a;
      MatrixXd Sa;
      const double t_first = best_of([&] {
        a = st_sr, Sa = S_sr;
        EXPECT_TRUE(delete_features_factor({a.layout.entries.front().id}, &a, &Sa).ok);
      });
      const double t_last = best_of([&] {
        a = st_sr, Sa = S_sr;
        EXPECT_TRUE(delete_features_factor({a.layout.entries.back().id}, &a, &Sa).ok);
      });
      std::printf("%4ld %3d %7.3f %12.3f %10.3f %10.3f %23.3f %13.3f\n", static_cast<long>(cs.state.x.size()), k,
                  t_copy, t_sr, t_ukf, t_ekf, t_first, t_last);
    }
  }
}

}  // namespace
}  // namespace lifecycle_test
}  // namespace srslam
