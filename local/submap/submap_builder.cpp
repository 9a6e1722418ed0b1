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
#include "common/so3.hpp"
#include "local/filter/feature_conversion.hpp"
#include "local/filter/feature_initialisation.hpp"
#include "local/models/measurement_model.hpp"
#include "local/models/sigma_points.hpp"
#include "local/sqrt/upper_factor.hpp"

namespace srslam {

namespace {

// The start velocity's copy in the state: two static XYZ-shaped map entries [v_s] and [ω_s]
// that never move (map entries do not) and are never measured (the tracker skips negative
// ids), so at the close the filter still holds their joint covariance with everything else.
constexpr long kStartVelocityId = -1;
constexpr long kStartAngularVelocityId = -2;
bool is_start_velocity(long id) { return id == kStartVelocityId || id == kStartAngularVelocityId; }
bool is_old_camera_pose(long id) {
  return id == SubmapBuilder::kOldCameraPositionId || id == SubmapBuilder::kOldCameraRotationId;
}
bool is_feature(long id) { return !is_start_velocity(id) && !is_old_camera_pose(id); }

// Index of each id in a layout.
std::map<long, size_t> entry_index(const MapLayout& layout) {
  std::map<long, size_t> m;
  for (size_t k = 0; k < layout.entries.size(); ++k) m[layout.entries[k].id] = k;
  return m;
}

std::vector<Eigen::Index> columns_of(const MapEntry& e) {
  std::vector<Eigen::Index> c;
  for (Eigen::Index i = 0; i < entry_dim(e.kind); ++i) c.push_back(e.offset + i);
  return c;
}

Eigen::MatrixXd select(const Eigen::MatrixXd& P, const std::vector<Eigen::Index>& idx) {
  const Eigen::Index n = static_cast<Eigen::Index>(idx.size());
  Eigen::MatrixXd out(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) out(i, j) = P(idx[static_cast<size_t>(i)], idx[static_cast<size_t>(j)]);
  return out;
}

}  // namespace

SubmapBuilder::SubmapBuilder(const PinholeRadTanCamera& camera, const SubmapBuilderOptions& options)
    : camera_(camera), options_(options) {
  // The submap bound, not the map manager's, limits the state: the manager never removes a
  // feature only to make room (except in single-map mode, where nothing else bounds it...
  // and where the comparison wants it unbounded).
  options_.tracker.map.max_features = std::numeric_limits<int>::max() / 2;
}

SE3 SubmapBuilder::current_pose_base() const {
  const FilterState& s = filter_->state();
  const Eigen::Index c = s.layout.camera_offset();
  return SE3(SO3(s.R_E * SO3::exp(s.x.segment<3>(c + kCamRot)).matrix()), s.x.segment<3>(c + kCamPos));
}

void SubmapBuilder::start(long frame, double timestamp_s, const Eigen::Vector3d& v, const Eigen::Vector3d& w,
                          std::vector<KnownPoint> known_points) {
  known_ = std::move(known_points);
  Eigen::MatrixXd P0;
  FilterState x0 = resting_start(&P0);
  x0.x.segment<3>(kCamVel) = v;
  x0.x.segment<3>(kCamAngVel) = w;
  open_submap(frame, -1, x0, P0, {}, InheritedPrior());
  fresh_start_ = true;
  last_timestamp_s_ = timestamp_s;
}

bool SubmapBuilder::open_submap(long first_frame, long previous_id, const FilterState& x0, const Eigen::MatrixXd& P0,
                                std::vector<long> inherited_ids, InheritedPrior inherited_prior) {
  submap_id_ = next_id_++;
  current_ = Submap();
  current_.id = submap_id_;
  current_.previous_id = previous_id;
  current_.first_frame = first_frame;
  current_.last_frame = first_frame - 1;
  inherited_ids_ = std::move(inherited_ids);
  inherited_prior_ = std::move(inherited_prior);
  start_velocity_in_state_ = false;
  for (const MapEntry& e : x0.layout.entries) start_velocity_in_state_ = start_velocity_in_state_ || is_start_velocity(e.id);
  filter_ = make_filter(options_.filter, camera_, options_.filter_options);
  try {
    filter_->initialise(x0, P0);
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
      [&](Tracker& t) {
        t.predict_targets(seen);
        return t.update(frame, seen);
      },
      [&](const FilterState&, const TrackerFrameReport&) { return candidates; });
}

BuilderFrameReport SubmapBuilder::process(long frame, double timestamp_s, const MeasureFunction& measure,
                                          const CandidateFunction& candidates) {
  return step(
      frame, timestamp_s,
      [&](Tracker& t) {
        const PredictedMeasurements& p = t.predict_targets({});
        const FrameMeasurement m = measure(p, t.target_ids(), filter_->state());
        return t.update(frame, m.seen, &m.searched);
      },
      candidates);
}

BuilderFrameReport SubmapBuilder::step(long frame, double timestamp_s, const TrackStep& track,
                                       const CandidateFunction& candidates) {
  BuilderFrameReport rep;
  // A fresh start (the first frame, or the first after a lost track) is the base itself: there
  // is nothing to predict from. Otherwise the camera moves from the last frame, which may be
  // the previous submap's last (the base of this one).
  if (!fresh_start_) {
    const double dt = timestamp_s - last_timestamp_s_;
    tracker_->predict(dt > 0 ? dt : 1.0 / camera_.intrinsics().fps);
    rep.tracker = track(*tracker_);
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

std::unique_ptr<Filter> SubmapBuilder::export_copy(bool lost, SubmapCloseDiagnostics* diag,
                                                   bool keep_inherited_inverse_depth) const {
  // The export works on a copy: every inverse-depth feature that can be converted becomes XYZ,
  // the rest are marginalised (deleted), so the record holds points only. The ones kept for the
  // subtraction stay inverse depth here; export_sqrt_information maps them to their points.
  std::unique_ptr<Filter> post = filter_->clone();
  // A feature started in the closing frame has nothing in this submap but its initialisation
  // (the first pixel and the depth prior), which says nothing about the rest of the state. When
  // it is handed off, the next submap carries that initialisation as its prior, which its export
  // keeps (this one did not export the feature), so this export leaves it out (marginalises it),
  // or the join would count it twice.
  if (!lost && options_.handoff_features_started_at_close) {
    std::vector<long> started;
    for (const long id : started_last_frame_)
      for (const MapEntry& e : post->state().layout.entries)
        if (e.id == id) started.push_back(id);
    if (!started.empty()) post->delete_features(started);
  }
  std::set<long> kept;
  if (keep_inherited_inverse_depth)
    for (const InheritedPrior::Entry& p : inherited_prior_.features)
      if (p.inverse_depth) kept.insert(p.id);
  std::vector<long> id_entries;
  std::vector<long> unconvertible;
  for (const MapEntry& e : post->state().layout.entries) {
    if (e.kind != MapEntryKind::inverse_depth) continue;
    if (!kept.count(e.id)) {
      id_entries.push_back(e.id);
    } else {
      const double rho = post->state().x(e.offset + 2);
      if (!(rho > 0.0) || !std::isfinite(rho)) unconvertible.push_back(e.id);
    }
  }
  for (long id : id_entries) {
    FeatureStatus st = post->convert_to_xyz(id, false);
    if (!st.ok) st = post->convert_to_xyz(id, true);
    if (!st.ok) unconvertible.push_back(id);
  }
  if (!unconvertible.empty()) post->delete_features(unconvertible);
  if (diag) {
    for (long id : id_entries)
      if (std::find(unconvertible.begin(), unconvertible.end(), id) == unconvertible.end())
        diag->converted_from_inverse_depth.push_back(id);
    diag->unconvertible_deleted = unconvertible;
  }
  return post;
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
  const std::unique_ptr<Filter> post = export_copy(lost, &diag, options_.subtract_inverse_depth_handoff_prior);
  std::vector<long> ids;
  const std::set<long> inherited(inherited_ids_.begin(), inherited_ids_.end());
  for (const MapEntry& e : post->state().layout.entries) {
    if (!is_feature(e.id)) continue;
    SubmapFeature f;
    f.id = e.id;
    f.position_base = e.kind == MapEntryKind::xyz ? Eigen::Vector3d(post->state().x.segment<3>(e.offset))
                                                  : inverse_depth_to_xyz(post->state().x.segment<6>(e.offset));
    f.inherited = inherited.count(e.id) > 0;
    s.features.push_back(f);
    ids.push_back(e.id);
  }
  for (long id : inherited_ids_)
    if (std::find(ids.begin(), ids.end(), id) == ids.end()) diag.inherited_deleted.push_back(id);
  const FilterState& ps = post->state();
  s.exports_end_velocity = options_.export_handoff_velocity;
  s.end_velocity = ps.x.segment<6>(ps.layout.camera_offset() + kCamVel);
  s.exports_start_velocity = start_velocity_in_state_;
  if (start_velocity_in_state_) {
    const std::map<long, size_t> index = entry_index(ps.layout);
    s.start_velocity.head<3>() = ps.x.segment<3>(ps.layout.entries[index.at(kStartVelocityId)].offset);
    s.start_velocity.tail<3>() = ps.x.segment<3>(ps.layout.entries[index.at(kStartAngularVelocityId)].offset);
  }
  s.sqrt_information = export_sqrt_information(*post, ids, &s.null_directions_dropped, &s.sqrt_information_offset);
  {
    // The end pose's marginal as the filter has it, the inherited prior included (Submap).
    const Eigen::Index c = ps.layout.camera_offset();
    const Eigen::Matrix<double, 6, 6> P_pose = post->covariance().block<6, 6>(c, c);
    const Eigen::LLT<Eigen::Matrix<double, 6, 6>> cov(P_pose);
    if (cov.info() == Eigen::Success && P_pose.allFinite()) {
      const Eigen::Matrix<double, 6, 6> Linv = cov.matrixL().solve(Eigen::Matrix<double, 6, 6>::Identity());
      const Eigen::LLT<Eigen::Matrix<double, 6, 6>> info(Linv.transpose() * Linv);
      if (info.info() == Eigen::Success) s.end_pose_sqrt_information = info.matrixU();
    }
  }
  null_dropped_total_ += s.null_directions_dropped;

  if (lost) {
    closed_.push_back(std::move(s));
    start_afresh(closed_.back().last_frame + 1);
    stamp_run_counters(&closed_.back());
    return;
  }
  FilterState x0;
  Eigen::MatrixXd P0;
  hand_off(last_matched_, false, &x0, &P0);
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

bool SubmapBuilder::reanchor_at_camera() {
  if (!inherited_ids_.empty() || start_velocity_in_state_) return false;
  std::vector<long> all;
  for (const MapEntry& e : filter_->state().layout.entries)
    if (is_feature(e.id)) all.push_back(e.id);
  reanchor_rotation_reference_ = filter_->state().R_E;
  FilterState x0;
  Eigen::MatrixXd P0;
  hand_off(all, true, &x0, &P0);
  filter_->initialise(x0, P0);
  return true;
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
  const Eigen::Index n = h.mean.size();
  if (h.entry_ids.size() != h.entry_kinds.size() || h.sqrt_covariance.rows() != n || h.sqrt_covariance.cols() != n)
    return false;
  FilterState x0;
  x0.x = h.mean;
  x0.R_E = h.rotation_reference;
  const std::set<long> exported(previous_export_ids.begin(), previous_export_ids.end());
  std::vector<long> inherited;
  InheritedPrior prior;
  std::vector<Eigen::Index> prior_rows;  // state rows of the prior, in its order
  for (size_t k = 0; k < h.entry_ids.size(); ++k) {
    MapEntry e;
    e.id = h.entry_ids[k];
    e.kind = h.entry_kinds[k] == 0 ? MapEntryKind::xyz : MapEntryKind::inverse_depth;
    e.offset = x0.layout.map_dim();
    x0.layout.entries.push_back(e);
    inherited.push_back(e.id);
    const bool inverse_depth = e.kind == MapEntryKind::inverse_depth;
    if (!exported.count(e.id) || (inverse_depth && !options_.subtract_inverse_depth_handoff_prior)) continue;
    prior.features.push_back({e.id, inverse_depth, static_cast<Eigen::Index>(prior_rows.size())});
    for (Eigen::Index a = 0; a < (inverse_depth ? 6 : 3); ++a) prior_rows.push_back(e.offset + a);
  }
  if (x0.layout.state_dim() != n) return false;
  const Eigen::MatrixXd P = h.sqrt_covariance.transpose() * h.sqrt_covariance;
  const auto finish_prior = [&](const Eigen::VectorXd& x, const Eigen::MatrixXd& cov) {
    prior.covariance = select(cov, prior_rows);
    prior.mean.resize(static_cast<Eigen::Index>(prior_rows.size()));
    for (size_t a = 0; a < prior_rows.size(); ++a) prior.mean(static_cast<Eigen::Index>(a)) = x(prior_rows[a]);
  };
  if (!options_.export_handoff_velocity) {
    finish_prior(x0.x, P);
    return open_submap(first_frame, previous_id, x0, P, inherited, std::move(prior));
  }
  // The start velocity's copy goes in after the inherited features: x' = A·x, P' = A·P·Aᵀ, its
  // two entries exact copies of the camera's v and ω (so P' is semidefinite, like the pose
  // rows that are exactly zero).
  const Eigen::Index m = n - kCameraDim;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n + 6, n);
  A.topLeftCorner(m, m).setIdentity();
  A.block(m, m + kCamVel, 6, 6).setIdentity();
  A.bottomRightCorner(kCameraDim, kCameraDim).setIdentity();
  for (const long id : {kStartVelocityId, kStartAngularVelocityId}) {
    MapEntry e;
    e.id = id;
    e.kind = MapEntryKind::xyz;
    e.offset = x0.layout.map_dim();
    x0.layout.entries.push_back(e);
  }
  x0.x = A * h.mean;
  const Eigen::MatrixXd P0 = A * P * A.transpose();
  // The feature rows are below m, so A leaves them where they were.
  prior.start_velocity_row = static_cast<Eigen::Index>(prior_rows.size());
  for (Eigen::Index a = 0; a < 6; ++a) prior_rows.push_back(m + a);
  finish_prior(x0.x, P0);
  return open_submap(first_frame, previous_id, x0, P0, inherited, std::move(prior));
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
  Eigen::MatrixXd P0;
  const FilterState x0 = resting_start(&P0);
  open_submap(first, -1, x0, P0, {}, InheritedPrior());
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
  Eigen::MatrixXd P0;
  const FilterState x0 = resting_start(&P0);
  open_submap(first_frame, -1, x0, P0, {}, InheritedPrior());
  fresh_start_ = true;
  Submap& last = closed_.back();
  last.handoff = SubmapHandoff();
  last.handoff.mean = x0.x;
  cholesky_upper_semidefinite(P0, &last.handoff.sqrt_covariance);
}

void SubmapBuilder::hand_off(const std::vector<long>& visible, bool keep_camera_pose, FilterState* x0,
                             Eigen::MatrixXd* P0) const {
  const FilterState& st = filter_->state();
  const std::map<long, size_t> index = entry_index(st.layout);
  std::vector<Eigen::Index> cols;
  std::vector<MapEntry> kept;  // with offsets into the joint vector
  for (long id : visible) {
    const auto it = index.find(id);
    if (it == index.end()) continue;
    MapEntry e = st.layout.entries[it->second];
    for (Eigen::Index c : columns_of(e)) cols.push_back(c);
    e.offset = static_cast<Eigen::Index>(cols.size()) - entry_dim(e.kind);
    kept.push_back(e);
  }
  const Eigen::Index cam = st.layout.camera_offset();
  const Eigen::Index map_dim = static_cast<Eigen::Index>(cols.size());
  for (Eigen::Index i = 0; i < kCameraDim; ++i) cols.push_back(cam + i);
  // With keep_camera_pose the old camera pose [r δφ] follows the features as two entries.
  const Eigen::Index pose_dim = keep_camera_pose ? 6 : 0, new_map_dim = map_dim + pose_dim;
  const Eigen::Index L = map_dim + kCameraDim, out_dim = new_map_dim + 6;
  const Eigen::MatrixXd Pj = select(filter_->covariance(), cols);
  Eigen::VectorXd xj(L);
  for (Eigen::Index i = 0; i < L; ++i) xj(i) = st.x(cols[static_cast<size_t>(i)]);

  // g maps [entries | r δφ v ω] to [entries in the camera frame | v ω]: an XYZ point X becomes
  // R_cᵀ(X − r); an inverse-depth point keeps ρ, its anchor moves like a point and its ray
  // rotates, m' = R_cᵀ m, so the depth information it has gathered survives the hand-off.
  const auto g = [&](const Eigen::VectorXd& x) {
    Eigen::VectorXd y(out_dim);
    const Eigen::Vector3d r = x.segment<3>(map_dim + kCamPos);
    const Eigen::Matrix3d Rt = (st.R_E * SO3::exp(x.segment<3>(map_dim + kCamRot)).matrix()).transpose();
    for (const MapEntry& e : kept) {
      const Eigen::Index o = e.offset;
      if (e.kind == MapEntryKind::xyz) {
        y.segment<3>(o) = Rt * (x.segment<3>(o) - r);
      } else {
        y.segment<2>(o) = ray_azimuth_elevation(Rt * inverse_depth_ray(x(o), x(o + 1)));
        y(o + 2) = x(o + 2);
        y.segment<3>(o + 3) = Rt * (x.segment<3>(o + 3) - r);
      }
    }
    if (keep_camera_pose) y.segment<6>(map_dim) = x.segment<6>(map_dim + kCamPos);  // [r δφ]
    y.segment<3>(new_map_dim) = x.segment<3>(map_dim + kCamVel);
    y.segment<3>(new_map_dim + 3) = x.segment<3>(map_dim + kCamAngVel);
    return y;
  };
  // The unscented transform in the central form, positive semidefinite by construction; the
  // square root comes from the eigen-decomposition, which tolerates the block's zero directions
  // (an anchor that still equals the camera position).
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Pj);
  const Eigen::MatrixXd Sj = es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
  SigmaScheme central;
  central.kind = SigmaSchemeKind::central;
  const SigmaWeights w = sigma_weights(central, static_cast<long>(L));
  const Eigen::VectorXd y0 = g(xj);
  // One pass: each sigma point's deviation from the central point feeds both the covariance
  // and the mean (taken about y0, so azimuths that wrap at ±π stay put).
  Eigen::VectorXd dsum = Eigen::VectorXd::Zero(out_dim);
  Eigen::MatrixXd Py = Eigen::MatrixXd::Zero(out_dim, out_dim);
  for (Eigen::Index i = 0; i < L; ++i)
    for (int sgn = -1; sgn <= 1; sgn += 2) {
      Eigen::VectorXd d = g(xj + sgn * w.gamma * Sj.col(i)) - y0;
      for (const MapEntry& e : kept)
        if (e.kind == MapEntryKind::inverse_depth) d(e.offset) = std::remainder(d(e.offset), 2 * M_PI);
      dsum += d;
      Py += w.w_i * d * d.transpose();
    }
  const Eigen::VectorXd ymean = y0 + w.w_i * dsum;

  x0->layout = MapLayout();
  for (const MapEntry& e : kept) x0->layout.entries.push_back(e);  // offsets match the joint order
  if (keep_camera_pose)
    for (const long id : {SubmapBuilder::kOldCameraPositionId, SubmapBuilder::kOldCameraRotationId}) {
      MapEntry e;
      e.id = id;
      e.kind = MapEntryKind::xyz;
      e.offset = x0->layout.map_dim();
      x0->layout.entries.push_back(e);
    }
  x0->R_E = Eigen::Matrix3d::Identity();
  x0->x.setZero(new_map_dim + kCameraDim);
  x0->x.head(new_map_dim) = ymean.head(new_map_dim);
  x0->x.segment<6>(new_map_dim + kCamVel) = ymean.segment<6>(new_map_dim);
  P0->setZero(new_map_dim + kCameraDim, new_map_dim + kCameraDim);
  // The camera pose rows stay exactly zero: the base is the camera.
  P0->topLeftCorner(new_map_dim, new_map_dim) = Py.topLeftCorner(new_map_dim, new_map_dim);
  P0->block(0, new_map_dim + kCamVel, new_map_dim, 6) = Py.topRightCorner(new_map_dim, 6);
  P0->block(new_map_dim + kCamVel, 0, 6, new_map_dim) = Py.bottomLeftCorner(6, new_map_dim);
  P0->block<6, 6>(new_map_dim + kCamVel, new_map_dim + kCamVel) = Py.bottomRightCorner(6, 6);
}

Eigen::MatrixXd SubmapBuilder::export_sqrt_information(const Filter& post, const std::vector<long>& ids,
                                                       long* dropped, Eigen::VectorXd* offset) const {
  const FilterState& st = post.state();
  const std::map<long, size_t> index = entry_index(st.layout);
  // The filter's columns (a feature's 3, or 6 for an inherited inverse-depth feature kept for
  // the subtraction; the camera's; the start velocity's) and, beside them, where each feature
  // starts in the export's columns (3 per feature).
  std::vector<Eigen::Index> cols, first_col;
  for (long id : ids) {
    first_col.push_back(static_cast<Eigen::Index>(cols.size()));
    for (Eigen::Index c : columns_of(st.layout.entries[index.at(id)])) cols.push_back(c);
  }
  const Eigen::Index feature_cols = static_cast<Eigen::Index>(cols.size());
  const Eigen::Index cam = st.layout.camera_offset();
  const Eigen::Index camera_columns = options_.export_handoff_velocity ? kCameraDim : 6;
  for (Eigen::Index i = 0; i < camera_columns; ++i) cols.push_back(cam + i);  // r, δφ (v, ω) at the close
  if (start_velocity_in_state_)
    for (const long id : {kStartVelocityId, kStartAngularVelocityId})
      for (Eigen::Index c : columns_of(st.layout.entries[index.at(id)])) cols.push_back(c);
  const Eigen::Index nf = static_cast<Eigen::Index>(cols.size());
  const Eigen::MatrixXd P = select(post.covariance(), cols);

  // Posterior information through the eigen-decomposition (P can be near singular).
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ep(P);
  const double pmax = ep.eigenvalues().cwiseAbs().maxCoeff();
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(nf);
  for (Eigen::Index i = 0; i < nf; ++i)
    if (ep.eigenvalues()(i) > 1e-14 * pmax) inv(i) = 1.0 / ep.eigenvalues()(i);
  Eigen::MatrixXd Lambda = ep.eigenvectors() * inv.asDiagonal() * ep.eigenvectors().transpose();

  // Minus the prior on what was inherited and is still present, in the filter's columns: the
  // marginal of the hand-off prior mapped by A (prior rows → filter columns). A is the identity
  // on an XYZ point, an inverse-depth feature still in its six coordinates and the start
  // velocity; for a feature handed off in inverse depth and converted during the submap it is
  // the Jacobian of X = T_FO + m(θ, φ)/ρ at the posterior point (θ, φ, ρ from the posterior X and
  // the prior's anchor), the only place the prior itself is linearised.
  std::vector<Eigen::Index> filter_pos, prior_pos;  // A's rows (filter columns) and columns (prior rows)
  std::vector<double> prior_minus_post;             // per filter_pos, μ_prior − μ_post in the filter's columns
  std::vector<std::array<Eigen::Index, 2>> a_at;    // A's non-zeros: (row among filter_pos, column among prior_pos)
  std::vector<double> a_value;
  const auto add_identity = [&](Eigen::Index filter_col, Eigen::Index prior_row, double prior_minus) {
    a_at.push_back({static_cast<Eigen::Index>(filter_pos.size()), static_cast<Eigen::Index>(prior_pos.size())});
    a_value.push_back(1.0);
    filter_pos.push_back(filter_col);
    prior_pos.push_back(prior_row);
    prior_minus_post.push_back(prior_minus);
  };
  const InheritedPrior& pr = inherited_prior_;
  for (const InheritedPrior::Entry& p : pr.features) {
    const auto it = std::find(ids.begin(), ids.end(), p.id);
    if (it == ids.end()) continue;  // deleted in this submap: its prior marginalises with it
    const size_t k = static_cast<size_t>(it - ids.begin());
    const Eigen::Index f0 = first_col[k];
    const Eigen::Index x0 = cols[static_cast<size_t>(f0)];
    const bool still_inverse_depth = st.layout.entries[index.at(p.id)].kind == MapEntryKind::inverse_depth;
    if (!p.inverse_depth || still_inverse_depth) {
      for (Eigen::Index a = 0; a < (p.inverse_depth ? 6 : 3); ++a) {
        double d = pr.mean(p.row + a) - st.x(x0 + a);
        if (p.inverse_depth && a == 0) d = std::remainder(d, 2 * M_PI);  // azimuth
        add_identity(f0 + a, p.row + a, d);
      }
      continue;
    }
    const Vector6d prior_entry = pr.mean.segment<6>(p.row);
    const Eigen::Vector3d X = st.x.segment<3>(x0);
    const Eigen::Vector3d ray = X - prior_entry.tail<3>();
    if (!(ray.norm() > 1e-9)) continue;  // the point on its anchor: no inverse-depth form of it
    Vector6d at;
    at.head<2>() = ray_azimuth_elevation(ray.normalized());
    at(2) = 1.0 / ray.norm();
    at.tail<3>() = prior_entry.tail<3>();
    Eigen::Matrix<double, 3, 6> J;
    inverse_depth_to_xyz(at, &J);
    Vector6d diff = prior_entry - at;
    diff(0) = std::remainder(diff(0), 2 * M_PI);
    const Eigen::Vector3d dX = J * diff;
    const Eigen::Index row0 = static_cast<Eigen::Index>(filter_pos.size()), col0 = static_cast<Eigen::Index>(prior_pos.size());
    for (Eigen::Index a = 0; a < 3; ++a) {
      filter_pos.push_back(f0 + a);
      prior_minus_post.push_back(dX(a));
    }
    for (Eigen::Index b = 0; b < 6; ++b) prior_pos.push_back(p.row + b);
    for (Eigen::Index a = 0; a < 3; ++a)
      for (Eigen::Index b = 0; b < 6; ++b) {
        a_at.push_back({row0 + a, col0 + b});
        a_value.push_back(J(a, b));
      }
  }
  if (start_velocity_in_state_ && pr.start_velocity_row >= 0)
    for (Eigen::Index a = 0; a < 6; ++a)
      add_identity(nf - 6 + a, pr.start_velocity_row + a, pr.mean(pr.start_velocity_row + a) - st.x(cols[static_cast<size_t>(nf - 6 + a)]));
  Eigen::VectorXd g = Eigen::VectorXd::Zero(nf);
  if (!prior_pos.empty()) {
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(filter_pos.size()), static_cast<Eigen::Index>(prior_pos.size()));
    for (size_t e = 0; e < a_at.size(); ++e) A(a_at[e][0], a_at[e][1]) = a_value[e];
    const Eigen::MatrixXd P0 = A * select(pr.covariance, prior_pos) * A.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e0(P0);
    const double m0 = e0.eigenvalues().cwiseAbs().maxCoeff();
    Eigen::VectorXd inv0 = Eigen::VectorXd::Zero(P0.rows());
    for (Eigen::Index i = 0; i < P0.rows(); ++i)
      if (e0.eigenvalues()(i) > 1e-14 * m0) inv0(i) = 1.0 / e0.eigenvalues()(i);
    const Eigen::MatrixXd L0 = e0.eigenvectors() * inv0.asDiagonal() * e0.eigenvectors().transpose();
    for (size_t a = 0; a < filter_pos.size(); ++a)
      for (size_t b = 0; b < filter_pos.size(); ++b)
        Lambda(filter_pos[a], filter_pos[b]) -= L0(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b));
    // The likelihood's mean is not the posterior's: Λ_lik·μ_lik = Λ_post·μ_post − Λ_prior·μ_prior,
    // so in the export's error coordinates (about μ_post) μ_lik − μ_post = −Λ_lik⁺·g with
    // g = Λ_prior·(μ_prior − μ_post) on the inherited rows. Left out, the joined problem pulls the
    // shared block back towards the prior's mean a second time.
    const Eigen::VectorXd d = Eigen::Map<const Eigen::VectorXd>(prior_minus_post.data(), static_cast<Eigen::Index>(prior_minus_post.size()));
    const Eigen::VectorXd Ld = L0 * d;
    for (size_t a = 0; a < filter_pos.size(); ++a) g(filter_pos[a]) = Ld(static_cast<Eigen::Index>(a));
  }

