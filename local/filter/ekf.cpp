#include "local/filter/ekf.hpp"

#include <Eigen/Cholesky>
#include <algorithm>

#include "local/filter/feature_conversion.hpp"
#include "local/filter/feature_deletion.hpp"
#include "local/filter/feature_initialisation.hpp"
#include "local/models/measurement_model.hpp"

namespace srslam {

Eigen::MatrixXd EkfFilter::covariance() const { return P_.selfadjointView<Eigen::Lower>(); }

void EkfFilter::initialise(const FilterState& state, const Eigen::MatrixXd& P) {
  state_ = state;
  P_ = P;
}

StepResult EkfFilter::predict(double dt, StepForm) {
  rows_.clear();  // the predicted measurements were of the state before the motion
  predictable_.clear();
  const Eigen::Index N = P_.rows(), c = N - kCameraDim;
  const Vector12d cam = state_.x.segment<12>(c);
  const Eigen::Matrix3d R_next = next_reference_rotation(state_.R_E, cam, dt);
  Matrix12d F;
  Matrix12x6d G;
  state_.x.segment<12>(c) = propagate_camera(cam, Vector6d::Zero(), state_.R_E, R_next, dt, &F, &G);
  state_.R_E = R_next;
  // P_cc ← F P_cc Fᵀ + G Q Gᵀ,  P_cm ← F P_cm: the map block is untouched.
  const Matrix12d Pcc = P_.bottomRightCorner<12, 12>().selfadjointView<Eigen::Lower>();
  P_.bottomRightCorner<12, 12>() = F * Pcc * F.transpose() + G * process_noise_covariance(options_.motion, dt) * G.transpose();
  P_.bottomLeftCorner(kCameraDim, c) = F * P_.bottomLeftCorner(kCameraDim, c);
  return StepResult{};
}

PredictedMeasurements EkfFilter::predict_measurements(const std::vector<MeasurementTarget>& targets) {
  const Eigen::Index c = state_.layout.camera_offset();
  CameraPose pose{state_.x.segment<3>(c + kCamPos), state_.x.segment<3>(c + kCamRot)};
  rows_.assign(targets.size(), SparseRow{});
  predictable_.assign(targets.size(), true);
  PredictedMeasurements out;
  out.targets = targets;
  out.mean.setZero(2 * static_cast<Eigen::Index>(targets.size()));
  out.innovation_covariance.assign(targets.size(), Eigen::Matrix2d::Zero());
  for (size_t t = 0; t < targets.size(); ++t) {
    SparseRow& row = rows_[t];
    double entry[6];
    MapEntryKind kind = MapEntryKind::xyz;
    if (targets[t].kind == MeasurementTarget::Kind::known_point) {
      for (int k = 0; k < 3; ++k) entry[k] = targets[t].known_point(k);
    } else {
      const MapEntry& e = state_.layout.entries[targets[t].entry];
      kind = e.kind;
      row.entry_offset = e.offset;
      row.entry_size = entry_dim(kind);
      for (Eigen::Index k = 0; k < row.entry_size; ++k) entry[k] = state_.x(e.offset + k);
    }
    if (!predict_pixel(*camera_, state_.R_E, pose, kind, entry, &row.h, &row.J_pose, &row.J_entry)) {
      predictable_[t] = false;
      continue;
    }
    out.mean.segment<2>(2 * static_cast<Eigen::Index>(t)) = row.h;
    Eigen::Matrix2d S = innovation_block(row);
    S.diagonal().array() += options_.sigma_pixel_px * options_.sigma_pixel_px;
    out.innovation_covariance[t] = S;
  }
  out.predictable = predictable_;
  return out;
}

Eigen::Matrix2d EkfFilter::innovation_block(const SparseRow& row) const {
  const Eigen::Index c = state_.layout.camera_offset();
  // J_p P_pp J_pᵀ + J_p P_pe J_eᵀ + (…)ᵀ + J_e P_ee J_eᵀ; the map comes first, so the pose
  // rows of the cross block P_pe lie in the lower triangle.
  const Eigen::Matrix<double, 6, 6> Ppp = P_.block<6, 6>(c, c).selfadjointView<Eigen::Lower>();
  Eigen::Matrix2d S = row.J_pose * Ppp * row.J_pose.transpose();
  if (row.entry_offset >= 0) {
    const Eigen::Index o = row.entry_offset, d = row.entry_size;
    const auto Je = row.J_entry.leftCols(d);
    const Eigen::Matrix2d cross = row.J_pose * P_.block(c, o, 6, d) * Je.transpose();
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6> Pee = P_.block(o, o, d, d).selfadjointView<Eigen::Lower>();
    S += cross + cross.transpose() + Je * Pee * Je.transpose();
  }
  return 0.5 * (S + S.transpose());
}

void EkfFilter::covariance_times_jacobian(const std::vector<size_t>& chosen) {
  const Eigen::Index N = P_.rows(), c = N - kCameraDim;
  const Eigen::Index M = 2 * static_cast<Eigen::Index>(chosen.size());
  if (pht_.rows() != N || pht_.cols() < M) pht_.resize(N, std::max<Eigen::Index>(M, pht_.cols()));
  // Column block [o, o + d) of the symmetric P, from the lower triangle: rows above o are the
  // transpose of row block o, the diagonal block is symmetric, rows below are the block itself.
  const auto add_columns_times = [&](Eigen::Index o, Eigen::Index d, const auto& Jt, auto col) {
    col.topRows(o).noalias() += P_.block(o, 0, d, o).transpose() * Jt;
    col.middleRows(o, d).noalias() += P_.block(o, o, d, d).template selfadjointView<Eigen::Lower>() * Jt;
    col.bottomRows(N - o - d).noalias() += P_.block(o + d, o, N - o - d, d) * Jt;
  };
  for (size_t k = 0; k < chosen.size(); ++k) {
    const SparseRow& row = rows_[chosen[k]];
    auto col = pht_.middleCols<2>(2 * static_cast<Eigen::Index>(k));
    col.setZero();
    add_columns_times(c, 6, row.J_pose.transpose(), col);
    if (row.entry_offset >= 0)
      add_columns_times(row.entry_offset, row.entry_size, row.J_entry.leftCols(row.entry_size).transpose(), col);
  }
}

StepResult EkfFilter::update(const std::vector<size_t>& chosen, const Eigen::VectorXd& z, StepForm) {
  StepResult r;
  if (chosen.empty()) return r;
  for (size_t t : chosen)
    if (t >= rows_.size() || !predictable_[t]) {
      r.ok = false;
      r.what = "update: target " + std::to_string(t) + " was not predicted";
      return r;
    }
  const Eigen::Index N = P_.rows(), c = N - kCameraDim, M = 2 * static_cast<Eigen::Index>(chosen.size());
  covariance_times_jacobian(chosen);
  const auto PHt = pht_.leftCols(M);  // becomes W below
  // S = H P Hᵀ + R, from the sparse rows of H applied to PHᵀ.
  Eigen::MatrixXd S(M, M);
  Eigen::VectorXd innov(M);
  for (size_t k = 0; k < chosen.size(); ++k) {
    const SparseRow& row = rows_[chosen[k]];
    const Eigen::Index i = 2 * static_cast<Eigen::Index>(k);
    S.middleRows<2>(i) = row.J_pose * PHt.middleRows<6>(c);
    if (row.entry_offset >= 0)
      S.middleRows<2>(i) += row.J_entry.leftCols(row.entry_size) * PHt.middleRows(row.entry_offset, row.entry_size);
    innov.segment<2>(i) = z.segment<2>(i) - row.h;
  }
  S = 0.5 * (S + S.transpose()).eval();
  S.diagonal().array() += options_.sigma_pixel_px * options_.sigma_pixel_px;
  const Eigen::LLT<Eigen::MatrixXd> llt(S);
  if (llt.info() != Eigen::Success) {
    r.ok = false;
    r.what = "update: innovation covariance not positive definite";
    return r;
  }
  // W = P Hᵀ L⁻ᵀ, in place: then K ν = W L⁻¹ ν and P ← P − W Wᵀ, one symmetric rank-M product.
  auto W = pht_.leftCols(M);
  llt.matrixU().solveInPlace<Eigen::OnTheRight>(W);
  llt.matrixL().solveInPlace(innov);
  state_.x.noalias() += W * innov;
  P_.selfadjointView<Eigen::Lower>().rankUpdate(W, -1.0);
  rows_.clear();  // linearised at the state before this update: another update predicts again
  predictable_.clear();
  return r;
}

FeatureStatus EkfFilter::add_inverse_depth_features(const std::vector<NewFeature>& features, bool) {
  rows_.clear();
  predictable_.clear();
  return add_inverse_depth_features_ekf(*camera_, inverse_depth_init_options(options_), features, &state_, &P_);
}

FeatureStatus EkfFilter::delete_features(const std::vector<long>& ids) {
  rows_.clear();
  predictable_.clear();
  return delete_features_dense(ids, &state_, &P_);
}

FeatureStatus EkfFilter::convert_to_xyz(long id, bool) {
  rows_.clear();
  predictable_.clear();
  return convert_to_xyz_ekf(id, &state_, &P_);
}

}  // namespace srslam
