#include "local/ukf.hpp"

#include <Eigen/Cholesky>

#include "common/error.hpp"
#include "local/upper_factor.hpp"

namespace srslam {

void UkfFilter::initialise(const FilterState& state, const Eigen::MatrixXd& P) {
  state_ = state;
  P_ = P;
  std::string why;
  if (!refactor(&why)) throw InputError("ukf: initial covariance is not positive semidefinite (" + why + ")");
}

bool UkfFilter::refactor(std::string* why) {
  const FactorStatus s = cholesky_upper_semidefinite(P_, &S_);
  if (!s.ok) *why = "covariance indefinite at pivot " + std::to_string(s.failed_index);
  return s.ok;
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
  P_.noalias() = w.w_i * (Dp.transpose() * Dp);
  P_.noalias() += w.w_i * (Dm.transpose() * Dm);
  if (w.w_cov0 != 0.0) {
    const Vector12d e0 = pc.center - pc.mean;
    P_.bottomRightCorner<12, 12>() += w.w_cov0 * e0 * e0.transpose();
  }
  return refactor(why);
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
  state_.x.noalias() += Kt.transpose() * innov;
  P_.noalias() -= Pxy * Kt;
  P_ = 0.5 * (P_ + P_.transpose()).eval();
  return refactor(why);
}

}  // namespace srslam
