#pragma once
// The camera pose a filter state holds, camera → base. The state keeps the rotation as a small
// increment δφ on the reference R_E outside the vector; every reader composes the two here.
#include "common/se3.hpp"
#include "common/so3.hpp"
#include "local/filter/filter.hpp"

namespace srslam {

inline SE3 camera_pose(const FilterState& s) {
  const Eigen::Index c = s.layout.camera_offset();
  return SE3(SO3(s.R_E * SO3::exp(s.x.segment<3>(c + kCamRot)).matrix()), s.x.segment<3>(c + kCamPos));
}

}  // namespace srslam
