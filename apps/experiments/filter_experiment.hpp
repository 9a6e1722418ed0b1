#pragma once
// Running the paper's filters side by side on one dataset: the map they start from, the
// measurements of each frame, and lockstep (ALGORITHM.md §7): every discrete decision is
// taken once, by the reference filter, and applied to all, so that a comparison measures
// the filters and not a threshold.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "datasets/dataset.hpp"
#include "local/filter.hpp"

namespace srslam {

struct XyzMapOptions {
  size_t feature_count = 30;           // landmarks put in the state at the start
  double prior_sigma_m = 0.05;         // their prior, per axis, around a draw from it
  double camera_sigma_pos_m = 1e-3;
  double camera_sigma_rot_rad = 1e-3;
  double camera_sigma_vel_mps = 0.05;
  double camera_sigma_angvel_radps = 0.05;
  uint64_t seed = 1;
};

struct ExperimentStart {
  FilterState state;
  Eigen::MatrixXd covariance;
  std::vector<long> feature_ids;  // in state order
};

// The landmarks observed in most frames go into the state as XYZ points with a noisy prior;
// the camera starts at the ground truth of frame 0 with a small uncertainty.
ExperimentStart build_xyz_start(const Dataset& data, const XyzMapOptions& options);

// Targets and pixels of one frame: the features of `layout` (found by id) and the known points
// observed in it, at most max_observed of them, in the order of the observations.
struct FrameMeasurements {
  std::vector<MeasurementTarget> targets;
  Eigen::VectorXd z;
};
FrameMeasurements frame_measurements(const Dataset& data, long frame, const MapLayout& layout, size_t max_observed);

struct StepTimes {
  double predict_ms = 0, innovation_ms = 0, update_ms = 0;
};

struct LockstepStep {
  bool reference_recovered = false;
  std::vector<StepResult> predict, update;  // per filter
  std::vector<StepTimes> times;             // per filter, wall clock of each call
  size_t measured = 0;
};

// One operation on one filter in a given form (automatic: configured, recovering if needed).
using LockstepOperation = std::function<StepResult(Filter&, StepForm)>;

// A feature operation (add, convert) as a lockstep operation: `op(central)` runs it.
StepResult feature_step(const std::function<FeatureStatus(bool central)>& op, StepForm form);

class LockstepRunner {
 public:
  // filters[0] is the reference.
  explicit LockstepRunner(std::vector<Filter*> filters) : filters_(std::move(filters)) {}

  // One operation in every filter. The reference runs it automatically; the others follow its
  // form. If a follower needs the recovery and the reference did not (their factors differ by
  // rounding, and a step at the edge of indefiniteness can go either way), every filter is put
  // back to its snapshot and all redo it in the central form: one decision, taken for all.
  std::vector<StepResult> apply(const LockstepOperation& op, std::vector<double>* ms = nullptr) {
    return apply(op, ms, nullptr);
  }

  // The same for an operation a filter may refuse without being broken (a feature that cannot
  // be added or converted yet): if any filter refuses it, every filter is put back, so the
  // layouts never diverge. Returns the results, with `refused` set when it was undone.
  std::vector<StepResult> apply_or_undo(const LockstepOperation& op, bool* refused);

  // A whole frame: predict, predict the measurements of m, update with the predictable ones.
  LockstepStep step(double dt_s, const FrameMeasurements& m);

  long realigned_steps() const { return realigned_; }  // steps redone in every filter

 private:
  // `snapshots`: the filters as they were before the operation, when the caller already has them.
  std::vector<StepResult> apply(const LockstepOperation& op, std::vector<double>* ms,
                                const std::vector<std::unique_ptr<Filter>>* snapshots);

  std::vector<Filter*> filters_;
  long realigned_ = 0;
};

// Camera-pose NEES against the truth, e = [r_true − r_est; Log(R_estᵀ R_true)] (ALGORITHM.md §1).
double camera_pose_nees(const Filter& filter, const StampedPose& truth);

// Normwise relative differences of two filters' mean and covariance (ALGORITHM.md §7).
double relative_mean_difference(const Filter& a, const Filter& b);
double relative_covariance_difference(const Filter& a, const Filter& b);

}  // namespace srslam
