#include "srslam/system.hpp"

#include <chrono>
#include <cmath>
#include <new>
#include <opencv2/imgproc.hpp>

#include "apps/pipeline/pipeline_config.hpp"
#include "apps/pipeline/tracking_session.hpp"
#include "common/atomic_file.hpp"
#include "common/calibration_io.hpp"
#include "common/error.hpp"

namespace srslam {

Error::Error(const std::string& what) : std::runtime_error(what) {}
Error::~Error() = default;

namespace {

// Every error leaves the library as srslam::Error with the message the CLI would print (an
// InputError's, or the library's below: a file system's, OpenCV's); only running out of
// memory stays what it is.
template <typename F>
auto guarded(F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Error&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(e.what());
  }
}

Pose4d to_pose4d(const SE3& T) {
  Pose4d M = Pose4d::Identity();
  M.topLeftCorner<3, 3>() = T.rotation().matrix();
  M.topRightCorner<3, 1>() = T.translation();
  return M;
}

}  // namespace

class System::Impl {
 public:
  Impl(const std::string& calibration_path, const SystemOptions& o)
      : calibration_path_(calibration_path), options_(o), calibration_(read_calibration(calibration_path)) {
    PipelineConfig cfg = o.config_path.empty() ? video_pipeline_defaults()
                                               : read_pipeline_config(o.config_path, InputKind::video);
    TrackingSessionOptions so;
    so.out_dir = o.output_dir;
    so.deterministic = o.deterministic;
    session_ = std::make_unique<TrackingSession>(calibration_, cfg, so);
    if (!o.output_dir.empty()) {
      summary_["completed"] = false;
      summary_["input"] = "srslam::System";
      write_file_atomically(o.output_dir + "/summary.json", summary_.dump(2) + "\n");
    }
  }

  FrameResult track(const cv::Mat& image, double t_s) {
    refuse_after_failure("track");
    if (session_->finished()) throw InputError("track: finish() was called; this System takes no more frames");
    if (image.empty()) throw InputError("track: frame " + std::to_string(frames_) + ": the image is empty");
    if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
      throw InputError("track: frame " + std::to_string(frames_) +
                       ": the image must be 8-bit grey or BGR (one or three channels of CV_8U), got type " +
                       std::to_string(image.type()));
    if (image.cols != calibration_.width || image.rows != calibration_.height)
      throw InputError("track: frame " + std::to_string(frames_) + " is " + std::to_string(image.cols) + "×" +
                       std::to_string(image.rows) + " but " + calibration_path_ + " is for " +
                       std::to_string(calibration_.width) + "×" + std::to_string(calibration_.height));
    if (!std::isfinite(t_s) || (frames_ > 0 && !(t_s > last_t_s_)))
      throw InputError("track: frame " + std::to_string(frames_) + ": t_s must be finite and increase (" +
                       std::to_string(last_t_s_) + " s before, " + std::to_string(t_s) + " s now)");
    cv::Mat gray;
    if (image.channels() == 3)
      cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    else
      gray = image.clone();  // the caller may reuse its buffer; the front end keeps the frame
    // From here the filter and the records move on together: a failure part way (a disk that
    // refuses a submap file) leaves them apart, and the System refuses to go on.
    const VideoTrackerFrame f = failing_for_good([&] { return session_->track_image(frames_, t_s, gray); });
    ++frames_;
    last_t_s_ = t_s;
    FrameResult r;
    r.tracked = f.tracked;
    r.submap = f.submap;
    if (const auto T = session_->world_pose(f.submap, f.T_B_C)) r.T_world_camera = to_pose4d(*T);
    return r;
  }

  void finish() {
    refuse_after_failure("finish");
    failing_for_good([&] { session_->finish(); });
  }

  void save(const std::string& dir) {
    if (dir.empty()) throw InputError("save: no output folder given");
    finish();
    nlohmann::json summary = summary_;
    summary["input"] = "srslam::System";
    const VideoLoopResult v = session_->video_result();
    summary["front_end"] = video_loop_json(v);
    session_->write_outputs(dir, session_->image_frames(), {}, t_start_, &summary);
  }

  std::vector<StampedCameraPose> trajectory() const {
    std::vector<StampedCameraPose> out;
    for (const StampedPose& p : session_->trajectory()) {
      StampedCameraPose c;
      c.t_s = p.timestamp_s;
      c.T_world_camera = Pose4d::Identity();
      c.T_world_camera.topLeftCorner<3, 3>() = p.orientation.toRotationMatrix();
      c.T_world_camera.topRightCorner<3, 1>() = p.position;
      out.push_back(c);
    }
    return out;
  }

  std::vector<Point3d> map_points() const {
    std::vector<Point3d> out;
    for (const Eigen::Vector3d& p : session_->map_points()) out.emplace_back(p);
    return out;
  }

  std::vector<LoopClosure> loops() const {
    std::vector<LoopClosure> out;
    for (const auto& [a, b] : session_->loops()) out.push_back({a, b});
    return out;
  }

  long frames() const { return frames_; }

 private:
  void refuse_after_failure(const std::string& call) const {
    if (!failure_.empty())
      throw InputError(call + ": an earlier call failed (" + failure_ + "); this System cannot go on");
  }
  template <typename F>
  auto failing_for_good(F&& f) -> decltype(f()) {
    try {
      return f();
    } catch (const std::exception& e) {
      failure_ = e.what();
      throw;
    }
  }

  std::string calibration_path_;
  SystemOptions options_;
  CameraIntrinsics calibration_;
  std::unique_ptr<TrackingSession> session_;
  nlohmann::json summary_;
  long frames_ = 0;
  double last_t_s_ = 0;
  std::string failure_;  // set when a call failed after the state had begun to change
  std::chrono::steady_clock::time_point t_start_ = std::chrono::steady_clock::now();
};

System::System(const std::string& calibration_path, const std::string& config_path, const std::string& output_dir)
    : System(calibration_path, SystemOptions{config_path, output_dir, false}) {}

System::System(const std::string& calibration_path, const SystemOptions& options)
    : impl_(guarded([&] { return std::make_unique<Impl>(calibration_path, options); })) {}

System::~System() = default;
System::System(System&&) noexcept = default;
System& System::operator=(System&&) noexcept = default;

System::Impl& System::impl() const {
  if (!impl_) throw Error("srslam::System: this object was moved from");
  return *impl_;
}

FrameResult System::track(const cv::Mat& image, double t_s) {
  return guarded([&] { return impl().track(image, t_s); });
}
void System::finish() {
  guarded([&] { impl().finish(); });
}
void System::save(const std::string& output_dir) {
  guarded([&] { impl().save(output_dir); });
}
std::vector<StampedCameraPose> System::trajectory() const {
  return guarded([&] { return impl().trajectory(); });
}
std::vector<Point3d> System::map_points() const {
  return guarded([&] { return impl().map_points(); });
}
std::vector<LoopClosure> System::loops() const {
  return guarded([&] { return impl().loops(); });
}
long System::frames() const { return impl_ ? impl_->frames() : 0; }

}  // namespace srslam
