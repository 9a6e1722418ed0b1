#include "local/frontend/video_front_end.hpp"

#include <algorithm>
#include <cstring>
#include <limits>
#include <set>
#include <tuple>

#include "common/error.hpp"
#include "common/so3.hpp"
#include "local/filter/camera_pose.hpp"
#include "local/models/measurement_model.hpp"

namespace srslam {

VideoFrontEnd::VideoFrontEnd(const PinholeRadTanCamera& camera, const VideoFrontEndOptions& options,
                             const MapManagementOptions& map_options)
    : camera_(camera),
      options_(options),
      map_(map_options),
      describer_(options.appearance),
      recall_index_(options.recall_index) {
  // "Empty" must mean the same cells to the detector and to the manager that picks from it.
  options_.detection.grid_cols = map_.grid_cols;
  options_.detection.grid_rows = map_.grid_rows;
  options_.detection.border_px = std::max<double>(options_.detection.border_px, options_.warp.stored_radius_px + 1);
}

VideoFrameResult VideoFrontEnd::process(SubmapBuilder& builder, long frame, double timestamp_s, const cv::Mat& gray) {
  VideoFrameResult out;
  pending_.clear();
  pending_descriptors_.clear();
  predicted_in_image_.clear();
  patches_before_frame_ = patches_;
  descriptors_before_frame_ = descriptors_;
  next_id_before_frame_ = next_id_;
  out.report = builder.process(
      frame, timestamp_s,
      [&](const PredictedMeasurements& p, const std::vector<long>& ids, const FilterState& s) {
        return measure(gray, p, ids, s, &out.stats, options_.record_searches ? &out.searches : nullptr);
      },
      [&](const FilterState&, const TrackerFrameReport& r) { return candidates(gray, r, &out.stats); });
  out.closed = builder.take_closed();
  describe_closed(&out.closed);
  remember_closed(out.closed);
  follow_closed(out.closed);
  // The features the manager started get their patch, seen from the camera they start from.
  const SE3 T_B_C = builder.current_pose_base();
  std::set<long> in_state;
  for (const MapEntry& e : builder.filter_state().layout.entries) in_state.insert(e.id);
  std::vector<long> started;
  std::vector<Eigen::Vector2d> started_px;
  for (const NewFeature& f : out.report.tracker.decisions.add) {
    const auto it = pending_.find(f.id);
    if (it == pending_.end() || !in_state.count(f.id)) continue;
    it->second.T_F_C0 = T_B_C;
    patches_[f.id] = it->second;
    const auto d = pending_descriptors_.find(f.id);
    if (d != pending_descriptors_.end()) {
      descriptors_[f.id] = d->second;  // described already, at this pixel of this image, for recall
      continue;
    }
    started.push_back(f.id);
    started_px.push_back(it->second.feature_px);
  }
  if (options_.describe_features && !started.empty()) {
    // One call for the frame's new features: ORB blurs the whole image once per call.
    const std::vector<DescribedPixel> d = describer_.describe(gray, started_px);
    for (size_t k = 0; k < started.size(); ++k)
      if (d[k].valid) descriptors_[started[k]] = d[k].descriptor;
  }
  for (auto it = patches_.begin(); it != patches_.end();) it = in_state.count(it->first) ? std::next(it) : patches_.erase(it);
  for (auto it = descriptors_.begin(); it != descriptors_.end();)
    it = in_state.count(it->first) ? std::next(it) : descriptors_.erase(it);
  // What a resumed run starts from: the state after the frame a submap closed in, or before
  // this frame for one closed at the previous frame.
  for (Submap& c : out.closed)
    c.front_end = c.last_frame < frame
                      ? state_of(patches_before_frame_, descriptors_before_frame_, next_id_before_frame_)
                      : state_of(patches_, descriptors_, next_id_);
  return out;
}

void VideoFrontEnd::remember_closed(const std::vector<Submap>& closed) {
  for (const Submap& c : closed) {
    const SubmapAppearance& a = c.appearance;
    ClosedAppearance w;
    w.order = closed_count_++;
    w.ids = a.feature_ids;
    w.descriptors.resize(a.feature_ids.size());
    for (size_t k = 0; k < a.feature_ids.size() && (k + 1) * kOrbDescriptorBytes <= a.descriptors.size(); ++k)
      std::memcpy(w.descriptors[k].data(), a.descriptors.data() + k * kOrbDescriptorBytes, kOrbDescriptorBytes);
    recall_waiting_.push_back(std::move(w));
  }
  const long newest_recalled = closed_count_ - 1 - std::max(0, options_.recall_skip_recent_submaps);
  while (!recall_waiting_.empty() && recall_waiting_.front().order <= newest_recalled) {
    recall_index_.add(static_cast<int>(recall_ids_.size()), recall_waiting_.front().descriptors);
    recall_ids_.push_back(std::move(recall_waiting_.front().ids));
    recall_waiting_.pop_front();
  }
}

SubmapFrontEndState VideoFrontEnd::state_of(const std::map<long, StoredPatch>& patches,
                                            const std::map<long, OrbDescriptor>& descriptors, long next_id) {
  SubmapFrontEndState s;
  s.present = true;
  s.next_feature_id = next_id;
  for (const auto& [id, p] : patches) {
    SubmapPatch r;
    r.id = id;
    r.size_px = p.patch.rows;
    for (int y = 0; y < p.patch.rows; ++y)
      r.pixels.insert(r.pixels.end(), p.patch.ptr<uint8_t>(y), p.patch.ptr<uint8_t>(y) + p.patch.cols);
    r.feature_px = p.feature_px;
    r.origin_px = p.origin_px;
    r.T_F_C0 = p.T_F_C0;
    s.patches.push_back(std::move(r));
  }
  for (const auto& [id, d] : descriptors) {
    s.descriptor_ids.push_back(id);
    s.descriptors.insert(s.descriptors.end(), d.begin(), d.end());
  }
  return s;
}

void VideoFrontEnd::resume_after(const std::vector<Submap>& done) {
  if (done.empty()) return;
  remember_closed(done);
  const SubmapFrontEndState& s = done.back().front_end;
  if (!s.present)
    throw InputError("submap " + std::to_string(done.back().id) +
                     ": its record has no front-end state (written by an observation run or before format 5)");
  patches_.clear();
  for (const SubmapPatch& r : s.patches) {
    if (r.pixels.size() != static_cast<size_t>(r.size_px) * static_cast<size_t>(r.size_px))
      throw InputError("submap " + std::to_string(done.back().id) + ": a stored patch of the wrong size");
    StoredPatch p;
    p.patch = cv::Mat(r.size_px, r.size_px, CV_8UC1);
    for (int y = 0; y < r.size_px; ++y)
      std::copy(r.pixels.begin() + static_cast<long>(y) * r.size_px, r.pixels.begin() + static_cast<long>(y + 1) * r.size_px,
                p.patch.ptr<uint8_t>(y));
    p.feature_px = r.feature_px;
    p.origin_px = r.origin_px;
    p.T_F_C0 = r.T_F_C0;
    patches_.emplace(r.id, std::move(p));
  }
  descriptors_.clear();
  for (size_t k = 0; k < s.descriptor_ids.size() && (k + 1) * kOrbDescriptorBytes <= s.descriptors.size(); ++k) {
    OrbDescriptor d;
    std::memcpy(d.data(), s.descriptors.data() + k * kOrbDescriptorBytes, kOrbDescriptorBytes);
    descriptors_.emplace(s.descriptor_ids[k], d);
  }
  next_id_ = s.next_feature_id;
}

void VideoFrontEnd::describe_closed(std::vector<Submap>* closed) const {
  for (Submap& s : *closed) {
    SubmapAppearance& a = s.appearance;
    a = SubmapAppearance();
    a.descriptor_bytes = kOrbDescriptorBytes;
    for (const SubmapFeature& f : s.features) {
      if (!f.position_base.allFinite()) continue;
      const auto it = descriptors_.find(f.id);
      if (it == descriptors_.end()) continue;
      a.feature_ids.push_back(f.id);
      a.descriptors.insert(a.descriptors.end(), it->second.begin(), it->second.end());
    }
    s.front_end = state_of(patches_, descriptors_, next_id_);
  }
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
                                        const std::vector<long>& ids, const FilterState& s, VideoFrameStats* st,
                                        std::vector<SearchTrace>* traces) {
  FrameMeasurement m;
  const int r = options_.search.patch_radius_px;
  const SE3 T_B_C1 = camera_pose(s);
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
    if (traces)
      traces->push_back({id, p.mean.segment<2>(2 * static_cast<Eigen::Index>(t)), p.innovation_covariance[t], res.found,
                         res.pixel});
    if (!res.found) continue;
    m.seen[id] = res.pixel;
    ++st->found;
  }
  return m;
}

