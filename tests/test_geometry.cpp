// Lie-group geometry of common/: SO3, SE3, Sim3.
//
// The exponentials are checked against an independent matrix exponential of the 4×4
// generator (Taylor series with scaling and squaring), so a wrong closed form, series or
// threshold fails here rather than only failing to invert itself. Jacobians are checked
// against central differences.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "common/se3.hpp"
#include "common/sim3.hpp"
#include "common/so3.hpp"
#include "tests/support/numeric_support.hpp"

namespace srslam {
namespace {


// Frobenius norm of a 4×4, by the same plain loop for the same reason.
double size4(const Eigen::Matrix4d& M) {
  double sum = 0.0;
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 4; ++i) sum += M(i, j) * M(i, j);
  return std::sqrt(sum);
}

// e^M by scaling and squaring; 30 Taylor terms on a matrix of norm ≤ 1/2 leave < 1e-40.
Eigen::Matrix4d reference_expm(const Eigen::Matrix4d& M) {
  const double norm = M.cwiseAbs().rowwise().sum().maxCoeff();
  const int squarings = norm > 0.5 ? static_cast<int>(std::ceil(std::log2(norm / 0.5))) : 0;
  const Eigen::Matrix4d A = M / std::ldexp(1.0, squarings);
  Eigen::Matrix4d term = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d sum = Eigen::Matrix4d::Identity();
  for (int k = 1; k <= 30; ++k) {
    term = term * A / k;
    sum += term;
  }
  for (int i = 0; i < squarings; ++i) sum = sum * sum;
  return sum;
}

Eigen::Matrix4d sim3_generator(const Vector7d& zeta) {
  Eigen::Matrix4d G = Eigen::Matrix4d::Zero();
  G.topLeftCorner<3, 3>() = zeta(6) * Eigen::Matrix3d::Identity() + SO3::hat(zeta.segment<3>(3));
  G.topRightCorner<3, 1>() = zeta.head<3>();
  return G;
}

Eigen::Matrix4d se3_generator(const Vector6d& xi) {
  Vector7d zeta;
  zeta << xi, 0.0;
  return sim3_generator(zeta);
}

Eigen::Vector3d unit(double x, double y, double z) { return Eigen::Vector3d(x, y, z).normalized(); }

// Draws are sequenced, never passed as several arguments of one call: the samples must not
// depend on the compiler's order of evaluation.
Eigen::Vector3d random_unit(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v(i) = normal(rng);
  return v.normalized();
}

// Angle uniform in [0, max_angle): covers the middle of the range, not just small rotations.
Eigen::Vector3d random_rotation_vector(std::mt19937& rng, double max_angle) {
  std::uniform_real_distribution<double> angle(0.0, max_angle);
  return angle(rng) * random_unit(rng);
}

// Uniform over rotations.
Eigen::Quaterniond random_quaternion(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  Eigen::Vector4d c;
  for (int i = 0; i < 4; ++i) c(i) = normal(rng);
  return Eigen::Quaterniond(c(0), c(1), c(2), c(3));
}

Eigen::Vector3d random_vector(std::mt19937& rng, double half_width) {
  std::uniform_real_distribution<double> u(-half_width, half_width);
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v(i) = u(rng);
  return v;
}

// Angles at and around every branch of the implementation, and the limits 0 and π.
const std::vector<double> kEdgeAngles = {
    0.0, 1e-10, 1e-5, 9e-5, 1e-4, 2e-4, 0.1 - 1e-12, 0.1 + 1e-12, 1.0,
    2.0 * kPi / 3.0 - 1e-12, 2.0 * kPi / 3.0 + 1e-12, kPi - 1e-6, kPi - 1e-7, kPi};
const std::vector<Eigen::Vector3d> kEdgeAxes = {unit(1, 0, 0), unit(0, 0, 1), unit(1, 2, 3),
                                                unit(-0.3, 0.9, 0.1)};

// Log at exactly π has two valid answers.
bool angle_is_pi(double angle) { return angle > kPi - 1e-12; }

// ---------------------------------------------------------------- SO3

TEST(SO3, ExpMatchesMatrixExponential) {
  std::mt19937 rng(1);
  std::vector<Eigen::Vector3d> samples;
  for (double a : kEdgeAngles)
    for (const auto& n : kEdgeAxes) samples.push_back(a * n);
  for (int i = 0; i < 200; ++i) samples.push_back(random_rotation_vector(rng, 2.0 * kPi));
  for (const auto& w : samples) {
    const Eigen::Matrix3d R = SO3::exp(w).matrix();
    const Eigen::Matrix3d ref = reference_expm(se3_generator((Vector6d() << 0, 0, 0, w).finished()))
                                    .topLeftCorner<3, 3>();
    EXPECT_LT(max_abs_diff(R, ref), 1e-14) << "w = " << w.transpose();
    EXPECT_LT(max_abs_diff(R.transpose() * R, Eigen::Matrix3d::Identity()), 4e-15);
    EXPECT_NEAR(R.determinant(), 1.0, 4e-15);
  }
}

TEST(SO3, LogInvertsExpAtEdgeAngles) {
  for (double a : kEdgeAngles) {
    for (const auto& n : kEdgeAxes) {
      const Eigen::Vector3d w = a * n;
      const SO3 R = SO3::exp(w);
      const Eigen::Vector3d back = R.log();
      // Relative: at tiny angles an absolute bound would let a dropped series term through.
      const double tol = 2e-15 * a;
      if (angle_is_pi(a)) {
        EXPECT_LE(std::min(max_abs_diff(back, w), max_abs_diff(back, -w)), tol) << a;
      } else {
        EXPECT_LE(max_abs_diff(back, w), tol) << "angle " << a << " axis " << n.transpose();
      }
      // The near-π requirement: the rotation must come back exactly, not just its angle.
      EXPECT_LT(max_abs_diff(SO3::exp(back).matrix(), R.matrix()), 4e-15) << a;
    }
  }
}

TEST(SO3, ExpLogRoundTripRandom) {
  std::mt19937 rng(2);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d w = random_rotation_vector(rng, kPi);
    EXPECT_LT(max_abs_diff(SO3::exp(w).log(), w), 1e-13) << w.transpose();
    // Arbitrary rotations, from a generic quaternion: exp(log(R)) = R.
    const SO3 R = SO3::from_quaternion(random_quaternion(rng));
    EXPECT_LE(R.log().norm(), kPi + 1e-15);
    EXPECT_LT(max_abs_diff(SO3::exp(R.log()).matrix(), R.matrix()), 4e-15);
  }
}

