// The shared models of local/ (docs/algorithm.md §1): the motion model with its re-referencing and
// the EKF's Jacobians, and the pixel measurement of XYZ and inverse-depth entries through the
// distorted synthetic camera. Jacobians are checked against central differences of the very
// functions they belong to; the re-referencing against the absolute rotation it must preserve.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "common/camera.hpp"
#include "common/so3.hpp"
#include "datasets/synthetic_world.hpp"
#include "local/models/measurement_model.hpp"
#include "local/models/motion_model.hpp"

namespace srslam {
namespace {

constexpr double kDt = 1.0 / 30.0;

// Plain loops, not Eigen reductions (GCC 12 false -Wmaybe-uninitialized in AVX-512 kernels).
template <typename A>
double max_abs(const A& a) {
  const auto d = a.eval();
  double m = 0.0;
  for (Eigen::Index j = 0; j < d.cols(); ++j)
    for (Eigen::Index i = 0; i < d.rows(); ++i) m = std::max(m, std::abs(d(i, j)));
  return m;
}
template <typename A, typename B>
double max_abs_diff(const A& a, const B& b) {
  return max_abs((a - b).eval());
}

Eigen::Vector3d random_vector(std::mt19937_64& rng, double scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  return scale * Eigen::Vector3d(u(rng), u(rng), u(rng));
}

// A rotation vector of norm up to max_angle, uniformly distributed in direction.
Eigen::Vector3d random_rotation_vector(std::mt19937_64& rng, double max_angle) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  return max_angle * u(rng) * axis;
}

Eigen::Matrix3d random_rotation(std::mt19937_64& rng) { return SO3::exp(random_rotation_vector(rng, 3.0)).matrix(); }

Vector12d random_camera(std::mt19937_64& rng) {
  Vector12d cam;
  cam.segment<3>(kCamPos) = random_vector(rng, 2.0);
  cam.segment<3>(kCamRot) = random_rotation_vector(rng, 0.3);
  cam.segment<3>(kCamVel) = random_vector(rng, 1.0);
  cam.segment<3>(kCamAngVel) = random_rotation_vector(rng, 2.0);
  return cam;
}

// ---------------------------------------------------------------------------------------------
// Motion model

TEST(MotionModel, JacobiansMatchCentralDifferences) {
  std::mt19937_64 rng(11);
  double worst_cam = 0, worst_imp = 0;
  for (int trial = 0; trial < 50; ++trial) {
    const Vector12d cam = random_camera(rng);
    Vector6d n;
    n.head<3>() = random_vector(rng, 0.05);
    n.tail<3>() = random_vector(rng, 0.1);
    if (trial % 5 == 0) n.setZero();  // the EKF evaluates at zero impulse
    const Eigen::Matrix3d R_E = random_rotation(rng);
    // The next reference: the mean's prediction, moved a little as it is for a sigma point.
    const Eigen::Matrix3d R_E_next =
        next_reference_rotation(R_E, cam, kDt) * SO3::exp(random_rotation_vector(rng, 0.05)).matrix();

    Matrix12d J;
    Matrix12x6d G;
    const Vector12d f0 = propagate_camera(cam, n, R_E, R_E_next, kDt, &J, &G);
    // The impulse Jacobian alone takes another path for Jr(θ); it must give the same matrix.
    Matrix12x6d G_alone;
    const Vector12d f1 = propagate_camera(cam, n, R_E, R_E_next, kDt, nullptr, &G_alone);
    EXPECT_EQ(max_abs_diff(f0, f1), 0.0);
    EXPECT_LE(max_abs_diff(G, G_alone), 1e-15 * max_abs(G));

    // δφ is a vector in the state, so its columns are plain differences of its components.
    Matrix12d J_fd;
    for (int k = 0; k < 12; ++k) {
      const double h = 1e-6;
      Vector12d cp = cam, cm = cam;
      cp(k) += h;
      cm(k) -= h;
      J_fd.col(k) = (propagate_camera(cp, n, R_E, R_E_next, kDt) - propagate_camera(cm, n, R_E, R_E_next, kDt)) / (2 * h);
    }
    Matrix12x6d G_fd;
    for (int k = 0; k < 6; ++k) {
      const double h = 1e-6;
      Vector6d np = n, nm = n;
      np(k) += h;
      nm(k) -= h;
      G_fd.col(k) = (propagate_camera(cam, np, R_E, R_E_next, kDt) - propagate_camera(cam, nm, R_E, R_E_next, kDt)) / (2 * h);
    }
    const double e_cam = max_abs_diff(J, J_fd) / max_abs(J);
    const double e_imp = max_abs_diff(G, G_fd) / max_abs(G);
    worst_cam = std::max(worst_cam, e_cam);
    worst_imp = std::max(worst_imp, e_imp);
    EXPECT_LE(e_cam, 1e-6) << "trial " << trial << "\nJ\n" << J << "\nfd\n" << J_fd;
    EXPECT_LE(e_imp, 1e-6) << "trial " << trial << "\nG\n" << G << "\nfd\n" << G_fd;
  }
  std::printf("motion Jacobians: worst relative error J_camera %.2e, J_impulse %.2e\n", worst_cam, worst_imp);
}

TEST(MotionModel, ReReferencingPreservesTheAbsoluteRotation) {
  std::mt19937_64 rng(12);
  double worst = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vector12d cam = random_camera(rng);
    Vector6d n;
    n.head<3>() = random_vector(rng, 0.05);
    n.tail<3>() = random_vector(rng, 0.2);
    const Eigen::Matrix3d R_E = random_rotation(rng);
    const Eigen::Matrix3d R_abs = R_E * SO3::exp(cam.segment<3>(kCamRot)).matrix() *
                                  SO3::exp((cam.segment<3>(kCamAngVel) + 0.5 * n.tail<3>()) * kDt).matrix();
    // Any reference near the propagated rotation (within 0.5 rad) gives the same rotation back.
    const Eigen::Matrix3d R_E_next =
        next_reference_rotation(R_E, cam, kDt) * SO3::exp(random_rotation_vector(rng, 0.5)).matrix();
    const Vector12d out = propagate_camera(cam, n, R_E, R_E_next, kDt);
    const Eigen::Matrix3d R_out = R_E_next * SO3::exp(out.segment<3>(kCamRot)).matrix();
    const double e = max_abs_diff(R_out, R_abs);
    worst = std::max(worst, e);
    EXPECT_LE(e, 1e-12) << "trial " << trial;
    // The other blocks do not depend on the reference at all.
    const Vector12d out_other = propagate_camera(cam, n, R_E, R_E, kDt);
    EXPECT_EQ(max_abs_diff(out.segment<3>(kCamPos), out_other.segment<3>(kCamPos)), 0.0);
    EXPECT_EQ(max_abs_diff(out.tail<6>(), out_other.tail<6>()), 0.0);
    // The motion itself: r' = r + R (v + n_v/2) δt, v' = v + n_v, ω' = ω + n_ω.
    const Eigen::Matrix3d R = R_E * SO3::exp(cam.segment<3>(kCamRot)).matrix();
    const Eigen::Vector3d r_expected =
        cam.segment<3>(kCamPos) + R * (cam.segment<3>(kCamVel) + 0.5 * n.head<3>()) * kDt;
    EXPECT_LE(max_abs_diff(out.segment<3>(kCamPos), r_expected), 1e-14);
    EXPECT_EQ(max_abs_diff(out.segment<3>(kCamVel), (cam.segment<3>(kCamVel) + n.head<3>()).eval()), 0.0);
    EXPECT_EQ(max_abs_diff(out.segment<3>(kCamAngVel), (cam.segment<3>(kCamAngVel) + n.tail<3>()).eval()), 0.0);
    // With the mean's own reference, the mean's increment comes back at zero.
    const Vector12d at_mean = propagate_camera(cam, Vector6d::Zero(), R_E, next_reference_rotation(R_E, cam, kDt), kDt);
    EXPECT_LE(max_abs(at_mean.segment<3>(kCamRot)), 1e-14);
  }
  std::printf("re-referencing: worst |R_E' Exp(dphi') - R_E Exp(dphi) Exp(theta)| = %.2e\n", worst);
}

