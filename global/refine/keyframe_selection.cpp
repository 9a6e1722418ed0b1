#include "global/refine/keyframe_selection.hpp"

#include <algorithm>
#include <map>

namespace srslam {
namespace {

// The median displacement of the ids both frames hold and how many they share.
std::pair<double, std::size_t> parallax(const std::vector<SubmapObservation>& key,
                                        const std::vector<SubmapObservation>& frame) {
  std::map<long, const SubmapObservation*> by_id;
  for (const SubmapObservation& o : key) by_id.emplace(o.id, &o);
  std::vector<double> moved;
  for (const SubmapObservation& o : frame) {
    const auto k = by_id.find(o.id);
    if (k != by_id.end()) moved.push_back((o.pixel - k->second->pixel).norm());
  }
  if (moved.empty()) return {0.0, 0};
  std::nth_element(moved.begin(), moved.begin() + static_cast<long>(moved.size() / 2), moved.end());
  return {moved[moved.size() / 2], moved.size()};
}

}  // namespace

std::vector<std::size_t> select_keyframes(const Submap& submap, const KeyframeOptions& options) {
  const std::vector<std::vector<SubmapObservation>>& frames = submap.frame_observations;
  const auto enough = [&](std::size_t j) { return frames[j].size() >= static_cast<std::size_t>(options.min_observations); };
  std::vector<std::size_t> keys;
  std::size_t last_usable = frames.size();
  for (std::size_t j = 0; j < frames.size(); ++j) {
    if (!enough(j)) continue;
    last_usable = j;
    if (keys.empty()) {
      keys.push_back(j);
      continue;
    }
    const std::size_t k = keys.back();
    const auto [moved_px, shared] = parallax(frames[k], frames[j]);
    const bool moved = moved_px >= options.min_parallax_px;
    const bool lost_view = static_cast<double>(shared) < options.min_shared_fraction * static_cast<double>(frames[k].size());
    const bool late = j - k >= static_cast<std::size_t>(std::max(1, options.max_frames_between));
    if (moved || lost_view || late) keys.push_back(j);
  }
  if (last_usable < frames.size() && (keys.empty() || keys.back() != last_usable)) keys.push_back(last_usable);
  return keys;
}

}  // namespace srslam
