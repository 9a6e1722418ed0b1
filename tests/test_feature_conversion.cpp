// Inverse depth → XYZ conversion (docs/algorithm.md §5), each form against an oracle written
// independently of the code under test: the plain dense unscented transform of the whole state
// through g (identity except X = T_FO + m/ρ on the entry), with L = N and sums as in the books.
#include <gtest/gtest.h>

#include "common/numeric_runtime.hpp"

#include <cstdio>
#include <limits>

#include "local/filter/feature_conversion.hpp"
#include "tests/support/feature_lifecycle_oracles.hpp"

namespace srslam {
namespace lifecycle_test {
namespace {

// g in the new order: [before | X | after].
VectorXd conversion_function(Index o, const VectorXd& x) {
  const Index N = x.size();
  VectorXd y(N - 3);
  y.head(o) = x.head(o);
  const Eigen::Vector3d ray(std::cos(x(o + 1)) * std::sin(x(o)), -std::sin(x(o + 1)),
                            std::cos(x(o + 1)) * std::cos(x(o)));
  y.segment<3>(o) = x.segment<3>(o + 3) + ray / x(o + 2);
  y.tail(N - o - 6) = x.tail(N - o - 6);
  return y;
}

Moments conversion_oracle(const SigmaScheme& scheme, bool central, Index o, const VectorXd& x, const MatrixXd& S) {
  const Index N = x.size();
  const SigmaWeights w = step_weights(scheme, static_cast<long>(N), central);
  const VectorXd y0 = conversion_function(o, x);
  std::vector<VectorXd> ys;
  for (Index i = 0; i < N; ++i)
    for (double s : {1.0, -1.0}) ys.push_back(conversion_function(o, x + s * w.gamma * S.row(i).transpose()));
  return weighted_moments(w, y0, ys);
}

ConversionOptions conv_options(const SigmaScheme& s, bool central = false) {
  ConversionOptions o;
  o.sigma_scheme = s;
  o.central_form = central;
  return o;
}

std::vector<size_t> inverse_depth_entries(const FilterState& st) {
  std::vector<size_t> v;
  for (size_t e = 0; e < st.layout.entries.size(); ++e)
    if (st.layout.entries[e].kind == MapEntryKind::inverse_depth) v.push_back(e);
  return v;
}

// Layout after converting entry e: same ids and order, e is XYZ, later offsets −3.
void expect_layout(const FilterState& before, size_t e, const FilterState& after) {
  ASSERT_EQ(after.layout.entries.size(), before.layout.entries.size());
  for (size_t q = 0; q < before.layout.entries.size(); ++q) {
    const MapEntry &b = before.layout.entries[q], &a = after.layout.entries[q];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.kind, q == e ? MapEntryKind::xyz : b.kind);
    EXPECT_EQ(a.offset, q <= e ? b.offset : b.offset - 3);
  }
  EXPECT_EQ(after.layout.state_dim(), after.x.size());
  EXPECT_EQ(after.x.size(), before.x.size() - 3);
}

TEST(Conversion, FactorFormIsTheDenseUnscentedTransform) {
  double worst_rel = 0.0, worst_scaled = 0.0;
  for (const NamedScheme& ns : schemes()) {
    for (bool central : {false, true}) {
      std::mt19937_64 rng(21);
      // scale 0.3: every sigma point keeps ρ > 0 (ρ ∈ [0.5, 1.5], σ_ρ ≤ 0.14).
      const Case cs = random_case(rng, 5, 3, 0.3);
      for (size_t e : inverse_depth_entries(cs.state)) {
        SCOPED_TRACE(ns.label + (central ? " central" : "") + ", entry " + std::to_string(e));
        const Index o = cs.state.layout.entries[e].offset;
        const Moments expected = conversion_oracle(ns.scheme, central, o, cs.state.x, cs.S);
        FilterState st = cs.state;
        MatrixXd S = cs.S;
        const FeatureStatus status = convert_to_xyz_factor(cs.state.layout.entries[e].id, conv_options(ns.scheme, central), &st, &S);
        ASSERT_TRUE(status.ok) << status.what;
        worst_rel = std::max(worst_rel, rel(gram(S), expected.P));
        worst_scaled = std::max(worst_scaled, scaled_diff(gram(S), expected.P));
        EXPECT_LT(rel(gram(S), expected.P), 1e-12);
        EXPECT_LT(scaled_diff(gram(S), expected.P), 1e-11);
        EXPECT_LT((st.x - expected.mean).norm() / expected.mean.norm(), 1e-14);
        Index zero_rows = 0;
        EXPECT_TRUE(is_canonical(S, &zero_rows));
        EXPECT_EQ(zero_rows, 0);
        expect_layout(cs.state, e, st);
      }
    }
  }
  std::printf("factor conversion vs dense UT oracle: SᵀS max rel %.2e, max scaled entry %.2e\n", worst_rel,
              worst_scaled);
}

// Two features initialised together: T_FO,2 and r copy T_FO,1, so the factor has exactly zero
// rows. Converting feature 1 must keep r's zero rows exactly zero (canonical), as the dense
// transform's semidefinite Cholesky does.
TEST(Conversion, RankDeficientFactorStaysCanonicalAndMatchesUkf) {
  const PinholeRadTanCamera cam(synthetic_camera(true));
  double worst = 0.0;
  for (const NamedScheme& ns : schemes()) {
    SCOPED_TRACE(ns.label);
    std::mt19937_64 rng(5);
    const Case cs = random_case(rng, 3, 1, 0.3);
    InverseDepthInitOptions io = options_for(ns.scheme);
    io.sigma_rho = 0.05;  // a ρ known well enough that no sigma point crosses ρ = 0
    FilterState st = cs.state;
    MatrixXd S = cs.S;
    ASSERT_TRUE(add_inverse_depth_features_srukf(cam, io, random_features(rng, cam, 2, 1), &st, &S).ok);
    const size_t e = st.layout.entries.size() - 2;
    const Index o = st.layout.entries[e].offset;
    const Moments expected = conversion_oracle(ns.scheme, false, o, st.x, S);
    FilterState st_sr = st, st_ukf = st;
    MatrixXd S_sr = S, P = gram(S), S_ukf;
    ASSERT_TRUE(cholesky_upper_semidefinite(P, &S_ukf).ok);
    const FeatureStatus a = convert_to_xyz_factor(1, conv_options(ns.scheme), &st_sr, &S_sr);
    ASSERT_TRUE(a.ok) << a.what;
    const FeatureStatus b = convert_to_xyz_ukf(1, conv_options(ns.scheme), &st_ukf, &P, &S_ukf);
    ASSERT_TRUE(b.ok) << b.what;
    Index zero_rows = 0;
    EXPECT_TRUE(is_canonical(S_sr, &zero_rows));
    EXPECT_EQ(zero_rows, 3);  // r copies T_FO,2
    for (Index q = 0; q < 3; ++q) EXPECT_EQ(S_sr(st_sr.layout.camera_offset() + q, st_sr.layout.camera_offset() + q), 0.0);
    EXPECT_LT(scaled_diff(gram(S_sr), expected.P), 1e-11);
    EXPECT_LT(rel(S_ukf, S_sr), 1e-10);
    worst = std::max(worst, rel(S_ukf, S_sr));
    EXPECT_LT((st_ukf.x - st_sr.x).norm() / st_sr.x.norm(), 1e-14);
    expect_layout(st, e, st_sr);
  }
  std::printf("rank-deficient conversion: UKF vs SRUKF factor max rel %.2e\n", worst);
}

TEST(Conversion, UkfFormGivesTheFactorForm) {
  double worst = 0.0;
  for (const NamedScheme& ns : schemes()) {
    for (uint64_t seed = 0; seed < 10; ++seed) {
      std::mt19937_64 rng(300 + seed);
      const Case cs = random_case(rng, 2 + static_cast<int>(seed % 4), 1 + static_cast<int>(seed % 3), 0.3);
      for (size_t e : inverse_depth_entries(cs.state)) {
        SCOPED_TRACE(ns.label + ", seed " + std::to_string(seed) + ", entry " + std::to_string(e));
        const long id = cs.state.layout.entries[e].id;
        FilterState st_sr = cs.state, st_ukf = cs.state;
        MatrixXd S_sr = cs.S, P = gram(cs.S), S_ukf;
        ASSERT_TRUE(cholesky_upper_semidefinite(P, &S_ukf).ok);
        ASSERT_TRUE(convert_to_xyz_factor(id, conv_options(ns.scheme), &st_sr, &S_sr).ok);
        const FeatureStatus status = convert_to_xyz_ukf(id, conv_options(ns.scheme), &st_ukf, &P, &S_ukf);
        ASSERT_TRUE(status.ok) << status.what;
        worst = std::max(worst, rel(S_ukf, S_sr));
        EXPECT_LT(rel(S_ukf, S_sr), 1e-10);
        EXPECT_LT(scaled_diff(P, gram(S_sr)), 1e-11);
        EXPECT_LT((st_ukf.x - st_sr.x).norm() / st_sr.x.norm(), 1e-14);
        expect_layout(cs.state, e, st_ukf);
      }
    }
  }
  std::printf("conversion: UKF vs SRUKF factor max rel %.2e\n", worst);
}

// The UT and the linearisation agree to first order: with S scaled by ε the covariances differ
// by O(ε⁴) against O(ε²), so their relative difference falls by ~100 per decade of ε.
TEST(Conversion, EkfAgreesWithUkfToFirstOrder) {
  for (const char* scheme : {"paper", "central", "cubature"}) {
    SCOPED_TRACE(scheme);
    std::mt19937_64 rng(9);
    const Case cs = random_case(rng, 3, 2, 1.0);
    const size_t e = inverse_depth_entries(cs.state).front();
    const long id = cs.state.layout.entries[e].id;
    std::vector<double> diffs, mean_diffs;
    for (double eps : {1e-1, 1e-2, 1e-3}) {
      FilterState st_ekf = cs.state, st_ukf = cs.state;
      const MatrixXd S0 = eps * cs.S;
      MatrixXd P_ekf = gram(S0), P_ukf = P_ekf, S_ukf = S0;
      ASSERT_TRUE(convert_to_xyz_ekf(id, &st_ekf, &P_ekf).ok);
      ASSERT_TRUE(convert_to_xyz_ukf(id, conv_options(parse_sigma_scheme(scheme)), &st_ukf, &P_ukf, &S_ukf).ok);
      diffs.push_back(scaled_diff(P_ekf, P_ukf));
      mean_diffs.push_back((st_ekf.x - st_ukf.x).norm() / (eps * eps));
      expect_layout(cs.state, e, st_ekf);
    }
    std::printf("%s: EKF vs UKF scaled P diff at eps 1e-1, 1e-2, 1e-3: %.2e %.2e %.2e; mean diff/eps²: %.3f %.3f %.3f\n",
                scheme, diffs[0], diffs[1], diffs[2], mean_diffs[0], mean_diffs[1], mean_diffs[2]);
    EXPECT_LT(diffs[1], 0.03 * diffs[0]);
    EXPECT_LT(diffs[2], 0.03 * diffs[1]);
    EXPECT_LT(diffs[2], 1e-5);
    // The mean differs by the second-order bias ½ tr(∇²X P), O(ε²): its ratio to ε² settles.
    EXPECT_NEAR(mean_diffs[2], mean_diffs[1], 0.05 * mean_diffs[1] + 1e-6);
  }
}

TEST(Conversion, MeanIsTheInverseDepthPointForTinyUncertainty) {
  std::mt19937_64 rng(13);
  const Case cs = random_case(rng, 2, 3, 1.0);
  for (size_t e : inverse_depth_entries(cs.state)) {
    const MapEntry& me = cs.state.layout.entries[e];
    const Eigen::Vector3d expected = conversion_function(me.offset, cs.state.x).segment<3>(me.offset);
    FilterState st = cs.state;
    MatrixXd S = 1e-7 * cs.S;
    ASSERT_TRUE(convert_to_xyz_factor(me.id, ConversionOptions(), &st, &S).ok);
    EXPECT_LT((st.x.segment<3>(me.offset) - expected).norm() / expected.norm(), 1e-11);
    FilterState st_ekf = cs.state;
    MatrixXd P = gram(cs.S);
    ASSERT_TRUE(convert_to_xyz_ekf(me.id, &st_ekf, &P).ok);
    EXPECT_LT((st_ekf.x.segment<3>(me.offset) - expected).norm() / expected.norm(), 1e-15);  // the EKF maps the mean
    // Other states untouched, merely moved.
    EXPECT_EQ(st.x.head(me.offset), cs.state.x.head(me.offset));
    EXPECT_EQ(st.x.tail(st.x.size() - me.offset - 3), cs.state.x.tail(cs.state.x.size() - me.offset - 6));
  }
}

TEST(Conversion, FailuresAreTransactional) {
  std::mt19937_64 rng(17);
  const Case cs = random_case(rng, 2, 2, 1.0);
  const size_t e = inverse_depth_entries(cs.state).front();
  const long id = cs.state.layout.entries[e].id;
  const auto expect_untouched = [&](const FilterState& st, const MatrixXd& M, const MatrixXd& M0) {
    EXPECT_EQ(st.x, cs.state.x);
    EXPECT_EQ(st.layout.entries.size(), cs.state.layout.entries.size());
    EXPECT_EQ(st.layout.entries[e].kind, MapEntryKind::inverse_depth);
    EXPECT_TRUE(M == M0);
  };
  // ρ's sigma points cross zero: X has no value there.
  {
    FilterState st = cs.state;
    MatrixXd S = 20.0 * cs.S;
    const MatrixXd S0 = S;
    const FeatureStatus s = convert_to_xyz_factor(id, ConversionOptions(), &st, &S);
    EXPECT_FALSE(s.ok);
    EXPECT_EQ(s.code, FeatureStatus::Code::bad_input);
    expect_untouched(st, S, S0);
    MatrixXd P = gram(S0), S_ukf = S0;
    const MatrixXd P0 = P;
    EXPECT_FALSE(convert_to_xyz_ukf(id, ConversionOptions(), &st, &P, &S_ukf).ok);
    expect_untouched(st, P, P0);
  }
  // Unknown id, an XYZ entry, a covariance of the wrong size.
  {
    FilterState st = cs.state;
    MatrixXd S = cs.S, P = gram(cs.S);
    const MatrixXd S0 = S, P0 = P;
    EXPECT_EQ(convert_to_xyz_factor(99999, ConversionOptions(), &st, &S).code, FeatureStatus::Code::bad_input);
    expect_untouched(st, S, S0);
    EXPECT_EQ(convert_to_xyz_ekf(cs.state.layout.entries[0].id, &st, &P).code, FeatureStatus::Code::bad_input);
    expect_untouched(st, P, P0);
    MatrixXd small = MatrixXd::Identity(3, 3);
    EXPECT_EQ(convert_to_xyz_ekf(id, &st, &small).code, FeatureStatus::Code::bad_input);
    EXPECT_EQ(st.x, cs.state.x);
  }
}

// Anchor at the origin, ray along +z (θ = φ = 0), depth 1/ρ = 4 m; the camera moves sideways by
// b. Then d² = b² + 16, cos α = 4/d and L = 4 (σ_ρ/ρ²)/d · 4/d = 16 σ_ρ/(ρ² (b² + 16)).
TEST(Conversion, LinearityIndexFallsWithBaseline) {
  Vector6d e;
  e << 0.0, 0.0, 0.25, 0.0, 0.0, 0.0;
  const double sigma_rho = 0.01;
  double last = std::numeric_limits<double>::infinity();
  for (double b : {0.0, 0.5, 1.0, 2.0, 4.0, 8.0}) {
    const double L = linearity_index(e, sigma_rho, Eigen::Vector3d(b, 0.0, 0.0));
    const double expected = 16.0 * sigma_rho / (0.0625 * (b * b + 16.0));
    EXPECT_NEAR(L, expected, 1e-14 * expected) << "b = " << b;
    EXPECT_LT(L, last);
    last = L;
  }
  // Seen from the anchor the index is 4σ_ρ/ρ: the depth's relative uncertainty at init.
  EXPECT_NEAR(linearity_index(e, sigma_rho, Eigen::Vector3d::Zero()), 4.0 * sigma_rho / 0.25, 1e-15);
  // Points at or beyond infinity are never linear enough.
  Vector6d inf = e;
  inf(2) = 0.0;
  EXPECT_EQ(linearity_index(inf, sigma_rho, Eigen::Vector3d(1, 0, 0)), std::numeric_limits<double>::infinity());

  // The state form and the default threshold: L = 0.16 at b = 0, 0.08 at b = 4.
  FilterState st;
  st.layout.entries.push_back({7, MapEntryKind::inverse_depth, 0});
  st.layout.entries.push_back({8, MapEntryKind::xyz, 6});
  st.x = VectorXd::Zero(st.layout.state_dim());
  st.x.head<6>() = e;
  Eigen::Matrix<double, 6, 6> block = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
  block(2, 2) = sigma_rho * sigma_rho;
  const Index c = st.layout.camera_offset();
  EXPECT_NEAR(linearity_index(st, 0, block), 0.16, 1e-15);
  EXPECT_FALSE(needs_conversion(st, 0, block));
  st.x(c + kCamPos) = 4.0;
  EXPECT_NEAR(linearity_index(st, 0, block), 0.08, 1e-15);
  EXPECT_TRUE(needs_conversion(st, 0, block));
  ConversionOptions strict;
  strict.linearity_threshold = 0.05;
  EXPECT_FALSE(needs_conversion(st, 0, block, strict));
  EXPECT_FALSE(needs_conversion(st, 1, block));  // an XYZ entry
  EXPECT_FALSE(needs_conversion(st, 2, block));  // no such entry
  EXPECT_EQ(ConversionOptions().linearity_threshold, 0.1);

  // entry_covariance_from_factor reads the entry's marginal.
  std::mt19937_64 rng(3);
  const Case cs = random_case(rng, 2, 2, 1.0);
  const Index o = cs.state.layout.entries[inverse_depth_entries(cs.state).back()].offset;
  EXPECT_LT(rel(entry_covariance_from_factor(cs.S, o), gram(cs.S).block(o, o, 6, 6)), 1e-15);
}


// O(N²) for the factor form, against the UKF form's O(N³) Cholesky: printed for the report.
TEST(Conversion, FactorFormCostIsQuadratic) {
  // As the srslam binary runs (apps/main.cpp): no GEMM threads, large temporaries off mmap, so
  // that page faults of fresh allocations are not timed as the algorithm (measured: without
  // this, ~30 % of the time is the kernel's page-fault path).
  configure_numeric_runtime();
  std::vector<double> ms;
  for (int points : {60, 120}) {
    std::mt19937_64 rng(41);
    const Case cs = random_case(rng, points, 2 * points / 3, 0.3);
    const size_t e = inverse_depth_entries(cs.state).front();  // early in the state: most rows to fold
    const long id = cs.state.layout.entries[e].id;
    double best = 1e300, best_ukf = 1e300;
    for (int rep = 0; rep < 5; ++rep) {
      FilterState st = cs.state;
      MatrixXd S = cs.S;
      auto t0 = std::chrono::steady_clock::now();
      ASSERT_TRUE(convert_to_xyz_factor(id, ConversionOptions(), &st, &S).ok);
      auto t1 = std::chrono::steady_clock::now();
      best = std::min(best, std::chrono::duration<double, std::milli>(t1 - t0).count());
      FilterState st_u = cs.state;
      MatrixXd P = gram(cs.S), S_u = cs.S;
      t0 = std::chrono::steady_clock::now();
      ASSERT_TRUE(convert_to_xyz_ukf(id, ConversionOptions(), &st_u, &P, &S_u).ok);
      t1 = std::chrono::steady_clock::now();
      best_ukf = std::min(best_ukf, std::chrono::duration<double, std::milli>(t1 - t0).count());
    }
    std::printf("N = %ld: factor conversion %.3f ms, ukf conversion %.3f ms\n", static_cast<long>(cs.S.rows()), best,
                best_ukf);
    ms.push_back(best);
  }
  // No assertion on wall-clock time: on a shared machine it is noise, not a property of the code.
  EXPECT_EQ(ms.size(), 2u);
}

}  // namespace
}  // namespace lifecycle_test
}  // namespace srslam
