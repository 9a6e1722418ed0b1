#pragma once
// Faults a reliability test injects into `srslam run` (docs/reliability.md). They are test
// hooks, not settings: hidden options of the command (--inject-update-failure-every,
// --inject-nan-observations), never keys of its config file. None by default.

namespace srslam {

struct RunFaultOptions {
  long update_failure_every = 0;        // every n-th filter update fails its downdate and recovers; 0: never
  double nan_observation_fraction = 0;  // synthetic inputs: observations replaced by NaN pixels
};

}  // namespace srslam
