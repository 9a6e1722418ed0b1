#include "apps/pipeline/viz_sinks.hpp"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/highgui.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.hpp"
#include "datasets/mp4_writer.hpp"

namespace srslam {

namespace fs = std::filesystem;

AnnotatedVideoFile::AnnotatedVideoFile(const std::string& path, cv::Size size, double fps)
    : path_(path), size_(size) {
  const fs::path p(path);
  if (p.extension() != ".mp4") throw InputError("--viz " + path + ": the annotated video must be an .mp4 file");
  const fs::path folder = p.has_parent_path() ? p.parent_path() : fs::path(".");
  if (!fs::is_directory(folder)) throw InputError("--viz " + path + ": no such folder " + folder.string());
  // FFmpeg picks the container from the extension, so the temporary name keeps ".mp4".
  partial_ = (folder / (p.stem().string() + ".partial.mp4")).string();
  codec_ = open_mp4_writer(writer_, partial_, size, fps > 0 ? fps : 30.0);
}

void AnnotatedVideoFile::write(const cv::Mat& bgr) {
  if (bgr.size() == size_) {
    writer_.write(bgr);
  } else {
    cv::Mat resized;
    cv::resize(bgr, resized, size_);
    writer_.write(resized);
  }
  ++frames_;
}

void AnnotatedVideoFile::finish() {
  if (finished_) return;
  writer_.release();
  finished_ = true;
  std::error_code error;
  fs::rename(partial_, path_, error);
  if (error) throw InputError("--viz " + path_ + ": cannot rename from " + partial_ + " (" + error.message() + ")");
}

bool display_available() {
  const char* x11 = std::getenv("DISPLAY");
  const char* wayland = std::getenv("WAYLAND_DISPLAY");
  return (x11 && *x11) || (wayland && *wayland);
}

LiveWindow::LiveWindow(std::string title) : title_(std::move(title)) {
  try {
    cv::namedWindow(title_, cv::WINDOW_AUTOSIZE);
  } catch (const cv::Exception& e) {
    // A HighGUI without a GUI backend, or a display that refuses us: the run goes on unseen.
    std::fprintf(stderr, "srslam: warning: --live: cannot open a window (%s); running without it\n", e.what());
    open_ = false;
  }
}

LiveWindow::~LiveWindow() {
  if (open_) cv::destroyWindow(title_);
}

void LiveWindow::show(const cv::Mat& bgr) {
  if (!open_) return;
  cv::imshow(title_, bgr);
  const int key = cv::waitKey(1);
  const bool closed = cv::getWindowProperty(title_, cv::WND_PROP_VISIBLE) < 1.0;
  if (key == 'q' || key == 27 || closed) {
    cv::destroyWindow(title_);
    open_ = false;
  }
}

}  // namespace srslam
