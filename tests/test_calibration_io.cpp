#include "common/calibration_io.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "common/error.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

std::string data_dir() {
  if (const char* from_env = std::getenv("SRSLAM_DATA")) return from_env;
#ifdef SRSLAM_SOURCE_DIR
  return std::string(SRSLAM_SOURCE_DIR) + "/../shared/datasets";
#else
  return "../shared/datasets";
#endif
}


// A valid ORB-SLAM file; each test changes or drops one key.
const std::vector<std::pair<std::string, std::string>> kOrbSlamKeys = {
    {"Camera.type", "\"PinHole\""}, {"Camera.width", "640"},    {"Camera.height", "480"},
    {"Camera.fps", "30.0"},         {"Camera.fx", "525.06"},    {"Camera.fy", "524.25"},
    {"Camera.cx", "308.65"},        {"Camera.cy", "236.54"},    {"Camera.k1", "0.11"},
    {"Camera.k2", "-0.21"},         {"Camera.p1", "0.001"},     {"Camera.p2", "-0.002"},
    {"Camera.k3", "0.04"},
};

std::string orbslam_text(const std::map<std::string, std::string>& replaced = {},
                         const std::string& dropped = "") {
  std::string text = "%YAML:1.0\n";
  for (const auto& [key, value] : kOrbSlamKeys) {
    if (key == dropped) continue;
    const auto it = replaced.find(key);
    text += key + ": " + (it == replaced.end() ? value : it->second) + "\n";
  }
  return text;
}

class CalibrationIo : public TempDirTest {};

TEST_F(CalibrationIo, ReadsDeskCalibration) {
  const std::string path = data_dir() + "/desk/calib.yaml";
  if (!fs::exists(path)) GTEST_SKIP() << "dataset calibration not found at " << path;
  const CameraIntrinsics c = read_calibration(path);
  EXPECT_EQ(c.fx, 525.060143);
  EXPECT_EQ(c.fy, 524.245488);
  EXPECT_EQ(c.cx, 308.649343);
  EXPECT_EQ(c.cy, 236.536005);
  EXPECT_EQ(c.k1, 0.1117105);
  EXPECT_EQ(c.k2, -0.2132030);
  EXPECT_EQ(c.p1, 0.0);
  EXPECT_EQ(c.p2, 0.0);
  EXPECT_EQ(c.k3, 0.0435855);
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  EXPECT_EQ(c.fps, 30.0);
}

TEST_F(CalibrationIo, OptionalOrbSlamKeysDefault) {
  std::string text = orbslam_text({}, "Camera.k3");
  text = text.substr(0, text.find("Camera.fps")) + text.substr(text.find("Camera.fx"));
  const CameraIntrinsics c = read_calibration(write_text("no_k3.yaml", text));
  EXPECT_EQ(c.k3, 0.0);
  EXPECT_EQ(c.fps, 30.0);
  EXPECT_EQ(c.p2, -0.002);
  EXPECT_EQ(read_calibration(write_text("no_type.yaml", orbslam_text({}, "Camera.type"))).fx,
            525.06);
}

TEST_F(CalibrationIo, WriteThenReadIsExact) {
  CameraIntrinsics c;
  c.fx = 1000.0 / 3.0;
  c.fy = 1000.0 / 7.0;
  c.cx = 319.5000000000001;
  c.cy = -0.0;
  c.k1 = 1e-5 / 3.0;
  c.k2 = -0.2132030;
  c.p1 = 1e-300;
  c.p2 = -2.5e-17;
  c.k3 = 12345.678901234567;
  c.width = 1280;
  c.height = 1;
  c.fps = 29.97;
  const std::string path = (dir_ / "written.yaml").string();
  for (int pass = 0; pass < 2; ++pass) {  // the second pass replaces an existing file
    write_calibration(path, c);
    const CameraIntrinsics back = read_calibration(path);
    EXPECT_EQ(back.fx, c.fx);
    EXPECT_EQ(back.fy, c.fy);
    EXPECT_EQ(back.cx, c.cx);
    EXPECT_EQ(back.cy, c.cy);
    EXPECT_EQ(back.k1, c.k1);
    EXPECT_EQ(back.k2, c.k2);
    EXPECT_EQ(back.p1, c.p1);
    EXPECT_EQ(back.p2, c.p2);
    EXPECT_EQ(back.k3, c.k3);
    EXPECT_EQ(back.width, c.width);
    EXPECT_EQ(back.height, c.height);
    EXPECT_EQ(back.fps, c.fps);
    EXPECT_FALSE(fs::exists(path + ".tmp"));
    c.fps = 30.0;
  }
  std::ifstream in(path);
  std::string first_line;
  std::getline(in, first_line);
  EXPECT_EQ(first_line, "%YAML:1.0");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("Camera.type: \"PinHole\""), std::string::npos);
  EXPECT_NE(text.find("Camera.fps: 30.0\n"), std::string::npos);  // a real, not an int
}

