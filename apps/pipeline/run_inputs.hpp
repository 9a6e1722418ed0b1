#pragma once
// What a run reads before it writes anything: the input opened and checked, the settings, the
// ground truth, and the world frame of the outputs. `srslam run` and `srslam refine` (which
// reads a finished run's manifest) open a run's input the same way.
#include <vector>

#include "apps/pipeline/pipeline_config.hpp"
#include "apps/pipeline/run_pipeline.hpp"
#include "apps/pipeline/video_run_loop.hpp"
#include "common/se3.hpp"
#include "common/trajectory_io.hpp"
#include "datasets/dataset.hpp"
#include "datasets/frame_faults.hpp"
#include "local/features/tracker.hpp"

namespace srslam {

// A run's inputs, opened and checked before anything is written.
struct RunInputs {
  bool video = false;  // a video or an image sequence: the video front end (apps/pipeline/video_run_loop.hpp)
  std::vector<FrameFault> frame_faults;
  VideoInput vin;      // video only
  PipelineConfig cfg;
  Dataset data;        // a video's holds its calibration only
  Trajectory gt;       // --gt, else the input's own; may be empty
};

// Opens and checks the input of `o`; throws InputError naming what is wrong.
RunInputs open_run_inputs(const RunOptions& o);

// The settings a run with options `o` uses: its --config over the input's defaults, with
// --single-map and --no-loop-closure applied.
PipelineConfig run_config(const RunOptions& o);

// The world frame of the outputs: the first camera's, or the ground truth's when the dataset
// has known reference points (they are given in it, like MonoSLAM's target, and fix gauge and
// scale at the start).
struct WorldStart {
  SE3 T_W_B0;
  std::vector<KnownPoint> known_in_base;
};

WorldStart world_start(const Dataset& data);

}  // namespace srslam
