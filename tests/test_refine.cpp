// srslam refine end to end (apps/pipeline/refine_run.hpp): a finished run's keyframes and
// landmarks bundle-adjusted offline, every frame's pose solved again, the map written as a COLMAP
// model. Judged against the ground truth beside the online estimate it starts from, and the
// COLMAP model against COLMAP's own reader (colmap model_analyzer) when it is installed
// (scripts/setup installs it).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "apps/commands/commands.hpp"
#include "apps/pipeline/refine_run.hpp"
#include "apps/pipeline/run_pipeline.hpp"
#include "common/error.hpp"
#include "common/submap_io.hpp"
#include "datasets/dataset.hpp"
#include "tests/support/render_cache.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

// The data lines of a COLMAP text file (comments left out).
std::vector<std::string> data_lines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);)
    if (!l.empty() && l[0] != '#') lines.push_back(l);
  return lines;
}

std::string command_output(const std::string& command) {
  std::string out;
  FILE* p = popen(command.c_str(), "r");
  if (p == nullptr) return out;
  char buf[4096];
  while (fgets(buf, sizeof buf, p) != nullptr) out += buf;
  pclose(p);
  return out;
}

class Refine : public TempDirTest {
 protected:
  // `srslam run --deterministic` on `input` into DIR/run, then `srslam refine`; the refined summary.
  nlohmann::json run_and_refine(const std::string& input) {
    RunOptions o;
    o.input_dir = input;
    o.out_dir = run_dir();
    o.deterministic = true;
    o.progress = false;
    EXPECT_EQ(run_slam(o), 0);
    RefineOptions r;
    r.run_dir = o.out_dir;
    r.progress = false;
    EXPECT_EQ(run_refine(r), 0);
    return read_json(o.out_dir + "/refined/summary.json");
  }
  std::string run_dir() const { return (dir_ / "run").string(); }
};

// The rendered room (600 frames, one loop): the refined trajectory is at least three times
// closer to the truth than the online one (2026-12-22: 0.075 against 0.25 % of the path), the
// keyframes' reprojection errors fall, and the COLMAP model holds what the summary counts.
TEST_F(Refine, RenderedLoopRefinesToAThirdOfTheOnlineError) {
  const std::string data = cached_render(
      "loop600_procedural", {"--scenario", "loop", "--render", "--frames", "600", "--seed", "1", "--procedural-textures"});
  ASSERT_FALSE(data.empty());
  const nlohmann::json s = run_and_refine(data);
  const std::string out = run_dir();
  const double refined = s["ate"]["ate_percent_of_path"].get<double>();
  const double online = s["ate_online"]["ate_percent_of_path"].get<double>();
  std::printf("refined ATE %.4f %% of the path, online %.4f %%; reprojection RMS %.3f → %.3f px; %ld keyframes\n",
              refined, online, s["reprojection_rms_px_before"].get<double>(),
              s["reprojection_rms_px_after"].get<double>(), s["keyframes"].get<long>());
  EXPECT_LE(refined, online / 3.0);
  EXPECT_LT(s["reprojection_rms_px_after"].get<double>(), s["reprojection_rms_px_before"].get<double>());
  EXPECT_EQ(s["frames"].get<long>(), s["ate"]["matched_poses"].get<long>());
  EXPECT_GE(s["frames"].get<long>(), 598);
  for (const char* f : {"trajectory.txt", "map.ply", "reprojection_errors.png"})
    EXPECT_TRUE(std::filesystem::exists(out + "/refined/" + f)) << f;

  const std::string colmap = out + "/refined/colmap";
  const std::vector<std::string> cameras = data_lines(colmap + "/cameras.txt");
  ASSERT_EQ(cameras.size(), 1u);
  EXPECT_EQ(cameras[0].rfind("1 OPENCV 640 480 ", 0), 0u) << cameras[0];
  const long keyframes = s["keyframes"].get<long>(), landmarks = s["landmarks"].get<long>();
  EXPECT_EQ(static_cast<long>(data_lines(colmap + "/images.txt").size()), 2 * keyframes);
  EXPECT_EQ(static_cast<long>(data_lines(colmap + "/points3D.txt").size()), landmarks);
  EXPECT_EQ(s["colmap_images"].get<long>(), keyframes);
  // Every image images.txt names is there.
  const std::vector<std::string> images = data_lines(colmap + "/images.txt");
  for (std::size_t i = 0; i < images.size(); i += 2) {
    const std::string name = images[i].substr(images[i].rfind(' ') + 1);
    EXPECT_TRUE(std::filesystem::exists(colmap + "/images/" + name)) << name;
  }

  // COLMAP's own reader, when installed: the counts written, and a mean reprojection error
  // ≤ 1.5 px by its own projection (its pixel convention, its OPENCV model).
  if (std::system("command -v colmap >/dev/null 2>&1") != 0) GTEST_SKIP() << "colmap is not installed (scripts/setup installs it)";
  const std::string report = command_output("colmap model_analyzer --path '" + colmap + "' 2>&1");
  std::printf("%s", report.c_str());
  const auto number_after = [&](const std::string& label) {
    const std::size_t at = report.find(label);
    if (at == std::string::npos) return -1.0;
    return std::atof(report.c_str() + at + label.size());
  };
  EXPECT_EQ(static_cast<long>(number_after("Registered images: ")), keyframes) << report;
  EXPECT_EQ(static_cast<long>(number_after("Points: ")), landmarks) << report;
  const double error = number_after("Mean reprojection error: ");
  EXPECT_GE(error, 0.0) << report;
  EXPECT_LE(error, 1.5) << report;
}

