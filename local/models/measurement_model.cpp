#include "local/models/measurement_model.hpp"

#include <cmath>

#include "common/so3.hpp"

namespace srslam {

Eigen::Vector3d inverse_depth_ray(double az, double el, Eigen::Matrix<double, 3, 2>* J) {
  const double ca = std::cos(az), sa = std::sin(az), ce = std::cos(el), se = std::sin(el);
  if (J) *J << ce * ca, -se * sa, 0.0, -ce, -ce * sa, -se * ca;
  return Eigen::Vector3d(ce * sa, -se, ce * ca);
}

Eigen::Vector3d entry_to_point(MapEntryKind kind, const double* e) {
  if (kind == MapEntryKind::xyz) return Eigen::Vector3d(e[0], e[1], e[2]);
  return Eigen::Vector3d(e[3], e[4], e[5]) + inverse_depth_ray(e[0], e[1]) / e[2];
}

bool project_entry(const PinholeRadTanCamera& camera, const Eigen::Matrix3d& R, const Eigen::Vector3d& r,
                   MapEntryKind kind, const double* entry, Eigen::Vector2d* uv) {
  const Eigen::Vector3d ray =
      kind == MapEntryKind::xyz ? Eigen::Vector3d::Zero() : inverse_depth_ray(entry[0], entry[1]);
  return camera.project_fast(camera_frame_point(R, r, kind, entry, ray), uv);
}

bool predict_pixel(const PinholeRadTanCamera& camera, const Eigen::Matrix3d& R_E, const CameraPose& pose,
                   MapEntryKind kind, const double* e, Eigen::Vector2d* uv, Matrix2x6d* J_pose,
                   Matrix2x6d* J_entry) {
  Eigen::Matrix3d Jr;
  const Eigen::Matrix3d R = R_E * SO3::exp(pose.dphi, J_pose ? &Jr : nullptr).matrix();
  Eigen::Matrix<double, 3, 2> Jm;
  const Eigen::Vector3d ray =
      kind == MapEntryKind::xyz ? Eigen::Vector3d::Zero() : inverse_depth_ray(e[0], e[1], &Jm);
  const Eigen::Vector3d h = camera_frame_point(R, pose.r, kind, e, ray);
  Eigen::Matrix<double, 2, 3> Jp;
  if (!camera.project(h, uv, (J_pose || J_entry) ? &Jp : nullptr)) return false;
  const double scale_r = kind == MapEntryKind::xyz ? 1.0 : e[2];
  if (J_pose) {
    J_pose->leftCols<3>() = -scale_r * Jp * R.transpose();
    J_pose->rightCols<3>() = Jp * SO3::hat(h) * Jr;
  }
  if (J_entry) {
    J_entry->setZero();
    if (kind == MapEntryKind::xyz) {
      J_entry->leftCols<3>() = Jp * R.transpose();
    } else {
      J_entry->leftCols<2>() = Jp * R.transpose() * Jm;
      J_entry->col(2) = Jp * R.transpose() * (Eigen::Vector3d(e[3], e[4], e[5]) - pose.r);
      J_entry->rightCols<3>() = e[2] * Jp * R.transpose();
    }
  }
  return true;
}

}  // namespace srslam
