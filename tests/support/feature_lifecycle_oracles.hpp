#pragma once
// Oracles and random cases of test_feature_lifecycle, written independently of the code under
// test: the extension function g of docs/algorithm.md §5 in the final state order and the plain
// dense unscented transform through it.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "common/so3.hpp"
#include "datasets/synthetic_world.hpp"
#include "local/filter/feature_deletion.hpp"
#include "local/filter/feature_initialisation.hpp"
#include "local/filter/unscented_core.hpp"
#include "local/sqrt/upper_factor.hpp"

namespace srslam {
namespace lifecycle_test {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// Plain loops, not Eigen reductions (GCC 12 false -Wmaybe-uninitialized in AVX-512 kernels).
inline double frob(const MatrixXd& a) {
  double s = 0.0;
  for (Index j = 0; j < a.cols(); ++j)
    for (Index i = 0; i < a.rows(); ++i) s += a(i, j) * a(i, j);
  return std::sqrt(s);
}
inline double rel(const MatrixXd& a, const MatrixXd& b) { return frob(a - b) / frob(b); }
// Every entry against its own scale √(P_ii P_jj): the angle blocks are 1e-5 of the ρ block,
// so a normwise figure would not see them.
inline double scaled_diff(const MatrixXd& a, const MatrixXd& b) {
  double worst = 0.0;
  for (Index j = 0; j < b.cols(); ++j)
    for (Index i = 0; i < b.rows(); ++i) {
      const double d = std::abs(a(i, j) - b(i, j)), s = std::sqrt(std::abs(b(i, i) * b(j, j)));
      worst = std::max(worst, d == 0.0 ? 0.0 : d / std::max(s, 1e-300));
    }
  return worst;
}
inline MatrixXd gram(const MatrixXd& S) { return S.transpose() * S; }

// Upper, and every pivot either clearly positive or exactly zero in an exactly zero row: a
// rounding-sized pivot heading a row of O(1) entries is the non-canonical root of §5.
inline bool is_canonical(const MatrixXd& S, Index* zero_rows) {
  *zero_rows = 0;
  double largest = 0.0;
  for (Index i = 0; i < S.rows(); ++i) largest = std::max(largest, S(i, i));
  for (Index i = 0; i < S.rows(); ++i) {
    for (Index j = 0; j < i; ++j)
      if (S(i, j) != 0.0) return false;
    if (S(i, i) < 0.0 || (S(i, i) > 0.0 && S(i, i) <= kZeroPivotRelTol * largest)) return false;
    if (S(i, i) == 0.0) {
      ++*zero_rows;
      for (Index j = i; j < S.cols(); ++j)
        if (S(i, j) != 0.0) return false;
    }
  }
  return true;
}

struct NamedScheme {
  std::string label;
  SigmaScheme scheme;
};
inline std::vector<NamedScheme> schemes() {
  std::vector<NamedScheme> v;
  for (const char* name : {"paper", "central", "cubature"}) v.push_back({name, parse_sigma_scheme(name)});
  SigmaScheme s;
  s.kind = SigmaSchemeKind::scaled;
  s.alpha = 1.0, s.beta = 2.0;
  v.push_back({"scaled(1,2,0)", s});  // W0 cov term +2: an update
  s.alpha = 0.5;
  v.push_back({"scaled(.5,2,0)", s});  // W0 cov term −0.25: a downdate
  return v;
}

struct Case {
  FilterState state;
  MatrixXd S;
};

// xyz points and inverse-depth entries interleaved, a random camera anywhere, and a correlated
// upper factor with plausible per-state scales times `scale`.
inline Case random_case(std::mt19937_64& rng, int xyz, int inverse_depth, double scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.5, 1.5);
  Case cs;
  std::vector<double> sigma;
  std::vector<MapEntryKind> kinds(static_cast<size_t>(xyz), MapEntryKind::xyz);
  for (int t = 0; t < inverse_depth; ++t)
    kinds.insert(kinds.begin() + std::min<std::ptrdiff_t>(2 * t + 1, static_cast<std::ptrdiff_t>(kinds.size())),
                 MapEntryKind::inverse_depth);
  for (size_t e = 0; e < kinds.size(); ++e) {
    MapEntry entry;
    entry.id = 1000 + static_cast<long>(e);
    entry.kind = kinds[e];
    entry.offset = cs.state.layout.map_dim();
    cs.state.layout.entries.push_back(entry);
    if (entry.kind == MapEntryKind::xyz) sigma.insert(sigma.end(), {0.05, 0.05, 0.05});
    else sigma.insert(sigma.end(), {0.01, 0.01, 0.3, 0.01, 0.01, 0.01});
  }
  for (double s : {0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.1, 0.1, 0.1, 0.2, 0.2, 0.2}) sigma.push_back(s);
  const Index N = cs.state.layout.state_dim();
  cs.state.x.resize(N);
  for (Index i = 0; i < N; ++i) cs.state.x(i) = 3.0 * u(rng);
  for (const MapEntry& e : cs.state.layout.entries)
    if (e.kind == MapEntryKind::inverse_depth) cs.state.x(e.offset + 2) = pos(rng);
  const Index c = cs.state.layout.camera_offset();
  cs.state.x.segment<3>(c + kCamRot) *= 0.02;
  cs.state.R_E = SO3::exp(Eigen::Vector3d(u(rng), u(rng), u(rng)) * M_PI / std::sqrt(3.0)).matrix();
  std::normal_distribution<double> off(0.0, 0.5 / std::sqrt(static_cast<double>(N)));
  cs.S = MatrixXd::Zero(N, N);
  for (Index i = 0; i < N; ++i) {
    cs.S(i, i) = pos(rng) * sigma[static_cast<size_t>(i)] * scale;
    for (Index j = i + 1; j < N; ++j) cs.S(i, j) = off(rng) * sigma[static_cast<size_t>(j)] * scale;
  }
  return cs;
}

inline std::vector<NewFeature> random_features(std::mt19937_64& rng, const PinholeRadTanCamera& cam, int k, long first_id) {
  std::uniform_real_distribution<double> uu(-0.5, cam.width() - 0.5), vv(-0.5, cam.height() - 0.5);
  std::vector<NewFeature> f(static_cast<size_t>(k));
  for (int j = 0; j < k; ++j) f[static_cast<size_t>(j)] = {first_id + j, Eigen::Vector2d(uu(rng), vv(rng))};
  return f;
}

// g of docs/algorithm.md §5 on the extended vector z = [x; y(2k); ρ0(k)], straight into the final
// order [map | (θ, φ, ρ, T_FO)_j | camera].
inline VectorXd extension_function(const PinholeRadTanCamera& cam, const FilterState& st, Index k, const VectorXd& z) {
  const Index N = st.x.size(), c = st.layout.camera_offset();
  VectorXd out(N + 6 * k);
  out.head(c) = z.head(c);
  out.tail(kCameraDim) = z.segment(c, kCameraDim);
  const Eigen::Matrix3d R = st.R_E * SO3::exp(z.segment<3>(c + kCamRot)).matrix();
  for (Index j = 0; j < k; ++j) {
    const UndistortResult u = cam.unproject(z.segment<2>(N + 2 * j));
    EXPECT_TRUE(u.ok());
    const Eigen::Vector3d m = R * Eigen::Vector3d(u.normalized.x(), u.normalized.y(), 1.0);
    out(c + 6 * j) = std::atan2(m.x(), m.z());
    out(c + 6 * j + 1) = std::atan2(-m.y(), std::sqrt(m.x() * m.x() + m.z() * m.z()));
    out(c + 6 * j + 2) = z(N + 2 * k + j);
    out.segment<3>(c + 6 * j + 3) = z.segment<3>(c + kCamPos);
  }
  return out;
}

struct Extended {
  VectorXd z;
  MatrixXd S;  // blkdiag(S, σ_px I, σ_ρ I)
};
inline Extended extended_pdf(const InverseDepthInitOptions& o, const std::vector<NewFeature>& f, const Case& cs) {
  const Index N = cs.state.x.size(), k = static_cast<Index>(f.size());
  Extended e;
  e.z.resize(N + 3 * k);
  e.z.head(N) = cs.state.x;
  for (Index j = 0; j < k; ++j) {
    e.z.segment<2>(N + 2 * j) = f[static_cast<size_t>(j)].pixel;
    e.z(N + 2 * k + j) = o.rho_initial;
  }
  e.S = MatrixXd::Zero(N + 3 * k, N + 3 * k);
  e.S.topLeftCorner(N, N) = cs.S;
  e.S.diagonal().segment(N, 2 * k).setConstant(o.sigma_pixel_px);
  e.S.diagonal().tail(k).setConstant(o.sigma_rho);
  return e;
}

struct Moments {
  VectorXd mean;
  MatrixXd P;
};

// Mean and covariance of sigma-point images y0 (the centre) and ys (the ± pairs), summed as
// written in the books, with the weights of the scheme under test.
inline Moments weighted_moments(const SigmaWeights& w, const VectorXd& y0, const std::vector<VectorXd>& ys) {
  Moments m;
  m.mean = w.w_mean0 * y0;
  for (const VectorXd& y : ys) m.mean += w.w_i * y;
  const VectorXd ref = w.about_central ? y0 : m.mean;
  m.P = w.w_cov0 * (y0 - m.mean) * (y0 - m.mean).transpose();
  for (const VectorXd& y : ys) m.P += w.w_i * (y - ref) * (y - ref).transpose();
  return m;
}
// The plain unscented transform, every sigma point through g, sums as written in the books.
inline Moments oracle(const PinholeRadTanCamera& cam, const InverseDepthInitOptions& o, const std::vector<NewFeature>& f,
               const Case& cs) {
  const Index k = static_cast<Index>(f.size()), c = cs.state.layout.camera_offset();
  const Extended e = extended_pdf(o, f, cs);
  const SigmaWeights w = step_weights(o.sigma_scheme, static_cast<long>(e.z.size()), o.central_form);
  const VectorXd y0 = extension_function(cam, cs.state, k, e.z);
  std::vector<VectorXd> ys;
  for (Index i = 0; i < e.z.size(); ++i)
    for (double s : {1.0, -1.0}) {
      VectorXd y = extension_function(cam, cs.state, k, e.z + s * w.gamma * e.S.row(i).transpose());
      for (Index j = 0; j < k; ++j) y(c + 6 * j) = y0(c + 6 * j) + std::remainder(y(c + 6 * j) - y0(c + 6 * j), 2 * M_PI);
      ys.push_back(y);
    }
  return weighted_moments(w, y0, ys);
}

inline InverseDepthInitOptions options_for(const SigmaScheme& s) {
  InverseDepthInitOptions o;
  o.sigma_scheme = s;
  return o;
}

}  // namespace lifecycle_test
}  // namespace srslam
