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
std::vector<WorldFramePose> assemble_trajectory(const std::vector<SubmapFrames>& submaps,
                                                const std::map<long, Sim3>& base_poses,
                                                AssemblyReport* report = nullptr);

// The TUM form (camera-to-world, camera centre and orientation), scale dropped.
Trajectory to_trajectory(const std::vector<WorldFramePose>& frames);

}  // namespace srslam
