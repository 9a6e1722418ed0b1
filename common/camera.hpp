#pragma once
// Pinhole camera with OpenCV's radial-tangential lens distortion (k1 k2 p1 p2 k3).
// Camera frame: x right, y down, z forward. Pixels follow OpenCV: the centre of the top-left
// pixel is (0, 0), so the image covers [-0.5, width - 0.5] x [-0.5, height - 0.5].
//
// The distortion formulas live in templates below so that autodiff residuals (Ceres Jets) and
// the filters evaluate exactly the same model; the class only adds the double-precision
// Jacobians, the iterative inverse and the validity checks.
#include <Eigen/Core>

namespace srslam {

struct CameraIntrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  // OpenCV order and meaning: radial k1 k2 k3, tangential p1 p2.
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  int width = 0, height = 0;
  double fps = 30;
};

// dist5 = {k1, k2, p1, p2, k3} (OpenCV order); xy is the undistorted point on the z = 1 plane.
template <typename T>
void distort_normalized(const T* dist5, const T xy[2], T out[2]) {
  const T& k1 = dist5[0];
  const T& k2 = dist5[1];
  const T& p1 = dist5[2];
  const T& p2 = dist5[3];
  const T& k3 = dist5[4];
  const T x = xy[0];
  const T y = xy[1];
  const T x2 = x * x;
  const T y2 = y * y;
  const T xy_cross = x * y;
  const T r2 = x2 + y2;
  const T radial = T(1) + r2 * (k1 + r2 * (k2 + r2 * k3));
  out[0] = x * radial + T(2) * p1 * xy_cross + p2 * (r2 + T(2) * x2);
  out[1] = y * radial + p1 * (r2 + T(2) * y2) + T(2) * p2 * xy_cross;
}

// pinhole4 = {fx, fy, cx, cy}. No depth check: callers that can see points behind the camera
// must test Xc[2] themselves (PinholeRadTanCamera::project does).
template <typename T>
void project_pinhole_radtan(const T* pinhole4, const T* dist5, const T Xc[3], T uv[2]) {
  const T xy[2] = {Xc[0] / Xc[2], Xc[1] / Xc[2]};
  T xy_d[2];
  distort_normalized(dist5, xy, xy_d);
  uv[0] = pinhole4[0] * xy_d[0] + pinhole4[2];
  uv[1] = pinhole4[1] * xy_d[1] + pinhole4[3];
}

enum class UndistortStatus {
  ok,
  // No undistorted point within the lens model's valid region reproduces the input to 1e-9 px:
  // the iteration stalled, diverged, hit the iteration cap or landed on a fold-back solution.
  not_converged,
};

struct UndistortResult {
  UndistortStatus status = UndistortStatus::not_converged;
  Eigen::Vector2d normalized = Eigen::Vector2d::Zero();  // undistorted point on z = 1
  Eigen::Vector3d bearing = Eigen::Vector3d::UnitZ();    // same ray, unit length
  int iterations = 0;
  double residual_px = 0;  // |distort(normalized) - input| in pixels at the last iterate

  bool ok() const { return status == UndistortStatus::ok; }
};

class PinholeRadTanCamera {
 public:
  // Points closer to the image plane than this (in the units of Xc) are treated as not
  // projectable: their pixel would be meaningless or infinite.
  static constexpr double kMinDepth = 1e-6;
  static constexpr double kUndistortTolerancePx = 1e-9;
  static constexpr int kUndistortMaxIterations = 50;

  // Throws InputError for a non-finite or non-positive focal length or a non-finite parameter.
  explicit PinholeRadTanCamera(const CameraIntrinsics& intrinsics);

  const CameraIntrinsics& intrinsics() const { return intrinsics_; }
  int width() const { return intrinsics_.width; }
  int height() const { return intrinsics_.height; }
  const double* pinhole4() const { return pinhole4_; }  // {fx, fy, cx, cy}
  const double* dist5() const { return dist5_; }        // {k1, k2, p1, p2, k3}

  // The radial polynomial r -> r * radial(r^2) stops being monotonic beyond this squared
  // undistorted radius; past it, points far outside the field of view fold back into the
  // image. Infinity when the lens stays monotonic over any plausible field of view.
  double max_valid_radius2() const { return max_valid_radius2_; }
  bool in_distortion_domain(const Eigen::Vector2d& xy) const {
    return xy.squaredNorm() <= max_valid_radius2_;
  }

  // Undistorted normalized point -> distorted normalized point; J = d(xy_d)/d(xy).
  Eigen::Vector2d distort(const Eigen::Vector2d& xy, Eigen::Matrix2d* J = nullptr) const;

  // Undistorted normalized point -> pixel (distortion then K); J = d(uv)/d(xy).
  Eigen::Vector2d normalized_to_pixel(const Eigen::Vector2d& xy, Eigen::Matrix2d* J = nullptr) const;

  // K only, in both directions: distorted normalized <-> pixel.
  Eigen::Vector2d distorted_normalized_to_pixel(const Eigen::Vector2d& xy_d) const;
  Eigen::Vector2d pixel_to_distorted_normalized(const Eigen::Vector2d& uv) const;

  // False (uv and J untouched) when Xc[2] <= kMinDepth or the ray lies beyond the lens
  // model's valid region. J_point = d(uv)/d(Xc), distortion included.
  bool project(const Eigen::Vector3d& Xc, Eigen::Vector2d* uv,
               Eigen::Matrix<double, 2, 3>* J_point = nullptr) const;

  // Inverse of distort (by Newton's method on the analytic Jacobian) and of the full model.
  UndistortResult undistort(const Eigen::Vector2d& xy_d) const;
  UndistortResult unproject(const Eigen::Vector2d& uv) const;

  // True when uv is at least margin_px from the centres of the outermost pixels, i.e. inside
  // [margin, width - 1 - margin] x [margin, height - 1 - margin]; margin 0 keeps bilinear
  // interpolation inside the image. NaN coordinates are outside.
  // The sigma-point hot path: inline and without Jacobians; the same pixels as project().
  bool project_fast(const Eigen::Vector3d& Xc, Eigen::Vector2d* uv) const {
    if (!(Xc.z() > kMinDepth)) return false;
    const double X[3] = {Xc.x(), Xc.y(), Xc.z()};
    const double x = X[0] / X[2], y = X[1] / X[2];
    if (!(x * x + y * y <= max_valid_radius2_)) return false;
    project_pinhole_radtan(pinhole4_, dist5_, X, uv->data());
    return true;
  }

  bool is_in_image(const Eigen::Vector2d& uv, double margin_px = 0) const;

 private:
  CameraIntrinsics intrinsics_;
  double pinhole4_[4];
  double dist5_[5];
  double max_valid_radius2_;
};

}  // namespace srslam
