#include "datasets/visibility.hpp"

#include <algorithm>
#include <cmath>

namespace srslam {

VisibilityIndex::VisibilityIndex(const std::vector<Landmark>& landmarks, const PinholeRadTanCamera& camera,
                                 double max_range_m, double min_depth_m)
    : landmarks_(landmarks), camera_(camera), max_range_m_(max_range_m), min_depth_m_(min_depth_m),
      cell_m_(std::max(1.0, max_range_m / 4)) {
  for (size_t i = 0; i < landmarks.size(); ++i) {
    const Eigen::Vector3d& p = landmarks[i].position;
    cells_[cell_key(static_cast<long>(std::floor(p.x() / cell_m_)), static_cast<long>(std::floor(p.y() / cell_m_)))]
        .push_back(i);
  }
}

std::vector<VisibleLandmark> VisibilityIndex::visible(const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& r_wc) const {
  std::vector<VisibleLandmark> out;
  const CameraIntrinsics& k = camera_.intrinsics();
  // Beyond this normalised radius a strong radial polynomial can fold far-off points back
  // into the image; a real lens never images them.
  const double max_normalised = 1.6;
  const long cx = static_cast<long>(std::floor(r_wc.x() / cell_m_));
  const long cy = static_cast<long>(std::floor(r_wc.y() / cell_m_));
  const long reach = static_cast<long>(std::ceil(max_range_m_ / cell_m_));
  std::vector<size_t> candidates;
  for (long ix = cx - reach; ix <= cx + reach; ++ix)
    for (long iy = cy - reach; iy <= cy + reach; ++iy) {
      const auto it = cells_.find(cell_key(ix, iy));
      if (it != cells_.end()) candidates.insert(candidates.end(), it->second.begin(), it->second.end());
    }
  std::sort(candidates.begin(), candidates.end());  // deterministic order, independent of hashing
  for (size_t i : candidates) {
    const Eigen::Vector3d Xc = R_wc.transpose() * (landmarks_[i].position - r_wc);
    if (Xc.z() < min_depth_m_ || Xc.norm() > max_range_m_) continue;
    if (std::abs(Xc.x() / Xc.z()) > max_normalised || std::abs(Xc.y() / Xc.z()) > max_normalised) continue;
    Eigen::Vector2d uv;
    if (!camera_.project(Xc, &uv)) continue;
    if (uv.x() < 0 || uv.y() < 0 || uv.x() > k.width - 1 || uv.y() > k.height - 1) continue;
    out.push_back({i, uv});
  }
  return out;
}

}  // namespace srslam
