#include "common/camera.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "common/error.hpp"

namespace srslam {
namespace {

// The desk dataset's calibration, copied so these tests do not depend on the data directory.
CameraIntrinsics desk_intrinsics() {
  CameraIntrinsics c;
  c.fx = 525.060143;
  c.fy = 524.245488;
  c.cx = 308.649343;
  c.cy = 236.536005;
  c.k1 = 0.1117105;
  c.k2 = -0.2132030;
  c.k3 = 0.0435855;
  c.width = 640;
  c.height = 480;
  return c;
}

// A wide-angle barrel lens with tangential terms, so every coefficient is exercised.
CameraIntrinsics strong_intrinsics() {
  CameraIntrinsics c;
  c.fx = 400.0;
  c.fy = 410.0;
  c.cx = 330.0;
  c.cy = 245.0;
  c.k1 = -0.28;
  c.k2 = 0.09;
  c.p1 = 1.2e-3;
  c.p2 = -8e-4;
  c.k3 = -0.01;
  c.width = 640;
  c.height = 480;
  return c;
}

std::vector<CameraIntrinsics> test_lenses() { return {desk_intrinsics(), strong_intrinsics()}; }

cv::Matx33d opencv_K(const CameraIntrinsics& c) {
  return {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
}

cv::Mat opencv_dist(const CameraIntrinsics& c) {
  return (cv::Mat_<double>(1, 5) << c.k1, c.k2, c.p1, c.p2, c.k3);
}

// Points spread over the field of view and a little beyond, at depths from 0.2 to 50.
std::vector<Eigen::Vector3d> random_points_in_view(std::mt19937& rng, int count) {
  std::uniform_real_distribution<double> x_dist(-0.8, 0.8), y_dist(-0.65, 0.65);
  std::uniform_real_distribution<double> depth_dist(0.2, 50.0);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < count; ++i) {
    const double z = depth_dist(rng);
    points.emplace_back(x_dist(rng) * z, y_dist(rng) * z, z);
  }
  return points;
}

// Pixel grid over the whole image, including the outer edges of the border pixels.
std::vector<Eigen::Vector2d> pixel_grid(const CameraIntrinsics& c, double step) {
  std::vector<Eigen::Vector2d> pixels;
  for (double v = -0.5; v <= c.height - 0.5 + 1e-12; v += step) {
    for (double u = -0.5; u <= c.width - 0.5 + 1e-12; u += step) pixels.emplace_back(u, v);
  }
  pixels.emplace_back(c.width - 0.5, c.height - 0.5);
  pixels.emplace_back(c.cx, c.cy);
  return pixels;
}

TEST(PinholeRadTanCamera, ProjectMatchesOpenCV) {
  std::mt19937 rng(7);
  for (const CameraIntrinsics& c : test_lenses()) {
    const PinholeRadTanCamera camera(c);
    const std::vector<Eigen::Vector3d> points = random_points_in_view(rng, 2000);
    std::vector<cv::Point3d> cv_points;
    for (const Eigen::Vector3d& p : points) cv_points.emplace_back(p.x(), p.y(), p.z());
    std::vector<cv::Point2d> cv_pixels;
    cv::projectPoints(cv_points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), opencv_K(c),
                      opencv_dist(c), cv_pixels);
    for (size_t i = 0; i < points.size(); ++i) {
      Eigen::Vector2d uv;
      ASSERT_TRUE(camera.project(points[i], &uv)) << points[i].transpose();
      EXPECT_NEAR(uv.x(), cv_pixels[i].x, 1e-9);
      EXPECT_NEAR(uv.y(), cv_pixels[i].y, 1e-9);
    }
  }
}

TEST(PinholeRadTanCamera, TemplateHelperMatchesClass) {
  std::mt19937 rng(11);
  const PinholeRadTanCamera camera(strong_intrinsics());
  float pinhole_f[4], dist_f[5];
  for (int i = 0; i < 4; ++i) pinhole_f[i] = static_cast<float>(camera.pinhole4()[i]);
  for (int i = 0; i < 5; ++i) dist_f[i] = static_cast<float>(camera.dist5()[i]);
  for (const Eigen::Vector3d& p : random_points_in_view(rng, 200)) {
    Eigen::Vector2d uv;
    ASSERT_TRUE(camera.project(p, &uv));
    double uv_template[2];
    project_pinhole_radtan(camera.pinhole4(), camera.dist5(), p.data(), uv_template);
    EXPECT_EQ(uv.x(), uv_template[0]);
    EXPECT_EQ(uv.y(), uv_template[1]);
    // Another scalar type compiles and agrees to its own precision.
    const float p_f[3] = {float(p.x()), float(p.y()), float(p.z())};
    float uv_f[2];
    project_pinhole_radtan(pinhole_f, dist_f, p_f, uv_f);
    EXPECT_NEAR(uv_f[0], uv.x(), 1e-3);
    EXPECT_NEAR(uv_f[1], uv.y(), 1e-3);
  }
}

TEST(PinholeRadTanCamera, UnprojectMatchesOpenCV) {
  for (const CameraIntrinsics& c : test_lenses()) {
    const PinholeRadTanCamera camera(c);
    const std::vector<Eigen::Vector2d> pixels = pixel_grid(c, 20.0);
    std::vector<cv::Point2d> cv_pixels, cv_normalized;
    for (const Eigen::Vector2d& uv : pixels) cv_pixels.emplace_back(uv.x(), uv.y());
    // OpenCV's undistortion is a fixed-point iteration; give it enough steps to get close.
    cv::undistortPoints(cv_pixels, cv_normalized, opencv_K(c), opencv_dist(c), cv::noArray(),
                        cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 500,
                                         1e-12));
    for (size_t i = 0; i < pixels.size(); ++i) {
      const UndistortResult result = camera.unproject(pixels[i]);
      ASSERT_TRUE(result.ok()) << pixels[i].transpose();
      EXPECT_NEAR(result.normalized.x() * c.fx, cv_normalized[i].x * c.fx, 1e-6);
      EXPECT_NEAR(result.normalized.y() * c.fy, cv_normalized[i].y * c.fy, 1e-6);
    }
  }
}

