#include "local/filter/feature_conversion.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "local/models/measurement_model.hpp"
#include "local/sqrt/rank_one_update.hpp"
#include "local/filter/unscented_core.hpp"
#include "local/sqrt/upper_factor.hpp"

namespace srslam {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Code = FeatureStatus::Code;

ConversionOptions conversion_options(const FilterOptions& filter) {
  ConversionOptions o;
  o.sigma_scheme = filter.sigma_scheme;
  return o;
}

Eigen::Vector3d inverse_depth_to_xyz(const Vector6d& e, Eigen::Matrix<double, 3, 6>* J) {
  Eigen::Matrix<double, 3, 2> Jm;
  const Eigen::Vector3d m = inverse_depth_ray(e(0), e(1), J ? &Jm : nullptr);
  if (J) {
    J->leftCols<2>() = Jm / e(2);
    J->col(2) = -m / (e(2) * e(2));
    J->rightCols<3>().setIdentity();
  }
  return e.tail<3>() + m / e(2);
}

double linearity_index(const Vector6d& e, double sigma_rho, const Eigen::Vector3d& r) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (!e.allFinite() || !r.allFinite() || !(e(2) > 0.0) || !(sigma_rho >= 0.0) || !std::isfinite(sigma_rho))
    return kInf;
  const Eigen::Vector3d m = inverse_depth_ray(e(0), e(1));  // unit length
  const Eigen::Vector3d h = e.tail<3>() + m / e(2) - r;
  const double d = h.norm();
  if (!(d > 0.0) || !std::isfinite(d)) return kInf;
  const double cos_alpha = m.dot(h) / d;
  const double sigma_d = sigma_rho / (e(2) * e(2));
  return 4.0 * sigma_d / d * std::abs(cos_alpha);
}

double linearity_index(const FilterState& st, size_t entry, const Eigen::Ref<const MatrixXd>& block) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (entry >= st.layout.entries.size() || block.rows() != 6 || block.cols() != 6 ||
      st.x.size() != st.layout.state_dim())
    return kInf;
  const MapEntry& me = st.layout.entries[entry];
  if (me.kind != MapEntryKind::inverse_depth || !(block(2, 2) >= 0.0)) return kInf;
  const Vector6d e = st.x.segment<6>(me.offset);
  return linearity_index(e, std::sqrt(block(2, 2)), st.x.segment<3>(st.layout.camera_offset() + kCamPos));
}

bool needs_conversion(const FilterState& st, size_t entry, const Eigen::Ref<const MatrixXd>& block,
                      const ConversionOptions& o) {
  // +∞ (undefined index) compares false, so such entries stay inverse depth.
  return linearity_index(st, entry, block) < o.linearity_threshold;
}

Eigen::Matrix<double, 6, 6> entry_covariance_from_factor(const MatrixXd& S, Index offset) {
  const auto cols = S.block(0, offset, offset + 6, 6);
  return cols.transpose() * cols;
}