// Central differences of Log(Exp(w)⁻¹·Exp(w + δ)) (right) or Log(Exp(w + δ)·Exp(w)⁻¹) (left).
Eigen::Matrix3d numeric_jacobian(const Eigen::Vector3d& w, bool right) {
  const double h = 1e-6;
  const SO3 R_inv = SO3::exp(w).inverse();
  const auto relative = [&](const Eigen::Vector3d& v) {
    return (right ? R_inv * SO3::exp(v) : SO3::exp(v) * R_inv).log();
  };
  Eigen::Matrix3d J;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d d = h * Eigen::Vector3d::Unit(i);
    J.col(i) = (relative(w + d) - relative(w - d)) / (2 * h);
  }
  return J;
}

TEST(SO3, JacobiansMatchNumericalDifferentiation) {
  std::mt19937 rng(3);
  std::vector<Eigen::Vector3d> samples;
  for (double a : kEdgeAngles) samples.push_back(a * unit(1, 2, 3));
  for (int i = 0; i < 100; ++i) samples.push_back(random_rotation_vector(rng, kPi));
  for (const auto& w : samples) {
    const Eigen::Matrix3d Jr = so3_right_jacobian(w);
    const Eigen::Matrix3d Jl = so3_left_jacobian(w);
    EXPECT_LT(max_abs_diff(Jr, numeric_jacobian(w, true)), 1e-7) << w.transpose();
    EXPECT_LT(max_abs_diff(Jl, numeric_jacobian(w, false)), 1e-7) << w.transpose();
    Eigen::Matrix3d J_from_exp;
    const SO3 R = SO3::exp(w, &J_from_exp);
    EXPECT_LT(max_abs_diff(J_from_exp, Jr), 1e-15);
    EXPECT_LT(max_abs_diff(Jl, so3_right_jacobian(-w)), 1e-15);
    EXPECT_LT(max_abs_diff(Jl, R.matrix() * Jr), 1e-14);
    EXPECT_LT(max_abs_diff(so3_right_jacobian_inverse(w) * Jr, Eigen::Matrix3d::Identity()), 1e-13);
    EXPECT_LT(max_abs_diff(so3_left_jacobian_inverse(w) * Jl, Eigen::Matrix3d::Identity()), 1e-13);
  }
}

