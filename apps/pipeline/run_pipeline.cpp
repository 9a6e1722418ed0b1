#include "apps/pipeline/run_pipeline.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "apps/pipeline/global_worker.hpp"
#include "apps/pipeline/pipeline_config.hpp"
#include "apps/pipeline/progress_bar.hpp"
#include "apps/pipeline/run_manifest.hpp"
#include "apps/pipeline/video_run_loop.hpp"
#include "apps/plots/gnuplot.hpp"
#include "common/alignment.hpp"
#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "common/map_ply.hpp"
#include "common/submap_io.hpp"
#include "common/trajectory_metrics.hpp"
#include "datasets/dataset.hpp"
#include "datasets/frame_faults.hpp"
#include "global/graph/trajectory_assembly.hpp"

namespace srslam {

namespace {

using Clock = std::chrono::steady_clock;

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(std::floor(q * static_cast<double>(v.size() - 1) + 0.5)));
  return v[k];
}

std::vector<double> slice(const std::vector<double>& v, size_t begin, size_t end) {
  return std::vector<double>(v.begin() + static_cast<long>(std::min(begin, v.size())),
                             v.begin() + static_cast<long>(std::min(end, v.size())));
}

// The world frame of the outputs: the first camera's, or the ground truth's when the dataset
// has known reference points (they are given in it, like MonoSLAM's target, and fix gauge and
// scale at the start).
struct WorldStart {
  SE3 T_W_B0;
  std::vector<KnownPoint> known_in_base;
};

// Whether the fault injection hits this observation: a hash of (frame, id), so a resumed or
// repeated run injects the same faults.
bool injected_fault(long frame, long id, double fraction) {
  if (!(fraction > 0)) return false;
  uint64_t z = static_cast<uint64_t>(frame) * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(id);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-53 < fraction;
}

WorldStart world_start(const Dataset& data) {
  WorldStart w;
  if (data.known_points.empty() || data.groundtruth.empty()) return w;
  const StampedPose& g0 = data.groundtruth[0];
  w.T_W_B0 = SE3(SO3(g0.orientation.toRotationMatrix()), g0.position);
  const SE3 T_B0_W = w.T_W_B0.inverse();
  for (const Landmark& k : data.known_points) w.known_in_base.push_back({k.id, T_B0_W * k.position});
  return w;
}

Trajectory trajectory_from_bases(const std::vector<SubmapFrames>& frames, const std::map<long, Sim3>& bases_in_b0,
                                 const SE3& T_W_B0) {
  std::map<long, Sim3> bases;
  for (const auto& [id, T] : bases_in_b0) bases[id] = Sim3::from_se3(T_W_B0) * T;
  return to_trajectory(assemble_trajectory(frames, bases));
}

// The similarity that puts `est` on `gt` (identity without ground truth): monocular
// trajectories are up to scale, so a top view compares shapes only after it.
SimilarityTransform alignment_to(const Trajectory& gt, const Trajectory& est) {
  SimilarityTransform S;
  if (gt.empty()) return S;
  std::vector<StampedPose> a, b;
  for (const PosePair& p : associate_by_timestamp(gt, est, 0.01)) {
    a.push_back(est[p.est_index]);
    b.push_back(gt[p.gt_index]);
  }
  align_poses(a, b, AlignmentKind::sim3, &S);
  return S;
}

