#pragma once
// The global layer's state machine, fed one closed Submap at a time (docs/architecture.md): an
// odometry edge from each submap's base to the next base,
// loop candidates from shared landmark ids, Sim(3) RANSAC to verify them, and the Sim(3) pose
// graph solved at every submap (the cheap part of the schedule).
//
// Nodes. Submap i describes its base B_i and, in end_pose_base, the pose T_Bi_C at its close,
// which is the next submap's base. So when submap i arrives the node of that next base is
// created at once (initial guess T_W_Bi·Z, Z = Sim3(end_pose_base, 1)) with the odometry edge
// to it; the submap that later names i as previous_id takes that node as its own base. A
// submap with previous_id = −1 (a lost track) gets a new node, placed at the previous
// submap's end estimate, and forms its own part of the graph until a loop links it back.
// Node ids are the mapper's own (0, 1, … in creation order), so the first base is the
// lowest id and the gauge the pose graph holds fixed.
//
// Loops. Candidates come from two sources, verified alike (Sim(3) RANSAC on 3D–3D
// correspondences, then the pose graph's χ² gate):
//  - shared ids: an older submap sharing at least min_shared_features feature ids with the new
//    one, the few with the most shared ids first (ties: the older one), found through an
//    inverted index id → submaps so the cost follows the features, not the map. The ids are
//    the correspondences. This is what synthetic data (ids = world ids) and the hand-off give.
//  - appearance: when the submaps carry descriptors (Submap::appearance, video), the older
//    submaps whose descriptors match at least min_appearance_matches of the new one's, most
//    first, through the LSH index of common/appearance_index.hpp; the descriptor matches are
//    the correspondences. An older submap already a shared-id candidate is not tried twice.
// Not considered by either: the skip_recent_submaps submaps reached by walking back the new submap's
// odometry links (they share features by construction, through the hand-off). Walking the
// links rather than counting arrivals lets a submap after a lost track match the ones just
// before the loss, which is exactly a relocalisation.
//
// Determinism: no threads, no iteration over hashed containers where order matters, RANSAC
// seeded from the two submap ids. The same submaps in the same order give bit-identical
// poses.
#include <Eigen/Core>

#include <cstddef>
#include <optional>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "common/sim3.hpp"
#include "common/submap.hpp"
#include "common/appearance_index.hpp"
#include "global/mapper/edge_information.hpp"
#include "global/graph/sim3_pose_graph.hpp"
#include "global/loops/sim3_ransac.hpp"

namespace srslam {

// The loop verifier's defaults for submaps: as few inliers as a candidate needs shared ids,
// and a threshold that grows with depth, since a monocular point's error does.
Sim3RansacOptions default_loop_ransac_options();

struct GlobalMapperOptions {
  // Odometry edges (see OdometryWeighting in global/mapper/edge_information.hpp).
  // The log-scale information is this configured prior, not derived from depth uncertainty.
  double odometry_log_scale_sigma = 0.02;
  bool odometry_from_filter_end_pose = true;  // OdometryWeighting::from_filter_end_pose
  double marginalisation_regularisation = 1e-9;  // relative, for a singular feature block
  double fallback_odometry_sigma_position_m = 0.1;
  double fallback_odometry_sigma_rotation_rad = 0.05;

  // Loop candidates.
  int skip_recent_submaps = 3;
  int min_shared_features = 8;
  int max_candidates_per_submap = 3;
  // Appearance candidates (submaps with descriptors only). Matches need not be right: the
  // RANSAC that follows expects outliers, so the threshold only has to rank the true submap
  // first and keep enough right matches for min_inliers.
  bool appearance_loops = true;
  // Fewer submaps are skipped than for shared ids: a descriptor match between two copies of
  // one feature id (the hand-off chain, not a revisit) is dropped, so what is left between
  // close submaps is a place seen again under new ids. The predecessor stays out: it covers
  // the same view at its close, so its matches say nothing the odometry edge does not.
  int appearance_skip_recent_submaps = 1;
  int min_appearance_matches = 12;
  int max_appearance_candidates_per_submap = 3;
  AppearanceIndexOptions appearance_index;
  Sim3RansacOptions loop_ransac = default_loop_ransac_options();  // its seed is mixed with the ids

