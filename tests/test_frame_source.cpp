// Frame sources: every input kind is generated here in a temporary folder (videos through
// cv::VideoWriter, images through cv::imwrite), plus the real lab_wall video when present.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/calibration_io.hpp"
#include "datasets/frame_source.hpp"
#include "datasets/layout_sources.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

std::string data_dir() {
  if (const char* from_env = std::getenv("SRSLAM_DATA")) return from_env;
  return std::string(SRSLAM_SOURCE_DIR) + "/../shared/datasets";
}

// A colour test pattern that changes with i, so decoding errors would show as equal frames.
cv::Mat pattern(int i, cv::Size size = {64, 48}) {
  cv::Mat image(size, CV_8UC3, cv::Scalar(40, 90, 160));
  cv::rectangle(image, cv::Point(2 * i % size.width, 8), cv::Point(2 * i % size.width + 12, 30),
                cv::Scalar(250, 250, 250), cv::FILLED);
  return image;
}

std::vector<Frame> read_all(FrameSource* source) {
  std::vector<Frame> frames;
  Frame frame;
  while (source->next(&frame)) frames.push_back(frame);
  return frames;
}

class FrameSourceTest : public TempDirTest {
 protected:
  // Writes `frames` frames at `fps`; empty when this OpenCV build cannot write that codec.
  std::string write_video(const std::string& name, const char* fourcc, int frames,
                          double fps = 25.0) const {
    const std::string path = (dir_ / name).string();
    cv::VideoWriter writer(path, cv::CAP_FFMPEG,
                           cv::VideoWriter::fourcc(fourcc[0], fourcc[1], fourcc[2], fourcc[3]), fps,
                           cv::Size(64, 48));
    if (!writer.isOpened()) return "";
    for (int i = 0; i < frames; ++i) writer.write(pattern(i));
    writer.release();
    return fs::exists(path) && fs::file_size(path) > 0 ? path : "";
  }

  // The first codec that works: mp4v in .mp4, else MJPG in .avi.
  std::string any_video(const std::string& stem, int frames) const {
    std::string path = write_video(stem + ".mp4", "mp4v", frames);
    if (path.empty()) path = write_video(stem + ".avi", "MJPG", frames);
    return path;
  }

  std::string write_png(const fs::path& relative, const cv::Mat& image) const {
    const fs::path path = dir_ / relative;
    fs::create_directories(path.parent_path());
    EXPECT_TRUE(cv::imwrite(path.string(), image));
    return path.string();
  }

  std::string make_dir(const std::string& name) const {
    fs::create_directories(dir_ / name);
    return (dir_ / name).string();
  }
};

// --- videos -------------------------------------------------------------------------------

TEST_F(FrameSourceTest, VideoDeliversEveryFrameAsGrayWithContainerTimes) {
  for (const auto& [name, fourcc] : {std::pair{"a.mp4", "mp4v"}, std::pair{"a.avi", "MJPG"}}) {
    SCOPED_TRACE(name);
    const std::string path = write_video(name, fourcc, 20);
    if (path.empty()) {
      std::cout << "[  NOTE    ] cannot write " << fourcc << " here; case not checked\n";
      continue;
    }
    auto source = open_frame_source(path);
    EXPECT_EQ(source->info().kind, SourceKind::video);
    EXPECT_EQ(source->info().frame_count, 20);
    EXPECT_NEAR(source->info().fps, 25.0, 1e-6);
    EXPECT_EQ(source->info().image_size, cv::Size(64, 48));
    EXPECT_FALSE(source->info().calibration);
    const std::vector<Frame> frames = read_all(source.get());
    ASSERT_EQ(frames.size(), 20u);
    EXPECT_FALSE(source->truncated());
    for (size_t i = 0; i < frames.size(); ++i) {
      EXPECT_EQ(frames[i].index, static_cast<long>(i));
      EXPECT_EQ(frames[i].gray.type(), CV_8UC1);
      EXPECT_EQ(frames[i].gray.size(), cv::Size(64, 48));
      // Container or fps timing, both must put frame i at i/25 s for this file.
      EXPECT_NEAR(frames[i].timestamp_s - frames[0].timestamp_s, i / 25.0, 1e-3);
    }
    EXPECT_GT(cv::norm(frames[0].gray, frames[10].gray, cv::NORM_L1), 0.0);
  }
}

