#include "apps/pipeline/tracking_session.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <functional>

#include "apps/pipeline/run_manifest.hpp"
#include "apps/pipeline/submap_consistency_report.hpp"
#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "common/submap_io.hpp"
#include "global/graph/trajectory_assembly.hpp"

namespace srslam {

using Clock = std::chrono::steady_clock;

TrackingSession::TrackingSession(const CameraIntrinsics& calibration, const PipelineConfig& config,
                                 const TrackingSessionOptions& options)
    : camera_(calibration),
      config_(config),
      options_(options),
      builder_(camera_, config_.local),
      worker_(config_.global, config_.joining, config_.join_after_loops, options.deterministic) {
  if (!options_.out_dir.empty()) {
    ensure_directory(options_.out_dir);
    ensure_directory(options_.out_dir + "/submaps");
  }
}

TrackingSession::~TrackingSession() = default;

void TrackingSession::remember(const Submap& s) {
  records_.frames.push_back(submap_frames(s));
  Submap end;
  end.id = s.id;
  end.previous_id = s.previous_id;
  end.end_pose_base = s.end_pose_base;
  end.closed_by_lost_track = s.closed_by_lost_track;
  index_of_[s.id] = records_.ends.size();
  records_.ends.push_back(end);
  for (const SubmapFeature& f : s.features) features_[f.id] = {s.id, f.position_base};
}

void TrackingSession::store(std::vector<Submap> closed) {
  for (Submap& s : closed) {
    if (!options_.out_dir.empty()) write_submap(options_.out_dir + "/submaps/" + submap_file_name(s.id), s);
    remember(s);
    if (open_frames_.submap_id == s.id) open_frames_ = SubmapFrames();
    if (options_.out_dir.empty()) kept_.push_back(s);
    worker_.submit(std::move(s));
  }
}

long TrackingSession::resume_from_disk(nlohmann::json* summary) {
  long first_frame = 0;
  std::vector<Submap> done = read_closed_submaps(options_.out_dir + "/submaps");
  if (!done.empty()) {
    first_frame = done.back().last_frame + 1;
    builder_.resume_after(done.back());
    for (Submap& s : done) {
      // What a video's front end reads to go on (VideoFrontEnd::resume_after).
      Submap light;
      light.id = s.id;
      light.last_frame = s.last_frame;
      light.appearance = s.appearance;
      light.front_end = s.front_end;
      light.run_counters = s.run_counters;
      resume_.done.push_back(std::move(light));
      remember(s);
      worker_.submit(std::move(s));
    }
  }
  (*summary)["resumed_from_frame"] = first_frame;
  return first_frame;
}

VideoTracker& TrackingSession::video() {
  if (!video_)
    video_ = std::make_unique<VideoTracker>(
        camera_, builder_, config_.video, config_.local.tracker.map,
        [this](std::vector<Submap> closed) { store(std::move(closed)); }, options_.view, resume_);
  return *video_;
}

long TrackingSession::first_image_frame() { return video().first_frame(); }

VideoTrackerFrame TrackingSession::track_image(long index, double timestamp_s, const cv::Mat& gray) {
  if (finished_ || stopped_) throw InputError("track: the run has already finished");
  VideoTrackerFrame r = video().track(index, timestamp_s, gray);
  if (open_frames_.submap_id != builder_.current_submap_id() || open_frames_.timestamps_s.empty()) {
    open_frames_ = SubmapFrames();
    open_frames_.submap_id = builder_.current_submap_id();
  }
  // The open submap's own frames, for the live trajectory: a frame that closed a submap is
  // that submap's last (its record has it) and the next base's first.
  open_frames_.timestamps_s.push_back(timestamp_s);
  open_frames_.poses_base.push_back(builder_.current_pose_base());
  return r;
}

void TrackingSession::stop() {
  stopped_ = true;
  if (video_) video_->finish_view();
  // The worker drains its queue and solves as at any end; nothing of it is written, because
  // the submaps on disk are the run so far and a resume replays them.
  worker_.finish();
}

void TrackingSession::finish() {
  if (finished_) return;
  if (stopped_) throw InputError("finish: the run was stopped; resume it instead");
  if (video_) {
    video_->finish();
  } else {
    builder_.finish();
    store(builder_.take_closed());
  }
  open_frames_ = SubmapFrames();
  const GlobalMapper& mapper = worker_.finish();
  final_ = assemble_run_trajectories(mapper, worker_.joiner().last(), config_.outputs_from_joining, records_,
                                     options_.T_W_B0);
  finished_ = true;
}

VideoLoopResult TrackingSession::video_result() const { return video_ ? video_->result() : VideoLoopResult(); }

SessionFrames TrackingSession::image_frames() const {
  SessionFrames f;
  if (!video_) return f;
  const VideoLoopResult v = video_->result();
  f.frames = v.frames;
  f.tracked = v.frames_tracked;
  f.last_timestamp_s = v.last_timestamp_s;
  f.frame_times = video_->frame_times();
  return f;
}

std::optional<Sim3> TrackingSession::base_in_world_chain(long id, const std::function<std::optional<Sim3>(long)>& placed) const {
  // Walk back along the odometry links to a base the layer has placed (or to the first base,
  // the world's gauge, which the layer fixes where it is), then forward by the end poses. The
  // walk is as long as the global worker is behind, not as long as the run.
  std::vector<const Submap*> forward;  // the records whose end poses lead from the placed base to `id`
  long at = id;
  for (;;) {
    if (const std::optional<Sim3> T = placed(at)) {
      Sim3 out = *T;
      for (auto it = forward.rbegin(); it != forward.rend(); ++it) out = out * Sim3::from_se3((*it)->end_pose_base);
      return out;
    }
    const auto closed = index_of_.find(at);
    long previous = -1;
    if (closed != index_of_.end()) {
      if (closed->second == 0) return Sim3();  // the gauge, not yet seen by the layer
      previous = records_.ends[closed->second].previous_id;
    } else if (at == builder_.current_submap_id()) {
      // The open submap: handed off from the last closed one, unless that one lost the track.
      if (records_.ends.empty()) return Sim3();
      if (!records_.ends.back().closed_by_lost_track) previous = records_.ends.back().id;
    }
    if (previous < 0) return std::nullopt;  // started afresh: no place until a loop gives one
    const auto p = index_of_.find(previous);
    if (p == index_of_.end()) return std::nullopt;
    forward.push_back(&records_.ends[p->second]);
    at = previous;
  }
}

std::map<long, Sim3> TrackingSession::live_bases() const {
  const GlobalWorker::Snapshot snap = worker_.snapshot();
  const auto placed = [&](long id) -> std::optional<Sim3> {
    const auto it = snap.bases.find(id);
    return it == snap.bases.end() ? std::nullopt : std::optional<Sim3>(it->second);
  };
  std::map<long, Sim3> bases;
  for (const Submap& e : records_.ends)
    if (const auto T = base_in_world_chain(e.id, placed)) bases[e.id] = *T;
  if (const auto T = base_in_world_chain(builder_.current_submap_id(), placed)) bases[builder_.current_submap_id()] = *T;
  return bases;
}

std::optional<SE3> TrackingSession::world_pose(long submap, const SE3& T_B_C) const {
  const std::optional<Sim3> base =
      base_in_world_chain(submap, [this](long id) { return worker_.placed_base(id); });
  if (!base) return std::nullopt;
  return world_camera_pose(Sim3::from_se3(options_.T_W_B0) * *base, T_B_C);
}

Trajectory TrackingSession::trajectory() const {
  if (final_) return final_->estimate;
  std::map<long, Sim3> bases;
  for (const auto& [id, T] : live_bases()) bases[id] = Sim3::from_se3(options_.T_W_B0) * T;
  std::vector<SubmapFrames> frames = records_.frames;
  if (!open_frames_.timestamps_s.empty()) frames.push_back(open_frames_);
  return to_trajectory(assemble_trajectory(frames, bases));
}

std::vector<Eigen::Vector3d> TrackingSession::map_points() const {
  const std::map<long, Sim3> bases = live_bases();
  const Sim3 W = Sim3::from_se3(options_.T_W_B0);
  std::vector<Eigen::Vector3d> points;
  points.reserve(features_.size());
  for (const auto& [id, where] : features_) {
    const auto b = bases.find(where.first);
    if (b != bases.end()) points.push_back(W * (b->second * where.second));
  }
  return points;
}

std::vector<std::pair<long, long>> TrackingSession::loops() const { return worker_.snapshot().loops; }

namespace {

// summary.json's counters of the local and global layers, and the settings they ran with.
void add_layer_counters(const TrackingSessionOptions& o, const PipelineConfig& cfg, const SessionFrames& run,
                        const SubmapBuilder& builder, const GlobalMapperStats& st, nlohmann::json* summary) {
  nlohmann::json& s = *summary;
  s["max_state_size"] = builder.max_state_dim();
  s["global_solve_ms"] = {{"total", st.total_solve_ms}, {"max", st.max_solve_ms}};
  s["numerical_recoveries"] = builder.numerical_recoveries();
  if (cfg.faults.nan_observation_fraction > 0 || cfg.local.filter_options.inject_update_failure_every > 0)
    s["faults_injected"] = {{"nan_observations", run.nan_observations_injected},
                            {"update_failure_every", cfg.local.filter_options.inject_update_failure_every}};
  // How the odometry edges had to be weighted (global/mapper/edge_information.hpp): a feature block
  // without information, a 7×7 that needed jitter, or the configured fallback sigmas.
  s["odometry_weighting"] = {{"marginalisation_degenerate", st.marginalisation_degenerate},
                             {"jitter", st.odometry_jitter},
                             {"fallbacks", st.odometry_fallbacks}};
  s["null_directions_dropped"] = builder.null_directions_dropped();
  s["handoff_failures"] = builder.handoff_failures();
  s["mode"] = o.single_map ? "single_map" : "submaps";
  s["deterministic"] = o.deterministic;
  s["loop_closure"] = o.loop_closure;
}

// The closing summary.json ("completed": true).
void finish_summary(const std::string& out, const SessionFrames& run, Clock::time_point t_start,
                    nlohmann::json* summary) {
  nlohmann::json& s = *summary;
  const double wall_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  s["fps"] = wall_s > 0 ? run.frames / wall_s : 0.0;
  s["wall_s"] = wall_s;
  write_file_atomically(out + "/summary.json", s.dump(2) + "\n");
}

// summary.json's submap_consistency and its plot: every record in OUT/submaps (a resumed run's
// included) against the ground truth, with the dataset's landmarks when it has them.
void add_submap_consistency(const std::string& out, const RunEvaluation& eval, nlohmann::json* summary) {
  std::vector<Submap> records;
  for (const std::string& f : list_submap_files(out + "/submaps")) records.push_back(read_submap(f));
  const nlohmann::json c = submap_consistency_json(records, eval.gt, eval.landmarks_world);
  (*summary)["submap_consistency"] = c;
  long inside = 0, compared = 0;
  for (const nlohmann::json& x : c) {
    inside += x["inside"].get<bool>();
    compared += x["dof"].get<long>() > 0;
  }
  (*summary)["submap_consistency_inside"] = {
      {"inside", inside}, {"of", compared}, {"no_information", static_cast<long>(c.size()) - compared}};
  if (!c.empty()) write_submap_consistency_plot(out + "/submap_consistency.png", c);
}

}  // namespace

// The joining problem (global/mapper/submap_joiner.hpp) is solved once at the end (and after
// accepted loops with joining.after_loops); a failed solve is an event (counted, logged) and the
// pose graph's answer is used. The joined answer measures worse than the pose graph's on the
// regression loops (docs/findings.md), so it goes beside the outputs unless
// output.from_joining is set.
void TrackingSession::write_outputs(const std::string& out, const SessionFrames& run, const RunEvaluation& eval,
                                    Clock::time_point t_start, nlohmann::json* summary) const {
  if (!final_) throw InputError("save: call finish() first");
  ensure_directory(out);
  namespace fs = std::filesystem;
  // Elsewhere than where the records were written as they closed: they go there too.
  const bool same_dir = !options_.out_dir.empty() && fs::exists(out) &&
                        fs::equivalent(fs::path(out), fs::path(options_.out_dir));
  if (!same_dir) {
    ensure_directory(out + "/submaps");
    if (options_.out_dir.empty()) {
      for (const Submap& s : kept_) write_submap(out + "/submaps/" + submap_file_name(s.id), s);
    } else {
      for (const std::string& f : list_submap_files(options_.out_dir + "/submaps"))
        fs::copy_file(f, out + "/submaps/" + fs::path(f).filename().string(), fs::copy_options::overwrite_existing);
    }
  }
  const RunTrajectories& tr = *final_;
  const GlobalMapper& mapper = worker_.mapper();
  const JoinedMap& joined = worker_.joiner().last();
  write_trajectory_files(out, tr);
  const std::vector<Eigen::Vector3d> base_positions = write_run_map(out, mapper, joined, tr, options_.T_W_B0);
  const LoopEdgeOutputs loops = loop_edge_outputs(mapper, tr.bases, options_.T_W_B0);

  const GlobalMapperStats& st = mapper.stats();
  nlohmann::json& s = *summary;
  s["completed"] = true;
  s["frames"] = run.frames;
  s["frames_tracked"] = run.tracked;
  s["submaps"] = static_cast<long>(records_.frames.size());
  s["loops_closed"] = st.loops_closed;
  s["loop_candidates_rejected"] = st.loop_candidates_rejected;
  s["loop_edges"] = loops.edges;
  add_frame_times(frame_ms(run.frame_times), summary);
  write_frame_times_csv(out + "/frame_times.csv", run.frame_times);
  add_layer_counters(options_, config_, run, builder_, st, summary);
  s["joining"] = joining_json(worker_.joiner().stats(), joined, tr.use_joined);
  if (!eval.gt.empty() && run.frames > 0) add_trajectory_errors(eval.gt, run.last_timestamp_s + 1e-6, tr, summary);
  write_plots(out, tr.estimate.empty() ? Trajectory() : eval.gt, tr.estimate, tr.open_loop, base_positions,
              loops.segments, frame_ms(run.frame_times));
  if (!eval.gt.empty()) add_submap_consistency(out, eval, summary);
  finish_summary(out, run, t_start, summary);
}

std::string run_line(const nlohmann::json& s) {
  char line[512];
  int n = std::snprintf(line, sizeof line, "run: %ld frames (%ld tracked), %ld submaps, %ld loops closed, %.1f frames/s",
                        s["frames"].get<long>(), s["frames_tracked"].get<long>(), s["submaps"].get<long>(),
                        s["loops_closed"].get<long>(), s["fps"].get<double>());
  if (s.contains("ate") && n > 0 && n < static_cast<int>(sizeof line))
    std::snprintf(line + n, sizeof line - static_cast<size_t>(n),
                  ", ATE %.3f m (%.2f %% of the path; pose graph %.3f m, open loop %.3f m)",
                  s["ate"]["ate_rmse"].get<double>(), s["ate"]["ate_percent_of_path"].get<double>(),
                  s["ate_pose_graph"]["ate_rmse"].get<double>(), s["ate_open_loop"]["ate_rmse"].get<double>());
  return line;
}

}  // namespace srslam