TEST(SO3, ComposeInverseAdjointHatVee) {
  std::mt19937 rng(4);
  for (int i = 0; i < 100; ++i) {
    const SO3 A = SO3::exp(random_rotation_vector(rng, kPi));
    const SO3 B = SO3::exp(random_rotation_vector(rng, kPi));
    const Eigen::Vector3d x = random_vector(rng, 3.0);
    const Eigen::Vector3d w = random_rotation_vector(rng, kPi);
    EXPECT_LT(max_abs_diff((A * A.inverse()).matrix(), Eigen::Matrix3d::Identity()), 4e-15);
    EXPECT_LT(max_abs_diff((A * B).inverse().matrix(), (B.inverse() * A.inverse()).matrix()), 4e-15);
    EXPECT_LT(max_abs_diff((A * B) * x, A * (B * x)), 1e-14);
    EXPECT_LT(max_abs_diff((A * SO3::exp(w) * A.inverse()).matrix(), SO3::exp(A.adjoint() * w).matrix()),
              1e-14);
    EXPECT_LT(max_abs_diff(SO3::hat(w) * x, w.cross(x)), 4e-16 * w.norm() * x.norm());
    EXPECT_EQ(max_abs_diff(SO3::vee(SO3::hat(w)), w), 0.0);
  }
}

TEST(SO3, QuaternionRoundTrip) {
  std::mt19937 rng(5);
  std::vector<Eigen::Vector3d> samples;
  for (double a : kEdgeAngles) samples.push_back(a * unit(-0.3, 0.9, 0.1));
  for (int i = 0; i < 200; ++i) samples.push_back(random_rotation_vector(rng, kPi));
  for (const auto& w : samples) {
    const SO3 R = SO3::exp(w);
    const Eigen::Quaterniond q = R.quaternion();
    EXPECT_GE(q.w(), 0.0);
    EXPECT_NEAR(q.norm(), 1.0, 4e-16);
    EXPECT_LT(max_abs_diff(SO3::from_quaternion(q).matrix(), R.matrix()), 4e-15);
    // The same rotation, built by Eigen from the axis-angle.
    const double angle = w.norm();
    const Eigen::Vector3d axis = angle > 0 ? Eigen::Vector3d(w / angle) : Eigen::Vector3d::UnitX();
    EXPECT_LT(max_abs_diff(R.matrix(), Eigen::AngleAxisd(angle, axis).toRotationMatrix()), 4e-15);
  }
  for (int i = 0; i < 200; ++i) {
    const Eigen::Quaterniond q = random_quaternion(rng);
    const Eigen::Quaterniond back = SO3::from_quaternion(q).quaternion();
    const Eigen::Vector4d unit_q = q.coeffs().normalized() * (q.w() < 0 ? -1.0 : 1.0);
    EXPECT_LT(max_abs_diff(back.coeffs(), unit_q), 4e-15);
  }
}