TEST_F(FrameSourceTest, FpsOverrideReplacesContainerTimes) {
  const std::string path = any_video("v", 5);
  if (path.empty()) GTEST_SKIP() << "cv::VideoWriter writes neither mp4v nor MJPG here";
  FrameSourceOptions options;
  options.fps = 10;
  auto source = open_frame_source(path, options);
  EXPECT_EQ(source->info().timestamps, TimestampOrigin::fps);
  const std::vector<Frame> frames = read_all(source.get());
  ASSERT_EQ(frames.size(), 5u);
  for (size_t i = 0; i < frames.size(); ++i) EXPECT_DOUBLE_EQ(frames[i].timestamp_s, i / 10.0);
}

TEST_F(FrameSourceTest, TruncatedVideoIsAFlagNotAnError) {
  // MJPG in AVI: the frame count is in the header and frames are independent, so a cut file
  // still opens and decodes up to the cut.
  const std::string path = write_video("cut.avi", "MJPG", 40);
  if (path.empty()) GTEST_SKIP() << "cv::VideoWriter cannot write MJPG here";
  fs::resize_file(path, fs::file_size(path) / 2);
  auto source = open_frame_source(path);
  if (source->info().frame_count != 40) {
    GTEST_SKIP() << "this FFmpeg does not report the header's frame count of a cut AVI";
  }
  const std::vector<Frame> frames = read_all(source.get());
  EXPECT_GT(frames.size(), 0u);
  EXPECT_LT(frames.size(), 40u);
  EXPECT_TRUE(source->truncated());
}

TEST_F(FrameSourceTest, UnreadableVideosAreOneLineErrorsNamingTheFile) {
  const std::string garbage = write_text("garbage.mp4", std::string(5000, 'x'));
  std::string message = input_error_of([&] { open_frame_source(garbage); });
  EXPECT_NE(message.find(garbage), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos);

  // An mp4 cut short loses its index (written last), so it does not open or decode at all.
  const std::string path = write_video("head.mp4", "mp4v", 20);
  if (!path.empty()) {
    fs::resize_file(path, fs::file_size(path) / 2);
    message = input_error_of([&] { open_frame_source(path); });
    EXPECT_NE(message.find(path), std::string::npos) << message;
  }

  const std::string missing = (dir_ / "nothing_here.mp4").string();
  message = input_error_of([&] { open_frame_source(missing); });
  EXPECT_EQ(message, missing + ": no such file or folder");
}

TEST_F(FrameSourceTest, RenderedDatasetFolderReportsCalibrationAndGroundTruth) {
  const std::string path = write_video("video.mp4", "mp4v", 6);
  if (path.empty()) GTEST_SKIP() << "cv::VideoWriter cannot write mp4v here";
  CameraIntrinsics c;
  c.fx = c.fy = 50;
  c.cx = 32;
  c.cy = 24;
  c.width = 64;
  c.height = 48;
  write_calibration((dir_ / "calib.yaml").string(), c);
  write_text("groundtruth.txt", "0 0 0 0 0 0 0 1\n");
  auto source = open_frame_source(dir_.string());
  EXPECT_EQ(source->info().kind, SourceKind::rendered);
  ASSERT_TRUE(source->info().calibration);
  EXPECT_DOUBLE_EQ(source->info().calibration->fx, 50);
  EXPECT_EQ(source->info().groundtruth_path, (dir_ / "groundtruth.txt").string());
  EXPECT_EQ(source->info().groundtruth_format, GroundTruthFormat::tum);
  EXPECT_EQ(read_all(source.get()).size(), 6u);
}

// --- image folders ------------------------------------------------------------------------

