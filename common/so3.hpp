#pragma once
// Rotations of 3-space and their exponential map.
//
// Tangent convention (docs/algorithm.md §1): a rotation is perturbed on the right, R·Exp(δφ), so
// the Jacobian the filters and the residuals need is the right Jacobian Jr:
//   Exp(w + δ) ≈ Exp(w)·Exp(Jr(w) δ),   Exp(w + δ) ≈ Exp(Jl(w) δ)·Exp(w).
// Everything here is double precision; templated residuals carry their own code.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace srslam {

class SO3 {
 public:
  SO3() : R_(Eigen::Matrix3d::Identity()) {}
  // No projection here: a product of rotations is already orthonormal to rounding, and a
  // silent SVD in the hot path would hide a caller that passes something that is not a
  // rotation. Use nearest() for matrices that only approximate one.
  explicit SO3(const Eigen::Matrix3d& R) : R_(R) {}

  // The rotation closest in Frobenius norm (det +1 enforced), for estimated or drifted matrices.
  static SO3 nearest(const Eigen::Matrix3d& M);

  // Rodrigues' formula; J_right, when given, receives Jr(w) at no extra trigonometry.
  static SO3 exp(const Eigen::Vector3d& w, Eigen::Matrix3d* J_right = nullptr);
  // The rotation vector with angle in [0, π]. At exactly π both ±w are valid; either may come back.
  Eigen::Vector3d log() const;

  SO3 inverse() const { return SO3(R_.transpose()); }
  SO3 operator*(const SO3& other) const { return SO3(R_ * other.R_); }
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return R_ * x; }
  // R·Exp(w)·Rᵀ = Exp(Ad·w).
  Eigen::Matrix3d adjoint() const { return R_; }
  const Eigen::Matrix3d& matrix() const { return R_; }
  // Long chains of products drift off the group by ~1e-16 per step; re-project now and then.
  SO3 normalized() const { return nearest(R_); }

  // Any non-zero quaternion; it is normalized first.
  static SO3 from_quaternion(const Eigen::Quaterniond& q);
  // Unit quaternion with w ≥ 0, so that equal rotations give equal coefficients.
  Eigen::Quaterniond quaternion() const;

  // hat(v)·x = v × x.
  static Eigen::Matrix3d hat(const Eigen::Vector3d& v);
  // Inverse of hat. It reads the skew-symmetric part, so a nearly skew matrix gives the
  // nearest vector instead of whichever three entries happened to be picked.
  static Eigen::Vector3d vee(const Eigen::Matrix3d& M);

 private:
  Eigen::Matrix3d R_;
};

// Jr(w): Exp(w + δ) ≈ Exp(w)·Exp(Jr δ).
Eigen::Matrix3d so3_right_jacobian(const Eigen::Vector3d& w);
// Jr(w)⁻¹: Log(Exp(w)·Exp(δ)) ≈ w + Jr⁻¹ δ. Finite for |w| < 2π, which log() guarantees.
Eigen::Matrix3d so3_right_jacobian_inverse(const Eigen::Vector3d& w);
// Jl(w) = Jr(−w) = Exp(w)·Jr(w); it is also the V matrix of SE(3): t = Jl(φ)·ρ.
Eigen::Matrix3d so3_left_jacobian(const Eigen::Vector3d& w);
// Jl(w)⁻¹, the inverse V matrix of SE(3): ρ = Jl(φ)⁻¹·t.
Eigen::Matrix3d so3_left_jacobian_inverse(const Eigen::Vector3d& w);

}  // namespace srslam
