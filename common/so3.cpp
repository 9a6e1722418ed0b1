#include "common/so3.hpp"

#include <cmath>

#include <Eigen/LU>
#include <Eigen/SVD>

namespace srslam {
namespace {

// The coefficients of the exponential map are ratios whose numerator and denominator both
// vanish at θ = 0. Where the direct ratio loses digits to cancellation, their Taylor series
// take over; each threshold sits where the dropped term is below 1e-18 relative, and the
// direct form has lost fewer than ~3 digits (on a term that is itself O(θ²)).
constexpr double kTinyAngle = 1e-4;
constexpr double kSmallAngle = 0.1;

// sin θ / θ: no cancellation, only the 0/0 at θ = 0; below kTinyAngle two terms are exact.
double sin_over_angle(double theta) {
  if (theta < kTinyAngle) return 1.0 - theta * theta / 6.0;
  return std::sin(theta) / theta;
}

// (1 − cos θ)/θ², written through the half angle to avoid the cancellation in 1 − cos θ.
double one_minus_cos_over_angle2(double theta) {
  const double half_sinc = sin_over_angle(0.5 * theta);
  return 0.5 * half_sinc * half_sinc;
}

// (θ − sin θ)/θ³.
double angle_minus_sin_over_angle3(double theta) {
  if (theta < kSmallAngle) {
    const double t2 = theta * theta;
    return 1.0 / 6.0 -
           t2 * (1.0 / 120.0 - t2 * (1.0 / 5040.0 - t2 * (1.0 / 362880.0 - t2 / 39916800.0)));
  }
  return (theta - std::sin(theta)) / (theta * theta * theta);
}

// (1 − (θ/2)·cot(θ/2))/θ², the W² coefficient of the inverse Jacobians. The cot form stays
// finite at θ = π, where the textbook (1 + cos θ)/(2θ sin θ) form divides 0 by 0.
double inverse_jacobian_coefficient(double theta) {
  if (theta < kSmallAngle) {
    const double t2 = theta * theta;
    return 1.0 / 12.0 +
           t2 * (1.0 / 720.0 + t2 * (1.0 / 30240.0 + t2 * (1.0 / 1209600.0 + t2 / 47900160.0)));
  }
  const double half = 0.5 * theta;
  return (1.0 - half * std::cos(half) / std::sin(half)) / (theta * theta);
}

// θ / sin θ on the branch θ < 2π/3, where sin θ is bounded away from 0 except at θ = 0.
double angle_over_sin(double theta, double sin_theta) {
  if (theta < kTinyAngle) return 1.0 + theta * theta / 6.0;
  return theta / sin_theta;
}

// Jr and Jl differ only in the sign of the W term; both come from the same coefficients.
Eigen::Matrix3d jacobian_with_sign(const Eigen::Vector3d& w, double sign) {
  const double theta = w.norm();
  const Eigen::Matrix3d W = SO3::hat(w);
  return Eigen::Matrix3d::Identity() + sign * one_minus_cos_over_angle2(theta) * W +
         angle_minus_sin_over_angle3(theta) * W * W;
}

Eigen::Matrix3d inverse_jacobian_with_sign(const Eigen::Vector3d& w, double sign) {
  const double theta = w.norm();
  const Eigen::Matrix3d W = SO3::hat(w);
  return Eigen::Matrix3d::Identity() + sign * 0.5 * W + inverse_jacobian_coefficient(theta) * W * W;
}

}  // namespace

SO3 SO3::nearest(const Eigen::Matrix3d& M) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d& U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  // A reflection is not a rotation: flip the weakest direction instead of returning det −1.
  Eigen::Vector3d d(1.0, 1.0, (U * V.transpose()).determinant() < 0.0 ? -1.0 : 1.0);
  return SO3(U * d.asDiagonal() * V.transpose());
}

SO3 SO3::exp(const Eigen::Vector3d& w, Eigen::Matrix3d* J_right) {
  const double theta = w.norm();
  const Eigen::Matrix3d W = hat(w);
  const Eigen::Matrix3d W2 = W * W;
  const double b = one_minus_cos_over_angle2(theta);
  if (J_right != nullptr) {
    *J_right = Eigen::Matrix3d::Identity() - b * W + angle_minus_sin_over_angle3(theta) * W2;
  }
  return SO3(Eigen::Matrix3d::Identity() + sin_over_angle(theta) * W + b * W2);
}

Eigen::Vector3d SO3::log() const {
  // R − Rᵀ = 2 sin θ [n]×, so this is 2 sin θ · n.
  const Eigen::Vector3d two_sin_axis(R_(2, 1) - R_(1, 2), R_(0, 2) - R_(2, 0), R_(1, 0) - R_(0, 1));
  const double cos_theta = 0.5 * (R_.trace() - 1.0);
  const double sin_theta = 0.5 * two_sin_axis.norm();

  // Away from π the skew part carries the axis well: θ/sin θ ≤ 2.4 on this branch.
  if (cos_theta > -0.5) {
    const double theta = std::atan2(sin_theta, cos_theta);
    return 0.5 * angle_over_sin(theta, sin_theta) * two_sin_axis;
  }

  // Near π the skew part vanishes and its direction is noise; the symmetric part,
  // (R + Rᵀ)/2 − cos θ·I = (1 − cos θ)·n nᵀ, is then large (1 − cos θ ≥ 1.5 here). Its column
  // with the largest diagonal is the best-conditioned multiple of ±n. The skew part still
  // gives the signed sine along that axis, so atan2 returns θ to full absolute precision,
  // negative when the column happened to be −n: θ·axis is the same either way.
  const Eigen::Matrix3d outer = 0.5 * (R_ + R_.transpose()) - cos_theta * Eigen::Matrix3d::Identity();
  Eigen::Index k = 0;
  outer.diagonal().maxCoeff(&k);
  const Eigen::Vector3d axis = outer.col(k).normalized();
  const double theta = std::atan2(0.5 * axis.dot(two_sin_axis), cos_theta);
  return theta * axis;
}

SO3 SO3::from_quaternion(const Eigen::Quaterniond& q) {
  return SO3(q.normalized().toRotationMatrix());
}

Eigen::Quaterniond SO3::quaternion() const {
  Eigen::Quaterniond q(R_);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  return q;
}

Eigen::Matrix3d SO3::hat(const Eigen::Vector3d& v) {
  Eigen::Matrix3d M;
  M << 0.0, -v.z(), v.y(),
       v.z(), 0.0, -v.x(),
       -v.y(), v.x(), 0.0;
  return M;
}

Eigen::Vector3d SO3::vee(const Eigen::Matrix3d& M) {
  return 0.5 * Eigen::Vector3d(M(2, 1) - M(1, 2), M(0, 2) - M(2, 0), M(1, 0) - M(0, 1));
}

Eigen::Matrix3d so3_right_jacobian(const Eigen::Vector3d& w) { return jacobian_with_sign(w, -1.0); }

Eigen::Matrix3d so3_left_jacobian(const Eigen::Vector3d& w) { return jacobian_with_sign(w, 1.0); }

Eigen::Matrix3d so3_right_jacobian_inverse(const Eigen::Vector3d& w) {
  return inverse_jacobian_with_sign(w, 1.0);
}

Eigen::Matrix3d so3_left_jacobian_inverse(const Eigen::Vector3d& w) {
  return inverse_jacobian_with_sign(w, -1.0);
}

}  // namespace srslam
