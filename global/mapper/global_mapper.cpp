#include "global/mapper/global_mapper.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numeric>
#include <utility>

#include "common/splitmix64.hpp"
#include "global/graph/disjoint_sets.hpp"

namespace srslam {
namespace {

// One SplitMix64 step from state x: a well-mixed 64-bit value from an integer, identical everywhere.
std::uint64_t mix64(std::uint64_t x) { return splitmix64_finalise(x + kSplitMix64Gamma); }

// The RANSAC seed of one candidate pair: the configured seed and both ids, order-sensitive,
// so a pair tried again (on replay) draws the same samples and different pairs do not.
std::uint64_t loop_seed(std::uint64_t base, long old_id, long new_id) {
  return mix64(base ^ mix64(static_cast<std::uint64_t>(old_id) ^ mix64(static_cast<std::uint64_t>(new_id))));
}

bool se3_finite(const SE3& T) {
  return T.rotation().matrix().allFinite() && T.translation().allFinite();
}

}  // namespace

Sim3RansacOptions default_loop_ransac_options() {
  Sim3RansacOptions o;
  o.inlier_threshold_m = 0.05;
  o.inlier_threshold_per_depth = 0.02;
  o.min_inliers = 8;
  return o;
}

const char* to_string(LoopOutcome outcome) {
  switch (outcome) {
    case LoopOutcome::kAccepted: return "accepted";
    case LoopOutcome::kRansacFailed: return "ransac failed";
    case LoopOutcome::kRejectedByGate: return "rejected by gate";
    case LoopOutcome::kNotAdded: return "not added";
  }
  return "unknown";
}

GlobalMapper::GlobalMapper(const GlobalMapperOptions& options) : options_(options), graph_(options.pose_graph) {}

long GlobalMapper::new_node(const Sim3& initial) {
  const long id = next_node_++;
  // A product of finite poses is finite; should one still overflow, the node starts at the
  // origin rather than being missing (every later step assumes it exists).
  if (!graph_.add_node(id, initial)) graph_.add_node(id, Sim3());
  return id;
}

long GlobalMapper::add_graph_edge(const PoseGraphEdge& edge, long loop_index) {
  const long index = graph_.add_edge(edge);
  if (index >= 0) graph_edge_loop_.push_back(loop_index);
  return index;
}

int GlobalMapper::linkable_predecessor(const Submap& submap) const {
  if (submap.previous_id < 0) return -1;
  const auto it = arrival_of_.find(submap.previous_id);
  if (it == arrival_of_.end() || submaps_[it->second].end_claimed) return -1;
  return it->second;
}

std::vector<char> GlobalMapper::skipped_for(int predecessor, int count) const {
  std::vector<char> skipped(submaps_.size(), 0);
  for (int k = 0, a = predecessor; k < count && a >= 0; ++k, a = submaps_[a].predecessor)
    skipped[a] = 1;
  return skipped;
}

std::vector<GlobalMapper::CandidateCorrespondences> GlobalMapper::shared_id_candidates(
    const StoredSubmap& current, const std::vector<char>& skipped) const {
  const std::size_t n = submaps_.size();
  // Counting through the inverted index touches only the submaps that share an id.
  std::vector<int> count(n, 0);
  std::vector<int> touched;
  for (const long id : current.feature_ids) {
    const auto it = submaps_with_.find(id);
    if (it == submaps_with_.end()) continue;
    for (const int a : it->second) {
      if (skipped[a]) continue;
      if (count[a]++ == 0) touched.push_back(a);
    }
  }
  std::vector<int> eligible;
  for (const int a : touched)
    if (count[a] >= options_.min_shared_features) eligible.push_back(a);
  std::sort(eligible.begin(), eligible.end(),
            [&](int x, int y) { return count[x] != count[y] ? count[x] > count[y] : x < y; });
  if (eligible.size() > static_cast<std::size_t>(std::max(0, options_.max_candidates_per_submap)))
    eligible.resize(static_cast<std::size_t>(std::max(0, options_.max_candidates_per_submap)));

  std::vector<CandidateCorrespondences> out;
  for (const int a : eligible) {
    CandidateCorrespondences c;
    c.candidate = LoopCandidate{submaps_[a].id, current.id, count[a], LoopCandidateSource::kSharedIds, count[a]};
    // The correspondences by id: a merge of the two ascending id lists.
    const StoredSubmap& old = submaps_[a];
    for (std::size_t i = 0, j = 0; i < old.feature_ids.size() && j < current.feature_ids.size();) {
      if (old.feature_ids[i] < current.feature_ids[j]) {
        ++i;
      } else if (current.feature_ids[j] < old.feature_ids[i]) {
        ++j;
      } else {
        c.columns.emplace_back(static_cast<int>(i++), static_cast<int>(j++));
      }
    }
    out.push_back(std::move(c));
  }
  return out;
}

std::vector<GlobalMapper::CandidateCorrespondences> GlobalMapper::candidates_for(
    const StoredSubmap& current, const std::vector<BinaryDescriptor>& descriptors) const {
  std::vector<CandidateCorrespondences> out =
      shared_id_candidates(current, skipped_for(current.predecessor, options_.skip_recent_submaps));
  if (!options_.appearance_loops || descriptors.empty()) return out;
  std::vector<char> excluded = skipped_for(current.predecessor, options_.appearance_skip_recent_submaps);
  for (const CandidateCorrespondences& c : out) excluded[static_cast<std::size_t>(arrival_of_.at(c.candidate.old_id))] = 1;
  for (const AppearanceCandidate& a : appearance_.query(descriptors, excluded, options_.min_appearance_matches,
                                                        options_.max_appearance_candidates_per_submap)) {
    const StoredSubmap& old = submaps_[static_cast<std::size_t>(a.submap)];
    CandidateCorrespondences c;
    for (const AppearanceMatch& m : a.matches) {
      const int i = old.appearance_columns[static_cast<std::size_t>(m.entry)];
      const int j = current.appearance_columns[static_cast<std::size_t>(m.query)];
      if (old.feature_ids[static_cast<std::size_t>(i)] != current.feature_ids[static_cast<std::size_t>(j)])
        c.columns.emplace_back(i, j);
    }
    if (static_cast<int>(c.columns.size()) < options_.min_appearance_matches) continue;
    c.candidate = LoopCandidate{old.id, current.id, 0, LoopCandidateSource::kAppearance,
                                static_cast<int>(c.columns.size())};
    out.push_back(std::move(c));
  }
  return out;
}

namespace {

// The features a submap contributes to loop search: ascending id, each id once (its first
// occurrence), positions finite.
void sorted_features(const Submap& submap, std::vector<long>* ids, Eigen::Matrix3Xd* positions) {
  std::vector<std::size_t> order;
  for (std::size_t k = 0; k < submap.features.size(); ++k)
    if (submap.features[k].position_base.allFinite()) order.push_back(k);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return submap.features[a].id < submap.features[b].id;
  });
  order.erase(std::unique(order.begin(), order.end(),
                          [&](std::size_t a, std::size_t b) { return submap.features[a].id == submap.features[b].id; }),
              order.end());
  ids->resize(order.size());
  positions->resize(3, static_cast<Eigen::Index>(order.size()));
  for (std::size_t k = 0; k < order.size(); ++k) {
    (*ids)[k] = submap.features[order[k]].id;
    positions->col(static_cast<Eigen::Index>(k)) = submap.features[order[k]].position_base;
  }
}

