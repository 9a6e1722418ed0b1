#include "local/motion_model.hpp"

#include "common/so3.hpp"
#include "local/filter_state.hpp"

namespace srslam {

Eigen::Matrix<double, 6, 6> process_noise_covariance(const MotionModelOptions& o, double dt) {
  Eigen::Matrix<double, 6, 6> Q = Eigen::Matrix<double, 6, 6>::Zero();
  Q.diagonal().head<3>().setConstant(o.sigma_acc_mps2 * o.sigma_acc_mps2 * dt * dt);
  Q.diagonal().tail<3>().setConstant(o.sigma_alpha_radps2 * o.sigma_alpha_radps2 * dt * dt);
  return Q;
}

Eigen::Matrix3d next_reference_rotation(const Eigen::Matrix3d& R_E, const Vector12d& cam, double dt) {
  return R_E * SO3::exp(cam.segment<3>(kCamRot)).matrix() * SO3::exp(cam.segment<3>(kCamAngVel) * dt).matrix();
}

Vector12d propagate_camera(const Vector12d& cam, const Vector6d& n, const Eigen::Matrix3d& R_E,
                           const Eigen::Matrix3d& R_E_next, double dt, Matrix12d* J_cam, Matrix12x6d* J_n) {
  const Eigen::Vector3d dphi = cam.segment<3>(kCamRot);
  const Eigen::Vector3d v = cam.segment<3>(kCamVel), w = cam.segment<3>(kCamAngVel);
  const Eigen::Vector3d n_v = n.head<3>(), n_w = n.tail<3>();
  Eigen::Matrix3d Jr_dphi, Jr_theta;
  const Eigen::Matrix3d E_dphi = SO3::exp(dphi, J_cam ? &Jr_dphi : nullptr).matrix();
  const Eigen::Vector3d theta = (w + 0.5 * n_w) * dt;
  const Eigen::Matrix3d E_theta = SO3::exp(theta, J_cam ? &Jr_theta : nullptr).matrix();
  const Eigen::Matrix3d R = R_E * E_dphi;
  const Eigen::Vector3d u = (v + 0.5 * n_v) * dt;

  Vector12d out;
  out.segment<3>(kCamPos) = cam.segment<3>(kCamPos) + R * u;
  // R_E_next is close to R' for every sigma point, so the logarithm stays far from π.
  const Eigen::Vector3d dphi_next = SO3(R_E_next.transpose() * R * E_theta).log();
  out.segment<3>(kCamRot) = dphi_next;
  out.segment<3>(kCamVel) = v + n_v;
  out.segment<3>(kCamAngVel) = w + n_w;

  if (J_cam || J_n) {
    // δφ' = Log(R_E'ᵀ R_E Exp(δφ) Exp(θ)): right perturbations pass through Exp(θ)ᵀ and the
    // inverse right Jacobian at δφ'.
    const Eigen::Matrix3d Jr_inv_next = so3_right_jacobian_inverse(dphi_next);
    if (!J_cam) Jr_theta = so3_right_jacobian(theta);
    if (J_cam) {
      J_cam->setZero();
      J_cam->block<3, 3>(kCamPos, kCamPos).setIdentity();
      J_cam->block<3, 3>(kCamPos, kCamRot) = -R * SO3::hat(u) * Jr_dphi;
      J_cam->block<3, 3>(kCamPos, kCamVel) = R * dt;
      J_cam->block<3, 3>(kCamRot, kCamRot) = Jr_inv_next * E_theta.transpose() * Jr_dphi;
      J_cam->block<3, 3>(kCamRot, kCamAngVel) = Jr_inv_next * Jr_theta * dt;
      J_cam->block<3, 3>(kCamVel, kCamVel).setIdentity();
      J_cam->block<3, 3>(kCamAngVel, kCamAngVel).setIdentity();
    }
    if (J_n) {
      J_n->setZero();
      J_n->block<3, 3>(kCamPos, 0) = R * (0.5 * dt);
      J_n->block<3, 3>(kCamRot, 3) = Jr_inv_next * Jr_theta * (0.5 * dt);
      J_n->block<3, 3>(kCamVel, 0).setIdentity();
      J_n->block<3, 3>(kCamAngVel, 3).setIdentity();
    }
  }
  return out;
}

}  // namespace srslam
