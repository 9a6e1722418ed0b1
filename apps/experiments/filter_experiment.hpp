#pragma once
// Running the paper's filters side by side on one dataset: the map they start from, the
// measurements of each frame, and lockstep (docs/algorithm.md §7): every discrete decision is
// taken once, by the reference filter, and applied to all, so that a comparison measures
// the filters and not a threshold.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "datasets/dataset.hpp"
#include "apps/experiments/lockstep_frame.hpp"
#include "local/filter/filter.hpp"
#include "local/features/lockstep.hpp"

namespace srslam {

struct XyzMapOptions {
  size_t feature_count = 30;           // landmarks put in the state at the start
  double prior_sigma_m = 0.05;         // their prior, per axis, around a draw from it
  double camera_sigma_pos_m = 1e-3;
  double camera_sigma_rot_rad = 1e-3;
  double camera_sigma_vel_mps = 0.05;
  double camera_sigma_angvel_radps = 0.05;
  uint64_t seed = 1;
};

struct ExperimentStart {
  FilterState state;
  Eigen::MatrixXd covariance;
  std::vector<long> feature_ids;  // in state order
};

// The landmarks observed in most frames go into the state as XYZ points with a noisy prior;
// the camera starts at the ground truth of frame 0 with a small uncertainty.
ExperimentStart build_xyz_start(const Dataset& data, const XyzMapOptions& options);

// Targets and pixels of one frame: the features of `layout` (found by id) and the known points
// observed in it, at most max_observed of them, in the order of the observations.
FrameMeasurements frame_measurements(const Dataset& data, long frame, const MapLayout& layout, size_t max_observed);

// Camera-pose NEES against the truth, e = [r_true − r_est; Log(R_estᵀ R_true)] (docs/algorithm.md §1).
double camera_pose_nees(const Filter& filter, const StampedPose& truth);

// Normwise relative differences of two filters' mean and covariance (docs/algorithm.md §7).
double relative_mean_difference(const Filter& a, const Filter& b);
double relative_covariance_difference(const Filter& a, const Filter& b);

}  // namespace srslam
