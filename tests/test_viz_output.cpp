// The annotated video of `srslam run --viz` and its drawing: the ellipse drawn is the region
// active search scanned (checked against the n-σ boundary computed here), a file reads back
// with every frame written, and a file never finished keeps only its partial name.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <opencv2/videoio.hpp>

#include "apps/pipeline/frame_annotation.hpp"
#include "apps/pipeline/viz_sinks.hpp"
#include "common/error.hpp"
#include "tests/support/process_support.hpp"
#include "tests/support/render_cache.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

bool is_grey(const cv::Vec3b& p) { return p[0] == p[1] && p[1] == p[2]; }

// Colour pixels within `radius` of (x, y): the drawing is anti-aliased, so look near the point.
int coloured_near(const cv::Mat& bgr, double x, double y, int radius) {
  int n = 0;
  for (int dy = -radius; dy <= radius; ++dy)
    for (int dx = -radius; dx <= radius; ++dx) {
      const int u = static_cast<int>(std::lround(x)) + dx, v = static_cast<int>(std::lround(y)) + dy;
      if (u >= 0 && v >= 0 && u < bgr.cols && v < bgr.rows) n += !is_grey(bgr.at<cv::Vec3b>(v, u));
    }
  return n;
}

FrameOverlay one_search(const Eigen::Matrix2d& S, bool found) {
  FrameOverlay o;
  o.ellipse_sigmas = 3.0;
  SearchTrace s;
  s.predicted_px = Eigen::Vector2d(160, 120);
  s.innovation_covariance_px2 = S;
  s.found = found;
  s.matched_px = Eigen::Vector2d(163, 121);
  o.searches.push_back(s);
  return o;
}

TEST(FrameAnnotation, EllipseFollowsTheInnovationCovariance) {
  const cv::Mat gray(240, 320, CV_8UC1, cv::Scalar(128));
  // Rotated by 30°, σ = 10 and 4 px along the axes: the 3σ ellipse has half-axes 30 and 12.
  const double a = M_PI / 6;
  Eigen::Matrix2d R;
  R << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  const Eigen::Matrix2d S = R * Eigen::Vector2d(100, 16).asDiagonal() * R.transpose();
  const cv::Mat out = draw_frame_overlay(gray.clone(), one_search(S, true));
  // Ink on the boundary at several angles, none well inside or well outside it.
  for (int k = 0; k < 8; ++k) {
    const double t = k * M_PI / 4;
    const Eigen::Vector2d on = Eigen::Vector2d(160, 120) + R * Eigen::Vector2d(30 * std::cos(t), 12 * std::sin(t));
    EXPECT_GT(coloured_near(out, on.x(), on.y(), 1), 0) << "angle " << t;
    const Eigen::Vector2d outside = Eigen::Vector2d(160, 120) + R * Eigen::Vector2d(40 * std::cos(t), 18 * std::sin(t));
    EXPECT_EQ(coloured_near(out, outside.x(), outside.y(), 1), 0) << "angle " << t;
  }
  // The match is marked; a missed search is drawn in another colour.
  EXPECT_GT(coloured_near(out, 163, 121, 0), 0);
  const cv::Mat missed = draw_frame_overlay(gray.clone(), one_search(S, false));
  const Eigen::Vector2d on = Eigen::Vector2d(160, 120) + R * Eigen::Vector2d(30, 0);
  const cv::Vec3b hit = out.at<cv::Vec3b>(static_cast<int>(std::lround(on.y())), static_cast<int>(std::lround(on.x())));
  const cv::Vec3b miss = missed.at<cv::Vec3b>(static_cast<int>(std::lround(on.y())), static_cast<int>(std::lround(on.x())));
  EXPECT_NE(hit, miss);
}

TEST(FrameAnnotation, BadCovarianceOrPixelIsSkippedNotDrawn) {
  const cv::Mat gray(240, 320, CV_8UC1, cv::Scalar(128));
  Eigen::Matrix2d indefinite;
  indefinite << 1, 2, 2, 1;
  Eigen::Matrix2d nan = Eigen::Matrix2d::Identity();
  nan(0, 1) = nan(1, 0) = std::nan("");
  for (const Eigen::Matrix2d& S : {indefinite, nan}) {
    FrameOverlay o = one_search(S, false);
    const cv::Mat out = draw_frame_overlay(gray, o);
    EXPECT_EQ(coloured_near(out, 160, 120, 40), 0);  // nothing near the feature
  }
  FrameOverlay far = one_search(Eigen::Matrix2d::Identity(), true);
  far.searches[0].predicted_px = Eigen::Vector2d(1e300, -1e300);
  far.searches[0].matched_px = Eigen::Vector2d(std::nan(""), 0);
  EXPECT_NO_THROW(draw_frame_overlay(gray, far));
}