TEST_F(FrameSourceTest, ImageFolderWithNumericNamesTakesTimesFromThem) {
  const std::string dir = make_dir("seq");
  write_png("seq/1305031102.275304.png", pattern(2));
  write_png("seq/1305031102.175304.png", pattern(1));
  write_png("seq/1305031102.375304.png", pattern(3));
  write_text("seq/README.txt", "not an image");
  auto source = open_frame_source(dir);
  EXPECT_EQ(source->info().kind, SourceKind::image_folder);
  EXPECT_EQ(source->info().timestamps, TimestampOrigin::file_names);
  EXPECT_EQ(source->info().skipped_files, 1);
  EXPECT_EQ(source->info().frame_count, 3);
  const std::vector<Frame> frames = read_all(source.get());
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_DOUBLE_EQ(frames[0].timestamp_s, 1305031102.175304);
  EXPECT_DOUBLE_EQ(frames[2].timestamp_s, 1305031102.375304);
  EXPECT_EQ(frames[1].gray.type(), CV_8UC1);
  // The colour pattern converted with BGR weights, not just one channel.
  cv::Mat expected;
  cv::cvtColor(pattern(2), expected, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(cv::norm(frames[1].gray, expected, cv::NORM_INF), 0.0);
}

TEST_F(FrameSourceTest, ImageFolderWithOtherNamesUsesIndexOverFps) {
  const std::string dir = make_dir("seq");
  write_png("seq/000001.png", pattern(1));
  write_png("seq/000002.png", pattern(2));
  write_png("seq/frame_b.jpg", pattern(3));
  auto source = open_frame_source(dir);
  EXPECT_EQ(source->info().timestamps, TimestampOrigin::fps);
  std::vector<Frame> frames = read_all(source.get());
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_DOUBLE_EQ(frames[2].timestamp_s, 2 / 30.0);

  FrameSourceOptions options;
  options.fps = 5;
  source = open_frame_source(dir, options);
  frames = read_all(source.get());
  EXPECT_DOUBLE_EQ(frames[2].timestamp_s, 2 / 5.0);
}

TEST_F(FrameSourceTest, ImageFolderErrorsNameTheFileOrFolder) {
  const std::string empty = make_dir("empty");
  EXPECT_EQ(input_error_of([&] { open_frame_source(empty); }), empty + ": empty folder");

  const std::string text_only = make_dir("text_only");
  write_text("text_only/notes.txt", "x");
  EXPECT_EQ(input_error_of([&] { open_frame_source(text_only); }),
            text_only + ": no image files (1 other files skipped)");

  make_dir("mixed");
  write_png("mixed/a.png", pattern(0));
  const std::string odd = write_png("mixed/b.png", pattern(0, {32, 24}));
  auto source = open_frame_source((dir_ / "mixed").string());
  const std::string message = input_error_of([&] { read_all(source.get()); });
  EXPECT_EQ(message, odd + ": image is 32x24, the sequence's first image is 64x48");

  make_dir("broken");
  const std::string broken = write_text("broken/a.png", "not a png");
  EXPECT_EQ(input_error_of([&] { open_frame_source((dir_ / "broken").string()); }),
            broken + ": cannot read or decode image");
}

// --- TUM RGB-D ----------------------------------------------------------------------------

TEST_F(FrameSourceTest, TumLayoutReadsTheListingAndFindsGroundTruth) {
  for (int i = 0; i < 3; ++i) write_png("rgb/" + std::to_string(i) + ".png", pattern(i));
  write_text("rgb.txt",
             "# color images\n# file: 'rgbd_dataset_freiburg1_xyz.bag'\n# timestamp filename\n"
             "1305031102.175304 rgb/0.png\n1305031102.211214 rgb/1.png\n\n"
             "1305031102.243211 rgb/2.png\n");
  write_text("groundtruth.txt", "# timestamp tx ty tz qx qy qz qw\n1305031102.1 0 0 0 0 0 0 1\n");
  auto source = open_frame_source(dir_.string());
  EXPECT_EQ(source->info().kind, SourceKind::tum);
  EXPECT_EQ(source->info().timestamps, TimestampOrigin::listing);
  EXPECT_EQ(source->info().groundtruth_path, (dir_ / "groundtruth.txt").string());
  EXPECT_FALSE(source->info().calibration);
  const std::vector<Frame> frames = read_all(source.get());
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_DOUBLE_EQ(frames[1].timestamp_s, 1305031102.211214);
  EXPECT_EQ(frames[2].gray.type(), CV_8UC1);
}

TEST_F(FrameSourceTest, MalformedTumListingIsFileAndLine) {
  write_png("rgb/0.png", pattern(0));
  const std::string listing = (dir_ / "rgb.txt").string();
  const std::pair<std::string, std::string> cases[] = {
      {"# c\n1.0\n", listing + ":2: expected 'timestamp filename'"},
      {"1.0 rgb/0.png extra\n", listing + ":1: expected 'timestamp filename'"},
      {"abc rgb/0.png\n", listing + ":1: timestamp 'abc' is not a finite number"},
      {"1.0 rgb/0.png\n\n1.0 rgb/0.png\n", listing + ":3: timestamp 1.0 does not increase"},
      {"1.0 rgb/9.png\n", listing + ":1: image 'rgb/9.png' not found"},
      {"# only comments\n", listing + ": lists no images"},
  };
  for (const auto& [text, expected] : cases) {
    write_text("rgb.txt", text);
    EXPECT_EQ(input_error_of([&] { open_frame_source(dir_.string()); }), expected);
  }
}

// --- EuRoC --------------------------------------------------------------------------------

// The cam0 sensor.yaml of EuRoC's MH_01_easy, verbatim in form.
const char* const kEurocSensorYaml = R"(%YAML:1.0
# General sensor definitions.
sensor_type: camera
comment: VI-Sensor cam0 (MT9M034)

# Sensor extrinsics wrt. the body-frame.
T_BS:
  cols: 4
  rows: 4
  data: [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,
         0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,
        -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,
         0.0, 0.0, 0.0, 1.0]

# Camera specific definitions.
rate_hz: 20
resolution: [64, 48]
camera_model: pinhole
intrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv
distortion_model: radial-tangential
distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
)";

