#pragma once
// Scenes, random factors and weight schemes shared by the filter property tests
// (test_filter_properties, test_filter_recovery).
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
#include "local/filter/ekf.hpp"
#include "local/models/measurement_model.hpp"
#include "local/sqrt/rank_m_downdate.hpp"
#include "local/sqrt/rank_one_update.hpp"
#include "local/filter/srukf.hpp"
#include "local/filter/srukf_dense.hpp"
#include "local/filter/ukf.hpp"
#include "local/filter/unscented_core.hpp"

namespace srslam {
namespace filter_test {

constexpr double kDt = 1.0 / 30.0;

// Plain loops, not Eigen reductions (GCC 12 false -Wmaybe-uninitialized in AVX-512 kernels).
inline double frob(const Eigen::MatrixXd& a) {
  double s = 0.0;
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i) s += a(i, j) * a(i, j);
  return std::sqrt(s);
}
inline double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return frob(a - b) / frob(b); }
inline double max_abs(const Eigen::MatrixXd& a) {
  double m = 0.0;
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i) m = std::max(m, std::abs(a(i, j)));
  return m;
}
inline bool bit_identical(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i)
      if (!(a(i, j) == b(i, j))) return false;
  return true;
}
inline double min_eigenvalue_ratio(const Eigen::MatrixXd& P) {  // λ_min / λ_max
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (P + P.transpose()), Eigen::EigenvaluesOnly);
  return es.eigenvalues()(0) / es.eigenvalues()(es.eigenvalues().size() - 1);
}

inline Eigen::Vector3d random_vector(std::mt19937_64& rng, double scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  return scale * Eigen::Vector3d(u(rng), u(rng), u(rng));
}
inline Eigen::Matrix3d random_rotation(std::mt19937_64& rng) { return SO3::exp(random_vector(rng, 1.5)).matrix(); }

// Per-state standard deviations: map entries, then r, δφ, v, ω.
inline Eigen::VectorXd column_scales(Eigen::Index map_dim, double map_sigma, double pos, double rot, double vel, double angvel) {
  Eigen::VectorXd s(map_dim + kCameraDim);
  s.head(map_dim).setConstant(map_sigma);
  const double cam[4] = {pos, rot, vel, angvel};
  for (int b = 0; b < 4; ++b) s.segment<3>(map_dim + 3 * b).setConstant(cam[b]);
  return s;
}

// A random upper factor with positive diagonal, column j at scale s_j: S = U·diag(s), U unit-ish
// upper with correlating off-diagonal entries. SᵀS has standard deviations of order s.
inline Eigen::MatrixXd random_upper_factor(std::mt19937_64& rng, const Eigen::VectorXd& s, double correlation) {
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

inline Scene make_scene(std::mt19937_64& rng, size_t points, double depth_lo, double depth_hi, double mean_offset_m) {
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
inline Eigen::VectorXd measure(const PinholeRadTanCamera& camera, const Scene& sc, const std::vector<size_t>& entries,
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

inline std::vector<MeasurementTarget> targets_of(const std::vector<size_t>& entries) {
  std::vector<MeasurementTarget> t;
  for (size_t e : entries) {
    MeasurementTarget m;
    m.entry = e;
    t.push_back(m);
  }
  return t;
}

inline std::vector<size_t> all_of(size_t n) {
  std::vector<size_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = i;
  return v;
}

struct NamedScheme {
  std::string label;
  SigmaScheme scheme;
};
inline std::vector<NamedScheme> all_schemes() {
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

struct Posterior {
  Eigen::VectorXd x;
  Eigen::MatrixXd P;
  Eigen::VectorXd y_mean;
  Eigen::MatrixXd Pyy;
};

// The paper's form, written densely: x_a = [x; 0_M], S_a = blkdiag(S, σI), 2(N+M)+1 sigma points
// with the paper's weights for dimension N+M, ζ = h(x) + noise part, then the plain Kalman update.
inline Posterior augmented_update_oracle(const PinholeRadTanCamera& camera, const FilterState& st, const Eigen::MatrixXd& S,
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

}  // namespace filter_test
}  // namespace srslam