TEST_F(CalibrationIo, WriteRejectsBadIntrinsicsAndUnwritablePaths) {
  CameraIntrinsics c;
  c.fx = 0;
  c.fy = 500;
  c.width = 640;
  c.height = 480;
  const std::string path = (dir_ / "bad.yaml").string();
  const std::string message = input_error_of([&] { write_calibration(path, c); });
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("Camera.fx"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(path));

  c.fx = 500;
  const std::string unwritable = (dir_ / "no_such_dir" / "calib.yaml").string();
  const std::string write_message = input_error_of([&] { write_calibration(unwritable, c); });
  EXPECT_NE(write_message.find(unwritable), std::string::npos) << write_message;
}

void write_opencv_calibration(const std::string& path, const cv::Mat& K, const cv::Mat& D,
                              bool with_width = true) {
  cv::FileStorage out(path, cv::FileStorage::WRITE);
  out << "camera_matrix" << K << "distortion_coefficients" << D;
  if (with_width) out << "image_width" << 752;
  out << "image_height" << 480 << "avg_reprojection_error" << 0.21;
}

const cv::Mat kOpenCvK = (cv::Mat_<double>(3, 3) << 458.654, 0, 367.215, 0, 457.296, 248.375, 0, 0, 1);

TEST_F(CalibrationIo, ReadsOpenCvCalibrationOutput) {
  const cv::Mat D5 = (cv::Mat_<double>(1, 5) << -0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.001);
  const std::vector<cv::Mat> layouts = {D5, D5.t(), D5.colRange(0, 4).clone()};
  for (size_t i = 0; i < layouts.size(); ++i) {
    const std::string path = (dir_ / ("opencv" + std::to_string(i) + ".yaml")).string();
    write_opencv_calibration(path, kOpenCvK, layouts[i]);
    const CameraIntrinsics c = read_calibration(path);
    EXPECT_EQ(c.fx, 458.654);
    EXPECT_EQ(c.fy, 457.296);
    EXPECT_EQ(c.cx, 367.215);
    EXPECT_EQ(c.cy, 248.375);
    EXPECT_EQ(c.k1, -0.28340811);
    EXPECT_EQ(c.k2, 0.07395907);
    EXPECT_EQ(c.p1, 0.00019359);
    EXPECT_EQ(c.p2, 1.76187114e-05);
    EXPECT_EQ(c.k3, layouts[i].total() == 5 ? 0.001 : 0.0);
    EXPECT_EQ(c.width, 752);
    EXPECT_EQ(c.height, 480);
    EXPECT_EQ(c.fps, 30.0);
  }
  // The rational model's vector is fine as long as its extra terms are zero.
  cv::Mat D8 = cv::Mat::zeros(1, 8, CV_64F);
  D8.at<double>(0, 0) = -0.2;
  write_opencv_calibration((dir_ / "d8.yaml").string(), kOpenCvK, D8);
  EXPECT_EQ(read_calibration((dir_ / "d8.yaml").string()).k1, -0.2);
}

