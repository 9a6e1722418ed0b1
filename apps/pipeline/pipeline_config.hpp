#pragma once
// Every setting of `srslam run`: its key (`section.name`), what it means, and its default for
// each kind of input, in one table (pipeline_config.cpp) through which reading a config file,
// `--print-config` and the defaults all go. A key that no setting has is an error naming it (a
// typo must not silently fall back to a default); so is a key of the older flat files, naming
// the key that replaced it.
#include <string>

#include "apps/pipeline/run_fault_options.hpp"
#include "global/mapper/global_mapper.hpp"
#include "global/joining/submap_joining.hpp"
#include "local/submap/submap_builder.hpp"
#include "local/frontend/video_front_end.hpp"

namespace srslam {

struct RunOptions;

struct PipelineConfig {
  SubmapBuilderOptions local;
  GlobalMapperOptions global;
  VideoFrontEndOptions video;  // video and image-sequence inputs only
  JoiningOptions joining;  // the joining problem, solved at the end (and after accepted loops, join_after_loops)
  bool join_after_loops = false;
  RunFaultOptions faults;  // test hooks (RunOptions::faults), never from the file
  bool outputs_from_joining = false;  // trajectory.txt and map.ply from the final join, not the pose graph
};

// The inputs whose defaults differ: an on-disk observation dataset (`srslam simulate`'s format)
// or an image input (a video, an image folder, a TUM or EuRoC layout).
enum class InputKind { synthetic, video };

// How `srslam run` tells the two apart.
InputKind input_kind(const std::string& input);

// The defaults of an input kind: the options structs' own, except where the table gives one for
// that kind.
PipelineConfig pipeline_defaults(InputKind kind);
// pipeline_defaults(InputKind::video): the anchors' published values (Civera et al. 2010:
// σ_px = 1, ρ0 = 1, σ_ρ = 1; SceneLib: 4 m/s², 6 rad/s² at 30 Hz), 1-point RANSAC, a finer grid.
PipelineConfig video_pipeline_defaults();

// The defaults of `kind` with the settings of the file at `path` (none for an empty path).
// Throws InputError naming the file and key of the first problem.
PipelineConfig read_pipeline_config(const std::string& path, InputKind kind = InputKind::synthetic);

// The config of a run: its input's defaults, its --config file, its test hooks.
PipelineConfig run_pipeline_config(const RunOptions& options);

// Every setting of `config` as a commented YAML file that reads back to the same settings;
// `about` (one line) says in its header which defaults these are.
std::string pipeline_config_yaml(const PipelineConfig& config, const std::string& about);

// What `srslam run --print-config` prints: the settings a run with these options would use (the
// defaults of its input, or of a synthetic dataset without one, under its --config file).
std::string run_pipeline_config_yaml(const RunOptions& options);

}  // namespace srslam
