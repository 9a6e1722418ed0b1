// srslam run --map RUN_DIR --localise: a new video tracked in a saved map, against the truth of
// a rendered loop, beside the map's own accuracy; a place the map does not hold; and the map
// left as it was.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "apps/pipeline/localise_run.hpp"
#include "apps/pipeline/run_pipeline.hpp"
#include "common/alignment.hpp"
#include "common/error.hpp"
#include "common/trajectory_io.hpp"
#include "common/trajectory_metrics.hpp"
#include "datasets/frame_source.hpp"
#include "tests/support/render_cache.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

constexpr long kLap = 600;  // frames per lap of the rendered loop (20 s at 30 fps)

class Localise : public TempDirTest {
 protected:
  // Maps the first lap of `data` into dir_/lap1.
  std::string map_first_lap(const std::string& data) {
    RunOptions o;
    o.input_dir = data;
    o.out_dir = (dir_ / "lap1").string();
    o.max_frames = kLap;
    o.deterministic = true;
    o.progress = false;
    EXPECT_EQ(run_slam(o), 0);
    return o.out_dir;
  }
  // Frames [first, first + count) of the rendered video as an image folder.
  std::string image_folder(const std::string& data, long first, long count, const std::string& name) {
    const std::filesystem::path dir = dir_ / name;
    std::filesystem::create_directories(dir);
    std::unique_ptr<FrameSource> source = open_frame_source(data + "/video.mp4");
    Frame f;
    while (source->next(&f) && f.index < first + count) {
      if (f.index < first) continue;
      char file[32];
      std::snprintf(file, sizeof file, "%06ld.png", f.index - first);
      cv::imwrite((dir / file).string(), f.gray);
    }
    return dir.string();
  }
  nlohmann::json localise(const std::string& map, const std::string& input, const std::string& calib,
                          const std::string& name) {
    LocaliseOptions l;
    l.map_dir = map;
    l.input = input;
    l.calib_path = calib;
    l.fps = 30;
    l.out_dir = (dir_ / name).string();
    l.progress = false;
    EXPECT_EQ(run_localise(l), 0);
    return nlohmann::json::parse(file_bytes(dir_ / name / "summary.json"));
  }
};

// Every file under `dir` with its bytes: a map that was only read compares equal.
std::map<std::string, std::string> folder_bytes(const std::filesystem::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[e.path().string()] = file_bytes(e.path());
  return out;
}

// Lap 1 of a rendered two-lap loop is mapped; lap 2 is localised in that map. Lap 2's poses,
// put through lap 1's alignment to the truth and given none of their own, are within 2× lap
// 1's ATE, with ≥ 90 % of lap 2 localised. The seed is one the localiser was not tuned on
// (2026-12-22: it was tuned on seeds 1, 3, 5 and 9).
TEST_F(Localise, TheSecondLapOfALoopLocalisesInTheFirstLapsMap) {
  const std::string data = cached_render(
      "two_laps_seed2", {"--scenario", "loop", "--render", "--frames", "1200", "--seed", "2", "--procedural-textures"});
  ASSERT_FALSE(data.empty());
  const std::string map = map_first_lap(data);
  const std::map<std::string, std::string> map_before = folder_bytes(map);
  const std::string lap2 = image_folder(data, kLap, kLap, "lap2");
  const nlohmann::json s = localise(map, lap2, data + "/calib.yaml", "loc");
  EXPECT_EQ(folder_bytes(map), map_before) << "the saved map was written to";

  const Trajectory gt = read_tum_trajectory(data + "/groundtruth.txt");
  const Trajectory lap1 = read_tum_trajectory(map + "/trajectory.txt");
  std::vector<StampedPose> est, truth;
  for (const PosePair& p : associate_by_timestamp(gt, lap1, 0.01)) {
    est.push_back(lap1[p.est_index]);
    truth.push_back(gt[p.gt_index]);
  }
  SimilarityTransform S;
  ASSERT_TRUE(align_poses(est, truth, AlignmentKind::sim3, &S));
  double lap1_sq = 0;
  for (size_t i = 0; i < est.size(); ++i) lap1_sq += (S.apply(est[i].position) - truth[i].position).squaredNorm();
  const double lap1_rmse = std::sqrt(lap1_sq / static_cast<double>(est.size()));

  // Lap 2's timestamps count from its first frame; the truth's from lap 1's.
  Trajectory lap2_truth;
  for (const StampedPose& g : gt)
    if (g.timestamp_s >= kLap / 30.0 - 1e-6) {
      StampedPose shifted = g;
      shifted.timestamp_s -= kLap / 30.0;
      lap2_truth.push_back(shifted);
    }
  const Trajectory loc = read_tum_trajectory((dir_ / "loc" / "trajectory.txt").string());
  double lap2_sq = 0;
  long matched = 0;
  for (const PosePair& p : associate_by_timestamp(lap2_truth, loc, 0.01)) {
    lap2_sq += (S.apply(loc[p.est_index].position) - lap2_truth[p.gt_index].position).squaredNorm();
    ++matched;
  }
  ASSERT_GT(matched, 0);
  const double lap2_rmse = std::sqrt(lap2_sq / static_cast<double>(matched));
  std::printf("lap 1 ATE %.4f m; lap 2 through lap 1's alignment %.4f m (%.2f×), %ld of %ld frames localised\n",
              lap1_rmse, lap2_rmse, lap2_rmse / lap1_rmse, s["frames_localised"].get<long>(), kLap);
  EXPECT_TRUE(s["completed"].get<bool>());
  EXPECT_EQ(s["frames"].get<long>(), kLap);
  EXPECT_EQ(s["frames_localised"].get<long>(), matched);
  EXPECT_GE(s["frames_localised"].get<long>(), kLap * 9 / 10);
  EXPECT_LE(lap2_rmse, 2.0 * lap1_rmse);

  // Another room (another seed: other textures, other boxes) is not in the map.
  const std::string other = cached_render(
      "other_room_seed8", {"--scenario", "loop", "--render", "--frames", "300", "--seed", "8", "--procedural-textures"});
  ASSERT_FALSE(other.empty());
  const nlohmann::json o = localise(map, other, "", "other");
  std::printf("another room: %ld of %ld frames localised\n", o["frames_localised"].get<long>(), o["frames"].get<long>());
  EXPECT_EQ(o["frames"].get<long>(), 300);
  EXPECT_LE(o["frames_localised"].get<long>(), 6);  // 2 %
  EXPECT_EQ(folder_bytes(map), map_before);
}

TEST_F(Localise, RefusesWhatIsNotASavedVideoMap) {
  const auto message = [&](const LocaliseOptions& l) {
    try {
      run_localise(l);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  LocaliseOptions l;
  l.input = (dir_ / "video.mp4").string();
  l.out_dir = (dir_ / "out").string();
  l.progress = false;
  EXPECT_NE(message(l).find("--map"), std::string::npos);
  l.map_dir = (dir_ / "nothing").string();
  EXPECT_NE(message(l).find("summary.json"), std::string::npos) << message(l);
  l.map_dir = l.out_dir;
  std::filesystem::create_directories(l.out_dir);
  EXPECT_NE(message(l).find("is the saved map"), std::string::npos) << message(l);
}

}  // namespace
}  // namespace srslam
