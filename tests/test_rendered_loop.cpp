// The rendered loop end to end: `srslam run` on a rendered video of the textured room (the
// video front end: detection, warped-patch active search, 1-point RANSAC, submaps), evaluated
// against the render's exact ground truth. Procedural textures, so the test does not depend on
// ../shared. Asserted: ≥ 97 % of frames tracked, the return to the start closed as an
// appearance loop, and ATE ≤ 1 % of the path with it; the joined map no worse than the pose
// graph; with --no-loop-closure, no loop. Not asserted, because it does not hold
// (docs/findings.md): that the closed loop beats the open loop's ATE.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "apps/pipeline/run_pipeline.hpp"
#include "datasets/render_dataset.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

class RenderedLoop : public TempDirTest {};

TEST_F(RenderedLoop, TracksTheRenderedRoomWithinOnePercentOfThePath) {
  RenderDatasetOptions r;
  r.frames = 600;
  r.seed = 1;
  r.procedural_textures_only = true;
  const std::string data = (dir_ / "room").string();
  const RenderDatasetReport rep = write_rendered_dataset(data, r);
  ASSERT_EQ(rep.frames, 600);
  RunOptions o;
  o.input_dir = data;
  o.out_dir = (dir_ / "out").string();
  o.deterministic = true;
  o.progress = false;
  ASSERT_EQ(run_slam(o), 0);
  std::ifstream in(o.out_dir + "/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_TRUE(s["completed"].get<bool>());
  EXPECT_EQ(s["frames"].get<long>(), 600);
  const double tracked = static_cast<double>(s["frames_tracked"].get<long>()) / 600.0;
  const double ate_percent = s["ate"]["ate_percent_of_path"].get<double>();
  std::printf("rendered loop: %.1f %% of frames tracked, %ld submaps, %ld loops, ATE %.3f m (%.2f %% of %.1f m; "
              "open loop %.3f m)\n",
              100 * tracked, s["submaps"].get<long>(), s["loops_closed"].get<long>(), s["ate"]["ate_rmse"].get<double>(),
              ate_percent, rep.path_length_m, s["ate_open_loop"]["ate_rmse"].get<double>());
  EXPECT_GE(tracked, 0.97);
  EXPECT_GE(s["loops_closed"].get<long>(), 1);
  EXPECT_LE(ate_percent, 1.0);
  // The joined map is no worse than the pose graph's, with its descriptor loop as a base edge
  // (the default) or tied into it (2026-12-22: 0.159 and 0.142 against 0.25 %).
  ASSERT_TRUE(s.contains("ate_joined"));
  std::printf("joined %.3f %% (%ld base edges)\n", s["ate_joined"]["ate_percent_of_path"].get<double>(),
              s["joining"]["base_edges"].get<long>());
  EXPECT_EQ(s["joining"]["base_edges"].get<long>(), s["loops_closed"].get<long>());
  EXPECT_LE(s["ate_joined"]["ate_rmse"].get<double>(), s["ate"]["ate_rmse"].get<double>());
  const std::string tied_config = (dir_ / "tied.yaml").string();
  std::ofstream(tied_config) << "%YAML:1.0\n---\njoining:\n  tie_descriptor_pairs: true\n";
  o.config_path = tied_config;
  o.out_dir = (dir_ / "tied").string();
  ASSERT_EQ(run_slam(o), 0);
  std::ifstream tied_in(o.out_dir + "/summary.json");
  const nlohmann::json tied = nlohmann::json::parse(tied_in);
  EXPECT_LE(tied["ate_joined"]["ate_rmse"].get<double>(), tied["ate"]["ate_rmse"].get<double>());
  EXPECT_EQ(tied["joining"]["base_edges"].get<long>(), 0);  // the tied loop is not also an edge
  o.config_path.clear();

  // --no-loop-closure closes none, appearance loops included: the output is the open loop.
  o.out_dir = (dir_ / "open").string();
  o.no_loop_closure = true;
  ASSERT_EQ(run_slam(o), 0);
  std::ifstream open_in(o.out_dir + "/summary.json");
  const nlohmann::json open = nlohmann::json::parse(open_in);
  EXPECT_EQ(open["loops_closed"].get<long>(), 0);
  EXPECT_NEAR(open["ate"]["ate_rmse"].get<double>(), open["ate_open_loop"]["ate_rmse"].get<double>(),
              1e-3 * open["ate_open_loop"]["ate_rmse"].get<double>());
}

}  // namespace
}  // namespace srslam