namespace {

// The entry of `id`, checked: inverse depth, layout consistent with the state and covariance.
FeatureStatus find_entry(long id, const FilterState& st, Index rows, Index cols, size_t* entry) {
  const Index N = st.layout.state_dim();
  if (st.x.size() != N || rows != N || cols != N)
    return FeatureStatus::failure(Code::bad_input, -1,
                                  "state of size " + std::to_string(st.x.size()) + ", layout " + std::to_string(N) +
                                      ", covariance " + std::to_string(rows) + "x" + std::to_string(cols));
  for (size_t e = 0; e < st.layout.entries.size(); ++e) {
    if (st.layout.entries[e].id != id) continue;
    if (st.layout.entries[e].kind != MapEntryKind::inverse_depth)
      return FeatureStatus::failure(Code::bad_input, static_cast<Index>(e),
                                    "entry " + std::to_string(id) + " is already XYZ");
    *entry = e;
    return FeatureStatus::success();
  }
  return FeatureStatus::failure(Code::bad_input, -1, "no entry with id " + std::to_string(id));
}

// The new layout and mean: the entry becomes XYZ in place, later entries move up by 3.
void commit(size_t entry, const Eigen::Vector3d& point, FilterState* st) {
  const Index o = st->layout.entries[entry].offset, N = st->x.size();
  VectorXd x(N - 3);
  x.head(o) = st->x.head(o);
  x.segment<3>(o) = point;
  x.tail(N - o - 6) = st->x.tail(N - o - 6);
  st->x = std::move(x);
  st->layout.entries[entry].kind = MapEntryKind::xyz;
  for (size_t e = entry + 1; e < st->layout.entries.size(); ++e) st->layout.entries[e].offset -= 3;
}

// The unscented transform of X over rows [0, o + 6) of S (the rows below are zero in the
// entry's columns, so their sigma points leave X at its centre value).
struct PointSigmaPoints {
  Eigen::Vector3d center;  // X(χ0)
  Eigen::Vector3d mean;    // Σ W X(χ)
  Eigen::Vector3d ref;     // the mean, or the centre in the central form
  MatrixXd plus, minus;    // (o + 6) × 3
};

FeatureStatus point_sigma_points(const SigmaWeights& w, const FilterState& st, Index o, const MatrixXd& S,
                                 PointSigmaPoints* out) {
  const Index n = o + 6;
  const Vector6d e = st.x.segment<6>(o);
  if (!e.allFinite() || !(e(2) > 0.0))
    return FeatureStatus::failure(Code::bad_input, o + 2, "inverse depth of the mean is not positive");
  PointSigmaPoints& p = *out;
  p.center = inverse_depth_to_xyz(e);
  p.plus.resize(n, 3);
  p.minus.resize(n, 3);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (Index i = 0; i < n; ++i) {
    const Vector6d d = w.gamma * S.block<1, 6>(i, o).transpose();
    if (d.isZero(0.0)) {
      // The centre exactly: no rounding from evaluating X twice at the same point.
      p.plus.row(i) = p.center.transpose();
      p.minus.row(i) = p.center.transpose();
      continue;
    }
    // A sigma point with ρ ≤ 0 is at or beyond infinity: X does not exist there, so the
    // transform does not either. Caller keeps inverse depth (as the index would say).
    if (!(e(2) + d(2) > 0.0) || !(e(2) - d(2) > 0.0))
      return FeatureStatus::failure(Code::bad_input, i,
                                    "a sigma point of row " + std::to_string(i) + " has inverse depth ≤ 0");
    const Eigen::Vector3d xp = inverse_depth_to_xyz(e + d), xm = inverse_depth_to_xyz(e - d);
    p.plus.row(i) = xp.transpose();
    p.minus.row(i) = xm.transpose();
    sum += (xp - p.center) + (xm - p.center);
  }
  // About the centre (W0 + 2L·W_i = 1): rows that do not move the entry add exactly nothing.
  p.mean = p.center + w.w_i * sum;
  if (!p.mean.allFinite()) return FeatureStatus::failure(Code::bad_input, o, "converted point is not finite");
  p.ref = w.about_central ? p.center : p.mean;
  return FeatureStatus::success();
}


// Row-major, so that one row of the factor is contiguous: the Givens sweeps below walk rows.
using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// TᵀT ← TᵀT + VᵀV for an upper T: update_rank1 with every row of V in turn, the same Givens
// rotations in the same order per (row of T, row of V) pair, but interleaved so that each row of
// T is read once for all of V instead of once per sweep. The result is the sequential one bit
// for bit (row j of T meets v_q after v_1…v_{q−1}, as in the sequential order), at a fraction of
// the memory traffic: update_rank1 on a column-major factor strides through memory along a row,
// once per sweep (measured at N = 852: 2.7 ms for the whole conversion against 3.6–4.6 ms with
// nine sequential update_rank1 sweeps).
void fold_rows(RowMajorMatrix* T_io, RowMajorMatrix* V_io) {
  RowMajorMatrix& T = *T_io;
  RowMajorMatrix& V = *V_io;
  const Index n = T.cols();
  for (Index j = 0; j < n; ++j) {
    for (Index q = 0; q < V.rows(); ++q) {
      const double vj = V(q, j);
      if (vj == 0.0) continue;
      const double sjj = T(j, j);
      const double r = std::hypot(sjj, vj);
      const double c = sjj / r, s = vj / r;
      T(j, j) = r;
      V(q, j) = 0.0;
      double* row = T.row(j).data();
      double* v = V.row(q).data();
      for (Index k = j + 1; k < n; ++k) {
        const double row_k = row[k], v_k = v[k];
        row[k] = c * row_k + s * v_k;
        v[k] = c * v_k - s * row_k;
      }
    }
  }
}

}  // namespace

