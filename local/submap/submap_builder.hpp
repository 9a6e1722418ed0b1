#pragma once
// The submap builder: one SRUKF tracking in the frame of its submap's base, closing the
// submap when its state would pass the bound or the track is lost, and handing off to the
// next one (ARCHITECTURE.md, "Hand-off"; Piniés & Tardós 2008).
//
// Hand-off. The new base is the current camera pose, so in the new submap the camera starts
// at the identity with zero uncertainty. It inherits the velocities and the features matched
// in the last frame (and those started there, with handoff_features_started_at_close),
// re-expressed in the new base by an unscented change of frame over
// [features | camera]: an XYZ point becomes X' = R_cᵀ(X − r_c) with (R_c, r_c) the uncertain
// camera, so their covariance carries the camera's uncertainty; an inverse-depth feature keeps
// its ρ, its anchor moves like a point and its ray rotates, so the depth information it has
// gathered survives.
//
// Not counting the shared information twice (ALGORITHM.md §9). A closed submap exports the
// information its own measurements added: Λ_lik = Λ_post − Λ_prior over
//   [features (XYZ) | end pose (r, δφ) | end velocity (v, ω) | start velocity (v_s, ω_s)],
// Λ_post the posterior information of that vector and Λ_prior the information the submap was
// given at its start on what it inherited: the features that the previous submap exported and
// that are still present at the close, and the start velocity (the marginal of the hand-off
// prior over them). The start velocity is no longer in the camera block at the close (the
// motion model moved it on), so an inherited submap keeps a copy of it in the state: two static
// XYZ-shaped entries with negative ids, exact copies of v and ω at the start, which the tracker
// never measures (local/features/tracker.cpp) and map entries never move; the filter then carries their
// correlation with everything to the close. The global layer makes "end velocity of i = start
// velocity of i + 1" one variable (global/joining/submap_joining.hpp). A submap that inherited nothing
// (the first, or after a lost track) keeps its start prior in the export: it is nobody else's
// information. Nor is the prior of an inherited feature that the previous export left out (one
// started in its closing frame, or one it could not convert): no export holds it yet.
//
// Features handed off in inverse depth. Their prior is in six coordinates (θ, φ, ρ, anchor),
// the export's in three (X). One still inverse depth at the close stays so in the export's copy
// of the filter: the subtraction is made there, between two Gaussians of the filter in the same
// coordinates, and only its result, the likelihood of this submap's pixels (a function of X
// alone, so flat along the three directions that keep X), is mapped to X, linearised at the
// posterior with the anchor held. One the map manager converted during the submap has its prior
// pushed into X by the Jacobian at the posterior point, J·P·Jᵀ (the anchor's uncertainty
// included). Subtracting after a push-forward instead, for a feature whose depth is still mostly
// its prior's, was worse than not subtracting at all (session 6); mapping the difference is the
// measured fix (session 7, tests/test_joining_matches_single_filter.cpp: with every inherited
// feature in inverse depth, 0.53 σ and e^0.61 from the oracle without the subtraction, 0.057 σ
// and e^0.29 with it).
//
// Λ_lik is only semidefinite, and prior and posterior are linearised at different points, so
// its symmetric eigen-decomposition keeps the directions above a relative threshold and counts
// the rest. The prior of an inherited feature deleted before the close marginalises with it.
#include <Eigen/Core>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "common/submap.hpp"
#include "local/features/tracker.hpp"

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
  // The hand-off velocity in the export (format 3, see above). false: the format-2 export, the
  // velocities marginalised and their inherited prior left in (a double count); kept only so
  // that tests/test_joining_matches_single_filter.cpp can show what the velocity link changes.
  bool export_handoff_velocity = true;
  // The hand-off inherits every feature seen in the last frame: the ones matched there and the
  // ones started there (after the update). false: the matched ones only, as before, which
  // dropped the features started in the closing frame (the bound closes exactly when features
  // are added): their first pixel and depth prior were then deleted with them at the export
  // (still inverse depth, unconvertible) and the next submap restarted them from the next frame,
  // the information of that frame lost (tests/test_joining_matches_single_filter.cpp: with it
  // the join agrees with one filter to 0.10 σ instead of 0.27 σ). Off by default because end to
  // end it did worse, not yet understood (session 5, measured once each): lab_wall there and back
  // 4.3 % from its start with no loop closed (0.57 % and 2 loops without), the rendered loop's
  // loop not closed, the synthetic fault run's ATE 0.159 m against 0.049 m clean.
  bool handoff_features_started_at_close = false;
  // Subtract the hand-off prior of the features inherited in inverse depth too (XYZ points and
  // the start velocity always are). A feature still inverse depth at the close is subtracted in
  // its own six coordinates, where prior and posterior are the filter's Gaussians, and only the
  // difference (the likelihood, a function of the point X alone) is mapped to X, linearised at
  // the posterior; one converted to XYZ during the submap has its prior pushed into X,
  // linearised at the posterior point. false: the prior stays in the export (counted twice by
  // the join), as before session 7; kept for tests/test_joining_matches_single_filter.cpp.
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

  // A single filter in the coordinates the submaps use, for the joining test's oracle
  // (tests/test_joining_matches_single_filter.cpp). Re-expresses the whole state in the current
  // camera's frame by the hand-off's change of frame (every feature, not only the visible ones)
  // and keeps the camera's pose in the old frame as two static entries no measurement touches:
  // kOldCameraPositionId holds r and kOldCameraRotationId δφ, the rotation being
  // reanchor_rotation_reference()·Exp(δφ). The filter, the tracker and the submap record go on
  // (the record's later poses are in the new frame). Why a world-frame single filter is not the
  // oracle: it linearises every update about a state that also carries the uncertainty of where
  // the submap base is, and on the test's scene that alone moves it e^0.2–0.27 away from the same
  // filter re-anchored, which the next submap matches to e^0.005
  // (tests/test_submap_matches_reanchored_filter.cpp).
  // Only for a submap that inherited nothing (the first, or after a lost track): an inherited
  // prior, and the start velocity's copy, are in the old base's coordinates, and the export
  // would subtract them from a posterior in the new ones. Returns false, changing nothing, for
  // any other.
  bool reanchor_at_camera();
  static constexpr long kOldCameraPositionId = -3, kOldCameraRotationId = -4;
  // The current filter as the export sees it at a close: every inverse-depth feature converted to
  // XYZ (deleted where it cannot be), the features started in this frame left out when they are
  // handed off (and the track not lost). With keep_inherited_inverse_depth, the inherited
  // inverse-depth features whose prior the export subtracts stay as they are (deleted only when
  // they have no point, ρ ≤ 0): the subtraction is exact in the coordinates the prior is in.
  // Records the conversions in *diag if given.
  std::unique_ptr<Filter> export_copy(bool lost, SubmapCloseDiagnostics* diag = nullptr,
                                      bool keep_inherited_inverse_depth = false) const;
  const Eigen::Matrix3d& reanchor_rotation_reference() const { return reanchor_rotation_reference_; }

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
  using TrackStep = std::function<TrackerFrameReport(Tracker&)>;
  BuilderFrameReport step(long frame, double timestamp_s, const TrackStep& track, const CandidateFunction& candidates);
  // false when the filter refuses the start covariance (then nothing changed but the id).
  // The hand-off prior the export subtracts (export_sqrt_information): the inherited features
  // that the previous submap exported, each in the form it was handed off in (3 rows for XYZ,
  // 6 for inverse depth), then the start velocity [v_s ω_s] when the state holds its copy. A
  // feature the previous export left out (started in its closing frame, or unconvertible) is
  // counted by no export yet, so its prior stays in this one.
  struct InheritedPrior {
    struct Entry {
      long id;
      bool inverse_depth;
      Eigen::Index row;  // its first row in covariance and mean
    };
    std::vector<Entry> features;
    Eigen::Index start_velocity_row = -1;  // -1: no start velocity in the prior
    Eigen::MatrixXd covariance;
    Eigen::VectorXd mean;
  };
  bool open_submap(long first_frame, long previous_id, const FilterState& x0, const Eigen::MatrixXd& P0,
                   std::vector<long> inherited_ids, InheritedPrior inherited_prior);
  FilterState resting_start(Eigen::MatrixXd* P0) const;
  void start_afresh(long first_frame);
  void close_submap(bool lost);
  // R over the exported columns, and R·(μ_lik − μ_post) in *offset (see Submap).
  Eigen::MatrixXd export_sqrt_information(const Filter& posterior, const std::vector<long>& feature_ids,
                                          long* dropped, Eigen::VectorXd* offset) const;
  // The next submap's start from the current filter: state and covariance in the new base.
  // With keep_camera_pose, the camera pose before the change of frame follows as two entries
  // (see reanchor_at_camera()).
  void hand_off(const std::vector<long>& visible, bool keep_camera_pose, FilterState* x0, Eigen::MatrixXd* P0) const;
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
  Eigen::Matrix3d reanchor_rotation_reference_ = Eigen::Matrix3d::Identity();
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
