#include "datasets/frame_source.hpp"

#include <cmath>
#include <filesystem>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "common/calibration_io.hpp"
#include "common/error.hpp"
#include "datasets/layout_sources.hpp"
#include "datasets/video_source.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

// The video's info plus what a folder around it carries.
std::unique_ptr<FrameSource> open_video_in_folder(const fs::path& video, const fs::path& dir,
                                                  SourceKind kind,
                                                  const FrameSourceOptions& options) {
  std::unique_ptr<FrameSource> source = open_video_source(video.string(), options);
  struct Annotated : FrameSource {
    explicit Annotated(std::unique_ptr<FrameSource> inner) : inner_(std::move(inner)) {
      info_ = inner_->info();
    }
    bool next(Frame* out) override { return inner_->next(out); }
    bool truncated() const override { return inner_->truncated(); }
    SourceInfo& mutable_info() { return info_; }
    std::unique_ptr<FrameSource> inner_;
  };
  auto annotated = std::make_unique<Annotated>(std::move(source));
  SourceInfo& info = annotated->mutable_info();
  info.kind = kind;
  info.path = dir.string();
  const fs::path calib = dir / "calib.yaml";
  if (fs::is_regular_file(calib)) {
    info.calibration = calibration_for_frames(read_calibration(calib.string()), calib.string(), info.image_size,
                                              video.string(), options.rescale_calibration);
    info.calibration_path = calib.string();
  }
  const fs::path groundtruth = dir / "groundtruth.txt";
  if (fs::is_regular_file(groundtruth)) {
    info.groundtruth_path = groundtruth.string();
    info.groundtruth_format = GroundTruthFormat::tum;
  }
  return annotated;
}

}  // namespace

const char* to_string(SourceKind kind) {
  switch (kind) {
    case SourceKind::video: return "video";
    case SourceKind::image_folder: return "image_folder";
    case SourceKind::tum: return "tum";
    case SourceKind::euroc: return "euroc";
    case SourceKind::rendered: return "rendered";
  }
  return "?";
}

const char* to_string(TimestampOrigin origin) {
  switch (origin) {
    case TimestampOrigin::container: return "container";
    case TimestampOrigin::file_names: return "file_names";
    case TimestampOrigin::listing: return "listing";
    case TimestampOrigin::fps: return "fps";
  }
  return "?";
}

std::string size_text(const cv::Size& size) {
  return std::to_string(size.width) + "x" + std::to_string(size.height);
}

CameraIntrinsics rescale_calibration(const CameraIntrinsics& c, cv::Size frames, const std::string& calib_path) {
  if (c.width == frames.width && c.height == frames.height) return c;
  const double sx = static_cast<double>(frames.width) / c.width, sy = static_cast<double>(frames.height) / c.height;
  if (!(c.width > 0 && c.height > 0 && frames.width > 0 && frames.height > 0) ||
      std::abs(sx - sy) > 0.01 * std::max(sx, sy)) {
    throw InputError(calib_path + ": calibration is " + size_text({c.width, c.height}) + ", the frames are " +
                     size_text(frames) + ": another aspect ratio, so --rescale-calib cannot scale it");
  }
  CameraIntrinsics r = c;
  r.fx = c.fx * sx;
  r.fy = c.fy * sy;
  r.cx = (c.cx + 0.5) * sx - 0.5;
  r.cy = (c.cy + 0.5) * sy - 0.5;
  r.width = frames.width;
  r.height = frames.height;
  return r;
}

CameraIntrinsics calibration_for_frames(const CameraIntrinsics& calibration, const std::string& calib_path,
                                        cv::Size frames, const std::string& frames_path, bool rescale) {
  if (calibration.width == frames.width && calibration.height == frames.height) return calibration;
  if (rescale) return rescale_calibration(calibration, frames, calib_path);
  throw InputError(frames_path + ": frames are " + size_text(frames) + " but " + calib_path + " is for " +
                   size_text({calibration.width, calibration.height}) + " (--rescale-calib scales it)");
}

cv::Mat to_gray8(const cv::Mat& image) {
  cv::Mat eight = image;
  if (image.depth() == CV_16U) {
    image.convertTo(eight, CV_MAKETYPE(CV_8U, image.channels()), 1.0 / 256.0);
  } else if (image.depth() != CV_8U) {
    throw InputError("unsupported image depth (need 8 or 16 bits)");
  }
  cv::Mat gray;
  switch (eight.channels()) {
    case 1: gray = eight.clone(); break;  // own the pixels: capture buffers get reused
    case 3: cv::cvtColor(eight, gray, cv::COLOR_BGR2GRAY); break;
    case 4: cv::cvtColor(eight, gray, cv::COLOR_BGRA2GRAY); break;
    default: throw InputError("unsupported image with " + std::to_string(eight.channels()) + " channels");
  }
  return gray;
}

std::unique_ptr<FrameSource> open_frame_source(const std::string& path,
                                               const FrameSourceOptions& options) {
  if (!(options.fps >= 0) || !std::isfinite(options.fps)) {
    throw InputError("--fps: must be a positive number (got " + std::to_string(options.fps) + ")");
  }
  std::error_code error;
  const fs::file_status status = fs::status(path, error);
  if (!fs::exists(status)) throw InputError(path + ": no such file or folder");
  if (!fs::is_directory(status)) return open_video_source(path, options);

  const fs::path dir(path);
  if (fs::is_regular_file(dir / "rgb.txt")) return open_tum_folder(path, options);
  if (fs::is_directory(dir / "mav0")) return open_euroc_folder(path, options);
  if (fs::is_regular_file(dir / "video.mp4") && fs::is_regular_file(dir / "calib.yaml")) {
    return open_video_in_folder(dir / "video.mp4", dir, SourceKind::rendered, options);
  }
  // A folder holding one video and no images (as ../shared/datasets/lab_wall does) means
  // that video; with several videos the choice would be a guess, so it stays an image folder
  // and fails there if it has no images.
  std::vector<fs::path> videos;
  bool has_images = false;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
    if (!entry.is_regular_file()) continue;
    const std::string name = entry.path().filename().string();
    if (is_video_file_name(name)) videos.push_back(entry.path());
    if (is_image_file_name(name)) has_images = true;
  }
  if (!has_images && videos.size() == 1) {
    return open_video_in_folder(videos.front(), dir, SourceKind::video, options);
  }
  return open_image_folder(path, options);
}

}  // namespace srslam
