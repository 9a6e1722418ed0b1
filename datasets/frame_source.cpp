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
    info.calibration = read_calibration(calib.string());
    info.calibration_path = calib.string();
    if (info.calibration->width != info.image_size.width ||
        info.calibration->height != info.image_size.height) {
      throw InputError(video.string() + ": frames are " + std::to_string(info.image_size.width) + "x" +
                       std::to_string(info.image_size.height) + " but " + calib.string() + " is for " +
                       std::to_string(info.calibration->width) + "x" +
                       std::to_string(info.calibration->height));
    }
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