TEST(PinholeRadTanCamera, UnprojectRoundTripsToPixel) {
  for (const CameraIntrinsics& c : test_lenses()) {
    const PinholeRadTanCamera camera(c);
    for (const Eigen::Vector2d& uv : pixel_grid(c, 7.3)) {
      const UndistortResult result = camera.unproject(uv);
      ASSERT_TRUE(result.ok()) << uv.transpose();
      EXPECT_LE(result.residual_px, PinholeRadTanCamera::kUndistortTolerancePx);
      EXPECT_NEAR(result.bearing.norm(), 1.0, 1e-15);
      EXPECT_NEAR(result.bearing.x() / result.bearing.z(), result.normalized.x(), 1e-14);
      EXPECT_NEAR(result.bearing.y() / result.bearing.z(), result.normalized.y(), 1e-14);
      for (const Eigen::Vector3d& ray : {Eigen::Vector3d(result.bearing),
                                         Eigen::Vector3d(3.7 * result.bearing)}) {
        Eigen::Vector2d reprojected;
        ASSERT_TRUE(camera.project(ray, &reprojected));
        EXPECT_NEAR((reprojected - uv).norm(), 0.0, 1e-9) << uv.transpose();
      }
    }
  }
}

TEST(PinholeRadTanCamera, WithoutDistortionUnprojectIsInverseK) {
  CameraIntrinsics c = desk_intrinsics();
  c.k1 = c.k2 = c.k3 = 0;
  const PinholeRadTanCamera camera(c);
  const UndistortResult result = camera.unproject({100.25, 400.75});
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(result.iterations, 0);
  EXPECT_DOUBLE_EQ(result.normalized.x(), (100.25 - c.cx) / c.fx);
  EXPECT_DOUBLE_EQ(result.normalized.y(), (400.75 - c.cy) / c.fy);
  EXPECT_EQ(camera.max_valid_radius2(), std::numeric_limits<double>::infinity());
}

