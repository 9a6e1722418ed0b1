#include "common/camera.hpp"

#include <cmath>
#include <limits>
#include <string>

#include <Eigen/LU>

#include "common/error.hpp"

namespace srslam {
namespace {

void require(bool condition, const char* name, double value, const char* problem) {
  if (!condition) {
    throw InputError(std::string("camera intrinsics: ") + name + " " + problem + " (got " +
                     std::to_string(value) + ")");
  }
}

// d/dr of r * (1 + k1 r^2 + k2 r^4 + k3 r^6), written in s = r^2.
double radial_slope(const CameraIntrinsics& c, double s) {
  return 1.0 + s * (3.0 * c.k1 + s * (5.0 * c.k2 + s * 7.0 * c.k3));
}

// Smallest squared radius where the radial map stops increasing. The slope is a cubic in s with
// slope(0) = 1, so its first sign change is the first positive root. All roots lie inside the
// Cauchy bound; a geometric scan in r finds the bracket (a dip narrower than one step would be
// a fold too small to matter) and bisection pins it down.
double first_fold_radius2(const CameraIntrinsics& c) {
  const double coeffs[3] = {3.0 * c.k1, 5.0 * c.k2, 7.0 * c.k3};  // of s, s^2, s^3
  int degree = 0;
  for (int i = 2; i >= 0; --i) {
    if (coeffs[i] != 0.0) {
      degree = i + 1;
      break;
    }
  }
  const double infinity = std::numeric_limits<double>::infinity();
  if (degree == 0) return infinity;
  const double lead = std::abs(coeffs[degree - 1]);
  double bound = 1.0 / lead;  // the constant term is 1
  for (int i = 0; i + 1 < degree; ++i) bound = std::max(bound, std::abs(coeffs[i]) / lead);
  // Rays beyond r = 1e6 (0.06 mrad from the image plane) never matter.
  const double r_max = std::min(std::sqrt(1.0 + bound), 1e6);

  double r_prev = 0.0;
  double r = 1e-4;
  while (r_prev < r_max) {
    if (radial_slope(c, r * r) <= 0.0) {
      double lo = r_prev, hi = r;
      for (int i = 0; i < 100 && hi - lo > 1e-15 * hi; ++i) {
        const double mid = 0.5 * (lo + hi);
        if (radial_slope(c, mid * mid) > 0.0) {
          lo = mid;
        } else {
          hi = mid;
        }
      }
      return lo * lo;
    }
    r_prev = r;
    r = std::min(r * 1.001 + 1e-4, r_max * (1.0 + 1e-12));
  }
  return infinity;
}

}  // namespace

PinholeRadTanCamera::PinholeRadTanCamera(const CameraIntrinsics& intrinsics)
    : intrinsics_(intrinsics),
      pinhole4_{intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy},
      dist5_{intrinsics.k1, intrinsics.k2, intrinsics.p1, intrinsics.p2, intrinsics.k3},
      max_valid_radius2_(std::numeric_limits<double>::infinity()) {
  const CameraIntrinsics& c = intrinsics;
  require(std::isfinite(c.fx) && c.fx > 0, "fx", c.fx, "must be positive and finite");
  require(std::isfinite(c.fy) && c.fy > 0, "fy", c.fy, "must be positive and finite");
  require(std::isfinite(c.cx), "cx", c.cx, "must be finite");
  require(std::isfinite(c.cy), "cy", c.cy, "must be finite");
  require(std::isfinite(c.k1), "k1", c.k1, "must be finite");
  require(std::isfinite(c.k2), "k2", c.k2, "must be finite");
  require(std::isfinite(c.p1), "p1", c.p1, "must be finite");
  require(std::isfinite(c.p2), "p2", c.p2, "must be finite");
  require(std::isfinite(c.k3), "k3", c.k3, "must be finite");
  require(c.width > 0, "width", c.width, "must be positive");
  require(c.height > 0, "height", c.height, "must be positive");
  max_valid_radius2_ = first_fold_radius2(c);
}

Eigen::Vector2d PinholeRadTanCamera::distort(const Eigen::Vector2d& xy, Eigen::Matrix2d* J) const {
  Eigen::Vector2d xy_d;
  distort_normalized(dist5_, xy.data(), xy_d.data());
  if (J) {
    const CameraIntrinsics& c = intrinsics_;
    const double x = xy.x(), y = xy.y();
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (c.k1 + r2 * (c.k2 + r2 * c.k3));
    const double dradial_dr2 = c.k1 + r2 * (2.0 * c.k2 + r2 * 3.0 * c.k3);
    (*J)(0, 0) = radial + 2.0 * x * x * dradial_dr2 + 2.0 * c.p1 * y + 6.0 * c.p2 * x;
    (*J)(0, 1) = 2.0 * x * y * dradial_dr2 + 2.0 * c.p1 * x + 2.0 * c.p2 * y;
    (*J)(1, 0) = 2.0 * x * y * dradial_dr2 + 2.0 * c.p1 * x + 2.0 * c.p2 * y;
    (*J)(1, 1) = radial + 2.0 * y * y * dradial_dr2 + 6.0 * c.p1 * y + 2.0 * c.p2 * x;
  }
  return xy_d;
}

Eigen::Vector2d PinholeRadTanCamera::normalized_to_pixel(const Eigen::Vector2d& xy,
                                                         Eigen::Matrix2d* J) const {
  const Eigen::Vector2d uv = distorted_normalized_to_pixel(distort(xy, J));
  if (J) {
    J->row(0) *= intrinsics_.fx;
    J->row(1) *= intrinsics_.fy;
  }
  return uv;
}

Eigen::Vector2d PinholeRadTanCamera::distorted_normalized_to_pixel(const Eigen::Vector2d& xy_d) const {
  return {intrinsics_.fx * xy_d.x() + intrinsics_.cx, intrinsics_.fy * xy_d.y() + intrinsics_.cy};
}

Eigen::Vector2d PinholeRadTanCamera::pixel_to_distorted_normalized(const Eigen::Vector2d& uv) const {
  return {(uv.x() - intrinsics_.cx) / intrinsics_.fx, (uv.y() - intrinsics_.cy) / intrinsics_.fy};
}

bool PinholeRadTanCamera::project(const Eigen::Vector3d& Xc, Eigen::Vector2d* uv,
                                  Eigen::Matrix<double, 2, 3>* J_point) const {
  const double z = Xc.z();
  if (!(z > kMinDepth)) return false;  // also rejects NaN
  const double inv_z = 1.0 / z;
  // Divide (not multiply by inv_z) so the pixel is bit-identical to project_pinhole_radtan.
  const Eigen::Vector2d xy(Xc.x() / z, Xc.y() / z);
  if (!in_distortion_domain(xy)) return false;

  Eigen::Matrix2d J_xy;
  const Eigen::Vector2d pixel = normalized_to_pixel(xy, J_point ? &J_xy : nullptr);
  if (uv) *uv = pixel;
  if (J_point) {
    Eigen::Matrix<double, 2, 3> J_normalize;
    J_normalize << inv_z, 0.0, -xy.x() * inv_z,
                   0.0, inv_z, -xy.y() * inv_z;
    *J_point = J_xy * J_normalize;
  }
  return true;
}

UndistortResult PinholeRadTanCamera::undistort(const Eigen::Vector2d& xy_d) const {
  UndistortResult result;
  const double fx = intrinsics_.fx, fy = intrinsics_.fy;
  // Convergence is judged in pixels, where the 1e-9 tolerance is meaningful whatever the focal.
  auto pixel_error = [&](const Eigen::Vector2d& difference) {
    return std::hypot(fx * difference.x(), fy * difference.y());
  };
  if (!xy_d.allFinite()) {
    result.residual_px = std::numeric_limits<double>::infinity();
    return result;
  }

  Eigen::Vector2d xy = xy_d;
  Eigen::Matrix2d J;
  Eigen::Vector2d residual = distort(xy, &J) - xy_d;
  double error = pixel_error(residual);
  // Halving the Newton step until the error drops keeps the iteration from jumping across a
  // fold onto the wrong sheet of the lens polynomial; if no fraction helps, it has stalled.
  auto newton_step = [&]() {
    const double det = J.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-14) return false;  // at a fold: no direction
    const Eigen::Vector2d step = J.inverse() * residual;
    double fraction = 1.0;
    for (int halving = 0; halving < 40; ++halving, fraction *= 0.5) {
      const Eigen::Vector2d candidate = xy - fraction * step;
      if (pixel_error(distort(candidate) - xy_d) < error) {
        xy = candidate;
        residual = distort(xy, &J) - xy_d;
        error = pixel_error(residual);
        return true;
      }
    }
    return false;
  };

