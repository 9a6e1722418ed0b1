#pragma once
// Every tunable of `srslam run`, with its default, read from one flat YAML file. A key that no
// component reads is an error naming it (a typo must not silently fall back to a default).
#include <string>

#include "global/mapper/global_mapper.hpp"
#include "global/joining/submap_joining.hpp"
#include "local/submap/submap_builder.hpp"
#include "local/frontend/video_front_end.hpp"

namespace srslam {

// Faults a reliability test injects into a run (README, "Reliability"); none by default.
struct RunFaultOptions {
  double nan_observation_fraction = 0;  // observations replaced by NaN pixels (synthetic inputs)
};

struct PipelineConfig {
  SubmapBuilderOptions local;
  GlobalMapperOptions global;
  VideoFrontEndOptions video;  // video and image-sequence inputs only
  JoiningOptions joining;  // the joining problem after accepted loops and at the end
  RunFaultOptions faults;
  bool outputs_from_joining = false;  // trajectory.txt and map.ply from the final join, not the pose graph
};

// Defaults for an empty path. Throws InputError naming the file and key of the first problem.
PipelineConfig read_pipeline_config(const std::string& path);
// The same, starting from `defaults` instead of the synthetic datasets' ones.
PipelineConfig read_pipeline_config(const std::string& path, PipelineConfig defaults);

// The defaults of a video or image-sequence input: the anchors' published values (Civera et
// al. 2010: σ_px = 1, ρ0 = 1, σ_ρ = 1; SceneLib: 4 m/s², 6 rad/s² at 30 Hz) and 1-point RANSAC.
PipelineConfig video_pipeline_defaults();

// The keys and their defaults as a YAML document (README and `--print-config`).
std::string default_pipeline_config_yaml();

}  // namespace srslam
