#pragma once
// The offline bundle adjustment of srslam refine (docs/algorithm.md §15): every keyframe pose
// and every landmark of a run, against every pixel the local layer measured at the keyframes,
// solved by Levenberg–Marquardt with the landmarks eliminated first (Ceres' SPARSE_SCHUR through
// SuiteSparse) and a Huber loss. The camera's intrinsics are held unless asked for.
//
// Gauge. A monocular map is defined up to a similarity: the first keyframe is held, and the
// distance from it to the keyframe farthest from it is kept at its starting value, so that the
// refined map keeps the online map's frame and scale.
//
// Numerical trouble is a status (usable = false, the inputs left as they were), never a throw.
#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "common/camera.hpp"
#include "common/se3.hpp"

namespace srslam {

struct BundleObservation {
  std::size_t camera = 0;  // index into BundleProblem::T_W_C
  std::size_t point = 0;   // index into BundleProblem::points
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // as observed (distorted)
};

struct BundleProblem {
  CameraIntrinsics intrinsics;
  std::vector<SE3> T_W_C;                 // keyframe poses, camera → world
  std::vector<Eigen::Vector3d> points;    // world
  std::vector<BundleObservation> observations;
  // Optional, for the motion prior: each keyframe's time, and runs of keyframes (indices, in
  // time order) along which the camera moved without a break.
  std::vector<double> timestamps_s;
  std::vector<std::vector<std::size_t>> motion_chains;
};

struct BundleOptions {
  double pixel_sigma_px = 1.0;
  double huber_sigmas = 2.0;  // where the loss leaves the quadratic, in units of pixel_sigma_px
  int max_iterations = 100;
  int threads = 1;
  // Also refine fx, fy, cx, cy, k1, k2 (p1, p2, k3 stay).
  bool refine_intrinsics = false;
  // The filter's constant-velocity model between consecutive keyframes of a motion chain: the
  // mean velocities of two adjacent intervals differ by white-noise acceleration of this σ
  // (world units per s², per axis, applied at the filter's frame interval frame_interval_s).
  // ≤ 0: no motion prior, the pixels alone.
  double motion_sigma_acc = 0.0;
  double frame_interval_s = 1.0 / 30.0;
  std::function<void(int iteration, double cost)> on_iteration;  // optional, after each step
};

struct BundleReport {
  bool usable = false;
  std::string message;
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0;  // Ceres' ½Σρ
  // Per observation, |projection − pixel| in pixels, before and after (no loss applied); NaN
  // where the point is behind the camera.
  std::vector<double> errors_before_px, errors_after_px;
  double rms_before_px = 0.0, rms_after_px = 0.0;  // over the finite errors
  std::size_t gauge_camera = 0, scale_camera = 0;
  double wall_s = 0.0;
};

// |projection − pixel| in pixels; NaN when the point is not in front of the camera.
double reprojection_error_px(const CameraIntrinsics& intrinsics, const SE3& T_W_C, const Eigen::Vector3d& X_w,
                             const Eigen::Vector2d& pixel);

// Refines problem->T_W_C, points and (when asked) intrinsics in place. Needs at least two
// keyframes; observations must name valid indices (others: usable = false, nothing solved).
BundleReport bundle_adjust(BundleProblem* problem, const BundleOptions& options);

// One frame's pose from its pixels of known world points (a motion-only solve with the same
// residual and loss), started from `T_W_C`. False (T_W_C untouched) with fewer than
// `min_points` points in front of the start, or when the solve is not usable.
struct LocalisationOptions {
  double pixel_sigma_px = 1.0;
  double huber_sigmas = 2.0;
  int max_iterations = 20;
  int min_points = 4;
};
bool localise_frame(const CameraIntrinsics& intrinsics, const std::vector<Eigen::Vector3d>& points_w,
                    const std::vector<Eigen::Vector2d>& pixels, const LocalisationOptions& options, SE3* T_W_C);

}  // namespace srslam