FeatureStatus convert_to_xyz_factor(long id, const ConversionOptions& opt, FilterState* state, MatrixXd* S_io) {
  size_t entry = 0;
  FeatureStatus status = find_entry(id, *state, S_io->rows(), S_io->cols(), &entry);
  if (!status.ok) return status;
  const MatrixXd& S = *S_io;
  const Index N = S.rows(), o = state->layout.entries[entry].offset, A = N - o - 6, n = N - 3;
  const SigmaWeights w = step_weights(opt.sigma_scheme, static_cast<long>(N), opt.central_form);
  PointSigmaPoints p;
  status = point_sigma_points(w, *state, o, S, &p);
  if (!status.ok) return status;

  // Pairing (docs/algorithm.md §3): W_i[(a)(a)ᵀ + (b)(b)ᵀ] = D Dᵀ + Σ Σᵀ with a, b = Y± − ref,
  // D = h(Y⁺ − Y⁻), Σ = h(Y⁺ + Y⁻ − 2 ref), h = √(W_i/2). In every other state Y± = x ± γ S_i, so
  // D is S_i itself (2hγ = √(2W_i)γ = 1) and Σ is zero: only the 3 new columns are computed.
  const double h = std::sqrt(0.5 * w.w_i);
  const MatrixXd D = h * (p.plus - p.minus);  // (o + 6) × 3

  MatrixXd R = MatrixXd::Zero(n, n);
  R.topLeftCorner(o, o) = S.topLeftCorner(o, o);
  R.block(0, o, o, 3) = D.topRows(o);
  R.topRightCorner(o, A) = S.topRightCorner(o, A);
  // What the trailing block [X | after] must absorb, one row each: the entry's own 6 rows,
  // which are [0 | D | S_after] once its 6 columns are dropped, and the 3 rows of the QR of the
  // sum rows, which live in the point's columns only. The rows that do not move the entry all
  // give the same sum row 2h(X0 − ref): rows [0, o + 6) that happen not to move it are in the
  // loop, the A rows below the entry never move it (S is upper) and are stacked as one row of
  // weight √A.
  MatrixXd sums(o + 7, 3);
  for (Index i = 0; i < o + 6; ++i) sums.row(i) = h * (p.plus.row(i) + p.minus.row(i) - 2.0 * p.ref.transpose());
  sums.row(o + 6) = std::sqrt(static_cast<double>(A)) * 2.0 * h * (p.center - p.ref).transpose();
  RowMajorMatrix V = RowMajorMatrix::Zero(9, 3 + A);
  for (Index r = 0; r < 6; ++r) {
    V.block<1, 3>(r, 0) = D.row(o + r);
    V.row(r).tail(A) = S.row(o + r).tail(A);
  }
  V.block<3, 3>(6, 0) = qr_upper_factor(sums);
  RowMajorMatrix Tr = RowMajorMatrix::Zero(3 + A, 3 + A);
  Tr.bottomRightCorner(A, A) = S.bottomRightCorner(A, A);
  fold_rows(&Tr, &V);
  auto T = R.bottomRightCorner(3 + A, 3 + A);
  T = Tr;
  VectorXd v(3 + A);
  // A zero-pivot row of the marginal (an anchor that still copies the camera position) has
  // received rounding from the rotations: make it exactly zero before the downdate reads it.
  canonicalize_upper_factor(T);
  if (w.w_cov0 != 0.0) {
    v.setZero();
    v.head<3>() = p.center - p.mean;  // e0 is zero in every other state (g linear there)
    const FactorStatus fs = update_weighted_rank1(T, v, w.w_cov0);
    if (!fs.ok)
      return FeatureStatus::failure(Code::downdate_failed, o + fs.failed_index,
                                    "W0 downdate failed at row " + std::to_string(o + fs.failed_index));
    canonicalize_upper_factor(T);
  }
  commit(entry, p.mean, state);
  *S_io = std::move(R);
  return status;
}

