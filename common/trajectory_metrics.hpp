#pragma once
// The accuracy figures of `srslam eval` and of a run's summary: ATE after alignment and RPE
// over a fixed distance along the ground-truth path.
#include <nlohmann/json.hpp>

#include "common/alignment.hpp"
#include "common/trajectory_io.hpp"

namespace srslam {

struct TrajectoryMetricsOptions {
  AlignmentKind alignment = AlignmentKind::sim3;
  double max_dt_s = 0.01;
  double rpe_delta_m = 1.0;
};

struct TrajectoryMetrics {
  size_t matched_poses = 0;
  double ate_rmse_m = 0, ate_mean_m = 0, ate_median_m = 0, ate_max_m = 0;
  double path_length_m = 0;
  double ate_percent_of_path = 0;
  double scale = 1;
  double rpe_trans_rmse_m = 0;
  double rpe_rot_rmse_deg = 0;
  size_t rpe_pairs = 0;
};

// Throws InputError when fewer than 3 poses associate or the alignment is degenerate.
TrajectoryMetrics evaluate_trajectory(const Trajectory& gt, const Trajectory& est,
                                      const TrajectoryMetricsOptions& options);

// The keys documented for srslam eval (ate_rmse, ..., matched_poses).
nlohmann::json metrics_to_json(const TrajectoryMetrics& m);

}  // namespace srslam
