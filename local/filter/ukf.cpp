#include "local/filter/ukf.hpp"

#include <Eigen/Cholesky>

#include "common/error.hpp"
#include "local/filter/feature_conversion.hpp"
#include "local/filter/feature_deletion.hpp"
#include "local/filter/feature_initialisation.hpp"
#include "local/sqrt/upper_factor.hpp"

namespace srslam {

void UkfFilter::initialise(const FilterState& state, const Eigen::MatrixXd& P) {
  state_ = state;
  std::string why;
  if (!accept(P, &why)) throw InputError("ukf: initial covariance is not positive semidefinite (" + why + ")");
}

bool UkfFilter::accept(Eigen::MatrixXd P_new, std::string* why) {
  Eigen::MatrixXd S_new;
  const FactorStatus s = cholesky_upper_semidefinite(P_new, &S_new);
  if (!s.ok) {
    *why = "covariance indefinite at pivot " + std::to_string(s.failed_index);
    return false;
  }
  P_ = std::move(P_new);
  S_ = std::move(S_new);
  return true;
}

bool UkfFilter::predict_covariance(const PropagatedCameras& pc, const SigmaWeights& w, std::string* why) {
  const Eigen::Index N = P_.rows(), c = N - kCameraDim, La = pc.plus.rows();
  const Vector12d ref = w.about_central ? pc.center : pc.mean;
  // Full deviations χ'±i − x̄ of the augmented sigma points; the map part is ±γ S_i,map.
  Eigen::MatrixXd Dp = Eigen::MatrixXd::Zero(La, N), Dm = Eigen::MatrixXd::Zero(La, N);
  Dp.topLeftCorner(N, c) = w.gamma * S_.leftCols(c);
  Dm.topLeftCorner(N, c) = -w.gamma * S_.leftCols(c);
  Dp.rightCols(kCameraDim) = pc.plus.rowwise() - ref.transpose();
  Dm.rightCols(kCameraDim) = pc.minus.rowwise() - ref.transpose();
  Eigen::MatrixXd P(N, N);
  P.noalias() = w.w_i * (Dp.transpose() * Dp);
  P.noalias() += w.w_i * (Dm.transpose() * Dm);
  if (w.w_cov0 != 0.0) {
    const Vector12d e0 = pc.center - pc.mean;
    P.bottomRightCorner<12, 12>() += w.w_cov0 * e0 * e0.transpose();
  }
  return accept(std::move(P), why);
}

bool UkfFilter::update_state(const MeasurementDeviations& d, const SigmaWeights& w, const Eigen::VectorXd& innov,
                             std::string* why) {
  Eigen::MatrixXd Pyy = w.w_i * (d.dev_plus.transpose() * d.dev_plus + d.dev_minus.transpose() * d.dev_minus);
  Pyy += w.w_cov0 * d.dev_center * d.dev_center.transpose();
  Pyy.diagonal().array() += pixel_variance();
  const Eigen::LLT<Eigen::MatrixXd> llt(Pyy);
  if (llt.info() != Eigen::Success) {
    *why = "innovation covariance indefinite";
    return false;
  }
  const Eigen::MatrixXd Pxy = (w.gamma * w.w_i) * (S_.transpose() * d.difference);
  const Eigen::MatrixXd Kt = llt.solve(Pxy.transpose());  // Kᵀ = P_yy⁻¹ P_yx
  Eigen::MatrixXd P = P_;
  P.noalias() -= Pxy * Kt;
  if (!accept(0.5 * (P + P.transpose()), why)) return false;
  state_.x.noalias() += Kt.transpose() * innov;
  return true;
}

FeatureStatus UkfFilter::add_inverse_depth_features(const std::vector<NewFeature>& features, bool central) {
  InverseDepthInitOptions o = inverse_depth_init_options(options_);
  o.central_form = central;
  forget_predicted_measurements();
  return add_inverse_depth_features_ukf(*camera_, o, features, &state_, &P_, &S_);
}

FeatureStatus UkfFilter::delete_features(const std::vector<long>& ids) {
  // Marginalising P drops rows and columns; the factor of the marginal is then re-taken so it
  // stays the canonical one the SRUKF's Givens deletion produces.
  forget_predicted_measurements();
  FilterState state = state_;
  Eigen::MatrixXd P = P_;
  const FeatureStatus s = delete_features_dense(ids, &state, &P);
  if (!s.ok) return s;
  std::string why;
  if (!accept(std::move(P), &why)) return FeatureStatus::failure(FeatureStatus::Code::not_semidefinite, -1, why);
  state_ = std::move(state);
  return s;
}

FeatureStatus UkfFilter::convert_to_xyz(long id, bool central) {
  ConversionOptions o = conversion_options(options_);
  o.central_form = central;
  forget_predicted_measurements();
  return convert_to_xyz_ukf(id, o, &state_, &P_, &S_);
}

}  // namespace srslam
