// `srslam refine RUN_DIR`: the offline bundle adjustment of a finished run (apps/pipeline/refine_run.hpp).
#include <memory>

#include "apps/commands/commands.hpp"
#include "apps/pipeline/refine_run.hpp"
#include "common/error.hpp"

namespace srslam {

void add_refine_options(CLI::App* sub, RefineOptions* o) {
  sub->add_option("--keyframe-parallax-px", o->keyframes.min_parallax_px,
                  "A new keyframe when the median feature moved this far since the last one (pixels)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--keyframe-max-gap", o->keyframes.max_frames_between,
                  "A new keyframe at the latest this many frames after the last one")
      ->check(CLI::PositiveNumber);
  sub->add_option("--max-iterations", o->max_iterations, "Levenberg-Marquardt iterations of the bundle adjustment")
      ->check(CLI::PositiveNumber);
  sub->add_flag("--refine-intrinsics", o->refine_intrinsics, "Also refine fx, fy, cx, cy, k1, k2");
  sub->add_flag("!--no-motion-prior", o->motion_prior,
                "Leave out the filter's constant-velocity model between consecutive keyframes (the pixels alone)");
}

void add_refine_command(CLI::App& app) {
  auto o = std::make_shared<RefineOptions>();
  CLI::App* sub = app.add_subcommand(
      "refine", "Bundle-adjust a finished run's keyframes and landmarks offline; write RUN_DIR/refined/ and a COLMAP model");
  sub->add_option("RUN_DIR", o->run_dir, "The --out folder of a completed srslam run")->required();
  add_refine_options(sub, o.get());
  sub->add_flag("--colmap-only", o->colmap_only, "No refinement: write the run's own keyframes and map as a COLMAP model");
  sub->callback([o]() { run_refine(*o); });
}

}  // namespace srslam
