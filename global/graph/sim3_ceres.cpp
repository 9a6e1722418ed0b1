#include "global/graph/sim3_ceres.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <Eigen/LU>

namespace srslam {
namespace {

using RowMajor78d = Eigen::Matrix<double, 7, 8, Eigen::RowMajor>;
using RowMajor87d = Eigen::Matrix<double, 8, 7, Eigen::RowMajor>;

// Gauss–Legendre nodes and weights on [−1, 1], 8 points. The integrand of Jr below is a
// combination of e^{−uσ}, sin(uθ), cos(uθ) and polynomials in u; for θ ≤ π and |σ| of a few
// units the rule's error term is under 1e-16, far below what the 7×7 inverse then loses.
constexpr std::array<double, 4> kGaussNodes = {0.1834346424956498, 0.5255324099163290,
                                               0.7966664774136267, 0.9602898564975363};
constexpr std::array<double, 4> kGaussWeights = {0.3626837833783620, 0.3137066458778873,
                                                 0.2223810344533745, 0.1012285362903763};

// Ceres also calls Plus with steps that are not steps: its gradient test evaluates x ⊞ (−g),
// and a gradient of 10⁴ in σ would scale by e^{−10⁴}, to 0, and fail the whole solve. A factor
// beyond e^{±30} is never a real update, so the log-scale step is clamped there: such a probe
// stays finite and still measures as large, and no real step is affected.
constexpr double kMaxLogScaleStep = 30.0;

Eigen::Quaterniond unit_quaternion(const double* x) {
  Eigen::Quaterniond q(x[6], x[3], x[4], x[5]);  // (w, x, y, z) constructor order
  q.normalize();
  return q;
}

// Exp of a rotation vector as a quaternion, directly: going through a matrix would apply the
// w ≥ 0 convention and could flip the sign of the product in Plus from one step to the next.
Eigen::Quaterniond quaternion_exp(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  const double half = 0.5 * theta;
  // sin(θ/2)/θ; its series below 1e-4 is exact to rounding.
  const double k = theta < 1e-4 ? 0.5 - theta * theta / 48.0 : std::sin(half) / theta;
  return Eigen::Quaterniond(std::cos(half), k * phi.x(), k * phi.y(), k * phi.z());
}

// [w·I − [v]×, −v] for q = (v, w): the derivative of vec(q*⊗p) with respect to p.
Eigen::Matrix<double, 3, 4> conjugate_product_vec_jacobian(const Eigen::Quaterniond& q) {
  Eigen::Matrix<double, 3, 4> M;
  M.leftCols<3>() = q.w() * Eigen::Matrix3d::Identity() - SO3::hat(q.vec());
  M.col(3) = -q.vec();
  return M;
}

}  // namespace

void sim3_to_parameters(const Sim3& T, double* x) {
  const Eigen::Quaterniond q = T.rotation().quaternion();
  x[0] = T.translation().x();
  x[1] = T.translation().y();
  x[2] = T.translation().z();
  x[3] = q.x();
  x[4] = q.y();
  x[5] = q.z();
  x[6] = q.w();
  x[7] = T.scale();
}

Sim3 sim3_from_parameters(const double* x) {
  return Sim3(SO3(unit_quaternion(x).toRotationMatrix()), Eigen::Vector3d(x[0], x[1], x[2]), x[7]);
}

bool sim3_parameters_valid(const double* x) {
  for (int k = 0; k < kSim3AmbientSize; ++k)
    if (!std::isfinite(x[k])) return false;
  const double q_norm2 = x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6];
  return q_norm2 > 0.0 && x[7] > 0.0;
}

Matrix87d sim3_plus_jacobian(const double* x) {
  const Eigen::Quaterniond q = unit_quaternion(x);
  const double s = x[7];
  Matrix87d J = Matrix87d::Zero();
  // t' = t + s·R·V(φ, σ)·ρ: at δ = 0 only ρ moves it, through V(0, 0) = I.
  J.block<3, 3>(0, 0) = s * q.toRotationMatrix();
  // q' = q ⊗ (φ/2, 1) to first order: ½·[w·I + [v]×; −vᵀ].
  J.block<3, 3>(3, 3) = 0.5 * (q.w() * Eigen::Matrix3d::Identity() + SO3::hat(q.vec()));
  J.block<1, 3>(6, 3) = -0.5 * q.vec().transpose();
  J(7, 6) = s;  // s' = s·e^σ
  return J;
}

