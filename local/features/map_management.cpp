#include "local/features/map_management.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "local/filter/feature_conversion.hpp"

namespace srslam {

void MapManager::record(long frame, const FrameMatchReport& report) {
  for (long id : report.attempted) ++tracks_[id].attempts;
  for (long id : report.matched) {
    Track& t = tracks_[id];
    ++t.matches;
    t.last_matched_frame = frame;
  }
  last_frame_ = frame;
  matched_last_ = report.matched;
}

void MapManager::forget(const std::vector<long>& ids) {
  for (long id : ids) tracks_.erase(id);
}

bool MapManager::inside(const Eigen::Vector2d& px, double margin) const {
  return px.allFinite() && px.x() >= margin && px.y() >= margin && px.x() <= width_ - 1 - margin &&
         px.y() <= height_ - 1 - margin;
}

int MapManager::cell_of(const Eigen::Vector2d& px) const {
  const int cx = std::clamp(static_cast<int>(px.x() * options_.grid_cols / width_), 0, options_.grid_cols - 1);
  const int cy = std::clamp(static_cast<int>(px.y() * options_.grid_rows / height_), 0, options_.grid_rows - 1);
  return cy * options_.grid_cols + cx;
}

MapDecisions MapManager::decide(long frame, const Filter& filter, const std::vector<Eigen::Vector2d>& predicted,
                                const std::vector<FeatureCandidate>& candidates,
                                const std::vector<Eigen::Vector3d>& known_points) const {
  const MapManagementOptions& o = options_;
  const FilterState& st = filter.state();
  const auto& entries = st.layout.entries;
  MapDecisions d;
  std::set<long> in_state, going;
  for (const MapEntry& e : entries) in_state.insert(e.id);

  // Features that keep failing to match are not what they seemed (occluded, an outlier, a
  // repeated texture): SceneLib's rule, with a minimum number of attempts before judging.
  for (const MapEntry& e : entries) {
    const auto it = tracks_.find(e.id);
    if (it == tracks_.end() || it->second.attempts < o.min_attempts_before_delete) continue;
    if (static_cast<double>(it->second.matches) < o.min_match_ratio * static_cast<double>(it->second.attempts)) {
      d.delete_ids.push_back(e.id);
      going.insert(e.id);
    }
  }

  // New features: only when too few are matched, and only where the view has none.
  const std::set<long> matched_now(matched_last_.begin(), matched_last_.end());
  const long visible = last_frame_ == frame ? static_cast<long>(matched_now.size()) : 0;
  bool any_recalled = false;
  for (const FeatureCandidate& c : candidates) any_recalled = any_recalled || c.recalled;
  // Room for plain candidates, and for recalled ones (taken first: the caller orders them so).
  const long plain_room = visible < o.min_visible_features ? std::min<long>(o.max_new_per_frame, o.max_visible_features - visible) : 0;
  const long recalled_room =
      any_recalled ? std::max(plain_room, std::min<long>(o.max_recalled_per_frame, o.max_visible_with_recalled - visible)) : 0;
  if (plain_room > 0 || recalled_room > 0) {
    const long wanted = std::max(plain_room, recalled_room);
    std::vector<Eigen::Vector2d> taken;  // predicted features in view, then the chosen candidates
    std::vector<bool> occupied(static_cast<size_t>(o.grid_cols * o.grid_rows), false);
    for (size_t k = 0; k < entries.size() && k < predicted.size(); ++k)
      if (!going.count(entries[k].id) && inside(predicted[k], 0.0)) {
        taken.push_back(predicted[k]);
        occupied[static_cast<size_t>(cell_of(predicted[k]))] = true;
      }
    const auto far_enough = [&](const Eigen::Vector2d& px) {
      for (const Eigen::Vector2d& q : taken)
        if ((q - px).norm() < o.min_separation_px) return false;
      return true;
    };
    // First the empty cells; then, if the budget is not met, anywhere far enough from the rest.
    for (int pass = 0; pass < 2; ++pass)
      for (const FeatureCandidate& c : candidates) {
        if (static_cast<long>(d.add.size()) >= wanted) break;
        if (!c.recalled && static_cast<long>(d.add.size()) >= plain_room) continue;
        if (in_state.count(c.id) || !inside(c.pixel, o.border_px) || !far_enough(c.pixel)) continue;
        bool already = false;
        for (const NewFeature& a : d.add) already = already || a.id == c.id;
        const size_t cell = static_cast<size_t>(cell_of(c.pixel));
        if (already || (pass == 0 && occupied[cell])) continue;
        occupied[cell] = true;
        taken.push_back(c.pixel);
        d.add.push_back({c.id, c.pixel});
      }
  }

  // The state bound: when the new ones would pass it, the features unmatched for longest go
  // (never one matched this frame); if that is not enough, fewer are added.
  const long after = static_cast<long>(entries.size() - d.delete_ids.size() + d.add.size());
  long excess = after - o.max_features;
  if (excess > 0) {
    std::vector<std::pair<long, long>> stale;  // (last matched frame, id)
    for (const MapEntry& e : entries) {
      if (going.count(e.id) || matched_now.count(e.id)) continue;
      const auto it = tracks_.find(e.id);
      stale.push_back({it == tracks_.end() ? -1 : it->second.last_matched_frame, e.id});
    }
    std::sort(stale.begin(), stale.end());
    for (size_t k = 0; k < stale.size() && excess > 0; ++k, --excess) {
      d.delete_ids.push_back(stale[k].second);
      going.insert(stale[k].second);
    }
    while (excess-- > 0 && !d.add.empty()) d.add.pop_back();
  }
  if ((o.inverse_depth_from_known_points || o.inverse_depth_from_map) && !d.add.empty()) {
    SceneDepthOptions depth;
    depth.count_map_features = o.inverse_depth_from_map;
    const double rho = scene_inverse_depth(
        filter, o.inverse_depth_from_known_points ? known_points : std::vector<Eigen::Vector3d>(), depth);
    for (NewFeature& a : d.add) a.inverse_depth = rho;
  }

  // ID → XYZ where the Euclidean form is linear enough, lowest index first, bounded per frame.
  std::vector<std::pair<double, long>> linear;
  for (size_t k = 0; k < entries.size(); ++k) {
    const MapEntry& e = entries[k];
    if (e.kind != MapEntryKind::inverse_depth || going.count(e.id)) continue;
    const Eigen::MatrixXd block = filter.marginal_covariance(e.offset, 6);
    const double L = linearity_index(st, k, block);
    if (L < o.linearity_threshold) linear.push_back({L, e.id});
  }
  std::sort(linear.begin(), linear.end());
  for (size_t k = 0; k < linear.size() && static_cast<int>(k) < o.max_conversions_per_frame; ++k)
    d.convert_ids.push_back(linear[k].second);
  return d;
}

}  // namespace srslam