  int iteration = 0;
  while (error > kUndistortTolerancePx && iteration < kUndistortMaxIterations) {
    ++iteration;
    if (!newton_step()) break;
  }
  // One step past the tolerance costs little and, the convergence being quadratic, takes the
  // residual from just under 1e-9 px to rounding level: callers that re-project through the
  // bearing (one more rounding) then still land within the tolerance.
  if (error <= kUndistortTolerancePx && error > 0) {
    ++iteration;
    newton_step();
  }

  result.iterations = iteration;
  result.residual_px = error;
  result.normalized = xy;
  result.bearing = Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
  const bool converged = error <= kUndistortTolerancePx && xy.allFinite();
  result.status = converged && in_distortion_domain(xy) ? UndistortStatus::ok
                                                        : UndistortStatus::not_converged;
  return result;
}

UndistortResult PinholeRadTanCamera::unproject(const Eigen::Vector2d& uv) const {
  return undistort(pixel_to_distorted_normalized(uv));
}

bool PinholeRadTanCamera::is_in_image(const Eigen::Vector2d& uv, double margin_px) const {
  return uv.x() >= margin_px && uv.x() <= intrinsics_.width - 1 - margin_px &&
         uv.y() >= margin_px && uv.y() <= intrinsics_.height - 1 - margin_px;
}

}  // namespace srslam