// The submap's descriptors whose feature has a finite position, in the order of the feature
// ids, with the column of each in `ids`. A malformed appearance (wrong sizes) gives none: the
// submap then takes part through shared ids only.
std::vector<BinaryDescriptor> sorted_descriptors(const Submap& submap, const std::vector<long>& ids,
                                                 std::vector<int>* columns) {
  columns->clear();
  const SubmapAppearance& a = submap.appearance;
  const std::size_t bytes = static_cast<std::size_t>(kAppearanceDescriptorBytes);
  if (a.feature_ids.empty() || a.descriptor_bytes != kAppearanceDescriptorBytes ||
      a.descriptors.size() != a.feature_ids.size() * bytes)
    return {};
  std::vector<std::pair<int, std::size_t>> found;  // (column, descriptor row)
  for (std::size_t r = 0; r < a.feature_ids.size(); ++r) {
    const auto it = std::lower_bound(ids.begin(), ids.end(), a.feature_ids[r]);
    if (it != ids.end() && *it == a.feature_ids[r]) found.emplace_back(static_cast<int>(it - ids.begin()), r);
  }
  std::sort(found.begin(), found.end());
  found.erase(std::unique(found.begin(), found.end(),
                          [](const auto& x, const auto& y) { return x.first == y.first; }),
              found.end());
  std::vector<BinaryDescriptor> out(found.size());
  for (std::size_t k = 0; k < found.size(); ++k) {
    columns->push_back(found[k].first);
    std::copy_n(a.descriptors.begin() + static_cast<std::ptrdiff_t>(found[k].second * bytes), bytes, out[k].begin());
  }
  return out;
}

}  // namespace

