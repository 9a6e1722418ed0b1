#pragma once
// Constant velocity in the camera frame with velocity impulses (docs/algorithm.md §1):
//   r' = r + R (v + n_v/2) δt,  R' = R Exp((ω + n_ω/2) δt),  v' = v + n_v,  ω' = ω + n_ω,
// with R = R_E Exp(δφ). The re-referencing to the next R_E is part of the function, so every
// sigma point is re-expressed the same way and the covariance is transformed, not just the mean.
#include <Eigen/Core>

namespace srslam {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Vector12d = Eigen::Matrix<double, 12, 1>;
using Matrix12d = Eigen::Matrix<double, 12, 12>;
using Matrix12x6d = Eigen::Matrix<double, 12, 6>;

struct MotionModelOptions {
  double sigma_acc_mps2 = 1.0;        // per-axis linear acceleration the filter assumes
  double sigma_alpha_radps2 = 1.0;    // per-axis angular acceleration the filter assumes
};

// Q = diag(σ_a²δt² I₃, σ_α²δt² I₃) for the impulses n = (a δt, α δt).
Eigen::Matrix<double, 6, 6> process_noise_covariance(const MotionModelOptions& options, double dt_s);

// The reference for the next step: the mean's predicted rotation, so δφ stays near zero.
Eigen::Matrix3d next_reference_rotation(const Eigen::Matrix3d& R_E, const Vector12d& camera_mean, double dt_s);

// One camera block through the motion model and the change of reference R_E → R_E_next.
// The optional Jacobians (with respect to the camera block and to the impulses) are the EKF's.
// The value is computed by propagate_camera_lanes, so it is bit for bit what a sigma point
// with the same camera block and impulse gets.
Vector12d propagate_camera(const Vector12d& camera, const Vector6d& impulse, const Eigen::Matrix3d& R_E,
                           const Eigen::Matrix3d& R_E_next, double dt_s, Matrix12d* J_camera = nullptr,
                           Matrix12x6d* J_impulse = nullptr);

// What every sigma point of one predict shares: R_E, the change of reference R_E_nextᵀR_E
// (one product per step instead of one per sigma point) and δt.
struct MotionFrame {
  Eigen::Matrix3d R_E;
  Eigen::Matrix3d R_rel;  // R_E_nextᵀ R_E
  double dt = 0;
};
MotionFrame motion_frame(const Eigen::Matrix3d& R_E, const Eigen::Matrix3d& R_E_next, double dt_s);

// A batch of camera blocks and impulses in structure-of-arrays form: camera[k][l] is entry k
// of lane l. Unused lanes may hold anything finite (zeros).
constexpr int kCameraLanes = 8;
struct CameraLanes {
  double camera[12][kCameraLanes];
  double impulse[6][kCameraLanes];
};

// propagate_camera for every lane of a batch at once (SIMD across lanes; rotations by the
// series of local/models/rotation_lanes.hpp, SO3 for a lane outside their range). Each lane's
// result depends on that lane's inputs only, never on the other lanes or on where the batch
// was cut, so sigma points give the same bits whatever the thread count.
void propagate_camera_lanes(const MotionFrame& frame, const CameraLanes& in, double out[12][kCameraLanes]);

}  // namespace srslam