FeatureStatus convert_to_xyz_ukf(long id, const ConversionOptions& opt, FilterState* state, MatrixXd* P_io,
                                 MatrixXd* S_io) {
  size_t entry = 0;
  FeatureStatus status = find_entry(id, *state, S_io->rows(), S_io->cols(), &entry);
  if (status.ok && (P_io->rows() != S_io->rows() || P_io->cols() != S_io->cols()))
    status = FeatureStatus::failure(Code::bad_input, -1, "P and S differ in size");
  if (!status.ok) return status;
  const MatrixXd& S = *S_io;
  const MatrixXd& P = *P_io;
  const Index N = S.rows(), o = state->layout.entries[entry].offset, A = N - o - 6, n = N - 3;
  const SigmaWeights w = step_weights(opt.sigma_scheme, static_cast<long>(N), opt.central_form);
  PointSigmaPoints p;
  status = point_sigma_points(w, *state, o, S, &p);
  if (!status.ok) return status;

  // The textbook sums over all 2N + 1 points; rows of S that do not move the entry have
  // Y± = X0 in the point and ±γ S_i elsewhere, which cancels in the cross-covariance.
  const MatrixXd dp = p.plus.rowwise() - p.ref.transpose(), dm = p.minus.rowwise() - p.ref.transpose();
  const Eigen::Vector3d d0 = p.center - p.ref;
  Eigen::Matrix3d Pff = w.w_i * (dp.transpose() * dp + dm.transpose() * dm) +
                        (2.0 * w.w_i * static_cast<double>(N - o - 6)) * d0 * d0.transpose() +
                        w.w_cov0 * (p.center - p.mean) * (p.center - p.mean).transpose();
  // Cross-covariance with every other state j: W_i Σ_i (Y⁺ − ref)(γ S_ij) + (Y⁻ − ref)(−γ S_ij).
  const MatrixXd Pfx = (w.gamma * w.w_i) * ((p.plus - p.minus).transpose() * S.topRows(o + 6));  // 3 × N

  std::vector<Index> keep;
  for (Index i = 0; i < N; ++i)
    if (i < o || i >= o + 6) keep.push_back(i);
  MatrixXd Pn(n, n);
  const MatrixXd Pkk = P(keep, keep);
  Pn.topLeftCorner(o, o) = Pkk.topLeftCorner(o, o);
  Pn.topRightCorner(o, A) = Pkk.topRightCorner(o, A);
  Pn.bottomLeftCorner(A, o) = Pkk.bottomLeftCorner(A, o);
  Pn.bottomRightCorner(A, A) = Pkk.bottomRightCorner(A, A);
  const MatrixXd Pfk = Pfx(Eigen::all, keep);
  Pn.block(o, 0, 3, o) = Pfk.leftCols(o);
  Pn.block(o, o + 3, 3, A) = Pfk.rightCols(A);
  Pn.block(0, o, o, 3) = Pfk.leftCols(o).transpose();
  Pn.block(o + 3, o, A, 3) = Pfk.rightCols(A).transpose();
  Pn.block<3, 3>(o, o) = 0.5 * (Pff + Pff.transpose());

  MatrixXd Sn;
  const FactorStatus fs = cholesky_upper_semidefinite(Pn, &Sn);
  if (!fs.ok)
    return FeatureStatus::failure(Code::not_semidefinite, fs.failed_index,
                                  "covariance indefinite at pivot " + std::to_string(fs.failed_index));
  commit(entry, p.mean, state);
  *P_io = std::move(Pn);
  *S_io = std::move(Sn);
  return status;
}

FeatureStatus convert_to_xyz_ekf(long id, FilterState* state, MatrixXd* P_io) {
  size_t entry = 0;
  FeatureStatus status = find_entry(id, *state, P_io->rows(), P_io->cols(), &entry);
  if (!status.ok) return status;
  const Index N = P_io->rows(), o = state->layout.entries[entry].offset, A = N - o - 6, n = N - 3;
  const Vector6d e = state->x.segment<6>(o);
  if (!e.allFinite() || !(e(2) > 0.0))
    return FeatureStatus::failure(Code::bad_input, o + 2, "inverse depth of the mean is not positive");
  Eigen::Matrix<double, 3, 6> J;
  const Eigen::Vector3d point = inverse_depth_to_xyz(e, &J);

  const MatrixXd P = P_io->selfadjointView<Eigen::Lower>();
  const MatrixXd cross = J * P.middleRows<6>(o);  // 3 × N: cov(X, every state)
  MatrixXd Pn(n, n);
  Pn.topLeftCorner(o, o) = P.topLeftCorner(o, o);
  Pn.topRightCorner(o, A) = P.topRightCorner(o, A);
  Pn.bottomLeftCorner(A, o) = P.bottomLeftCorner(A, o);
  Pn.bottomRightCorner(A, A) = P.bottomRightCorner(A, A);
  Pn.block(o, 0, 3, o) = cross.leftCols(o);
  Pn.block(o, o + 3, 3, A) = cross.rightCols(A);
  Pn.block(0, o, o, 3) = cross.leftCols(o).transpose();
  Pn.block(o + 3, o, A, 3) = cross.rightCols(A).transpose();
  const Eigen::Matrix3d Pff = cross.middleCols<6>(o) * J.transpose();
  Pn.block<3, 3>(o, o) = 0.5 * (Pff + Pff.transpose());
  commit(entry, point, state);
  *P_io = std::move(Pn);
  return status;
}

}  // namespace srslam
