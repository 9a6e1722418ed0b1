#pragma once
// One frame of the local layer: predict, predict every feature's measurement (the search
// regions), gate and update with what was found, then let the map manager add, convert and
// delete features. The tracker steps one filter, or several in lockstep (the consistency
// experiments): decisions come from the reference, the first filter still going.
//
// Where the pixels come from is the caller's business: synthetic observations carry the
// landmark id; the video front end finds them by active search inside the predicted regions.
#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "common/camera.hpp"
#include "local/features/lockstep.hpp"
#include "local/features/map_management.hpp"
#include "local/features/one_point_ransac.hpp"

namespace srslam {

struct TrackerOptions {
  double gate_probability = 0.999;  // χ²(2) gate on each innovation against its 2×2 block
  int min_matched_for_tracked = 6;  // a frame is tracked when at least this many were used
  // 1-point RANSAC after the gate (the video front end's matches can be wrong; the synthetic
  // datasets' outliers are left to the gate, as their regression figures were measured).
  bool one_point_ransac = false;
  OnePointRansacOptions ransac;
  uint64_t ransac_seed = 1;  // combined with the frame index: every frame's draw is repeatable
  MapManagementOptions map;
};

// Pixels found in one frame, by feature (or known point) id.
using FrameObservations = std::map<long, Eigen::Vector2d>;

struct KnownPoint {
  long id = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
};

struct TrackerFrameReport {
  FrameMatchReport matches;  // state features searched for and used
  long measured = 0;         // targets in the update, known points included
  long gated_out = 0;        // found but rejected by the χ² gate
  long ransac_rejected = 0;  // passed the gate, then outside the consensus and not rescued
  long rescued = 0;          // high-innovation inliers taken in the second update
  int hypotheses = 0;
  long hypothesis_failures = 0;  // one-match updates the filter refused (counted, then skipped)
  bool tracked = false;      // at least min_matched_for_tracked used
  MapDecisions decisions;    // what manage() did (after refusals were dropped)
};

class Tracker {
 public:
  // `filters` are initialised alike by the caller; the tracker does not own them.
  Tracker(std::vector<Filter*> filters, const TrackerOptions& options, int image_width, int image_height,
          std::vector<KnownPoint> known_points = {});

  void predict(double dt_s);
  // Predicts every state feature and every known point in `seen`; the reference's
  // predictions (with predictable = every filter could predict it) are kept for update().
  const PredictedMeasurements& predict_targets(const FrameObservations& seen);
  // Ids of the targets of the last predict_targets, in order.
  const std::vector<long>& target_ids() const { return target_ids_; }
  // Gate, update and record the matches. `seen` must be what predict_targets was given (or a
  // subset of it). `searched`: the features that were looked for (a front end with a budget
  // does not search every one); null means every feature predicted in the image. Only those
  // count as attempts for the map manager's deletion rule.
  TrackerFrameReport update(long frame, const FrameObservations& seen, const std::vector<long>* searched = nullptr);
  // Map decisions from `candidates` (pixels where features could start), applied in lockstep.
  MapDecisions manage(long frame, const std::vector<FeatureCandidate>& candidates);

  // Takes a filter out of the run (its caller found it broken, e.g. a non-finite NEES).
  void retire(size_t filter, const std::string& why) { fail(filter, why); }

  // The filters still going, reference first.
  std::vector<Filter*> alive() const;
  bool any_alive() const { return !alive().empty(); }
  bool failed(size_t filter) const { return failed_[filter]; }
  const std::string& failure_reason(size_t filter) const { return failure_what_[filter]; }
  long recoveries(size_t filter) const { return recoveries_[filter]; }
  long realigned_steps() const { return realigned_; }
  long refused_feature_operations() const { return refused_; }
  const MapManager& map_manager() const { return manager_; }

 private:
  void fail(size_t f, const std::string& why);
  // refusable: a feature operation that a filter may decline without being broken.
  void run(const LockstepOperation& op, bool refusable, bool* refused = nullptr);
  // The reference's predictions, with predictable = every filter still going could predict it.
  PredictedMeasurements predict_in_every_filter(const std::vector<MeasurementTarget>& targets);
  // The consensus step: updates with the low-innovation inliers, then with the rescued ones;
  // returns the indices of `chosen` that were used.
  std::vector<size_t> update_by_consensus(long frame, const std::vector<size_t>& chosen,
                                          const std::vector<Eigen::Vector2d>& z, TrackerFrameReport* rep);

  std::vector<Filter*> filters_;
  std::vector<size_t> order_;  // preferred reference first
  TrackerOptions options_;
  int width_, height_;
  std::vector<KnownPoint> known_;
  MapManager manager_;
  double gate_;
  long frame_ = 0;

  PredictedMeasurements predicted_;
  std::vector<long> target_ids_;
  size_t feature_targets_ = 0;  // the first targets are state features, the rest known points
  std::vector<Eigen::Vector2d> predicted_pixels_;  // per layout entry, NaN where unpredictable

  std::vector<bool> failed_;
  std::vector<std::string> failure_what_;
  std::vector<long> recoveries_;
  long realigned_ = 0, refused_ = 0;
};

}  // namespace srslam
