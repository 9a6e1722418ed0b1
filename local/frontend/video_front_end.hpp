#pragma once
// The image front end of the local layer: one grey frame through the submap builder.
//   predict (the builder) → every predicted feature searched inside its innovation ellipse
//   with its patch warped to the predicted view (active search), at most a budget of them →
//   χ² gate, 1-point RANSAC and the updates (the tracker) → corners detected in the empty
//   cells start as inverse-depth features (the map manager decides which).
// Start-up needs no known target: the first frame's corners start as inverse-depth features
// (ρ0 = 1 ± 1 per metre), the gauge is the first camera, and the scale is arbitrary.
// Appearance: each feature the manager starts also gets an ORB descriptor at its first pixel
// (local/frontend/orb_appearance.hpp); a closed submap carries those of its features in
// Submap::appearance, which is what the global layer recognises a revisited place by.
// Recall (loop-aware selection): new features start only in empty cells and only when too few
// are matched, so on a revisit the detector rarely re-picks the corners an old submap holds,
// and the appearance index then finds too few common points for the Sim(3) RANSAC. So when
// corners are wanted, more of them per cell are detected and described (one ORB call), and
// the ones whose descriptor matches a feature of an older, non-adjacent closed submap go to
// the manager first: the revisit re-selects the old points, under new ids (the global layer's
// appearance candidates then see them as descriptor matches between the two submaps).
#include <Eigen/Core>
#include <deque>
#include <map>
#include <opencv2/core.hpp>
#include <vector>

#include "common/appearance_index.hpp"
#include "local/frontend/active_search.hpp"
#include "local/frontend/feature_detection.hpp"
#include "local/frontend/orb_appearance.hpp"
#include "local/frontend/patch_warp.hpp"
#include "local/submap/submap_builder.hpp"

namespace srslam {

struct VideoFrontEndOptions {
  ActiveSearchOptions search;
  PatchWarpOptions warp;
  FeatureDetectionOptions detection;
  int max_measured_features = 30;  // the per-frame budget of active searches
  bool warp_templates = true;      // false: match the stored patch as it was cut
  bool record_searches = false;    // fill VideoFrameResult::searches (the annotated video)
  bool describe_features = true;   // ORB descriptors for appearance loop detection
  OrbAppearanceOptions appearance;
  // Recall (see the header comment). Needs describe_features.
  bool recall_old_features = true;
  int recall_max_corners_per_cell = 8;  // detected per empty cell when recalling
  int recall_max_hamming_bits = 50;     // of 256: the global layer's acceptance limit
  double recall_ratio = 0.8;            // best < ratio · best of another feature id
  // Recall's index hashing (its distance and ratio fields are unused): the global layer's.
  AppearanceIndexOptions recall_index;
  // The hashing reaches an entry 46 bits away with probability 0.9 (it shares a 10-bit key in
  // one of 16 tables), so a competitor farther than that may exist unseen: the second best is
  // taken as at most this far, and a recalled match must be closer than 0.8 · 46 ≈ 37 bits as
  // well as 0.8 × any competitor seen. Stricter than the exhaustive scan it replaces (which let
  // a 50-bit match with a 63-bit competitor through), never laxer.
  int recall_unseen_second_bits = 46;
  // The closed submaps just before the current one are not recalled from: the predecessor
  // covers the same view, and the global layer does not match against it either.
  int recall_skip_recent_submaps = 1;
};

// What the front end did in one frame.
struct VideoFrameStats {
  long predicted_in_image = 0;  // state features predicted inside the image, with a patch
  long searched = 0;            // of those, within the budget
  long found = 0;               // a match above the NCC threshold
  long warp_refused = 0;        // the predicted view changed the patch too much to warp it
  long warp_unavailable = 0;    // no plane to warp with (searched with the unwarped patch)
  long detected = 0;            // corners offered to the map manager
  long recalled = 0;            // of those, matching a feature of an older submap (offered first)
};

struct VideoFrameResult {
  BuilderFrameReport report;
  std::vector<Submap> closed;  // taken from the builder this frame, in order
  VideoFrameStats stats;
  std::vector<SearchTrace> searches;  // only with VideoFrontEndOptions::record_searches
};

class VideoFrontEnd {
 public:
  VideoFrontEnd(const PinholeRadTanCamera& camera, const VideoFrontEndOptions& options,
                const MapManagementOptions& map_options);

