// Properties of the filters of local/ that the lockstep identity test (test_filter_identity)
// does not isolate, each against an oracle written here, independently of the code under test:
//   - the structured predict (docs/algorithm.md §3) against the dense sigma-point covariance and
//     the dense-QR filter, for every weight scheme;
//   - the additive-noise update against the paper's augmented-noise update (§4 item 2);
//   - EKF ≡ UKF ≡ SRUKF where the model is linear, and the EKF as the O(σ²) limit of the UKF;
#include <gtest/gtest.h>
#include <omp.h>

#include "tests/support/filter_test_scenes.hpp"

namespace srslam {
namespace {

using namespace filter_test;

// ---------------------------------------------------------------------------------------------
// 1. Structured predict ≡ dense sigma-point covariance ≡ dense-QR filter

TEST(StructuredPredict, EqualsDenseCovarianceAndDenseQrFactorForEveryScheme) {
  const Eigen::Index m = 20, c = 3 * m, N = c + kCameraDim;
  const PinholeRadTanCamera camera(synthetic_camera(true));
  for (const NamedScheme& ns : all_schemes()) {
    SCOPED_TRACE(ns.label);
    std::mt19937_64 rng(31);
    const Eigen::MatrixXd S0 = random_upper_factor(rng, column_scales(c, 0.2, 0.01, 0.01, 0.1, 0.2), 0.5);
    Scene sc = make_scene(rng, static_cast<size_t>(m), 2.0, 6.0, 0.0);
    sc.state.x.segment<3>(c + kCamAngVel) = Eigen::Vector3d(0.8, -1.2, 0.5);  // a fast turn
    MotionModelOptions mo;
    mo.sigma_acc_mps2 = 2.0;
    mo.sigma_alpha_radps2 = 3.0;
    const Eigen::Matrix<double, 6, 6> SQ = process_noise_covariance(mo, kDt).diagonal().cwiseSqrt().asDiagonal();
    const long La = static_cast<long>(N + kProcessNoiseDim);
    const SigmaWeights w = sigma_weights(ns.scheme, La);
    const Vector12d cam = sc.state.x.tail<12>();
    const Eigen::Matrix3d R_next = next_reference_rotation(sc.state.R_E, cam, kDt);
    const Eigen::MatrixXd C = augmented_camera_rows(S0, c, SQ);
    const PropagatedCameras pc = propagate_sigma_cameras(cam, C, w, sc.state.R_E, R_next, kDt);

    // The propagated cameras are the model applied to the augmented sigma points, bit for bit.
    for (Eigen::Index i = 0; i < La; i += 7) {
      const Eigen::Matrix<double, 18, 1> d = w.gamma * C.row(i).transpose();
      const Vector12d p = propagate_camera(cam + d.head<12>(), d.tail<6>(), sc.state.R_E, R_next, kDt);
      EXPECT_TRUE(bit_identical(p.transpose(), pc.plus.row(i))) << "row " << i;
    }

    // Oracle: the sigma-point covariance written out densely. Row i of the augmented factor
    // Sᵃ = blkdiag(S, S_Q) gives χ±i; only the camera moves, the map part is ±γ S_i,map.
    const Vector12d ref = w.about_central ? pc.center : pc.mean;
    Eigen::MatrixXd P_oracle = Eigen::MatrixXd::Zero(N, N);
    for (Eigen::Index i = 0; i < La; ++i)
      for (const double sign : {1.0, -1.0}) {
        Eigen::VectorXd dev = Eigen::VectorXd::Zero(N);
        if (i < N) dev.head(c) = sign * w.gamma * S0.row(i).head(c).transpose();
        dev.tail<12>() = (sign > 0 ? pc.plus.row(i) : pc.minus.row(i)).transpose() - ref;
        P_oracle += w.w_i * dev * dev.transpose();
      }
    const Vector12d e0 = pc.center - pc.mean;
    P_oracle.bottomRightCorner<12, 12>() += w.w_cov0 * e0 * e0.transpose();
    ASSERT_GT(min_eigenvalue_ratio(P_oracle), 0.0);
    const Eigen::MatrixXd S_oracle = Eigen::LLT<Eigen::MatrixXd>(P_oracle).matrixU();

    Eigen::MatrixXd S = S0;
    std::string why;
    ASSERT_TRUE(predict_structured(&S, pc, w, &why)) << why;
    const double cov_err = rel(S.transpose() * S, P_oracle);
    const double fac_err = rel(S, S_oracle);
    EXPECT_LE(cov_err, 1e-12);
    EXPECT_LE(fac_err, 1e-10);
    // The structure of §3, written, not computed: exact zeros and the untouched map block.
    EXPECT_EQ(max_abs(S.bottomLeftCorner(kCameraDim, c)), 0.0);
    EXPECT_TRUE(bit_identical(S.topLeftCorner(c, c), S0.topLeftCorner(c, c)));
    EXPECT_TRUE(S.diagonal().minCoeff() > 0.0);

    // The same through the filters: SrukfFilter (structured) against SrukfDenseFilter (dense QR)
    // and the UKF, initialised identically and predicted once.
    FilterOptions fo;
    fo.sigma_scheme = ns.scheme;
    fo.motion = mo;
    SrukfFilter srukf(camera, fo);
    SrukfDenseFilter dense(camera, fo);
    UkfFilter ukf(camera, fo);
    const Eigen::MatrixXd P0 = S0.transpose() * S0;
    for (Filter* f : std::initializer_list<Filter*>{&srukf, &dense, &ukf}) f->initialise(sc.state, P0);
    const Eigen::MatrixXd S_before = srukf.factor();
    for (Filter* f : std::initializer_list<Filter*>{&srukf, &dense, &ukf}) {
      const StepResult r = f->predict(kDt, StepForm::configured);
      EXPECT_TRUE(r.ok && !r.recovered) << f->name() << ": " << r.what;
    }
    const double filt_cov = rel(srukf.covariance(), dense.covariance());
    const double filt_fac = rel(srukf.factor(), dense.factor());
    const double ukf_cov = rel(ukf.covariance(), srukf.covariance());
    EXPECT_LE(filt_cov, 1e-12);
    EXPECT_LE(filt_fac, 1e-10);
    EXPECT_LE(ukf_cov, 1e-12);
    EXPECT_LE(rel(srukf.mean(), dense.mean()), 1e-15);
    EXPECT_EQ(max_abs(srukf.factor().bottomLeftCorner(kCameraDim, c)), 0.0);
    EXPECT_TRUE(bit_identical(srukf.factor().topLeftCorner(c, c), S_before.topLeftCorner(c, c)));
    std::printf("%-16s W0=%11.3f  structured vs oracle: cov %.2e factor %.2e | srukf vs dense: cov %.2e factor %.2e | "
                "ukf vs srukf cov %.2e\n",
                ns.label.c_str(), w.w_cov0, cov_err, fac_err, filt_cov, filt_fac, ukf_cov);
  }
}

// The sigma-point projections are the measurement model at every sigma point χ0, χ±i = x ± γ S_iᵀ:
// XYZ and inverse-depth entries and a known point, against predict_pixel evaluated here.
TEST(SigmaProjections, AreTheMeasurementModelAtEverySigmaPoint) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  std::mt19937_64 rng(35);
  const Scene xyz = make_scene(rng, 6, 2.0, 5.0, 0.02);
  // Entries 1 and 4 become inverse-depth points anchored near the camera.
  FilterState st;
  st.R_E = xyz.state.R_E;
  std::vector<double> values;
  const Eigen::Index c_xyz = xyz.state.layout.camera_offset();
  const Eigen::Vector3d r = xyz.state.x.segment<3>(c_xyz + kCamPos);
  for (size_t k = 0; k < 6; ++k) {
    MapEntry e;
    e.id = static_cast<long>(k);
    e.offset = st.layout.map_dim();
    e.kind = (k == 1 || k == 4) ? MapEntryKind::inverse_depth : MapEntryKind::xyz;
    st.layout.entries.push_back(e);
    const Eigen::Vector3d X = xyz.state.x.segment<3>(3 * static_cast<Eigen::Index>(k));
    if (e.kind == MapEntryKind::xyz) {
      values.insert(values.end(), {X.x(), X.y(), X.z()});
    } else {
      const Eigen::Vector3d anchor = r + random_vector(rng, 0.05), d = X - anchor;
      values.insert(values.end(), {std::atan2(d.x(), d.z()), std::atan2(-d.y(), std::hypot(d.x(), d.z())),
                                   1.0 / d.norm(), anchor.x(), anchor.y(), anchor.z()});
    }
  }
  for (Eigen::Index i = 0; i < kCameraDim; ++i) values.push_back(xyz.state.x(c_xyz + i));
  st.x = Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
  const Eigen::Index N = st.layout.state_dim(), c = st.layout.camera_offset();
  ASSERT_EQ(N, st.x.size());
  Eigen::VectorXd scales = column_scales(c, 0.03, 0.01, 0.01, 0.1, 0.1);
  for (const size_t k : {size_t(1), size_t(4)}) {  // angles, inverse depth, anchor
    const Eigen::Index o = st.layout.entries[k].offset;
    scales.segment<2>(o).setConstant(0.01);
    scales(o + 2) = 0.03;
    scales.segment<3>(o + 3).setConstant(0.01);
  }
  const Eigen::MatrixXd S = random_upper_factor(rng, scales, 0.5);
  std::vector<MeasurementTarget> targets = targets_of(all_of(6));
  MeasurementTarget known;
  known.kind = MeasurementTarget::Kind::known_point;
  known.known_point = xyz.truth[3] + Eigen::Vector3d(0.1, -0.05, 0.2);
  targets.push_back(known);
  const double gamma = std::sqrt(3.0);
  const SigmaProjections p = project_sigma_points(camera, st, S, gamma, targets);
  const auto model = [&](const Eigen::VectorXd& x) {
    Eigen::VectorXd out(2 * static_cast<Eigen::Index>(targets.size()));
    const CameraPose pose{x.segment<3>(c + kCamPos), x.segment<3>(c + kCamRot)};
    for (size_t t = 0; t < targets.size(); ++t) {
      Eigen::Vector2d uv;
      bool ok;
      if (targets[t].kind == MeasurementTarget::Kind::known_point) {
        ok = predict_pixel(camera, st.R_E, pose, MapEntryKind::xyz, targets[t].known_point.data(), &uv);
      } else {
        const MapEntry& e = st.layout.entries[targets[t].entry];
        ok = predict_pixel(camera, st.R_E, pose, e.kind, x.data() + e.offset, &uv);
      }
      EXPECT_TRUE(ok);
      out.segment<2>(2 * static_cast<Eigen::Index>(t)) = uv;
    }
    return out;
  };
  double worst = 0;
  worst = std::max(worst, max_abs(p.center - model(st.x)));
  for (Eigen::Index i = 0; i < N; ++i) {
    worst = std::max(worst, max_abs(p.plus.row(i).transpose() - model(st.x + gamma * S.row(i).transpose())));
    worst = std::max(worst, max_abs(p.minus.row(i).transpose() - model(st.x - gamma * S.row(i).transpose())));
  }
  for (const bool b : p.predictable) EXPECT_TRUE(b);
  EXPECT_LE(worst, 1e-10);  // pixels of ~300: a few ulps
  std::printf("sigma projections vs predict_pixel at every sigma point: max |Δ| %.2e px\n", worst);
}

// ---------------------------------------------------------------------------------------------
// 2. With the paper's weights, additive noise ≡ augmenting the state with the noise (§4 item 2)

TEST(AdditiveNoise, PaperWeightsEqualTheAugmentedNoiseUpdate) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  const double sigma_px = 0.8;
  for (const uint64_t seed : {41u, 42u, 43u}) {
    SCOPED_TRACE(seed);
    std::mt19937_64 rng(seed);
    Scene sc = make_scene(rng, 8, 2.0, 5.0, 0.05);
    const Eigen::Index c = sc.state.layout.camera_offset();
    const Eigen::MatrixXd S0 = random_upper_factor(rng, column_scales(c, 0.05, 0.01, 0.005, 0.1, 0.1), 0.5);
    const std::vector<size_t> entries = {1, 3, 4, 6};
    const Eigen::VectorXd z = measure(camera, sc, entries, sigma_px, rng);

    FilterOptions fo;
    fo.sigma_scheme = parse_sigma_scheme("paper");
    fo.sigma_pixel_px = sigma_px;
    SrukfFilter srukf(camera, fo);
    UkfFilter ukf(camera, fo);
    srukf.initialise(sc.state, S0.transpose() * S0);
    ukf.initialise(sc.state, S0.transpose() * S0);
    // The oracle uses the filter's own factor: sigma points depend on the square root chosen.
    const Eigen::MatrixXd S = srukf.factor();
    const Eigen::MatrixXd P_prior = S.transpose() * S;
    const Posterior o = augmented_update_oracle(camera, sc.state, S, entries, z, sigma_px);

    for (Filter* f : std::initializer_list<Filter*>{&srukf, &ukf}) {
      SCOPED_TRACE(f->name());
      const PredictedMeasurements pm = f->predict_measurements(targets_of(entries));
      for (size_t k = 0; k < entries.size(); ++k) {
        ASSERT_TRUE(pm.predictable[k]);
        const Eigen::Index i = 2 * static_cast<Eigen::Index>(k);
        // Same ȳ and the same 2×2 blocks of P_yy (the search regions).
        EXPECT_LE((pm.mean.segment<2>(i) - o.y_mean.segment<2>(i)).norm(), 1e-12 * o.y_mean.segment<2>(i).norm());
        EXPECT_LE(rel(pm.innovation_covariance[k], o.Pyy.block<2, 2>(i, i)), 1e-11);
      }
      const StepResult r = f->update(all_of(entries.size()), z, StepForm::configured);
      ASSERT_TRUE(r.ok && !r.recovered) << r.what;
      const double mean_change = rel(f->mean() - sc.state.x, o.x - sc.state.x);
      const double cov = rel(f->covariance(), o.P);
      const double cov_change = rel(P_prior - f->covariance(), P_prior - o.P);
      std::printf("seed %lu %-6s vs augmented oracle: mean change %.2e, covariance %.2e, covariance change %.2e\n",
                  static_cast<unsigned long>(seed), f->name().c_str(), mean_change, cov, cov_change);
      EXPECT_LE(rel(f->mean(), o.x), 1e-12);
      EXPECT_LE(mean_change, 1e-9);
      EXPECT_LE(cov, 1e-9);
      EXPECT_LE(cov_change, 1e-9);
    }
  }
}

