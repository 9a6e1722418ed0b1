#pragma once
// Running several filters side by side in lockstep: every discrete decision is taken once, by
// the reference filter, and applied to all, so that a comparison measures the filters and not a
// threshold. With one filter it is simply the way the tracker steps it (the automatic form, with
// the central-form recovery). The experiments' whole-frame stepping with timings is in
// apps/experiments/lockstep_frame.hpp.
#include <Eigen/Core>
#include <functional>
#include <memory>
#include <vector>

#include "local/filter/filter.hpp"

namespace srslam {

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

  const std::vector<Filter*>& filters() const { return filters_; }
  long realigned_steps() const { return realigned_; }  // steps redone in every filter

 private:
  // `snapshots`: the filters as they were before the operation, when the caller already has them.
  std::vector<StepResult> apply(const LockstepOperation& op, std::vector<double>* ms,
                                const std::vector<std::unique_ptr<Filter>>* snapshots);

  std::vector<Filter*> filters_;
  long realigned_ = 0;
};

}  // namespace srslam