  // Loop edge weights (see LoopWeighting): a floor added to the refit's covariance.
  double loop_sigma_position_m = 0.02;
  double loop_sigma_rotation_rad = 0.005;
  double loop_sigma_log_scale = 0.005;
  double loop_min_point_sigma_m = 0.005;

  Sim3PoseGraphOptions pose_graph;
};

enum class LoopCandidateSource { kSharedIds, kAppearance };

const char* to_string(LoopCandidateSource source);

struct LoopCandidate {
  long old_id = 0;          // submap ids
  long new_id = 0;
  int shared_features = 0;  // ids in both (shared-id candidates; 0 for appearance ones)
  LoopCandidateSource source = LoopCandidateSource::kSharedIds;
  int correspondences = 0;  // 3D–3D pairs given to the RANSAC: shared ids or descriptor matches
};

enum class LoopOutcome {
  kAccepted,        // verified and in the graph (and passed the gate of this update's solve)
  kRansacFailed,    // no similarity with enough inliers: counted as rejected
  kRejectedByGate,  // verified, then rejected by the pose graph's χ² gate: counted as rejected
  kNotAdded,        // the graph refused the edge (non-finite measurement): counted as rejected
};

const char* to_string(LoopOutcome outcome);

struct LoopCandidateResult {
  LoopCandidate candidate;
  LoopOutcome outcome = LoopOutcome::kRansacFailed;
  Sim3RansacStatus ransac_status = Sim3RansacStatus::kInvalidInput;
  int inliers = 0;
  double rms_error_m = 0.0;
  long loop_index = -1;  // into loop_edges(), when it was added
};

struct LoopEdge {
  long old_id = 0;  // the edge runs old base → new base
  long new_id = 0;
  Sim3 T_old_new;   // p_old ≈ T_old_new·p_new
  Matrix7d sqrt_information = Matrix7d::Identity();
  int inliers = 0;
  // The feature ids both submaps hold whose correspondence the fit kept (ascending): the
  // copies a join may take as one landmark. A shared id the fit threw out is a wrong match.
  std::vector<long> inlier_ids;
  // Every correspondence the fit kept, as (id in the old submap, id in the new one), ascending;
  // a descriptor match pairs two different ids.
  std::vector<std::pair<long, long>> inlier_pairs;
  double rms_error_m = 0.0;
  double point_sigma_m = 0.0;
  bool rejected = false;  // by the χ² gate, in this or a later solve
};

enum class GlobalUpdateStatus {
  kOk,
  kDuplicateId,     // a submap with this id was already added; nothing changed
  kInvalidSubmap,   // end pose not finite; nothing changed
  kSolverFailure,   // the submap was added but the pose graph could not be solved
};

struct GlobalUpdate {
  GlobalUpdateStatus status = GlobalUpdateStatus::kOk;
  std::string message;
  long submap_id = 0;
  bool odometry_linked = false;  // its base is the end node of its previous_id
  OdometryInformation odometry;  // how the edge to the next base was weighted
  std::vector<LoopCandidateResult> candidates;
  // Loops (indices into loop_edges()) the gate rejected in this update's solve, this
  // update's own and earlier ones alike.
  std::vector<long> gate_rejected_loops;
  int components_reseated = 0;  // parts of the graph moved onto another by a linking loop
  PoseGraphReport solve;
};

struct GlobalMapperStats {
  long submaps = 0;
  long loops_closed = 0;              // loop edges in the graph and not rejected
  long loop_candidates = 0;
  long loop_candidates_rejected = 0;  // RANSAC failures, gate rejections, refused edges
  long appearance_candidates = 0;     // of loop_candidates, from the appearance index
  long appearance_loops_added = 0;    // of those, verified and added to the graph
  long loops_rejected_by_gate = 0;
  long broken_odometry_links = 0;     // previous_id unknown, or its end already taken
  long marginalisation_degenerate = 0;
  long odometry_jitter = 0;           // odometry edges whose 7×7 needed a diagonal jitter
  long odometry_fallbacks = 0;        // odometry edges weighted by the configured sigmas
  long loop_jitter = 0;
  long components_reseated = 0;
  long solves = 0;
  double total_solve_ms = 0.0;
  double max_solve_ms = 0.0;
};

struct WorldLandmark {
  long id = 0;
  Eigen::Vector3d position_world = Eigen::Vector3d::Zero();  // mean of T_W_B·X over submaps
  int submaps = 0;                                           // how many were averaged
};

class GlobalMapper {
 public:
  explicit GlobalMapper(const GlobalMapperOptions& options = {});

