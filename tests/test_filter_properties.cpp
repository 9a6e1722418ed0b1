// Properties of the filters of local/ that the lockstep identity test (test_filter_identity)
// does not isolate, each against an oracle written here, independently of the code under test:
//   - the structured predict (ALGORITHM.md §3) against the dense sigma-point covariance and
//     the dense-QR filter, for every weight scheme;
//   - the additive-noise update against the paper's augmented-noise update (§4 item 2);
//   - EKF ≡ UKF ≡ SRUKF where the model is linear, and the EKF as the O(σ²) limit of the UKF;
//   - a failing downdate is a reported, recovered event (§8), not a crash;
//   - results do not depend on the OpenMP thread count.
#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "apps/experiments/filter_experiment.hpp"
#include "common/so3.hpp"
#include "datasets/synthetic_world.hpp"
#include "local/ekf.hpp"
#include "local/measurement_model.hpp"
#include "local/rank_m_downdate.hpp"
#include "local/rank_one_update.hpp"
#include "local/srukf.hpp"
#include "local/srukf_dense.hpp"
#include "local/ukf.hpp"
#include "local/unscented_core.hpp"

namespace srslam {
namespace {

constexpr double kDt = 1.0 / 30.0;

// Plain loops, not Eigen reductions (GCC 12 false -Wmaybe-uninitialized in AVX-512 kernels).
double frob(const Eigen::MatrixXd& a) {
  double s = 0.0;
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i) s += a(i, j) * a(i, j);
  return std::sqrt(s);
}
double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return frob(a - b) / frob(b); }
double max_abs(const Eigen::MatrixXd& a) {
  double m = 0.0;
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i) m = std::max(m, std::abs(a(i, j)));
  return m;
}
bool bit_identical(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i)
      if (!(a(i, j) == b(i, j))) return false;
  return true;
}
double min_eigenvalue_ratio(const Eigen::MatrixXd& P) {  // λ_min / λ_max
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (P + P.transpose()), Eigen::EigenvaluesOnly);
  return es.eigenvalues()(0) / es.eigenvalues()(es.eigenvalues().size() - 1);
}

Eigen::Vector3d random_vector(std::mt19937_64& rng, double scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  return scale * Eigen::Vector3d(u(rng), u(rng), u(rng));
}
Eigen::Matrix3d random_rotation(std::mt19937_64& rng) { return SO3::exp(random_vector(rng, 1.5)).matrix(); }

// Per-state standard deviations: map entries, then r, δφ, v, ω.
Eigen::VectorXd column_scales(Eigen::Index map_dim, double map_sigma, double pos, double rot, double vel, double angvel) {
  Eigen::VectorXd s(map_dim + kCameraDim);
  s.head(map_dim).setConstant(map_sigma);
  const double cam[4] = {pos, rot, vel, angvel};
  for (int b = 0; b < 4; ++b) s.segment<3>(map_dim + 3 * b).setConstant(cam[b]);
  return s;
}

// A random upper factor with positive diagonal, column j at scale s_j: S = U·diag(s), U unit-ish
// upper with correlating off-diagonal entries. SᵀS has standard deviations of order s.
Eigen::MatrixXd random_upper_factor(std::mt19937_64& rng, const Eigen::VectorXd& s, double correlation) {
  const Eigen::Index n = s.size();
  std::uniform_real_distribution<double> diag(0.5, 1.5);
  std::normal_distribution<double> off(0.0, correlation / std::sqrt(static_cast<double>(n)));
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    S(i, i) = diag(rng) * s(i);
    for (Eigen::Index j = i + 1; j < n; ++j) S(i, j) = off(rng) * s(j);
  }
  return S;
}

// A state of `points` XYZ entries in front of a camera with pose (R_E Exp(δφ), r).
struct Scene {
  FilterState state;
  std::vector<Eigen::Vector3d> truth;  // the points the measurements come from
  Eigen::Index N() const { return state.layout.state_dim(); }
};

