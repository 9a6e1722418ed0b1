#pragma once
// Which features to add, delete and convert, frame by frame. Policy only: the manager reads
// the predicted measurements and the match results and returns decisions; the caller applies
// them to its filter (or, in lockstep, to every filter at once), so that one decision is
// taken once (docs/algorithm.md §7).
//
// The anchors are SceneLib's and Civera et al.'s policies:
//   - keep between min and max visible features; when fewer are matched, start new ones in
//     the image regions that have none (a grid of cells), a bounded number per frame;
//   - a feature predicted in the image is an *attempt*; if it keeps failing to match (after
//     a few attempts, fewer than half matched) it is deleted;
//   - inverse-depth features whose linearity index drops below the threshold become XYZ;
//   - the state stays bounded: beyond max_features, the features unseen for longest go;
//   - a *recalled* candidate (its appearance matches a feature of an older submap: a revisit,
//     see local/frontend/video_front_end.hpp) may also start when enough are matched, under its own
//     bounds (max_visible_with_recalled, max_recalled_per_frame), wherever it is far enough
//     from the rest: the Sim(3) verification of a revisit needs some 8 old points re-selected
//     with a usable depth, and the plain bounds, made to keep a small state, start too few in
//     the short stretch of a revisit (the rendered loop: 7 inliers of 8 at the plain bounds).
#include <Eigen/Core>
#include <map>
#include <vector>

#include "local/features/scene_depth.hpp"
#include "local/filter/filter.hpp"

namespace srslam {

struct MapManagementOptions {
  int min_visible_features = 12;     // start new features when fewer than this are matched
  int max_visible_features = 20;     // never start so many that more than this are visible
  int max_new_per_frame = 4;
  // Recalled candidates start while fewer than this are visible (30 made submaps fill so fast
  // that lab_wall there-and-back split into 21 and drifted more; 20 missed the rendered loop).
  int max_visible_with_recalled = 25;
  int max_recalled_per_frame = 4;  // recalled candidates started per frame (with the rest)
  int grid_cols = 4, grid_rows = 3;  // image cells; a new feature goes to a cell with none
  double border_px = 10.0;           // candidates this close to the image edge are refused
  double min_separation_px = 15.0;   // from every predicted feature
  int min_attempts_before_delete = 10;
  double min_match_ratio = 0.5;      // matched / attempted below this (after the minimum) → delete
  int max_features = 60;             // the state bound, in features
  int max_conversions_per_frame = 2;
  double linearity_threshold = 0.1;  // Civera et al.'s L_d for ID → XYZ
  // Where a new feature's ρ0 comes from (local/features/scene_depth.hpp), else the filter's
  // configured prior: the known points of a start target (metric, so they tell the scene's
  // depth from the first frame on), and the map's determined features. Measured 2026-12-22
  // (docs/findings.md): the start target made the first submap's export consistent; the map's
  // features made the open loops worse on the synthetic and the rendered loops, so they are off.
  bool inverse_depth_from_known_points = true;
  bool inverse_depth_from_map = false;
};

// A pixel where a new feature could start (a detected corner, or a synthetic observation).
struct FeatureCandidate {
  long id = 0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  bool recalled = false;  // matches a feature of an older submap (see the header comment)
};

// What happened to each state feature this frame.
struct FrameMatchReport {
  std::vector<long> attempted;  // predicted inside the image (searched for)
  std::vector<long> matched;    // of those, found and used in the update
};

struct MapDecisions {
  std::vector<long> delete_ids;
  std::vector<NewFeature> add;
  std::vector<long> convert_ids;
};

class MapManager {
 public:
  MapManager(const MapManagementOptions& options, int image_width, int image_height)
      : options_(options), width_(image_width), height_(image_height) {}

  // Records this frame's attempts and matches (frame: the frame index).
  void record(long frame, const FrameMatchReport& report);

  // The decisions for this frame, given the filter after its update, the pixels at which the
  // state's features are predicted (predicted[k] for layout entry k, NaN where unpredictable)
  // and the candidates for new features. Conversions are read from the filter's marginals.
  // known_points: metric points outside the state (a start target), which tell the new
  // features' inverse depth (local/features/scene_depth.hpp) before the map can.
  MapDecisions decide(long frame, const Filter& filter, const std::vector<Eigen::Vector2d>& predicted,
                      const std::vector<FeatureCandidate>& candidates,
                      const std::vector<Eigen::Vector3d>& known_points = {}) const;

  // Forget the records of features the caller has removed (or that the filter refused).
  void forget(const std::vector<long>& ids);

  const MapManagementOptions& options() const { return options_; }

 private:
  struct Track {
    long attempts = 0, matches = 0;
    long last_matched_frame = -1;
    long first_frame = -1;
  };
  bool inside(const Eigen::Vector2d& px, double margin) const;
  int cell_of(const Eigen::Vector2d& px) const;

  MapManagementOptions options_;
  int width_, height_;
  std::map<long, Track> tracks_;
  long last_frame_ = -1;
  std::vector<long> matched_last_;
};

}  // namespace srslam