TEST(PinholeRadTanCamera, ProjectJacobianMatchesCentralDifferences) {
  std::mt19937 rng(3);
  for (const CameraIntrinsics& c : test_lenses()) {
    const PinholeRadTanCamera camera(c);
    for (const Eigen::Vector3d& p : random_points_in_view(rng, 300)) {
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 3> J;
      ASSERT_TRUE(camera.project(p, &uv, &J));
      const double h = 1e-6 * p.norm();
      Eigen::Matrix<double, 2, 3> J_numeric;
      for (int k = 0; k < 3; ++k) {
        Eigen::Vector2d uv_plus, uv_minus;
        ASSERT_TRUE(camera.project(p + h * Eigen::Vector3d::Unit(k), &uv_plus));
        ASSERT_TRUE(camera.project(p - h * Eigen::Vector3d::Unit(k), &uv_minus));
        J_numeric.col(k) = (uv_plus - uv_minus) / (2 * h);
      }
      EXPECT_LE((J - J_numeric).norm(), 1e-6 * J.norm()) << "J\n" << J << "\nnumeric\n"
                                                         << J_numeric;
    }
  }
}

TEST(PinholeRadTanCamera, DistortionJacobiansMatchCentralDifferences) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> coordinate(-0.9, 0.9);
  for (const CameraIntrinsics& c : test_lenses()) {
    const PinholeRadTanCamera camera(c);
    for (int i = 0; i < 300; ++i) {
      const Eigen::Vector2d xy(coordinate(rng), 0.75 * coordinate(rng));
      Eigen::Matrix2d J_distort, J_pixel;
      const Eigen::Vector2d xy_d = camera.distort(xy, &J_distort);
      const Eigen::Vector2d uv = camera.normalized_to_pixel(xy, &J_pixel);
      EXPECT_NEAR((camera.distorted_normalized_to_pixel(xy_d) - uv).norm(), 0.0, 1e-12);
      const double h = 1e-6;
      Eigen::Matrix2d J_distort_numeric, J_pixel_numeric;
      for (int k = 0; k < 2; ++k) {
        const Eigen::Vector2d step = h * Eigen::Vector2d::Unit(k);
        J_distort_numeric.col(k) = (camera.distort(xy + step) - camera.distort(xy - step)) / (2 * h);
        J_pixel_numeric.col(k) =
            (camera.normalized_to_pixel(xy + step) - camera.normalized_to_pixel(xy - step)) / (2 * h);
      }
      EXPECT_LE((J_distort - J_distort_numeric).norm(), 1e-8 * J_distort.norm());
      EXPECT_LE((J_pixel - J_pixel_numeric).norm(), 1e-8 * J_pixel.norm());
    }
  }
}

TEST(PinholeRadTanCamera, AbsurdDistortionReportsNotConverged) {
  CameraIntrinsics c = desk_intrinsics();
  c.k1 = -5.0;  // r (1 - 5 r^2) never exceeds 0.172, so far pixels have no preimage
  c.k2 = c.k3 = 0;
  const PinholeRadTanCamera camera(c);
  EXPECT_NEAR(camera.max_valid_radius2(), 1.0 / 15.0, 1e-12);
  for (const Eigen::Vector2d& far : {Eigen::Vector2d(600, 450), Eigen::Vector2d(5, 5),
                                     Eigen::Vector2d(639, 240)}) {
    const UndistortResult result = camera.unproject(far);
    EXPECT_EQ(result.status, UndistortStatus::not_converged) << far.transpose();
    EXPECT_FALSE(result.ok());
    EXPECT_LE(result.iterations, PinholeRadTanCamera::kUndistortMaxIterations);
  }
  // Near the centre the same lens is still invertible.
  const Eigen::Vector2d near_centre(c.cx + 20, c.cy - 15);
  const UndistortResult result = camera.unproject(near_centre);
  ASSERT_TRUE(result.ok());
  Eigen::Vector2d reprojected;
  ASSERT_TRUE(camera.project(result.bearing, &reprojected));
  EXPECT_NEAR((reprojected - near_centre).norm(), 0.0, 1e-9);
}

TEST(PinholeRadTanCamera, NonFinitePixelReportsNotConverged) {
  const PinholeRadTanCamera camera(desk_intrinsics());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(camera.unproject({nan, 100}).ok());
  EXPECT_FALSE(camera.unproject({100, std::numeric_limits<double>::infinity()}).ok());
}