TEST(SO3, NearestProjectsOntoRotations) {
  std::mt19937 rng(6);
  std::normal_distribution<double> noise(0.0, 1e-3);
  for (int i = 0; i < 50; ++i) {
    const SO3 R = SO3::exp(random_rotation_vector(rng, kPi));
    Eigen::Matrix3d M = R.matrix();
    for (int k = 0; k < 9; ++k) M.data()[k] += noise(rng);
    const Eigen::Matrix3d P = SO3::nearest(M).matrix();
    EXPECT_LT(max_abs_diff(P.transpose() * P, Eigen::Matrix3d::Identity()), 1e-14);
    EXPECT_NEAR(P.determinant(), 1.0, 1e-14);
    EXPECT_LT(max_abs_diff(P, R.matrix()), 1e-2);
    EXPECT_LT(max_abs_diff(SO3::nearest(R.matrix()).matrix(), R.matrix()), 1e-14);
    // A reflection has no rotation at distance 0; the projection must still be proper.
    EXPECT_NEAR(SO3::nearest(-R.matrix()).matrix().determinant(), 1.0, 1e-14);
  }
}

// ---------------------------------------------------------------- SE3

std::vector<Vector6d> se3_samples(unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<Vector6d> samples;
  for (double a : kEdgeAngles)
    for (const auto& n : kEdgeAxes) samples.push_back((Vector6d() << 0.4, -1.3, 2.0, a * n).finished());
  samples.push_back(Vector6d::Zero());
  for (int i = 0; i < 200; ++i)
    samples.push_back((Vector6d() << random_vector(rng, 2.0), random_rotation_vector(rng, kPi)).finished());
  return samples;
}

TEST(SE3, ExpMatchesMatrixExponentialAndLogInverts) {
  for (const auto& xi : se3_samples(10)) {
    const SE3 T = SE3::exp(xi);
    EXPECT_LT(max_abs_diff(T.matrix(), reference_expm(se3_generator(xi))), 1e-13) << xi.transpose();
    const Vector6d back = T.log();
    if (!angle_is_pi(xi.tail<3>().norm())) {
      EXPECT_LT(max_abs_diff(back, xi), 1e-12) << xi.transpose();
    }
    EXPECT_LT(max_abs_diff(SE3::exp(back).matrix(), T.matrix()), 1e-14) << xi.transpose();
  }
}

TEST(SE3, AdjointConjugatesTheExponential) {
  const std::vector<Vector6d> poses = se3_samples(11);
  const std::vector<Vector6d> tangents = se3_samples(12);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const SE3 T = SE3::exp(poses[i]);
    const Vector6d& xi = tangents[tangents.size() - 1 - i];
    EXPECT_LT(max_abs_diff((T * SE3::exp(xi) * T.inverse()).matrix(), SE3::exp(T.adjoint() * xi).matrix()),
              1e-12);
  }
}

TEST(SE3, ComposeAndInverse) {
  const std::vector<Vector6d> samples = se3_samples(13);
  std::mt19937 rng(14);
  for (std::size_t i = 0; i + 1 < samples.size(); ++i) {
    const SE3 A = SE3::exp(samples[i]);
    const SE3 B = SE3::exp(samples[i + 1]);
    const Eigen::Vector3d x = random_vector(rng, 3.0);
    EXPECT_LT(max_abs_diff((A * A.inverse()).matrix(), Eigen::Matrix4d::Identity()), 1e-14);
    EXPECT_LT(max_abs_diff((A * B).matrix(), A.matrix() * B.matrix()), 1e-14);
    EXPECT_LT(max_abs_diff((A * B).inverse().matrix(), (B.inverse() * A.inverse()).matrix()), 1e-14);
    EXPECT_LT(max_abs_diff(A.inverse().matrix(), A.matrix().inverse()), 1e-13);
    EXPECT_LT(max_abs_diff((A * B) * x, A * (B * x)), 1e-13);
    EXPECT_LT(max_abs_diff(A.inverse() * (A * x), x), 1e-14);
    EXPECT_LT(max_abs_diff((A * B).adjoint(), A.adjoint() * B.adjoint()), 1e-13);
  }
}

