#include "local/filter/ekf.hpp"

#include <Eigen/Cholesky>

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
    const Eigen::MatrixXd PHt = covariance_times_jacobian({t});
    Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
    S += row.J_pose * PHt.middleRows<6>(c);
    if (row.entry_offset >= 0) S += row.J_entry.leftCols(row.entry_size) * PHt.middleRows(row.entry_offset, row.entry_size);
    S.diagonal().array() += options_.sigma_pixel_px * options_.sigma_pixel_px;
    out.innovation_covariance[t] = 0.5 * (S + S.transpose());
  }
  out.predictable = predictable_;
  return out;
}

Eigen::MatrixXd EkfFilter::covariance_times_jacobian(const std::vector<size_t>& chosen) const {
  const Eigen::Index N = P_.rows(), c = N - kCameraDim;
  const Eigen::Index M = 2 * static_cast<Eigen::Index>(chosen.size());
  // The pose columns [r, δφ] of P, full height, gathered once from the lower triangle.
  Eigen::MatrixXd P_pose(N, 6);
  P_pose.topRows(c) = P_.block(c, 0, 6, c).transpose();
  P_pose.bottomRows(kCameraDim) = P_.bottomRightCorner(kCameraDim, kCameraDim).selfadjointView<Eigen::Lower>() *
                                  Eigen::MatrixXd::Identity(kCameraDim, kCameraDim).leftCols(6);
  Eigen::MatrixXd PHt(N, M);
  for (size_t k = 0; k < chosen.size(); ++k) {
    const SparseRow& row = rows_[chosen[k]];
    auto col = PHt.middleCols<2>(2 * static_cast<Eigen::Index>(k));
    col.noalias() = P_pose * row.J_pose.transpose();
    if (row.entry_offset >= 0) {
      const Eigen::Index o = row.entry_offset, d = row.entry_size;
      // Column block o..o+d of the symmetric P from its lower triangle: rows above o come from
      // the transpose of row block o, rows below from the column block itself.
      Eigen::MatrixXd Pe(N, d);
      Pe.topRows(o) = P_.block(o, 0, d, o).transpose();
      Pe.middleRows(o, d) = P_.block(o, o, d, d).selfadjointView<Eigen::Lower>() * Eigen::MatrixXd::Identity(d, d);
      Pe.bottomRows(N - o - d) = P_.block(o + d, o, N - o - d, d);
      col.noalias() += Pe * row.J_entry.leftCols(d).transpose();
    }
  }
  return PHt;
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
  const Eigen::MatrixXd PHt = covariance_times_jacobian(chosen);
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
  // W = P Hᵀ L⁻ᵀ: then K ν = W L⁻¹ ν and P ← P − W Wᵀ, one symmetric rank-M product.
  const Eigen::MatrixXd W = llt.matrixL().solve(PHt.transpose()).transpose();
  state_.x.noalias() += W * llt.matrixL().solve(innov);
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
