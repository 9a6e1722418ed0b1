#include "common/kalibr_camchain.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include "common/error.hpp"

namespace srslam {

namespace {

constexpr size_t kMaxCamchainBytes = 1 << 20;
// yaml-cpp recurses once per level of nesting; a camchain has three, so a deep file is refused
// before it can exhaust the stack.
constexpr int kMaxNesting = 32;

[[noreturn]] void fail(const std::string& path, const std::string& key, const std::string& problem) {
  throw InputError(path + ": key 'cam0." + key + "': " + problem);
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open calibration file");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The deepest nesting of flow brackets or of indentation (in steps of one column, the worst case).
int nesting_of(const std::string& text) {
  int depth = 0, deepest = 0;
  size_t column = 0;
  bool line_start = true;
  for (const char c : text) {
    if (c == '\n') {
      line_start = true;
      column = 0;
      continue;
    }
    if (line_start && (c == ' ' || c == '-')) {
      ++column;
      deepest = std::max(deepest, static_cast<int>(column));
      continue;
    }
    line_start = false;
    if (c == '[' || c == '{') deepest = std::max(deepest, ++depth);
    if ((c == ']' || c == '}') && depth > 0) --depth;
  }
  return deepest;
}

std::string text_of(const std::string& path, const YAML::Node& cam0, const std::string& key) {
  const YAML::Node n = cam0[key];
  if (!n) fail(path, key, "missing");
  if (!n.IsScalar()) fail(path, key, "not a string");
  return n.Scalar();
}

std::vector<double> numbers_of(const std::string& path, const YAML::Node& cam0, const std::string& key, size_t count) {
  const YAML::Node n = cam0[key];
  if (!n) fail(path, key, "missing");
  if (!n.IsSequence() || n.size() != count) fail(path, key, "expected a list of " + std::to_string(count) + " numbers");
  std::vector<double> out;
  for (const YAML::Node& v : n) {
    double x = 0;
    if (!v.IsScalar() || !YAML::convert<double>::decode(v, x))
      fail(path, key, "not a number (got '" + (v.IsScalar() ? v.Scalar() : std::string("a list")) + "')");
    if (!std::isfinite(x)) fail(path, key, "not finite (got " + v.Scalar() + ")");
    out.push_back(x);
  }
  return out;
}

}  // namespace

bool is_kalibr_camchain(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  for (int lines = 0; lines < 10000 && std::getline(in, line); ++lines)
    if (line.rfind("cam0:", 0) == 0 && line.find_first_not_of(" \t\r", 5) == std::string::npos) return true;
  return false;
}

CameraIntrinsics read_kalibr_camchain(const std::string& path) {
  const std::string text = read_text(path);
  if (text.size() > kMaxCamchainBytes)
    throw InputError(path + ": " + std::to_string(text.size()) + " bytes is too long for a Kalibr camchain");
  if (text.find('\0') != std::string::npos) throw InputError(path + ": calibration file is not a text file (a NUL byte)");
  if (nesting_of(text) > kMaxNesting)
    throw InputError(path + ": nested deeper than " + std::to_string(kMaxNesting) + " levels; not a Kalibr camchain");
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(path + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML (" + e.msg + ")");
  }
  const YAML::Node cam0 = root.IsMap() ? root["cam0"] : YAML::Node();
  if (!cam0 || !cam0.IsMap()) throw InputError(path + ": key 'cam0': missing or not a map of the camera's keys");
  const std::string model = text_of(path, cam0, "camera_model");
  if (model != "pinhole") fail(path, "camera_model", "unsupported camera model '" + model + "' (only pinhole)");
  const std::string distortion = text_of(path, cam0, "distortion_model");
  if (distortion != "radtan" && distortion != "none")
    fail(path, "distortion_model",
         "unsupported distortion model '" + distortion + "' (radtan or none; equidistant is a fisheye model)");
  const std::vector<double> k = numbers_of(path, cam0, "intrinsics", 4);
  const std::vector<double> size = numbers_of(path, cam0, "resolution", 2);
  CameraIntrinsics c;
  c.fx = k[0];
  c.fy = k[1];
  c.cx = k[2];
  c.cy = k[3];
  if (!(c.fx > 0) || !(c.fy > 0)) fail(path, "intrinsics", "focal lengths fu and fv must be positive");
  if (distortion == "radtan") {
    const std::vector<double> d = numbers_of(path, cam0, "distortion_coeffs", 4);
    c.k1 = d[0];
    c.k2 = d[1];
    c.p1 = d[2];
    c.p2 = d[3];
  }
  for (const double v : size)
    if (!(v >= 1 && v <= 1e6) || v != std::floor(v)) fail(path, "resolution", "must be two positive integers [width, height]");
  c.width = static_cast<int>(size[0]);
  c.height = static_cast<int>(size[1]);
  c.fps = 30.0;
  return c;
}

}  // namespace srslam