Matrix78d sim3_minus_jacobian(const double* x) {
  const Eigen::Quaterniond q = unit_quaternion(x);
  const double q_norm = Eigen::Vector4d(x[3], x[4], x[5], x[6]).norm();
  const double s = x[7];
  Matrix78d J = Matrix78d::Zero();
  // Log(X⁻¹·Y) at Y = X: ρ ≈ t_rel = Rᵀ(t_y − t_x)/s, φ ≈ 2·vec(q_x*⊗q̂_y), σ = log(s_y/s_x).
  // The normalisation q̂ = q/|q| contributes only 1/|q|: its radial part is in the null space
  // of the conjugate-product Jacobian.
  J.block<3, 3>(0, 0) = q.toRotationMatrix().transpose() / s;
  J.block<3, 4>(3, 3) = (2.0 / q_norm) * conjugate_product_vec_jacobian(q);
  J(6, 7) = 1.0 / s;
  return J;
}

bool Sim3Manifold::Plus(const double* x, const double* delta, double* x_plus_delta) const {
  if (!sim3_parameters_valid(x)) return false;
  const Eigen::Map<const Vector7d> d(delta);
  if (!d.allFinite()) return false;
  const Eigen::Quaterniond q = unit_quaternion(x);
  const Eigen::Vector3d phi = d.segment<3>(3);
  const double sigma = std::clamp(d(6), -kMaxLogScaleStep, kMaxLogScaleStep);
  const double s = x[7];
  // T·Exp(δ) = (R·Exp(φ), t + s·R·V(φ, σ)·ρ, s·e^σ), the product written out so the quaternion
  // is composed as a quaternion.
  const Eigen::Vector3d t = Eigen::Vector3d(x[0], x[1], x[2]) +
                            s * (q * (sim3_v_matrix(phi, sigma) * d.head<3>()));
  const Eigen::Quaterniond q_new = (q * quaternion_exp(phi)).normalized();
  const double s_new = s * std::exp(sigma);
  x_plus_delta[0] = t.x();
  x_plus_delta[1] = t.y();
  x_plus_delta[2] = t.z();
  x_plus_delta[3] = q_new.x();
  x_plus_delta[4] = q_new.y();
  x_plus_delta[5] = q_new.z();
  x_plus_delta[6] = q_new.w();
  x_plus_delta[7] = s_new;
  return sim3_parameters_valid(x_plus_delta);
}

bool Sim3Manifold::PlusJacobian(const double* x, double* jacobian) const {
  if (!sim3_parameters_valid(x)) return false;
  Eigen::Map<RowMajor87d> J(jacobian);
  J = sim3_plus_jacobian(x);
  return true;
}

bool Sim3Manifold::Minus(const double* y, const double* x, double* y_minus_x) const {
  if (!sim3_parameters_valid(x) || !sim3_parameters_valid(y)) return false;
  const Vector7d d = (sim3_from_parameters(x).inverse() * sim3_from_parameters(y)).log();
  Eigen::Map<Vector7d> out(y_minus_x);
  out = d;
  return d.allFinite();
}

bool Sim3Manifold::MinusJacobian(const double* x, double* jacobian) const {
  if (!sim3_parameters_valid(x)) return false;
  Eigen::Map<RowMajor78d> J(jacobian);
  J = sim3_minus_jacobian(x);
  return true;
}

Matrix7d sim3_right_jacobian(const Vector7d& zeta) {
  // Jr(ζ) = Σ (−ad ζ)ᵏ/(k+1)! = ∫₀¹ exp(−u·ad ζ) du = ∫₀¹ Ad(Exp(−u·ζ)) du. The closed form of
  // the translation–rotation coupling block is long and has its own small-angle regimes; the
  // integral of adjoints reuses Sim3::exp, which already handles them.
  Matrix7d J = Matrix7d::Zero();
  for (std::size_t k = 0; k < kGaussNodes.size(); ++k) {
    for (const double sign : {-1.0, 1.0}) {
      const double u = 0.5 * (1.0 + sign * kGaussNodes[k]);
      J += (0.5 * kGaussWeights[k]) * Sim3::exp(-u * zeta).adjoint();
    }
  }
  return J;
}

Matrix7d sim3_small_adjoint(const Vector7d& zeta) {
  // The first-order part of Sim3::adjoint at Exp(εζ): s·R → σI + [φ]×, [t]×R → [ρ]×, −t → −ρ.
  const Eigen::Vector3d rho = zeta.head<3>();
  const Eigen::Vector3d phi = zeta.segment<3>(3);
  Matrix7d ad = Matrix7d::Zero();
  ad.block<3, 3>(0, 0) = zeta(6) * Eigen::Matrix3d::Identity() + SO3::hat(phi);
  ad.block<3, 3>(0, 3) = SO3::hat(rho);
  ad.block<3, 1>(0, 6) = -rho;
  ad.block<3, 3>(3, 3) = SO3::hat(phi);
  return ad;
}

