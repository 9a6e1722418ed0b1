#pragma once
// The image front end of the local layer: one grey frame through the submap builder.
//   predict (the builder) → every predicted feature searched inside its innovation ellipse
//   with its patch warped to the predicted view (active search), at most a budget of them →
//   χ² gate, 1-point RANSAC and the updates (the tracker) → corners detected in the empty
//   cells start as inverse-depth features (the map manager decides which).
// Start-up needs no known target: the first frame's corners start as inverse-depth features
// (ρ0 = 1 ± 1 per metre), the gauge is the first camera, and the scale is arbitrary.
#include <Eigen/Core>
#include <map>
#include <opencv2/core.hpp>
#include <vector>

#include "local/active_search.hpp"
#include "local/feature_detection.hpp"
#include "local/patch_warp.hpp"
#include "local/submap_builder.hpp"

namespace srslam {

struct VideoFrontEndOptions {
  ActiveSearchOptions search;
  PatchWarpOptions warp;
  FeatureDetectionOptions detection;
  int max_measured_features = 30;  // the per-frame budget of active searches
  bool warp_templates = true;      // false: match the stored patch as it was cut
};

// What the front end did in one frame.
struct VideoFrameStats {
  long predicted_in_image = 0;  // state features predicted inside the image, with a patch
  long searched = 0;            // of those, within the budget
  long found = 0;               // a match above the NCC threshold
  long warp_refused = 0;        // the predicted view changed the patch too much to warp it
  long warp_unavailable = 0;    // no plane to warp with (searched with the unwarped patch)
  long detected = 0;            // corners offered to the map manager
};

struct VideoFrameResult {
  BuilderFrameReport report;
  std::vector<Submap> closed;  // taken from the builder this frame, in order
  VideoFrameStats stats;
};

class VideoFrontEnd {
 public:
  VideoFrontEnd(const PinholeRadTanCamera& camera, const VideoFrontEndOptions& options,
                const MapManagementOptions& map_options);

  // One frame (8-bit grey, the calibration's size) through `builder`, which must have been
  // started. Closed submaps are taken from the builder and returned.
  VideoFrameResult process(SubmapBuilder& builder, long frame, double timestamp_s, const cv::Mat& gray);

  size_t stored_patches() const { return patches_.size(); }

 private:
  FrameMeasurement measure(const cv::Mat& gray, const PredictedMeasurements& predicted, const std::vector<long>& ids,
                           const FilterState& state, VideoFrameStats* stats);
  std::vector<FeatureCandidate> candidates(const cv::Mat& gray, const TrackerFrameReport& report,
                                           VideoFrameStats* stats);
  // The submap changed: patches move to the new base (a hand-off) or go (a lost track).
  void follow_closed(const std::vector<Submap>& closed);

  const PinholeRadTanCamera& camera_;
  VideoFrontEndOptions options_;
  MapManagementOptions map_;
  std::map<long, StoredPatch> patches_;  // by feature id, poses in the current base
  std::map<long, StoredPatch> pending_;  // candidates of this frame, until the manager decides
  std::vector<Eigen::Vector2d> predicted_in_image_;  // this frame's, for detection
  long next_id_ = 0;
};

}  // namespace srslam
