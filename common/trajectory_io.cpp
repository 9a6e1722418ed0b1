#include "common/trajectory_io.hpp"

#include <cmath>
#include <cstdio>

#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "common/text_table.hpp"

namespace srslam {

Trajectory read_tum_trajectory(const std::string& path) {
  Trajectory trajectory;
  for_each_data_line(path, [&](const std::vector<double>& v, long line) {
    if (v.size() != 8)
      throw InputError(where(path, line) + ": expected 8 fields 'timestamp tx ty tz qx qy qz qw', got " +
                       std::to_string(v.size()));
    StampedPose pose;
    pose.timestamp_s = v[0];
    pose.position = Eigen::Vector3d(v[1], v[2], v[3]);
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    const double n = q.norm();
    // Files written with 6-7 digits are only unit to ~1e-6; anything far off is a wrong column order.
    if (std::abs(n - 1.0) > 1e-3)
      throw InputError(where(path, line) + ": quaternion norm is " + std::to_string(n) + ", not 1");
    pose.orientation = q.normalized();
    if (!trajectory.empty() && pose.timestamp_s < trajectory.back().timestamp_s)
      throw InputError(where(path, line) + ": timestamps go backwards");
    trajectory.push_back(pose);
  });
  return trajectory;
}

std::string format_tum_trajectory(const Trajectory& trajectory) {
  std::string out = "# timestamp tx ty tz qx qy qz qw (camera-to-world)\n";
  // Longest line: %.9f of -DBL_MAX is 320 characters, each %.17g at most 24.
  char buf[512];
  for (const StampedPose& p : trajectory) {
    const Eigen::Quaterniond& q = p.orientation;
    std::snprintf(buf, sizeof buf, "%.9f %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", p.timestamp_s,
                  p.position.x(), p.position.y(), p.position.z(), q.x(), q.y(), q.z(), q.w());
    out += buf;
  }
  return out;
}

void write_tum_trajectory(const std::string& path, const Trajectory& trajectory) {
  write_file_atomically(path, format_tum_trajectory(trajectory));
}

}  // namespace srslam