class EurocTest : public FrameSourceTest {
 protected:
  void SetUp() override {
    FrameSourceTest::SetUp();
    write_png("mav0/cam0/data/1403636579763555584.png", pattern(0));
    write_png("mav0/cam0/data/1403636579813555456.png", pattern(1));
    csv_ = write_text("mav0/cam0/data.csv",
                      "#timestamp [ns],filename\n"
                      "1403636579763555584,1403636579763555584.png\r\n"
                      "1403636579813555456,1403636579813555456.png\n");
    yaml_ = write_text("mav0/cam0/sensor.yaml", kEurocSensorYaml);
  }
  std::string csv_, yaml_;
};

TEST_F(EurocTest, ReadsListingCalibrationAndGroundTruth) {
  fs::create_directories(dir_ / "mav0/state_groundtruth_estimate0");
  const std::string gt = write_text(
      "mav0/state_groundtruth_estimate0/data.csv",
      "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
      "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
      "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
      "b_a_RS_S_z [m s^-2]\n"
      "1403636580838555648,4.688319,-1.786938,0.783338,0.534108,-0.153029,-0.827383,-0.082152,"
      "-0.027876,0.033207,0.800006,-0.003172,0.021267,0.078502,-0.025266,0.136696,0.075593\n");
  auto source = open_frame_source(dir_.string());
  const SourceInfo& info = source->info();
  EXPECT_EQ(info.kind, SourceKind::euroc);
  EXPECT_EQ(info.timestamps, TimestampOrigin::listing);
  ASSERT_TRUE(info.calibration);
  EXPECT_EQ(info.calibration_path, yaml_);
  EXPECT_DOUBLE_EQ(info.calibration->fx, 458.654);
  EXPECT_DOUBLE_EQ(info.calibration->fy, 457.296);
  EXPECT_DOUBLE_EQ(info.calibration->cx, 367.215);
  EXPECT_DOUBLE_EQ(info.calibration->cy, 248.375);
  EXPECT_DOUBLE_EQ(info.calibration->k1, -0.28340811);
  EXPECT_DOUBLE_EQ(info.calibration->k2, 0.07395907);
  EXPECT_DOUBLE_EQ(info.calibration->p1, 0.00019359);
  EXPECT_DOUBLE_EQ(info.calibration->p2, 1.76187114e-05);
  EXPECT_EQ(info.calibration->width, 64);
  EXPECT_EQ(info.calibration->height, 48);
  EXPECT_DOUBLE_EQ(info.fps, 20);
  EXPECT_EQ(info.groundtruth_path, gt);
  EXPECT_EQ(info.groundtruth_format, GroundTruthFormat::euroc_csv);

  const std::vector<Frame> frames = read_all(source.get());
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_NEAR(frames[0].timestamp_s, 1403636579.763555584, 1e-6);
  EXPECT_NEAR(frames[1].timestamp_s - frames[0].timestamp_s, 0.049999872, 1e-6);
  EXPECT_EQ(frames[0].gray.type(), CV_8UC1);

  const Trajectory trajectory = read_euroc_groundtruth(gt);
  ASSERT_EQ(trajectory.size(), 1u);
  EXPECT_NEAR(trajectory[0].timestamp_s, 1403636580.838555648, 1e-6);
  EXPECT_DOUBLE_EQ(trajectory[0].position.x(), 4.688319);
  EXPECT_NEAR(trajectory[0].orientation.w(), 0.534108, 1e-5);  // w first in EuRoC
  EXPECT_NEAR(trajectory[0].orientation.z(), -0.082152, 1e-5);
}