void write_plots(const std::string& out, const Trajectory& gt, const Trajectory& est, const Trajectory& open_loop,
                 const std::vector<Eigen::Vector3d>& bases, const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& loops,
                 const std::vector<double>& frame_ms) {
  const SimilarityTransform S = alignment_to(gt, est), S_open = alignment_to(gt, open_loop);
  const auto xy = [](const Trajectory& t, const SimilarityTransform& A, const std::string& title,
                     const std::string& style) {
    PlotSeries s;
    s.title = title;
    s.style = style;
    for (const StampedPose& p : t) {
      const Eigen::Vector3d q = A.apply(p.position);
      s.points.push_back({q.x(), q.y()});
    }
    return s;
  };
  std::vector<PlotSeries> top;
  if (!gt.empty()) top.push_back(xy(gt, SimilarityTransform(), "ground truth", "lines lc rgb 'gray50'"));
  top.push_back(xy(open_loop, S_open, "open loop", "lines lc rgb 'orange'"));
  top.push_back(xy(est, S, "estimate", "lines lc rgb 'blue'"));
  PlotSeries b;
  b.title = "submap bases";
  b.style = "points pt 7 ps 0.6 lc rgb 'red'";
  for (const Eigen::Vector3d& p : bases) {
    const Eigen::Vector3d q = S.apply(p);
    b.points.push_back({q.x(), q.y()});
  }
  top.push_back(b);
  PlotSeries l;
  l.title = "loop edges";
  l.style = "lines lw 2 lc rgb 'dark-green'";
  for (const auto& [a0, c0] : loops) {
    const Eigen::Vector3d a = S.apply(a0), c = S.apply(c0);
    l.points.push_back({a.x(), a.y()});
    l.points.push_back({c.x(), c.y()});
    l.points.push_back({NAN, NAN});
  }
  if (!loops.empty()) top.push_back(l);
  PlotOptions po;
  po.title = gt.empty() ? "Top view (x-y)" : "Top view (x-y), estimates aligned to the ground truth (Sim3)";
  po.x_label = "x [m]";
  po.y_label = "y [m]";
  po.equal_axes = true;
  write_plot_png(out + "/trajectory_top.png", top, po);
  PlotSeries t;
  t.title = "time per frame";
  t.style = "lines";
  for (size_t k = 0; k < frame_ms.size(); ++k) t.points.push_back({static_cast<double>(k), frame_ms[k]});
  PlotOptions pt;
  pt.title = "Local layer time per frame";
  pt.x_label = "frame";
  pt.y_label = "ms";
  write_plot_png(out + "/frame_time.png", {t}, pt);
}

}  // namespace

