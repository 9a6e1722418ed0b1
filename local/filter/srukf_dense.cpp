#include "local/filter/srukf_dense.hpp"

#include "common/error.hpp"
#include "local/filter/feature_conversion.hpp"
#include "local/filter/feature_deletion.hpp"
#include "local/filter/feature_initialisation.hpp"
#include "local/sqrt/rank_m_downdate.hpp"
#include "local/sqrt/rank_one_update.hpp"
#include "local/sqrt/upper_factor.hpp"

namespace srslam {

void SrukfDenseFilter::initialise(const FilterState& state, const Eigen::MatrixXd& P) {
  state_ = state;
  const FactorStatus s = cholesky_upper_semidefinite(P, &S_);
  if (!s.ok) throw InputError(name_ + ": initial covariance is not positive semidefinite");
}

bool SrukfDenseFilter::predict_covariance(const PropagatedCameras& pc, const SigmaWeights& w, std::string* why) {
  const Eigen::Index N = S_.rows(), c = N - kCameraDim, La = pc.plus.rows();
  const Vector12d ref = w.about_central ? pc.center : pc.mean;
  const double sw = std::sqrt(w.w_i);
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(2 * La, N);
  B.topLeftCorner(N, c) = (sw * w.gamma) * S_.leftCols(c);
  B.block(La, 0, N, c) = -(sw * w.gamma) * S_.leftCols(c);
  B.topRightCorner(La, kCameraDim) = sw * (pc.plus.rowwise() - ref.transpose());
  B.bottomRightCorner(La, kCameraDim) = sw * (pc.minus.rowwise() - ref.transpose());
  Eigen::MatrixXd S = qr_upper_factor(B);
  if (w.w_cov0 != 0.0) {
    Eigen::VectorXd e0 = Eigen::VectorXd::Zero(N);
    e0.tail<12>() = pc.center - pc.mean;
    const FactorStatus s = update_weighted_rank1(S, e0, w.w_cov0);
    if (!s.ok) {
      *why = "predict: W0 downdate failed at row " + std::to_string(s.failed_index);
      return false;
    }
  }
  S_ = std::move(S);
  return true;
}

bool SrukfDenseFilter::innovation_factor(const MeasurementDeviations& d, const SigmaWeights& w, Eigen::MatrixXd* Sy,
                                         std::string* why) const {
  const Eigen::Index N = d.dev_plus.rows(), M = d.mean.size();
  const double sw = std::sqrt(w.w_i);
  Eigen::MatrixXd B(2 * N + M, M);
  B.topRows(N) = sw * d.dev_plus;
  B.middleRows(N, N) = sw * d.dev_minus;
  B.bottomRows(M) = options_.sigma_pixel_px * Eigen::MatrixXd::Identity(M, M);
  *Sy = qr_upper_factor(B);
  if (w.w_cov0 != 0.0) {
    Eigen::VectorXd e0 = d.dev_center;
    const FactorStatus s = update_weighted_rank1(*Sy, e0, w.w_cov0);
    if (!s.ok) {
      *why = "update: W0 downdate of the innovation factor failed at row " + std::to_string(s.failed_index);
      return false;
    }
  }
  return true;
}

bool SrukfDenseFilter::update_state(const MeasurementDeviations& d, const SigmaWeights& w,
                                    const Eigen::VectorXd& innov, std::string* why) {
  Eigen::MatrixXd Sy;
  if (!innovation_factor(d, w, &Sy, why)) return false;
  // U = K S_yᵀ = P_xy S_y⁻¹, and K ν = U S_y⁻ᵀ ν.
  const Eigen::MatrixXd Pxy = (w.gamma * w.w_i) * (S_.transpose() * d.difference);
  Eigen::MatrixXd U = Sy.triangularView<Eigen::Upper>().solve<Eigen::OnTheRight>(Pxy);
  const Eigen::VectorXd t = Sy.transpose().triangularView<Eigen::Lower>().solve(innov);
  Eigen::MatrixXd S = S_;  // the sequential downdate fails part-way, after changing rows
  const FactorStatus s = downdate_rank_m_sequential(S, U);
  if (!s.ok) {
    *why = "update: downdate failed at row " + std::to_string(s.failed_index);
    return false;
  }
  S_ = std::move(S);
  state_.x.noalias() += U * t;
  return true;
}

FeatureStatus SrukfDenseFilter::add_inverse_depth_features(const std::vector<NewFeature>& features, bool central) {
  InverseDepthInitOptions o = inverse_depth_init_options(options_);
  o.central_form = central;
  forget_predicted_measurements();
  return add_inverse_depth_features_srukf(*camera_, o, features, &state_, &S_);
}

FeatureStatus SrukfDenseFilter::delete_features(const std::vector<long>& ids) {
  forget_predicted_measurements();
  return delete_features_factor(ids, &state_, &S_);
}

FeatureStatus SrukfDenseFilter::convert_to_xyz(long id, bool central) {
  ConversionOptions o = conversion_options(options_);
  o.central_form = central;
  forget_predicted_measurements();
  return convert_to_xyz_factor(id, o, &state_, &S_);
}

}  // namespace srslam
