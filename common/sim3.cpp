#include "common/sim3.hpp"

#include <array>
#include <cmath>

#include <Eigen/LU>

namespace srslam {
namespace {

// V = a·I + b·Φ + c·Φ² with Φ = [φ]×, θ = |φ|, because Exp(uφ) = I + sin(uθ)/θ·Φ +
// (1 − cos(uθ))/θ²·Φ². Integrating against e^{uσ}:
//   a = ∫ e^{uσ} du,   b = ∫ e^{uσ} sin(uθ)/θ du,   c = ∫ e^{uσ} (1 − cos(uθ))/θ² du.
// The closed forms divide by θ and θ² quantities that vanish with θ, and by σ; no single
// formula is accurate everywhere, so there are two regimes in θ (below), and σ is handled
// inside each without dividing by it when it is small.
struct VCoefficients {
  double a;
  double b;
  double c;
};

// Below this angle b and c come from their series in θ, whose coefficients are moments of
// e^{uσ}. Terms stop where the next one moves V by less than 1e-17 relative (five for b,
// four for c, which V weights by θ²). Above it the closed form loses at most ~eps/θ² ≈
// 2e-14 relative in c, again on a term that V multiplies by θ².
constexpr double kSeriesAngle = 0.1;
constexpr int kMaxMoment = 9;
// Moments by power series for |σ| up to this, by recursion above it. The recursion amplifies
// rounding by n!/|σ|ⁿ: harmless for the low moments, and the high ones are weighted by θ⁶, θ⁸.
// Both are accurate for |σ| in about [0.5, 5]; 2 keeps the series short and the recursion tame.
constexpr double kMomentSeriesSigma = 2.0;

// m_n(σ) = ∫₀¹ uⁿ e^{uσ} du, n = 0 … kMaxMoment.
std::array<double, kMaxMoment + 1> exp_moments(double sigma) {
  std::array<double, kMaxMoment + 1> m{};
  if (std::abs(sigma) <= kMomentSeriesSigma) {
    // m_n = Σ_j σʲ / (j!·(n + j + 1)); with |σ| ≤ 2, 40 terms leave less than 1e-30.
    for (int n = 0; n <= kMaxMoment; ++n) {
      double power_over_factorial = 1.0;
      double sum = 0.0;
      for (int j = 0; j < 40; ++j) {
        sum += power_over_factorial / (n + j + 1);
        power_over_factorial *= sigma / (j + 1);
      }
      m[n] = sum;
    }
    return m;
  }
  // Integration by parts: m_n = (e^σ − n·m_{n−1}) / σ.
  const double e = std::exp(sigma);
  m[0] = std::expm1(sigma) / sigma;
  for (int n = 1; n <= kMaxMoment; ++n) m[n] = (e - n * m[n - 1]) / sigma;
  return m;
}

// (e^σ − 1)/σ; expm1 keeps it exact to rounding down to σ = 0, which itself needs the limit.
double expm1_over(double sigma) { return sigma == 0.0 ? 1.0 : std::expm1(sigma) / sigma; }

VCoefficients v_coefficients(double theta, double sigma) {
  VCoefficients k{};
  k.a = expm1_over(sigma);
  if (theta < kSeriesAngle) {
    // sin(uθ)/θ and (1 − cos(uθ))/θ² expanded in θ, integrated term by term.
    const std::array<double, kMaxMoment + 1> m = exp_moments(sigma);
    const double t2 = theta * theta;
    k.b = m[1] - t2 * (m[3] / 6.0 - t2 * (m[5] / 120.0 - t2 * (m[7] / 5040.0 - t2 * m[9] / 362880.0)));
    k.c = m[2] / 2.0 - t2 * (m[4] / 24.0 - t2 * (m[6] / 720.0 - t2 * m[8] / 40320.0));
    return k;
  }
  // ∫ e^{u(σ + iθ)} du = (e^z − 1)/z with z = σ + iθ; its real part gives c through
  // c = (a − Re)/θ², its imaginary part gives b = Im/θ. The real part of e^z − 1 is written
  // as expm1(σ)·cos θ − 2 sin²(θ/2): the plain e^σ cos θ − 1 cancels when σ is small and
  // costs b about two digits near the boundary (measured against 50-digit values).
  const double half_sin = std::sin(0.5 * theta);
  const double num_re = std::expm1(sigma) * std::cos(theta) - 2.0 * half_sin * half_sin;
  const double num_im = std::exp(sigma) * std::sin(theta);
  const double z_norm2 = sigma * sigma + theta * theta;
  const double phi1_re = (num_re * sigma + num_im * theta) / z_norm2;
  const double phi1_im = (num_im * sigma - num_re * theta) / z_norm2;
  k.b = phi1_im / theta;
  k.c = (k.a - phi1_re) / (theta * theta);
  return k;
}

}  // namespace

Eigen::Matrix3d sim3_v_matrix(const Eigen::Vector3d& phi, double sigma) {
  const VCoefficients k = v_coefficients(phi.norm(), sigma);
  const Eigen::Matrix3d Phi = SO3::hat(phi);
  return k.a * Eigen::Matrix3d::Identity() + k.b * Phi + k.c * Phi * Phi;
}

Sim3 Sim3::exp(const Vector7d& zeta) {
  const Eigen::Vector3d rho = zeta.head<3>();
  const Eigen::Vector3d phi = zeta.segment<3>(3);
  const double sigma = zeta(6);
  return Sim3(SO3::exp(phi), sim3_v_matrix(phi, sigma) * rho, std::exp(sigma));
}

Vector7d Sim3::log() const {
  const Eigen::Vector3d phi = R_.log();
  const double sigma = std::log(s_);
  // V is singular only at σ = 0, θ = 2πk (k ≠ 0), out of reach with θ ≤ π; a pivoted 3×3
  // solve is then as accurate as an inverse series and far simpler.
  const Eigen::Vector3d rho = sim3_v_matrix(phi, sigma).partialPivLu().solve(t_);
  Vector7d zeta;
  zeta << rho, phi, sigma;
  return zeta;
}

Sim3 Sim3::inverse() const {
  const SO3 R_inv = R_.inverse();
  const double s_inv = 1.0 / s_;
  return Sim3(R_inv, -s_inv * (R_inv * t_), s_inv);
}

Sim3 Sim3::operator*(const Sim3& other) const {
  return Sim3(R_ * other.R_, s_ * (R_ * other.t_) + t_, s_ * other.s_);
}

Eigen::Vector3d Sim3::act(const Eigen::Vector3d& x, Eigen::Matrix3d* J_point,
                          Matrix37d* J_pose) const {
  const Eigen::Matrix3d sR = s_ * R_.matrix();
  if (J_point != nullptr) *J_point = sR;
  if (J_pose != nullptr) {
    // Exp(δ)·x ≈ x + δρ + δφ × x + δσ·x, then mapped through s·R.
    J_pose->leftCols<3>() = sR;
    J_pose->middleCols<3>(3) = -sR * SO3::hat(x);
    J_pose->col(6) = sR * x;
  }
  return sR * x + t_;
}

Matrix7d Sim3::adjoint() const {
  // Conjugating the generator [σI + φ×  ρ; 0 0] by T keeps σ, rotates φ, and gives the
  // translation part s·Rρ + t × Rφ − σ·t.
  const Eigen::Matrix3d& R = R_.matrix();
  Matrix7d Ad = Matrix7d::Zero();
  Ad.block<3, 3>(0, 0) = s_ * R;
  Ad.block<3, 3>(0, 3) = SO3::hat(t_) * R;
  Ad.block<3, 1>(0, 6) = -t_;
  Ad.block<3, 3>(3, 3) = R;
  Ad(6, 6) = 1.0;
  return Ad;
}

Eigen::Matrix4d Sim3::matrix() const {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = s_ * R_.matrix();
  T.topRightCorner<3, 1>() = t_;
  return T;
}

}  // namespace srslam
