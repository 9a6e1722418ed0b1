#include "apps/pipeline/run_inputs.hpp"

#include "common/error.hpp"

namespace srslam {

RunInputs open_run_inputs(const RunOptions& o) {
  if (o.input_dir.empty()) throw InputError("run: --input is required");
  if (o.out_dir.empty()) throw InputError("run: --out is required");
  if (o.max_frames < 0)
    throw InputError("run: --max-frames: must be ≥ 0 (0: every frame), got " + std::to_string(o.max_frames));
  RunInputs in;
  in.video = input_kind(o.input_dir) == InputKind::video;
  for (const std::string& text : o.frame_faults) in.frame_faults.push_back(parse_frame_fault(text));
  if (!in.video && !in.frame_faults.empty())
    throw InputError(o.input_dir + ": --inject-frame-fault needs a video or image input, this is an observation dataset");
  if (!in.video && (!o.viz_path.empty() || o.live))
    throw InputError(o.input_dir + ": --viz and --live draw on images; this is an observation dataset");
  if (in.video) {
    in.vin = open_video_input(o.input_dir, o.calib_path, o.fps, o.rescale_calib);
    in.vin.source = with_frame_faults(std::move(in.vin.source), in.frame_faults);
  }
  if (in.video)
    in.data.calibration = in.vin.calibration;
  else
    in.data = read_dataset(o.input_dir);
  in.gt = !o.gt_path.empty() ? read_tum_trajectory(o.gt_path) : in.video ? in.vin.groundtruth : in.data.groundtruth;
  // A ground truth file without a pose would silently leave the run unevaluated.
  if (!o.gt_path.empty() && in.gt.empty()) throw InputError(o.gt_path + ": no poses (an empty ground truth)");
  if (in.video && o.gt_path.empty() && !in.vin.source->info().groundtruth_path.empty() && in.gt.empty())
    throw InputError(in.vin.source->info().groundtruth_path + ": no poses (an empty ground truth)");
  in.cfg = run_config(o);
  return in;
}

PipelineConfig run_config(const RunOptions& o) {
  PipelineConfig cfg = run_pipeline_config(o);
  if (o.single_map) cfg.local.single_map = true;
  if (o.no_loop_closure) {
    cfg.global.max_candidates_per_submap = 0;
    cfg.global.appearance_loops = false;  // video inputs: descriptor candidates too
  }
  return cfg;
}

WorldStart world_start(const Dataset& data) {
  WorldStart w;
  if (data.known_points.empty() || data.groundtruth.empty()) return w;
  const StampedPose& g0 = data.groundtruth[0];
  w.T_W_B0 = SE3(SO3(g0.orientation.toRotationMatrix()), g0.position);
  const SE3 T_B0_W = w.T_W_B0.inverse();
  for (const Landmark& k : data.known_points) w.known_in_base.push_back({k.id, T_B0_W * k.position});
  return w;
}

}  // namespace srslam