TEST(PinholeRadTanCamera, RaysBeyondTheLensFoldAreNotProjected) {
  CameraIntrinsics c = desk_intrinsics();
  c.k1 = -0.5;  // r (1 - 0.5 r^2) peaks at r^2 = 2/3, then folds back towards the centre
  c.k2 = c.k3 = 0;
  const PinholeRadTanCamera camera(c);
  EXPECT_NEAR(camera.max_valid_radius2(), 2.0 / 3.0, 1e-12);
  // The polynomial would put this 50-degree ray at u = cx + 0.336 fx, inside the image.
  const Eigen::Vector3d folded(1.2, 0.0, 1.0);
  Eigen::Vector2d uv(-1, -1);
  EXPECT_TRUE(camera.is_in_image(camera.normalized_to_pixel(folded.head<2>())));
  EXPECT_FALSE(camera.project(folded, &uv));
  EXPECT_EQ(uv, Eigen::Vector2d(-1, -1));
  EXPECT_TRUE(camera.project({0.5, 0.0, 1.0}, &uv));
  // Desk lens: fold far outside the image.
  const PinholeRadTanCamera desk(desk_intrinsics());
  EXPECT_GT(desk.max_valid_radius2(), 1.5);
  EXPECT_LT(desk.max_valid_radius2(), 2.0);
}

TEST(PinholeRadTanCamera, PointsBehindOrOnTheCameraPlaneAreNotProjected) {
  const PinholeRadTanCamera camera(desk_intrinsics());
  Eigen::Vector2d uv(-1, -1);
  Eigen::Matrix<double, 2, 3> J = Eigen::Matrix<double, 2, 3>::Constant(7);
  EXPECT_FALSE(camera.project({0.1, 0.2, -1.0}, &uv, &J));
  EXPECT_FALSE(camera.project({0.0, 0.0, 0.0}, &uv, &J));
  EXPECT_FALSE(camera.project({0.0, 0.0, 1e-9}, &uv, &J));
  EXPECT_FALSE(camera.project({0.0, 0.0, std::numeric_limits<double>::quiet_NaN()}, &uv, &J));
  EXPECT_FALSE(camera.project({std::numeric_limits<double>::quiet_NaN(), 0.0, 1.0}, &uv, &J));
  EXPECT_EQ(uv, Eigen::Vector2d(-1, -1));
  EXPECT_EQ(J, (Eigen::Matrix<double, 2, 3>::Constant(7)));
  EXPECT_TRUE(camera.project({0.0, 0.0, 1e-3}, &uv));
  EXPECT_NEAR((uv - Eigen::Vector2d(camera.intrinsics().cx, camera.intrinsics().cy)).norm(), 0, 1e-12);
}

TEST(PinholeRadTanCamera, IsInImageUsesPixelCentres) {
  const PinholeRadTanCamera camera(desk_intrinsics());
  EXPECT_TRUE(camera.is_in_image({0, 0}));
  EXPECT_TRUE(camera.is_in_image({639, 479}));
  EXPECT_FALSE(camera.is_in_image({-0.01, 10}));
  EXPECT_FALSE(camera.is_in_image({10, 479.01}));
  EXPECT_FALSE(camera.is_in_image({4.9, 100}, 5));
  EXPECT_TRUE(camera.is_in_image({5, 100}, 5));
  EXPECT_TRUE(camera.is_in_image({634, 474}, 5));
  EXPECT_FALSE(camera.is_in_image({634.1, 474}, 5));
  EXPECT_FALSE(camera.is_in_image({std::numeric_limits<double>::quiet_NaN(), 100}));
}

TEST(PinholeRadTanCamera, RejectsInvalidIntrinsics) {
  CameraIntrinsics c = desk_intrinsics();
  c.fx = 0;
  EXPECT_THROW(PinholeRadTanCamera{c}, InputError);
  c = desk_intrinsics();
  c.k1 = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(PinholeRadTanCamera{c}, InputError);
  c = desk_intrinsics();
  c.width = 0;
  EXPECT_THROW(PinholeRadTanCamera{c}, InputError);
}

}  // namespace
}  // namespace srslam
