#include "local/features/lockstep.hpp"

#include <chrono>

namespace srslam {

StepResult feature_step(const std::function<FeatureStatus(bool central)>& op, StepForm form) {
  StepResult r;
  FeatureStatus st = op(form == StepForm::central);
  if (!st.ok && form == StepForm::automatic) {
    r.recovered = true;
    r.what = st.what;
    st = op(true);
  } else if (form == StepForm::central) {
    r.recovered = true;
  }
  r.ok = st.ok;
  if (!st.ok) r.what += (r.what.empty() ? "" : "; ") + st.what;
  return r;
}

std::vector<StepResult> LockstepRunner::apply_or_undo(const LockstepOperation& op, bool* refused) {
  // One filter needs no snapshot: its feature operations leave it untouched when they fail.
  if (filters_.size() == 1) {
    std::vector<StepResult> out = apply(op, nullptr, nullptr);
    *refused = !out[0].ok;
    return out;
  }
  std::vector<std::unique_ptr<Filter>> before;
  for (Filter* f : filters_) before.push_back(f->clone());
  std::vector<StepResult> out = apply(op, nullptr, &before);
  *refused = false;
  for (const StepResult& r : out) *refused = *refused || !r.ok;
  if (*refused)
    for (size_t f = 0; f < filters_.size(); ++f) filters_[f]->restore(*before[f]);
  return out;
}

std::vector<StepResult> LockstepRunner::apply(const LockstepOperation& op, std::vector<double>* ms,
                                              const std::vector<std::unique_ptr<Filter>>* taken) {
  using Clock = std::chrono::steady_clock;
  const size_t F = filters_.size();
  std::vector<std::unique_ptr<Filter>> own;
  if (!taken && F > 1)  // a single filter has no follower to disagree with
    for (Filter* f : filters_) own.push_back(f->clone());
  const std::vector<std::unique_ptr<Filter>>& snapshots = taken ? *taken : own;
  const auto run_all = [&](StepForm reference_form) {
    std::vector<StepResult> out;
    if (ms) ms->assign(F, 0.0);
    for (size_t f = 0; f < F; ++f) {
      const StepForm form = f == 0 ? reference_form
                            : out[0].recovered ? StepForm::central
                                               : StepForm::configured;
      const auto t0 = Clock::now();
      out.push_back(op(*filters_[f], form));
      if (ms) (*ms)[f] = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    }
    return out;
  };
  std::vector<StepResult> out = run_all(StepForm::automatic);
  bool split = false;
  for (size_t f = 1; f < F; ++f) split = split || (out[f].recovered && !out[0].recovered);
  if (!split) return out;
  for (size_t f = 0; f < F; ++f) filters_[f]->restore(*snapshots[f]);
  ++realigned_;
  return run_all(StepForm::central);
}

}  // namespace srslam
