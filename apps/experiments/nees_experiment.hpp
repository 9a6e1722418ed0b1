#pragma once
// The paper's consistency experiments (Figs. 2 and 3): R Monte-Carlo runs of a synthetic
// scenario, every filter in lockstep, features entering as inverse depth and leaving as the
// camera moves, and the camera-pose NEES averaged over the runs.
//
// What is fixed by the experiment, not tuned: the truth's accelerations (σ = 0.5 m/s² and
// 0.5 rad/s² per axis in tumble, none in grid), the filter's assumption of twice that
// (1 m/s², 1 rad/s²), the pixel noise (0.5 px, assumed exactly), and the few known points
// that fix gauge and scale at the start.
#include <cstdint>
#include <string>
#include <vector>

#include "local/features/map_management.hpp"
#include "local/models/sigma_points.hpp"

namespace srslam {

struct NeesOptions {
  std::string scenario = "tumble";  // grid | tumble
  int runs = 50;
  long frames = 500;
  std::vector<std::string> filters = {"ekf", "ukf", "srukf"};
  uint64_t seed = 1;
  SigmaScheme sigma_scheme;
  double model_sigma_acc_mps2 = 1.0;
  double model_sigma_alpha_radps2 = 1.0;
  double pixel_sigma_px = 0.5;
  double gate_probability = 0.999;     // χ²(2) gate on each innovation
  double camera_sigma_pos_m = 1e-3;    // initial camera uncertainty, drawn into the start
  double camera_sigma_rot_rad = 1e-3;
  double camera_sigma_vel_mps = 0.01;
  double camera_sigma_angvel_radps = 0.01;
  MapManagementOptions map;
  int threads = 1;                     // runs in parallel; the figures do not depend on it
  long inject_update_failure_every = 0;  // fault injection: FilterOptions::inject_update_failure_every
};

struct NeesFilterResult {
  std::vector<double> anees;     // per frame, over the runs still going
  std::vector<int> runs_alive;   // per frame
  long failures = 0;             // runs this filter could not go on with
  std::vector<std::string> failure_reasons;  // one per failed run: run, frame, why
  long recoveries = 0;           // numerical recoveries (central form), all runs
  double fraction_in_bounds = 0;
  double mean_anees = 0;         // over frames
  long first_frame_out = -1;     // the first frame whose ANEES leaves the bounds (−1: never)
  long sustained_exit_frame = -1;  // from this frame on, ANEES stays above the upper bound
};

struct NeesResult {
  long frames = 0;
  int runs = 0;
  std::vector<std::string> filters;
  std::vector<NeesFilterResult> per_filter;  // in `filters` order
  double lower_bound = 0, upper_bound = 0;
  double ukf_srukf_max_norm_diff = -1;       // −1 when ukf or srukf is not run
  std::vector<double> ukf_srukf_norm_diff;   // per frame, maximum over runs
  long realigned_steps = 0;                  // lockstep steps redone in the central form for all
  long refused_feature_operations = 0;       // adds / conversions refused by a filter, undone in all
  long max_state_dim = 0;
  double mean_visible_features = 0;
};

// Throws InputError for an unknown scenario or filter, or runs < 1 or frames < 2.
NeesResult run_nees_experiment(const NeesOptions& options);

}  // namespace srslam
