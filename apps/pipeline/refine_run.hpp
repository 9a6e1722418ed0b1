#pragma once
// `srslam refine RUN_DIR` (docs/architecture.md, "Offline refinement"): a finished run's submaps
// and its global layer, replayed from them, become one bundle adjustment over keyframes
// (global/refine/), and every frame's pose is then solved again against the refined landmarks.
// Writes RUN_DIR/refined/: trajectory.txt (TUM, every frame), map.ply, summary.json, the
// reprojection errors' plot, and the map as a COLMAP text model in colmap/ (with the keyframe
// images under colmap/images/ for image inputs).
#include <string>

#include "global/refine/bundle_adjustment.hpp"
#include "global/refine/keyframe_selection.hpp"

namespace srslam {

struct RefineOptions {
  std::string run_dir;
  KeyframeOptions keyframes;
  double huber_sigmas = 2.0;        // the loss, in units of the filter's pixel σ
  double max_start_error_px = 25.0;  // a pixel this far from its start is left out (a wrong match)
  // After the first solve, pixels farther than this many σ from their projection are left out
  // and the problem solved again (√χ²₂(0.95) ≈ 2.45); ≤ 0: one solve.
  double outlier_sigmas = 2.45;
  int max_iterations = 100;
  bool refine_intrinsics = false;   // fx fy cx cy k1 k2
  // The filter's constant-velocity model as a prior between consecutive keyframes, at the
  // run's own filter.sigma_acc_mps2 (global/refine/bundle_adjustment.hpp). It measured
  // better on every run of docs/results.md (synthetic loop seed 1: 0.061 → 0.044 %).
  bool motion_prior = true;
  bool colmap_only = false;         // no refinement: the run's own map as a COLMAP model
  bool progress = true;             // drawn only when stderr is a terminal
  int threads = 2;
};

// Returns 0; throws InputError (naming the file and the problem) for a run it cannot read.
int run_refine(const RefineOptions& options);

}  // namespace srslam
