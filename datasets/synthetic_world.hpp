#pragma once
// Synthetic worlds with exact ground truth: the scenarios of the paper's experiments (grid,
// tumble) and loops for the submap system. Deterministic for a given seed; the world, the
// motion and the measurement noise draw from separate streams, so adding outliers does not
// move the landmarks.
#include <cstdint>
#include <string>
#include <vector>

#include "datasets/dataset.hpp"

namespace srslam {

struct SyntheticOptions {
  long frames = 0;  // 0: the scenario's default (two laps for the loops, 500 otherwise)
  uint64_t seed = 1;
  double pixel_sigma_px = 0.5;
  bool lens_distortion = false;
  double gross_outlier_fraction = 0.0;      // pixel replaced by a uniform draw over the image
  double wrong_association_fraction = 0.0;  // labelled with the id of another visible landmark
  int known_point_count = 4;                // reference points visible in frame 0
  double true_sigma_acc_mps2 = 0.5;         // tumble: per-axis linear acceleration
  double true_sigma_alpha_radps2 = 0.5;     // tumble: per-axis angular acceleration
  double loop_speed_mps = 1.0;
  int min_visible = 15;
};

// Counts of how a run of the generator bent its own rules, reported by `srslam simulate`.
struct SyntheticReport {
  long redrawn_impulses = 0;     // tumble: impulses drawn again to keep min_visible in view
  long forced_impulses = 0;      // tumble: no draw kept min_visible; the best of them was used
  long min_visible_seen = 0;     // the fewest landmarks in view over all frames
};

std::vector<std::string> synthetic_scenario_names();

// Throws InputError listing the known scenarios when `name` is not one of them.
Dataset simulate_scenario(const std::string& name, const SyntheticOptions& options,
                          SyntheticReport* report = nullptr);

// 320x240, 80 degrees horizontal field of view, 30 fps; optional radial-tangential distortion.
CameraIntrinsics synthetic_camera(bool lens_distortion);

}  // namespace srslam