Matrix7d sim3_right_jacobian_inverse(const Vector7d& zeta) {
  // ad(ζ) is block upper triangular with diagonal blocks σI + [φ]× and [φ]×, so its spectral
  // radius is √(σ² + θ²) and ρ enters its powers only linearly. The series
  //   Jr⁻¹ = Σ Bₖ·(−ad)ᵏ/k! = I + ½ad + ad²/12 − ad⁴/720 + ad⁶/30240 − ad⁸/1209600 + ad¹⁰/47900160
  // converges for a radius below 2π; below 0.5 the first dropped term is ~5e-10·0.5¹² ≈ 1e-13
  // relative. Residuals of a converging graph live there, and the series costs a fraction of
  // the eight exponentials of the quadrature (the hot spot of the solve, measured).
  constexpr double kSeriesRadius = 0.5;
  const double radius2 = zeta(6) * zeta(6) + zeta.segment<3>(3).squaredNorm();
  if (radius2 > kSeriesRadius * kSeriesRadius)
    return sim3_right_jacobian(zeta).partialPivLu().inverse();
  const Matrix7d ad = sim3_small_adjoint(zeta);
  const Matrix7d ad2 = ad * ad;
  const Matrix7d I = Matrix7d::Identity();
  Matrix7d P = ad2 * (1.0 / 47900160.0);
  P = ad2 * (P - I * (1.0 / 1209600.0));
  P = ad2 * (P + I * (1.0 / 30240.0));
  P = ad2 * (P - I * (1.0 / 720.0));
  P = ad2 * (P + I * (1.0 / 12.0));
  return I + 0.5 * ad + P;
}

Vector7d sim3_relative_residual(const Sim3& Z, const Sim3& T_i, const Sim3& T_j, Matrix7d* J_i,
                                Matrix7d* J_j) {
  const Sim3 T_ij = T_i.inverse() * T_j;
  const Vector7d r = (Z.inverse() * T_ij).log();
  if (J_i != nullptr || J_j != nullptr) {
    // E = Z⁻¹·T_i⁻¹·T_j. Perturbing T_j gives E·Exp(δ_j); perturbing T_i gives
    // Z⁻¹·Exp(−δ_i)·T_ij = E·Exp(−Ad(T_ij⁻¹)·δ_i). Both then go through Jr(r)⁻¹.
    const Matrix7d Jr_inv = sim3_right_jacobian_inverse(r);
    if (J_j != nullptr) *J_j = Jr_inv;
    if (J_i != nullptr) *J_i = -Jr_inv * T_ij.inverse().adjoint();
  }
  return r;
}

Sim3RelativePoseCost::Sim3RelativePoseCost(const Sim3& Z_ij, const Matrix7d& sqrt_information) {
  sim3_to_parameters(Z_ij, measurement_.data());
  Eigen::Map<Matrix7d> L(sqrt_information_.data());
  L = sqrt_information;
}

bool Sim3RelativePoseCost::Evaluate(double const* const* parameters, double* residuals,
                                    double** jacobians) const {
  const double* x_i = parameters[0];
  const double* x_j = parameters[1];
  if (!sim3_parameters_valid(x_i) || !sim3_parameters_valid(x_j)) return false;
  const bool want_i = jacobians != nullptr && jacobians[0] != nullptr;
  const bool want_j = jacobians != nullptr && jacobians[1] != nullptr;

  Matrix7d J_i, J_j;
  const Vector7d r =
      sim3_relative_residual(sim3_from_parameters(measurement_.data()), sim3_from_parameters(x_i),
                             sim3_from_parameters(x_j), want_i ? &J_i : nullptr,
                             want_j ? &J_j : nullptr);
  const Eigen::Map<const Matrix7d> L(sqrt_information_.data());
  Eigen::Map<Vector7d> whitened(residuals);
  whitened = L * r;
  if (!whitened.allFinite()) return false;
  if (want_i) {
    Eigen::Map<RowMajor78d> J(jacobians[0]);
    J = L * J_i * sim3_minus_jacobian(x_i);
  }
  if (want_j) {
    Eigen::Map<RowMajor78d> J(jacobians[1]);
    J = L * J_j * sim3_minus_jacobian(x_j);
  }
  return true;
}

}  // namespace srslam
