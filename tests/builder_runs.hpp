#pragma once
// A synthetic dataset fed to a SubmapBuilder frame by frame, as `srslam run` does it (the
// known points in the first base's frame, every other observation a feature candidate).
#include <map>
#include <set>
#include <vector>

#include "datasets/dataset.hpp"
#include "local/submap_builder.hpp"

namespace srslam {

struct BuilderFeed {
  long frames = -1;        // frames [0, frames); -1: all
  std::set<long> blank;    // frames given no observations at all (a lost track)
  long known_until = -1;   // known-point observations up to this frame only; -1: all
};

struct BuiltRun {
  std::vector<Submap> submaps;  // every submap closed, the last one by finish()
  long tracked = 0;
  std::map<long, SubmapCloseDiagnostics> close_diagnostics;  // by submap id
};

inline BuiltRun run_builder(const Dataset& data, const SubmapBuilderOptions& o, const BuilderFeed& feed = {}) {
  const PinholeRadTanCamera camera(data.calibration);
  SubmapBuilder b(camera, o);
  const StampedPose& g0 = data.groundtruth[0];
  const SE3 T_W_B0(SO3(g0.orientation.toRotationMatrix()), g0.position);
  std::vector<KnownPoint> known;
  std::set<long> known_ids;
  for (const Landmark& k : data.known_points) {
    known.push_back({k.id, T_W_B0.inverse() * k.position});
    known_ids.insert(k.id);
  }
  b.start(0, g0.timestamp_s, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), known);
  BuiltRun run;
  const long frames = feed.frames >= 0 ? feed.frames : static_cast<long>(data.groundtruth.size());
  for (long f = 0; f < frames; ++f) {
    FrameObservations seen;
    std::vector<FeatureCandidate> cand;
    if (!feed.blank.count(f)) {
      const auto [lo, hi] = data.observations_of_frame(f);
      for (size_t i = lo; i < hi; ++i) {
        const Observation& ob = data.observations[i];
        const bool is_known = known_ids.count(ob.landmark_id) > 0;
        if (is_known && feed.known_until >= 0 && f > feed.known_until) continue;
        seen[ob.landmark_id] = ob.uv;
        if (!is_known) cand.push_back({ob.landmark_id, ob.uv});
      }
    }
    run.tracked += b.process(f, data.groundtruth[static_cast<size_t>(f)].timestamp_s, seen, cand).tracker.tracked;
    for (Submap& s : b.take_closed()) run.submaps.push_back(std::move(s));
  }
  b.finish();
  for (Submap& s : b.take_closed()) run.submaps.push_back(std::move(s));
  run.close_diagnostics = b.close_diagnostics();
  return run;
}

}  // namespace srslam
