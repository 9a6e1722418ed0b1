#pragma once
// Sim(3) inside Ceres: how a base pose lives in a parameter block, the manifold that perturbs
// it on the right, and the relative-pose residual the pose graph is made of.
//
// Parameter block, 8 doubles (ambient): [t_x, t_y, t_z, q_x, q_y, q_z, q_w, s] for
// T = (R(q), t, s), x ↦ s·R·x + t. q is a unit quaternion in Eigen's coefficient order, and s
// is the scale itself rather than its log: Plus multiplies it by e^δσ, so it stays > 0 and
// the stored numbers read as what they are.
// Tangent, 7 doubles: δ = [δρ; δφ; δσ] as in Sim3::exp, with Plus(x, δ) = T·Exp(δ).
//
// Only plain double arrays cross into Ceres-owned objects: Debian's Ceres was compiled without
// -march=native and we are not, so no Eigen type whose alignment could differ is stored there
// (docs/findings.md).
#include <ceres/manifold.h>
#include <ceres/sized_cost_function.h>

#include <array>

#include <Eigen/Core>

#include "common/sim3.hpp"

namespace srslam {

constexpr int kSim3AmbientSize = 8;
constexpr int kSim3TangentSize = 7;

using Matrix78d = Eigen::Matrix<double, 7, 8>;
using Matrix87d = Eigen::Matrix<double, 8, 7>;

// Writes T into an 8-double block; the quaternion comes out with w ≥ 0.
void sim3_to_parameters(const Sim3& T, double* x);
// Reads an 8-double block. The quaternion is normalised first, so a block that drifted off
// unit norm reads as its rotation (and the residual does not depend on that norm).
Sim3 sim3_from_parameters(const double* x);
// A block that can be read: finite, a non-zero quaternion, and s > 0.
bool sim3_parameters_valid(const double* x);

// ∂Plus(x, δ)/∂δ at δ = 0 (8×7) and ∂Minus(y, x)/∂y at y = x (7×8), both for a valid x.
// Their product MinusJacobian·PlusJacobian is the 7×7 identity.
Matrix87d sim3_plus_jacobian(const double* x);
Matrix78d sim3_minus_jacobian(const double* x);

// The right-perturbation manifold above. Every method returns false, never aborts, on an
// invalid block or a non-finite result.
class Sim3Manifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return kSim3AmbientSize; }
  int TangentSize() const override { return kSim3TangentSize; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  bool PlusJacobian(const double* x, double* jacobian) const override;
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  bool MinusJacobian(const double* x, double* jacobian) const override;
};

// ad(ζ), the generator of the adjoint: Ad(Exp(ζ)) = exp(ad(ζ)), in the [ρ; φ; σ] ordering.
Matrix7d sim3_small_adjoint(const Vector7d& zeta);
// Jr(ζ) of Sim(3): Exp(ζ + δ) ≈ Exp(ζ)·Exp(Jr(ζ)·δ), hence Log(Exp(ζ)·Exp(ε)) ≈ ζ + Jr(ζ)⁻¹·ε.
Matrix7d sim3_right_jacobian(const Vector7d& zeta);
// Jr(ζ)⁻¹, what a residual Log(…·Exp(ε)) needs; by its Bernoulli series for small ζ.
Matrix7d sim3_right_jacobian_inverse(const Vector7d& zeta);

// r = Log(Z⁻¹·T_i⁻¹·T_j), unwhitened, with its Jacobians with respect to right perturbations
// of T_i and T_j (either may be null). Shared by the Ceres residual and the χ² gate so both
// see the same number.
Vector7d sim3_relative_residual(const Sim3& Z, const Sim3& T_i, const Sim3& T_j, Matrix7d* J_i,
                                Matrix7d* J_j);

// The pose-graph edge as a Ceres cost: residual L·Log(Z⁻¹·T_i⁻¹·T_j) over two 8-double
// blocks, L a 7×7 square-root information. The Jacobians are analytic in the tangent space
// and handed to Ceres in ambient form (J_tangent·MinusJacobian), which is exact because the
// residual ignores the quaternion's norm: Ceres multiplies by PlusJacobian and gets J_tangent.
class Sim3RelativePoseCost final : public ceres::SizedCostFunction<7, 8, 8> {
 public:
  static ceres::CostFunction* Create(const Sim3& Z_ij, const Matrix7d& sqrt_information) {
    return new Sim3RelativePoseCost(Z_ij, sqrt_information);
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  Sim3RelativePoseCost(const Sim3& Z_ij, const Matrix7d& sqrt_information);

  std::array<double, kSim3AmbientSize> measurement_{};  // Z_ij as a parameter block
  std::array<double, 49> sqrt_information_{};           // L, column-major like Eigen
};

}  // namespace srslam
