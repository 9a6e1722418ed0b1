#include "local/features/scene_depth.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "local/filter/camera_pose.hpp"
#include "local/models/measurement_model.hpp"

namespace srslam {

double scene_inverse_depth(const Filter& filter, const std::vector<Eigen::Vector3d>& known_points,
                           const SceneDepthOptions& o) {
  const FilterState& st = filter.state();
  if (st.x.size() != st.layout.state_dim()) return 0.0;
  const SE3 T_B_C = camera_pose(st);
  std::vector<double> inverse_depths;
  const auto count = [&](const Eigen::Vector3d& point) {
    const Eigen::Vector3d in_camera = T_B_C.inverse() * point;
    const double distance = in_camera.norm();
    if (in_camera.z() > 0.0 && std::isfinite(distance)) inverse_depths.push_back(1.0 / distance);
  };
  for (const Eigen::Vector3d& k : known_points) count(k);
  for (const MapEntry& e : st.layout.entries) {
    if (!o.count_map_features) break;
    const double* entry = st.x.data() + e.offset;
    if (e.kind == MapEntryKind::inverse_depth) {
      const double rho = entry[2];
      const double var = filter.marginal_covariance(e.offset + 2, 1)(0, 0);
      if (!(rho > 0.0) || !(var >= 0.0) || std::sqrt(var) > o.max_relative_sigma_inverse_depth * rho) continue;
    }
    count(entry_to_point(e.kind, entry));
  }
  if (static_cast<int>(inverse_depths.size()) < std::max(1, o.min_features)) return 0.0;
  const auto mid = inverse_depths.begin() + static_cast<long>(inverse_depths.size() / 2);
  std::nth_element(inverse_depths.begin(), mid, inverse_depths.end());
  return *mid;
}

}  // namespace srslam
