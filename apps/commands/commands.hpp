#pragma once
// Each subcommand of `srslam` is registered by one function; its work is a plain function of
// an options struct, so tests run it in-process without a shell.
#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>
#include <vector>

namespace srslam {

struct SimulateCommandOptions {
  std::string scenario;
  long frames = 0;
  uint64_t seed = 1;
  std::string out_dir;
  double pixel_sigma_px = 0.5;
  bool lens_distortion = false;
  double gross_outlier_fraction = 0.0;
  double wrong_association_fraction = 0.0;
  int known_point_count = 4;
};
int run_simulate(const SimulateCommandOptions& options);
void add_simulate_command(CLI::App& app);

struct EvalCommandOptions {
  std::string gt_path;
  std::string est_path;
  std::string align = "sim3";
  double max_dt_s = 0.01;
  double rpe_delta_m = 1.0;
  std::string json_path;
};
int run_eval(const EvalCommandOptions& options);
void add_eval_command(CLI::App& app);

struct BenchCommandOptions {
  std::vector<long> sizes = {100, 200, 400, 800, 1600};
  long observed = 12;
  long frames = 20;
  std::string filters = "ekf,ukf,srukf_dense,srukf";
  std::string sigma_scheme = "central";
  bool sequential_update = false;
  uint64_t seed = 1;
  std::string json_path;
  std::string plot_path;
  int threads = 0;  // the filters' and the GEMM reference's threads; 0: OMP_NUM_THREADS (OpenMP's default)
  bool as_tracker = false;  // also the tracker's frame: every entry predicted, one-point RANSAC, the update
};
int run_bench(const BenchCommandOptions& options);
void add_bench_command(CLI::App& app);

struct NeesCommandOptions {
  std::string scenario = "tumble";
  int runs = 50;
  long frames = 500;
  std::string filters = "ekf,ukf,srukf";
  std::string sigma_scheme = "central";
  uint64_t seed = 1;
  int threads = 1;
  long inject_update_failure_every = 0;
  std::string json_path;
  std::string plot_path;
};
int run_nees(const NeesCommandOptions& options);
void add_nees_command(CLI::App& app);

// `srslam run`; its options are RunOptions (apps/pipeline/run_pipeline.hpp).
void add_run_command(CLI::App& app);

// `srslam refine RUN_DIR`; its options are RefineOptions (apps/pipeline/refine_run.hpp).
struct RefineOptions;
void add_refine_command(CLI::App& app);
// The refinement's own options, shared with `srslam run --refine`.
void add_refine_options(CLI::App* sub, RefineOptions* options);

// "a,b,,c" → {"a", "b", "c"}.
std::vector<std::string> split_comma_list(const std::string& list);

}  // namespace srslam
