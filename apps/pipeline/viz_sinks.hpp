#pragma once
// Where annotated frames go: an .mp4 file (`srslam run --viz FILE.mp4`) and a live window
// (`--live`, when a display exists). Both take frames already drawn (frame_annotation.hpp).
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <string>

namespace srslam {

// Written under FILE's name with ".partial" before the extension and renamed by finish(), so
// a run that stops early never leaves a short video under the name the user asked for (its
// frames stay readable in the partial file).
class AnnotatedVideoFile {
 public:
  // Throws InputError naming the path when no codec opens (or the folder does not exist).
  AnnotatedVideoFile(const std::string& path, cv::Size size, double fps);
  AnnotatedVideoFile(const AnnotatedVideoFile&) = delete;
  AnnotatedVideoFile& operator=(const AnnotatedVideoFile&) = delete;

  void write(const cv::Mat& bgr);
  // Closes the file and gives it its final name; throws InputError when the rename fails.
  void finish();
  long frames_written() const { return frames_; }
  const std::string& codec() const { return codec_; }

 private:
  std::string path_, partial_, codec_;
  cv::VideoWriter writer_;
  cv::Size size_;
  long frames_ = 0;
  bool finished_ = false;
};

// True when a window can be shown: an X11 or Wayland display is named in the environment.
bool display_available();

// A HighGUI window, refreshed once per frame without waiting. Closing it (or pressing q or
// Esc) only stops the display; the run goes on.
class LiveWindow {
 public:
  explicit LiveWindow(std::string title);
  ~LiveWindow();
  LiveWindow(const LiveWindow&) = delete;
  LiveWindow& operator=(const LiveWindow&) = delete;
  void show(const cv::Mat& bgr);
  bool open() const { return open_; }

 private:
  std::string title_;
  bool open_ = true;
};

}  // namespace srslam