TEST(SE3, PointJacobiansMatchCentralDifferences) {
  std::mt19937 rng(15);
  const double h = 1e-6;
  for (const auto& xi : se3_samples(16)) {
    const SE3 T = SE3::exp(xi);
    const Eigen::Vector3d x = random_vector(rng, 4.0);
    Eigen::Matrix3d J_point;
    Matrix36d J_pose;
    EXPECT_LT(max_abs_diff(T.act(x, &J_point, &J_pose), T * x), 1e-15);
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d d = h * Eigen::Vector3d::Unit(i);
      EXPECT_LT(max_abs_diff(J_point.col(i), (T * (x + d) - T * (x - d)) / (2 * h)), 1e-7);
    }
    for (int i = 0; i < 6; ++i) {
      const Vector6d d = h * Vector6d::Unit(i);
      const Eigen::Vector3d numeric = ((T * SE3::exp(d)) * x - (T * SE3::exp(-d)) * x) / (2 * h);
      EXPECT_LT(max_abs_diff(J_pose.col(i), numeric), 1e-7) << "column " << i;
    }
  }
}

// ---------------------------------------------------------------- Sim3

// Log-scales around every regime of the V matrix: σ = 0, tiny, the moment-series
// boundary |σ| = 2, and large scale changes both ways.
const std::vector<double> kEdgeSigmas = {0.0, 1e-12, -1e-10, 1e-5, -1e-5, 0.3, -0.7,
                                         2.0, -2.0, 2.0 + 1e-12, -2.0 - 1e-12, 5.0, -8.0};

std::vector<Vector7d> sim3_samples(unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<Vector7d> samples;
  for (double sigma : kEdgeSigmas)
    for (double a : kEdgeAngles)
      samples.push_back((Vector7d() << 0.4, -1.3, 2.0, a * unit(1, 2, 3), sigma).finished());
  samples.push_back(Vector7d::Zero());
  std::uniform_real_distribution<double> log_scale(-3.0, 3.0);
  for (int i = 0; i < 200; ++i)
    samples.push_back(
        (Vector7d() << random_vector(rng, 2.0), random_rotation_vector(rng, kPi), log_scale(rng)).finished());
  return samples;
}

TEST(Sim3, ExpMatchesMatrixExponentialAndLogInverts) {
  for (const auto& zeta : sim3_samples(20)) {
    const Sim3 T = Sim3::exp(zeta);
    const Eigen::Matrix4d ref = reference_expm(sim3_generator(zeta));
    EXPECT_LT(max_abs_diff(T.matrix(), ref), 1e-13 * size4(ref)) << zeta.transpose();
    const Vector7d back = T.log();
    if (!angle_is_pi(zeta.segment<3>(3).norm())) {
      EXPECT_LT(max_abs_diff(back, zeta), 1e-12) << zeta.transpose();
    }
    EXPECT_LT(max_abs_diff(Sim3::exp(back).matrix(), T.matrix()), 1e-13 * size4(ref)) << zeta.transpose();
  }
}

TEST(Sim3, ReducesToSE3AtUnitScale) {
  for (const auto& xi : se3_samples(21)) {
    const Vector7d zeta = (Vector7d() << xi, 0.0).finished();
    EXPECT_LT(max_abs_diff(Sim3::exp(zeta).matrix(), SE3::exp(xi).matrix()), 1e-14) << xi.transpose();
    EXPECT_LT(max_abs_diff(sim3_v_matrix(xi.tail<3>(), 0.0), so3_left_jacobian(xi.tail<3>())), 1e-14);
    const Sim3 S = Sim3::from_se3(SE3::exp(xi));
    EXPECT_EQ(S.scale(), 1.0);
    EXPECT_EQ(max_abs_diff(S.matrix(), SE3::exp(xi).matrix()), 0.0);
  }
}

