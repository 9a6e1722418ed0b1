#pragma once
// Which landmarks a camera sees, fast enough for 100 000-frame runs over large worlds:
// landmarks are bucketed on a horizontal grid and only buckets within range are projected.
#include <Eigen/Core>
#include <unordered_map>
#include <vector>

#include "common/camera.hpp"
#include "datasets/dataset.hpp"

namespace srslam {

struct VisibleLandmark {
  size_t index;  // into the landmark list given to the constructor
  Eigen::Vector2d uv;
};

class VisibilityIndex {
 public:
  VisibilityIndex(const std::vector<Landmark>& landmarks, const PinholeRadTanCamera& camera,
                  double max_range_m, double min_depth_m);

  // Landmarks in front of the camera (R_wc, r_wc: camera-to-world), projecting inside the image.
  std::vector<VisibleLandmark> visible(const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& r_wc) const;
  size_t count_visible(const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& r_wc) const {
    return visible(R_wc, r_wc).size();
  }

 private:
  long cell_key(long ix, long iy) const { return ix * 1000003L + iy; }
  const std::vector<Landmark>& landmarks_;
  const PinholeRadTanCamera& camera_;
  double max_range_m_, min_depth_m_, cell_m_;
  std::unordered_map<long, std::vector<size_t>> cells_;
};

}  // namespace srslam
