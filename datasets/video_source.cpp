#include "datasets/video_source.hpp"

#include <cmath>
#include <deque>
#include <utility>

#include <opencv2/videoio.hpp>

#include "common/error.hpp"

namespace srslam {
namespace {

// Above this the container's rate is taken as garbage (some muxers write 90000 or 1e9).
constexpr double kMaxPlausibleFps = 1000.0;
constexpr double kDefaultFps = 30.0;

class VideoSource : public FrameSource {
 public:
  VideoSource(const std::string& path, const FrameSourceOptions& options) {
    info_.kind = SourceKind::video;
    info_.path = path;
    if (!capture_.open(path, cv::CAP_FFMPEG) || !capture_.isOpened()) {
      throw InputError(path + ": cannot open as a video (OpenCV FFmpeg backend)");
    }
    const double count = capture_.get(cv::CAP_PROP_FRAME_COUNT);
    if (std::isfinite(count) && count >= 1) info_.frame_count = static_cast<long>(std::llround(count));
    const double container_fps = capture_.get(cv::CAP_PROP_FPS);
    const bool container_fps_ok =
        std::isfinite(container_fps) && container_fps > 0 && container_fps <= kMaxPlausibleFps;
    info_.fps = options.fps > 0 ? options.fps : (container_fps_ok ? container_fps : kDefaultFps);

    // Two frames are read ahead: the first must decode (else the file is useless), and the
    // container's times are only trusted if they advance between the first two frames. Some
    // backends report 0 ms for every frame of streams without timestamps.
    if (!read_raw()) throw InputError(path + ": the first frame does not decode");
    read_raw();
    bool container_ok = options.fps <= 0 && !ahead_.empty() && ahead_.front().second >= 0;
    if (container_ok && ahead_.size() == 2) container_ok = ahead_[1].second > ahead_[0].second;
    info_.timestamps = container_ok ? TimestampOrigin::container : TimestampOrigin::fps;
    info_.image_size = ahead_.front().first.size();
  }

  bool next(Frame* out) override {
    if (ahead_.empty() && !read_raw()) {
      // Fewer frames than announced means the file stops early (a cut download, a broken
      // tail). The frames before are fine, so this is a flag for the caller, not an error.
      truncated_ = info_.frame_count > 0 && index_ < info_.frame_count;
      return false;
    }
    auto [image, msec] = std::move(ahead_.front());
    ahead_.pop_front();
    if (image.size() != info_.image_size) {
      throw InputError(info_.path + ": frame " + std::to_string(index_) + " is " +
                       std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                       ", the first frame is " + std::to_string(info_.image_size.width) + "x" +
                       std::to_string(info_.image_size.height));
    }
    double t = static_cast<double>(index_) / info_.fps;
    if (info_.timestamps == TimestampOrigin::container) {
      // A time that fails to advance mid-stream (a damaged packet) is replaced by the last
      // good one plus a nominal frame period, keeping timestamps strictly increasing.
      t = msec / 1000.0;
      if (index_ > 0 && !(t > last_t_)) t = last_t_ + 1.0 / info_.fps;
    }
    out->index = index_++;
    out->timestamp_s = t;
    out->gray = to_gray8(image);
    last_t_ = t;
    return true;
  }

  bool truncated() const override { return truncated_; }

 private:
  // Decodes one more frame into the read-ahead queue with its container time (ms, or -1).
  bool read_raw() {
    if (ended_) return false;
    cv::Mat image;
    if (!capture_.read(image) || image.empty()) {
      ended_ = true;
      return false;
    }
    const double msec = capture_.get(cv::CAP_PROP_POS_MSEC);
    ahead_.emplace_back(image, std::isfinite(msec) ? msec : -1.0);
    return true;
  }

  cv::VideoCapture capture_;
  std::deque<std::pair<cv::Mat, double>> ahead_;
  long index_ = 0;
  double last_t_ = 0.0;
  bool ended_ = false;
  bool truncated_ = false;
};

}  // namespace

std::unique_ptr<FrameSource> open_video_source(const std::string& path,
                                               const FrameSourceOptions& options) {
  return std::make_unique<VideoSource>(path, options);
}

}  // namespace srslam