TEST(MotionModel, ProcessNoiseCovarianceValues) {
  MotionModelOptions o;
  o.sigma_acc_mps2 = 0.7;
  o.sigma_alpha_radps2 = 1.3;
  const double dt = 1.0 / 30.0;
  const Eigen::Matrix<double, 6, 6> Q = process_noise_covariance(o, dt);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) {
      double expected = 0.0;
      if (i == j) expected = i < 3 ? (0.7 * dt) * (0.7 * dt) : (1.3 * dt) * (1.3 * dt);
      if (i == j) {
        EXPECT_NEAR(Q(i, j), expected, 1e-15 * expected) << i;  // σ²δt² against (σδt)²: rounding only
      } else {
        EXPECT_EQ(Q(i, j), 0.0) << i << "," << j;
      }
    }
  EXPECT_NEAR(Q(0, 0), 0.49 / 900.0, 1e-18);
  EXPECT_NEAR(Q(5, 5), 1.69 / 900.0, 1e-18);
  // Zero noise is allowed and exactly zero (the linear-model test relies on it).
  o.sigma_alpha_radps2 = 0.0;
  EXPECT_EQ(max_abs(process_noise_covariance(o, dt).bottomRightCorner<3, 3>()), 0.0);
}

// ---------------------------------------------------------------------------------------------
// Measurement model