  // From the filter's columns to the export's, δu = T·δy: the identity but for a feature kept in
  // inverse depth, whose six coordinates become its point X. What is left after the subtraction
  // is the likelihood of this submap's own measurements, a function of X alone, so the map holds
  // the anchor at its value, δ(θ, φ, ρ) = (∂X/∂(θ, φ, ρ))⁻¹·δX, linearised at the posterior.
  const Eigen::Index n = nf - (feature_cols - 3 * static_cast<Eigen::Index>(ids.size()));
  if (n != nf) {
    Eigen::MatrixXd T = Eigen::MatrixXd::Zero(nf, n);
    for (size_t k = 0; k < ids.size(); ++k) {
      const Eigen::Index f0 = first_col[k], y0 = 3 * static_cast<Eigen::Index>(k);
      const MapEntry& e = st.layout.entries[index.at(ids[k])];
      if (e.kind == MapEntryKind::xyz) {
        T.block<3, 3>(f0, y0).setIdentity();
        continue;
      }
      Eigen::Matrix<double, 3, 6> J;
      inverse_depth_to_xyz(st.x.segment<6>(e.offset), &J);
      // Pseudo-inverse: at the poles of the ray's parametrisation ∂X/∂(θ, φ, ρ) is singular.
      T.block<3, 3>(f0, y0) = Eigen::Matrix3d(J.leftCols<3>()).completeOrthogonalDecomposition().pseudoInverse();
    }
    T.bottomRightCorner(nf - feature_cols, n - 3 * static_cast<Eigen::Index>(ids.size())).setIdentity();
    Lambda = T.transpose() * Lambda * T;
    g = T.transpose() * g;
  }

