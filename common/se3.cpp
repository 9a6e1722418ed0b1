#include "common/se3.hpp"

namespace srslam {

SE3 SE3::exp(const Vector6d& xi) {
  const Eigen::Vector3d rho = xi.head<3>();
  const Eigen::Vector3d phi = xi.tail<3>();
  return SE3(SO3::exp(phi), so3_left_jacobian(phi) * rho);
}

Vector6d SE3::log() const {
  const Eigen::Vector3d phi = R_.log();
  Vector6d xi;
  xi << so3_left_jacobian_inverse(phi) * t_, phi;
  return xi;
}

SE3 SE3::inverse() const {
  const SO3 R_inv = R_.inverse();
  return SE3(R_inv, -(R_inv * t_));
}

SE3 SE3::operator*(const SE3& other) const {
  return SE3(R_ * other.R_, R_ * other.t_ + t_);
}

Eigen::Vector3d SE3::act(const Eigen::Vector3d& x, Eigen::Matrix3d* J_point,
                         Matrix36d* J_pose) const {
  const Eigen::Matrix3d& R = R_.matrix();
  if (J_point != nullptr) *J_point = R;
  if (J_pose != nullptr) {
    // Exp(δ)·x ≈ x + δρ + δφ × x, then mapped through R.
    J_pose->leftCols<3>() = R;
    J_pose->rightCols<3>() = -R * SO3::hat(x);
  }
  return R * x + t_;
}

Matrix6d SE3::adjoint() const {
  // Conjugating the generator [φ× ρ; 0 0] by T gives rotation part Rφ and translation part
  // Rρ + t × Rφ.
  const Eigen::Matrix3d& R = R_.matrix();
  Matrix6d Ad;
  Ad.topLeftCorner<3, 3>() = R;
  Ad.topRightCorner<3, 3>() = SO3::hat(t_) * R;
  Ad.bottomLeftCorner<3, 3>().setZero();
  Ad.bottomRightCorner<3, 3>() = R;
  return Ad;
}

Eigen::Matrix4d SE3::matrix() const {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = R_.matrix();
  T.topRightCorner<3, 1>() = t_;
  return T;
}

}  // namespace srslam
