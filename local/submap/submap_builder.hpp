#pragma once
// The submap builder: one SRUKF tracking in the frame of its submap's base, closing the
// submap when its state would pass the bound or the track is lost, and handing off to the
// next one. The hand-off (handoff.hpp) re-expresses what the next submap inherits in the new
// base; the export (information_export.hpp) writes the information this submap's own
// measurements added, so that the global layer never counts shared information twice.
#include <Eigen/Core>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "common/submap.hpp"
#include "local/features/tracker.hpp"
#include "local/submap/handoff.hpp"

namespace srslam {

struct SubmapBuilderOptions {
  std::string filter = "srukf";
  FilterOptions filter_options;
  TrackerOptions tracker;
  int max_features = 60;               // the submap closes when its state reaches this many
  bool single_map = false;             // no bound: one submap for the whole run (comparison)
  int lost_after_untracked_frames = 10;  // consecutive untracked frames that end a submap
  // Velocity prior of a submap that inherits nothing: a walking camera may already move at up
  // to a few m/s (measured on the loops: 0.5 m/s let a start at 1 m/s settle at the wrong scale).
  double start_sigma_vel_mps = 2.0;
  double start_sigma_angvel_radps = 2.0;
  double export_relative_eigen_floor = 1e-10;  // Λ_lik directions below this × λ_max are dropped
  // The hand-off velocity in the export (information_export.hpp). false: the velocities are
  // marginalised and their inherited prior left in (a double count); kept so that the joining
  // test can show what the velocity link changes.
  bool export_handoff_velocity = true;
  // The hand-off inherits every feature seen in the last frame: the ones matched there and the
  // ones started there (after the update), which the closing export then leaves out. false: the
  // matched ones only; the features started in the closing frame are marginalised at the export
  // (still inverse depth, unconvertible) and the next submap starts them again a frame later, so
  // that frame's information is lost. Off by default because end to end it measured worse on
  // video (docs/findings.md).
  bool handoff_features_started_at_close = false;
  // Subtract the hand-off prior of the features inherited in inverse depth too (XYZ points and
  // the start velocity always are), as information_export.hpp describes. false: the prior stays
  // in the export and the join counts it twice; kept for the joining test's comparison.
  bool subtract_inverse_depth_handoff_prior = true;
  // Keep a SubmapCloseDiagnostics per closed submap (close_diagnostics()); for tests.
  bool record_close_diagnostics = false;
};

// What happened at one submap's close, for diagnostics (tests): the features that were still
// inverse depth (converted to XYZ for the export, or deleted when they could not be), and the
// inherited features no longer present (their prior is not subtracted).
struct SubmapCloseDiagnostics {
  std::vector<long> converted_from_inverse_depth;
  std::vector<long> unconvertible_deleted;
  std::vector<long> inherited_deleted;
  std::map<long, long> started;  // feature id → the frame it was started in (this submap)
  std::map<long, long> deleted;  // feature id → the frame the map manager deleted it
  std::map<long, long> converted;  // feature id → the frame the map manager converted it to XYZ
};

struct BuilderFrameReport {
  TrackerFrameReport tracker;
  bool closed = false;  // a submap was closed after this frame (see take_closed())
  long numerical_recoveries = 0;  // in this frame
};

// What a front end that measures the predictions (the video front end) found in one frame.
struct FrameMeasurement {
  FrameObservations seen;      // pixels by feature id
  std::vector<long> searched;  // the features looked for (the rest were over the budget)
};
// Called after the predict: the predictions (the search regions) of every state feature, their
// ids in order, and the predicted state.
using MeasureFunction =
    std::function<FrameMeasurement(const PredictedMeasurements&, const std::vector<long>& ids, const FilterState&)>;
// Called after the update (and on a fresh start, with nothing measured): where new features
// could start, given the state and what the tracker did this frame.
using CandidateFunction = std::function<std::vector<FeatureCandidate>(const FilterState&, const TrackerFrameReport&)>;

class SubmapBuilder {
 public:
  SubmapBuilder(const PinholeRadTanCamera& camera, const SubmapBuilderOptions& options);

  // Starts the first submap at `frame`: the camera at its base with the given velocities, and
  // the known reference points (in the first base's frame) that fix gauge and scale, if any.
  // Then call process() for that frame, and every later one.
  void start(long frame, double timestamp_s, const Eigen::Vector3d& velocity_mps,
             const Eigen::Vector3d& angular_velocity_radps, std::vector<KnownPoint> known_points);

