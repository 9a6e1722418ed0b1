#pragma once
// One video frame at a time through the video front end and the submap builder: the per-frame
// step that `srslam run` on a video and srslam::System::track share. Frames arrive in order;
// the closed submaps go to `store`, whose time counts as the frame's inline global work.
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "apps/pipeline/frame_times.hpp"
#include "apps/pipeline/video_run_loop.hpp"
#include "common/se3.hpp"
#include "local/frontend/video_front_end.hpp"

namespace srslam {

class AnnotatedVideoFile;
class LiveWindow;

// What one frame gave.
struct VideoTrackerFrame {
  long frame = 0;
  bool tracked = false;  // the filter updated with enough matched features
  long submap = 0;       // the submap the frame went to
  SE3 T_B_C;             // the camera in that submap's base after the frame
  std::vector<long> closed_ids;  // the submaps this frame closed (their records went to the store)
};

// Annotated output of the frames (apps/pipeline/viz_sinks.hpp); the size and rate of the video
// file written with --viz.
struct VideoTrackerView {
  VideoViewOptions view;
  cv::Size image_size;
  double fps = 30;
};

class VideoTracker {
 public:
  using Store = std::function<void(std::vector<Submap>)>;
  // `builder` is started at the first frame given to track(), unless `resume` says where an
  // interrupted run goes on (then the builder was resumed from resume.done.back()).
  VideoTracker(const PinholeRadTanCamera& camera, SubmapBuilder& builder, const VideoFrontEndOptions& options,
               const MapManagementOptions& map_options, Store store, const VideoTrackerView& view = {},
               const VideoResume& resume = {});
  ~VideoTracker();
  VideoTracker(const VideoTracker&) = delete;
  VideoTracker& operator=(const VideoTracker&) = delete;

  // The first frame index still to track: 0, or the one after a resumed run's last record.
  long first_frame() const { return first_frame_; }
  // One 8-bit grey frame of the calibration's size; `index` counts from the video's first frame.
  VideoTrackerFrame track(long index, double timestamp_s, const cv::Mat& gray);
  // Closes the open submap (the end of the run) and flushes the annotated video.
  void finish();
  // The annotated video only: a run stopped by a signal leaves the open submap unclosed.
  void finish_view();

  // The counters so far (frames_tracked included, with lost submaps' frames taken out).
  VideoLoopResult result() const;
  const std::vector<FrameTime>& frame_times() const { return frame_times_; }

 private:
  void keep(std::vector<Submap> closed);
  bool drawing() const;

  SubmapBuilder& builder_;
  VideoFrontEndOptions options_;
  VideoFrontEnd front_;
  Store store_;
  std::unique_ptr<AnnotatedVideoFile> annotated_;
  std::unique_ptr<LiveWindow> window_;
  long first_frame_ = 0;
  bool started_ = false;
  bool finished_ = false;
  std::vector<bool> tracked_;  // per frame index: counted as tracked
  long tracked_before_ = 0;    // a resumed run's count at its last record
  double global_ms_ = 0;       // the store's time in the current frame
  VideoLoopResult counters_;
  std::vector<FrameTime> frame_times_;
};

}  // namespace srslam
