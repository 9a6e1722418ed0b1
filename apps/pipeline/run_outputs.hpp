#pragma once
// What `srslam run` makes of a finished run (docs/architecture.md, "Outputs"): the trajectories
// from the global layer's bases, the files written from them (trajectories, map, plots) and the
// figures summary.json reports about them.
#include <Eigen/Core>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "common/se3.hpp"
#include "common/sim3.hpp"
#include "common/trajectory_io.hpp"
#include "global/graph/trajectory_assembly.hpp"
#include "global/mapper/global_mapper.hpp"
#include "global/mapper/submap_joiner.hpp"

namespace srslam {

// The closed submaps in closing order, as the outputs need them.
struct ClosedSubmapRecords {
  std::vector<SubmapFrames> frames;  // every frame's pose in its submap
  std::vector<Submap> ends;          // end poses and links only, for the open-loop chain
};

// The trajectories of a run in the world frame of the outputs (the ground truth's when the
// dataset fixes it, else the first camera's: T_W_B0).
struct RunTrajectories {
  bool joined_usable = false;   // the final join converged or stopped at its iteration limit
  bool use_joined = false;      // trajectory.txt and map.ply from the final join
  std::map<long, Sim3> bases;   // the outputs' submap bases, in the first base's frame
  Trajectory estimate;          // trajectory.txt: from `bases`
  Trajectory open_loop;         // the odometry chain, before any loop closure
  Trajectory pose_graph;        // the pose graph's, equal to `estimate` unless use_joined
  Trajectory joined;            // the final join's; empty unless joined_usable
};

// The outputs are the pose graph's unless `outputs_from_joining` is set and the join usable; a
// base the join skipped (unusable record) keeps its pose-graph estimate.
RunTrajectories assemble_run_trajectories(const GlobalMapper& mapper, const JoinedMap& joined,
                                          bool outputs_from_joining, const ClosedSubmapRecords& submaps,
                                          const SE3& T_W_B0);

// OUT/trajectory.txt, OUT/trajectory_joined.txt (when there is one), OUT/trajectory_open_loop.txt.
void write_trajectory_files(const std::string& out, const RunTrajectories& trajectories);

// OUT/map.ply: the landmarks of the outputs' source, then the submap bases. Returns the bases'
// positions in the world frame, in id order.
std::vector<Eigen::Vector3d> write_run_map(const std::string& out, const GlobalMapper& mapper, const JoinedMap& joined,
                                           const RunTrajectories& trajectories, const SE3& T_W_B0);

// The accepted loop edges: for summary.json (T_old_new: p_old ≈ s·R·p_new + t) and, where both
// bases have an estimate, as segments between the bases' world positions for the top view.
struct LoopEdgeOutputs {
  nlohmann::json edges = nlohmann::json::array();
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> segments;
};
LoopEdgeOutputs loop_edge_outputs(const GlobalMapper& mapper, const std::map<long, Sim3>& bases, const SE3& T_W_B0);

// OUT/trajectory_top.png (estimates aligned to `gt` when there is one) and OUT/frame_time.png.
void write_plots(const std::string& out, const Trajectory& gt, const Trajectory& est, const Trajectory& open_loop,
                 const std::vector<Eigen::Vector3d>& bases,
                 const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& loops,
                 const std::vector<double>& frame_ms);

// summary.json's frame_ms (p50, p90, max) and the medians of the first and last tenth of the
// frames, which show whether the time per frame grows along the run.
void add_frame_times(const std::vector<double>& frame_ms, nlohmann::json* summary);

// summary.json's `joining`: the joiner's counters and the figures of its last (the final) solve,
// with each submap's χ² beside the rows of its R.
nlohmann::json joining_json(const SubmapJoinerStats& stats, const JoinedMap& joined, bool used_for_outputs);

// summary.json's ate, ate_open_loop, ate_pose_graph and (with a usable join) ate_joined, against
// the part of `gt` up to `t_end_s`: with --max-frames, the path length is the run's own.
void add_trajectory_errors(const Trajectory& gt, double t_end_s, const RunTrajectories& trajectories,
                           nlohmann::json* summary);

}  // namespace srslam
