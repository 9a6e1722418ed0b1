#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include <opencv2/core.hpp>

#include "common/error.hpp"
#include "common/file_storage_open.hpp"
#include "datasets/image_sequence_source.hpp"
#include "datasets/layout_sources.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

std::string trimmed(const std::string& text) {
  const auto not_space = [](unsigned char c) { return !std::isspace(c); };
  const auto begin = std::find_if(text.begin(), text.end(), not_space);
  const auto end = std::find_if(text.rbegin(), text.rend(), not_space).base();
  return begin < end ? std::string(begin, end) : std::string();
}

std::vector<std::string> split_commas(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream stream(line);
  std::string field;
  while (std::getline(stream, field, ',')) fields.push_back(trimmed(field));
  return fields;
}

// EuRoC times are integer nanoseconds; going through long long keeps them exact up to the
// final division.
bool parse_nanoseconds(const std::string& text, double* seconds) {
  if (text.empty() || text.size() > 19 ||
      !std::all_of(text.begin(), text.end(), [](unsigned char c) { return std::isdigit(c); })) {
    return false;
  }
  *seconds = static_cast<double>(std::strtoll(text.c_str(), nullptr, 10)) * 1e-9;
  return true;
}

bool parse_finite(const std::string& text, double* value) {
  char* end = nullptr;
  *value = std::strtod(text.c_str(), &end);
  return end != text.c_str() && *end == '\0' && std::isfinite(*value);
}

// Calls on_line(fields, line_number) for each data line of a EuRoC csv ('#' header lines and
// blank lines skipped; a trailing '\r' from Windows line ends tolerated).
template <typename OnLine>
void for_each_csv_line(const std::string& path, OnLine on_line) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open");
  std::string line;
  long number = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::string text = trimmed(line);
    if (text.empty() || text[0] == '#') continue;
    on_line(split_commas(text), number);
  }
}

// The keys of sensor.yaml as plain numbers. cv::FileStorage reads EuRoC's files (they start
// with %YAML:1.0); a file it rejects is read by a minimal "key: value" / "key: [a, b]" scan,
// enough for the four keys we need, since such files are often hand-edited copies.
class SensorYaml {
 public:
  explicit SensorYaml(const std::string& path) : path_(path) {
    try {
      open_settings_storage(storage_, path, "sensor file");
    } catch (const InputError&) {
      storage_.release();
    }
    if (!storage_.isOpened()) scan();
  }

  std::vector<double> numbers(const std::string& key, size_t count) const {
    std::vector<double> values;
    if (storage_.isOpened()) {
      const cv::FileNode node = storage_[key];
      if (node.isNone()) fail(key, "missing");
      if (node.isSeq()) {
        for (const cv::FileNode& item : node) {
          if (!item.isReal() && !item.isInt()) fail(key, "not a list of numbers");
          values.push_back(static_cast<double>(item));
        }
      } else if (node.isReal() || node.isInt()) {
        values.push_back(static_cast<double>(node));
      } else {
        fail(key, "not a number");
      }
    } else {
      const auto found = scanned_.find(key);
      if (found == scanned_.end()) fail(key, "missing");
      std::string text = found->second;
      std::replace(text.begin(), text.end(), '[', ' ');
      std::replace(text.begin(), text.end(), ']', ' ');
      for (const std::string& field : split_commas(text)) {
        double value = 0;
        if (!parse_finite(field, &value)) fail(key, "'" + field + "' is not a number");
        values.push_back(value);
      }
    }
    if (values.size() != count) {
      fail(key, "expected " + std::to_string(count) + " values, got " + std::to_string(values.size()));
    }
    for (double v : values) {
      if (!std::isfinite(v)) fail(key, "not finite");
    }
    return values;
  }

  // Empty when the key is absent.
  std::string text(const std::string& key) const {
    if (storage_.isOpened()) {
      const cv::FileNode node = storage_[key];
      return node.isString() ? static_cast<std::string>(node) : std::string();
    }
    const auto found = scanned_.find(key);
    return found == scanned_.end() ? std::string() : found->second;
  }

  [[noreturn]] void fail(const std::string& key, const std::string& problem) const {
    throw InputError(path_ + ": key '" + key + "': " + problem);
  }

 private:
  void scan() {
    std::ifstream in(path_);
    if (!in) throw InputError(path_ + ": cannot open");
    std::string line;
    std::string pending_key;  // a list continued on following lines
    while (std::getline(in, line)) {
      const size_t hash = line.find('#');
      if (hash != std::string::npos) line.erase(hash);
      if (!pending_key.empty()) {
        scanned_[pending_key] += line;
        if (line.find(']') != std::string::npos) pending_key.clear();
        continue;
      }
      if (line.empty() || std::isspace(static_cast<unsigned char>(line[0])) || line[0] == '%') continue;
      const size_t colon = line.find(':');
      if (colon == std::string::npos) continue;
      const std::string key = trimmed(line.substr(0, colon));
      std::string value = trimmed(line.substr(colon + 1));
      if (value.size() >= 2 && value.front() == '"' && value.back() == '"') value = value.substr(1, value.size() - 2);
      scanned_[key] = value;
      if (value.find('[') != std::string::npos && value.find(']') == std::string::npos) pending_key = key;
    }
  }

