#include "apps/pipeline/run_pipeline.hpp"

#include <omp.h>

#include <csignal>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "apps/pipeline/global_worker.hpp"
#include "apps/pipeline/pipeline_config.hpp"
#include "apps/pipeline/progress_bar.hpp"
#include "apps/pipeline/run_inputs.hpp"
#include "apps/pipeline/run_manifest.hpp"
#include "apps/pipeline/run_outputs.hpp"
#include "apps/pipeline/stop_request.hpp"
#include "apps/pipeline/submap_consistency_report.hpp"
#include "apps/pipeline/video_run_loop.hpp"
#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "common/splitmix64.hpp"
#include "common/submap_io.hpp"
#include "datasets/dataset.hpp"
#include "datasets/frame_faults.hpp"
#include "global/graph/trajectory_assembly.hpp"

namespace srslam {

namespace {

using Clock = std::chrono::steady_clock;

// Whether the fault injection hits this observation: a hash of (frame, id), so a resumed or
// repeated run injects the same faults.
bool injected_fault(long frame, long id, double fraction) {
  if (!(fraction > 0)) return false;
  const uint64_t z =
      splitmix64_finalise(static_cast<uint64_t>(frame) * kSplitMix64Gamma + static_cast<uint64_t>(id));
  return static_cast<double>(z >> 11) * 0x1.0p-53 < fraction;
}


// The filter's OpenMP regions are small: one thread for them, the other core for the global
// layer. Results do not depend on it (tested), and --deterministic fixes it anyway.
void fix_thread_counts(PipelineConfig* cfg) {
  omp_set_num_threads(1);
  cfg->global.pose_graph.threads = 1;
  cfg->joining.solver.threads = 1;
}

// OUT, OUT/submaps, the run's manifest and a first summary.json that says "completed": false
// until the end, so that a run that dies says so.
nlohmann::json start_outputs(const RunOptions& o, const RunInputs& in, bool* summary_written) {
  const std::string& out = o.out_dir;
  const nlohmann::json fingerprint = input_fingerprint(o.input_dir, in.data.calibration);
  if (o.resume) check_resumed_input(out, fingerprint);
  ensure_directory(out);
  ensure_directory(out + "/submaps");
  if (!o.resume) write_run_manifest(o, fingerprint);
  nlohmann::json summary;
  summary["completed"] = false;
  summary["input"] = o.input_dir;
  write_file_atomically(out + "/summary.json", summary.dump(2) + "\n");
  *summary_written = true;
  return summary;
}

// The frames of an observation dataset to run (--max-frames); for a video, what the container
// announces, for the progress bar (the count is the loop's).
long frames_to_run(const RunOptions& o, const RunInputs& in) {
  long frames = o.max_frames > 0 ? std::min<long>(o.max_frames, static_cast<long>(in.data.groundtruth.size()))
                                 : static_cast<long>(in.data.groundtruth.size());
  if (in.video) {
    const long n = in.vin.source->info().frame_count;
    frames = o.max_frames > 0 && (n < 0 || o.max_frames < n) ? o.max_frames : std::max(0L, n);
  }
  return frames;
}

// Where a closed submap goes: the outputs' records and the global layer. `store` writes it to
// OUT/submaps first; a resumed run `take`s the ones already there.
class SubmapSink {
 public:
  SubmapSink(std::string dir, GlobalWorker* worker) : dir_(std::move(dir)), worker_(worker) {}

  void take(Submap s) {
    records_.frames.push_back(submap_frames(s));
    Submap light;
    light.id = s.id;
    light.previous_id = s.previous_id;
    light.end_pose_base = s.end_pose_base;
    records_.ends.push_back(light);
    worker_->submit(std::move(s));
  }

  void store(std::vector<Submap> closed) {
    for (Submap& s : closed) {
      write_submap(dir_ + "/" + submap_file_name(s.id), s);
      take(std::move(s));
    }
  }

  const ClosedSubmapRecords& records() const { return records_; }

