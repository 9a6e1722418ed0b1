#pragma once
// Every tunable of `srslam run`, with its default, read from one flat YAML file. A key that no
// component reads is an error naming it (a typo must not silently fall back to a default).
#include <string>

#include "global/global_mapper.hpp"
#include "local/submap_builder.hpp"

namespace srslam {

// Faults a reliability test injects into a run (README, "Reliability"); none by default.
struct RunFaultOptions {
  double nan_observation_fraction = 0;  // observations replaced by NaN pixels (synthetic inputs)
};

struct PipelineConfig {
  SubmapBuilderOptions local;
  GlobalMapperOptions global;
  RunFaultOptions faults;
};

// Defaults for an empty path. Throws InputError naming the file and key of the first problem.
PipelineConfig read_pipeline_config(const std::string& path);

// The keys and their defaults as a YAML document (README and `--print-config`).
std::string default_pipeline_config_yaml();

}  // namespace srslam