Scene make_scene(std::mt19937_64& rng, size_t points, double depth_lo, double depth_hi, double mean_offset_m) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), depth(depth_lo, depth_hi);
  std::normal_distribution<double> n(0.0, 1.0);
  Scene sc;
  for (size_t k = 0; k < points; ++k) {
    MapEntry e;
    e.id = static_cast<long>(k);
    e.offset = sc.state.layout.map_dim();
    sc.state.layout.entries.push_back(e);
  }
  sc.state.x.setZero(sc.state.layout.state_dim());
  sc.state.R_E = random_rotation(rng);
  Vector12d cam;
  cam.segment<3>(kCamPos) = random_vector(rng, 1.0);
  cam.segment<3>(kCamRot) = random_vector(rng, 0.05);
  cam.segment<3>(kCamVel) = random_vector(rng, 0.5);
  cam.segment<3>(kCamAngVel) = random_vector(rng, 0.5);
  sc.state.x.tail<12>() = cam;
  const Eigen::Matrix3d R = sc.state.R_E * SO3::exp(cam.segment<3>(kCamRot)).matrix();
  for (size_t k = 0; k < points; ++k) {
    const double z = depth(rng);
    const Eigen::Vector3d Xc(0.6 * u(rng) * z, 0.45 * u(rng) * z, z);
    sc.truth.push_back(R * Xc + cam.segment<3>(kCamPos));
    sc.state.x.segment<3>(3 * static_cast<Eigen::Index>(k)) =
        sc.truth.back() + mean_offset_m * Eigen::Vector3d(n(rng), n(rng), n(rng));
  }
  return sc;
}

// Pixels of the true points seen from the mean camera, plus noise.
Eigen::VectorXd measure(const PinholeRadTanCamera& camera, const Scene& sc, const std::vector<size_t>& entries,
                        double noise_px, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, noise_px);
  const Eigen::Index c = sc.state.layout.camera_offset();
  const CameraPose pose{sc.state.x.segment<3>(c + kCamPos), sc.state.x.segment<3>(c + kCamRot)};
  Eigen::VectorXd z(2 * static_cast<Eigen::Index>(entries.size()));
  for (size_t k = 0; k < entries.size(); ++k) {
    Eigen::Vector2d uv;
    EXPECT_TRUE(predict_pixel(camera, sc.state.R_E, pose, MapEntryKind::xyz, sc.truth[entries[k]].data(), &uv));
    z.segment<2>(2 * static_cast<Eigen::Index>(k)) = uv + Eigen::Vector2d(n(rng), n(rng));
  }
  return z;
}

std::vector<MeasurementTarget> targets_of(const std::vector<size_t>& entries) {
  std::vector<MeasurementTarget> t;
  for (size_t e : entries) {
    MeasurementTarget m;
    m.entry = e;
    t.push_back(m);
  }
  return t;
}

std::vector<size_t> all_of(size_t n) {
  std::vector<size_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = i;
  return v;
}

struct NamedScheme {
  std::string label;
  SigmaScheme scheme;
};
std::vector<NamedScheme> all_schemes() {
  std::vector<NamedScheme> v;
  for (const char* name : {"paper", "central", "cubature"}) v.push_back({name, parse_sigma_scheme(name)});
  // Every (α, β, κ) keeps √(2W_i)·γ = 1, which is all the structured predict needs. Scaled with
  // α = 1, β = 0, κ = 0 has λ = 0: W0 = 0, γ = √L, the cubature rule by another route (its
  // figures are cubature's to the last digit). β = 2 (the Gaussian prior's choice) makes the W0
  // covariance term +2, an update; α = 0.5 gives W0 = −0.25 and α = 1e-3 (the usual default)
  // W0 ≈ −1e6, downdates. All are valid at this step (a predict at 30 Hz is nearly linear).
  SigmaScheme s;
  s.kind = SigmaSchemeKind::scaled;
  s.alpha = 1.0, s.beta = 0.0, s.kappa = 0.0;
  v.push_back({"scaled(1,0,0)", s});
  s.beta = 2.0;
  v.push_back({"scaled(1,2,0)", s});
  s.alpha = 0.5;
  v.push_back({"scaled(.5,2,0)", s});
  s.alpha = 1e-3;
  v.push_back({"scaled(1e-3,2,0)", s});
  return v;
}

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

struct Posterior {
  Eigen::VectorXd x;
  Eigen::MatrixXd P;
  Eigen::VectorXd y_mean;
  Eigen::MatrixXd Pyy;
};

