#pragma once
// A textured plane rendered through a pinhole camera by one perspective warp: exact images
// of a known scene from any pose, for the patch-warp and video front-end tests.
#include <cstdint>
#include <opencv2/imgproc.hpp>

#include "common/camera.hpp"
#include "common/se3.hpp"
#include "common/so3.hpp"

namespace srslam {
namespace plane_scene {

// Blurred uniform noise with a correlation length of about `blur_px` texture pixels.
inline cv::Mat texture(int size_px, double blur_px, uint64_t seed) {
  cv::Mat noise(size_px, size_px, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat out;
  cv::GaussianBlur(noise, out, cv::Size(0, 0), blur_px);
  cv::normalize(out, out, 0, 255, cv::NORM_MINMAX);
  return out;
}

inline CameraIntrinsics intrinsics() {
  CameraIntrinsics k;
  k.fx = k.fy = 500;
  k.cx = 319.5;
  k.cy = 239.5;
  k.width = 640;
  k.height = 480;
  return k;
}

// The plane Z = 0 of the world carries `tex`, centred on the origin, `metres_per_texel` a texel.
// T_W_C: the camera pose (camera to world); no lens distortion.
inline cv::Mat render(const cv::Mat& tex, double metres_per_texel, const CameraIntrinsics& k, const SE3& T_W_C) {
  const SE3 T_C_W = T_W_C.inverse();
  const Eigen::Matrix3d R = T_C_W.rotation().matrix();
  Eigen::Matrix3d M;  // (X, Y, 1) on the plane → camera coordinates
  M.col(0) = R.col(0);
  M.col(1) = R.col(1);
  M.col(2) = T_C_W.translation();
  Eigen::Matrix3d K;
  K << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1;
  const double s = metres_per_texel, c = 0.5 * (tex.cols - 1);
  Eigen::Matrix3d S;  // texel → (X, Y, 1)
  S << s, 0, -c * s, 0, s, -c * s, 0, 0, 1;
  const Eigen::Matrix3d H = K * M * S;
  cv::Mat Hcv(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) Hcv.at<double>(i, j) = H(i, j);
  cv::Mat img;
  cv::warpPerspective(tex, img, Hcv, cv::Size(k.width, k.height), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                      cv::Scalar(128));
  return img;
}

// A camera at `centre` whose optical axis points at `target`, rolled by `roll_rad` about it.
inline SE3 looking_at(const Eigen::Vector3d& centre, const Eigen::Vector3d& target, double roll_rad) {
  const Eigen::Vector3d z = (target - centre).normalized();
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z * z.x();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  const Eigen::Matrix3d roll = SO3::exp(Eigen::Vector3d(0, 0, roll_rad)).matrix();
  return SE3(SO3(R * roll), centre);
}

}  // namespace plane_scene
}  // namespace srslam