  std::string path_;
  cv::FileStorage storage_;
  std::map<std::string, std::string> scanned_;
};

}  // namespace

CameraIntrinsics read_euroc_sensor_yaml(const std::string& path) {
  if (!fs::is_regular_file(path)) throw InputError(path + ": cannot open");
  const SensorYaml yaml(path);
  const std::string model = yaml.text("camera_model");
  if (!model.empty() && model != "pinhole") yaml.fail("camera_model", "unsupported '" + model + "' (need pinhole)");
  const std::string distortion = yaml.text("distortion_model");
  if (!distortion.empty() && distortion != "radial-tangential") {
    yaml.fail("distortion_model", "unsupported '" + distortion + "' (need radial-tangential)");
  }
  const std::vector<double> k = yaml.numbers("intrinsics", 4);
  const std::vector<double> d = yaml.numbers("distortion_coefficients", 4);
  const std::vector<double> size = yaml.numbers("resolution", 2);
  const std::vector<double> rate = yaml.numbers("rate_hz", 1);
  if (!(k[0] > 0) || !(k[1] > 0)) yaml.fail("intrinsics", "focal lengths must be positive");
  for (double s : size) {
    if (!(s >= 1) || s != std::floor(s)) yaml.fail("resolution", "must be positive integers");
  }
  if (!(rate[0] > 0)) yaml.fail("rate_hz", "must be positive");
  CameraIntrinsics c;
  c.fx = k[0];
  c.fy = k[1];
  c.cx = k[2];
  c.cy = k[3];
  c.k1 = d[0];
  c.k2 = d[1];
  c.p1 = d[2];
  c.p2 = d[3];
  c.width = static_cast<int>(size[0]);
  c.height = static_cast<int>(size[1]);
  c.fps = rate[0];
  return c;
}

Trajectory read_euroc_groundtruth(const std::string& path) {
  Trajectory trajectory;
  for_each_csv_line(path, [&](const std::vector<std::string>& fields, long line) {
    const std::string at = where(path, line);
    // timestamp, p x y z, q w x y z, then velocity and biases (ignored).
    if (fields.size() < 8) throw InputError(at + ": expected at least 8 comma-separated fields");
    StampedPose pose;
    if (!parse_nanoseconds(fields[0], &pose.timestamp_s)) {
      throw InputError(at + ": timestamp '" + fields[0] + "' is not integer nanoseconds");
    }
    double v[7];
    for (int i = 0; i < 7; ++i) {
      if (!parse_finite(fields[static_cast<size_t>(i) + 1], &v[i])) {
        throw InputError(at + ": field " + std::to_string(i + 2) + " '" + fields[static_cast<size_t>(i) + 1] +
                         "' is not a finite number");
      }
    }
    pose.position = Eigen::Vector3d(v[0], v[1], v[2]);
    const Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
    if (std::abs(q.norm() - 1.0) > 1e-3) throw InputError(at + ": quaternion is not unit length");
    pose.orientation = q.normalized();
    if (!trajectory.empty() && !(pose.timestamp_s > trajectory.back().timestamp_s)) {
      throw InputError(at + ": timestamp does not increase");
    }
    trajectory.push_back(pose);
  });
  return trajectory;
}

std::unique_ptr<FrameSource> open_euroc_folder(const std::string& dir,
                                               const FrameSourceOptions& options) {
  SourceInfo info;
  info.kind = SourceKind::euroc;
  info.path = dir;
  info.timestamps = TimestampOrigin::listing;
  const fs::path cam = fs::path(dir) / "mav0" / "cam0";
  const std::string listing = (cam / "data.csv").string();
  info.calibration_path = (cam / "sensor.yaml").string();
  info.calibration = read_euroc_sensor_yaml(info.calibration_path);

  std::vector<ImageEntry> entries;
  for_each_csv_line(listing, [&](const std::vector<std::string>& fields, long line) {
    const std::string at = where(listing, line);
    if (fields.size() != 2 || fields[1].empty()) throw InputError(at + ": expected 'timestamp_ns,filename'");
    double t = 0;
    if (!parse_nanoseconds(fields[0], &t)) {
      throw InputError(at + ": timestamp '" + fields[0] + "' is not integer nanoseconds");
    }
    if (!entries.empty() && !(t > entries.back().timestamp_s)) {
      throw InputError(at + ": timestamp " + fields[0] + " does not increase");
    }
    const std::string image = (cam / "data" / fields[1]).string();
    if (!fs::is_regular_file(image)) throw InputError(at + ": image 'data/" + fields[1] + "' not found");
    entries.push_back({image, t, at});
  });
  if (entries.empty()) throw InputError(listing + ": lists no images");

  const std::string groundtruth =
      (fs::path(dir) / "mav0" / "state_groundtruth_estimate0" / "data.csv").string();
  if (fs::is_regular_file(groundtruth)) {
    info.groundtruth_path = groundtruth;
    info.groundtruth_format = GroundTruthFormat::euroc_csv;
  }
  info.fps = options.fps > 0 ? options.fps : info.calibration->fps;
  return open_image_sequence(std::move(entries), std::move(info), options.rescale_calibration);
}

}  // namespace srslam
