#include "local/filter/feature_initialisation.hpp"

#include <cmath>
#include <set>
#include <string>

#include <Eigen/LU>

#include "common/so3.hpp"
#include "local/sqrt/rank_one_update.hpp"
#include "local/filter/unscented_core.hpp"
#include "local/sqrt/upper_factor.hpp"

namespace srslam {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Code = FeatureStatus::Code;

InverseDepthInitOptions inverse_depth_init_options(const FilterOptions& filter) {
  InverseDepthInitOptions o;
  o.sigma_pixel_px = filter.sigma_pixel_px;
  o.sigma_scheme = filter.sigma_scheme;
  o.rho_initial = filter.initial_inverse_depth_per_m;
  o.sigma_rho = filter.sigma_inverse_depth_per_m;
  return o;
}

SigmaWeights initialisation_weights(const InverseDepthInitOptions& o, Index state_dim, size_t k) {
  return step_weights(o.sigma_scheme, static_cast<long>(state_dim + 3 * static_cast<Index>(k)), o.central_form);
}

Eigen::Vector2d ray_azimuth_elevation(const Eigen::Vector3d& m) {
  return Eigen::Vector2d(std::atan2(m.x(), m.z()), std::atan2(-m.y(), std::hypot(m.x(), m.z())));
}

namespace {

Index batch_size(const std::vector<NewFeature>& f) { return static_cast<Index>(f.size()); }

FeatureStatus check_input(const InverseDepthInitOptions& o, const std::vector<NewFeature>& features,
                          const FilterState& st, Index rows, Index cols) {
  const Index N = st.layout.state_dim();
  if (st.x.size() != N || rows != N || cols != N) {
    return FeatureStatus::failure(Code::bad_input, -1,
                                  "state of size " + std::to_string(st.x.size()) + ", layout " + std::to_string(N) +
                                      ", covariance " + std::to_string(rows) + "x" + std::to_string(cols));
  }
  if (!(o.sigma_pixel_px > 0) || !(o.sigma_rho > 0) || !std::isfinite(o.sigma_pixel_px) ||
      !std::isfinite(o.sigma_rho) || !std::isfinite(o.rho_initial)) {
    return FeatureStatus::failure(Code::bad_input, -1, "pixel and inverse-depth sigmas must be positive, ρ0 finite");
  }
  std::set<long> ids;
  for (const MapEntry& e : st.layout.entries) ids.insert(e.id);
  for (Index j = 0; j < batch_size(features); ++j) {
    const NewFeature& f = features[static_cast<size_t>(j)];
    if (!ids.insert(f.id).second)
      return FeatureStatus::failure(Code::bad_input, j, "feature id " + std::to_string(f.id) + " is already taken");
    if (!f.pixel.allFinite()) return FeatureStatus::failure(Code::not_unprojectable, j, "pixel is not finite");
    if (!std::isfinite(f.inverse_depth))
      return FeatureStatus::failure(Code::bad_input, j, "feature id " + std::to_string(f.id) + ": ρ0 is not finite");
  }
  return FeatureStatus::success();
}

// (x_n, y_n, 1): the undistorted ray through a pixel, in the camera frame.
bool pixel_ray(const PinholeRadTanCamera& camera, const Eigen::Vector2d& uv, Eigen::Vector3d* ray) {
  const UndistortResult u = camera.unproject(uv);
  if (!u.ok()) return false;
  *ray = Eigen::Vector3d(u.normalized.x(), u.normalized.y(), 1.0);
  return true;
}

// A feature's own ρ0 (NewFeature::inverse_depth) keeps the configured prior's shape σ_ρ/ρ0, so
// that the prior's 95 % region still reaches infinity.
double prior_rho(const InverseDepthInitOptions& o, const NewFeature& f) {
  return f.inverse_depth > 0.0 ? f.inverse_depth : o.rho_initial;
}
double prior_sigma_rho(const InverseDepthInitOptions& o, const NewFeature& f) {
  return f.inverse_depth > 0.0 && o.rho_initial > 0.0 ? o.sigma_rho * f.inverse_depth / o.rho_initial : o.sigma_rho;
}

FeatureStatus unprojectable(Index j, const Eigen::Vector2d& uv) {
  return FeatureStatus::failure(Code::not_unprojectable, j,
                                "no ray through pixel (" + std::to_string(uv.x()) + ", " + std::to_string(uv.y()) +
                                    ") or a sigma point of it");
}

// The non-linear part of g at every sigma point of [x; y; ρ0]: the 2k angles. A row of S moves
// only δφ (the pixel rays are shared), a pixel row moves one feature's ray, and the ρ0 rows move
// no angle, so they are not stored. Azimuths are unwrapped about the centre's: a ray near the
// ±π seam must not turn into a 2π deviation.
struct AngleSigmaPoints {
  VectorXd center;       // 2k, at χ0
  MatrixXd plus, minus;  // (N + 2k) × 2k
  VectorXd mean;         // Σ W over all 2L + 1 points
};

FeatureStatus angle_sigma_points(const PinholeRadTanCamera& camera, const InverseDepthInitOptions& o,
                                 const SigmaWeights& w, const std::vector<NewFeature>& features,
                                 const FilterState& st, const MatrixXd& S, AngleSigmaPoints* out) {
  const Index N = S.rows(), k = batch_size(features), c = st.layout.camera_offset();
  std::vector<Eigen::Vector3d> rays(features.size());
  for (Index j = 0; j < k; ++j)
    if (!pixel_ray(camera, features[static_cast<size_t>(j)].pixel, &rays[static_cast<size_t>(j)]))
      return unprojectable(j, features[static_cast<size_t>(j)].pixel);

  const Eigen::Vector3d dphi = st.x.segment<3>(c + kCamRot);
  const Eigen::Matrix3d R0 = st.R_E * SO3::exp(dphi).matrix();
  AngleSigmaPoints& a = *out;
  a.center.resize(2 * k);
  for (Index j = 0; j < k; ++j) a.center.segment<2>(2 * j) = ray_azimuth_elevation(R0 * rays[static_cast<size_t>(j)]);
  a.plus = a.center.transpose().replicate(N + 2 * k, 1);
  a.minus = a.plus;

  VectorXd angles(2 * k);
  for (Index i = 0; i < N; ++i) {
    const Eigen::Vector3d d = w.gamma * S.row(i).segment<3>(c + kCamRot).transpose();
    if (d.isZero(0.0)) continue;  // the centre, exactly
    for (int sign = -1; sign <= 1; sign += 2) {
      const Eigen::Matrix3d R = st.R_E * SO3::exp(dphi + sign * d).matrix();
      for (Index j = 0; j < k; ++j) angles.segment<2>(2 * j) = ray_azimuth_elevation(R * rays[static_cast<size_t>(j)]);
      (sign > 0 ? a.plus : a.minus).row(i) = angles.transpose();
    }
  }
  const double step = w.gamma * o.sigma_pixel_px;
  for (Index j = 0; j < k; ++j) {
    const Eigen::Vector2d& uv = features[static_cast<size_t>(j)].pixel;
    for (int q = 0; q < 2; ++q) {
      for (int sign = -1; sign <= 1; sign += 2) {
        Eigen::Vector2d moved = uv;
        moved(q) += sign * step;
        Eigen::Vector3d ray;
        if (!pixel_ray(camera, moved, &ray)) return unprojectable(j, uv);
        (sign > 0 ? a.plus : a.minus).block<1, 2>(N + 2 * j + q, 2 * j) = ray_azimuth_elevation(R0 * ray).transpose();
      }
    }
  }
  for (Index j = 0; j < k; ++j) {
    for (MatrixXd* m : {&a.plus, &a.minus}) {
      auto az = m->col(2 * j);
      for (Index i = 0; i < az.size(); ++i) az(i) = a.center(2 * j) + std::remainder(az(i) - a.center(2 * j), 2 * M_PI);
    }
  }
  // About the centre (W0 + 2L·Wi = 1): points that do not move an angle add exactly nothing.
  VectorXd sum = VectorXd::Zero(2 * k);
  for (Index i = 0; i < a.plus.rows(); ++i)
    sum += (a.plus.row(i) - a.center.transpose()).transpose() + (a.minus.row(i) - a.center.transpose()).transpose();
  a.mean = a.center + w.w_i * sum;
  return FeatureStatus::success();
}

// What the SRUKF form adds to the factor, in the pre-order [x | (θ, φ, ρ)_j | T_FO,j].
struct NewColumns {
  MatrixXd X;     // N × 6k: the old rows' entries in the new columns
  MatrixXd R;     // 6k × 6k: the new rows, the trailing 3k exactly zero
  VectorXd mean;  // 6k
};

FeatureStatus new_columns(const PinholeRadTanCamera& camera, const InverseDepthInitOptions& o,
                          const std::vector<NewFeature>& features, const FilterState& st, const MatrixXd& S,
                          NewColumns* out) {
  FeatureStatus status = check_input(o, features, st, S.rows(), S.cols());
  if (!status.ok) return status;
  const Index N = S.rows(), k = batch_size(features), c = st.layout.camera_offset();
  const SigmaWeights w = initialisation_weights(o, N, features.size());
  AngleSigmaPoints a;
  status = angle_sigma_points(camera, o, w, features, st, S, &a);
  if (!status.ok) return status;
  const VectorXd& ref = w.about_central ? a.center : a.mean;

  // Pairing each (+, −) sigma point and rotating by [1 1; 1 −1]/√2 (docs/algorithm.md §3): the
  // difference rows of the old rows carry S exactly (√(2Wi)·γ = 1), so only the new columns
  // are computed; everything else joins Y, whose QR is the new rows. T_FO = r is linear: its
  // columns are S's r columns in the old rows and exactly zero in Y.
  const double h = std::sqrt(0.5 * w.w_i);
  out->X = MatrixXd::Zero(N, 6 * k);
  for (Index j = 0; j < k; ++j) {
    out->X.middleCols<2>(3 * j) = h * (a.plus.block(0, 2 * j, N, 2) - a.minus.block(0, 2 * j, N, 2));
    out->X.middleCols<3>(3 * k + 3 * j) = S.middleCols<3>(c + kCamPos);
  }
  MatrixXd Y = MatrixXd::Zero(N + 6 * k, 3 * k);
  const auto put_angles = [&](Index row, const Eigen::RowVectorXd& v) {
    for (Index j = 0; j < k; ++j) Y.block<1, 2>(row, 3 * j) = v.segment<2>(2 * j);
  };
  const Eigen::RowVectorXd ref_row = ref.transpose();
  for (Index i = 0; i < N + 2 * k; ++i) {
    // Sum rows of every moved row; for the pixel rows also their difference rows.
    const Index sum_row = i < N ? i : i + 2 * k;
    put_angles(sum_row, h * (a.plus.row(i) + a.minus.row(i) - 2.0 * ref_row));
    if (i >= N) put_angles(i, h * (a.plus.row(i) - a.minus.row(i)));
  }
  const Eigen::RowVectorXd unmoved = (2.0 * h) * (a.center.transpose() - ref_row);
  for (Index j = 0; j < k; ++j) {
    Y(N + 4 * k + j, 3 * j + 2) = prior_sigma_rho(o, features[static_cast<size_t>(j)]);  // h·2γσ_ρ, written exactly
    put_angles(N + 5 * k + j, unmoved);
  }
  out->R = MatrixXd::Zero(6 * k, 6 * k);
  out->R.topLeftCorner(3 * k, 3 * k) = qr_upper_factor(Y);

  if (w.w_cov0 != 0.0) {
    // e0 = χ'0 − ȳ is zero in x, ρ and T_FO (linear there): only the angle rows change.
    VectorXd e0 = VectorXd::Zero(6 * k);
    for (Index j = 0; j < k; ++j) e0.segment<2>(3 * j) = a.center.segment<2>(2 * j) - a.mean.segment<2>(2 * j);
    e0 *= std::sqrt(std::abs(w.w_cov0));
    if (w.w_cov0 > 0.0) {
      update_rank1(out->R, e0);
    } else {
      // Higham's stopping rule: the trailing 3k rows are zero pivots and must stay zero.
      const FactorStatus fs = downdate_rank1_semidefinite(out->R, e0, 3 * k);
      if (!fs.ok)
        return FeatureStatus::failure(Code::downdate_failed, N + fs.failed_index,
                                      "W0 downdate failed at row " + std::to_string(N + fs.failed_index) +
                                          " of the extended factor");
    }
  }
  out->mean.resize(6 * k);
  for (Index j = 0; j < k; ++j) {
    out->mean.segment<2>(3 * j) = a.mean.segment<2>(2 * j);
    out->mean(3 * j + 2) = prior_rho(o, features[static_cast<size_t>(j)]);
    out->mean.segment<3>(3 * k + 3 * j) = st.x.segment<3>(c + kCamPos);
  }
  return FeatureStatus::success();
}

// Index maps into the final order [map | (θ, φ, ρ, T_FO)_1 … (θ, φ, ρ, T_FO)_k | camera].
Index final_of_state(Index i, Index c, Index k) { return i < c ? i : i + 6 * k; }
Index final_of_new(Index j, Index q, Index c) { return c + 6 * j + q; }  // q in [0, 6)

// The mean and layout with the new entries in front of the camera; pre is [(θ, φ, ρ)_j | T_FO,j].
void commit_state(const std::vector<NewFeature>& features, const VectorXd& pre, FilterState* st) {
  const Index N = st->x.size(), k = batch_size(features), c = st->layout.camera_offset();
  VectorXd x(N + 6 * k);
  x.head(c) = st->x.head(c);
  for (Index j = 0; j < k; ++j) {
    x.segment<3>(final_of_new(j, 0, c)) = pre.segment<3>(3 * j);
    x.segment<3>(final_of_new(j, 3, c)) = pre.segment<3>(3 * k + 3 * j);
  }
  x.tail(kCameraDim) = st->x.tail(kCameraDim);
  st->x = std::move(x);
  for (Index j = 0; j < k; ++j) {
    MapEntry e;
    e.id = features[static_cast<size_t>(j)].id;
    e.kind = MapEntryKind::inverse_depth;
    e.offset = final_of_new(j, 0, c);
    st->layout.entries.push_back(e);
  }
}

}  // namespace

FeatureStatus extend_factor_tfo_last(const PinholeRadTanCamera& camera, const InverseDepthInitOptions& options,
                                     const std::vector<NewFeature>& features, const FilterState& state,
                                     const MatrixXd& S, TfoLastExtension* out) {
  NewColumns nc;
  const FeatureStatus status = new_columns(camera, options, features, state, S, &nc);
  if (!status.ok) return status;
  const Index N = S.rows(), n = N + 6 * batch_size(features);
  out->factor = MatrixXd::Zero(n, n);
  out->factor.topLeftCorner(N, N) = S;
  out->factor.topRightCorner(N, n - N) = nc.X;
  out->factor.bottomRightCorner(n - N, n - N) = nc.R;
  out->mean.resize(n);
  out->mean << state.x, nc.mean;
  return status;
}

FeatureStatus add_inverse_depth_features_srukf(const PinholeRadTanCamera& camera,
                                               const InverseDepthInitOptions& options,
                                               const std::vector<NewFeature>& features, FilterState* state,
                                               MatrixXd* S_io) {
  if (features.empty()) return FeatureStatus::success();
  NewColumns nc;
  const FeatureStatus status = new_columns(camera, options, features, *state, *S_io, &nc);
  if (!status.ok) return status;
  const MatrixXd& S = *S_io;
  const Index N = S.rows(), k = batch_size(features), c = state->layout.camera_offset();
  const Index n = N + 6 * k, tail = 6 * k + kCameraDim;

  // The map rows keep their entries (only columns move) and stay triangular: their pivots are
  // in the map columns, which do not move. Every block of G is written below, so it is not
  // zeroed first: the O(N²) copy is most of this function's time at k ≤ 8.
  MatrixXd G(n, n);
  G.bottomLeftCorner(tail, c).setZero();
  G.topLeftCorner(c, c) = S.topLeftCorner(c, c);
  G.block(0, c + 6 * k, c, kCameraDim) = S.topRightCorner(c, kCameraDim);
  for (Index j = 0; j < k; ++j) {
    G.block(0, final_of_new(j, 0, c), c, 3) = nc.X.block(0, 3 * j, c, 3);
    G.block(0, final_of_new(j, 3, c), c, 3) = nc.X.block(0, 3 * k + 3 * j, c, 3);
  }
  // The camera rows and the non-zero new rows in the new column order are all that needs
  // re-triangularising. T_FO now precedes r, so the zero pivots move to T_FO,2…k and r; the
  // canonical QR makes those rows exactly zero.
  MatrixXd B = MatrixXd::Zero(kCameraDim + 3 * k, tail);
  B.topRightCorner(kCameraDim, kCameraDim) = S.bottomRightCorner(kCameraDim, kCameraDim);
  for (Index j = 0; j < k; ++j) {
    B.block(0, 6 * j, kCameraDim, 3) = nc.X.block(c, 3 * j, kCameraDim, 3);
    B.block(0, 6 * j + 3, kCameraDim, 3) = nc.X.block(c, 3 * k + 3 * j, kCameraDim, 3);
    B.block(kCameraDim, 6 * j, 3 * k, 3) = nc.R.block(0, 3 * j, 3 * k, 3);
  }
  G.bottomRightCorner(tail, tail) = qr_upper_factor(B);

  commit_state(features, nc.mean, state);
  *S_io = std::move(G);
  return status;
}

FeatureStatus add_inverse_depth_features_ukf(const PinholeRadTanCamera& camera, const InverseDepthInitOptions& o,
                                             const std::vector<NewFeature>& features, FilterState* state,
                                             MatrixXd* P_io, MatrixXd* S_io) {
  if (features.empty()) return FeatureStatus::success();
  FeatureStatus status = check_input(o, features, *state, S_io->rows(), S_io->cols());
  if (status.ok && (P_io->rows() != S_io->rows() || P_io->cols() != S_io->cols()))
    status = FeatureStatus::failure(Code::bad_input, -1, "P and S differ in size");
  if (!status.ok) return status;
  const MatrixXd& S = *S_io;
  const MatrixXd& P = *P_io;
  const Index N = S.rows(), k = batch_size(features), c = state->layout.camera_offset(), L = N + 3 * k;
  const SigmaWeights w = initialisation_weights(o, N, features.size());
  AngleSigmaPoints a;
  status = angle_sigma_points(camera, o, w, features, *state, S, &a);
  if (!status.ok) return status;
  const VectorXd& ref = w.about_central ? a.center : a.mean;

  // Deviations of (θ, φ, ρ)_j at all 2L sigma points; x's are ±γ S_i, and T_FO's are r's.
  MatrixXd Dp = MatrixXd::Zero(L, 3 * k), Dm = MatrixXd::Zero(L, 3 * k);
  for (Index j = 0; j < k; ++j) {
    Dp.block(0, 3 * j, N + 2 * k, 2) = a.plus.middleCols<2>(2 * j).rowwise() - ref.segment<2>(2 * j).transpose();
    Dm.block(0, 3 * j, N + 2 * k, 2) = a.minus.middleCols<2>(2 * j).rowwise() - ref.segment<2>(2 * j).transpose();
    for (Index l = 0; l < k; ++l) {
      Dp.block<1, 2>(N + 2 * k + l, 3 * j) = (a.center.segment<2>(2 * j) - ref.segment<2>(2 * j)).transpose();
      Dm.block<1, 2>(N + 2 * k + l, 3 * j) = Dp.block<1, 2>(N + 2 * k + l, 3 * j);
    }
    const double sigma_rho = prior_sigma_rho(o, features[static_cast<size_t>(j)]);
    Dp(N + 2 * k + j, 3 * j + 2) = w.gamma * sigma_rho;
    Dm(N + 2 * k + j, 3 * j + 2) = -w.gamma * sigma_rho;
  }
  MatrixXd Paa = w.w_i * (Dp.transpose() * Dp + Dm.transpose() * Dm);
  if (w.w_cov0 != 0.0) {
    VectorXd e0 = VectorXd::Zero(3 * k);
    for (Index j = 0; j < k; ++j) e0.segment<2>(3 * j) = a.center.segment<2>(2 * j) - a.mean.segment<2>(2 * j);
    Paa += w.w_cov0 * e0 * e0.transpose();
  }
  // Cross-covariance from the sigma-point differences, as the update's P_xy = γ W Sᵀ D.
  const MatrixXd Pxa = (w.gamma * w.w_i) * (S.transpose() * (Dp.topRows(N) - Dm.topRows(N)));

  // [x | (θ, φ, ρ)_j], then every index of the final order read from it; T_FO,j reads r, so
  // its rows and columns are exact copies and the rank deficiency is exact.
  MatrixXd Q(L, L);
  Q.topLeftCorner(N, N) = P;
  Q.topRightCorner(N, 3 * k) = Pxa;
  Q.bottomLeftCorner(3 * k, N) = Pxa.transpose();
  Q.bottomRightCorner(3 * k, 3 * k) = 0.5 * (Paa + Paa.transpose());
  std::vector<Index> source(static_cast<size_t>(N + 6 * k));
  for (Index i = 0; i < N; ++i) source[static_cast<size_t>(final_of_state(i, c, k))] = i;
  for (Index j = 0; j < k; ++j)
    for (Index q = 0; q < 3; ++q) {
      source[static_cast<size_t>(final_of_new(j, q, c))] = N + 3 * j + q;
      source[static_cast<size_t>(final_of_new(j, 3 + q, c))] = c + kCamPos + q;
    }
  MatrixXd P_new = Q(source, source);
  MatrixXd S_new;
  const FactorStatus fs = cholesky_upper_semidefinite(P_new, &S_new);
  if (!fs.ok)
    return FeatureStatus::failure(Code::not_semidefinite, fs.failed_index,
                                  "covariance indefinite at pivot " + std::to_string(fs.failed_index));

  VectorXd pre(6 * k);
  for (Index j = 0; j < k; ++j) {
    pre.segment<2>(3 * j) = a.mean.segment<2>(2 * j);
    pre(3 * j + 2) = prior_rho(o, features[static_cast<size_t>(j)]);
    pre.segment<3>(3 * k + 3 * j) = state->x.segment<3>(c + kCamPos);
  }
  commit_state(features, pre, state);
  *P_io = std::move(P_new);
  *S_io = std::move(S_new);
  return status;
}

FeatureStatus add_inverse_depth_features_ekf(const PinholeRadTanCamera& camera, const InverseDepthInitOptions& o,
                                             const std::vector<NewFeature>& features, FilterState* state,
                                             MatrixXd* P_io) {
  if (features.empty()) return FeatureStatus::success();
  const FeatureStatus status = check_input(o, features, *state, P_io->rows(), P_io->cols());
  if (!status.ok) return status;
  const Index N = P_io->rows(), k = batch_size(features), c = state->layout.camera_offset(), n = N + 6 * k;
  Eigen::Matrix3d Jr;
  const Eigen::Matrix3d R = state->R_E * SO3::exp(state->x.segment<3>(c + kCamRot), &Jr).matrix();

  // g reaches only [r, δφ] of the state and the pixel of its own feature. J_pose rows are in
  // the final per-feature order [θ, φ, ρ, T_FO]_j; the mean `pre` is T_FO-last, as commit_state takes it.
  Eigen::Matrix<double, Eigen::Dynamic, 6> J_pose = Eigen::Matrix<double, Eigen::Dynamic, 6>::Zero(6 * k, 6);
  std::vector<Eigen::Matrix2d> J_pixel(features.size());
  VectorXd pre(6 * k);
  for (Index j = 0; j < k; ++j) {
    const Eigen::Vector2d& uv = features[static_cast<size_t>(j)].pixel;
    const UndistortResult u = camera.unproject(uv);
    Eigen::Matrix2d d_pixel_d_xy;
    if (u.ok()) camera.normalized_to_pixel(u.normalized, &d_pixel_d_xy);
    if (!u.ok() || !(std::abs(d_pixel_d_xy.determinant()) > 0)) return unprojectable(j, uv);
    const Eigen::Vector3d ray(u.normalized.x(), u.normalized.y(), 1.0);
    const Eigen::Vector3d m = R * ray;
    const double horizontal2 = m.x() * m.x() + m.z() * m.z(), horizontal = std::sqrt(horizontal2);
    const double norm2 = horizontal2 + m.y() * m.y();
    if (!(horizontal > 0))
      return FeatureStatus::failure(Code::not_unprojectable, j, "ray along the map's vertical: azimuth undefined");
    Eigen::Matrix<double, 2, 3> d_angles_d_m;
    d_angles_d_m << m.z() / horizontal2, 0.0, -m.x() / horizontal2,  //
        m.x() * m.y() / (horizontal * norm2), -horizontal / norm2, m.z() * m.y() / (horizontal * norm2);
    // m(δφ + δ) ≈ R Exp(Jr δ) ray = m − R [ray]× Jr δ.
    J_pose.block<2, 3>(6 * j, 3) = -d_angles_d_m * R * SO3::hat(ray) * Jr;
    J_pose.block<3, 3>(6 * j + 3, 0).setIdentity();
    J_pixel[static_cast<size_t>(j)] = d_angles_d_m * R.leftCols<2>() * d_pixel_d_xy.inverse();
    pre.segment<2>(3 * j) = ray_azimuth_elevation(m);
    pre(3 * j + 2) = prior_rho(o, features[static_cast<size_t>(j)]);
    pre.segment<3>(3 * k + 3 * j) = state->x.segment<3>(c + kCamPos);
  }

  const MatrixXd P = P_io->selfadjointView<Eigen::Lower>();
  const MatrixXd cross = P.middleCols<6>(c + kCamPos) * J_pose.transpose();  // cov(x, new), N × 6k
  MatrixXd inner = J_pose * P.block<6, 6>(c + kCamPos, c + kCamPos) * J_pose.transpose();
  for (Index j = 0; j < k; ++j) {
    const Eigen::Matrix2d& Jp = J_pixel[static_cast<size_t>(j)];
    inner.block<2, 2>(6 * j, 6 * j) += (o.sigma_pixel_px * o.sigma_pixel_px) * Jp * Jp.transpose();
    inner(6 * j + 2, 6 * j + 2) += std::pow(prior_sigma_rho(o, features[static_cast<size_t>(j)]), 2);
  }
  MatrixXd P_new(n, n);
  P_new.topLeftCorner(c, c) = P.topLeftCorner(c, c);
  P_new.topRightCorner(c, kCameraDim) = P.topRightCorner(c, kCameraDim);
  P_new.bottomLeftCorner(kCameraDim, c) = P.bottomLeftCorner(kCameraDim, c);
  P_new.bottomRightCorner(kCameraDim, kCameraDim) = P.bottomRightCorner(kCameraDim, kCameraDim);
  P_new.block(0, c, c, 6 * k) = cross.topRows(c);
  P_new.block(c + 6 * k, c, kCameraDim, 6 * k) = cross.bottomRows(kCameraDim);
  P_new.block(c, 0, 6 * k, c) = cross.topRows(c).transpose();
  P_new.block(c, c + 6 * k, 6 * k, kCameraDim) = cross.bottomRows(kCameraDim).transpose();
  P_new.block(c, c, 6 * k, 6 * k) = 0.5 * (inner + inner.transpose());

  commit_state(features, pre, state);
  *P_io = std::move(P_new);
  return status;
}

}  // namespace srslam