const char* to_string(LoopCandidateSource source) {
  switch (source) {
    case LoopCandidateSource::kSharedIds: return "shared ids";
    case LoopCandidateSource::kAppearance: return "appearance";
  }
  return "unknown";
}

std::vector<LoopCandidate> GlobalMapper::loop_candidates(const Submap& submap) const {
  StoredSubmap current;
  current.id = submap.id;
  sorted_features(submap, &current.feature_ids, &current.positions);
  current.predecessor = linkable_predecessor(submap);
  const std::vector<BinaryDescriptor> descriptors =
      sorted_descriptors(submap, current.feature_ids, &current.appearance_columns);
  std::vector<LoopCandidate> out;
  for (const CandidateCorrespondences& c : candidates_for(current, descriptors)) out.push_back(c.candidate);
  return out;
}

std::vector<long> GlobalMapper::component_labels() const {
  // The root is the smallest member, so a label is the part's lowest node id.
  DisjointSets sets(static_cast<std::size_t>(next_node_));
  for (std::size_t e = 0; e < graph_.num_edges(); ++e)
    if (!graph_.is_rejected(e))
      sets.join(static_cast<std::size_t>(graph_.edge(e).from_id), static_cast<std::size_t>(graph_.edge(e).to_id));
  std::vector<long> labels(static_cast<std::size_t>(next_node_));
  for (long k = 0; k < next_node_; ++k) labels[k] = static_cast<long>(sets.find(static_cast<std::size_t>(k)));
  return labels;
}

bool GlobalMapper::reseat_for_loop(long old_node, long new_node, const Sim3& T_old_new) {
  const std::vector<long> labels = component_labels();
  if (labels[old_node] == labels[new_node]) return false;
  // Move the part whose lowest node is higher: the part holding the first base never moves,
  // so the world frame stays where the first submap put it.
  const Sim3 T_old = node_pose(old_node), T_new = node_pose(new_node);
  const bool move_new = labels[new_node] > labels[old_node];
  const long moving = move_new ? labels[new_node] : labels[old_node];
  const Sim3 correction = move_new ? T_old * T_old_new * T_new.inverse() : T_new * T_old_new.inverse() * T_old.inverse();

  // The graph has no way to move a node, so it is rebuilt: same node ids, the kept edges in
  // their order. Edges the gate rejected are left out; they stay flagged in loops_.
  Sim3PoseGraph rebuilt(options_.pose_graph);
  for (long k = 0; k < next_node_; ++k) {
    const Sim3 T = node_pose(k);
    rebuilt.add_node(k, labels[k] == moving ? correction * T : T);
  }
  std::vector<long> edge_loop;
  for (std::size_t e = 0; e < graph_.num_edges(); ++e) {
    if (graph_.is_rejected(e)) continue;
    if (rebuilt.add_edge(graph_.edge(e)) >= 0) edge_loop.push_back(graph_edge_loop_[e]);
  }
  graph_ = std::move(rebuilt);
  graph_edge_loop_ = std::move(edge_loop);
  return true;
}

