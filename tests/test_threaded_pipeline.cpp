// The threaded pipeline (the global layer on its own thread, frames decoded on another) against
// the inline one: the local layer must not notice the threads, so the open-loop trajectory of a
// threaded run is bit for bit the --deterministic one, on a synthetic loop (global worker) and on
// a rendered video (global worker and frame prefetcher). scripts/tsan runs these tests under
// ThreadSanitizer, where any data race between the threads fails them.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "apps/pipeline/pipeline_config.hpp"
#include "apps/pipeline/run_pipeline.hpp"
#include "apps/pipeline/tracking_session.hpp"
#include "apps/pipeline/video_run_loop.hpp"
#include "datasets/dataset.hpp"
#include "datasets/render_dataset.hpp"
#include "datasets/synthetic_world.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

class ThreadedPipeline : public TempDirTest {
 protected:
  nlohmann::json run(const std::string& input, const std::string& name, bool deterministic) {
    RunOptions o;
    o.input_dir = input;
    o.config_path = config_;
    o.out_dir = (dir_ / name).string();
    o.deterministic = deterministic;
    o.progress = false;
    EXPECT_EQ(run_slam(o), 0);
    return nlohmann::json::parse(file_bytes(dir_ / name / "summary.json"));
  }
  std::string config_;  // optional settings file for both runs
  // 150 rendered frames of the room (seed 2, generated textures); empty if the render failed.
  std::string render_room() {
    RenderDatasetOptions r;
    r.frames = 150;
    r.seed = 2;
    r.procedural_textures_only = true;
    const std::string data = (dir_ / "room").string();
    return write_rendered_dataset(data, r).frames == 150 ? data : std::string();
  }
  void expect_same_local_layer(const std::string& input) {
    const nlohmann::json threaded = run(input, "threaded", false);
    const nlohmann::json inline_run = run(input, "inline", true);
    EXPECT_TRUE(threaded["completed"].get<bool>());
    EXPECT_GE(threaded["submaps"].get<long>(), 2);
    EXPECT_EQ(threaded["submaps"], inline_run["submaps"]);
    const std::string open = file_bytes(dir_ / "threaded" / "trajectory_open_loop.txt");
    EXPECT_FALSE(open.empty());
    EXPECT_EQ(open, file_bytes(dir_ / "inline" / "trajectory_open_loop.txt"));
    EXPECT_LT(threaded["ate"]["ate_percent_of_path"].get<double>(), 1.0);
  }
};

TEST_F(ThreadedPipeline, SyntheticLoopLocalLayerIgnoresTheGlobalThread) {
  SyntheticOptions so;
  so.frames = 450;
  so.seed = 4;
  so.gross_outlier_fraction = 0.03;
  const std::string data = (dir_ / "data").string();
  write_dataset(data, simulate_scenario("loop", so));
  expect_same_local_layer(data);
}

TEST_F(ThreadedPipeline, RenderedVideoLocalLayerIgnoresDecodeAndGlobalThreads) {
  const std::string data = render_room();
  ASSERT_FALSE(data.empty());
  // Small submaps, so that the worker gets submaps while frames are still being decoded.
  config_ = (dir_ / "small_submaps.yaml").string();
  std::ofstream(config_) << "%YAML:1.0\n---\nsubmap:\n  max_features: 30\n";
  expect_same_local_layer(data);
}

// The live views of srslam::System (TrackingSession's world_pose, trajectory, map_points,
// loops) read the global layer's snapshot while its thread solves: under ThreadSanitizer
// (scripts/tsan) this is where a race would show. The frames' own poses do not depend on the
// thread, so the finished trajectory's open loop equals the inline one.
TEST_F(ThreadedPipeline, LiveViewsReadTheGlobalLayerWhileItSolves) {
  const std::string data = render_room();
  ASSERT_FALSE(data.empty());
  PipelineConfig cfg = video_pipeline_defaults();
  cfg.local.max_features = 30;  // small submaps: the worker solves while frames are tracked
  VideoInput in = open_video_input(data, "", 0.0);
  TrackingSession session(in.calibration, cfg, {});
  Frame f;
  long placed = 0, views = 0;
  while (in.source->next(&f)) {
    const VideoTrackerFrame t = session.track_image(f.index, f.timestamp_s, f.gray);
    placed += session.world_pose(t.submap, t.T_B_C).has_value();
    views += static_cast<long>(session.trajectory().size() + session.map_points().size() + session.loops().size());
  }
  session.finish();
  EXPECT_GE(session.submaps_closed(), 2);
  EXPECT_EQ(placed, 150);
  EXPECT_GT(views, 0);
  EXPECT_EQ(session.trajectory().size(), 150u);
}

}  // namespace
}  // namespace srslam
