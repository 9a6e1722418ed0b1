#pragma once
// Rigid motions x ↦ R·x + t and their exponential map.
//
// Tangent ξ = [ρ; φ]: translation part first, rotation second. Perturbations are on the
// right, T·Exp(δ), as for SO3 (docs/algorithm.md §1).
#include <Eigen/Core>

#include "common/so3.hpp"

namespace srslam {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Matrix36d = Eigen::Matrix<double, 3, 6>;

class SE3 {
 public:
  SE3() : t_(Eigen::Vector3d::Zero()) {}
  SE3(const SO3& R, const Eigen::Vector3d& t) : R_(R), t_(t) {}

  // R = Exp(φ), t = Jl(φ)·ρ: the exponential of the 4×4 generator, not "translate by ρ".
  static SE3 exp(const Vector6d& xi);
  // Inverse of exp with the rotation angle in [0, π].
  Vector6d log() const;

  SE3 inverse() const;
  SE3 operator*(const SE3& other) const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return R_ * x + t_; }

  // y = R·x + t, with ∂y/∂x (3×3) and ∂y/∂δ (3×6) for the right perturbation T·Exp(δ),
  // δ = [δρ; δφ]. Either Jacobian may be null.
  Eigen::Vector3d act(const Eigen::Vector3d& x, Eigen::Matrix3d* J_point,
                      Matrix36d* J_pose) const;

  // T·Exp(ξ)·T⁻¹ = Exp(Ad·ξ), in the [ρ; φ] ordering.
  Matrix6d adjoint() const;
  // Homogeneous 4×4 [R t; 0 1].
  Eigen::Matrix4d matrix() const;

  const SO3& rotation() const { return R_; }
  const Eigen::Vector3d& translation() const { return t_; }

 private:
  SO3 R_;
  Eigen::Vector3d t_;
};

}  // namespace srslam
