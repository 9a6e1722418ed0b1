// There and back: a real sequence whose true path returns to its first pose,
// built inside the test from lab_wall played forward and then backward (frames 0 … 719 … 0,
// the turning frame once) as an image folder with the video's calibration, run through the
// srslam executable as a user would. Without ground truth the check is the sequence's own
// geometry: the revisit must be detected as a loop (summary.json loops_closed ≥ 1), and after
// loop closure the distance from the last estimated position to the first is at most 2 % of
// the estimated path length (a ratio, so the arbitrary monocular scale cancels).
// The run closes a submap at 30 features (a config file written by the test): at the default
// 60, lab_wall's few dozen features fit in one submap, and a loop between submaps cannot exist.
// Needs ../shared/datasets/lab_wall (or SRSLAM_DATA); skipped, saying so, when it is absent.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/submap_io.hpp"
#include "common/trajectory_io.hpp"
#include "tests/support/process_support.hpp"
#include "tests/support/shared_data.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

// Writes the video's frames forward and then backward into `folder` (names sort in playing
// order); returns how many were written, 0 when the video cannot be read.
int write_there_and_back(const fs::path& video, const fs::path& folder) {
  cv::VideoCapture capture(video.string(), cv::CAP_FFMPEG);
  if (!capture.isOpened()) return 0;
  std::vector<cv::Mat> frames;
  cv::Mat bgr;
  while (capture.read(bgr)) {
    cv::Mat gray;
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
    frames.push_back(gray);
  }
  if (frames.size() < 2) return 0;
  fs::create_directories(folder);
  const std::vector<int> png{cv::IMWRITE_PNG_COMPRESSION, 1};  // lossless, and quick to write
  int written = 0;
  const auto write = [&](const cv::Mat& image) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d.png", written++);
    return cv::imwrite((folder / name).string(), image, png);
  };
  for (const cv::Mat& f : frames)
    if (!write(f)) return 0;
  for (size_t k = frames.size() - 1; k-- > 0;)
    if (!write(frames[k])) return 0;
  return written;
}

double path_length(const Trajectory& t) {
  double length = 0;
  for (size_t k = 1; k < t.size(); ++k) length += (t[k].position - t[k - 1].position).norm();
  return length;
}

class ThereAndBack : public TempDirTest {};

TEST_F(ThereAndBack, LabWallForwardThenBackwardClosesTheLoopAndReturnsToItsStart) {
  const fs::path lab = fs::path(shared_data_dir()) / "lab_wall";
  if (!fs::exists(lab / "lab_wall.mp4") || !fs::exists(lab / "calib.yaml"))
    GTEST_SKIP() << (lab / "lab_wall.mp4").string() << " not found (set SRSLAM_DATA): no real sequence to play back";
  const fs::path folder = dir_ / "there_and_back";
  const int frames = write_there_and_back(lab / "lab_wall.mp4", folder);
  ASSERT_GT(frames, 100) << "could not decode " << (lab / "lab_wall.mp4").string();
  fs::copy_file(lab / "calib.yaml", folder / "calib.yaml");

  const fs::path config = dir_ / "there_and_back.yaml";
  {
    std::ofstream c(config);
    c << "%YAML:1.0\n---\nsubmap:\n  max_features: 30\n";
    ASSERT_TRUE(c.good()) << "cannot write " << config.string();
  }
  const fs::path out = dir_ / "out";
  const pid_t pid = spawn_process(SRSLAM_BINARY, {"run", "--input", folder.string(), "--out", out.string(), "--deterministic",
                                                  "--config", config.string()},
                                  (dir_ / "run.out").string(), (dir_ / "run.err").string());
  ASSERT_GE(pid, 0) << "cannot start " << SRSLAM_BINARY;
  const int status = wait_for_process(pid);
  ASSERT_TRUE(status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "srslam run failed; see " << (dir_ / "run.err").string();

  std::ifstream in(out / "summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_TRUE(s["completed"].get<bool>());
  EXPECT_EQ(s["frames"].get<long>(), frames);
  const Trajectory t = read_tum_trajectory((out / "trajectory.txt").string());
  ASSERT_GE(t.size(), 2u);
  const double length = path_length(t);
  const double end_to_start = (t.back().position - t.front().position).norm();
  const double percent = length > 0 ? 100.0 * end_to_start / length : 100.0;
  const Trajectory open = read_tum_trajectory((out / "trajectory_open_loop.txt").string());
  const double open_percent =
      open.size() >= 2 ? 100.0 * (open.back().position - open.front().position).norm() /
                             std::max(1e-12, path_length(open))
                       : 100.0;
  std::printf("there and back: %d frames (%ld tracked), %ld submaps, %ld loops closed (%ld candidates rejected), "
              "end-to-start %.2f %% of the path (open loop %.2f %%), %.0f frames/s\n",
              frames, s["frames_tracked"].get<long>(), s["submaps"].get<long>(), s["loops_closed"].get<long>(),
              s.value("loop_candidates_rejected", 0L), percent, open_percent, s["fps"].get<double>());
  // Every submap carries the ORB descriptors of its features: what the appearance index sees.
  for (const auto& file : fs::directory_iterator(out / "submaps")) {
    const Submap submap = read_submap(file.path().string());
    EXPECT_EQ(submap.appearance.descriptor_bytes, 32) << file.path();
    EXPECT_GE(submap.appearance.feature_ids.size(), submap.features.size() / 2) << file.path();
    EXPECT_EQ(submap.appearance.descriptors.size(), 32 * submap.appearance.feature_ids.size()) << file.path();
  }
  EXPECT_GE(s["loops_closed"].get<long>(), 1);
  EXPECT_LE(percent, 2.0);
}

}  // namespace
}  // namespace srslam