// Eight features seen from a camera with a correlated prior, four of them measured at 0.8 px.
struct FourMeasured {
  Scene scene;
  Eigen::MatrixXd S0;
  std::vector<size_t> entries = {1, 3, 4, 6};
  Eigen::VectorXd z;
};
FourMeasured four_measured(const PinholeRadTanCamera& camera, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  FourMeasured m;
  m.scene = make_scene(rng, 8, 2.0, 5.0, 0.05);
  const Eigen::Index c = m.scene.state.layout.camera_offset();
  m.S0 = random_upper_factor(rng, column_scales(c, 0.05, 0.01, 0.005, 0.1, 0.1), 0.5);
  m.z = measure(camera, m.scene, m.entries, 0.8, rng);
  return m;
}

// The counter-check that the identity above is not vacuous: with weights that depend on L
// (cubature, W_i = 1/(2L)), augmenting is a different filter (§4 item 2).
TEST(AdditiveNoise, CubatureWeightsDifferFromTheAugmentedForm) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  const FourMeasured m = four_measured(camera, 44);
  const Scene& sc = m.scene;
  const Eigen::MatrixXd& S0 = m.S0;
  const std::vector<size_t>& entries = m.entries;
  const Eigen::VectorXd& z = m.z;
  FilterOptions fo;
  fo.sigma_scheme = parse_sigma_scheme("cubature");
  fo.sigma_pixel_px = 0.8;
  SrukfFilter srukf(camera, fo);
  srukf.initialise(sc.state, S0.transpose() * S0);
  const Posterior o = augmented_update_oracle(camera, sc.state, srukf.factor(), entries, z, 0.8);
  srukf.predict_measurements(targets_of(entries));
  ASSERT_TRUE(srukf.update(all_of(entries.size()), z, StepForm::configured).ok);
  EXPECT_GT(rel(srukf.covariance(), o.P), 1e-7);
}

