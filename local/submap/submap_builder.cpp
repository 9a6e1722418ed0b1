#include "local/submap/submap_builder.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "common/error.hpp"
#include "local/filter/camera_pose.hpp"
#include "local/filter/feature_conversion.hpp"
#include "local/sqrt/upper_factor.hpp"
#include "local/submap/information_export.hpp"
#include "local/submap/state_blocks.hpp"

namespace srslam {

SubmapBuilder::SubmapBuilder(const PinholeRadTanCamera& camera, const SubmapBuilderOptions& options)
    : camera_(camera), options_(options) {
  // The submap bound, not the map manager's, limits the state: the manager never removes a
  // feature only to make room (except in single-map mode, where nothing else bounds it...
  // and where the comparison wants it unbounded).
  options_.tracker.map.max_features = std::numeric_limits<int>::max() / 2;
}

SE3 SubmapBuilder::current_pose_base() const { return camera_pose(filter_->state()); }

void SubmapBuilder::start(long frame, double timestamp_s, const Eigen::Vector3d& v, const Eigen::Vector3d& w,
                          std::vector<KnownPoint> known_points) {
  known_ = std::move(known_points);
  SubmapStart fresh;
  fresh.state = resting_start(&fresh.covariance);
  fresh.state.x.segment<3>(kCamVel) = v;
  fresh.state.x.segment<3>(kCamAngVel) = w;
  open_submap(frame, -1, std::move(fresh));
  fresh_start_ = true;
  last_timestamp_s_ = timestamp_s;
}

bool SubmapBuilder::open_submap(long first_frame, long previous_id, SubmapStart start) {
  submap_id_ = next_id_++;
  current_ = Submap();
  current_.id = submap_id_;
  current_.previous_id = previous_id;
  current_.first_frame = first_frame;
  current_.last_frame = first_frame - 1;
  inherited_ids_ = std::move(start.inherited_ids);
  inherited_prior_ = std::move(start.prior);
  start_velocity_in_state_ = false;
  for (const MapEntry& e : start.state.layout.entries)
    start_velocity_in_state_ = start_velocity_in_state_ || is_start_velocity(e.id);
  filter_ = make_filter(options_.filter, camera_, options_.filter_options);
  try {
    filter_->initialise(start.state, start.covariance);
  } catch (const InputError&) {
    --next_id_;
    return false;
  }
  recoveries_seen_ = 0;
  // Known points are constants of the first base's frame only: later bases are uncertain in it.
  tracker_ = std::make_unique<Tracker>(std::vector<Filter*>{filter_.get()}, options_.tracker, camera_.intrinsics().width,
                                       camera_.intrinsics().height, submap_id_ == 0 ? known_ : std::vector<KnownPoint>{});
  untracked_run_ = 0;
  return true;
}

BuilderFrameReport SubmapBuilder::process(long frame, double timestamp_s, const FrameObservations& seen,
                                          const std::vector<FeatureCandidate>& candidates) {
  return step(
      frame, timestamp_s,
      [&](Tracker& t, FrameObservations* measured) {
        t.predict_targets(seen);
        *measured = seen;
        return t.update(frame, seen);
      },
      [&](const FilterState&, const TrackerFrameReport&) { return candidates; });
}

BuilderFrameReport SubmapBuilder::process(long frame, double timestamp_s, const MeasureFunction& measure,
                                          const CandidateFunction& candidates) {
  return step(
      frame, timestamp_s,
      [&](Tracker& t, FrameObservations* measured) {
        const PredictedMeasurements& p = t.predict_targets({});
        FrameMeasurement m = measure(p, t.target_ids(), filter_->state());
        TrackerFrameReport report = t.update(frame, m.seen, &m.searched);
        *measured = std::move(m.seen);
        return report;
      },
      candidates);
}

BuilderFrameReport SubmapBuilder::step(long frame, double timestamp_s, const TrackStep& track,
                                       const CandidateFunction& candidates) {
  BuilderFrameReport rep;
  FrameObservations measured;
  // A fresh start (the first frame, or the first after a lost track) is the base itself: there
  // is nothing to predict from. Otherwise the camera moves from the last frame, which may be
  // the previous submap's last (the base of this one).
  if (!fresh_start_) {
    const double dt = timestamp_s - last_timestamp_s_;
    tracker_->predict(dt > 0 ? dt : 1.0 / camera_.intrinsics().fps);
    rep.tracker = track(*tracker_, &measured);
  }
  fresh_start_ = false;
  last_timestamp_s_ = timestamp_s;
  if (!tracker_->any_alive()) {
    // The filter could not go on: the submap ends as lost, and the next starts afresh.
    current_.last_frame = frame - 1;
    close_submap(true);
    // This frame opens the fresh submap (a fresh start has nothing to predict, so this cannot
    // come back here).
    BuilderFrameReport again = step(frame, timestamp_s, track, candidates);
    again.closed = true;
    return again;
  }
  last_matched_ = rep.tracker.matches.matched;
  rep.tracker.decisions = tracker_->manage(frame, candidates(filter_->state(), rep.tracker));
  // A deleted feature's hand-off prior marginalises with it, and the map manager may start the
  // same id again later: that is a new feature, neither inherited nor given the old prior.
  for (const long id : rep.tracker.decisions.delete_ids) {
    const auto was = std::find(inherited_ids_.begin(), inherited_ids_.end(), id);
    if (was == inherited_ids_.end()) continue;
    inherited_ids_.erase(was);
    if (options_.record_close_diagnostics) close_diagnostics_[submap_id_].inherited_deleted.push_back(id);
    auto& prior = inherited_prior_.features;
    prior.erase(std::remove_if(prior.begin(), prior.end(), [id](const InheritedPrior::Entry& e) { return e.id == id; }),
                prior.end());
  }
  if (options_.record_close_diagnostics) {
    SubmapCloseDiagnostics& d = close_diagnostics_[submap_id_];
    for (const NewFeature& f : rep.tracker.decisions.add) d.started[f.id] = frame;
    for (const long id : rep.tracker.decisions.delete_ids) d.deleted[id] = frame;
    for (const long id : rep.tracker.decisions.convert_ids) d.converted[id] = frame;
  }
  // What the hand-off inherits if this frame closes the submap: what was seen in it, the
  // features started from it included (hand_off skips any id no longer in the state).
  started_last_frame_.clear();
  for (const NewFeature& f : rep.tracker.decisions.add) started_last_frame_.push_back(f.id);
  if (options_.handoff_features_started_at_close)
    last_matched_.insert(last_matched_.end(), started_last_frame_.begin(), started_last_frame_.end());
  current_.frame_timestamps_s.push_back(timestamp_s);
  current_.frame_poses_base.push_back(current_pose_base());
  // The matches the update used and the pixels features started from: one frame of the record.
  std::vector<SubmapObservation> observed;
  for (const long id : rep.tracker.matches.matched) {
    const auto pixel = measured.find(id);
    if (is_feature(id) && pixel != measured.end()) observed.push_back({id, pixel->second});
  }
  for (const NewFeature& f : rep.tracker.decisions.add) observed.push_back({f.id, f.pixel});
  current_.frame_observations.push_back(std::move(observed));
  current_.last_frame = frame;
  max_state_dim_ = std::max<long>(max_state_dim_, static_cast<long>(filter_->state().x.size()));
  rep.numerical_recoveries = tracker_->recoveries(0) - recoveries_seen_;
  recoveries_seen_ = tracker_->recoveries(0);
  recoveries_total_ += rep.numerical_recoveries;
  if (rep.tracker.tracked) ++frames_tracked_;

  untracked_run_ = rep.tracker.tracked ? 0 : untracked_run_ + 1;
  const bool lost = untracked_run_ >= options_.lost_after_untracked_frames;
  const auto& entries = filter_->state().layout.entries;
  const long features = std::count_if(entries.begin(), entries.end(), [](const MapEntry& e) { return is_feature(e.id); });
  const bool full = !options_.single_map && features >= options_.max_features;
  if (lost || full) {
    close_submap(lost);
    rep.closed = true;
  }
  return rep;
}

void SubmapBuilder::finish() {
  if (current_.last_frame >= current_.first_frame) close_submap(false);
}

std::vector<Submap> SubmapBuilder::take_closed() {
  std::vector<Submap> out;
  out.swap(closed_);
  return out;
}

namespace {

// What a close's export leaves out. A feature started in the closing frame has nothing in this
// submap but its initialisation (the first pixel and the depth prior). When it is handed off (not
// after a lost track), the next submap carries that initialisation as its prior, which its export
// keeps, so this export leaves it out or the join would count it twice.
std::vector<long> left_out_of_export(bool lost, bool handoff_started_at_close, const std::vector<long>& started) {
  return !lost && handoff_started_at_close ? started : std::vector<long>{};
}

}  // namespace

std::unique_ptr<Filter> SubmapBuilder::export_copy(bool lost) const {
  return srslam::export_copy(
             *filter_, left_out_of_export(lost, options_.handoff_features_started_at_close, started_last_frame_),
             inherited_prior_, false)
      .filter;
}

std::vector<long> SubmapBuilder::write_export(bool lost, Submap* s, SubmapCloseDiagnostics* diag) {
  ExportCopy copy = srslam::export_copy(
      *filter_, left_out_of_export(lost, options_.handoff_features_started_at_close, started_last_frame_),
      inherited_prior_, options_.subtract_inverse_depth_handoff_prior);
  diag->converted_from_inverse_depth.insert(diag->converted_from_inverse_depth.end(),
                                            copy.converted_from_inverse_depth.begin(),
                                            copy.converted_from_inverse_depth.end());
  diag->unconvertible_deleted = copy.unconvertible_deleted;
  const Filter& post = *copy.filter;
  const FilterState& ps = post.state();
  std::vector<long> ids;
  const std::set<long> inherited(inherited_ids_.begin(), inherited_ids_.end());
  for (const MapEntry& e : ps.layout.entries) {
    if (!is_feature(e.id)) continue;
    SubmapFeature f;
    f.id = e.id;
    f.position_base = e.kind == MapEntryKind::xyz ? Eigen::Vector3d(ps.x.segment<3>(e.offset))
                                                  : inverse_depth_to_xyz(ps.x.segment<6>(e.offset));
    f.inherited = inherited.count(e.id) > 0;
    s->features.push_back(f);
    ids.push_back(e.id);
  }
  for (long id : inherited_ids_)
    if (std::find(ids.begin(), ids.end(), id) == ids.end()) diag->inherited_deleted.push_back(id);
  s->exports_end_velocity = options_.export_handoff_velocity;
  s->end_velocity = ps.x.segment<6>(ps.layout.camera_offset() + kCamVel);
  s->exports_start_velocity = start_velocity_in_state_;
  if (start_velocity_in_state_) {
    const std::map<long, size_t> index = entry_index(ps.layout);
    s->start_velocity.head<3>() = ps.x.segment<3>(ps.layout.entries[index.at(kStartVelocityId)].offset);
    s->start_velocity.tail<3>() = ps.x.segment<3>(ps.layout.entries[index.at(kStartAngularVelocityId)].offset);
  }
  InformationExportOptions eo;
  eo.handoff_velocity = options_.export_handoff_velocity;
  eo.relative_eigen_floor = options_.export_relative_eigen_floor;
  s->sqrt_information = export_sqrt_information(post, ids, inherited_prior_, start_velocity_in_state_, eo,
                                                &s->null_directions_dropped, &s->sqrt_information_offset);
  end_pose_sqrt_information(post, &s->end_pose_sqrt_information);
  null_dropped_total_ += s->null_directions_dropped;
  return ids;
}

void SubmapBuilder::close_submap(bool lost) {
  Submap& s = current_;
  s.closed_by_lost_track = lost;
  s.end_pose_base = s.frame_poses_base.empty() ? SE3() : s.frame_poses_base.back();

  if (!tracker_->any_alive()) {
    // The filter broke: its last state is not trusted, so the record keeps the poses up to the
    // failure and no features or information (the global layer sees an unlinked submap).
    s.closed_by_lost_track = true;
    s.sqrt_information = Eigen::MatrixXd(0, 6);
    closed_.push_back(std::move(s));
    start_afresh(closed_.back().last_frame + 1);
    stamp_run_counters(&closed_.back());
    return;
  }
  SubmapCloseDiagnostics scratch;
  SubmapCloseDiagnostics& diag = options_.record_close_diagnostics ? close_diagnostics_[s.id] : scratch;
  const std::vector<long> ids = write_export(lost, &s, &diag);

  if (lost) {
    closed_.push_back(std::move(s));
    start_afresh(closed_.back().last_frame + 1);
    stamp_run_counters(&closed_.back());
    return;
  }
  FilterState x0;
  Eigen::MatrixXd P0;
  change_of_frame(*filter_, last_matched_, false, &x0, &P0);
  s.handoff.mean = x0.x;
  s.handoff.rotation_reference = x0.R_E;
  for (const MapEntry& e : x0.layout.entries) {
    s.handoff.entry_ids.push_back(e.id);
    s.handoff.entry_kinds.push_back(e.kind == MapEntryKind::xyz ? 0 : 1);
  }
  cholesky_upper_semidefinite(P0, &s.handoff.sqrt_covariance);
  const long prev = s.id, next_first = s.last_frame + 1;
  closed_.push_back(std::move(s));
  // The next submap starts from the record, not from x0 and P0, so that a run resumed from the
  // file (resume_after) starts from the same bits.
  if (!open_from_handoff(closed_.back().handoff, next_first, prev, ids)) {
    // The hand-off covariance was refused (numerically indefinite): an event, not a crash.
    ++handoff_failures_;
    closed_.back().closed_by_lost_track = true;
    start_afresh(next_first);
  }
  stamp_run_counters(&closed_.back());
}

void SubmapBuilder::stamp_run_counters(Submap* s) const {
  s->run_counters.frames_tracked = frames_tracked_;
  s->run_counters.numerical_recoveries = recoveries_total_;
  s->run_counters.max_state_dim = max_state_dim_;
  s->run_counters.handoff_failures = handoff_failures_;
  s->run_counters.null_directions_dropped = null_dropped_total_;
}

bool SubmapBuilder::open_from_handoff(const SubmapHandoff& h, long first_frame, long previous_id,
                                     const std::vector<long>& previous_export_ids) {
  HandoffStartOptions ho;
  ho.subtract_inverse_depth_prior = options_.subtract_inverse_depth_handoff_prior;
  ho.keep_start_velocity = options_.export_handoff_velocity;
  SubmapStart start;
  if (!start_from_handoff(h, previous_export_ids, ho, &start)) return false;
  return open_submap(first_frame, previous_id, std::move(start));
}

void SubmapBuilder::resume_after(const Submap& last) {
  const SubmapRunCounters& c = last.run_counters;
  frames_tracked_ = c.frames_tracked;
  recoveries_total_ = c.numerical_recoveries;
  max_state_dim_ = c.max_state_dim;
  handoff_failures_ = c.handoff_failures;
  null_dropped_total_ = c.null_directions_dropped;
  next_id_ = last.id + 1;
  const long first = last.last_frame + 1;
  last_timestamp_s_ = last.frame_timestamps_s.empty() ? 0.0 : last.frame_timestamps_s.back();
  fresh_start_ = false;
  std::vector<long> exported;
  for (const SubmapFeature& f : last.features) exported.push_back(f.id);
  if (!last.closed_by_lost_track && open_from_handoff(last.handoff, first, last.id, exported)) return;
  // Closed by a lost track (or its hand-off was refused, which the record also marks as lost):
  // the next submap started afresh, at rest.
  SubmapStart fresh;
  fresh.state = resting_start(&fresh.covariance);
  open_submap(first, -1, std::move(fresh));
  fresh_start_ = true;
}

FilterState SubmapBuilder::resting_start(Eigen::MatrixXd* P0) const {
  FilterState x0;
  x0.x.setZero(kCameraDim);
  P0->setZero(kCameraDim, kCameraDim);
  P0->block<3, 3>(kCamVel, kCamVel).diagonal().setConstant(options_.start_sigma_vel_mps * options_.start_sigma_vel_mps);
  P0->block<3, 3>(kCamAngVel, kCamAngVel).diagonal().setConstant(options_.start_sigma_angvel_radps *
                                                                  options_.start_sigma_angvel_radps);
  return x0;
}

void SubmapBuilder::start_afresh(long first_frame) {
  // A lost track starts again at the next frame: no link, nothing inherited, the camera at rest.
  SubmapStart fresh;
  fresh.state = resting_start(&fresh.covariance);
  const Eigen::MatrixXd P0 = fresh.covariance;
  const Eigen::VectorXd x0 = fresh.state.x;
  open_submap(first_frame, -1, std::move(fresh));
  fresh_start_ = true;
  Submap& last = closed_.back();
  last.handoff = SubmapHandoff();
  last.handoff.mean = x0;
  cholesky_upper_semidefinite(P0, &last.handoff.sqrt_covariance);
}

}  // namespace srslam