  // Rank-revealing square root: R = D^½ Vᵀ over the kept directions, then QR to upper form.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> el(0.5 * (Lambda + Lambda.transpose()));
  const double lmax = std::max(el.eigenvalues().maxCoeff(), 0.0);
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < n; ++i)
    if (el.eigenvalues()(i) > options_.export_relative_eigen_floor * lmax) keep.push_back(i);
  *dropped = n - static_cast<Eigen::Index>(keep.size());
  Eigen::MatrixXd Rt(static_cast<Eigen::Index>(keep.size()), n);
  for (size_t k = 0; k < keep.size(); ++k)
    Rt.row(static_cast<Eigen::Index>(k)) = std::sqrt(el.eigenvalues()(keep[k])) * el.eigenvectors().col(keep[k]).transpose();
  *offset = Eigen::VectorXd();
  if (Rt.rows() == 0) return Eigen::MatrixXd(0, n);
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(Rt);
  Eigen::MatrixXd R = qr.matrixQR().topRows(std::min(Rt.rows(), n)).triangularView<Eigen::Upper>();
  // R·(μ_lik − μ_post) = −R·(RᵀR)⁺·g = −(R·Rᵀ)⁻¹·R·g (R has full row rank: its rows are the kept
  // directions).
  *offset = -(R * R.transpose()).ldlt().solve(R * g);
  if (!offset->allFinite()) offset->setZero(R.rows());
  return R;
}

}  // namespace srslam