TEST_F(EurocTest, ErrorsNameFileLineOrKey) {
  write_text("mav0/cam0/data.csv", "#timestamp [ns],filename\n1403636579763555584\n");
  EXPECT_EQ(input_error_of([&] { open_frame_source(dir_.string()); }),
            csv_ + ":2: expected 'timestamp_ns,filename'");
  write_text("mav0/cam0/data.csv", "#h\n1.5,a.png\n");
  EXPECT_EQ(input_error_of([&] { open_frame_source(dir_.string()); }),
            csv_ + ":2: timestamp '1.5' is not integer nanoseconds");
  write_text("mav0/cam0/data.csv", "#h\n1403636579763555584,missing.png\n");
  EXPECT_EQ(input_error_of([&] { open_frame_source(dir_.string()); }),
            csv_ + ":2: image 'data/missing.png' not found");

  std::string yaml = kEurocSensorYaml;
  yaml.replace(yaml.find("intrinsics:"), 11, "intrinsicz:");
  write_text("mav0/cam0/sensor.yaml", yaml);
  EXPECT_EQ(input_error_of([&] { open_frame_source(dir_.string()); }),
            yaml_ + ": key 'intrinsics': missing");
  yaml = kEurocSensorYaml;
  yaml.replace(yaml.find("radial-tangential"), 17, "equidistant");
  write_text("mav0/cam0/sensor.yaml", yaml);
  EXPECT_EQ(input_error_of([&] { open_frame_source(dir_.string()); }),
            yaml_ + ": key 'distortion_model': unsupported 'equidistant' (need radial-tangential)");
}

TEST_F(EurocTest, ImagesOfAnotherSizeThanTheCalibrationAreAnError) {
  std::string yaml = kEurocSensorYaml;
  yaml.replace(yaml.find("[64, 48]"), 8, "[752, 480]");
  write_text("mav0/cam0/sensor.yaml", yaml);
  const std::string message = input_error_of([&] { open_frame_source(dir_.string()); });
  EXPECT_NE(message.find("1403636579763555584.png: image is 64x48 but " + yaml_ + " is for 752x480"),
            std::string::npos)
      << message;
}

// --- the real video -----------------------------------------------------------------------

TEST(FrameSourceRealData, LabWallDecodesItsFirstFrames) {
  const fs::path folder = fs::path(data_dir()) / "lab_wall";
  if (!fs::exists(folder / "lab_wall.mp4")) {
    GTEST_SKIP() << (folder / "lab_wall.mp4").string() << " not found (set SRSLAM_DATA)";
  }
  // The folder form picks up its one video and calib.yaml; the file form is the bare video.
  for (const fs::path& path : {folder, folder / "lab_wall.mp4"}) {
    SCOPED_TRACE(path.string());
    auto source = open_frame_source(path.string());
    EXPECT_EQ(source->info().kind, SourceKind::video);
    EXPECT_EQ(source->info().image_size, cv::Size(640, 480));
    EXPECT_EQ(source->info().frame_count, 720);
    EXPECT_EQ(source->info().calibration.has_value(), path == folder);
    Frame frame;
    double last = -1;
    for (int i = 0; i < 10; ++i) {
      ASSERT_TRUE(source->next(&frame)) << "frame " << i;
      EXPECT_EQ(frame.gray.type(), CV_8UC1);
      EXPECT_EQ(frame.gray.size(), cv::Size(640, 480));
      EXPECT_GT(frame.timestamp_s, last);
      last = frame.timestamp_s;
    }
    EXPECT_NEAR(last, 9 / 30.0, 2e-3);
  }
}

}  // namespace
}  // namespace srslam