TEST_F(CalibrationIo, RejectsBadOpenCvCalibration) {
  struct Case {
    std::string name, key;
    cv::Mat K, D;
    bool with_width;
  };
  const cv::Mat D5 = cv::Mat::zeros(1, 5, CV_64F);
  cv::Mat skewed = kOpenCvK.clone();
  skewed.at<double>(0, 1) = 0.5;
  cv::Mat zero_focal = kOpenCvK.clone();
  zero_focal.at<double>(1, 1) = 0;
  cv::Mat nan_centre = kOpenCvK.clone();
  nan_centre.at<double>(0, 2) = std::nan("");
  cv::Mat rational = cv::Mat::zeros(1, 8, CV_64F);
  rational.at<double>(0, 6) = 0.01;
  const std::vector<Case> cases = {
      {"k_2x3.yaml", "camera_matrix", kOpenCvK.rowRange(0, 2).clone(), D5, true},
      {"skew.yaml", "camera_matrix", skewed, D5, true},
      {"zero_focal.yaml", "camera_matrix", zero_focal, D5, true},
      {"nan_centre.yaml", "camera_matrix", nan_centre, D5, true},
      {"d3.yaml", "distortion_coefficients", kOpenCvK, cv::Mat::zeros(1, 3, CV_64F), true},
      {"d2x5.yaml", "distortion_coefficients", kOpenCvK, cv::Mat::zeros(2, 5, CV_64F), true},
      {"rational.yaml", "distortion_coefficients", kOpenCvK, rational, true},
      {"no_width.yaml", "image_width", kOpenCvK, D5, false},
  };
  for (const Case& bad : cases) {
    const std::string path = (dir_ / bad.name).string();
    write_opencv_calibration(path, bad.K, bad.D, bad.with_width);
    const std::string message = input_error_of([&] { read_calibration(path); });
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find("'" + bad.key + "'"), std::string::npos) << message;
  }
  const std::string not_a_matrix = write_text("not_matrix.yaml",
      "%YAML:1.0\ncamera_matrix: 5\ndistortion_coefficients: [0, 0, 0, 0]\n"
      "image_width: 640\nimage_height: 480\n");
  const std::string message = input_error_of([&] { read_calibration(not_a_matrix); });
  EXPECT_NE(message.find("'camera_matrix'"), std::string::npos) << message;
}

// A Kalibr camchain as Kalibr writes it (no %YAML directive, a second camera, extrinsics): cam0
// is the calibration, and the same camera as the OpenCV file above.
const char* kKalibrCamchain =
    "cam0:\n"
    "  T_cam_imu:\n"
    "  - [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975]\n"
    "  - [0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768]\n"
    "  - [-0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949]\n"
    "  - [0.0, 0.0, 0.0, 1.0]\n"
    "  cam_overlaps: [1]\n"
    "  camera_model: pinhole\n"
    "  distortion_coeffs: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n"
    "  distortion_model: radtan\n"
    "  intrinsics: [458.654, 457.296, 367.215, 248.375]\n"
    "  resolution: [752, 480]\n"
    "  rostopic: /cam0/image_raw\n"
    "  timeshift_cam_imu: 0.0\n"
    "cam1:\n"
    "  camera_model: pinhole\n"
    "  intrinsics: [457.587, 456.134, 379.999, 255.238]\n"
    "  resolution: [752, 480]\n";

TEST_F(CalibrationIo, ReadsKalibrCamchain) {
  const CameraIntrinsics c = read_calibration(write_text("camchain.yaml", kKalibrCamchain));
  const std::string opencv = (dir_ / "opencv.yaml").string();
  write_opencv_calibration(opencv, kOpenCvK,
                           (cv::Mat_<double>(1, 4) << -0.28340811, 0.07395907, 0.00019359, 1.76187114e-05));
  const CameraIntrinsics o = read_calibration(opencv);
  for (const auto& [a, b] : std::vector<std::pair<double, double>>{
           {c.fx, o.fx}, {c.fy, o.fy}, {c.cx, o.cx}, {c.cy, o.cy}, {c.k1, o.k1}, {c.k2, o.k2}, {c.p1, o.p1},
           {c.p2, o.p2}, {c.k3, 0.0}, {c.fps, 30.0}})
    EXPECT_EQ(a, b);
  EXPECT_EQ(c.width, 752);
  EXPECT_EQ(c.height, 480);
}

TEST_F(CalibrationIo, RejectsBadKalibrCamchain) {
  const std::string good = kKalibrCamchain;
  const auto with = [&](const std::string& from, const std::string& to) {
    std::string text = good;
    text.replace(text.find(from), from.size(), to);
    return text;
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {with("camera_model: pinhole", "camera_model: omni"), "cam0.camera_model"},
      {with("distortion_model: radtan", "distortion_model: equidistant"), "cam0.distortion_model"},
      {with("intrinsics: [458.654, 457.296, 367.215, 248.375]", "intrinsics: [458.654, 457.296, 367.215]"),
       "cam0.intrinsics"},
      {with("intrinsics: [458.654,", "intrinsics: [-458.654,"), "cam0.intrinsics"},
      {with("distortion_coeffs: [-0.28340811,", "distortion_coeffs: [abc,"), "cam0.distortion_coeffs"},
      {with("resolution: [752, 480]", "resolution: [752.5, 480]"), "cam0.resolution"},
      {with("  resolution: [752, 480]\n  rostopic", "  rostopic"), "cam0.resolution"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string path = write_text("bad" + std::to_string(i) + ".yaml", cases[i].first);
    const std::string message = input_error_of([&] { read_calibration(path); });
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find("'" + cases[i].second + "'"), std::string::npos) << message;
  }
  // yaml-cpp recurses per level: a deeply nested file is refused before it is parsed.
  const std::string deep = write_text("deep.yaml", "cam0:\n  intrinsics: " + std::string(100000, '[') + "\n");
  EXPECT_NE(input_error_of([&] { read_calibration(deep); }).find("nested deeper"), std::string::npos);
  const std::string broken = write_text("broken.yaml", "cam0:\n  intrinsics: [1, 2\n  resolution: {\n");
  EXPECT_NE(input_error_of([&] { read_calibration(broken); }).find(broken + ":"), std::string::npos);
}

