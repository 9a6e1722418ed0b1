#include "local/filter/srukf.hpp"

#include "local/sqrt/rank_m_downdate.hpp"
#include "local/sqrt/rank_one_update.hpp"
#include "local/sqrt/upper_factor.hpp"

namespace srslam {

bool predict_structured(Eigen::MatrixXd* S_ptr, const PropagatedCameras& pc, const SigmaWeights& w,
                        std::string* why) {
  Eigen::MatrixXd& S = *S_ptr;
  const Eigen::Index N = S.rows(), c = N - kCameraDim, La = pc.plus.rows();
  const Vector12d ref = w.about_central ? pc.center : pc.mean;
  // Rotating each (+, −) pair by [1 1; 1 −1]/√2: the difference row carries S_i,map exactly
  // (√(2W)·γ = 1) plus camera columns X_i; the sum row has a zero map part and joins Y.
  const double h = std::sqrt(0.5 * w.w_i);
  const Eigen::MatrixXd X = h * (pc.plus.topRows(c) - pc.minus.topRows(c));
  Eigen::MatrixXd Y(c + 2 * (La - c), kCameraDim);
  Y.topRows(c) = h * ((pc.plus.topRows(c) + pc.minus.topRows(c)).rowwise() - 2.0 * ref.transpose());
  Y.middleRows(c, La - c) = h * (pc.plus.bottomRows(La - c) - pc.minus.bottomRows(La - c));
  Y.bottomRows(La - c) = h * ((pc.plus.bottomRows(La - c) + pc.minus.bottomRows(La - c)).rowwise() - 2.0 * ref.transpose());
  Eigen::MatrixXd R_Y = qr_upper_factor(Y);
  if (w.w_cov0 != 0.0) {
    // The central point's deviation has a zero map part, so only the camera block changes.
    Eigen::VectorXd e0 = pc.center - pc.mean;
    const FactorStatus s = update_weighted_rank1(R_Y, e0, w.w_cov0);
    if (!s.ok) {
      *why = "predict: W0 downdate failed at camera row " + std::to_string(s.failed_index);
      return false;
    }
  }
  S.topRightCorner(c, kCameraDim) = X;
  S.bottomLeftCorner(kCameraDim, c).setZero();
  S.bottomRightCorner(kCameraDim, kCameraDim) = R_Y;
  return true;
}

bool SrukfFilter::predict_covariance(const PropagatedCameras& pc, const SigmaWeights& w, std::string* why) {
  return predict_structured(&S_, pc, w, why);
}

bool SrukfFilter::update_state(const MeasurementDeviations& d, const SigmaWeights& w, const Eigen::VectorXd& innov,
                               std::string* why) {
  Eigen::MatrixXd Sy;
  if (!innovation_factor(d, w, &Sy, why)) return false;
  // U = Sᵀ A with A = γ W D S_y⁻¹: the downdate and the mean need A only (docs/algorithm.md §4).
  const Eigen::MatrixXd A =
      Sy.triangularView<Eigen::Upper>().solve<Eigen::OnTheRight>((w.gamma * w.w_i) * d.difference);
  const Eigen::VectorXd t = Sy.transpose().triangularView<Eigen::Lower>().solve(innov);
  // The mean increment Sᵀ(A t) needs the prior factor: the blocked downdate hands back AᵀS,
  // which it forms anyway, so dx = (AᵀS)ᵀt costs O(N·M) instead of a pass over S.
  Eigen::VectorXd dx;
  FactorStatus s;
  if (options_.blocked_update) {
    Eigen::MatrixXd AtS;
    s = downdate_rank_m_blocked(S_, A, options_.update_block_rows, DowndateGenerators::kBlockGram,
                                &AtS);  // leaves S_ unchanged on failure
    if (s.ok) dx.noalias() = AtS.transpose() * t;
  } else {
    dx = S_.transpose().triangularView<Eigen::Lower>() * (A * t);
    Eigen::MatrixXd S = S_;
    s = downdate_rank_m_sequential(S, S_.transpose() * A);
    if (s.ok) S_ = std::move(S);
  }
  if (!s.ok) {
    *why = "update: downdate failed at row " + std::to_string(s.failed_index);
    return false;
  }
  state_.x += dx;
  return true;
}

}  // namespace srslam
