#pragma once
// The joining half of the global layer's schedule (docs/architecture.md):
// it keeps every closed Submap record (the pose graph keeps only feature positions) and, when
// asked, solves the submap-joining problem (global/joining/submap_joining.hpp) started from the pose
// graph's current answer: the GlobalMapper's base poses and world landmarks. The mapper's
// schedule (a solve at every close) is not changed, and nothing flows back into it: a joined
// map is an output, the pose graph remains the state the next submap is placed against.
//
// Which occurrences of a feature id are one landmark. join_submaps makes one variable per id,
// which on synthetic data (ids are the truth) would close every loop for free, verified or not,
// and would ignore --no-loop-closure. So the joiner decides identity from the links the global
// layer has actually established: two submaps' copies of an id are one landmark when the
// submaps are linked by odometry (the hand-off shares features by construction), or by a loop
// edge that was accepted and not later rejected by the χ² gate and the id is one of the edge's
// RANSAC inliers (a shared id the fit threw out is a wrong match, which would bend the joined
// map); the relation is closed transitively. A loop found by descriptors pairs two different
// ids; each inlier pair becomes a soft tie between their two landmarks (LandmarkTie). Other copies become landmarks of their own (relabelled for the solve, reported
// under their original id). With every loop verified, this is the plain join by id.
//
// Failure is an event: a solve whose status is not usable (or that throws) is counted, its
// message kept, and the caller falls back to the pose graph.
//
// Determinism: records in arrival order, labels assigned in that order, join_submaps with a
// fixed thread count; the same submaps and mapper state give bit-identical results.
#include <Eigen/Core>

#include <map>
#include <string>
#include <vector>

#include "common/sim3.hpp"
#include "common/submap.hpp"
#include "global/mapper/global_mapper.hpp"
#include "global/joining/submap_joining.hpp"

namespace srslam {

struct JoinedLandmark {
  long id = 0;  // the feature id; several landmarks share one when their copies were not linked
  Eigen::Vector3d position_world = Eigen::Vector3d::Zero();
};

// One solve of the joining problem.
struct JoinedMap {
  // join_submaps' own report (status, costs, iterations, time, counts, per-submap |R·e|², and
  // the bases T_W_B in the mapper's world frame); its landmarks are moved out into `landmarks`
  // below, under their feature ids.
  JoiningResult solve;
  bool usable = false;           // converged or stopped at the iteration limit
  long submaps = 0;              // records given to the solve
  std::vector<JoinedLandmark> landmarks;  // ascending id, then by first holder
  long split_landmarks = 0;      // extra landmarks made because copies of an id were not linked
  // Rows of each submap's exported R, beside solve.submap_chi2: if the exports are honest
  // (nothing counted twice), each χ² is a draw of about its share of those degrees of freedom.
  std::map<long, long> submap_rows;
};

struct SubmapJoinerStats {
  long runs = 0;
  long failures = 0;   // solves that were not usable (the pose graph's answer stood)
  double total_ms = 0.0, max_ms = 0.0;
  std::vector<double> join_ms;  // each solve's time, in order: whether a join's cost grows with the run
};

class SubmapJoiner {
 public:
  explicit SubmapJoiner(const JoiningOptions& options = {});

  // Keeps the parts of the record the joining reads (the mapper was given it, in this order).
  void add(Submap submap);
  long size() const { return static_cast<long>(submaps_.size()); }

  // Solves the joining problem over every record kept so far, from the mapper's current
  // estimate and its accepted loop edges. Never throws; a failure is counted and returned.
  const JoinedMap& join(const GlobalMapper& mapper);

  // The last solve (status kInvalidInput and no bases before the first).
  const JoinedMap& last() const { return last_; }
  const SubmapJoinerStats& stats() const { return stats_; }

 private:
  JoiningOptions options_;
  std::vector<Submap> submaps_;   // arrival order; feature ids relabelled during a solve only
  JoinedMap last_;
  SubmapJoinerStats stats_;
};

}  // namespace srslam
