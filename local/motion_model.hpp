#pragma once
// Constant velocity in the camera frame with velocity impulses (ALGORITHM.md §1):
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
Vector12d propagate_camera(const Vector12d& camera, const Vector6d& impulse, const Eigen::Matrix3d& R_E,
                           const Eigen::Matrix3d& R_E_next, double dt_s, Matrix12d* J_camera = nullptr,
                           Matrix12x6d* J_impulse = nullptr);

}  // namespace srslam