std::vector<FeatureCandidate> VideoFrontEnd::candidates(const cv::Mat& gray, const TrackerFrameReport& report,
                                                        VideoFrameStats* st) {
  std::vector<FeatureCandidate> out;
  // The manager adds only when too few are matched, or a recalled corner while fewer than its
  // maximum are; detecting otherwise would be wasted time.
  const int matched = static_cast<int>(report.matches.matched.size());
  const bool recall = options_.describe_features && options_.recall_old_features && recall_index_.size() > 0;
  const bool only_recalled = matched >= map_.min_visible_features;
  if (only_recalled && !(recall && matched < map_.max_visible_with_recalled)) return out;
  // A fresh start (the first frame, or the one after a lost track) has no features yet, even if
  // the submap that was just lost predicted some this frame.
  const bool fresh = report.matches.attempted.empty() && report.measured == 0;
  const std::vector<Eigen::Vector2d> none;
  FeatureDetectionOptions detection = options_.detection;
  if (recall) detection.max_per_cell = std::max(detection.max_per_cell, options_.recall_max_corners_per_cell);

  struct Corner {
    Eigen::Vector2d pixel;
    int rank = 0;       // within its cell: 0 for the cell's best
    int distance = -1;  // to the recalled old feature; -1: none
    StoredPatch patch;
    DescribedPixel described;
  };
  std::vector<Corner> corners;
  std::map<int, int> per_cell;
  for (const DetectedCorner& dc : detect_in_empty_cells(gray, fresh ? none : predicted_in_image_, detection)) {
    Corner c;
    c.pixel = dc.pixel;
    c.rank = per_cell[dc.cell]++;
    c.patch = store_patch(gray, dc.pixel, SE3(), options_.warp, options_.search);
    if (!c.patch.valid()) continue;
    corners.push_back(std::move(c));
  }
  if (recall && !corners.empty()) {
    std::vector<Eigen::Vector2d> pixels;
    for (const Corner& c : corners) pixels.push_back(c.pixel);
    const std::vector<DescribedPixel> d = describer_.describe(gray, pixels);  // one call: one blur
    for (size_t k = 0; k < corners.size(); ++k) {
      corners[k].described = d[k];
      if (!d[k].valid) continue;
      // Best and second best over distinct ids: the hand-off puts one feature id in several
      // submaps, and its copies must not void each other in the ratio test. Features still in
      // the state are tracked, not recalled.
      int best = std::numeric_limits<int>::max(), second = best;
      long best_id = -1;
      for (const AppearanceNeighbour& n : recall_index_.neighbours(d[k].descriptor, 8 * kOrbDescriptorBytes)) {
        const long id = recall_ids_[static_cast<size_t>(n.submap)][static_cast<size_t>(n.entry)];
        if (patches_.count(id) || id == best_id) continue;
        if (best_id < 0) {
          best = n.distance;
          best_id = id;
        } else {
          second = n.distance;  // nearest first: the first other id is the second best
          break;
        }
      }
      if (best_id >= 0 && best <= options_.recall_max_hamming_bits &&
          best < options_.recall_ratio * std::min(second, options_.recall_unseen_second_bits))
        corners[k].distance = best;
    }
  }
  // The order the manager takes them in: the recalled corners first, closest match first (the
  // detector's order breaks ties), then the others as the detector ranked them, keeping only as
  // many per cell as without recall, so that an unrecalled start behaves as it always did.
  std::vector<std::tuple<int, int, size_t>> order;  // (group, key, index)
  for (size_t k = 0; k < corners.size(); ++k) {
    if (corners[k].distance >= 0)
      order.emplace_back(0, corners[k].distance, k);
    else if (!only_recalled && corners[k].rank < options_.detection.max_per_cell)
      order.emplace_back(1, 0, k);
  }
  std::stable_sort(order.begin(), order.end());
  for (const auto& [group, key, k] : order) {
    const long id = next_id_++;
    pending_[id] = std::move(corners[k].patch);
    if (corners[k].described.valid) pending_descriptors_[id] = corners[k].described.descriptor;
    out.push_back({id, corners[k].pixel, group == 0});
    if (group == 0) ++st->recalled;
  }
  st->detected += static_cast<long>(out.size());
  return out;
}

}  // namespace srslam
