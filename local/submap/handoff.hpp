#pragma once
// The hand-off from one submap to the next (Piniés & Tardós 2008). The new base is the current
// camera pose, so in the new submap the camera starts at the identity with zero uncertainty. It
// inherits the velocities and the features seen in the last frame, re-expressed in the new base
// by an unscented change of frame over [features | camera]: an XYZ point becomes
// X' = R_cᵀ(X − r_c) with (R_c, r_c) the uncertain camera, so their covariance carries the
// camera's uncertainty; an inverse-depth feature keeps its ρ, its anchor moves like a point and
// its ray rotates, so the depth information it has gathered survives.
//
// The next submap is opened from the closed submap's record (SubmapHandoff), never from the
// in-memory result, so that a run resumed from the files starts from the same bits.
#include <Eigen/Core>
#include <vector>

#include "common/submap.hpp"
#include "local/filter/filter.hpp"

namespace srslam {

// The hand-off prior that a submap's export subtracts (information_export.hpp): the inherited
// features that the previous submap exported, each in the form it was handed off in (3 rows for
// XYZ, 6 for inverse depth), then the start velocity [v_s ω_s] when the state holds its copy. A
// feature the previous export left out (started in its closing frame, or unconvertible) is
// counted by no export yet, so its prior stays in this one.
struct InheritedPrior {
  struct Entry {
    long id;
    bool inverse_depth;
    Eigen::Index row;  // its first row in covariance and mean
  };
  std::vector<Entry> features;
  Eigen::Index start_velocity_row = -1;  // -1: no start velocity in the prior
  Eigen::MatrixXd covariance;
  Eigen::VectorXd mean;
};

// The start of a submap: its filter's state and covariance, the ids it inherited, and the prior
// its export will subtract.
struct SubmapStart {
  FilterState state;
  Eigen::MatrixXd covariance;
  std::vector<long> inherited_ids;
  InheritedPrior prior;
};

// The state and covariance of the next submap from the current filter, in the new base (the
// current camera): the entries `visible` (ids missing from the state are skipped) and the
// velocities. The camera pose rows are exactly zero. With keep_camera_pose the camera pose
// before the change of frame follows the features as two static entries (kOldCameraPositionId
// holds r, kOldCameraRotationId δφ, the rotation being the old R_E·Exp(δφ)).
void change_of_frame(const Filter& filter, const std::vector<long>& visible, bool keep_camera_pose, FilterState* x0,
                     Eigen::MatrixXd* P0);

struct HandoffStartOptions {
  // The hand-off prior of features inherited in inverse depth is subtracted by the export too.
  bool subtract_inverse_depth_prior = true;
  // The state keeps a copy of the start velocity (so the export can link it to the previous
  // submap's end velocity). false: the velocities' prior stays in the export.
  bool keep_start_velocity = true;
};

// A submap's start from a recorded hand-off; previous_export_ids are the features the closing
// submap exported (the only ones whose prior is subtracted). false for a malformed record.
bool start_from_handoff(const SubmapHandoff& handoff, const std::vector<long>& previous_export_ids,
                        const HandoffStartOptions& options, SubmapStart* start);

}  // namespace srslam