// The paper's form, written densely: x_a = [x; 0_M], S_a = blkdiag(S, σI), 2(N+M)+1 sigma points
// with the paper's weights for dimension N+M, ζ = h(x) + noise part, then the plain Kalman update.
Posterior augmented_update_oracle(const PinholeRadTanCamera& camera, const FilterState& st, const Eigen::MatrixXd& S,
                                  const std::vector<size_t>& entries, const Eigen::VectorXd& z, double sigma_px) {
  const Eigen::Index N = st.x.size(), M = z.size(), La = N + M, c = st.layout.camera_offset();
  Eigen::MatrixXd Sa = Eigen::MatrixXd::Zero(La, La);
  Sa.topLeftCorner(N, N) = S;
  Sa.bottomRightCorner(M, M) = sigma_px * Eigen::MatrixXd::Identity(M, M);
  const double gamma = std::sqrt(3.0), Wi = 1.0 / 6.0, W0 = 1.0 - static_cast<double>(La) / 3.0;
  const auto h = [&](const Eigen::VectorXd& xa) {
    Eigen::VectorXd zeta(M);
    const CameraPose pose{xa.segment<3>(c + kCamPos), xa.segment<3>(c + kCamRot)};
    for (size_t k = 0; k < entries.size(); ++k) {
      const Eigen::Index o = st.layout.entries[entries[k]].offset;
      Eigen::Vector2d uv;
      EXPECT_TRUE(predict_pixel(camera, st.R_E, pose, MapEntryKind::xyz, xa.data() + o, &uv));
      zeta.segment<2>(2 * static_cast<Eigen::Index>(k)) = uv;
    }
    return Eigen::VectorXd(zeta + xa.tail(M));
  };
  Eigen::VectorXd xa = Eigen::VectorXd::Zero(La);
  xa.head(N) = st.x;
  std::vector<Eigen::VectorXd> chi, zeta;
  std::vector<double> W;
  chi.push_back(xa);
  W.push_back(W0);
  for (Eigen::Index i = 0; i < La; ++i)
    for (const double s : {1.0, -1.0}) {
      chi.push_back(xa + s * gamma * Sa.row(i).transpose());
      W.push_back(Wi);
    }
  Eigen::VectorXd x_mean = Eigen::VectorXd::Zero(La), y_mean = Eigen::VectorXd::Zero(M);
  for (size_t j = 0; j < chi.size(); ++j) {
    zeta.push_back(h(chi[j]));
    x_mean += W[j] * chi[j];
    y_mean += W[j] * zeta[j];
  }
  Eigen::MatrixXd Pyy = Eigen::MatrixXd::Zero(M, M), Pxy = Eigen::MatrixXd::Zero(N, M),
                  Pxx = Eigen::MatrixXd::Zero(N, N);
  for (size_t j = 0; j < chi.size(); ++j) {
    const Eigen::VectorXd dx = (chi[j] - x_mean).head(N), dy = zeta[j] - y_mean;
    Pyy += W[j] * dy * dy.transpose();
    Pxy += W[j] * dx * dy.transpose();
    Pxx += W[j] * dx * dx.transpose();
  }
  const Eigen::MatrixXd K = Pyy.partialPivLu().solve(Pxy.transpose()).transpose();
  Posterior out;
  out.x = x_mean.head(N) + K * (z - y_mean);
  out.P = Pxx - K * Pyy * K.transpose();
  out.y_mean = y_mean;
  out.Pyy = Pyy;
  return out;
}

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

// The counter-check that the identity above is not vacuous: with weights that depend on L
// (cubature, W_i = 1/(2L)), augmenting is a different filter (§4 item 2).
TEST(AdditiveNoise, CubatureWeightsDifferFromTheAugmentedForm) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  std::mt19937_64 rng(44);
  Scene sc = make_scene(rng, 8, 2.0, 5.0, 0.05);
  const Eigen::Index c = sc.state.layout.camera_offset();
  const Eigen::MatrixXd S0 = random_upper_factor(rng, column_scales(c, 0.05, 0.01, 0.005, 0.1, 0.1), 0.5);
  const std::vector<size_t> entries = {1, 3, 4, 6};
  const Eigen::VectorXd z = measure(camera, sc, entries, 0.8, rng);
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
  std::vector<double> scales = {1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8}, cov_diff, mean_diff;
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

// ---------------------------------------------------------------------------------------------
// 4. A failing downdate is reported and recovered, not crashed (§8)

// First k whose leading (k+1)×(k+1) block of P is not positive definite, or −1.
Eigen::Index first_indefinite_leading_block(const Eigen::MatrixXd& P) {
  for (Eigen::Index k = 0; k < P.rows(); ++k) {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(P.topLeftCorner(k + 1, k + 1), Eigen::EigenvaluesOnly);
    if (!(es.eigenvalues()(0) > 0.0)) return k;
  }
  return -1;
}

