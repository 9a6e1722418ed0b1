#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include "common/atomic_file.hpp"
#include "common/calibration_io.hpp"
#include "common/error.hpp"
#include "common/text_table.hpp"
#include "datasets/dataset.hpp"

namespace srslam {

namespace {

bool is_integer(double v) { return std::floor(v) == v && std::abs(v) < 9e15; }

std::vector<Landmark> read_points(const std::string& path) {
  std::vector<Landmark> points;
  std::set<long> seen;
  for_each_data_line(path, [&](const std::vector<double>& v, long line) {
    if (v.size() != 4) throw InputError(where(path, line) + ": expected 4 fields 'id x y z'");
    if (!is_integer(v[0]) || v[0] < 0) throw InputError(where(path, line) + ": id must be a non-negative integer");
    Landmark p{static_cast<long>(v[0]), Eigen::Vector3d(v[1], v[2], v[3])};
    if (!seen.insert(p.id).second)
      throw InputError(where(path, line) + ": landmark id " + std::to_string(p.id) + " appears twice");
    points.push_back(p);
  });
  return points;
}

std::string format_points(const std::vector<Landmark>& points) {
  std::string out = "# id x y z (world frame, metres)\n";
  char buf[160];
  for (const Landmark& p : points) {
    std::snprintf(buf, sizeof buf, "%ld %.17g %.17g %.17g\n", p.id, p.position.x(), p.position.y(),
                  p.position.z());
    out += buf;
  }
  return out;
}

}  // namespace

std::pair<size_t, size_t> Dataset::observations_of_frame(long f) const {
  const auto by_frame = [](const Observation& o, long frame) { return o.frame < frame; };
  const auto lo = std::lower_bound(observations.begin(), observations.end(), f, by_frame);
  const auto hi = std::lower_bound(lo, observations.end(), f + 1, by_frame);
  return {static_cast<size_t>(lo - observations.begin()), static_cast<size_t>(hi - observations.begin())};
}

Dataset read_dataset(const std::string& dir) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(dir)) throw InputError(dir + ": not a dataset folder");
  Dataset d;
  d.calibration = read_calibration(dir + "/calib.yaml");
  const std::string gt_path = dir + "/groundtruth.txt";
  d.groundtruth = read_tum_trajectory(gt_path);
  if (d.groundtruth.empty()) throw InputError(gt_path + ": no poses (every frame needs a line)");

  const std::string obs_path = dir + "/observations.txt";
  const long frames = static_cast<long>(d.groundtruth.size());
  for_each_data_line(obs_path, [&](const std::vector<double>& v, long line) {
    if (v.size() != 5)
      throw InputError(where(obs_path, line) + ": expected 5 fields 'frame_index timestamp landmark_id u v'");
    if (!is_integer(v[0]) || v[0] < 0 || v[0] >= static_cast<double>(frames))
      throw InputError(where(obs_path, line) + ": frame index " + std::to_string(v[0]) +
                       " is not a frame of groundtruth.txt (0.." + std::to_string(frames - 1) + ")");
    if (!is_integer(v[2]) || v[2] < 0)
      throw InputError(where(obs_path, line) + ": landmark id must be a non-negative integer");
    Observation o{static_cast<long>(v[0]), static_cast<long>(v[2]), Eigen::Vector2d(v[3], v[4])};
    // The timestamp is redundant with the frame index; a mismatch means the two files disagree.
    if (std::abs(v[1] - d.groundtruth[static_cast<size_t>(o.frame)].timestamp_s) > 1e-6)
      throw InputError(where(obs_path, line) + ": timestamp " + std::to_string(v[1]) +
                       " does not match frame " + std::to_string(o.frame) + " of groundtruth.txt");
    if (!d.observations.empty() && o.frame < d.observations.back().frame)
      throw InputError(where(obs_path, line) + ": observations must be sorted by frame");
    d.observations.push_back(o);
  });
  if (fs::exists(dir + "/landmarks.txt")) d.landmarks = read_points(dir + "/landmarks.txt");
  if (fs::exists(dir + "/known_points.txt")) d.known_points = read_points(dir + "/known_points.txt");
  return d;
}

void write_dataset(const std::string& dir, const Dataset& d) {
  ensure_directory(dir);
  write_calibration(dir + "/calib.yaml", d.calibration);
  write_tum_trajectory(dir + "/groundtruth.txt", d.groundtruth);
  std::string obs = "# frame_index timestamp landmark_id u v (pixels as seen, distorted; (0,0) = centre of top-left pixel)\n";
  char buf[1024];  // enough for any finite values: %.9f and %.6f of -DBL_MAX are 320 and 317 characters
  for (const Observation& o : d.observations) {
    std::snprintf(buf, sizeof buf, "%ld %.9f %ld %.6f %.6f\n", o.frame,
                  d.groundtruth[static_cast<size_t>(o.frame)].timestamp_s, o.landmark_id, o.uv.x(), o.uv.y());
    obs += buf;
  }
  write_file_atomically(dir + "/observations.txt", obs);
  write_file_atomically(dir + "/landmarks.txt", format_points(d.landmarks));
  if (!d.known_points.empty()) write_file_atomically(dir + "/known_points.txt", format_points(d.known_points));
}

}  // namespace srslam
