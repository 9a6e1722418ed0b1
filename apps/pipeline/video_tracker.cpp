#include "apps/pipeline/video_tracker.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "apps/pipeline/frame_annotation.hpp"
#include "apps/pipeline/viz_sinks.hpp"

namespace srslam {

using Clock = std::chrono::steady_clock;

VideoTracker::VideoTracker(const PinholeRadTanCamera& camera, SubmapBuilder& builder,
                           const VideoFrontEndOptions& options, const MapManagementOptions& map_options, Store store,
                           const VideoTrackerView& view, const VideoResume& resume)
    : builder_(builder), options_(options), front_(camera, options, map_options), store_(std::move(store)) {
  if (!view.view.annotated_video_path.empty())
    annotated_ = std::make_unique<AnnotatedVideoFile>(view.view.annotated_video_path, view.image_size, view.fps);
  if (view.view.live_window) {
    if (display_available())
      window_ = std::make_unique<LiveWindow>("srslam");
    else
      std::fprintf(stderr, "srslam: warning: --live: no display (DISPLAY and WAYLAND_DISPLAY unset); running without a window\n");
  }
  // The search traces are kept only while something draws them.
  front_.set_record_searches(drawing());
  front_.resume_after(resume.done);
  first_frame_ = resume.done.empty() ? 0 : resume.done.back().last_frame + 1;
  // The frames before first_frame were tracked by the interrupted run: its count is the
  // builder's at the last close.
  tracked_.assign(static_cast<size_t>(first_frame_), false);
  tracked_before_ = resume.done.empty() ? 0 : resume.done.back().run_counters.frames_tracked;
  started_ = !resume.done.empty();
  counters_.frames = first_frame_;
}

VideoTracker::~VideoTracker() = default;

bool VideoTracker::drawing() const { return annotated_ || (window_ && window_->open()); }

void VideoTracker::keep(std::vector<Submap> closed) {
  if (closed.empty()) return;
  const auto g0 = Clock::now();
  // The frames of a submap that ended as lost do not count as tracked.
  for (const Submap& s : closed)
    if (s.closed_by_lost_track)
      for (long f = std::max(0L, s.first_frame); f <= s.last_frame && f < static_cast<long>(tracked_.size()); ++f)
        tracked_[static_cast<size_t>(f)] = false;
  store_(std::move(closed));
  global_ms_ += std::chrono::duration<double, std::milli>(Clock::now() - g0).count();
}

VideoTrackerFrame VideoTracker::track(long index, double timestamp_s, const cv::Mat& gray) {
  const auto t0 = Clock::now();
  global_ms_ = 0;
  if (!started_) builder_.start(index, timestamp_s, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), {});
  started_ = true;
  VideoFrameResult r = front_.process(builder_, index, timestamp_s, gray);
  VideoTrackerFrame out;
  out.frame = index;
  out.tracked = r.report.tracker.tracked;
  out.submap = submap_of_frame(index, r.closed, builder_.current_submap_id());
  for (const Submap& s : r.closed) out.closed_ids.push_back(s.id);
  // The pose in the submap the frame went to: a frame that closed a submap is its last, whose
  // pose there is the hand-off (the next base), and the builder already stands in the next.
  out.T_B_C = builder_.current_pose_base();
  for (const Submap& s : r.closed)
    if (s.id == out.submap && !s.frame_poses_base.empty()) out.T_B_C = s.frame_poses_base.back();
  // Indexed by frame: a resumed tracker's vector starts with the frames done before.
  if (static_cast<long>(tracked_.size()) <= index) tracked_.resize(static_cast<size_t>(index) + 1, false);
  tracked_[static_cast<size_t>(index)] = out.tracked;
  counters_.frames_updated += r.report.tracker.tracked;
  counters_.gated_out += r.report.tracker.gated_out;
  counters_.ransac_rejected += r.report.tracker.ransac_rejected;
  counters_.rescued += r.report.tracker.rescued;
  counters_.hypotheses += r.report.tracker.hypotheses;
  counters_.hypothesis_failures += r.report.tracker.hypothesis_failures;
  VideoFrameStats& t = counters_.totals;
  t.predicted_in_image += r.stats.predicted_in_image;
  t.searched += r.stats.searched;
  t.found += r.stats.found;
  t.warp_refused += r.stats.warp_refused;
  t.warp_unavailable += r.stats.warp_unavailable;
  t.detected += r.stats.detected;
  if (drawing()) {
    FrameOverlay overlay;
    overlay.frame = index;
    overlay.submap_id = builder_.current_submap_id();
    overlay.tracked = out.tracked;
    overlay.ellipse_sigmas = options_.search.n_sigma;
    overlay.searches = std::move(r.searches);
    const cv::Mat drawn = draw_frame_overlay(gray, overlay);
    if (annotated_) annotated_->write(drawn);
    if (window_) window_->show(drawn);
    if (!drawing()) front_.set_record_searches(false);  // the window was closed
  }
  const long visible = static_cast<long>(r.report.tracker.matches.attempted.size());
  keep(std::move(r.closed));
  ++counters_.frames;
  counters_.last_timestamp_s = timestamp_s;
  FrameTime ft;
  ft.frame = index;
  ft.ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  ft.state_size = builder_.state_dim();
  ft.visible_features = visible;
  ft.submap = out.submap;
  ft.global_ms = global_ms_;
  frame_times_.push_back(ft);
  return out;
}

void VideoTracker::finish() {
  if (finished_) return;
  finished_ = true;
  if (started_) {
    builder_.finish();
    std::vector<Submap> last = builder_.take_closed();
    front_.describe_closed(&last);
    keep(std::move(last));
  }
  finish_view();
}

void VideoTracker::finish_view() {
  if (annotated_) annotated_->finish();
  annotated_.reset();
}

VideoLoopResult VideoTracker::result() const {
  VideoLoopResult out = counters_;
  out.frames_tracked = tracked_before_;
  for (size_t f = static_cast<size_t>(first_frame_); f < tracked_.size(); ++f) out.frames_tracked += tracked_[f];
  return out;
}

}  // namespace srslam
