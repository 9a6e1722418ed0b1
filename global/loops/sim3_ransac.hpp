#pragma once
// Verifying a loop candidate: the similarity between two submaps' base frames from 3D–3D
// correspondences (a feature of submap A and one of submap B believed to be the same point),
// by RANSAC over minimal samples of three with Umeyama's closed form, then a refit on all
// inliers. The result is what a loop edge of the pose graph measures: Z_AB = T_A_B.
//
// Direction: p_A ≈ T_A_B · p_B, i.e. T_A_B maps B's base coordinates into A's. Errors are
// measured in A's frame, |p_A − T_A_B·p_B|.
//
// Deterministic for a given seed on any platform: the samples are drawn from std::mt19937_64
// by plain modulo, not through a std:: distribution whose algorithm the library may choose.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "common/sim3.hpp"

namespace srslam {

struct Sim3RansacOptions {
  // A correspondence is an inlier when |p_A − T·p_B| ≤ inlier_threshold_m +
  // inlier_threshold_per_depth·|p_A|. The second term is for monocular points, whose error
  // grows with their distance from the base (|p_A| stands for depth); 0 makes it absolute.
  double inlier_threshold_m = 0.05;
  double inlier_threshold_per_depth = 0.0;
  int min_inliers = 12;        // below this after the refit, the loop is not verified
  int max_iterations = 1000;   // minimal samples drawn at most
  // Stop once a sample of three inliers would have been drawn with this probability at the
  // best inlier ratio so far; 1 or more disables the early stop.
  double confidence = 0.999;
  int max_refits = 5;          // refit on the inliers until the inlier set stops changing
  std::uint64_t seed = 1;
};

enum class Sim3RansacStatus {
  kOk,
  kInvalidInput,            // sizes differ or options out of range
  kTooFewCorrespondences,   // fewer than 3, or fewer than min_inliers
  kTooFewInliers,           // the best model has fewer than min_inliers
};

const char* to_string(Sim3RansacStatus status);

struct Sim3RansacResult {
  Sim3RansacStatus status = Sim3RansacStatus::kInvalidInput;
  Sim3 T_A_B;                // p_A ≈ T_A_B·p_B; the best model found, even when not kOk
  std::vector<int> inliers;  // ascending column indices of the correspondences
  int iterations = 0;        // minimal samples drawn
  double rms_error_m = 0.0;  // over the inliers, in A's frame
};

// Column k of points_a and of points_b is one correspondence.
Sim3RansacResult ransac_sim3(const Eigen::Matrix3Xd& points_a, const Eigen::Matrix3Xd& points_b,
                             const Sim3RansacOptions& options = {});

}  // namespace srslam
