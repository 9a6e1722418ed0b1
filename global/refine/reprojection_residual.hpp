#pragma once
// The residual of one measured pixel in the offline bundle adjustment: the camera's model
// (common/camera.hpp, the same templates the filters use) applied to a world point seen from a
// camera pose, minus the pixel, over its σ. The pose is camera-from-world, q (Eigen's x y z w
// order, with Ceres' EigenQuaternionManifold) and t: X_c = q·X_w + t. The intrinsics block is
// {fx, fy, cx, cy, k1, k2, p1, p2, k3}.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/camera.hpp"

namespace srslam {

constexpr int kIntrinsicsBlockSize = 9;

struct ReprojectionResidual {
  Eigen::Vector2d pixel;
  double inverse_sigma_px = 1.0;

  template <typename T>
  bool operator()(const T* q_cw, const T* t_cw, const T* X_w, const T* intrinsics, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(q_cw);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(t_cw), X(X_w);
    const Eigen::Matrix<T, 3, 1> Xc = q * X + t;
    // Behind the camera the model means nothing: the step that put it there is refused.
    if (!(Xc.z() > T(PinholeRadTanCamera::kMinDepth))) return false;
    T uv[2];
    project_pinhole_radtan(intrinsics, intrinsics + 4, Xc.data(), uv);
    r[0] = (uv[0] - T(pixel.x())) * T(inverse_sigma_px);
    r[1] = (uv[1] - T(pixel.y())) * T(inverse_sigma_px);
    return true;
  }
};

// The intrinsics as the residual's block.
inline void intrinsics_to_block(const CameraIntrinsics& c, double* block) {
  const double values[kIntrinsicsBlockSize] = {c.fx, c.fy, c.cx, c.cy, c.k1, c.k2, c.p1, c.p2, c.k3};
  for (int i = 0; i < kIntrinsicsBlockSize; ++i) block[i] = values[i];
}
inline CameraIntrinsics intrinsics_from_block(const double* block, CameraIntrinsics c) {
  c.fx = block[0];
  c.fy = block[1];
  c.cx = block[2];
  c.cy = block[3];
  c.k1 = block[4];
  c.k2 = block[5];
  c.p1 = block[6];
  c.p2 = block[7];
  c.k3 = block[8];
  return c;
}

}  // namespace srslam
