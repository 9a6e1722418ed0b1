#include "apps/pipeline/video_run_loop.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>

#include "apps/pipeline/frame_annotation.hpp"
#include "apps/pipeline/frame_prefetcher.hpp"
#include "apps/pipeline/stop_request.hpp"
#include "apps/pipeline/viz_sinks.hpp"
#include "common/calibration_io.hpp"
#include "common/error.hpp"
#include "datasets/layout_sources.hpp"

namespace srslam {

bool is_observation_dataset(const std::string& path) {
  return std::filesystem::is_regular_file(std::filesystem::path(path) / "observations.txt");
}

VideoInput open_video_input(const std::string& path, const std::string& calib_path, double fps, bool rescale_calib) {
  VideoInput in;
  FrameSourceOptions so;
  so.fps = fps;
  so.rescale_calibration = rescale_calib;
  in.source = open_frame_source(path, so);
  const SourceInfo& info = in.source->info();
  std::string from;
  if (!calib_path.empty()) {
    in.calibration = read_calibration(calib_path);
    from = calib_path;
  } else if (info.calibration) {
    in.calibration = *info.calibration;
    from = info.calibration_path;
  } else if (std::filesystem::is_regular_file(std::filesystem::path(path).parent_path() / "calib.yaml")) {
    // A video file given directly: the calibration beside it, as in a video folder.
    from = (std::filesystem::path(path).parent_path() / "calib.yaml").string();
    in.calibration = read_calibration(from);
  } else {
    throw InputError(path + ": no calibration in this layout or beside the file; give one with --calib FILE");
  }
  in.calibration = calibration_for_frames(in.calibration, from, info.image_size, path, rescale_calib);
  if (info.fps > 0) in.calibration.fps = info.fps;
  if (info.groundtruth_format == GroundTruthFormat::tum) in.groundtruth = read_tum_trajectory(info.groundtruth_path);
  if (info.groundtruth_format == GroundTruthFormat::euroc_csv)
    in.groundtruth = read_euroc_groundtruth(info.groundtruth_path);
  return in;
}

nlohmann::json video_loop_json(const VideoLoopResult& v) {
  const VideoFrameStats& t = v.totals;
  return {{"frames_updated", v.frames_updated},
          {"truncated", v.truncated},
          {"predicted_in_image", t.predicted_in_image},
          {"searched", t.searched},
          {"found", t.found},
          {"warp_refused", t.warp_refused},
          {"warp_unavailable", t.warp_unavailable},
          {"detected", t.detected},
          {"gated_out", v.gated_out},
          {"ransac_rejected", v.ransac_rejected},
          {"ransac_rescued", v.rescued},
          {"ransac_hypotheses", v.hypotheses},
          {"ransac_hypothesis_failures", v.hypothesis_failures}};
}

VideoLoopResult run_video_frames(VideoInput& in, const PinholeRadTanCamera& camera, SubmapBuilder& builder,
                                 const VideoFrontEndOptions& options, const MapManagementOptions& map_options,
                                 long max_frames, const std::function<void(std::vector<Submap>)>& store,
                                 ProgressBar& progress, std::vector<FrameTime>* frame_times, const VideoViewOptions& view,
                                 const VideoResume& resume) {
  using Clock = std::chrono::steady_clock;
  VideoLoopResult out;
  std::unique_ptr<AnnotatedVideoFile> annotated;
  if (!view.annotated_video_path.empty())
    annotated = std::make_unique<AnnotatedVideoFile>(view.annotated_video_path, in.source->info().image_size,
                                                     in.calibration.fps);
  std::unique_ptr<LiveWindow> window;
  if (view.live_window) {
    if (display_available())
      window = std::make_unique<LiveWindow>("srslam");
    else
      std::fprintf(stderr, "srslam: warning: --live: no display (DISPLAY and WAYLAND_DISPLAY unset); running without a window\n");
  }
  // The search traces are kept only while something draws them.
  const auto drawing = [&] { return annotated || (window && window->open()); };
  VideoFrontEndOptions front_options = options;
  front_options.record_searches = drawing();
  VideoFrontEnd front(camera, front_options, map_options);
  front.resume_after(resume.done);
  const long first_frame = resume.done.empty() ? 0 : resume.done.back().last_frame + 1;
  FramePrefetcher frames(*in.source, max_frames);
  // The frames before first_frame were tracked by the interrupted run: its count is the
  // builder's at the last close.
  std::vector<bool> tracked(static_cast<size_t>(first_frame), false);
  long tracked_before = resume.done.empty() ? 0 : resume.done.back().run_counters.frames_tracked;
  bool started = !resume.done.empty();
  out.frames = first_frame;
  double global_ms = 0;  // the store's time in this frame: the global layer, when it runs inline
  const auto keep = [&](std::vector<Submap> closed) {
    const auto g0 = Clock::now();
    // The frames of a submap that ended as lost do not count as tracked.
    for (const Submap& s : closed)
      if (s.closed_by_lost_track)
        for (long f = std::max(0L, s.first_frame); f <= s.last_frame && f < static_cast<long>(tracked.size()); ++f)
          tracked[static_cast<size_t>(f)] = false;
    if (!closed.empty()) store(std::move(closed));
    global_ms += std::chrono::duration<double, std::milli>(Clock::now() - g0).count();
  };
  Frame f;
  while (!stop_requested() && frames.next(&f)) {
    if (f.index < first_frame) continue;  // decoded to get there, done before
    const auto t0 = Clock::now();
    global_ms = 0;
    if (!started) builder.start(f.index, f.timestamp_s, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), {});
    started = true;
    VideoFrameResult r = front.process(builder, f.index, f.timestamp_s, f.gray);
    const long frame_submap = submap_of_frame(f.index, r.closed, builder.current_submap_id());
    tracked.push_back(r.report.tracker.tracked);
    out.frames_updated += r.report.tracker.tracked;
    out.gated_out += r.report.tracker.gated_out;
    out.ransac_rejected += r.report.tracker.ransac_rejected;
    out.rescued += r.report.tracker.rescued;
    out.hypotheses += r.report.tracker.hypotheses;
    out.hypothesis_failures += r.report.tracker.hypothesis_failures;
    VideoFrameStats& t = out.totals;
    t.predicted_in_image += r.stats.predicted_in_image;
    t.searched += r.stats.searched;
    t.found += r.stats.found;
    t.warp_refused += r.stats.warp_refused;
    t.warp_unavailable += r.stats.warp_unavailable;
    t.detected += r.stats.detected;
    if (drawing()) {
      FrameOverlay overlay;
      overlay.frame = f.index;
      overlay.submap_id = builder.current_submap_id();
      overlay.tracked = r.report.tracker.tracked;
      overlay.ellipse_sigmas = options.search.n_sigma;
      overlay.searches = std::move(r.searches);
      const cv::Mat drawn = draw_frame_overlay(f.gray, overlay);
      if (annotated) annotated->write(drawn);
      if (window) window->show(drawn);
      if (!drawing()) front.set_record_searches(false);  // the window was closed
    }
    keep(std::move(r.closed));
    ++out.frames;
    out.last_timestamp_s = f.timestamp_s;
    FrameTime ft;
    ft.frame = f.index;
    ft.ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    ft.state_size = builder.state_dim();
    ft.visible_features = static_cast<long>(r.report.tracker.matches.attempted.size());
    ft.submap = frame_submap;
    ft.global_ms = global_ms;
    frame_times->push_back(ft);
    progress.update(out.frames, "submap " + std::to_string(builder.current_submap_id()));
  }
  // Stopped by a signal: the open submap is not closed, a resume redoes its frames.
  if (!stop_requested()) {
    builder.finish();
    std::vector<Submap> last = builder.take_closed();
    front.describe_closed(&last);
    keep(std::move(last));
  }
  if (annotated) annotated->finish();
  out.truncated = in.source->truncated();
  out.frames_tracked = tracked_before;
  for (bool b : tracked) out.frames_tracked += b;
  return out;
}

}  // namespace srslam
