#pragma once
// One interface for the four filters of the paper's comparison (ekf, ukf, srukf_dense,
// srukf): predict; predict measurements with their 2×2 innovation blocks (the search
// regions); update with a chosen subset. They share the motion and measurement models, so
// any difference between them is the filter, never the model.
#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "common/camera.hpp"
#include "local/models/feature_status.hpp"
#include "local/models/filter_state.hpp"
#include "local/models/motion_model.hpp"
#include "local/models/sigma_points.hpp"

namespace srslam {

struct FilterOptions {
  MotionModelOptions motion;
  double sigma_pixel_px = 1.0;  // measurement noise the filter assumes, per axis
  SigmaScheme sigma_scheme;     // unscented filters only
  Eigen::Index update_block_rows = 32;  // srukf: row block of the level-3 downdate (fastest measured)
  bool blocked_update = true;           // srukf: level-3 downdate (false: M sequential rank-1)
  double initial_inverse_depth_per_m = 1.0;  // ρ0 of a new feature (Civera et al.)
  double sigma_inverse_depth_per_m = 1.0;    // σ_ρ of a new feature
  // Fault injection (reliability tests, `srslam run` and `srslam nees --inject-update-failure-every`):
  // every n-th update of an unscented filter reports a failed downdate in its configured form,
  // so the central-form recovery runs and is counted exactly as a real failure's. 0: never.
  long inject_update_failure_every = 0;
};

struct FilterState {
  Eigen::VectorXd x;                                // [map | camera]
  Eigen::Matrix3d R_E = Eigen::Matrix3d::Identity();  // rotation reference outside the state
  MapLayout layout;
};

struct PredictedMeasurements {
  std::vector<MeasurementTarget> targets;
  std::vector<bool> predictable;  // false: some sigma point (or the mean) did not project
  Eigen::VectorXd mean;           // 2 per target (zeros where not predictable)
  std::vector<Eigen::Matrix2d> innovation_covariance;  // the search regions
};

// A step that needed a numerical recovery is counted, not failed (docs/algorithm.md §6).
enum class StepForm {
  automatic,       // the configured scheme; on failure, redo in the central form
  configured,      // the configured scheme only (lockstep follower of a step that did not recover)
  central,         // the central (Julier) form, semidefinite by construction
};

struct StepResult {
  bool ok = true;          // false: the filter cannot go on
  bool recovered = false;  // the configured form failed and the central form was used
  std::string what;        // why, when not ok or recovered
};

class Filter {
 public:
  Filter(std::string name, const PinholeRadTanCamera& camera, const FilterOptions& options)
      : name_(std::move(name)), camera_(&camera), options_(options) {}
  virtual ~Filter() = default;

  const std::string& name() const { return name_; }
  const PinholeRadTanCamera& camera() const { return *camera_; }
  const FilterState& state() const { return state_; }
  const Eigen::VectorXd& mean() const { return state_.x; }
  virtual Eigen::MatrixXd covariance() const = 0;
  // The dim×dim block of P at (offset, offset), without forming P (the SRUKF reads only the
  // columns of S it needs: O(offset·dim²)).
  virtual Eigen::MatrixXd marginal_covariance(Eigen::Index offset, Eigen::Index dim) const = 0;
  long recoveries() const { return recoveries_; }

  virtual void initialise(const FilterState& state, const Eigen::MatrixXd& covariance) = 0;
  virtual StepResult predict(double dt_s, StepForm form = StepForm::automatic) = 0;
  virtual PredictedMeasurements predict_measurements(const std::vector<MeasurementTarget>& targets) = 0;
  // `chosen` indexes the targets of the last predict_measurements; z has 2 rows per chosen target.
  virtual StepResult update(const std::vector<size_t>& chosen, const Eigen::VectorXd& z,
                            StepForm form = StepForm::automatic) = 0;

  // Undelayed inverse-depth initialisation of several features at once (docs/algorithm.md §5); the
  // new entries go in front of the camera block. `central` asks for the recovery form.
  virtual FeatureStatus add_inverse_depth_features(const std::vector<NewFeature>& features, bool central) = 0;
  // Deletion is marginalisation; the other features keep their ids.
  virtual FeatureStatus delete_features(const std::vector<long>& ids) = 0;
  // Inverse depth → XYZ for one entry (docs/algorithm.md §5); it keeps its id and place.
  virtual FeatureStatus convert_to_xyz(long id, bool central) = 0;

  // Snapshots, so that a lockstep step can be undone in every filter when one of them needs
  // the recovery form (docs/algorithm.md §7). restore() takes a clone of the same filter type.
  virtual std::unique_ptr<Filter> clone() const = 0;
  virtual void restore(const Filter& snapshot) = 0;

 protected:
  Eigen::Vector3d camera_position() const { return state_.x.segment<3>(state_.layout.camera_offset() + kCamPos); }
  StepResult count(StepResult r) {
    if (r.recovered) ++recoveries_;
    return r;
  }

  std::string name_;
  const PinholeRadTanCamera* camera_;  // a pointer, so that filters can be copied (snapshots)
  FilterOptions options_;
  FilterState state_;
  long recoveries_ = 0;
};

// "ekf", "ukf", "srukf_dense", "srukf"; throws InputError listing them otherwise.
std::unique_ptr<Filter> make_filter(const std::string& name, const PinholeRadTanCamera& camera,
                                    const FilterOptions& options);
std::vector<std::string> filter_names();

}  // namespace srslam
