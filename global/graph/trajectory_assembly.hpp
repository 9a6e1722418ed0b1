#pragma once
// The per-frame trajectory from the submaps and the global layer's base poses: every frame's
// camera pose T_B_C in its submap's base, carried into the world by T_W_B (docs/architecture.md,
// outputs: trajectory.txt has every frame).
//
// T_W_B is a similarity and T_B_C rigid, so T_W_C = T_W_B·T_B_C is a similarity with T_W_B's
// scale: the camera centre lands at s·R_WB·t_BC + t_WB and its orientation is R_WB·R_BC. What a
// trajectory file wants is that rigid part; the scale is kept beside it for whoever needs to
// map camera-frame lengths (a depth, a point) into the world.
#include <map>
#include <vector>

#include "common/se3.hpp"
#include "common/sim3.hpp"
#include "common/submap.hpp"
#include "common/trajectory_io.hpp"

namespace srslam {

// What assembly needs of one submap; the rest of the record can stay on disk.
struct SubmapFrames {
  long submap_id = 0;
  long previous_id = -1;             // the submap this one was handed off from (-1: none)
  std::vector<double> timestamps_s;  // one per frame
  std::vector<SE3> poses_base;       // T_B_C per frame
};

SubmapFrames submap_frames(const Submap& submap);

struct WorldFramePose {
  double timestamp_s = 0.0;
  long submap_id = 0;
  SE3 T_W_C;           // rotation R_WB·R_BC, translation the camera centre in the world
  double scale = 1.0;  // of the submap's base in the world
};

struct AssemblyReport {
  long frames = 0;                  // in the output
  long duplicate_frames = 0;        // same timestamp in two submaps: the later submap's kept
  long submaps_without_pose = 0;    // no base pose given: their frames are left out
  long submaps_with_size_mismatch = 0;  // timestamps and poses of different lengths: left out
};

// T_W_C = T_W_B·T_B_C with the scale split off, as described above.
SE3 world_camera_pose(const Sim3& T_W_B, const SE3& T_B_C, double* scale = nullptr);

// Every frame of the given submaps in the world, ascending timestamp. A frame covered by two
// submaps (the hand-off frame closes one and opens the next) appears once, from the later
// submap in `submaps` order: its pose there is the base itself, which the graph estimated
// directly, rather than the end of a chain of filter steps.
// Frames follow the next base. A submap's last frame is the hand-off, its filter's estimate of
// where the next base is; the global layer places that base itself, and the two differ by what
// the layer corrected. Attached rigidly to their own base, the frames would then jump at every
// hand-off by the whole correction. Bent, frame k of submap i is moved by Exp(α_k·ζ), a share
// of the correction ζ = Log(C_next · T_Bi_C,end⁻¹) in base i, C_next the rigid part of
// T_Bi_Bnext (the next camera's place and orientation, in base i's units), with α_k the fraction
// of the submap's path travelled by frame k: a drift (in scale or in pose) grows with the path,
// so the correction is spread along it, and the last frame meets the next base exactly.
struct AssemblyOptions {
  bool frames_follow_next_base = false;
  // For a submap that no next base follows: the pose (same frame as the bases) where its last
  // camera is put instead, if known; without one its frames stay rigid.
  std::map<long, Sim3> end_poses;
};

std::vector<WorldFramePose> assemble_trajectory(const std::vector<SubmapFrames>& submaps,
                                                const std::map<long, Sim3>& base_poses,
                                                AssemblyReport* report = nullptr,
                                                const AssemblyOptions& options = {});

// The TUM form (camera-to-world, camera centre and orientation), scale dropped.
Trajectory to_trajectory(const std::vector<WorldFramePose>& frames);

}  // namespace srslam
