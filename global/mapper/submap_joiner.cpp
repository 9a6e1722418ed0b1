#include "global/mapper/submap_joiner.hpp"

#include <algorithm>
#include <exception>
#include <set>
#include <utility>

#include "global/graph/disjoint_sets.hpp"

namespace srslam {
namespace {

// The solve's label of every feature occurrence (submap k, feature q), following the identity
// rule of the header: copies of an id in linked submaps share a label; the first group of an id
// keeps the id itself, later groups get labels above every id.
struct LandmarkLabels {
  std::vector<std::vector<long>> label;  // [k][q]
  std::map<long, long> original_id;      // label → feature id, for the fresh labels only
  std::set<long> split_ids;              // ids that ended up as more than one landmark
};

// Two submaps whose shared copies are one landmark: all of them (odometry), or only the ids of
// `only` (a loop edge's inliers).
struct LandmarkLink {
  long a = 0, b = 0;
  const std::vector<long>* only = nullptr;  // ascending; nullptr: every shared id
};

LandmarkLabels label_landmarks(const std::vector<Submap>& submaps, const std::vector<LandmarkLink>& links) {
  std::vector<std::size_t> offset(submaps.size() + 1, 0);
  std::map<long, std::size_t> index_of;  // submap id → arrival index
  long max_id = 0;
  for (std::size_t k = 0; k < submaps.size(); ++k) {
    offset[k + 1] = offset[k] + submaps[k].features.size();
    index_of.emplace(submaps[k].id, k);
    for (const SubmapFeature& f : submaps[k].features) max_id = std::max(max_id, f.id);
  }
  // Per submap, its features as (id, q) ascending, to merge two submaps' lists.
  std::vector<std::vector<std::pair<long, std::size_t>>> sorted(submaps.size());
  for (std::size_t k = 0; k < submaps.size(); ++k) {
    for (std::size_t q = 0; q < submaps[k].features.size(); ++q) sorted[k].emplace_back(submaps[k].features[q].id, q);
    std::sort(sorted[k].begin(), sorted[k].end());
  }
  DisjointSets groups(offset.back());
  for (const LandmarkLink& link : links) {
    const auto a = index_of.find(link.a), b = index_of.find(link.b);
    if (a == index_of.end() || b == index_of.end() || a->second == b->second) continue;
    const auto& A = sorted[a->second];
    const auto& B = sorted[b->second];
    for (std::size_t i = 0, j = 0; i < A.size() && j < B.size();) {
      if (A[i].first < B[j].first) {
        ++i;
      } else if (B[j].first < A[i].first) {
        ++j;
      } else {
        const long id = A[i].first;
        if (link.only == nullptr || std::binary_search(link.only->begin(), link.only->end(), id))
          groups.join(offset[a->second] + A[i].second, offset[b->second] + B[j].second);
        ++i;
        ++j;
      }
    }
  }

  LandmarkLabels out;
  out.label.resize(submaps.size());
  std::map<std::size_t, long> label_of_root;
  std::set<long> used_ids;
  long next_fresh = max_id + 1;
  for (std::size_t k = 0; k < submaps.size(); ++k) {
    for (std::size_t q = 0; q < submaps[k].features.size(); ++q) {
      const long id = submaps[k].features[q].id;
      const std::size_t root = groups.find(offset[k] + q);
      auto it = label_of_root.find(root);
      if (it == label_of_root.end()) {
        long label = id;
        if (!used_ids.insert(id).second) {
          label = next_fresh++;
          out.original_id.emplace(label, id);
          out.split_ids.insert(id);
        }
        it = label_of_root.emplace(root, label).first;
      }
      out.label[k].push_back(it->second);
    }
  }
  return out;
}

}  // namespace

SubmapJoiner::SubmapJoiner(const JoiningOptions& options) : options_(options) {}

void SubmapJoiner::add(Submap submap) {
  // What the joining never reads goes: the hand-off state (a covariance factor as large as the
  // export), the per-frame poses and the descriptors. Memory then grows by the export alone.
  submap.handoff = SubmapHandoff();
  submap.appearance = SubmapAppearance();
  submap.frame_poses_base = {};
  submap.frame_timestamps_s = {};
  submap.frame_observations = {};
  submaps_.push_back(std::move(submap));
}

const JoinedMap& SubmapJoiner::join(const GlobalMapper& mapper) {
  JoinedMap joined;
  joined.submaps = size();

  std::vector<LandmarkLink> links;
  for (const Submap& s : submaps_)
    if (s.previous_id >= 0) links.push_back({s.previous_id, s.id, nullptr});
  const std::vector<LoopEdge> loops = mapper.accepted_loop_edges();
  for (const LoopEdge& e : loops) links.push_back({e.old_id, e.new_id, &e.inlier_ids});
  const LandmarkLabels labels = label_landmarks(submaps_, links);
  joined.split_landmarks = static_cast<long>(labels.original_id.size());

  std::map<long, Sim3> initial_bases;
  for (const Submap& s : submaps_)
    if (const auto T = mapper.base_pose(s.id)) initial_bases.emplace(s.id, *T);
  // The mapper's world landmark is the mean over every copy of an id; for an id split in
  // several landmarks it is none of them, so those start from their first holder instead.
  std::map<long, Eigen::Vector3d> initial_landmarks;
  for (const WorldLandmark& l : mapper.world_landmarks())
    if (labels.split_ids.count(l.id) == 0) initial_landmarks.emplace(l.id, l.position_world);

  // Relabel in place for the solve (the records are large; copying them all per solve is not
  // needed), and restore the ids whatever happens.
  std::vector<std::vector<long>> original(submaps_.size());
  for (std::size_t k = 0; k < submaps_.size(); ++k)
    for (std::size_t q = 0; q < submaps_[k].features.size(); ++q) {
      original[k].push_back(submaps_[k].features[q].id);
      submaps_[k].features[q].id = labels.label[k][q];
    }
  // Descriptor pairs of accepted loops (the appearance loops of video): two ids, so not one
  // landmark, but a soft tie between the two landmarks they were labelled into. Merged outright
  // they bent the map (docs/findings.md); tied with a Cauchy loss, the pairs the exports
  // disagree with lose their pull.
  std::vector<LandmarkTie> ties;
  std::map<long, std::size_t> arrival;
  for (std::size_t k = 0; k < submaps_.size(); ++k) arrival.emplace(submaps_[k].id, k);
  const auto label_of = [&](long submap, long id) -> long {
    const auto k = arrival.find(submap);
    if (k == arrival.end()) return -1;
    const auto& features = submaps_[k->second].features;
    for (std::size_t q = 0; q < features.size(); ++q)
      if (features[q].id == id) return labels.label[k->second][q];
    return -1;
  };
  for (const LoopEdge& e : loops) {
    if (!options_.tie_descriptor_pairs) break;
    const auto T_old = mapper.base_pose(e.old_id);
    if (!T_old) continue;
    for (const auto& [x, y] : e.inlier_pairs) {
      if (x == y) continue;
      const long a = label_of(e.old_id, x), b = label_of(e.new_id, y);
      // The loop edge's own per-point σ (global/mapper/edge_information.hpp), in the old
      // submap's units, carried into the world by its base's scale.
      if (a >= 0 && b >= 0 && a != b) ties.push_back({a, b, e.point_sigma_m * T_old->scale()});
    }
  }
  // A loop that no shared id carries and whose pairs are not tied would give the join nothing:
  // it enters as its own pose-graph edge between the two bases.
  std::vector<BaseEdge> base_edges;
  for (const LoopEdge& e : loops) {
    if (!options_.edges_for_descriptor_loops || !e.inlier_ids.empty()) continue;
    if (options_.tie_descriptor_pairs && !e.inlier_pairs.empty()) continue;
    base_edges.push_back({e.old_id, e.new_id, e.T_old_new, e.sqrt_information});
  }
  JoiningResult result;
  try {
    result = join_submaps(submaps_, initial_bases, initial_landmarks, options_, ties, base_edges);
  } catch (const std::exception& e) {
    result = JoiningResult();
    result.status = JoiningStatus::kSolverFailure;
    result.message = std::string("exception: ") + e.what();
  }
  for (std::size_t k = 0; k < submaps_.size(); ++k)
    for (std::size_t q = 0; q < submaps_[k].features.size(); ++q) submaps_[k].features[q].id = original[k][q];

  joined.usable = result.status == JoiningStatus::kConverged || result.status == JoiningStatus::kIterationLimit;
  if (joined.usable) {
    for (const Submap& s : submaps_)
      if (result.submap_chi2.count(s.id)) joined.submap_rows[s.id] = s.sqrt_information.rows();
    for (const auto& [label, X] : result.landmarks) {
      const auto fresh = labels.original_id.find(label);
      joined.landmarks.push_back({fresh == labels.original_id.end() ? label : fresh->second, X});
    }
    // Labels ascend with the id for the first landmark of each id and above every id for the
    // rest, in arrival order: a stable sort by id gives id order, then first holder.
    std::stable_sort(joined.landmarks.begin(), joined.landmarks.end(),
                     [](const JoinedLandmark& a, const JoinedLandmark& b) { return a.id < b.id; });
  }

  result.landmarks.clear();  // under their solve labels; `landmarks` has them by feature id
  joined.solve = std::move(result);
  ++stats_.runs;
  if (!joined.usable) ++stats_.failures;
  stats_.total_ms += joined.solve.solve_time_ms;
  stats_.max_ms = std::max(stats_.max_ms, joined.solve.solve_time_ms);
  stats_.join_ms.push_back(joined.solve.solve_time_ms);
  last_ = std::move(joined);
  return last_;
}

}  // namespace srslam