LoopCandidateResult GlobalMapper::verify_candidate(const CandidateCorrespondences& c, const StoredSubmap& current,
                                                   GlobalUpdate* update) {
  LoopWeighting loop_weighting;
  loop_weighting.sigma_position_m = options_.loop_sigma_position_m;
  loop_weighting.sigma_rotation_rad = options_.loop_sigma_rotation_rad;
  loop_weighting.sigma_log_scale = options_.loop_sigma_log_scale;
  loop_weighting.min_point_sigma_m = options_.loop_min_point_sigma_m;

  const LoopCandidate& candidate = c.candidate;
  LoopCandidateResult result;
  result.candidate = candidate;
  ++stats_.loop_candidates;
  const bool by_appearance = candidate.source == LoopCandidateSource::kAppearance;
  if (by_appearance) ++stats_.appearance_candidates;
  const StoredSubmap& old = submaps_[arrival_of_.at(candidate.old_id)];

  const Eigen::Index n = static_cast<Eigen::Index>(c.columns.size());
  Eigen::Matrix3Xd points_old(3, n), points_new(3, n);
  for (Eigen::Index k = 0; k < n; ++k) {
    points_old.col(k) = old.positions.col(c.columns[static_cast<std::size_t>(k)].first);
    points_new.col(k) = current.positions.col(c.columns[static_cast<std::size_t>(k)].second);
  }
  Sim3RansacOptions ransac = options_.loop_ransac;
  ransac.seed = loop_seed(options_.loop_ransac.seed, candidate.old_id, candidate.new_id);
  const Sim3RansacResult fit = ransac_sim3(points_old, points_new, ransac);
  result.ransac_status = fit.status;
  result.inliers = static_cast<int>(fit.inliers.size());
  result.rms_error_m = fit.rms_error_m;
  if (fit.status != Sim3RansacStatus::kOk) {
    result.outcome = LoopOutcome::kRansacFailed;
    ++stats_.loop_candidates_rejected;
    return result;
  }

  const LoopInformation information = loop_sqrt_information(points_old, points_new, fit, loop_weighting);
  if (information.jitter_rounds != 0) ++stats_.loop_jitter;
  // A loop into another part of the graph (after a lost track) would start the solve from
  // an arbitrary relative placement, far outside where the robust loss is quadratic.
  if (reseat_for_loop(old.base_node, current.base_node, fit.T_A_B)) {
    ++update->components_reseated;
    ++stats_.components_reseated;
  }
  PoseGraphEdge edge;
  edge.from_id = old.base_node;
  edge.to_id = current.base_node;
  edge.measurement = fit.T_A_B;
  edge.sqrt_information = information.sqrt_information;
  edge.kind = PoseGraphEdgeKind::kLoop;
  const long loop_index = static_cast<long>(loops_.size());
  if (add_graph_edge(edge, loop_index) < 0) {
    result.outcome = LoopOutcome::kNotAdded;
    ++stats_.loop_candidates_rejected;
    return result;
  }
  if (by_appearance) ++stats_.appearance_loops_added;
  LoopEdge loop;
  loop.old_id = candidate.old_id;
  loop.new_id = candidate.new_id;
  loop.T_old_new = fit.T_A_B;
  loop.sqrt_information = information.sqrt_information;
  loop.inliers = result.inliers;
  for (const int k : fit.inliers) {
    const auto& [old_column, new_column] = c.columns[static_cast<std::size_t>(k)];
    const long id = old.feature_ids[static_cast<std::size_t>(old_column)];
    const long new_id = current.feature_ids[static_cast<std::size_t>(new_column)];
    if (id == new_id) loop.inlier_ids.push_back(id);
    loop.inlier_pairs.emplace_back(id, new_id);
  }
  std::sort(loop.inlier_ids.begin(), loop.inlier_ids.end());
  std::sort(loop.inlier_pairs.begin(), loop.inlier_pairs.end());
  loop.rms_error_m = fit.rms_error_m;
  loop.point_sigma_m = information.point_sigma_m;
  loops_.push_back(loop);
  result.outcome = LoopOutcome::kAccepted;
  result.loop_index = loop_index;
  return result;
}

// The pose graph solved with the new submap; the loops its gate rejects are marked, and counted.
void GlobalMapper::solve_graph(GlobalUpdate* update) {
  update->solve = graph_.optimize();
  ++stats_.solves;
  stats_.total_solve_ms += update->solve.solve_time_ms;
  stats_.max_solve_ms = std::max(stats_.max_solve_ms, update->solve.solve_time_ms);
  for (const std::size_t e : update->solve.rejected_loop_edges) {
    const long loop_index = graph_edge_loop_[e];
    if (loop_index < 0 || loops_[loop_index].rejected) continue;
    loops_[loop_index].rejected = true;
    update->gate_rejected_loops.push_back(loop_index);
    ++stats_.loops_rejected_by_gate;
    ++stats_.loop_candidates_rejected;
  }
  for (LoopCandidateResult& result : update->candidates)
    if (result.loop_index >= 0 && loops_[result.loop_index].rejected) result.outcome = LoopOutcome::kRejectedByGate;
  stats_.loops_closed = static_cast<long>(
      std::count_if(loops_.begin(), loops_.end(), [](const LoopEdge& l) { return !l.rejected; }));

  if (update->solve.status == PoseGraphStatus::kSolverFailure ||
      update->solve.status == PoseGraphStatus::kInvalidInput) {
    update->status = GlobalUpdateStatus::kSolverFailure;
    update->message = std::string("pose graph: ") + to_string(update->solve.status) + ": " + update->solve.message;
  }
}