// Inverse-depth parameters [θ, φ, ρ] of the ray from anchor to X, so that
// X = anchor + m(θ, φ)/ρ with m = (cos φ sin θ, −sin φ, cos φ cos θ).
void inverse_depth_of(const Eigen::Vector3d& X, const Eigen::Vector3d& anchor, double e[6]) {
  const Eigen::Vector3d d = X - anchor;
  e[0] = std::atan2(d.x(), d.z());
  e[1] = std::atan2(-d.y(), std::hypot(d.x(), d.z()));
  e[2] = 1.0 / d.norm();
  e[3] = anchor.x();
  e[4] = anchor.y();
  e[5] = anchor.z();
}

struct MeasurementCase {
  Eigen::Matrix3d R_E;
  CameraPose pose;
  Eigen::Vector3d X;       // a point in view
  Eigen::Vector3d anchor;  // an inverse-depth anchor near the camera
};

MeasurementCase random_measurement_case(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), depth(0.8, 8.0);
  MeasurementCase c;
  c.R_E = random_rotation(rng);
  c.pose.r = random_vector(rng, 2.0);
  c.pose.dphi = random_rotation_vector(rng, 0.3);
  const Eigen::Matrix3d R = c.R_E * SO3::exp(c.pose.dphi).matrix();
  // Inside the 80° × 62° field of view, towards the corners where the distortion is strongest.
  const double z = depth(rng);
  const Eigen::Vector3d Xc(0.75 * u(rng) * z, 0.55 * u(rng) * z, z);
  c.X = R * Xc + c.pose.r;
  c.anchor = c.pose.r + random_vector(rng, 0.3);
  return c;
}