  // One frame (8-bit grey, the calibration's size) through `builder`, which must have been
  // started. Closed submaps are taken from the builder and returned.
  VideoFrameResult process(SubmapBuilder& builder, long frame, double timestamp_s, const cv::Mat& gray);

  size_t stored_patches() const { return patches_.size(); }
  // Whether VideoFrameResult::searches is filled (the sink that drew them may go away mid-run).
  void set_record_searches(bool on) { options_.record_searches = on; }

  // Fills Submap::appearance of submaps closed by the builder outside process() (its finish()):
  // the descriptors of their features, those with a position in the record; and their
  // front_end, the state now. process() does this itself for the submaps it returns.
  void describe_closed(std::vector<Submap>* closed) const;

  // Continues an interrupted run (srslam run --resume) after `done`, the submaps it closed in
  // order: the recall index is rebuilt from their appearance, and the patches, descriptors and
  // next id are the last one's front_end. Call on a fresh front end, with the builder resumed
  // from done.back(). Throws InputError naming the submap when its record has no front_end.
  void resume_after(const std::vector<Submap>& done);

 private:
  FrameMeasurement measure(const cv::Mat& gray, const PredictedMeasurements& predicted, const std::vector<long>& ids,
                           const FilterState& state, VideoFrameStats* stats, std::vector<SearchTrace>* traces);
  std::vector<FeatureCandidate> candidates(const cv::Mat& gray, const TrackerFrameReport& report,
                                           VideoFrameStats* stats);
  // The submap changed: patches move to the new base (a hand-off) or go (a lost track).
  void follow_closed(const std::vector<Submap>& closed);
  // Closed submaps enter the recall index once they are old enough.
  void remember_closed(const std::vector<Submap>& closed);
  // The state a resumed run needs, from these maps and next id.
  static SubmapFrontEndState state_of(const std::map<long, StoredPatch>& patches,
                                      const std::map<long, OrbDescriptor>& descriptors, long next_id);

  const PinholeRadTanCamera& camera_;
  VideoFrontEndOptions options_;
  MapManagementOptions map_;
  std::map<long, StoredPatch> patches_;  // by feature id, poses in the current base
  std::map<long, StoredPatch> pending_;  // candidates of this frame, until the manager decides
  OrbDescriber describer_;
  std::map<long, OrbDescriptor> descriptors_;  // by feature id, the features in the state
  std::map<long, OrbDescriptor> pending_descriptors_;  // this frame's described candidates
  // What recall matches against: the described features of the closed submaps old enough to
  // recall from, in an LSH index hashed as the global layer's, so a corner is compared with the
  // entries that share one of its keys (about 16/1024 of them), not with every stored
  // descriptor (bench_global: 10 µs against 46 µs for a scan at 1000 submaps of 30). Hashing
  // fine enough to reproduce the scan's decisions exactly (8-bit keys × 40 tables) was 10×
  // slower than the scan itself, hence the rule for an unseen second best (above). A submap is added when it leaves the recent window
  // (recall_skip_recent_submaps), so no query has to skip anything; recall_ids_[k] are the
  // feature ids of the k-th submap added, in the order of its descriptors.
  AppearanceIndex recall_index_;
  std::vector<std::vector<long>> recall_ids_;
  struct ClosedAppearance {
    long order = 0;  // closing order, 0, 1, …
    std::vector<long> ids;
    std::vector<BinaryDescriptor> descriptors;
  };
  std::deque<ClosedAppearance> recall_waiting_;  // closed, but still among the recent ones
  long closed_count_ = 0;
  std::vector<Eigen::Vector2d> predicted_in_image_;  // this frame's, for detection
  long next_id_ = 0;
  // The maps and id at the start of this frame (cheap copies: the patches' pixels are shared):
  // a submap the builder closed before the frame (its filter could not go on) ends at the
  // previous frame, and its front_end is this.
  std::map<long, StoredPatch> patches_before_frame_;
  std::map<long, OrbDescriptor> descriptors_before_frame_;
  long next_id_before_frame_ = 0;
};

}  // namespace srslam
