#pragma once
// A video or an image sequence as `srslam run` reads it: the source opened with its calibration
// and ground truth, and the front end's counters (the per-frame step is video_tracker.hpp).
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/submap.hpp"
#include "common/trajectory_io.hpp"
#include "datasets/frame_source.hpp"
#include "local/frontend/video_front_end.hpp"

namespace srslam {

// True when PATH is an on-disk dataset of observations (docs/architecture.md, "Dataset of observations")
// rather than something a frame source reads.
bool is_observation_dataset(const std::string& path);

struct VideoInput {
  std::unique_ptr<FrameSource> source;
  CameraIntrinsics calibration;
  Trajectory groundtruth;  // the layout's own (TUM, EuRoC, rendered), empty when it has none
};

// Opens PATH as a frame source. The calibration is `calib_path` when given, else the layout's
// own, else calib.yaml beside a video file; a calibration whose size differs from the frames is an error (InputError naming both),
// or scaled to them with `rescale_calib` (--rescale-calib).
VideoInput open_video_input(const std::string& path, const std::string& calib_path, double fps,
                            bool rescale_calib = false);

// Where the annotated frames go (apps/pipeline/viz_sinks.hpp): `--viz FILE.mp4`, `--live`.
struct VideoViewOptions {
  std::string annotated_video_path;  // empty: none
  bool live_window = false;          // shown only when a display exists (warned otherwise)
};

struct VideoLoopResult {
  long frames = 0;
  // Frames the filter updated with at least min_matched_for_tracked features, in a submap that
  // did not end as lost.
  long frames_tracked = 0;
  long frames_updated = 0;  // the same without the lost-submap condition
  double last_timestamp_s = 0;
  bool truncated = false;  // the video stopped decoding before its announced end
  VideoFrameStats totals;  // summed over the frames
  long ransac_rejected = 0, rescued = 0, gated_out = 0, hypotheses = 0, hypothesis_failures = 0;
};

// The front end's counters for summary.json (`front_end`).
nlohmann::json video_loop_json(const VideoLoopResult& result);

// Where a resumed run goes on (srslam run --resume): the submaps it closed, in order (their
// appearance and front_end are what the front end reads), with the builder already resumed
// after the last one; the frames up to its last_frame are decoded and skipped.
struct VideoResume {
  std::vector<Submap> done;
};

}  // namespace srslam