  GlobalUpdate add_submap(const Submap& submap);

  // The candidates add_submap would try now for a submap not yet added, best first; nothing
  // changes.
  std::vector<LoopCandidate> loop_candidates(const Submap& submap) const;

  // T_W_B of a submap's base; nullopt for an id never added.
  std::optional<Sim3> base_pose(long id) const;
  // Submap ids, ascending.
  std::vector<long> base_ids() const;
  // T_W_B of the base the next submap would start from: the end of the last one added.
  std::optional<Sim3> last_end_pose() const;

  const std::vector<LoopEdge>& loop_edges() const { return loops_; }  // rejected ones flagged
  std::vector<LoopEdge> accepted_loop_edges() const;
  const GlobalMapperStats& stats() const { return stats_; }
  const Sim3PoseGraph& pose_graph() const { return graph_; }

  // One point per feature id: the mean over the submaps that hold it of T_W_B·X_base, at the
  // current base estimates. Ascending id.
  std::vector<WorldLandmark> world_landmarks() const;

 private:
  struct StoredSubmap {
    long id = 0;
    long base_node = 0;
    long end_node = -1;
    int predecessor = -1;          // arrival index of the submap it is linked to, or −1
    bool end_claimed = false;      // a later submap took the end node as its base
    std::vector<long> feature_ids;  // ascending, unique, finite positions only
    Eigen::Matrix3Xd positions;     // in the base frame, column k for feature_ids[k]
    std::vector<int> appearance_columns;  // per descriptor in the appearance index: its column
  };
  // A candidate and its correspondences: (column in the old submap, column in the new one).
  struct CandidateCorrespondences {
    LoopCandidate candidate;
    std::vector<std::pair<int, int>> columns;
  };
  // Where the new submap's base comes from: the arrival index of the submap it links to.
  int linkable_predecessor(const Submap& submap) const;
  std::vector<char> skipped_for(int predecessor, int count) const;
  std::vector<CandidateCorrespondences> shared_id_candidates(const StoredSubmap& current,
                                                             const std::vector<char>& skipped) const;
  std::vector<CandidateCorrespondences> candidates_for(const StoredSubmap& current,
                                                       const std::vector<BinaryDescriptor>& descriptors) const;
  // RANSAC, then the edge into the graph; stats and reseats counted, the result returned.
  LoopCandidateResult verify_candidate(const CandidateCorrespondences& candidate, const StoredSubmap& current,
                                       GlobalUpdate* update);
  void solve_graph(GlobalUpdate* update);
  long new_node(const Sim3& initial);
  long add_graph_edge(const PoseGraphEdge& edge, long loop_index);
  // Moves the part of the graph holding one end of a loop onto the other's, so the loop holds
  // exactly; returns whether anything moved. The graph is rebuilt without its rejected edges.
  bool reseat_for_loop(long old_node, long new_node, const Sim3& T_old_new);
  std::vector<long> component_labels() const;
  Sim3 node_pose(long node) const { return *graph_.pose(node); }

  GlobalMapperOptions options_;
  Sim3PoseGraph graph_;
  long next_node_ = 0;
  std::vector<long> graph_edge_loop_;       // per graph edge: its loop index, −1 for odometry
  std::vector<StoredSubmap> submaps_;       // arrival order
  std::unordered_map<long, int> arrival_of_;              // submap id → arrival index
  std::unordered_map<long, std::vector<int>> submaps_with_;  // feature id → arrival indices, ascending
  AppearanceIndex appearance_;  // keyed by arrival index
  std::vector<LoopEdge> loops_;
  GlobalMapperStats stats_;
};

}  // namespace srslam
