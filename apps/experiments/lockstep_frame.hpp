#pragma once
// The experiments' frame step (bench, the identity tests): every filter of a LockstepRunner
// predicts, predicts the measurements of the frame's targets and updates with the ones the
// reference could predict, each call timed on its own.
#include <Eigen/Core>
#include <vector>

#include "local/features/lockstep.hpp"

namespace srslam {

// The targets of one frame and their pixels, 2 rows per target.
struct FrameMeasurements {
  std::vector<MeasurementTarget> targets;
  Eigen::VectorXd z;
};
struct StepTimes {
  double predict_ms = 0, innovation_ms = 0, update_ms = 0;
};

struct LockstepStep {
  bool reference_recovered = false;
  std::vector<StepResult> predict, update;  // per filter
  std::vector<StepTimes> times;             // per filter, wall clock of each call
  size_t measured = 0;
};

// A whole frame in every filter of the runner: predict, predict the measurements of m, update
// with the predictable ones.
LockstepStep step_frame(LockstepRunner& runner, double dt_s, const FrameMeasurements& m);

}  // namespace srslam
