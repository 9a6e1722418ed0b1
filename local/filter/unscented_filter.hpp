#pragma once
// What the three unscented filters share: sigma points, the models, the weights, the
// recovery policy and the search regions. A derived filter only says how it keeps its
// covariance (dense P, dense-QR factor, structured factor) in predict and update.
#include "local/filter/filter.hpp"
#include "local/filter/unscented_core.hpp"

namespace srslam {

class UnscentedFilter : public Filter {
 public:
  using Filter::Filter;

  StepResult predict(double dt_s, StepForm form) final;
  PredictedMeasurements predict_measurements(const std::vector<MeasurementTarget>& targets) final;
  StepResult update(const std::vector<size_t>& chosen, const Eigen::VectorXd& z, StepForm form) final;

 protected:
  // Upper S with SᵀS = P, the source of the sigma points.
  virtual const Eigen::MatrixXd& sigma_factor() const = 0;
  // Both steps are transactional: on failure (false, `why` says where) the covariance is left
  // as it was, so a recovery needs no copy of an N × N matrix.
  // New covariance from the propagated cameras (the mean is set by the caller).
  virtual bool predict_covariance(const PropagatedCameras& cams, const SigmaWeights& w, std::string* why) = 0;
  // Mean and covariance after the update with these deviations and innovation z − ȳ.
  virtual bool update_state(const MeasurementDeviations& d, const SigmaWeights& w, const Eigen::VectorXd& innovation,
                            std::string* why) = 0;

  // The state's layout changed (features added or deleted): the last predicted measurements
  // refer to entries that moved, so an update must predict them again.
  void forget_predicted_measurements() {
    targets_.clear();
    projections_ = SigmaProjections{};
  }

  double pixel_variance() const { return options_.sigma_pixel_px * options_.sigma_pixel_px; }

 private:
  // Runs `attempt` in the form asked for, falling back to the central form as docs/algorithm.md §6 says.
  template <typename Attempt>
  StepResult run_with_recovery(StepForm form, Attempt attempt);

  SigmaProjections projections_;
  std::vector<MeasurementTarget> targets_;
  long updates_ = 0;  // non-empty updates so far (counts the injected faults)
};

}  // namespace srslam
