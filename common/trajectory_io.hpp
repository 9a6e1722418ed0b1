#pragma once
// TUM trajectory files: "timestamp tx ty tz qx qy qz qw", camera-to-world, '#' comments.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace srslam {

struct StampedPose {
  double timestamp_s = 0.0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();          // camera centre in the world
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  // camera-to-world rotation
};

using Trajectory = std::vector<StampedPose>;

// Throws InputError "FILE:LINE: problem" on a malformed line (wrong field count, a value that
// is not a finite number, a quaternion far from unit length).
Trajectory read_tum_trajectory(const std::string& path);

std::string format_tum_trajectory(const Trajectory& trajectory);

// Atomic: see atomic_file.hpp.
void write_tum_trajectory(const std::string& path, const Trajectory& trajectory);

}  // namespace srslam