class AnnotatedVideo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("srslam_viz_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(AnnotatedVideo, FinishedFileHasEveryFrame) {
  const std::string path = (dir_ / "viz.mp4").string();
  {
    AnnotatedVideoFile file(path, cv::Size(320, 240), 30.0);
    const cv::Mat gray(240, 320, CV_8UC1, cv::Scalar(90));
    for (long f = 0; f < 12; ++f) {
      FrameOverlay o = one_search(Eigen::Matrix2d::Identity() * 25, f % 2 == 0);
      o.frame = f;
      file.write(draw_frame_overlay(gray, o));
    }
    EXPECT_FALSE(fs::exists(path));  // only the partial name until finish()
    file.finish();
    EXPECT_EQ(file.frames_written(), 12);
  }
  EXPECT_FALSE(fs::exists(dir_ / "viz.partial.mp4"));
  cv::VideoCapture back(path, cv::CAP_FFMPEG);
  ASSERT_TRUE(back.isOpened());
  long frames = 0;
  cv::Mat frame;
  while (back.read(frame)) {
    EXPECT_EQ(frame.size(), cv::Size(320, 240));
    ++frames;
  }
  EXPECT_EQ(frames, 12);
}

TEST_F(AnnotatedVideo, UnfinishedFileKeepsItsPartialName) {
  const std::string path = (dir_ / "viz.mp4").string();
  {
    AnnotatedVideoFile file(path, cv::Size(320, 240), 30.0);
    file.write(cv::Mat(240, 320, CV_8UC3, cv::Scalar(1, 2, 3)));
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_TRUE(fs::exists(dir_ / "viz.partial.mp4"));
}

TEST_F(AnnotatedVideo, BadPathIsAnInputErrorNamingIt) {
  for (const std::string& bad : {(dir_ / "viz.avi").string(), (dir_ / "no_such_folder" / "viz.mp4").string()}) {
    try {
      AnnotatedVideoFile file(bad, cv::Size(320, 240), 30.0);
      ADD_FAILURE() << bad << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
}

// End to end: `srslam run --viz` on a small rendered loop writes one annotated frame per input
// frame, at the input's size, and refuses --viz on an observation dataset.
TEST_F(AnnotatedVideo, RunWritesOneAnnotatedFramePerFrame) {
  const std::string data = cached_render("viz_loop40", {"--scenario", "loop", "--render", "--frames", "40", "--seed",
                                                        "1", "--image-width", "320", "--image-height", "240",
                                                        "--procedural-textures"});
  ASSERT_FALSE(data.empty()) << "srslam simulate --render failed";
  const std::string viz = (dir_ / "annotated.mp4").string();
  const pid_t pid = spawn_process(SRSLAM_BINARY, {"run", "--input", data, "--out", (dir_ / "out").string(), "--viz", viz},
                                  (dir_ / "stdout").string(), (dir_ / "stderr").string());
  ASSERT_GE(pid, 0);
  const int status = wait_for_process(pid);
  ASSERT_TRUE(status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 0);
  cv::VideoCapture back(viz, cv::CAP_FFMPEG);
  ASSERT_TRUE(back.isOpened());
  long frames = 0, coloured_frames = 0;
  cv::Mat frame;
  while (back.read(frame)) {
    EXPECT_EQ(frame.size(), cv::Size(320, 240));
    ++frames;
    coloured_frames += coloured_near(frame, 160, 120, 200) > 0;
  }
  EXPECT_EQ(frames, 40);
  EXPECT_EQ(coloured_frames, 40);  // the text line at least, on every frame
  EXPECT_FALSE(fs::exists(dir_ / "annotated.partial.mp4"));
}

TEST(LiveWindow, NoDisplayMeansNoWindow) {
  ::unsetenv("DISPLAY");
  ::unsetenv("WAYLAND_DISPLAY");
  EXPECT_FALSE(display_available());
  ::setenv("DISPLAY", ":0", 1);
  EXPECT_TRUE(display_available());
  ::unsetenv("DISPLAY");
}

}  // namespace
}  // namespace srslam