TEST(MeasurementModel, JacobiansMatchCentralDifferencesWithDistortion) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  ASSERT_NE(camera.intrinsics().k1, 0.0);
  std::mt19937_64 rng(21);
  double worst_pose = 0, worst_entry = 0;
  int checked_id_at_infinity = 0;
  for (int trial = 0; trial < 120; ++trial) {
    const MeasurementCase mc = random_measurement_case(rng);
    const bool inverse_depth = trial % 2 == 1;
    const MapEntryKind kind = inverse_depth ? MapEntryKind::inverse_depth : MapEntryKind::xyz;
    double e[6] = {mc.X.x(), mc.X.y(), mc.X.z(), 0, 0, 0};
    if (inverse_depth) inverse_depth_of(mc.X, mc.anchor, e);
    if (inverse_depth && trial % 6 == 5) {
      e[2] = 0.0;  // a point at infinity: the Jacobians must hold there too
      ++checked_id_at_infinity;
    }
    const int d = inverse_depth ? 6 : 3;

    Eigen::Vector2d uv;
    Matrix2x6d Jp, Je;
    ASSERT_TRUE(predict_pixel(camera, mc.R_E, mc.pose, kind, e, &uv, &Jp, &Je)) << "trial " << trial;

    const auto pixel = [&](const CameraPose& p, const double* entry) {
      Eigen::Vector2d out;
      EXPECT_TRUE(predict_pixel(camera, mc.R_E, p, kind, entry, &out));
      return out;
    };
    Matrix2x6d Jp_fd, Je_fd = Matrix2x6d::Zero();
    for (int k = 0; k < 6; ++k) {
      const double h = 1e-6;
      CameraPose pp = mc.pose, pm = mc.pose;
      if (k < 3) {
        pp.r(k) += h;
        pm.r(k) -= h;
      } else {
        pp.dphi(k - 3) += h;  // δφ differenced as the vector it is in the state
        pm.dphi(k - 3) -= h;
      }
      Jp_fd.col(k) = (pixel(pp, e) - pixel(pm, e)) / (2 * h);
    }
    for (int k = 0; k < d; ++k) {
      const double h = 1e-6;
      double ep[6], em[6];
      std::copy(e, e + 6, ep);
      std::copy(e, e + 6, em);
      ep[k] += h;
      em[k] -= h;
      Je_fd.col(k) = (pixel(mc.pose, ep) - pixel(mc.pose, em)) / (2 * h);
    }
    const double ep_rel = max_abs_diff(Jp, Jp_fd) / max_abs(Jp);
    const double ee_rel = max_abs_diff(Je.leftCols(d), Je_fd.leftCols(d)) / max_abs(Je.leftCols(d));
    worst_pose = std::max(worst_pose, ep_rel);
    worst_entry = std::max(worst_entry, ee_rel);
    EXPECT_LE(ep_rel, 1e-6) << "trial " << trial << "\nJ_pose\n" << Jp << "\nfd\n" << Jp_fd;
    EXPECT_LE(ee_rel, 1e-6) << "trial " << trial << "\nJ_entry\n" << Je << "\nfd\n" << Je_fd;
    if (!inverse_depth) {
      EXPECT_EQ(max_abs(Je.rightCols<3>()), 0.0);  // unused columns are zero
    }
  }
  EXPECT_GT(checked_id_at_infinity, 5);
  std::printf("pixel Jacobians: worst relative error J_pose %.2e, J_entry %.2e\n", worst_pose, worst_entry);
}

TEST(MeasurementModel, ProjectEntryEqualsPredictPixelExactly) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  std::mt19937_64 rng(22);
  for (int trial = 0; trial < 200; ++trial) {
    const MeasurementCase mc = random_measurement_case(rng);
    const MapEntryKind kind = trial % 2 ? MapEntryKind::inverse_depth : MapEntryKind::xyz;
    double e[6] = {mc.X.x(), mc.X.y(), mc.X.z(), 0, 0, 0};
    if (kind == MapEntryKind::inverse_depth) inverse_depth_of(mc.X, mc.anchor, e);
    const Eigen::Matrix3d R = mc.R_E * SO3::exp(mc.pose.dphi).matrix();
    Eigen::Vector2d a, b, c;
    Matrix2x6d Jp, Je;
    ASSERT_TRUE(project_entry(camera, R, mc.pose.r, kind, e, &a));
    ASSERT_TRUE(predict_pixel(camera, mc.R_E, mc.pose, kind, e, &b));
    ASSERT_TRUE(predict_pixel(camera, mc.R_E, mc.pose, kind, e, &c, &Jp, &Je));
    // Bit for bit: the unscented filters use one, the EKF the other, on the same model.
    EXPECT_EQ(a.x(), b.x());
    EXPECT_EQ(a.y(), b.y());
    EXPECT_EQ(b.x(), c.x());
    EXPECT_EQ(b.y(), c.y());
  }
  // Behind the camera: both refuse.
  const MeasurementCase mc = random_measurement_case(rng);
  const Eigen::Matrix3d R = mc.R_E * SO3::exp(mc.pose.dphi).matrix();
  const Eigen::Vector3d behind = mc.pose.r - (mc.X - mc.pose.r);
  Eigen::Vector2d uv;
  EXPECT_FALSE(project_entry(camera, R, mc.pose.r, MapEntryKind::xyz, behind.data(), &uv));
  EXPECT_FALSE(predict_pixel(camera, mc.R_E, mc.pose, MapEntryKind::xyz, behind.data(), &uv));
}