namespace {

// The run itself; `*summary_written` is set once OUT/summary.json exists (with "completed":
// false), so that run_slam can say there why the run stopped.
int run_slam_outputs(const RunOptions& o, bool* summary_written) {
  const auto t_start = Clock::now();
  if (o.input_dir.empty()) throw InputError("run: --input is required");
  if (o.out_dir.empty()) throw InputError("run: --out is required");
  // A video or an image sequence goes through the video front end (apps/pipeline/video_run_loop.hpp).
  const bool video = !is_observation_dataset(o.input_dir);
  std::vector<FrameFault> frame_faults;
  for (const std::string& text : o.frame_faults) frame_faults.push_back(parse_frame_fault(text));
  if (!video && !frame_faults.empty())
    throw InputError(o.input_dir + ": --inject-frame-fault needs a video or image input, this is an observation dataset");
  if (!video && (!o.viz_path.empty() || o.live))
    throw InputError(o.input_dir + ": --viz and --live draw on images; this is an observation dataset");
  VideoInput vin;
  if (video) {
    vin = open_video_input(o.input_dir, o.calib_path, o.fps, o.rescale_calib);
    vin.source = with_frame_faults(std::move(vin.source), frame_faults);
  }
  PipelineConfig cfg = video ? read_pipeline_config(o.config_path, video_pipeline_defaults())
                             : read_pipeline_config(o.config_path);
  Dataset data;
  if (video)
    data.calibration = vin.calibration;
  else
    data = read_dataset(o.input_dir);
  const Trajectory gt = !o.gt_path.empty() ? read_tum_trajectory(o.gt_path) : video ? vin.groundtruth : data.groundtruth;
  // A ground truth file without a pose would silently leave the run unevaluated.
  if (!o.gt_path.empty() && gt.empty()) throw InputError(o.gt_path + ": no poses (an empty ground truth)");
  if (video && o.gt_path.empty() && !vin.source->info().groundtruth_path.empty() && gt.empty())
    throw InputError(vin.source->info().groundtruth_path + ": no poses (an empty ground truth)");
  if (o.single_map) cfg.local.single_map = true;
  if (o.no_loop_closure) cfg.global.max_candidates_per_submap = 0;
  // The filter's OpenMP regions are small: one thread for them, the other core for the global
  // layer. Results do not depend on it (tested), and --deterministic fixes it anyway.
  omp_set_num_threads(1);
  cfg.global.pose_graph.threads = 1;
  cfg.joining.solver.threads = 1;

  const std::string out = o.out_dir, submap_dir = o.out_dir + "/submaps";
  ensure_directory(out);
  ensure_directory(submap_dir);
  if (o.resume && video)
    throw InputError(out + ": --resume works on observation datasets only so far (a video run's patch templates are not in its submap files)");
  if (!o.resume) write_run_manifest(o);
  nlohmann::json summary;
  summary["completed"] = false;  // until the end: a run that dies says so
  summary["input"] = o.input_dir;
  write_file_atomically(out + "/summary.json", summary.dump(2) + "\n");
  *summary_written = true;

  long frames = o.max_frames > 0 ? std::min<long>(o.max_frames, static_cast<long>(data.groundtruth.size()))
                                 : static_cast<long>(data.groundtruth.size());
  if (video) {  // what the container announces, for the progress bar; the count is the loop's
    const long n = vin.source->info().frame_count;
    frames = o.max_frames > 0 && (n < 0 || o.max_frames < n) ? o.max_frames : std::max(0L, n);
  }
  const PinholeRadTanCamera camera(data.calibration);
  const WorldStart ws = world_start(data);
  std::set<long> known_ids;
  for (const KnownPoint& k : ws.known_in_base) known_ids.insert(k.id);

  SubmapBuilder builder(camera, cfg.local);
  GlobalWorker worker(cfg.global, cfg.joining, o.deterministic);
  std::vector<SubmapFrames> submap_frames_list;
  std::vector<Submap> ends;  // end poses and links, for the open-loop chain (features dropped)
  // A closed submap goes to the outputs' lists and the global layer; `store` writes it first,
  // a resumed run replays the ones already on disk.
  const auto take = [&](Submap s) {
    submap_frames_list.push_back(submap_frames(s));
    Submap light;
    light.id = s.id;
    light.previous_id = s.previous_id;
    light.end_pose_base = s.end_pose_base;
    ends.push_back(light);
    worker.submit(std::move(s));
  };
  const auto store = [&](std::vector<Submap> closed) {
    for (Submap& s : closed) {
      write_submap(submap_dir + "/" + submap_file_name(s.id), s);
      take(std::move(s));
    }
  };
  long first_frame = 0;
  if (o.resume) {
    std::vector<Submap> done = read_closed_submaps(submap_dir);
    if (!done.empty()) {
      first_frame = done.back().last_frame + 1;
      builder.resume_after(done.back());
      for (Submap& s : done) take(std::move(s));
    }
    summary["resumed_from_frame"] = first_frame;
  }

  ProgressBar progress(frames, o.progress && stderr_is_terminal());
  std::vector<double> frame_ms;
  long tracked = 0;
  double last_timestamp_s = 0;
  if (video) {
    const VideoLoopResult v = run_video_frames(vin, camera, builder, cfg.video, cfg.local.tracker.map, o.max_frames,
                                               store, progress, &frame_ms, {o.viz_path, o.live});
    frames = v.frames;
    tracked = v.frames_tracked;
    last_timestamp_s = v.last_timestamp_s;
    summary["front_end"] = video_loop_json(v);
    // A video cut short (README, "Reliability"): the run goes on with the frames that decode,
    // and says so on stderr and in the summary.
    summary["truncated"] = v.truncated;
    if (v.truncated)
      std::fprintf(stderr, "srslam: warning: %s: the video stops decoding after %ld of the %ld frames its container announces (truncated); the run used those %ld\n",
                   o.input_dir.c_str(), v.frames, vin.source->info().frame_count, v.frames);
    if (!frame_faults.empty()) {
      nlohmann::json injected = nlohmann::json::array();
      for (const FrameFault& f : frame_faults)
        injected.push_back({{"kind", to_string(f.kind)}, {"first", f.first}, {"count", f.count}});
      summary["frame_faults"] = injected;
    }
  }
  if (!video && frames > 0 && first_frame == 0) builder.start(0, data.groundtruth[0].timestamp_s, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                                ws.known_in_base);
  long nan_observations_injected = 0;
  for (long f = first_frame; !video && f < frames; ++f) {
    const auto t0 = Clock::now();
    const auto [lo, hi] = data.observations_of_frame(f);
    FrameObservations seen;
    std::vector<FeatureCandidate> candidates;
    for (size_t i = lo; i < hi; ++i) {
      const Observation& ob = data.observations[i];
      Eigen::Vector2d uv = ob.uv;
      if (injected_fault(f, ob.landmark_id, cfg.faults.nan_observation_fraction)) {
        uv.setConstant(std::nan(""));
        ++nan_observations_injected;
      }
      seen[ob.landmark_id] = uv;
      if (!known_ids.count(ob.landmark_id)) candidates.push_back({ob.landmark_id, uv});
    }
    const BuilderFrameReport r = builder.process(f, data.groundtruth[static_cast<size_t>(f)].timestamp_s, seen, candidates);
    if (r.closed) store(builder.take_closed());
    frame_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    progress.update(f + 1, "submap " + std::to_string(builder.current_submap_id()));
  }
  builder.finish();
  store(builder.take_closed());
  if (!video) tracked = builder.frames_tracked();  // a resumed run's count includes the replayed submaps
  progress.finish();
  const GlobalMapper& mapper = worker.finish();

  // Trajectories: after the global layer, and the odometry chain before any loop closure. The
  // outputs are the pose graph's unless `outputs_from_joining` is set: the joined answer is
  // measured worse on the regression loops (README, "Submap joining": the hand-off velocity is
  // not linked between submaps yet), so it is written beside them as trajectory_joined.txt. A
  // base the join skipped (unusable record) keeps its pose-graph estimate.
  const JoinedMap& joined = worker.joiner().last();
  const bool use_joined = joined.usable && cfg.outputs_from_joining;
  std::map<long, Sim3> graph_bases, chain;
  for (long id : mapper.base_ids())
    if (const auto T = mapper.base_pose(id)) graph_bases[id] = *T;
  std::map<long, Sim3> joined_bases = graph_bases;
  if (joined.usable)
    for (const auto& [id, T] : joined.solve.bases) joined_bases[id] = T;
  std::map<long, Sim3> bases = use_joined ? joined_bases : graph_bases;
  Sim3 T = Sim3();
  for (const Submap& s : ends) {
    chain[s.id] = T;
    T = T * Sim3::from_se3(s.end_pose_base);
  }
  const Trajectory est = trajectory_from_bases(submap_frames_list, bases, ws.T_W_B0);
  const Trajectory open_loop = trajectory_from_bases(submap_frames_list, chain, ws.T_W_B0);
  const Trajectory pose_graph = trajectory_from_bases(submap_frames_list, graph_bases, ws.T_W_B0);
  const Trajectory joined_trajectory =
      joined.usable ? trajectory_from_bases(submap_frames_list, joined_bases, ws.T_W_B0) : Trajectory();
  write_tum_trajectory(out + "/trajectory.txt", est);
  if (joined.usable) write_tum_trajectory(out + "/trajectory_joined.txt", joined_trajectory);
  write_tum_trajectory(out + "/trajectory_open_loop.txt", open_loop);

  std::vector<PlyPoint> ply;
  const Sim3 W = Sim3::from_se3(ws.T_W_B0);
  if (use_joined) {
    for (const JoinedLandmark& l : joined.landmarks) ply.push_back({W * l.position_world, l.id, 0});
  } else {
    for (const WorldLandmark& l : mapper.world_landmarks()) ply.push_back({W * l.position_world, l.id, 0});
  }
  std::vector<Eigen::Vector3d> base_positions;
  for (const auto& [id, Tb] : bases) {
    base_positions.push_back((W * Tb).translation());
    ply.push_back({base_positions.back(), id, 1});
  }
  write_map_ply(out + "/map.ply", ply);

  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> loop_segments;
  nlohmann::json loop_json = nlohmann::json::array();
  for (const LoopEdge& e : mapper.accepted_loop_edges()) {
    if (bases.count(e.old_id) && bases.count(e.new_id))
      loop_segments.push_back({(W * bases[e.old_id]).translation(), (W * bases[e.new_id]).translation()});
    const Eigen::Vector3d t = e.T_old_new.translation(), phi = e.T_old_new.rotation().log();
    loop_json.push_back({{"old_submap", e.old_id}, {"new_submap", e.new_id}, {"inliers", e.inliers},
                         {"rms_error_m", e.rms_error_m}, {"scale", e.T_old_new.scale()},
                         {"translation", {t.x(), t.y(), t.z()}}, {"rotation_log", {phi.x(), phi.y(), phi.z()}}});
  }

  const GlobalMapperStats& st = mapper.stats();
  const size_t decile = std::max<size_t>(1, frame_ms.size() / 10);
  summary["completed"] = true;
  summary["frames"] = frames;
  summary["frames_tracked"] = tracked;
  summary["submaps"] = static_cast<long>(submap_frames_list.size());
  summary["loops_closed"] = st.loops_closed;
  summary["loop_candidates_rejected"] = st.loop_candidates_rejected;
  summary["loop_edges"] = loop_json;  // accepted, T_old_new: p_old ≈ s·R·p_new + t
  summary["max_state_size"] = builder.max_state_dim();
  summary["frame_ms"] = {{"p50", percentile(frame_ms, 0.5)}, {"p90", percentile(frame_ms, 0.9)},
                         {"max", frame_ms.empty() ? 0.0 : *std::max_element(frame_ms.begin(), frame_ms.end())}};
  summary["frame_ms_first_decile_p50"] = percentile(slice(frame_ms, 0, decile), 0.5);
  summary["frame_ms_last_decile_p50"] = percentile(slice(frame_ms, frame_ms.size() - decile, frame_ms.size()), 0.5);
  summary["global_solve_ms"] = {{"total", st.total_solve_ms}, {"max", st.max_solve_ms}};
  summary["numerical_recoveries"] = builder.numerical_recoveries();
  if (cfg.faults.nan_observation_fraction > 0 || cfg.local.filter_options.inject_update_failure_every > 0)
    summary["faults_injected"] = {{"nan_observations", nan_observations_injected},
                                  {"update_failure_every", cfg.local.filter_options.inject_update_failure_every}};
  // How the odometry edges had to be weighted (global/mapper/edge_information.hpp): a feature block
  // without information, a 7×7 that needed jitter, or the configured fallback sigmas.
  summary["odometry_weighting"] = {{"marginalisation_degenerate", st.marginalisation_degenerate},
                                   {"jitter", st.odometry_jitter},
                                   {"fallbacks", st.odometry_fallbacks}};
  summary["null_directions_dropped"] = builder.null_directions_dropped();
  summary["handoff_failures"] = builder.handoff_failures();
  summary["mode"] = o.single_map ? "single_map" : "submaps";
  summary["deterministic"] = o.deterministic;
  summary["loop_closure"] = !o.no_loop_closure;
  // The joining problem (global/mapper/submap_joiner.hpp): solved after accepted loops and once at the
  // end; the figures of the last solve are the final one's. A failed solve is an event: counted,
  // logged, and the pose graph's answer is used.
  const SubmapJoinerStats& js = worker.joiner().stats();
  const JoiningResult& jr = joined.solve;
  summary["joining"] = {{"runs", js.runs},
                        {"failures", js.failures},
                        {"ms_total", js.total_ms},
                        {"ms_max", js.max_ms},
                        {"status", js.runs > 0 ? to_string(jr.status) : "not run"},
                        {"used_for_outputs", use_joined},
                        {"initial_cost", jr.initial_cost},
                        {"final_cost", jr.final_cost},
                        {"iterations", jr.iterations},
                        {"landmarks", static_cast<long>(joined.landmarks.size())},
                        {"split_landmarks", joined.split_landmarks},
                        {"submaps_with_end_pose", jr.submaps_with_end_pose},
                        {"submaps_marginalised", jr.submaps_marginalised},
                        {"skipped_submaps", static_cast<long>(jr.skipped_submap_ids.size())}};
  nlohmann::json chi2 = nlohmann::json::array();
  for (const auto& [id, c] : jr.submap_chi2)
    chi2.push_back({{"submap", id}, {"chi2", c}, {"rows", joined.submap_rows.count(id) ? joined.submap_rows.at(id) : 0}});
  summary["joining"]["submap_chi2"] = chi2;  // per submap at the final solution, beside its R's rows
  if (!gt.empty() && frames > 0) {
    // Only the part of the truth the run covered (--max-frames), so the path length is ours.
    const double t_end = (video ? last_timestamp_s : data.groundtruth[static_cast<size_t>(frames - 1)].timestamp_s) + 1e-6;
    Trajectory covered;
    for (const StampedPose& p : gt)
      if (p.timestamp_s <= t_end) covered.push_back(p);
    summary["ate"] = metrics_to_json(evaluate_trajectory(covered, est, {}));
    summary["ate_open_loop"] = metrics_to_json(evaluate_trajectory(covered, open_loop, {}));
    // The pose graph's trajectory (equal to `ate` unless outputs_from_joining), and the joined one.
    summary["ate_pose_graph"] = metrics_to_json(evaluate_trajectory(covered, pose_graph, {}));
    if (joined.usable) summary["ate_joined"] = metrics_to_json(evaluate_trajectory(covered, joined_trajectory, {}));
  }
  write_plots(out, est.empty() ? Trajectory() : gt, est, open_loop, base_positions, loop_segments, frame_ms);
  const double wall_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  summary["fps"] = wall_s > 0 ? frames / wall_s : 0.0;
  summary["wall_s"] = wall_s;
  write_file_atomically(out + "/summary.json", summary.dump(2) + "\n");
  std::printf("run: %ld frames (%ld tracked), %zu submaps, %ld loops closed, %.1f frames/s", frames, tracked,
              submap_frames_list.size(), st.loops_closed, summary["fps"].get<double>());
  if (summary.contains("ate"))
    std::printf(", ATE %.3f m (%.2f %% of the path; pose graph %.3f m, open loop %.3f m)",
                summary["ate"]["ate_rmse"].get<double>(), summary["ate"]["ate_percent_of_path"].get<double>(),
                summary["ate_pose_graph"]["ate_rmse"].get<double>(), summary["ate_open_loop"]["ate_rmse"].get<double>());
  std::printf("\n");
  return 0;
}

}  // namespace

int run_slam(const RunOptions& o) {
  bool summary_written = false;
  try {
    return run_slam_outputs(o, &summary_written);
  } catch (const InputError& e) {
    // The run stopped early: summary.json already says "completed": false; add why, if the
    // disk still takes it (an injected or real write failure may refuse this too).
    if (summary_written) {
      try {
        const nlohmann::json summary = {{"completed", false}, {"input", o.input_dir}, {"error", e.what()}};
        write_file_atomically(o.out_dir + "/summary.json", summary.dump(2) + "\n");
      } catch (const InputError&) {
      }
    }
    throw;
  }
}

}  // namespace srslam
