#pragma once
// The map as a PLY point cloud (ASCII, readable by MeshLab, CloudCompare, Open3D): landmarks
// and submap bases as vertices, told apart by colour and by a `kind` property.
#include <Eigen/Core>
#include <string>
#include <vector>

namespace srslam {

struct PlyPoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  long id = 0;
  int kind = 0;  // 0 landmark (grey), 1 submap base (red)
};

std::string format_map_ply(const std::vector<PlyPoint>& points);

// Atomic (common/atomic_file.hpp).
void write_map_ply(const std::string& path, const std::vector<PlyPoint>& points);

}  // namespace srslam
