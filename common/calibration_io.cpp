#include "common/calibration_io.hpp"


#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>

#include <opencv2/core.hpp>

#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "common/file_storage_open.hpp"
#include "common/kalibr_camchain.hpp"

namespace srslam {
namespace {

enum class Need { required, optional };
enum class Sign { any, positive };

std::string number_text(double value) {
  if (std::isnan(value)) return "nan";  // OpenCV parses .nan as -nan; the sign is noise
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.17g", value);
  return buffer;
}

[[noreturn]] void fail_key(const std::string& path, const std::string& key,
                           const std::string& problem) {
  throw InputError(path + ": key '" + key + "': " + problem);
}

void check_value(const std::string& path, const std::string& key, double value, Sign sign) {
  if (!std::isfinite(value)) fail_key(path, key, "not finite (got " + number_text(value) + ")");
  if (sign == Sign::positive && !(value > 0)) {
    fail_key(path, key, "must be positive (got " + number_text(value) + ")");
  }
}

// Reads from a parsed cv::FileStorage and reports every problem against the file and key.
class Fields {
 public:
  Fields(const std::string& path, const cv::FileNode& root) : path_(path), root_(root) {}

  bool has(const std::string& key) const { return !root_[key].isNone(); }

  double real(const std::string& key, Need need, Sign sign, double fallback = 0) const {
    const cv::FileNode node = root_[key];
    if (node.isNone()) {
      if (need == Need::required) fail_key(path_, key, "missing");
      return fallback;
    }
    if (!node.isReal() && !node.isInt()) fail_key(path_, key, "not a number" + shown(node));
    const double value = static_cast<double>(node);
    check_value(path_, key, value, sign);
    return value;
  }

  int integer(const std::string& key, Sign sign) const {
    const cv::FileNode node = root_[key];
    if (node.isNone()) fail_key(path_, key, "missing");
    int value = 0;
    if (node.isInt()) {
      value = static_cast<int>(node);
    } else if (node.isReal()) {
      // "640.0" is an integer written by a tool that only knows doubles; 640.5 is not.
      const double real_value = static_cast<double>(node);
      if (!(std::isfinite(real_value) && real_value == std::floor(real_value) &&
            std::abs(real_value) <= std::numeric_limits<int>::max())) {
        fail_key(path_, key, "not an integer (got " + number_text(real_value) + ")");
      }
      value = static_cast<int>(real_value);
    } else {
      fail_key(path_, key, "not an integer" + shown(node));
    }
    if (sign == Sign::positive && value <= 0) {
      fail_key(path_, key, "must be positive (got " + std::to_string(value) + ")");
    }
    return value;
  }

  std::string text(const std::string& key) const {
    const cv::FileNode node = root_[key];
    if (!node.isString()) fail_key(path_, key, "not a string");
    return static_cast<std::string>(node);
  }

  cv::Mat matrix(const std::string& key) const {
    const cv::FileNode node = root_[key];
    if (node.isNone()) fail_key(path_, key, "missing");
    cv::Mat value;
    if (node.isMap()) {
      // OpenCV allocates rows x cols before it counts the data, so a damaged size in a small
      // file would ask for gigabytes (or INT_MAX rows for a non-integer): check both first.
      const cv::FileNode rows = node["rows"], cols = node["cols"];
      if (!rows.isInt() || !cols.isInt())
        fail_key(path_, key, "not a matrix (rows and cols must be integers)");
      const long long elements =
          static_cast<long long>(static_cast<int>(rows)) * static_cast<int>(cols);
      const size_t values = node["data"].size();
      if (elements > static_cast<long long>(values))
        fail_key(path_, key, "rows x cols is " + std::to_string(elements) + " but data has " +
                                 std::to_string(values) + " values");
    }
    try {
      if (node.isMap()) node >> value;
    } catch (const cv::Exception& e) {
      fail_key(path_, key, "not a matrix (" + e.err + ")");
    }
    if (value.empty()) fail_key(path_, key, "not a matrix (expected !!opencv-matrix)");
    if (value.channels() != 1) fail_key(path_, key, "matrix must have one channel");
    cv::Mat as_double;
    value.convertTo(as_double, CV_64F);
    for (int r = 0; r < as_double.rows; ++r) {
      for (int c = 0; c < as_double.cols; ++c) {
        const double element = as_double.at<double>(r, c);
        if (!std::isfinite(element)) {
          fail_key(path_, key, "element (" + std::to_string(r) + "," + std::to_string(c) +
                                   ") not finite (got " + number_text(element) + ")");
        }
      }
    }
    return as_double;
  }

