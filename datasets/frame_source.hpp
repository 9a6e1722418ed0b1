#pragma once
// Where the frames of a real or rendered sequence come from: a video file, a folder of images,
// or one of the public dataset layouts (TUM RGB-D, EuRoC). Every kind delivers the same thing,
// 8-bit grayscale frames with a timestamp, so the front end never cares which one it reads.
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "common/camera.hpp"

namespace srslam {

struct Frame {
  long index = 0;            // 0, 1, 2, ... in delivery order
  double timestamp_s = 0.0;  // strictly increasing within a source
  cv::Mat gray;              // CV_8UC1
};

enum class SourceKind {
  video,         // a file cv::VideoCapture (FFmpeg backend) opens
  image_folder,  // a folder of image files, sorted by name
  tum,           // TUM RGB-D: rgb.txt listing "timestamp filename"
  euroc,         // EuRoC MAV: mav0/cam0/data.csv + sensor.yaml
  rendered,      // our own rendered dataset folder: video.mp4 + calib.yaml (+ groundtruth.txt)
};

enum class TimestampOrigin {
  container,   // the video's presentation times (CAP_PROP_POS_MSEC)
  file_names,  // numeric image file names such as 1305031102.175304.png
  listing,     // the layout's listing file (rgb.txt, data.csv)
  fps,         // index / fps
};

enum class GroundTruthFormat {
  none,
  tum,        // "timestamp tx ty tz qx qy qz qw": read_tum_trajectory
  euroc_csv,  // EuRoC state estimate (body/IMU frame, ns): read_euroc_groundtruth
};

struct SourceInfo {
  SourceKind kind = SourceKind::video;
  std::string path;          // what was opened (the file or the folder)
  long frame_count = -1;     // -1 when the container does not say
  double fps = 0.0;          // the rate used for index/fps timestamps; nominal otherwise
  cv::Size image_size;       // of every frame (checked per frame)
  TimestampOrigin timestamps = TimestampOrigin::fps;
  std::optional<CameraIntrinsics> calibration;  // when the layout carries one
  std::string calibration_path;                 // the file it came from
  std::string groundtruth_path;                 // empty when none
  GroundTruthFormat groundtruth_format = GroundTruthFormat::none;
  long skipped_files = 0;  // image folders: non-image files ignored
};

const char* to_string(SourceKind kind);
const char* to_string(TimestampOrigin origin);

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Fills *out with the next frame; false at the end. Throws InputError for an image that
  // does not decode or whose size differs from the first, and for a video with a frame that
  // does not decode before one that does (damaged in the middle); a video that stops
  // decoding early for good is not an error but sets truncated().
  virtual bool next(Frame* out) = 0;
  // True once next() has returned false on a video that delivered fewer frames than its
  // container announced. Always false for image sequences (a missing image is an error).
  virtual bool truncated() const { return false; }
  const SourceInfo& info() const { return info_; }

 protected:
  SourceInfo info_;
};

struct FrameSourceOptions {
  // > 0: the frame rate to use instead of the container's or the default (30). For a video
  // it also replaces the container's timestamps by index/fps (the usual reason to give it is
  // that the container's rate is wrong); for image folders without numeric names it sets the
  // spacing; layouts with listed timestamps keep them and only report this rate.
  double fps = 0.0;
  // A layout calibration (calib.yaml, sensor.yaml) for another image size than the frames is
  // an error unless this is set; then it is scaled to the frames (rescale_calibration below).
  bool rescale_calibration = false;
};

// "640x480".
std::string size_text(const cv::Size& size);

// `calibration` (read from `calib_path`) scaled to frames of `frames`: fx and cx by the ratio
// of the widths, fy and cy by that of the heights, about pixel centres ((c + 0.5)·s − 0.5);
// distortion acts on normalised coordinates and is kept. Throws InputError naming calib_path
// when the aspect ratios differ by more than 1 % (a crop, not a scaling).
CameraIntrinsics rescale_calibration(const CameraIntrinsics& calibration, cv::Size frames,
                                     const std::string& calib_path);

// The calibration a source's frames are measured with: `calibration` itself when its size is
// the frames', else rescaled when `rescale` is set, else an InputError naming calib_path and
// frames_path with both sizes.
CameraIntrinsics calibration_for_frames(const CameraIntrinsics& calibration, const std::string& calib_path,
                                        cv::Size frames, const std::string& frames_path, bool rescale);

// Detects the kind from the path:
//   a file                           -> video
//   a folder with rgb.txt            -> TUM
//   a folder with mav0/              -> EuRoC
//   a folder with video.mp4 + calib.yaml -> rendered dataset (groundtruth.txt if present)
//   a folder with no images but exactly one video file -> that video (+ calib.yaml if present)
//   any other folder                 -> image folder (+ calib.yaml if present)
// Throws InputError (one line naming the path, or FILE:LINE) for a missing path, a video that
// does not open or whose first frame does not decode, an empty folder, a malformed listing.
std::unique_ptr<FrameSource> open_frame_source(const std::string& path,
                                               const FrameSourceOptions& options = {});

// Any 8- or 16-bit, 1/3/4-channel image (OpenCV's BGR order) as CV_8UC1.
cv::Mat to_gray8(const cv::Mat& image);

}  // namespace srslam