 private:
  std::string dir_;
  GlobalWorker* worker_;
  ClosedSubmapRecords records_;
};

// The builder continues after the last submap on disk, and the ones there are replayed.
// Returns the first frame still to process.
// A video's front end also needs each record's appearance and the last one's front_end (`video`).
long resume_from_disk(const std::string& submap_dir, SubmapBuilder* builder, SubmapSink* sink,
                      nlohmann::json* summary, VideoResume* video) {
  long first_frame = 0;
  std::vector<Submap> done = read_closed_submaps(submap_dir);
  if (!done.empty()) {
    first_frame = done.back().last_frame + 1;
    builder->resume_after(done.back());
    for (Submap& s : done) {
      Submap light;
      light.id = s.id;
      light.last_frame = s.last_frame;
      light.appearance = s.appearance;
      light.front_end = s.front_end;
      light.run_counters = s.run_counters;
      video->done.push_back(std::move(light));
      sink->take(std::move(s));
    }
  }
  (*summary)["resumed_from_frame"] = first_frame;
  return first_frame;
}

// What the per-frame loop of either input leaves for the outputs.
struct FrameLoop {
  long frames = 0;                 // run (a video's: those that decoded)
  long tracked = 0;                // a video's; an observation dataset's is the builder's
  double last_timestamp_s = 0;     // a video's
  long nan_observations_injected = 0;
  std::vector<FrameTime> frame_times;  // one per frame
};

FrameLoop run_video_input(const RunOptions& o, RunInputs& in, const PinholeRadTanCamera& camera,
                          SubmapBuilder& builder, SubmapSink& sink, ProgressBar& progress, const VideoResume& resume,
                          nlohmann::json* summary) {
  FrameLoop r;
  const VideoLoopResult v =
      run_video_frames(in.vin, camera, builder, in.cfg.video, in.cfg.local.tracker.map, o.max_frames,
                       [&sink](std::vector<Submap> closed) { sink.store(std::move(closed)); }, progress,
                       &r.frame_times, {o.viz_path, o.live}, resume);
  r.frames = v.frames;
  r.tracked = v.frames_tracked;
  r.last_timestamp_s = v.last_timestamp_s;
  (*summary)["front_end"] = video_loop_json(v);
  // A video cut short (docs/reliability.md): the run goes on with the frames that decode,
  // and says so on stderr and in the summary.
  (*summary)["truncated"] = v.truncated;
  if (v.truncated)
    std::fprintf(stderr, "srslam: warning: %s: the video stops decoding after %ld of the %ld frames its container announces (truncated); the run used those %ld\n",
                 o.input_dir.c_str(), v.frames, in.vin.source->info().frame_count, v.frames);
  if (!in.frame_faults.empty()) {
    nlohmann::json injected = nlohmann::json::array();
    for (const FrameFault& f : in.frame_faults)
      injected.push_back({{"kind", to_string(f.kind)}, {"first", f.first}, {"count", f.count}});
    (*summary)["frame_faults"] = injected;
  }
  return r;
}

// Frames [first_frame, frames) of an observation dataset through the builder.
FrameLoop run_observation_frames(const RunInputs& in, const WorldStart& ws, long first_frame, long frames,
                                 SubmapBuilder& builder, SubmapSink& sink, ProgressBar& progress) {
  const Dataset& data = in.data;
  FrameLoop r;
  r.frames = frames;
  std::set<long> known_ids;
  for (const KnownPoint& k : ws.known_in_base) known_ids.insert(k.id);
  if (frames > 0 && first_frame == 0)
    builder.start(0, data.groundtruth[0].timestamp_s, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                  ws.known_in_base);
  for (long f = first_frame; f < frames && !stop_requested(); ++f) {
    const auto t0 = Clock::now();
    const auto [lo, hi] = data.observations_of_frame(f);
    FrameObservations seen;
    std::vector<FeatureCandidate> candidates;
    for (size_t i = lo; i < hi; ++i) {
      const Observation& ob = data.observations[i];
      Eigen::Vector2d uv = ob.uv;
      if (injected_fault(f, ob.landmark_id, in.cfg.faults.nan_observation_fraction)) {
        uv.setConstant(std::nan(""));
        ++r.nan_observations_injected;
      }
      seen[ob.landmark_id] = uv;
      if (!known_ids.count(ob.landmark_id)) candidates.push_back({ob.landmark_id, uv});
    }
    const BuilderFrameReport report =
        builder.process(f, data.groundtruth[static_cast<size_t>(f)].timestamp_s, seen, candidates);
    FrameTime ft;
    ft.frame = f;
    ft.state_size = builder.state_dim();
    ft.visible_features = static_cast<long>(report.tracker.matches.attempted.size());
    std::vector<Submap> closed = report.closed ? builder.take_closed() : std::vector<Submap>{};
    ft.submap = submap_of_frame(f, closed, builder.current_submap_id());
    if (!closed.empty()) {
      const auto g0 = Clock::now();
      sink.store(std::move(closed));
      ft.global_ms = std::chrono::duration<double, std::milli>(Clock::now() - g0).count();
    }
    ft.ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    r.frame_times.push_back(ft);
    progress.update(f + 1, "submap " + std::to_string(builder.current_submap_id()));
  }
  return r;
}

// summary.json's counters of the local and global layers, and the settings they ran with.
void add_layer_counters(const RunOptions& o, const PipelineConfig& cfg, const FrameLoop& run,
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
  s["loop_closure"] = !o.no_loop_closure;
}

// The closing summary.json ("completed": true) and the run's line on stdout.
void finish_summary(const std::string& out, const FrameLoop& run, size_t submaps, long loops_closed,
                    Clock::time_point t_start, nlohmann::json* summary) {
  nlohmann::json& s = *summary;
  const double wall_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  s["fps"] = wall_s > 0 ? run.frames / wall_s : 0.0;
  s["wall_s"] = wall_s;
  write_file_atomically(out + "/summary.json", s.dump(2) + "\n");
  std::printf("run: %ld frames (%ld tracked), %zu submaps, %ld loops closed, %.1f frames/s", run.frames, run.tracked,
              submaps, loops_closed, s["fps"].get<double>());
  if (s.contains("ate"))
    std::printf(", ATE %.3f m (%.2f %% of the path; pose graph %.3f m, open loop %.3f m)",
                s["ate"]["ate_rmse"].get<double>(), s["ate"]["ate_percent_of_path"].get<double>(),
                s["ate_pose_graph"]["ate_rmse"].get<double>(), s["ate_open_loop"]["ate_rmse"].get<double>());
  std::printf("\n");
}

// summary.json's submap_consistency and its plot: every record in OUT/submaps (a resumed run's
// included) against the ground truth, with the dataset's landmarks when it has them.
void add_submap_consistency(const std::string& out, const RunInputs& in, nlohmann::json* summary) {
  std::vector<Submap> records;
  for (const std::string& f : list_submap_files(out + "/submaps")) records.push_back(read_submap(f));
  std::map<long, Eigen::Vector3d> points_world;
  for (const Landmark& l : in.data.landmarks) points_world[l.id] = l.position;
  const nlohmann::json c = submap_consistency_json(records, in.gt, points_world);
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

// Everything written once the global layer has finished. The joining problem
// (global/mapper/submap_joiner.hpp) is solved once at the end (and after accepted loops with
// joining.after_loops); a failed solve is an event (counted, logged) and the pose graph's
// answer is used. The joined answer measures worse than the pose graph's on the regression
// loops (docs/findings.md), so it goes beside the outputs unless output.from_joining is set.
void write_run_outputs(const RunOptions& o, const RunInputs& in, const WorldStart& ws, const SubmapBuilder& builder,
                       const GlobalWorker& worker, const GlobalMapper& mapper, const ClosedSubmapRecords& submaps,
                       const FrameLoop& run, Clock::time_point t_start, nlohmann::json* summary) {
  const JoinedMap& joined = worker.joiner().last();
  const RunTrajectories tr =
      assemble_run_trajectories(mapper, joined, in.cfg.outputs_from_joining, submaps, ws.T_W_B0);
  write_trajectory_files(o.out_dir, tr);
  const std::vector<Eigen::Vector3d> base_positions = write_run_map(o.out_dir, mapper, joined, tr, ws.T_W_B0);
  const LoopEdgeOutputs loops = loop_edge_outputs(mapper, tr.bases, ws.T_W_B0);

  const GlobalMapperStats& st = mapper.stats();
  nlohmann::json& s = *summary;
  s["completed"] = true;
  s["frames"] = run.frames;
  s["frames_tracked"] = run.tracked;
  s["submaps"] = static_cast<long>(submaps.frames.size());
  s["loops_closed"] = st.loops_closed;
  s["loop_candidates_rejected"] = st.loop_candidates_rejected;
  s["loop_edges"] = loops.edges;
  add_frame_times(frame_ms(run.frame_times), summary);
  write_frame_times_csv(o.out_dir + "/frame_times.csv", run.frame_times);
  add_layer_counters(o, in.cfg, run, builder, st, summary);
  s["joining"] = joining_json(worker.joiner().stats(), joined, tr.use_joined);
  if (!in.gt.empty() && run.frames > 0) {
    const double t_end =
        (in.video ? run.last_timestamp_s : in.data.groundtruth[static_cast<size_t>(run.frames - 1)].timestamp_s) + 1e-6;
    add_trajectory_errors(in.gt, t_end, tr, summary);
  }
  write_plots(o.out_dir, tr.estimate.empty() ? Trajectory() : in.gt, tr.estimate, tr.open_loop, base_positions,
              loops.segments, frame_ms(run.frame_times));
  if (!in.gt.empty()) add_submap_consistency(o.out_dir, in, summary);
  finish_summary(o.out_dir, run, submaps.frames.size(), st.loops_closed, t_start, summary);
}

// The run itself; `*summary_written` is set once OUT/summary.json exists (with "completed":
// false), so that run_slam can say there why the run stopped.
int run_slam_outputs(const RunOptions& o, bool* summary_written) {
  const auto t_start = Clock::now();
  RunInputs in = open_run_inputs(o);
  fix_thread_counts(&in.cfg);
  nlohmann::json summary = start_outputs(o, in, summary_written);
  const long frames = frames_to_run(o, in);
  const PinholeRadTanCamera camera(in.data.calibration);
  const WorldStart ws = world_start(in.data);

  SubmapBuilder builder(camera, in.cfg.local);
  GlobalWorker worker(in.cfg.global, in.cfg.joining, in.cfg.join_after_loops, o.deterministic);
  SubmapSink sink(o.out_dir + "/submaps", &worker);
  VideoResume resume;
  const long first_frame =
      o.resume ? resume_from_disk(o.out_dir + "/submaps", &builder, &sink, &summary, &resume) : 0;
  ProgressBar progress(frames, o.progress && stderr_is_terminal());
  FrameLoop run = in.video ? run_video_input(o, in, camera, builder, sink, progress, resume, &summary)
                           : run_observation_frames(in, ws, first_frame, frames, builder, sink, progress);
  if (const int signal = stop_requested()) {
    progress.finish();
    worker.finish();  // the submaps on disk are the run so far; the global layer is replayed on resume
    const std::string name = signal == SIGINT ? "SIGINT" : signal == SIGTERM ? "SIGTERM" : std::to_string(signal);
    summary["interrupted"] = name;
    summary["frames"] = run.frames;
    write_file_atomically(o.out_dir + "/summary.json", summary.dump(2) + "\n");
    throw RunInterrupted(o.out_dir + ": stopped by " + name + " after " + std::to_string(run.frames) +
                             " frames; the closed submaps are kept: srslam run --resume " + o.out_dir + " goes on",
                         signal);
  }
  builder.finish();
  sink.store(builder.take_closed());
  if (!in.video) run.tracked = builder.frames_tracked();  // a resumed run's count includes the replayed submaps
  progress.finish();
  const GlobalMapper& mapper = worker.finish();
  write_run_outputs(o, in, ws, builder, worker, mapper, sink.records(), run, t_start, &summary);
  return 0;
}

}  // namespace

int run_slam(const RunOptions& o) {
  const StopOnSignals stop_on_signals;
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
