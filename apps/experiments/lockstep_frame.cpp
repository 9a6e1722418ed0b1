#include "apps/experiments/lockstep_frame.hpp"

#include <chrono>

namespace srslam {

LockstepStep step_frame(LockstepRunner& runner, double dt, const FrameMeasurements& m) {
  using Clock = std::chrono::steady_clock;
  const std::vector<Filter*>& filters = runner.filters();
  const size_t F = filters.size();
  LockstepStep out;
  out.times.assign(F, StepTimes{});
  std::vector<double> ms;
  out.predict = runner.apply([dt](Filter& f, StepForm form) { return f.predict(dt, form); }, &ms);
  for (size_t f = 0; f < F; ++f) out.times[f].predict_ms = ms[f];
  out.reference_recovered = out.predict[0].recovered;
  if (m.targets.empty()) return out;

  PredictedMeasurements ref;
  for (size_t f = 0; f < F; ++f) {
    const auto t0 = Clock::now();
    PredictedMeasurements p = filters[f]->predict_measurements(m.targets);
    out.times[f].innovation_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (f == 0) ref = std::move(p);
  }
  std::vector<size_t> chosen;
  for (size_t t = 0; t < m.targets.size(); ++t)
    if (ref.predictable[t]) chosen.push_back(t);
  Eigen::VectorXd z(2 * static_cast<Eigen::Index>(chosen.size()));
  for (size_t k = 0; k < chosen.size(); ++k)
    z.segment<2>(2 * static_cast<Eigen::Index>(k)) = m.z.segment<2>(2 * static_cast<Eigen::Index>(chosen[k]));
  out.measured = chosen.size();
  out.update = runner.apply([&](Filter& f, StepForm form) { return f.update(chosen, z, form); }, &ms);
  for (size_t f = 0; f < F; ++f) out.times[f].update_ms = ms[f];
  out.reference_recovered = out.reference_recovered || out.update[0].recovered;
  return out;
}

}  // namespace srslam