// Predicted measurements belong to the state they were predicted from: after an update (or a
// motion step) a second update without predicting again is refused, in every filter, and the
// state is left as it was; predicting again makes it possible.
TEST(PredictedMeasurements, AnUpdateNeedsAPredictionOfTheCurrentState) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  for (const std::string name : {"ekf", "ukf", "srukf_dense", "srukf"}) {
    const FourMeasured m = four_measured(camera, 45);
    const std::vector<size_t>& entries = m.entries;
    const Eigen::VectorXd& z = m.z;
    FilterOptions fo;
    fo.sigma_pixel_px = 0.8;
    const std::unique_ptr<Filter> f = make_filter(name, camera, fo);
    f->initialise(m.scene.state, m.S0.transpose() * m.S0);
    f->predict_measurements(targets_of(entries));
    ASSERT_TRUE(f->update(all_of(entries.size()), z, StepForm::configured).ok) << name;
    const Eigen::VectorXd after = f->mean();
    const StepResult again = f->update(all_of(entries.size()), z, StepForm::configured);
    EXPECT_FALSE(again.ok) << name;
    EXPECT_NE(again.what.find("not predicted"), std::string::npos) << name << ": " << again.what;
    EXPECT_EQ(f->mean(), after) << name;
    f->predict_measurements(targets_of(entries));
    ASSERT_TRUE(f->predict(1.0 / 30.0).ok) << name;
    EXPECT_FALSE(f->update(all_of(entries.size()), z, StepForm::configured).ok) << name << ": after the motion step";
    f->predict_measurements(targets_of(entries));
    EXPECT_TRUE(f->update(all_of(entries.size()), z, StepForm::configured).ok) << name;
  }
}

