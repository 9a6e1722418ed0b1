// Resuming the local layer from a submap file (srslam run --resume): a builder that continues
// from the record of its last closed submap, read back from its bytes, closes every later
// submap with exactly the bytes of the run that was never interrupted. Checked after a bound
// close, after a close by a lost track (blank frames), and after the first submap, with and
// without the closing frame's new features handed off.
#include <gtest/gtest.h>

#include <set>

#include "common/submap_io.hpp"
#include "datasets/synthetic_world.hpp"
#include "local/submap/submap_builder.hpp"

namespace srslam {
namespace {

struct Feed {
  const Dataset& data;
  std::set<long> blank;  // frames without observations: ten in a row lose the track
};

// Frames [first, end) as srslam run gives them: every observation, and each non-known one as
// a candidate for a new feature. Returns the submaps closed on the way.
std::vector<Submap> process_frames(SubmapBuilder& b, const Feed& feed, long first, long end) {
  std::set<long> known;
  for (const Landmark& k : feed.data.known_points) known.insert(k.id);
  std::vector<Submap> closed;
  for (long f = first; f < end; ++f) {
    FrameObservations seen;
    std::vector<FeatureCandidate> candidates;
    if (!feed.blank.count(f)) {
      const auto [lo, hi] = feed.data.observations_of_frame(f);
      for (size_t i = lo; i < hi; ++i) {
        const Observation& ob = feed.data.observations[i];
        seen[ob.landmark_id] = ob.uv;
        if (!known.count(ob.landmark_id)) candidates.push_back({ob.landmark_id, ob.uv});
      }
    }
    if (b.process(f, feed.data.groundtruth[static_cast<size_t>(f)].timestamp_s, seen, candidates).closed)
      for (Submap& s : b.take_closed()) closed.push_back(std::move(s));
  }
  return closed;
}

void start(SubmapBuilder& b, const Dataset& data) {
  const StampedPose& g0 = data.groundtruth[0];
  const SE3 T_B0_W = SE3(SO3(g0.orientation.toRotationMatrix()), g0.position).inverse();
  std::vector<KnownPoint> known;
  for (const Landmark& k : data.known_points) known.push_back({k.id, T_B0_W * k.position});
  b.start(0, g0.timestamp_s, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), known);
}

void expect_resumed_runs_give_the_same_bytes(bool handoff_features_started_at_close) {
  SyntheticOptions so;
  so.frames = 900;
  so.seed = 5;
  const Dataset data = simulate_scenario("loop", so);
  std::set<long> blank;
  for (long f = 330; f < 345; ++f) blank.insert(f);
  const Feed feed{data, blank};
  const PinholeRadTanCamera camera(data.calibration);
  SubmapBuilderOptions o;
  o.max_features = 30;
  o.filter_options.sigma_pixel_px = 0.5;
  o.handoff_features_started_at_close = handoff_features_started_at_close;
  const long frames = static_cast<long>(data.groundtruth.size());

  SubmapBuilder whole(camera, o);
  start(whole, data);
  std::vector<Submap> all = process_frames(whole, feed, 0, frames);
  whole.finish();
  for (Submap& s : whole.take_closed()) all.push_back(std::move(s));
  ASSERT_GE(all.size(), 5u);
  // Hand-off features the closing export left out: the next export keeps their prior, which a
  // resumed builder can only know from the record.
  long handed_off_not_exported = 0;
  for (const Submap& s : all) {
    std::set<long> exported;
    for (const SubmapFeature& f : s.features) exported.insert(f.id);
    for (const long id : s.handoff.entry_ids) handed_off_not_exported += id >= 0 && !exported.count(id);
  }
  if (handoff_features_started_at_close) {
    EXPECT_GT(handed_off_not_exported, 0);
  }

  std::vector<size_t> resume_points = {0, all.size() / 2};
  for (size_t k = 0; k + 1 < all.size(); ++k)
    if (all[k].closed_by_lost_track) resume_points.push_back(k);
  ASSERT_EQ(resume_points.size(), 3u) << "the blank frames should lose the track once";

  for (size_t k : resume_points) {
    SCOPED_TRACE("resumed after submap " + std::to_string(k));
    const Submap record = deserialize_submap(serialize_submap(all[k]), "record");
    SubmapBuilder resumed(camera, o);
    resumed.resume_after(record);
    std::vector<Submap> rest = process_frames(resumed, feed, record.last_frame + 1, frames);
    resumed.finish();
    for (Submap& s : resumed.take_closed()) rest.push_back(std::move(s));
    ASSERT_EQ(rest.size(), all.size() - k - 1);
    for (size_t i = 0; i < rest.size(); ++i) {
      SCOPED_TRACE("submap " + std::to_string(k + 1 + i));
      EXPECT_TRUE(serialize_submap(rest[i]) == serialize_submap(all[k + 1 + i]));
    }
    EXPECT_EQ(rest.back().run_counters.frames_tracked, all.back().run_counters.frames_tracked);
  }
  // The counters are the run's: every frame but the blank ones and the restart is tracked.
  EXPECT_GE(all.back().run_counters.frames_tracked, frames - static_cast<long>(blank.size()) - 12);
  EXPECT_EQ(all.back().run_counters.max_state_dim, whole.max_state_dim());
}

TEST(SubmapResume, ContinuingFromAReadBackRecordGivesTheSameBytes) { expect_resumed_runs_give_the_same_bytes(false); }

// With the features started in the closing frame handed off (and left out of that export).
TEST(SubmapResume, SameBytesWhenTheClosingFrameIsHandedOff) { expect_resumed_runs_give_the_same_bytes(true); }

}  // namespace
}  // namespace srslam