TEST(DowndateFailure, FactorRoutinesReportTheFailingRow) {
  std::mt19937_64 rng(61);
  const Eigen::Index n = 14;
  const Eigen::MatrixXd S0 = random_upper_factor(rng, Eigen::VectorXd::Constant(n, 1.0), 0.7);
  const Eigen::MatrixXd P = S0.transpose() * S0;
  std::normal_distribution<double> g(0.0, 1.0);
  for (const Eigen::Index k : {Eigen::Index(0), Eigen::Index(5), Eigen::Index(13)}) {
    SCOPED_TRACE(k);
    // v = Sᵀu with ‖u_{0..j}‖ < 1 for j < k and ‖u_{0..k}‖ > 1: P − vvᵀ fails first at k.
    Eigen::VectorXd u = Eigen::VectorXd::Zero(n);
    for (Eigen::Index i = 0; i < k; ++i) u(i) = g(rng);
    if (k > 0) u.head(k) *= 0.6 / u.head(k).norm();
    u(k) = 1.1;
    for (Eigen::Index i = k + 1; i < n; ++i) u(i) = g(rng);
    const Eigen::VectorXd v = S0.transpose() * u;
    const Eigen::MatrixXd Pd = P - v * v.transpose();
    ASSERT_EQ(first_indefinite_leading_block(Pd), k);

    Eigen::MatrixXd S = S0;
    Eigen::VectorXd work = v;
    const FactorStatus s1 = downdate_rank1(S, work);
    EXPECT_FALSE(s1.ok);
    EXPECT_EQ(s1.failed_index, k);

    S = S0;
    work = v / 2.0;  // weight 4: the weight is applied once, as √4 on v
    const FactorStatus s2 = update_weighted_rank1(S, work, -4.0);
    EXPECT_FALSE(s2.ok);
    EXPECT_EQ(s2.failed_index, k);

    // The same downdate as U = SᵀA, A = u: blocked and sequential rank-M forms.
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, 3);
    A.col(0) = u;
    for (Eigen::Index i = 0; i < n; ++i) A(i, 1) = 0.05 * g(rng), A(i, 2) = 0.05 * g(rng);
    const Eigen::MatrixXd T = Eigen::MatrixXd::Identity(n, n) - A * A.transpose();
    const Eigen::Index expected = first_indefinite_leading_block(T);
    ASSERT_GE(expected, 0);
    S = S0;
    const FactorStatus s3 = downdate_rank_m_blocked(S, A, 4);
    EXPECT_FALSE(s3.ok);
    EXPECT_EQ(s3.failed_index, expected);
    EXPECT_TRUE(bit_identical(S, S0));  // documented: left untouched on failure
    S = S0;
    const FactorStatus s4 = downdate_rank_m_sequential(S, S0.transpose() * A);
    EXPECT_FALSE(s4.ok);
    EXPECT_GE(s4.failed_index, 0);
    EXPECT_LT(s4.failed_index, n);
  }
  // A downdate that just stays definite succeeds, and gives the right covariance.
  Eigen::VectorXd u = Eigen::VectorXd::Zero(n);
  for (Eigen::Index i = 0; i < n; ++i) u(i) = g(rng);
  u *= 0.99 / u.norm();
  Eigen::MatrixXd S = S0;
  Eigen::VectorXd v = S0.transpose() * u;
  const Eigen::MatrixXd Pd = P - v * v.transpose();
  ASSERT_TRUE(downdate_rank1(S, v).ok);
  EXPECT_LE(rel(S.transpose() * S, Pd), 1e-11);
}

// A map of 60 points at its first update, all measured with little pixel noise, and a depth
// uncertainty σ/z of 0.1–0.3: the paper's weights (W0 = 1 − N/3 = −63) give an innovation
// covariance or posterior that is indefinite (§2), so the SRUKF's downdate must fail and the
// step be redone in the central form. The parameters are searched deterministically.
struct FailureCase {
  double depth_ratio = 0, sigma_px = 0;
  size_t measured = 0;
};