// ---------------------------------------------------------------------------------------------
// 3. Linear models: EKF ≡ UKF ≡ SRUKF

// The linear-model oracle. With no rotational uncertainty (the δφ and ω rows and columns of P
// zero) and no angular noise (σ_α = 0), every sigma point carries the same δφ and ω bit for
// bit, so R = R_E Exp(δφ) and Exp(ω δt) are constants and the motion model
//   r' = r + R (v + n_v/2) δt,  v' = v + n_v,  (δφ', ω') fixed
// is affine in the random variables (r, v, n_v) and the map. An unscented transform is exact
// for affine maps, as is the EKF's F P Fᵀ + G Q Gᵀ, so all four filters must agree to rounding
// over any number of steps (ω ≠ 0 here: the rotation moves, deterministically).
TEST(LinearModel, PredictsAgreeAcrossEkfUkfAndSrukf) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  for (const char* scheme : {"paper", "central", "cubature"}) {
    SCOPED_TRACE(scheme);
    std::mt19937_64 rng(51);
    const Eigen::Index m = 20, c = 3 * m, N = c + kCameraDim;
    Scene sc = make_scene(rng, static_cast<size_t>(m), 2.0, 6.0, 0.0);
    sc.state.x.segment<3>(c + kCamAngVel) = Eigen::Vector3d(0.3, -0.6, 0.2);
    Eigen::MatrixXd S0 = random_upper_factor(rng, column_scales(c, 0.2, 0.01, 0.01, 0.1, 0.2), 0.5);
    Eigen::MatrixXd P0 = S0.transpose() * S0;
    for (const Eigen::Index k : {c + kCamRot, c + kCamAngVel})
      for (Eigen::Index j = k; j < k + 3; ++j) {
        P0.row(j).setZero();
        P0.col(j).setZero();
      }
    FilterOptions fo;
    fo.sigma_scheme = parse_sigma_scheme(scheme);
    fo.motion.sigma_acc_mps2 = 1.5;
    fo.motion.sigma_alpha_radps2 = 0.0;
    EkfFilter ekf(camera, fo);
    UkfFilter ukf(camera, fo);
    SrukfDenseFilter dense(camera, fo);
    SrukfFilter srukf(camera, fo);
    const std::vector<Filter*> filters = {&ekf, &ukf, &dense, &srukf};
    for (Filter* f : filters) f->initialise(sc.state, P0);
    double worst_mean = 0, worst_cov = 0;
    for (int step = 0; step < 10; ++step) {
      for (Filter* f : filters) {
        const StepResult r = f->predict(kDt, StepForm::automatic);
        EXPECT_TRUE(r.ok) << f->name() << " step " << step << ": " << r.what;
        // The δφ and ω rows of the factor are exactly zero; with the paper's W0 < 0 the W0
        // downdate meets them, and fails on any non-zero e0 there (downdate_rank1's contract).
        // It found the rounding of the propagated mean (fixed in propagate_sigma_cameras).
        EXPECT_FALSE(r.recovered) << f->name() << " step " << step << ": " << r.what;
      }
      for (Filter* f : std::initializer_list<Filter*>{&ukf, &dense, &srukf}) {
        worst_mean = std::max(worst_mean, rel(f->mean(), ekf.mean()));
        worst_cov = std::max(worst_cov, rel(f->covariance(), ekf.covariance()));
        EXPECT_LE(rel(f->mean(), ekf.mean()), 1e-12) << f->name() << " step " << step;
        EXPECT_LE(rel(f->covariance(), ekf.covariance()), 1e-12) << f->name() << " step " << step;
      }
    }
    // The rotation really moved and the position covariance really grew.
    EXPECT_GT((ekf.state().R_E - sc.state.R_E).norm(), 0.05);
    EXPECT_GT(ekf.covariance()(c, c), 1.2 * P0(c, c));
    std::printf("linear predict, %-8s over 10 steps: max rel mean %.2e, max rel cov %.2e (N = %ld); recoveries "
                "ukf %ld srukf_dense %ld srukf %ld\n",
                scheme, worst_mean, worst_cov, static_cast<long>(N), ukf.recoveries(), dense.recoveries(),
                srukf.recoveries());
  }
}