TEST(MeasurementModel, InverseDepthAtInfinityIsTheLimitOfLargeDepth) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  std::mt19937_64 rng(23);
  for (int trial = 0; trial < 50; ++trial) {
    const MeasurementCase mc = random_measurement_case(rng);
    double e[6];
    inverse_depth_of(mc.X, mc.anchor, e);
    e[2] = 0.0;
    Eigen::Vector2d uv_inf;
    ASSERT_TRUE(predict_pixel(camera, mc.R_E, mc.pose, MapEntryKind::inverse_depth, e, &uv_inf)) << trial;
    ASSERT_TRUE(uv_inf.allFinite());
    // The same direction at depth 1/ρ, as an XYZ point: the pixel converges linearly in ρ.
    double previous = 0;
    for (const double rho : {1e-2, 1e-4, 1e-6, 1e-8}) {
      const Eigen::Vector3d X = mc.anchor + inverse_depth_ray(e[0], e[1]) / rho;
      Eigen::Vector2d uv;
      ASSERT_TRUE(predict_pixel(camera, mc.R_E, mc.pose, MapEntryKind::xyz, X.data(), &uv)) << trial << " " << rho;
      const double gap = (uv - uv_inf).norm();
      if (rho == 1e-2) {
        previous = gap;
        EXPECT_GT(gap, 1e-4);  // the camera is off the anchor, so there is parallax to lose
        continue;
      }
      // Shrinks ~100× per step until rounding of the huge coordinates (~1e8 ε) takes over.
      EXPECT_LE(gap, std::max(0.02 * previous, 1e-6)) << trial << " rho " << rho;
      previous = gap;
    }
    EXPECT_LE(previous, 1e-6);
  }
}

TEST(MeasurementModel, EntryToPointProjectsLikeTheInverseDepthEntry) {
  const PinholeRadTanCamera camera(synthetic_camera(true));
  std::mt19937_64 rng(24);
  double worst = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const MeasurementCase mc = random_measurement_case(rng);
    double e[6];
    inverse_depth_of(mc.X, mc.anchor, e);
    const Eigen::Vector3d X = entry_to_point(MapEntryKind::inverse_depth, e);
    EXPECT_LE((X - mc.X).norm(), 1e-12 * (1 + mc.X.norm()));  // the parametrisation round-trips
    Eigen::Vector2d a, b;
    ASSERT_TRUE(predict_pixel(camera, mc.R_E, mc.pose, MapEntryKind::inverse_depth, e, &a));
    ASSERT_TRUE(predict_pixel(camera, mc.R_E, mc.pose, MapEntryKind::xyz, X.data(), &b));
    worst = std::max(worst, (a - b).norm());
    EXPECT_LE((a - b).norm(), 1e-9) << trial;
    // XYZ entries are the point itself.
    const Eigen::Vector3d Y = entry_to_point(MapEntryKind::xyz, mc.X.data());
    EXPECT_EQ(max_abs_diff(Y, mc.X), 0.0);
  }
  std::printf("entry_to_point: worst pixel gap %.2e px\n", worst);
}

}  // namespace
}  // namespace srslam