// The top-right block of e^G, with ρ = e_i, is column i of V: a reference for V that shares
// none of its branches. Checked right at each branch boundary, from both sides.
Eigen::Matrix3d reference_v_matrix(const Eigen::Vector3d& phi, double sigma) {
  Eigen::Matrix3d V;
  for (int i = 0; i < 3; ++i) {
    const Vector7d zeta = (Vector7d() << Eigen::Vector3d::Unit(i), phi, sigma).finished();
    V.col(i) = reference_expm(sim3_generator(zeta)).topRightCorner<3, 1>();
  }
  return V;
}

TEST(Sim3, VMatrixIsAccurateAtBranchBoundaries) {
  const Eigen::Vector3d n = unit(1, 2, 3);
  std::vector<std::pair<double, double>> theta_sigma;
  for (double sigma : kEdgeSigmas)
    for (double theta : {0.1 * (1 - 1e-14), 0.1 * (1 + 1e-14)}) theta_sigma.emplace_back(theta, sigma);
  for (double theta : {0.0, 1e-6, 0.05, 0.0999})
    for (double sigma : {2.0 * (1 - 1e-15), 2.0 * (1 + 1e-15), -2.0 * (1 - 1e-15), -2.0 * (1 + 1e-15)})
      theta_sigma.emplace_back(theta, sigma);
  for (const auto& [theta, sigma] : theta_sigma) {
    const Eigen::Matrix3d ref = reference_v_matrix(theta * n, sigma);
    // The bound is the reference's own rounding (its squarings); against a 40-digit quadrature
    // sim3_v_matrix is within 1.2e-16 relative at these points.
    EXPECT_LT(max_abs_diff(sim3_v_matrix(theta * n, sigma), ref), 4e-15 * ref.norm())
        << "theta " << theta << " sigma " << sigma;
  }
}

// With φ = θ·e_z, V(0,0) = ∫e^{uσ}cos(uθ), V(1,0) = ∫e^{uσ}sin(uθ), V(2,2) = ∫e^{uσ}, here
// from (e^z − 1)/z evaluated with 50 digits (mpmath) at exactly these doubles. Tighter than
// the Taylor reference can be: it sees the last series terms and the boundary rounding.
TEST(Sim3, VMatrixMatchesHighPrecisionValues) {
  struct Golden {
    double theta, sigma, v00, v10, v22;
  };
  const Golden golden[] = {
      {0.099999999999999, 2.0, 3.1865463001080118882, 0.20951004307026246754, 3.1945280494653251136},
      {0.100000000000001, 2.0, 3.1865463001080115694, 0.20951004307026664575, 3.1945280494653251136},
      {0.099999999999999, 5.0, 29.381855926450472897, 2.3756814311828722746, 29.482631820515320684},
      {0.05, -2.000000000000002, 0.43223133004498955679, 0.0074238107365358080948, 0.43233235838169332432},
      {0.0999, 1.999999999999998, 3.1865622465085990255, 0.20930096493919052836, 3.1945280494653209224},
      {1e-05, 1e-05, 1.0000049999999999167, 5.0000333334166670757e-6, 1.0000050000166667083},
      {1e-10, -0.7, 0.71916385172655785026, 3.1796935419306905104e-11, 0.71916385172655785026},
      {0.0, 2.000000000000002, 3.1945280494653297705, 0.0, 3.1945280494653297705},
      {1.0, -8.0, 0.12305895803410401336, 0.015347084495779580223, 0.12495806717151218602},
      {3.141592653589793, 0.3, -0.070781691107700401328, 0.7412241359753791341, 1.1661960252533436731},
      {0.10000001, 1e-08, 0.99833417112278834424, 0.049958352540249434155, 1.0000000050000000167},
      {0.1234567, 1e-05, 0.99746665669136080949, 0.06165039770635516556, 1.0000050000166667083},
  };
  for (const Golden& g : golden) {
    const Eigen::Matrix3d V = sim3_v_matrix(Eigen::Vector3d(0.0, 0.0, g.theta), g.sigma);
    const double tol = 4e-16 * Eigen::Vector3d(g.v00, g.v10, g.v22).norm();
    EXPECT_NEAR(V(0, 0), g.v00, tol) << g.theta << " " << g.sigma;
    EXPECT_NEAR(V(1, 1), g.v00, tol) << g.theta << " " << g.sigma;
    EXPECT_NEAR(V(1, 0), g.v10, tol) << g.theta << " " << g.sigma;
    EXPECT_NEAR(V(0, 1), -g.v10, tol) << g.theta << " " << g.sigma;
    EXPECT_NEAR(V(2, 2), g.v22, tol) << g.theta << " " << g.sigma;
  }
}