// The EKF is the UKF's small-uncertainty limit: both use the same h, and the unscented
// transform differs from the linearisation by terms of relative order σ²·|h''|/|h'|. Scaling
// the prior by s (and the pixel variance with it, so the update keeps its weight) must shrink
// the relative difference of their covariance changes ∝ s: a wrong Jacobian would leave an
// O(1) difference at every scale, a wrong sigma-point set an O(1) or O(√s) one.
TEST(LinearModel, EkfIsTheSmallUncertaintyLimitOfTheUkfUpdate) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  std::mt19937_64 rng(52);
  Scene sc = make_scene(rng, 8, 1.5, 4.0, 0.0);
  const Eigen::Index c = sc.state.layout.camera_offset();
  const Eigen::MatrixXd S0 = random_upper_factor(rng, column_scales(c, 0.3, 0.05, 0.05, 0.1, 0.1), 0.5);
  const std::vector<size_t> entries = {0, 2, 5, 7};
  // The innovation is scaled with √s as well, so that the mean changes are comparable.
  Eigen::VectorXd offset(8);
  for (Eigen::Index i = 0; i < 8; ++i) offset(i) = (i % 2 ? 3.0 : -2.0) + 0.5 * static_cast<double>(i);
  const double sigma0_px = 4.0;
  std::vector<double> scales = {1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8}, cov_diff, mean_diff, innovation_diff;
  for (const double s : scales) {
    FilterOptions fo;
    fo.sigma_scheme = parse_sigma_scheme("paper");
    fo.sigma_pixel_px = sigma0_px * std::sqrt(s);
    EkfFilter ekf(camera, fo);
    UkfFilter ukf(camera, fo);
    const Eigen::MatrixXd P0 = s * (S0.transpose() * S0);
    ekf.initialise(sc.state, P0);
    ukf.initialise(sc.state, P0);
    const PredictedMeasurements pe = ekf.predict_measurements(targets_of(entries));
    const PredictedMeasurements pu = ukf.predict_measurements(targets_of(entries));
    Eigen::VectorXd z(8);
    for (size_t k = 0; k < entries.size(); ++k) ASSERT_TRUE(pe.predictable[k] && pu.predictable[k]) << s;
    z = pe.mean + std::sqrt(s) * offset;
    ASSERT_TRUE(ekf.update(all_of(4), z, StepForm::configured).ok);
    const StepResult r = ukf.update(all_of(4), z, StepForm::configured);
    ASSERT_TRUE(r.ok && !r.recovered) << r.what;
    cov_diff.push_back(rel(P0 - ukf.covariance(), P0 - ekf.covariance()));
    mean_diff.push_back(rel(ukf.mean() - sc.state.x, ekf.mean() - sc.state.x));
    // The EKF's innovation covariance, from the pose and feature blocks of P alone, is the
    // UKF's in the same limit (to the same order in s).
    for (size_t k = 0; k < entries.size(); ++k)
      innovation_diff.push_back(rel(pu.innovation_covariance[k], pe.innovation_covariance[k]));
    std::printf("scale %.0e: rel diff of covariance change %.3e, of mean change %.3e\n", s, cov_diff.back(),
                mean_diff.back());
  }
  // Linear convergence in s: each factor 10 in s is a factor ~10 in the difference, and over
  // the two decades 1e-6 → 1e-8 (and 1e-2 → 1e-4) the ratio is 100 within ±50 %. Rounding
  // (~1e-14 relative here) is still far below the 1.6e-10 left at s = 1e-8.
  for (size_t i = 0; i + 1 < scales.size(); ++i) {
    const double ratio = cov_diff[i] / cov_diff[i + 1];
    EXPECT_GT(ratio, 5.0) << "between " << scales[i] << " and " << scales[i + 1];
    EXPECT_LT(ratio, 20.0) << "between " << scales[i] << " and " << scales[i + 1];
  }
  ASSERT_EQ(innovation_diff.size(), 4 * scales.size());
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_LT(innovation_diff[k], 0.05) << "target " << k << " at s = 1e-2";
    EXPECT_LT(innovation_diff[innovation_diff.size() - 4 + k], 1e-6) << "target " << k << " at s = 1e-8";
  }
  const size_t n = scales.size();
  ASSERT_EQ(scales[n - 3], 1e-6);
  for (const size_t i : {size_t(0), n - 3}) {
    const double two_decades = cov_diff[i] / cov_diff[i + 2];
    EXPECT_GT(two_decades, 50.0) << scales[i];
    EXPECT_LT(two_decades, 150.0) << scales[i];
  }
  // The mean change's difference comes from ȳ_UKF − h(x̄) = O(s) against an innovation of O(√s):
  // relative O(√s), a factor ~10 per two decades.
  for (const size_t i : {size_t(0), n - 3}) {
    const double two_decades = mean_diff[i] / mean_diff[i + 2];
    EXPECT_GT(two_decades, 5.0) << scales[i];
    EXPECT_LT(two_decades, 20.0) << scales[i];
  }
  EXPECT_LT(cov_diff.back(), 1e-9);
}

}  // namespace
}  // namespace srslam
