#pragma once
// Similarities x ↦ s·R·x + t and their exponential map: the group in which monocular
// trajectories are aligned and loops closed, since scale is not observable.
//
// Tangent ζ = [ρ(3); φ(3); σ(1)], s = e^σ: the SE3 ordering with the log-scale appended.
// Perturbations are on the right, T·Exp(δ). The caller keeps s > 0 (a similarity with
// s ≤ 0 has no logarithm).
#include <Eigen/Core>

#include "common/se3.hpp"
#include "common/so3.hpp"

namespace srslam {

using Vector7d = Eigen::Matrix<double, 7, 1>;
using Matrix7d = Eigen::Matrix<double, 7, 7>;
using Matrix37d = Eigen::Matrix<double, 3, 7>;

class Sim3 {
 public:
  Sim3() : t_(Eigen::Vector3d::Zero()), s_(1.0) {}
  Sim3(const SO3& R, const Eigen::Vector3d& t, double s) : R_(R), t_(t), s_(s) {}
  static Sim3 from_se3(const SE3& T) { return Sim3(T.rotation(), T.translation(), 1.0); }

  // R = Exp(φ), s = e^σ, t = V(φ, σ)·ρ with V from sim3_v_matrix.
  static Sim3 exp(const Vector7d& zeta);
  // Inverse of exp with the rotation angle in [0, π].
  Vector7d log() const;

  Sim3 inverse() const;
  Sim3 operator*(const Sim3& other) const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return s_ * (R_ * x) + t_; }

  // y = s·R·x + t, with ∂y/∂x (3×3) and ∂y/∂δ (3×7) for the right perturbation T·Exp(δ),
  // δ = [δρ; δφ; δσ]. Either Jacobian may be null.
  Eigen::Vector3d act(const Eigen::Vector3d& x, Eigen::Matrix3d* J_point,
                      Matrix37d* J_pose) const;

  // T·Exp(ζ)·T⁻¹ = Exp(Ad·ζ), in the [ρ; φ; σ] ordering.
  Matrix7d adjoint() const;
  // Homogeneous 4×4 [sR t; 0 1].
  Eigen::Matrix4d matrix() const;

  const SO3& rotation() const { return R_; }
  const Eigen::Vector3d& translation() const { return t_; }
  double scale() const { return s_; }

 private:
  SO3 R_;
  Eigen::Vector3d t_;
  double s_;
};

// V(φ, σ) = ∫₀¹ e^{uσ}·Exp(uφ) du, the map ρ ↦ t of Sim3::exp. At σ = 0 it is Jl(φ), the
// V matrix of SE(3); at φ = 0 it is (e^σ − 1)/σ·I. Exposed for tests and derivations.
Eigen::Matrix3d sim3_v_matrix(const Eigen::Vector3d& phi, double sigma);

}  // namespace srslam