  const std::string& path() const { return path_; }

 private:
  static std::string shown(const cv::FileNode& node) {
    return node.isString() ? " (got '" + static_cast<std::string>(node) + "')" : "";
  }

  const std::string& path_;
  cv::FileNode root_;
};

CameraIntrinsics read_orbslam_format(const Fields& f) {
  if (f.has("Camera.type")) {
    const std::string type = f.text("Camera.type");
    if (type != "PinHole" && type != "pinhole" && type != "Pinhole") {
      // A fisheye (KannalaBrandt8) file read as radial-tangential would be silently wrong.
      fail_key(f.path(), "Camera.type", "unsupported camera model '" + type + "' (only PinHole)");
    }
  }
  CameraIntrinsics c;
  c.fx = f.real("Camera.fx", Need::required, Sign::positive);
  c.fy = f.real("Camera.fy", Need::required, Sign::positive);
  c.cx = f.real("Camera.cx", Need::required, Sign::any);
  c.cy = f.real("Camera.cy", Need::required, Sign::any);
  c.k1 = f.real("Camera.k1", Need::required, Sign::any);
  c.k2 = f.real("Camera.k2", Need::required, Sign::any);
  c.p1 = f.real("Camera.p1", Need::required, Sign::any);
  c.p2 = f.real("Camera.p2", Need::required, Sign::any);
  c.k3 = f.real("Camera.k3", Need::optional, Sign::any, 0.0);
  c.width = f.integer("Camera.width", Sign::positive);
  c.height = f.integer("Camera.height", Sign::positive);
  c.fps = f.real("Camera.fps", Need::optional, Sign::positive, 30.0);
  return c;
}

CameraIntrinsics read_opencv_format(const Fields& f) {
  const std::string& path = f.path();
  const cv::Mat K = f.matrix("camera_matrix");
  if (K.rows != 3 || K.cols != 3) {
    fail_key(path, "camera_matrix",
             "expected 3x3, got " + std::to_string(K.rows) + "x" + std::to_string(K.cols));
  }
  CameraIntrinsics c;
  c.fx = K.at<double>(0, 0);
  c.fy = K.at<double>(1, 1);
  c.cx = K.at<double>(0, 2);
  c.cy = K.at<double>(1, 2);
  if (!(c.fx > 0) || !(c.fy > 0)) {
    fail_key(path, "camera_matrix", "focal lengths must be positive (got fx " +
                                        number_text(c.fx) + ", fy " + number_text(c.fy) + ")");
  }
  const double scale = std::max(c.fx, c.fy);
  if (std::abs(K.at<double>(0, 1)) > 1e-12 * scale) {
    fail_key(path, "camera_matrix", "non-zero skew is not supported (got " +
                                        number_text(K.at<double>(0, 1)) + ")");
  }
  if (K.at<double>(1, 0) != 0 || K.at<double>(2, 0) != 0 || K.at<double>(2, 1) != 0 ||
      K.at<double>(2, 2) != 1) {
    fail_key(path, "camera_matrix", "not of the form [fx 0 cx; 0 fy cy; 0 0 1]");
  }

  const cv::Mat D = f.matrix("distortion_coefficients");
  const int count = static_cast<int>(D.total());
  if ((D.rows != 1 && D.cols != 1) ||
      (count != 4 && count != 5 && count != 8 && count != 12 && count != 14)) {
    fail_key(path, "distortion_coefficients",
             "expected a vector of 4 or 5 coefficients, got " + std::to_string(D.rows) + "x" +
                 std::to_string(D.cols));
  }
  const cv::Mat d = D.reshape(1, 1);
  for (int i = 5; i < count; ++i) {
    if (d.at<double>(0, i) != 0) {
      fail_key(path, "distortion_coefficients",
               "rational, thin-prism and tilt terms (index 5 and up) are not supported");
    }
  }
  c.k1 = d.at<double>(0, 0);
  c.k2 = d.at<double>(0, 1);
  c.p1 = d.at<double>(0, 2);
  c.p2 = d.at<double>(0, 3);
  c.k3 = count >= 5 ? d.at<double>(0, 4) : 0.0;
  c.width = f.integer("image_width", Sign::positive);
  c.height = f.integer("image_height", Sign::positive);
  c.fps = 30.0;
  return c;
}

// Reals always carry a '.' or an exponent so that strict readers (ORB-SLAM3 checks isReal())
// do not see an integer.
std::string real_text(double value) {
  std::string text = number_text(value);
  if (text.find_first_of(".eEni") == std::string::npos) text += ".0";
  return text;
}

}  // namespace

CameraIntrinsics read_calibration(const std::string& path) {
  // OpenCV's YAML reader refuses the block sequences Kalibr writes (`- [...]` under a key).
  if (is_kalibr_camchain(path)) return read_kalibr_camchain(path);
  cv::FileStorage storage;
  open_settings_storage(storage, path, "calibration file");

  const cv::FileNode root = storage.root();
  const Fields fields(path, root);
  try {
    if (fields.has("camera_matrix")) return read_opencv_format(fields);
    bool has_camera_key = false;
    if (root.isMap()) {
      for (const std::string& key : root.keys()) {
        has_camera_key = has_camera_key || key.rfind("Camera.", 0) == 0;
      }
    }
    if (!has_camera_key) {
      fail_key(path, "Camera.fx",
               "missing (expected ORB-SLAM 'Camera.*' keys, OpenCV 'camera_matrix' or a Kalibr camchain's 'cam0')");
    }
    return read_orbslam_format(fields);
  } catch (const cv::Exception& e) {
    throw InputError(path + ": unreadable calibration value (OpenCV: " + e.err + ")");
  }
}

void write_calibration(const std::string& path, const CameraIntrinsics& c) {
  check_value(path, "Camera.fx", c.fx, Sign::positive);
  check_value(path, "Camera.fy", c.fy, Sign::positive);
  check_value(path, "Camera.cx", c.cx, Sign::any);
  check_value(path, "Camera.cy", c.cy, Sign::any);
  check_value(path, "Camera.k1", c.k1, Sign::any);
  check_value(path, "Camera.k2", c.k2, Sign::any);
  check_value(path, "Camera.p1", c.p1, Sign::any);
  check_value(path, "Camera.p2", c.p2, Sign::any);
  check_value(path, "Camera.k3", c.k3, Sign::any);
  check_value(path, "Camera.fps", c.fps, Sign::positive);
  check_value(path, "Camera.width", c.width, Sign::positive);
  check_value(path, "Camera.height", c.height, Sign::positive);

  std::string out =
      "%YAML:1.0\n"
      "# Pinhole + OpenCV radial-tangential distortion (k1 k2 p1 p2 k3). Pixel coordinates\n"
      "# follow OpenCV: the centre of the top-left pixel is (0, 0).\n"
      "Camera.type: \"PinHole\"\n";
  out += "Camera.width: " + std::to_string(c.width) + "\n";
  out += "Camera.height: " + std::to_string(c.height) + "\n";
  out += "Camera.fps: " + real_text(c.fps) + "\n";
  out += "Camera.fx: " + real_text(c.fx) + "\n";
  out += "Camera.fy: " + real_text(c.fy) + "\n";
  out += "Camera.cx: " + real_text(c.cx) + "\n";
  out += "Camera.cy: " + real_text(c.cy) + "\n";
  out += "Camera.k1: " + real_text(c.k1) + "\n";
  out += "Camera.k2: " + real_text(c.k2) + "\n";
  out += "Camera.p1: " + real_text(c.p1) + "\n";
  out += "Camera.p2: " + real_text(c.p2) + "\n";
  out += "Camera.k3: " + real_text(c.k3) + "\n";
  write_file_atomically(path, out);
}

}  // namespace srslam
