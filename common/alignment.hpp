#pragma once
// Associating an estimated trajectory with ground truth and aligning the two. Monocular
// trajectories are defined up to a similarity, so Sim(3) is the usual alignment.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "common/trajectory_io.hpp"

namespace srslam {

enum class AlignmentKind { sim3, se3, none };

// Parses "sim3" / "se3" / "none"; throws InputError listing the choices otherwise.
AlignmentKind parse_alignment_kind(const std::string& name);

struct PosePair {
  size_t gt_index;
  size_t est_index;
};

// For each ground-truth pose, the estimated pose nearest in time, if within max_dt_s.
// Each estimated pose is used at most once.
std::vector<PosePair> associate_by_timestamp(const Trajectory& gt, const Trajectory& est, double max_dt_s);

// x_gt ≈ scale · R · x_est + t.
struct SimilarityTransform {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double scale = 1.0;
  Eigen::Vector3d apply(const Eigen::Vector3d& x) const { return scale * rotation * x + translation; }
};

// Least-squares fit of the estimated positions onto the ground-truth ones (Umeyama). When the
// positions lie on a line the rotation about it is unobservable from positions alone; then
// the rotation is the chordal mean of R_gt·R_estᵀ and scale and translation follow from the
// positions. Returns false (leaving the identity) for fewer than 3 pairs or coincident positions.
bool align_poses(const std::vector<StampedPose>& est, const std::vector<StampedPose>& gt, AlignmentKind kind,
                 SimilarityTransform* out);

}  // namespace srslam