// Found by fuzz_calibration: OpenCV allocates rows x cols before it counts the data, so a
// damaged size asked for 25 GB; a string for rows would have been read as INT_MAX.
TEST_F(CalibrationIo, MatrixSizeIsCheckedAgainstItsData) {
  const std::vector<std::pair<std::string, std::string>> sizes = {
      {"rows: 60000000", "cols: 3"}, {"rows: 100000", "cols: 100000"}, {"rows: \"3\"", "cols: 3"}};
  for (size_t i = 0; i < sizes.size(); ++i) {
    const std::string path = write_text("size" + std::to_string(i) + ".yaml",
        "%YAML:1.0\nimage_width: 640\nimage_height: 480\n"
        "camera_matrix: !!opencv-matrix\n   " + sizes[i].first + "\n   " + sizes[i].second +
        "\n   dt: d\n   data: [ 525., 0., 319.5, 0., 525., 239.5, 0., 0., 1. ]\n"
        "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n"
        "   data: [ 0., 0., 0., 0. ]\n");
    const std::string message = input_error_of([&] { read_calibration(path); });
    EXPECT_NE(message.find(path + ": key 'camera_matrix'"), std::string::npos) << message;
  }
}

// Found by fuzz_calibration: OpenCV's parser threw std::length_error, not a cv::Exception.
TEST_F(CalibrationIo, ParserFailureOutsideOpenCvExceptionsNamesThePath) {
  const std::string path = write_text("damaged_key.yaml", "%YAML:1.\n d:d\n :");
  const std::string message = input_error_of([&] { read_calibration(path); });
  EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << message;
}

TEST_F(CalibrationIo, RejectsBadOrbSlamValues) {
  struct Case {
    std::string key, replacement;  // empty replacement: drop the key
  };
  const std::vector<Case> cases = {
      {"Camera.fx", ""},          {"Camera.k1", ""},          {"Camera.width", ""},
      {"Camera.cy", ""},          {"Camera.fx", "0"},         {"Camera.fy", "-1.5"},
      {"Camera.height", "-480"},  {"Camera.width", "640.5"},  {"Camera.fx", ".nan"},
      {"Camera.cx", ".inf"},      {"Camera.k2", "abc"},       {"Camera.p1", "\"0.1\""},
      {"Camera.fps", "0"},        {"Camera.height", "many"},  {"Camera.type", "\"KannalaBrandt8\""},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const Case& bad = cases[i];
    const std::string text = bad.replacement.empty()
                                 ? orbslam_text({}, bad.key)
                                 : orbslam_text({{bad.key, bad.replacement}});
    const std::string path = write_text("bad" + std::to_string(i) + ".yaml", text);
    const std::string message = input_error_of([&] { read_calibration(path); });
    EXPECT_NE(message.find(path + ": key '" + bad.key + "'"), std::string::npos)
        << bad.key << " = " << bad.replacement << ": " << message;
  }
}

TEST_F(CalibrationIo, RejectsUnreadableFiles) {
  const std::vector<std::string> paths = {
      write_text("garbage.yaml", "this is { not yaml [[ \x01\x02 :::\n"),
      write_text("garbage.txt", "just some words\nmore words\n"),
      write_text("empty.yaml", ""),
      (dir_ / "missing.yaml").string(),
      dir_.string(),
  };
  for (const std::string& path : paths) {
    const std::string message = input_error_of([&] { read_calibration(path); });
    EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << message;
  }
  // Valid YAML with neither format's keys.
  const std::string other = write_text("other.yaml", "%YAML:1.0\nfoo: 1\n");
  const std::string message = input_error_of([&] { read_calibration(other); });
  EXPECT_NE(message.find(other + ": key 'Camera.fx': missing"), std::string::npos) << message;
}

}  // namespace
}  // namespace srslam
