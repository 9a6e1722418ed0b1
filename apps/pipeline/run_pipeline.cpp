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

#include "apps/pipeline/frame_prefetcher.hpp"
#include "apps/pipeline/pipeline_config.hpp"
#include "apps/pipeline/progress_bar.hpp"
#include "apps/pipeline/run_inputs.hpp"
#include "apps/pipeline/run_manifest.hpp"
#include "apps/pipeline/run_outputs.hpp"
#include "apps/pipeline/stop_request.hpp"
#include "apps/pipeline/tracking_session.hpp"
#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "common/splitmix64.hpp"
#include "datasets/dataset.hpp"
#include "datasets/frame_faults.hpp"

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

// A video's frames through the session, decoded on their own thread.
SessionFrames run_video_input(const RunOptions& o, RunInputs& in, TrackingSession& session, ProgressBar& progress,
                              nlohmann::json* summary) {
  FramePrefetcher frames(*in.vin.source, o.max_frames);
  const long first_frame = session.first_image_frame();
  Frame f;
  while (!stop_requested() && frames.next(&f)) {
    if (f.index < first_frame) continue;  // decoded to get there, done before
    session.track_image(f.index, f.timestamp_s, f.gray);
    progress.update(f.index + 1, "submap " + std::to_string(session.builder().current_submap_id()));
  }
  VideoLoopResult v = session.video_result();
  v.truncated = in.vin.source->truncated();
  SessionFrames r = session.image_frames();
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
SessionFrames run_observation_frames(const RunInputs& in, const WorldStart& ws, long first_frame, long frames,
                                     TrackingSession& session, ProgressBar& progress) {
  const Dataset& data = in.data;
  SubmapBuilder& builder = session.builder();
  SessionFrames r;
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
      session.store(std::move(closed));
      ft.global_ms = std::chrono::duration<double, std::milli>(Clock::now() - g0).count();
    }
    ft.ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    r.frame_times.push_back(ft);
    progress.update(f + 1, "submap " + std::to_string(builder.current_submap_id()));
  }
  if (frames > 0) r.last_timestamp_s = data.groundtruth[static_cast<size_t>(frames - 1)].timestamp_s;
  return r;
}

// The run itself; `*summary_written` is set once OUT/summary.json exists (with "completed":
// false), so that run_slam can say there why the run stopped.
int run_slam_outputs(const RunOptions& o, bool* summary_written) {
  const auto t_start = Clock::now();
  RunInputs in = open_run_inputs(o);
  fix_thread_counts(&in.cfg);
  nlohmann::json summary = start_outputs(o, in, summary_written);
  const long frames = frames_to_run(o, in);
  const WorldStart ws = world_start(in.data);
  TrackingSessionOptions so;
  so.out_dir = o.out_dir;
  so.deterministic = o.deterministic;
  so.single_map = o.single_map;
  so.loop_closure = !o.no_loop_closure;
  so.T_W_B0 = ws.T_W_B0;
  if (in.video) so.view = {{o.viz_path, o.live}, in.vin.source->info().image_size, in.vin.calibration.fps};
  TrackingSession session(in.data.calibration, in.cfg, so);
  const long first_frame = o.resume ? session.resume_from_disk(&summary) : 0;
  ProgressBar progress(frames, o.progress && stderr_is_terminal());
  SessionFrames run = in.video ? run_video_input(o, in, session, progress, &summary)
                               : run_observation_frames(in, ws, first_frame, frames, session, progress);
  if (const int signal = stop_requested()) {
    progress.finish();
    session.stop();
    const std::string name = signal == SIGINT ? "SIGINT" : signal == SIGTERM ? "SIGTERM" : std::to_string(signal);
    summary["interrupted"] = name;
    summary["frames"] = run.frames;
    write_file_atomically(o.out_dir + "/summary.json", summary.dump(2) + "\n");
    throw RunInterrupted(o.out_dir + ": stopped by " + name + " after " + std::to_string(run.frames) +
                             " frames; the closed submaps are kept: srslam run --resume " + o.out_dir + " goes on",
                         signal);
  }
  session.finish();
  if (in.video) {
    run = session.image_frames();  // with the last submap's close
  } else {
    run.tracked = session.builder().frames_tracked();  // a resumed run's count includes the replayed submaps
  }
  progress.finish();
  RunEvaluation eval;
  eval.gt = in.gt;
  for (const Landmark& l : in.data.landmarks) eval.landmarks_world[l.id] = l.position;
  session.write_outputs(o.out_dir, run, eval, t_start, &summary);
  std::printf("%s\n", run_line(summary).c_str());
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
