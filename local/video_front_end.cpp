#include "local/video_front_end.hpp"

#include <algorithm>
#include <set>

#include "common/so3.hpp"
#include "local/measurement_model.hpp"

namespace srslam {

VideoFrontEnd::VideoFrontEnd(const PinholeRadTanCamera& camera, const VideoFrontEndOptions& options,
                             const MapManagementOptions& map_options)
    : camera_(camera), options_(options), map_(map_options) {
  // "Empty" must mean the same cells to the detector and to the manager that picks from it.
  options_.detection.grid_cols = map_.grid_cols;
  options_.detection.grid_rows = map_.grid_rows;
  options_.detection.border_px = std::max<double>(options_.detection.border_px, options_.warp.stored_radius_px + 1);
}

VideoFrameResult VideoFrontEnd::process(SubmapBuilder& builder, long frame, double timestamp_s, const cv::Mat& gray) {
  VideoFrameResult out;
  pending_.clear();
  predicted_in_image_.clear();
  out.report = builder.process(
      frame, timestamp_s,
      [&](const PredictedMeasurements& p, const std::vector<long>& ids, const FilterState& s) {
        return measure(gray, p, ids, s, &out.stats);
      },
      [&](const FilterState&, const TrackerFrameReport& r) { return candidates(gray, r, &out.stats); });
  out.closed = builder.take_closed();
  follow_closed(out.closed);
  // The features the manager started get their patch, seen from the camera they start from.
  const SE3 T_B_C = builder.current_pose_base();
  std::set<long> in_state;
  for (const MapEntry& e : builder.filter_state().layout.entries) in_state.insert(e.id);
  for (const NewFeature& f : out.report.tracker.decisions.add) {
    const auto it = pending_.find(f.id);
    if (it == pending_.end() || !in_state.count(f.id)) continue;
    it->second.T_F_C0 = T_B_C;
    patches_[f.id] = it->second;
  }
  for (auto it = patches_.begin(); it != patches_.end();) it = in_state.count(it->first) ? std::next(it) : patches_.erase(it);
  return out;
}

void VideoFrontEnd::follow_closed(const std::vector<Submap>& closed) {
  for (const Submap& s : closed) {
    if (s.closed_by_lost_track) {
      patches_.clear();
      continue;
    }
    // The new base is the old submap's end pose: T_new_C0 = T_old_new⁻¹ T_old_C0.
    const SE3 T_new_old = s.end_pose_base.inverse();
    for (auto& [id, p] : patches_) p.T_F_C0 = T_new_old * p.T_F_C0;
  }
}

FrameMeasurement VideoFrontEnd::measure(const cv::Mat& gray, const PredictedMeasurements& p,
                                        const std::vector<long>& ids, const FilterState& s, VideoFrameStats* st) {
  FrameMeasurement m;
  const int r = options_.search.patch_radius_px;
  const Eigen::Index c = s.layout.camera_offset();
  const SE3 T_B_C1(SO3(s.R_E * SO3::exp(s.x.segment<3>(c + kCamRot)).matrix()), s.x.segment<3>(c + kCamPos));
  // The candidates for a search: in the image, with a patch. Over the budget, the most
  // uncertain predictions go first: measuring them removes the most uncertainty (Davison 2003).
  std::vector<std::pair<double, size_t>> order;
  for (size_t t = 0; t < ids.size() && t < s.layout.entries.size(); ++t) {
    if (!p.predictable[t]) continue;
    const Eigen::Vector2d h = p.mean.segment<2>(2 * static_cast<Eigen::Index>(t));
    if (!camera_.is_in_image(h, r)) continue;
    predicted_in_image_.push_back(h);
    if (!patches_.count(ids[t])) continue;
    order.push_back({-p.innovation_covariance[t].determinant(), t});
  }
  std::sort(order.begin(), order.end());
  st->predicted_in_image = static_cast<long>(order.size());
  if (static_cast<int>(order.size()) > options_.max_measured_features) order.resize(static_cast<size_t>(options_.max_measured_features));
  for (const auto& [neg_det, t] : order) {
    const long id = ids[t];
    const StoredPatch& sp = patches_.at(id);
    const MapEntry& e = s.layout.entries[t];
    PatchTemplate tmpl;
    if (options_.warp_templates) {
      const Eigen::Vector3d X = entry_to_point(e.kind, s.x.data() + e.offset);
      const Eigen::Vector3d to_c0 = sp.T_F_C0.translation() - X;
      Eigen::Matrix2d A;
      WarpStatus ws = WarpStatus::not_projectable;
      if (X.allFinite() && to_c0.norm() > 0)
        ws = view_change_affine(camera_, sp.T_F_C0, T_B_C1, X, to_c0.normalized(), r, &A);
      if (ws == WarpStatus::ok) {
        tmpl = warp_template(sp, A, r, options_.warp, &ws);
        if (!tmpl.valid()) {
          ++st->warp_refused;
          continue;
        }
      } else {
        ++st->warp_unavailable;
      }
    }
    if (!tmpl.valid()) tmpl = warp_template(sp, Eigen::Matrix2d::Identity(), r, options_.warp);
    if (!tmpl.valid()) continue;
    m.searched.push_back(id);
    ++st->searched;
    const SearchResult res = search_in_ellipse(gray, tmpl, p.mean.segment<2>(2 * static_cast<Eigen::Index>(t)),
                                               p.innovation_covariance[t], options_.search);
    if (!res.found) continue;
    m.seen[id] = res.pixel;
    ++st->found;
  }
  return m;
}

std::vector<FeatureCandidate> VideoFrontEnd::candidates(const cv::Mat& gray, const TrackerFrameReport& report,
                                                        VideoFrameStats* st) {
  std::vector<FeatureCandidate> out;
  // The manager adds only when too few are matched; detecting otherwise would be wasted time.
  if (static_cast<int>(report.matches.matched.size()) >= map_.min_visible_features) return out;
  // A fresh start (the first frame, or the one after a lost track) has no features yet, even if
  // the submap that was just lost predicted some this frame.
  const bool fresh = report.matches.attempted.empty() && report.measured == 0;
  const std::vector<Eigen::Vector2d> none;
  for (const DetectedCorner& dc : detect_in_empty_cells(gray, fresh ? none : predicted_in_image_, options_.detection)) {
    StoredPatch sp = store_patch(gray, dc.pixel, SE3(), options_.warp, options_.search);
    if (!sp.valid()) continue;
    const long id = next_id_++;
    pending_[id] = std::move(sp);
    out.push_back({id, dc.pixel});
  }
  st->detected += static_cast<long>(out.size());
  return out;
}

}  // namespace srslam
