#pragma once
// The layers of one run: the submap builder, the store of closed submaps (OUT/submaps, written
// as they close), the global layer beside them, and the outputs they make at the end. `srslam
// run` drives it frame by frame (an observation dataset through builder(), a video through
// track_image()), and so does srslam::System, which is this behind its pimpl.
#include <Eigen/Core>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "apps/pipeline/frame_times.hpp"
#include "apps/pipeline/global_worker.hpp"
#include "apps/pipeline/pipeline_config.hpp"
#include "apps/pipeline/run_outputs.hpp"
#include "apps/pipeline/video_run_loop.hpp"
#include "apps/pipeline/video_tracker.hpp"
#include "common/camera.hpp"
#include "common/se3.hpp"
#include "common/trajectory_io.hpp"
#include "local/submap/submap_builder.hpp"

namespace srslam {

struct TrackingSessionOptions {
  std::string out_dir;        // closed submaps go to OUT/submaps as they close; empty: kept in memory
  bool deterministic = false; // the global layer inline, at each close
  bool single_map = false;    // for summary.json's "mode"
  bool loop_closure = true;   // for summary.json's "loop_closure"
  SE3 T_W_B0;                 // the outputs' world frame: the first base in it
  VideoTrackerView view;      // annotated frames of a video (none by default)
};

// What the per-frame loop of a run leaves for the outputs.
struct SessionFrames {
  long frames = 0;              // run (a video's: those that decoded)
  long tracked = 0;             // a video's; an observation dataset's is the builder's
  double last_timestamp_s = 0;  // the last frame's
  long nan_observations_injected = 0;
  std::vector<FrameTime> frame_times;  // one per frame
};

// What the outputs are judged against; empty: nothing.
struct RunEvaluation {
  Trajectory gt;
  std::map<long, Eigen::Vector3d> landmarks_world;  // an observation dataset's points, by id
};

// The one line `srslam run` prints at the end, from a completed summary.json.
std::string run_line(const nlohmann::json& summary);

class TrackingSession {
 public:
  TrackingSession(const CameraIntrinsics& calibration, const PipelineConfig& config,
                  const TrackingSessionOptions& options);
  ~TrackingSession();
  TrackingSession(const TrackingSession&) = delete;
  TrackingSession& operator=(const TrackingSession&) = delete;

  // Continues the interrupted run whose records are in OUT/submaps: the builder goes on after
  // the last, and they are replayed into the global layer. Call before any frame. Returns the
  // first frame still to run and sets summary["resumed_from_frame"].
  long resume_from_disk(nlohmann::json* summary);

  // One 8-bit grey frame of the calibration's size, through the video front end.
  VideoTrackerFrame track_image(long index, double timestamp_s, const cv::Mat& gray);
  // The first frame a video still needs (after a resume, the one after the last record).
  long first_image_frame();

  // An observation dataset's frames go through the builder directly; what it closes goes to store().
  SubmapBuilder& builder() { return builder_; }
  const SubmapBuilder& builder() const { return builder_; }
  void store(std::vector<Submap> closed);

  // The run stopped by a signal: the open submap is dropped (a resume redoes it) and the global
  // layer drains its queue; no output is written from it.
  void stop();
  // Closes the open submap and runs the global layer's final solve. Idempotent.
  void finish();
  bool finished() const { return finished_; }

  // Every output but run.json into `out_dir` (after finish()): the trajectories, map.ply,
  // frame_times.csv, the plots and the counters and figures in *summary, which is written as
  // OUT/summary.json with "completed": true.
  void write_outputs(const std::string& out_dir, const SessionFrames& frames, const RunEvaluation& evaluation,
                     std::chrono::steady_clock::time_point t_start, nlohmann::json* summary) const;

  // A video's frame counters and the per-frame loop's record so far.
  VideoLoopResult video_result() const;
  SessionFrames image_frames() const;

  // Live views, for the tracker's thread (the global layer may be solving beside it).
  // The camera in the world of the outputs, given its pose in a submap's base: the base placed
  // by the global layer's latest answer, or by the odometry chain from the last placed one.
  // Empty when the submap has no place in the world (it started afresh after a lost track and
  // no loop has placed it yet).
  std::optional<SE3> world_pose(long submap, const SE3& T_B_C) const;
  // Every frame so far (after finish(): trajectory.txt's), the map's points in the world, and
  // the loops accepted so far (old → new submap id).
  Trajectory trajectory() const;
  std::vector<Eigen::Vector3d> map_points() const;
  std::vector<std::pair<long, long>> loops() const;
  long submaps_closed() const { return static_cast<long>(records_.ends.size()); }

 private:
  // The outputs' and the live views' part of a closed record.
  void remember(const Submap& s);
  std::map<long, Sim3> live_bases() const;
  // Submap `id`'s base in the first base's frame: where `placed` says, else chained by the end
  // poses from the nearest placed predecessor; empty when the chain is broken by a lost track.
  std::optional<Sim3> base_in_world_chain(long id, const std::function<std::optional<Sim3>(long)>& placed) const;
  VideoTracker& video();

  PinholeRadTanCamera camera_;
  PipelineConfig config_;
  TrackingSessionOptions options_;
  SubmapBuilder builder_;
  GlobalWorker worker_;
  std::unique_ptr<VideoTracker> video_;
  VideoResume resume_;
  ClosedSubmapRecords records_;
  std::map<long, size_t> index_of_;  // submap id → its index in records_.ends
  std::vector<Submap> kept_;  // the whole records when no out_dir holds them
  std::map<long, std::pair<long, Eigen::Vector3d>> features_;  // id → (submap, position in its base), newest
  SubmapFrames open_frames_;  // the open submap's frames so far
  bool finished_ = false;
  bool stopped_ = false;
  std::optional<RunTrajectories> final_;  // after finish()
};

}  // namespace srslam