GlobalUpdate GlobalMapper::add_submap(const Submap& submap) {
  GlobalUpdate update;
  update.submap_id = submap.id;
  if (arrival_of_.count(submap.id) != 0) {
    update.status = GlobalUpdateStatus::kDuplicateId;
    update.message = "submap " + std::to_string(submap.id) + " was already added";
    return update;
  }
  if (!se3_finite(submap.end_pose_base)) {
    update.status = GlobalUpdateStatus::kInvalidSubmap;
    update.message = "submap " + std::to_string(submap.id) + " has a non-finite end pose";
    return update;
  }

  StoredSubmap stored;
  stored.id = submap.id;
  sorted_features(submap, &stored.feature_ids, &stored.positions);
  const std::vector<BinaryDescriptor> descriptors =
      sorted_descriptors(submap, stored.feature_ids, &stored.appearance_columns);
  stored.predecessor = linkable_predecessor(submap);
  if (stored.predecessor >= 0) {
    StoredSubmap& previous = submaps_[stored.predecessor];
    previous.end_claimed = true;
    stored.base_node = previous.end_node;
    update.odometry_linked = true;
  } else {
    if (submap.previous_id >= 0) ++stats_.broken_odometry_links;
    stored.base_node = new_node(last_end_pose().value_or(Sim3()));
  }
  const std::vector<CandidateCorrespondences> candidates = candidates_for(stored, descriptors);

  // Odometry: the edge to the next base, created now so the current pose has a node.
  OdometryWeighting weighting;
  weighting.log_scale_sigma = options_.odometry_log_scale_sigma;
  weighting.from_filter_end_pose = options_.odometry_from_filter_end_pose;
  weighting.relative_regularisation = options_.marginalisation_regularisation;
  weighting.fallback_sigma_position_m = options_.fallback_odometry_sigma_position_m;
  weighting.fallback_sigma_rotation_rad = options_.fallback_odometry_sigma_rotation_rad;
  update.odometry = odometry_sqrt_information(submap, weighting);
  if (update.odometry.marginalisation.degenerate) ++stats_.marginalisation_degenerate;
  if (update.odometry.jitter_rounds > 0) ++stats_.odometry_jitter;
  if (update.odometry.fallback) ++stats_.odometry_fallbacks;
  const Sim3 Z = Sim3::from_se3(submap.end_pose_base);
  stored.end_node = new_node(node_pose(stored.base_node) * Z);
  PoseGraphEdge odometry;
  odometry.from_id = stored.base_node;
  odometry.to_id = stored.end_node;
  odometry.measurement = Z;
  odometry.sqrt_information = update.odometry.sqrt_information;
  odometry.kind = PoseGraphEdgeKind::kOdometry;
  add_graph_edge(odometry, -1);

  const int arrival = static_cast<int>(submaps_.size());
  arrival_of_.emplace(submap.id, arrival);
  for (const long id : stored.feature_ids) submaps_with_[id].push_back(arrival);
  appearance_.add(arrival, descriptors);  // after the query: a submap never matches itself
  submaps_.push_back(std::move(stored));
  const StoredSubmap& current = submaps_.back();
  ++stats_.submaps;

  for (const CandidateCorrespondences& candidate : candidates)
    update.candidates.push_back(verify_candidate(candidate, current, &update));

  solve_graph(&update);
  return update;
}

std::optional<Sim3> GlobalMapper::base_pose(long id) const {
  const auto it = arrival_of_.find(id);
  if (it == arrival_of_.end()) return std::nullopt;
  return graph_.pose(submaps_[it->second].base_node);
}

std::vector<long> GlobalMapper::base_ids() const {
  std::vector<long> ids;
  ids.reserve(submaps_.size());
  for (const StoredSubmap& s : submaps_) ids.push_back(s.id);
  std::sort(ids.begin(), ids.end());
  return ids;
}

std::optional<Sim3> GlobalMapper::last_end_pose() const {
  if (submaps_.empty()) return std::nullopt;
  return graph_.pose(submaps_.back().end_node);
}

std::vector<LoopEdge> GlobalMapper::accepted_loop_edges() const {
  std::vector<LoopEdge> out;
  for (const LoopEdge& l : loops_)
    if (!l.rejected) out.push_back(l);
  return out;
}

std::vector<WorldLandmark> GlobalMapper::world_landmarks() const {
  // An ordered map and arrival order: the sums are formed in the same order on every run.
  std::map<long, WorldLandmark> by_id;
  for (const StoredSubmap& s : submaps_) {
    const Sim3 T_W_B = node_pose(s.base_node);
    for (std::size_t k = 0; k < s.feature_ids.size(); ++k) {
      WorldLandmark& l = by_id[s.feature_ids[k]];
      l.id = s.feature_ids[k];
      l.position_world += T_W_B * Eigen::Vector3d(s.positions.col(static_cast<Eigen::Index>(k)));
      ++l.submaps;
    }
  }
  std::vector<WorldLandmark> out;
  out.reserve(by_id.size());
  for (auto& [id, l] : by_id) {
    l.position_world /= static_cast<double>(l.submaps);
    out.push_back(l);
  }
  return out;
}

}  // namespace srslam
