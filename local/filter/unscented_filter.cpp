#include "local/filter/unscented_filter.hpp"

#include <Eigen/LU>

namespace srslam {

template <typename Attempt>
StepResult UnscentedFilter::run_with_recovery(StepForm form, Attempt attempt) {
  const Eigen::VectorXd x0 = state_.x;
  const Eigen::Matrix3d R0 = state_.R_E;
  StepResult r;
  std::string why;
  if (form != StepForm::central) {
    if (attempt(false, &why)) return r;
    state_.x = x0;
    state_.R_E = R0;
  }
  r.recovered = true;
  r.what = form == StepForm::central ? "central form requested" : why;
  std::string why_central;
  if (!attempt(true, &why_central)) {
    r.ok = false;
    r.what += "; central form also failed: " + why_central;
  }
  return count(r);
}

StepResult UnscentedFilter::predict(double dt, StepForm form) {
  forget_predicted_measurements();  // of the state before the motion
  const Eigen::Index c = state_.layout.camera_offset();
  const long La = static_cast<long>(state_.x.size()) + kProcessNoiseDim;
  const Eigen::Matrix<double, 6, 6> SQ =
      process_noise_covariance(options_.motion, dt).diagonal().cwiseSqrt().asDiagonal();
  return run_with_recovery(form, [&](bool central, std::string* why) {
    const SigmaWeights w = step_weights(options_.sigma_scheme, La, central);
    const Vector12d cam = state_.x.segment<12>(c);
    const Eigen::Matrix3d R_next = next_reference_rotation(state_.R_E, cam, dt);
    const PropagatedCameras pc =
        propagate_sigma_cameras(cam, augmented_camera_rows(sigma_factor(), c, SQ), w, state_.R_E, R_next, dt);
    if (!predict_covariance(pc, w, why)) return false;
    state_.x.segment<12>(c) = pc.mean;
    state_.R_E = R_next;
    return true;
  });
}

PredictedMeasurements UnscentedFilter::predict_measurements(const std::vector<MeasurementTarget>& targets) {
  targets_ = targets;
  const SigmaWeights w = sigma_weights(options_.sigma_scheme, static_cast<long>(state_.x.size()));
  projections_ = project_sigma_points(*camera_, state_, sigma_factor(), w.gamma, targets);
  PredictedMeasurements out;
  out.targets = targets;
  out.predictable = projections_.predictable;
  out.mean.setZero(projections_.center.size());
  out.innovation_covariance.assign(targets.size(), Eigen::Matrix2d::Zero());
  for (size_t t = 0; t < targets.size(); ++t) {
    if (!out.predictable[t]) continue;
    // The 2×2 block of P_yy straight from the deviations: O(N) per target, and the same
    // number the factor form would give, since S_yᵀS_y = P_yy.
    Eigen::Vector2d mean;
    Eigen::Matrix2d Pyy = target_deviation_covariance(projections_, t, w, &mean);
    Pyy.diagonal().array() += pixel_variance();
    out.mean.segment<2>(2 * static_cast<Eigen::Index>(t)) = mean;
    out.innovation_covariance[t] = Pyy;
    // A negative W0 can make even a 2×2 block indefinite: no search region can be drawn.
    if (!(Pyy.determinant() > 0 && Pyy(0, 0) > 0)) out.predictable[t] = false;
  }
  return out;
}

StepResult UnscentedFilter::update(const std::vector<size_t>& chosen, const Eigen::VectorXd& z, StepForm form) {
  StepResult bad;
  for (size_t t : chosen)
    if (t >= targets_.size() || !projections_.predictable[t]) {
      bad.ok = false;
      bad.what = "update: target " + std::to_string(t) + " was not predicted";
      return bad;
    }
  if (chosen.empty()) return StepResult{};
  const std::vector<Eigen::Index> cols = measurement_columns(chosen);
  const long N = static_cast<long>(state_.x.size());
  const long every = options_.inject_update_failure_every;
  const bool inject = every > 0 && ++updates_ % every == 0;
  const StepResult result = run_with_recovery(form, [&](bool central, std::string* why) {
    if (inject && !central) {
      *why = "injected downdate failure (inject_update_failure_every = " + std::to_string(every) + ")";
      return false;
    }
    const SigmaWeights w = step_weights(options_.sigma_scheme, N, central);
    const MeasurementDeviations d = measurement_deviations(projections_, cols, w);
    return update_state(d, w, z - d.mean, why);
  });
  // The projections were of the state before this update: another update must predict again
  // (it is refused as "not predicted" otherwise), never reuse them against the new state.
  forget_predicted_measurements();
  return result;
}

}  // namespace srslam
