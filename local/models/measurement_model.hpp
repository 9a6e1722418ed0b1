#pragma once
// Pixel measurement of a point through the calibrated camera, distortion included
// (docs/algorithm.md §1). One implementation serves every filter: the unscented filters call it
// per sigma point, the EKF asks for its Jacobians as well.
#include <Eigen/Core>

#include "common/camera.hpp"
#include "local/models/filter_state.hpp"

namespace srslam {

using Matrix2x6d = Eigen::Matrix<double, 2, 6>;

// The part of the camera block a measurement depends on.
struct CameraPose {
  Eigen::Vector3d r;     // position in the map frame
  Eigen::Vector3d dphi;  // rotation increment about the reference R_E
};

// m(θ) for inverse depth: azimuth θ about the y axis, elevation φ (Civera et al.).
Eigen::Vector3d inverse_depth_ray(double azimuth, double elevation, Eigen::Matrix<double, 3, 2>* J = nullptr);

// entry: 3 values [X] for XYZ (or a known point), 6 values [θ, φ, ρ, T_FO] for inverse depth.
// Returns false when the point is not in front of the camera or outside the lens model's
// domain. J_pose: 2×6 with respect to [r, δφ]; J_entry: 2×3 or 2×6 (left columns used).
bool predict_pixel(const PinholeRadTanCamera& camera, const Eigen::Matrix3d& R_E, const CameraPose& pose,
                   MapEntryKind kind, const double* entry, Eigen::Vector2d* uv, Matrix2x6d* J_pose = nullptr,
                   Matrix2x6d* J_entry = nullptr);

// The point in the camera frame, up to a positive scale. Inverse-depth points use the
// ρ-scaled form h = Rᵀ(ρ(T_FO − r) + m), which stays finite for points at infinity (ρ → 0);
// the projection is blind to the scale. `ray` is m(θ) for inverse depth (unused for XYZ).
inline Eigen::Vector3d camera_frame_point(const Eigen::Matrix3d& R, const Eigen::Vector3d& r, MapEntryKind kind,
                                          const double* e, const Eigen::Vector3d& ray) {
  if (kind == MapEntryKind::xyz) return R.transpose() * (Eigen::Vector3d(e[0], e[1], e[2]) - r);
  return R.transpose() * (e[2] * (Eigen::Vector3d(e[3], e[4], e[5]) - r) + ray);
}

// The sigma-point path: the rotation R = R_E Exp(δφ) is computed once per sigma point by the
// caller and shared by every target, which is most of the cost of a projection.
bool project_entry(const PinholeRadTanCamera& camera, const Eigen::Matrix3d& R, const Eigen::Vector3d& r,
                   MapEntryKind kind, const double* entry, Eigen::Vector2d* uv);

// The point in the map frame that an entry describes (the inverse-depth point at its depth).
Eigen::Vector3d entry_to_point(MapEntryKind kind, const double* entry);

}  // namespace srslam