TEST(DowndateFailure, FilterRecoversInTheCentralFormAndStaysInLockstep) {
  const PinholeRadTanCamera camera(synthetic_camera(false));
  const size_t points = 60;
  FailureCase found;
  bool have = false;
  std::string what;
  int tried = 0;
  const auto setup = [&](const FailureCase& fc, Scene* sc, Eigen::MatrixXd* P0, Eigen::VectorXd* z) {
    std::mt19937_64 rng(62);
    *sc = make_scene(rng, points, 3.0, 8.0, 0.0);
    const Eigen::Index c = sc->state.layout.camera_offset();
    *P0 = Eigen::MatrixXd::Zero(sc->N(), sc->N());
    for (size_t k = 0; k < points; ++k) {
      // The prior of a freshly initialised point: σ ∝ depth along every axis.
      const Eigen::Index o = 3 * static_cast<Eigen::Index>(k);
      const double depth = (sc->truth[k] - sc->state.x.segment<3>(c + kCamPos)).norm();
      P0->block<3, 3>(o, o) = std::pow(fc.depth_ratio * depth, 2) * Eigen::Matrix3d::Identity();
    }
    const double cam[4] = {1e-3, 1e-3, 0.05, 0.05};
    for (int b = 0; b < 4; ++b) P0->block<3, 3>(c + 3 * b, c + 3 * b) = cam[b] * cam[b] * Eigen::Matrix3d::Identity();
    *z = measure(camera, *sc, all_of(fc.measured), fc.sigma_px, rng);
  };
  for (const double ratio : {0.1, 0.2, 0.3}) {
    for (const double px : {1.0, 0.1, 0.01}) {
      for (const size_t measured : {size_t(10), size_t(30), size_t(60)}) {
        const FailureCase fc{ratio, px, measured};
        Scene sc;
        Eigen::MatrixXd P0;
        Eigen::VectorXd z;
        setup(fc, &sc, &P0, &z);
        FilterOptions fo;
        fo.sigma_scheme = parse_sigma_scheme("paper");
        fo.sigma_pixel_px = px;
        SrukfFilter f(camera, fo);
        f.initialise(sc.state, P0);
        const PredictedMeasurements pm = f.predict_measurements(targets_of(all_of(measured)));
        ++tried;
        if (std::count(pm.predictable.begin(), pm.predictable.end(), true) != static_cast<long>(measured)) continue;
        const StepResult r = f.update(all_of(measured), z, StepForm::automatic);
        if (r.recovered && r.ok) {
          found = fc;
          have = true;
          what = r.what;
          break;
        }
      }
      if (have) break;
    }
    if (have) break;
  }
  ASSERT_TRUE(have) << "no configuration made the paper-weight downdate fail (" << tried << " tried)";
  std::printf("downdate failure found after %d configurations: depth σ/z %.2f, σ_px %.2f, %zu of %zu points "
              "measured (N = %zu): %s\n",
              tried, found.depth_ratio, found.sigma_px, found.measured, points, 3 * points + 12, what.c_str());

  Scene sc;
  Eigen::MatrixXd P0;
  Eigen::VectorXd z;
  setup(found, &sc, &P0, &z);
  FilterOptions fo;
  fo.sigma_scheme = parse_sigma_scheme("paper");
  fo.sigma_pixel_px = found.sigma_px;
  SrukfFilter automatic(camera, fo), central(camera, fo);
  UkfFilter ukf(camera, fo), ukf_alone(camera, fo);
  for (Filter* f : std::initializer_list<Filter*>{&automatic, &central, &ukf, &ukf_alone}) {
    f->initialise(sc.state, P0);
    const PredictedMeasurements pm = f->predict_measurements(targets_of(all_of(found.measured)));
    ASSERT_EQ(std::count(pm.predictable.begin(), pm.predictable.end(), true), static_cast<long>(found.measured));
  }
  const std::vector<size_t> chosen = all_of(found.measured);
  // The failure is the paper's form, not the factor algebra: the dense augmented-noise update of
  // the oracle above (paper weights, equal to the additive form) gives an indefinite posterior.
  const Posterior paper = augmented_update_oracle(camera, sc.state, automatic.factor(), chosen, z, found.sigma_px);
  const double paper_eig_ratio = min_eigenvalue_ratio(paper.P);
  EXPECT_LT(paper_eig_ratio, -1e-9);
  const StepResult ra = automatic.update(chosen, z, StepForm::automatic);
  EXPECT_TRUE(ra.ok) << ra.what;
  EXPECT_TRUE(ra.recovered);
  EXPECT_EQ(automatic.recoveries(), 1);
  EXPECT_FALSE(ra.what.empty());
  // The recovery is the central form: the same as asking for it.
  const StepResult rc = central.update(chosen, z, StepForm::central);
  EXPECT_TRUE(rc.ok && rc.recovered) << rc.what;
  const double auto_vs_central_mean = rel(automatic.mean(), central.mean());
  const double auto_vs_central_cov = rel(automatic.covariance(), central.covariance());
  EXPECT_LE(auto_vs_central_mean, 1e-12);
  EXPECT_LE(auto_vs_central_cov, 1e-12);
  // Semidefinite by construction.
  const double eig_ratio = min_eigenvalue_ratio(automatic.covariance());
  EXPECT_GE(eig_ratio, -1e-12);
  // The UKF as a lockstep follower takes the central form directly and agrees.
  const StepResult ru = ukf.update(chosen, z, StepForm::central);
  EXPECT_TRUE(ru.ok) << ru.what;
  const double ukf_mean = rel(ukf.mean() - sc.state.x, automatic.mean() - sc.state.x);
  const double ukf_cov = rel(ukf.covariance(), automatic.covariance());
  EXPECT_LE(ukf_mean, 1e-9);
  EXPECT_LE(ukf_cov, 1e-9);
  // On its own (automatic), the UKF meets the same indefiniteness and recovers the same way.
  const StepResult rua = ukf_alone.update(chosen, z, StepForm::automatic);
  EXPECT_TRUE(rua.ok) << rua.what;
  std::printf("paper-form posterior (dense oracle) λmin/λmax %.2e\n", paper_eig_ratio);
  std::printf("recovered: auto vs central mean %.2e cov %.2e (bit-identical: %s), λmin/λmax %.2e, "
              "ukf follower vs srukf: mean change %.2e cov %.2e; ukf automatic recovered: %s (%s)\n",
              auto_vs_central_mean, auto_vs_central_cov,
              bit_identical(automatic.covariance(), central.covariance()) && bit_identical(automatic.mean(), central.mean())
                  ? "yes"
                  : "no",
              eig_ratio, ukf_mean, ukf_cov, rua.recovered ? "yes" : "no", rua.what.c_str());
}

