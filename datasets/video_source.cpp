#include "datasets/video_source.hpp"

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <mutex>
#include <utility>

#include <opencv2/videoio.hpp>

extern "C" {
#include <libavutil/log.h>
}

#include "common/error.hpp"

namespace srslam {
namespace {

// FFmpeg prints its complaints about a damaged file straight to stderr, several lines per bad
// packet, which would break the rule of one line per error. They are caught here instead: the
// first error since the last take_ffmpeg_error() is kept and quoted in our own message.
std::mutex g_ffmpeg_mutex;
std::string g_ffmpeg_error;

void quiet_ffmpeg_log(void* avcl, int level, const char* format, va_list args) {
  if (level > AV_LOG_ERROR) return;
  char line[512];
  int print_prefix = 0;  // no "[h264 @ 0x55…]": an address would make the message differ per run
  av_log_format_line(avcl, level, format, args, line, sizeof line, &print_prefix);
  std::string text(line);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r' || text.back() == ' ')) text.pop_back();
  for (char& c : text)
    if (c == '\n' || c == '\r') c = ' ';
  std::lock_guard<std::mutex> lock(g_ffmpeg_mutex);
  if (g_ffmpeg_error.empty()) g_ffmpeg_error = text;
}

void silence_ffmpeg() {
  static std::once_flag once;
  std::call_once(once, [] { av_log_set_callback(quiet_ffmpeg_log); });
}

// " (FFmpeg: ...)" with the first error FFmpeg reported since the last call, or "".
std::string take_ffmpeg_error() {
  std::lock_guard<std::mutex> lock(g_ffmpeg_mutex);
  std::string text = g_ffmpeg_error.empty() ? "" : " (FFmpeg: " + g_ffmpeg_error + ")";
  g_ffmpeg_error.clear();
  return text;
}

// Above this the container's rate is taken as garbage (some muxers write 90000 or 1e9).
constexpr double kMaxPlausibleFps = 1000.0;
constexpr double kDefaultFps = 30.0;

class VideoSource : public FrameSource {
 public:
  VideoSource(const std::string& path, const FrameSourceOptions& options) {
    info_.kind = SourceKind::video;
    info_.path = path;
    silence_ffmpeg();
    std::error_code size_error;
    if (std::filesystem::is_regular_file(path, size_error) && std::filesystem::file_size(path, size_error) == 0)
      throw InputError(path + ": empty file (0 bytes), not a video");
    take_ffmpeg_error();
    if (!capture_.open(path, cv::CAP_FFMPEG) || !capture_.isOpened()) {
      const std::string why = take_ffmpeg_error();
      throw InputError(path + ": cannot open as a video" + (why.empty() ? " (OpenCV FFmpeg backend)" : why));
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
    if (!read_raw()) throw InputError(path + ": the first frame does not decode" + take_ffmpeg_error());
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
  // A frame that fails to decode before the announced end is retried: when a later one
  // decodes, the file is damaged in the middle (an error naming the frames lost); when none
  // does, it is cut short (truncated()). The retries are bounded by the announced count.
  bool read_raw() {
    if (ended_) return false;
    cv::Mat image;
    const long position = index_ + static_cast<long>(ahead_.size());
    long failed = 0;
    while (!capture_.read(image) || image.empty()) {
      ++failed;
      if (info_.frame_count <= 0 || position + failed >= info_.frame_count) {
        ended_ = true;
        return false;
      }
    }
    if (failed > 0) {
      throw InputError(info_.path + ": frame " + std::to_string(position) +
                       " does not decode but later frames do: the video is damaged in the middle" +
                       take_ffmpeg_error());
    }
    take_ffmpeg_error();  // what FFmpeg said about a frame it concealed and delivered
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