TEST(Sim3, AdjointConjugatesTheExponential) {
  const std::vector<Vector7d> poses = sim3_samples(22);
  const std::vector<Vector7d> tangents = sim3_samples(23);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const Sim3 T = Sim3::exp(poses[i]);
    const Vector7d& zeta = tangents[tangents.size() - 1 - i];
    const Eigen::Matrix4d lhs = (T * Sim3::exp(zeta) * T.inverse()).matrix();
    EXPECT_LT(max_abs_diff(lhs, Sim3::exp(T.adjoint() * zeta).matrix()), 1e-12 * size4(lhs))
        << poses[i].transpose() << " | " << zeta.transpose();
  }
}

TEST(Sim3, ComposeAndInverse) {
  const std::vector<Vector7d> samples = sim3_samples(24);
  std::mt19937 rng(25);
  for (std::size_t i = 0; i + 1 < samples.size(); ++i) {
    const Sim3 A = Sim3::exp(samples[i]);
    const Sim3 B = Sim3::exp(samples[i + 1]);
    const Eigen::Vector3d x = random_vector(rng, 3.0);
    // Rounding in these products scales with the sizes of all four factors involved.
    const double size =
        size4(A.matrix()) * size4(B.matrix()) * size4(A.inverse().matrix()) * size4(B.inverse().matrix());
    EXPECT_LT(max_abs_diff((A * A.inverse()).matrix(), Eigen::Matrix4d::Identity()), 1e-15 * size);
    EXPECT_LT(max_abs_diff((A * B).matrix(), A.matrix() * B.matrix()), 1e-15 * size);
    EXPECT_LT(max_abs_diff(A.inverse().matrix(), A.matrix().inverse()), 1e-15 * size);
    EXPECT_LT(max_abs_diff((A * B).inverse().matrix(), (B.inverse() * A.inverse()).matrix()), 1e-15 * size);
    EXPECT_LT(max_abs_diff((A * B) * x, A * (B * x)), 1e-14 * size);
    EXPECT_LT(max_abs_diff(A.inverse() * (A * x), x), 1e-14 * size);
    EXPECT_LT(max_abs_diff((A * B).adjoint(), A.adjoint() * B.adjoint()), 1e-14 * size);
  }
}

TEST(Sim3, PointJacobiansMatchCentralDifferences) {
  std::mt19937 rng(26);
  const double h = 1e-6;
  for (const auto& zeta : sim3_samples(27)) {
    const Sim3 T = Sim3::exp(zeta);
    const Eigen::Vector3d x = random_vector(rng, 4.0);
    Eigen::Matrix3d J_point;
    Matrix37d J_pose;
    const Eigen::Vector3d y = T.act(x, &J_point, &J_pose);
    EXPECT_LT(max_abs_diff(y, T * x), 1e-15 * (1 + y.norm()));
    const double size = 1 + T.scale();
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d d = h * Eigen::Vector3d::Unit(i);
      EXPECT_LT(max_abs_diff(J_point.col(i), (T * (x + d) - T * (x - d)) / (2 * h)), 1e-7 * size);
    }
    for (int i = 0; i < 7; ++i) {
      const Vector7d d = h * Vector7d::Unit(i);
      const Eigen::Vector3d numeric = ((T * Sim3::exp(d)) * x - (T * Sim3::exp(-d)) * x) / (2 * h);
      EXPECT_LT(max_abs_diff(J_pose.col(i), numeric), 1e-7 * size) << "column " << i;
    }
  }
}

}  // namespace
}  // namespace srslam
