#pragma once
// A synthetic dataset fed to a SubmapBuilder frame by frame, as `srslam run` does it (the
// known points in the first base's frame, every other observation a feature candidate).
#include <map>
#include <memory>
#include <set>
#include <vector>

#include "datasets/dataset.hpp"
#include "local/submap/submap_builder.hpp"
#include "tests/support/reanchored_filter.hpp"

namespace srslam {

struct BuilderFeed {
  long frames = -1;        // frames [0, frames); -1: all
  std::set<long> blank;    // frames given no observations at all (a lost track)
  long known_until = -1;   // known-point observations up to this frame only; -1: all
  long reanchor_after = -1;  // reanchor_at_camera() (tests/support/reanchored_filter.hpp) after this frame; -1: never
};

struct BuiltRun {
  std::vector<Submap> submaps;  // every submap closed, the last one by finish()
  long tracked = 0;
  std::map<long, SubmapCloseDiagnostics> close_diagnostics;  // by submap id
  // With reanchor_after: the filter as the export saw it after the last frame, and the rotation
  // reference of the kept camera pose.
  std::shared_ptr<const Filter> final_export;
  bool reanchored = false;  // reanchor_at_camera() accepted the submap it was called on
  Eigen::Matrix3d reanchor_rotation_reference = Eigen::Matrix3d::Identity();
};

// One frame's input as `srslam run` gives it: every observation (the known points' only when
// with_known), and every observation of a feature as a candidate.
struct FrameInput {
  FrameObservations seen;
  std::vector<FeatureCandidate> candidates;
};
inline FrameInput frame_input(const Dataset& data, long f, const std::set<long>& known_ids, bool with_known) {
  FrameInput in;
  const auto [lo, hi] = data.observations_of_frame(f);
  for (size_t i = lo; i < hi; ++i) {
    const Observation& ob = data.observations[i];
    const bool is_known = known_ids.count(ob.landmark_id) > 0;
    if (is_known && !with_known) continue;
    in.seen[ob.landmark_id] = ob.uv;
    if (!is_known) in.candidates.push_back({ob.landmark_id, ob.uv});
  }
  return in;
}

// The known points in the first base's frame, and their ids.
inline std::vector<KnownPoint> known_points_in_first_base(const Dataset& data, std::set<long>* ids) {
  const StampedPose& g0 = data.groundtruth[0];
  const SE3 T_W_B0(SO3(g0.orientation.toRotationMatrix()), g0.position);
  std::vector<KnownPoint> known;
  for (const Landmark& k : data.known_points) {
    known.push_back({k.id, T_W_B0.inverse() * k.position});
    ids->insert(k.id);
  }
  return known;
}

inline BuiltRun run_builder(const Dataset& data, const SubmapBuilderOptions& o, const BuilderFeed& feed = {}) {
  const PinholeRadTanCamera camera(data.calibration);
  SubmapBuilder b(camera, o);
  std::set<long> known_ids;
  const std::vector<KnownPoint> known = known_points_in_first_base(data, &known_ids);
  b.start(0, data.groundtruth[0].timestamp_s, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), known);
  BuiltRun run;
  const long frames = feed.frames >= 0 ? feed.frames : static_cast<long>(data.groundtruth.size());
  for (long f = 0; f < frames; ++f) {
    FrameInput in;
    if (!feed.blank.count(f)) in = frame_input(data, f, known_ids, feed.known_until < 0 || f <= feed.known_until);
    run.tracked += b.process(f, data.groundtruth[static_cast<size_t>(f)].timestamp_s, in.seen, in.candidates).tracker.tracked;
    for (Submap& s : b.take_closed()) run.submaps.push_back(std::move(s));
    if (f == feed.reanchor_after) run.reanchored = reanchor_at_camera(b, &run.reanchor_rotation_reference);
  }
  if (feed.reanchor_after >= 0) {
    run.final_export = b.export_copy(false);
  }
  b.finish();
  for (Submap& s : b.take_closed()) run.submaps.push_back(std::move(s));
  run.close_diagnostics = b.close_diagnostics();
  return run;
}

}  // namespace srslam