// ---------------------------------------------------------------------------------------------
// 5. Determinism with threads

struct RunResult {
  std::vector<Eigen::VectorXd> means;
  std::vector<Eigen::MatrixXd> covariances;
};

RunResult short_run(int threads) {
  omp_set_num_threads(threads);
  SyntheticOptions so;
  so.frames = 40;
  so.seed = 7;
  const Dataset data = simulate_scenario("tumble", so);
  const PinholeRadTanCamera camera(data.calibration);
  XyzMapOptions mo;
  mo.feature_count = 30;
  const ExperimentStart start = build_xyz_start(data, mo);
  FilterOptions fo;
  fo.sigma_pixel_px = 0.5;
  fo.update_block_rows = 16;
  RunResult out;
  for (const char* name : {"srukf", "srukf_dense", "ukf"}) {
    std::unique_ptr<Filter> f = make_filter(name, camera, fo);
    f->initialise(start.state, start.covariance);
    LockstepRunner runner({f.get()});
    for (long k = 1; k < so.frames; ++k) {
      const double dt = data.groundtruth[k].timestamp_s - data.groundtruth[k - 1].timestamp_s;
      runner.step(dt, frame_measurements(data, k, start.state.layout, 12));
    }
    out.means.push_back(f->mean());
    out.covariances.push_back(f->covariance());
  }
  return out;
}

TEST(Determinism, ResultsDoNotDependOnTheThreadCount) {
  const int saved = omp_get_max_threads();
  const RunResult one = short_run(1), two = short_run(2), two_again = short_run(2);
  omp_set_num_threads(saved);
  for (size_t f = 0; f < one.means.size(); ++f) {
    SCOPED_TRACE(f);
    EXPECT_TRUE(bit_identical(two.means[f], two_again.means[f]));
    EXPECT_TRUE(bit_identical(two.covariances[f], two_again.covariances[f]));
    EXPECT_TRUE(bit_identical(one.means[f], two.means[f])) << "max diff " << max_abs(one.means[f] - two.means[f]);
    EXPECT_TRUE(bit_identical(one.covariances[f], two.covariances[f]))
        << "max diff " << max_abs(one.covariances[f] - two.covariances[f]);
  }
}

}  // namespace
}  // namespace srslam
