#include <cstdio>
#include <memory>

#include "apps/commands/commands.hpp"
#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "common/trajectory_metrics.hpp"

namespace srslam {

int run_eval(const EvalCommandOptions& o) {
  if (!(o.max_dt_s >= 0)) throw InputError("--max-dt: must be non-negative");
  if (!(o.rpe_delta_m > 0)) throw InputError("--rpe-delta: must be positive");
  TrajectoryMetricsOptions mo;
  mo.alignment = parse_alignment_kind(o.align);
  mo.max_dt_s = o.max_dt_s;
  mo.rpe_delta_m = o.rpe_delta_m;
  const Trajectory gt = read_tum_trajectory(o.gt_path);
  const Trajectory est = read_tum_trajectory(o.est_path);
  const TrajectoryMetrics m = evaluate_trajectory(gt, est, mo);
  std::printf("matched poses     %zu of %zu\n", m.matched_poses, gt.size());
  std::printf("ATE rmse          %.6g m (%.4g %% of %.4g m path)\n", m.ate_rmse_m, m.ate_percent_of_path,
              m.path_length_m);
  std::printf("ATE mean/med/max  %.6g / %.6g / %.6g m\n", m.ate_mean_m, m.ate_median_m, m.ate_max_m);
  std::printf("RPE (%.3g m)       %.6g m, %.6g deg over %zu pairs\n", o.rpe_delta_m, m.rpe_trans_rmse_m,
              m.rpe_rot_rmse_deg, m.rpe_pairs);
  std::printf("alignment         %s, scale %.9g\n", o.align.c_str(), m.scale);
  if (!o.json_path.empty()) write_file_atomically(o.json_path, metrics_to_json(m).dump(2) + "\n");
  return 0;
}

void add_eval_command(CLI::App& app) {
  auto o = std::make_shared<EvalCommandOptions>();
  CLI::App* sub = app.add_subcommand("eval", "ATE and RPE of a TUM trajectory against ground truth");
  sub->add_option("--gt", o->gt_path, "Ground truth, TUM format")->required();
  sub->add_option("--est", o->est_path, "Estimate, TUM format")->required();
  sub->add_option("--align", o->align, "sim3, se3 or none")->capture_default_str();
  sub->add_option("--max-dt", o->max_dt_s, "Largest timestamp difference for a match [s]")->capture_default_str();
  sub->add_option("--rpe-delta", o->rpe_delta_m, "RPE distance along the ground truth [m]")->capture_default_str();
  sub->add_option("--json", o->json_path, "Write the figures as JSON");
  sub->callback([o]() { run_eval(*o); });
}

}  // namespace srslam
