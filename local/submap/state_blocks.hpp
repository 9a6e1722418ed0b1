#pragma once
// Blocks of a submap filter's state, picked by entry id, and the reserved ids of the static
// entries a submap keeps beside its features.
//
// The start velocity's copy: two static XYZ-shaped map entries [v_s] and [ω_s] that never move
// (map entries do not) and are never measured (the tracker skips negative ids), so at the close
// the filter still holds their joint covariance with everything else. The old camera pose: two
// more such entries [r] and [δφ], kept by a change of frame that is asked to keep it (an oracle
// that re-expresses a whole filter in the current camera's frame).
#include <Eigen/Core>
#include <map>
#include <vector>

#include "local/models/filter_state.hpp"

namespace srslam {

constexpr long kStartVelocityId = -1;
constexpr long kStartAngularVelocityId = -2;
constexpr long kOldCameraPositionId = -3;
constexpr long kOldCameraRotationId = -4;

inline bool is_start_velocity(long id) { return id == kStartVelocityId || id == kStartAngularVelocityId; }
inline bool is_old_camera_pose(long id) { return id == kOldCameraPositionId || id == kOldCameraRotationId; }
inline bool is_feature(long id) { return !is_start_velocity(id) && !is_old_camera_pose(id); }

// Index of each id in a layout's entries.
std::map<long, size_t> entry_index(const MapLayout& layout);

// The state indices of one entry.
std::vector<Eigen::Index> columns_of(const MapEntry& e);

// P restricted to the rows and columns idx, in that order.
Eigen::MatrixXd select_block(const Eigen::MatrixXd& P, const std::vector<Eigen::Index>& idx);

// Appends a static XYZ-shaped entry (one of the reserved ids) at the end of the map.
void append_static_entry(MapLayout* layout, long id);

}  // namespace srslam
