#pragma once
// The Submap record: everything the global layer knows about a closed local map, and
// everything a resumed run needs to start the next one. The global layer never sees a
// filter; it sees this (docs/architecture.md).
//
// Frames: each submap has its own base frame B, the camera pose at the moment the submap
// opened (exact by construction). Poses are T_B_C (camera → base); feature positions are in B.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "common/se3.hpp"

namespace srslam {

struct SubmapFeature {
  long id = 0;
  Eigen::Vector3d position_base = Eigen::Vector3d::Zero();  // XYZ in the base frame
  bool inherited = false;  // came in with the hand-off (shared with the previous submap)
};

// The filter state the next submap started from, as plain arrays (common/ cannot name the
// local layer's types). Enough to re-create the filter bit for bit on --resume.
struct SubmapHandoff {
  Eigen::VectorXd mean;                  // [map | camera], the local layer's ordering
  Eigen::MatrixXd sqrt_covariance;       // upper factor S, SᵀS = P
  Eigen::Matrix3d rotation_reference = Eigen::Matrix3d::Identity();  // R_E
  std::vector<long> entry_ids;           // map entries in state order
  std::vector<uint8_t> entry_kinds;      // 0 = xyz, 1 = inverse depth, per entry
  std::string rng_state;                 // textual std::mt19937_64 state of the run
};

// The run's counters when this submap closed, summed over it and every submap before it: what
// summary.json reports, so that a resumed run (srslam run --resume) reports the same totals as
// an uninterrupted one without re-running the frames.
struct SubmapRunCounters {
  long frames_tracked = 0;
  long numerical_recoveries = 0;
  long max_state_dim = 0;
  long handoff_failures = 0;
  long null_directions_dropped = 0;
};

// ORB descriptors at the submap's features, when images exist (empty for synthetic data).
struct SubmapAppearance {
  std::vector<long> feature_ids;         // one per descriptor row
  std::vector<uint8_t> descriptors;      // feature_ids.size() × descriptor_bytes
  int descriptor_bytes = 32;
};

// One pixel the local layer measured a feature at, as observed (distorted, OpenCV convention):
// a match the filter's update used, or the pixel a feature started from.
struct SubmapObservation {
  long id = 0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

// What the image front end needs to go on from this close (srslam run --resume on a video):
// the stored patch and the ORB descriptor of each feature the next submap holds, the next
// feature id, all as they were after the frame the submap closed in. The recall index is not
// here: it is rebuilt from the records' appearance, in closing order.
struct SubmapPatch {
  long id = 0;
  int size_px = 0;                   // the patch is size_px × size_px, 8-bit grey
  std::vector<uint8_t> pixels;       // row by row
  Eigen::Vector2d feature_px = Eigen::Vector2d::Zero();
  Eigen::Vector2i origin_px = Eigen::Vector2i::Zero();
  SE3 T_F_C0;                        // the initialising camera in the next submap's base
};
struct SubmapFrontEndState {
  bool present = false;              // false: an observation dataset's record
  long next_feature_id = 0;
  std::vector<SubmapPatch> patches;  // ascending id
  std::vector<long> descriptor_ids;  // ascending
  std::vector<uint8_t> descriptors;  // 32 bytes per id
};

struct Submap {
  // 2: run counters; 3: the hand-off velocities in the export (exports_*_velocity);
  // 4: end_pose_sqrt_information; 5: frame_observations and front_end (format 4 still reads,
  // without them)
  static constexpr uint32_t kFormatVersion = 5;

  long id = 0;                   // also the id of its base
  long previous_id = -1;         // odometry link; -1 for the first one or after a lost track
  bool closed_by_lost_track = false;
  long first_frame = 0, last_frame = -1;      // frames covered, inclusive
  std::vector<double> frame_timestamps_s;     // one per covered frame
  std::vector<SE3> frame_poses_base;          // T_B_C per covered frame
  SE3 end_pose_base;                          // T_B_C at the close: the next submap's base

  std::vector<SubmapFeature> features;

  // The camera's velocities [v (3) | ω (3)] in the camera frame, v in base units per second,
  // at the close (the next submap starts from them) and, for a submap that inherited them, at
  // its start. They are part of the export because they carry information from one submap to
  // the next (the constant-velocity model): the joining links "end of i = start of i + 1".
  bool exports_end_velocity = false;
  Eigen::Matrix<double, 6, 1> end_velocity = Eigen::Matrix<double, 6, 1>::Zero();
  bool exports_start_velocity = false;
  Eigen::Matrix<double, 6, 1> start_velocity = Eigen::Matrix<double, 6, 1>::Zero();

  // Square-root information of what this submap's own measurements added (docs/algorithm.md §11),
  // over the exported error vector
  //   e = [δX_1 … δX_m (3 each, `features` order) | δr (3) | δφ (3)
  //        | δv_end δω_end (6, if exports_end_velocity) | δv_start δω_start (6, if exports_start_velocity)],
  //   X_true = X̂ + δX,  r_true = r̂ + δr,  R_true = R̂·Exp(δφ),  v_true = v̂ + δv,  ω_true = ω̂ + δω,
  // where (R̂, r̂) is end_pose_base: the position error is additive in the base frame and the
  // rotation error is on the right, the filter's own convention (docs/algorithm.md §1). A residual
  // "estimate minus model", [X̂ − X; r̂ − r; Log(Rᵀ R̂); v̂ − v; ω̂ − ω], has the same information
  // to first order. Upper triangular, one row per kept direction (rows ≤ columns). A record
  // without velocities (both flags false) has the 3m + 6 columns of format 2.
  Eigen::MatrixXd sqrt_information;
  // R·(μ_lik − μ_post), one per row of R (or empty: zero). The exported estimates are the
  // filter's posterior means (what the map shows), but once the inherited prior is subtracted
  // the information is a likelihood, whose mean differs on the inherited block; the whitened
  // residual is R·e + sqrt_information_offset.
  Eigen::VectorXd sqrt_information_offset;
  Eigen::Index exported_columns() const {
    return 3 * static_cast<Eigen::Index>(features.size()) + 6 + (exports_end_velocity ? 6 : 0) +
           (exports_start_velocity ? 6 : 0);
  }
  long null_directions_dropped = 0;  // directions removed by the rank-revealing factor
  // The filter's own information on the end pose [δr; δφ] at the close, everything else
  // marginalised: upper 6×6 S, SᵀS = (P_pose)⁻¹, or empty when the filter could not give one.
  // Unlike sqrt_information nothing is subtracted, so it includes what the submap inherited.
  // The pose graph weights odometry with it (global/mapper/edge_information.hpp says why).
  Eigen::MatrixXd end_pose_sqrt_information;

  SubmapHandoff handoff;
  SubmapRunCounters run_counters;
  SubmapAppearance appearance;
  // Per covered frame, in frame_poses_base's order, what the filter measured there (the known
  // reference points left out): what an offline bundle adjustment (srslam refine) reads.
  std::vector<std::vector<SubmapObservation>> frame_observations;
  SubmapFrontEndState front_end;
};

}  // namespace srslam