  // One frame: observations by id and the candidates for new features.
  BuilderFrameReport process(long frame, double timestamp_s, const FrameObservations& seen,
                             const std::vector<FeatureCandidate>& candidates);

  // One frame of a front end that measures what the filter predicts.
  BuilderFrameReport process(long frame, double timestamp_s, const MeasureFunction& measure,
                             const CandidateFunction& candidates);

  // The current submap's filter state (in its base).
  const FilterState& filter_state() const { return filter_->state(); }
  // The current submap's filter (its covariance too), for tests.
  const Filter& filter() const { return *filter_; }

  // The current filter as the export sees it at a close (information_export.hpp's export_copy).
  std::unique_ptr<Filter> export_copy(bool lost) const;
  // The current submap inherited something from the previous one (features or the start
  // velocity): its state then holds priors in the previous base's coordinates.
  bool inherited_anything() const { return !inherited_ids_.empty() || start_velocity_in_state_; }
  // Restarts the current submap's filter from the given state, with the same submap, tracker and
  // record: for an oracle that re-expresses the filter in another frame (tests/support).
  void restart_filter(const FilterState& x0, const Eigen::MatrixXd& P0) { filter_->initialise(x0, P0); }

  // Closes the current submap now (end of the run).
  void finish();

  // Continues an interrupted run (srslam run --resume) from the last submap it closed: the next
  // submap opens from that record's hand-off state, or afresh when the record says the track
  // was lost, and the run's counters are the record's. Instead of start(); then process() from
  // frame last.last_frame + 1 on. Gives the same bits as the run that was not interrupted.
  void resume_after(const Submap& last);

  // Submaps closed since the last call, in order.
  std::vector<Submap> take_closed();

  long current_submap_id() const { return submap_id_; }
  Eigen::Index state_dim() const { return filter_->state().x.size(); }
  long max_state_dim() const { return max_state_dim_; }
  long numerical_recoveries() const { return recoveries_total_; }
  long null_directions_dropped() const { return null_dropped_total_; }
  long handoff_failures() const { return handoff_failures_; }
  long frames_tracked() const { return frames_tracked_; }
  // Per closed submap id, what its close did (see SubmapCloseDiagnostics).
  const std::map<long, SubmapCloseDiagnostics>& close_diagnostics() const { return close_diagnostics_; }
  // The camera pose of the last processed frame in the current base.
  SE3 current_pose_base() const;

 private:
  // Predicts, measures and updates one frame (the part that differs between front ends).
  // It also gives the pixels it measured, by id (what the record's frame_observations keep).
  using TrackStep = std::function<TrackerFrameReport(Tracker&, FrameObservations* measured)>;
  BuilderFrameReport step(long frame, double timestamp_s, const TrackStep& track, const CandidateFunction& candidates);
  // false when the filter refuses the start covariance (then nothing changed but the id).
  bool open_submap(long first_frame, long previous_id, SubmapStart start);
  FilterState resting_start(Eigen::MatrixXd* P0) const;
  void start_afresh(long first_frame);
  void close_submap(bool lost);
  // The record's features and information from the export copy; returns the exported ids.
  std::vector<long> write_export(bool lost, Submap* s, SubmapCloseDiagnostics* diag);
  // Opens the next submap from a recorded hand-off, previous_export_ids the features the closing
  // submap exported; false if the filter refuses it.
  bool open_from_handoff(const SubmapHandoff& handoff, long first_frame, long previous_id,
                         const std::vector<long>& previous_export_ids);
  void stamp_run_counters(Submap* s) const;

  const PinholeRadTanCamera& camera_;
  SubmapBuilderOptions options_;
  std::unique_ptr<Filter> filter_;
  std::unique_ptr<Tracker> tracker_;
  std::vector<KnownPoint> known_;

  long submap_id_ = -1, next_id_ = 0;
  Submap current_;
  std::vector<long> inherited_ids_;  // every feature of the hand-off
  InheritedPrior inherited_prior_;
  bool start_velocity_in_state_ = false;  // the state holds the start velocity's copy (an inherited start)
  std::vector<long> last_matched_;  // what the hand-off inherits (see step())
  std::vector<long> started_last_frame_;  // features started in the last processed frame
  int untracked_run_ = 0;
  bool fresh_start_ = true;
  double last_timestamp_s_ = 0;
  std::vector<Submap> closed_;
  long handoff_failures_ = 0;
  long frames_tracked_ = 0;
  std::map<long, SubmapCloseDiagnostics> close_diagnostics_;
  long max_state_dim_ = 0, recoveries_total_ = 0, recoveries_seen_ = 0, null_dropped_total_ = 0;
};

}  // namespace srslam