// A synthetic loop (exact associations, σ = 0.5 px per axis): the keyframes' reprojection RMS
// after the solve is the noise's (a 2D error has RMS σ·√2, less what the fit absorbs). Its ATE
// is printed, not asserted: on synthetic loops the refined trajectory is worse than the online
// one (2026-12-22: 0.23 against 0.074 % here; docs/findings.md).
TEST_F(Refine, SyntheticLoopReachesTheImageNoise) {
  SimulateCommandOptions sim;
  sim.scenario = "loop";
  sim.frames = 900;
  sim.seed = 3;
  sim.out_dir = (dir_ / "data").string();
  ASSERT_EQ(run_simulate(sim), 0);
  const nlohmann::json s = run_and_refine(sim.out_dir);
  const std::string out = run_dir();
  const nlohmann::json run = read_json(out + "/summary.json");
  RefineOptions r;
  r.run_dir = out;
  r.progress = false;
  const double rms = s["reprojection_rms_px_after"].get<double>();
  std::printf("reprojection RMS %.3f px (noise %.3f); ATE refined %.4f %%, online %.4f %%, open loop %.4f %%\n", rms,
              0.5 * std::sqrt(2.0), s["ate"]["ate_percent_of_path"].get<double>(),
              s["ate_online"]["ate_percent_of_path"].get<double>(),
              run["ate_open_loop"]["ate_percent_of_path"].get<double>());
  EXPECT_LE(rms, 1.2 * 0.5 * std::sqrt(2.0));
  EXPECT_GT(rms, 0.6 * 0.5 * std::sqrt(2.0));
  EXPECT_EQ(s["colmap_images"].get<long>(), 0);  // an observation dataset has no images

  // Every pixel a record keeps is the dataset's own for that frame and id, bit for bit.
  const Dataset data = read_dataset(sim.out_dir);
  long compared = 0;
  for (const std::string& file : list_submap_files(out + "/submaps")) {
    const Submap sub = read_submap(file);
    ASSERT_EQ(sub.frame_observations.size(), sub.frame_poses_base.size()) << file;
    for (std::size_t j = 0; j < sub.frame_observations.size(); ++j) {
      const long frame = sub.first_frame + static_cast<long>(j);
      std::map<long, Eigen::Vector2d> truth;
      const auto [lo, hi] = data.observations_of_frame(frame);
      for (std::size_t i = lo; i < hi; ++i) truth.emplace(data.observations[i].landmark_id, data.observations[i].uv);
      for (const SubmapObservation& ob : sub.frame_observations[j]) {
        const auto t = truth.find(ob.id);
        ASSERT_NE(t, truth.end()) << file << " frame " << frame << " id " << ob.id;
        EXPECT_EQ(ob.pixel, t->second) << file << " frame " << frame << " id " << ob.id;
        ++compared;
      }
    }
  }
  EXPECT_GT(compared, 5000);

  // --colmap-only writes the model of the unrefined map and nothing else.
  std::filesystem::remove_all(out + "/refined");
  r.colmap_only = true;
  ASSERT_EQ(run_refine(r), 0);
  EXPECT_TRUE(std::filesystem::exists(out + "/refined/colmap/points3D.txt"));
  EXPECT_FALSE(std::filesystem::exists(out + "/refined/trajectory.txt"));
  EXPECT_FALSE(read_json(out + "/refined/summary.json")["refined"].get<bool>());

  // A record without frame observations (an older format's) is refused, naming the file.
  const std::string first = out + "/submaps/" + submap_file_name(0);
  Submap s0 = read_submap(first);
  s0.frame_observations.clear();
  write_submap(first, s0);
  r.colmap_only = false;
  try {
    run_refine(r);
    ADD_FAILURE() << "refine took a record without frame observations";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(first), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("format 5"), std::string::npos) << e.what();
  }
}

TEST_F(Refine, AnUnfinishedRunIsRefused) {
  const std::string run = (dir_ / "run").string();
  std::filesystem::create_directories(run);
  std::ofstream(run + "/summary.json") << "{\"completed\": false}\n";
  RefineOptions r;
  r.run_dir = run;
  try {
    run_refine(r);
    ADD_FAILURE() << "refine took an unfinished run";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("did not complete"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace srslam
