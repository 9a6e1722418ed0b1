// srslam::System, the library's API (<srslam/system.hpp>): the same bits as `srslam run`, the
// accuracy a user gets through it, and one clear error for each misuse.
#include "srslam/system.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "apps/pipeline/run_pipeline.hpp"
#include "common/submap_io.hpp"
#include "common/trajectory_io.hpp"
#include "common/trajectory_metrics.hpp"
#include "datasets/frame_source.hpp"
#include "tests/support/render_cache.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

class SystemApi : public TempDirTest {
 protected:
  static std::string render() {
    return cached_render("loop600_procedural",
                         {"--scenario", "loop", "--render", "--frames", "600", "--seed", "1", "--procedural-textures"});
  }
  // Every frame of the rendered video through `system`, with the source's timestamps; BGR
  // when `bgr`. Returns the frames tracked.
  static long feed(System* system, const std::string& data, bool bgr) {
    std::unique_ptr<FrameSource> source = open_frame_source(data + "/video.mp4");
    Frame f;
    long tracked = 0;
    while (source->next(&f)) {
      cv::Mat image = f.gray;
      if (bgr) cv::cvtColor(f.gray, image, cv::COLOR_GRAY2BGR);
      const FrameResult r = system->track(image, f.timestamp_s);
      EXPECT_EQ(r.tracked, std::isfinite(r.T_world_camera(0, 3)) && r.tracked);
      tracked += r.tracked;
    }
    return tracked;
  }
};

// `srslam run` drives the same session as the API: with --deterministic both give the same
// bytes in every output file that does not hold a time or the input's name.
TEST_F(SystemApi, GivesTheBitsOfSrslamRun) {
  const std::string data = render();
  ASSERT_FALSE(data.empty());
  RunOptions o;
  o.input_dir = data + "/video.mp4";
  o.out_dir = (dir_ / "run").string();
  o.deterministic = true;
  o.progress = false;
  ASSERT_EQ(run_slam(o), 0);

  System system(data + "/calib.yaml", SystemOptions{"", (dir_ / "api").string(), true});
  feed(&system, data, false);
  system.finish();
  system.save((dir_ / "api").string());
  for (const char* f : {"trajectory.txt", "trajectory_open_loop.txt", "trajectory_joined.txt", "map.ply"})
    EXPECT_EQ(file_bytes(dir_ / "run" / f), file_bytes(dir_ / "api" / f)) << f;
  const std::vector<std::string> run_submaps = list_submap_files((dir_ / "run" / "submaps").string());
  const std::vector<std::string> api_submaps = list_submap_files((dir_ / "api" / "submaps").string());
  ASSERT_EQ(run_submaps.size(), api_submaps.size());
  ASSERT_GE(run_submaps.size(), 2u);
  for (size_t i = 0; i < run_submaps.size(); ++i) EXPECT_EQ(file_bytes(run_submaps[i]), file_bytes(api_submaps[i]));
  const nlohmann::json a = nlohmann::json::parse(file_bytes(dir_ / "api" / "summary.json"));
  const nlohmann::json r = nlohmann::json::parse(file_bytes(dir_ / "run" / "summary.json"));
  EXPECT_TRUE(a["completed"].get<bool>());
  for (const char* k : {"frames", "frames_tracked", "submaps", "loops_closed", "front_end"}) EXPECT_EQ(a[k], r[k]) << k;
}

// What a user gets through the API in its default (threaded) mode, fed BGR frames: ≥ 97 % of
// the frames tracked and an ATE ≤ 0.5 % of the path against the render's truth.
TEST_F(SystemApi, TracksARenderedRoomWithARevisit) {
  const std::string data = render();
  ASSERT_FALSE(data.empty());
  System system(data + "/calib.yaml");
  const long tracked = feed(&system, data, true);
  EXPECT_EQ(system.frames(), 600);
  EXPECT_GE(tracked, 582) << "of 600";  // 97 %
  const std::vector<StampedCameraPose> live = system.trajectory();
  EXPECT_GE(live.size(), 590u);
  system.finish();
  EXPECT_GE(system.loops().size(), 1u);
  EXPECT_GT(system.map_points().size(), 50u);
  Trajectory est;
  for (const StampedCameraPose& p : system.trajectory()) {
    StampedPose s;
    s.timestamp_s = p.t_s;
    s.position = Eigen::Matrix4d(p.T_world_camera).topRightCorner<3, 1>();
    s.orientation = Eigen::Quaterniond(Eigen::Matrix3d(Eigen::Matrix4d(p.T_world_camera).topLeftCorner<3, 3>()));
    est.push_back(s);
  }
  const TrajectoryMetrics m = evaluate_trajectory(read_tum_trajectory(data + "/groundtruth.txt"), est, {});
  std::printf("API: %ld of 600 tracked, ATE %.4f %% of the path, %zu loops\n", tracked, m.ate_percent_of_path,
              system.loops().size());
  EXPECT_EQ(m.matched_poses, 600u);
  EXPECT_LE(m.ate_percent_of_path, 0.5);
}

// Closed submaps reach the output folder as they close; until save() the summary says the run
// is not complete.
TEST_F(SystemApi, WritesSubmapsAsTheyClose) {
  const std::string data = render();
  ASSERT_FALSE(data.empty());
  const std::string out = (dir_ / "out").string();
  System system(data + "/calib.yaml", "", out);
  EXPECT_FALSE(nlohmann::json::parse(file_bytes(out + "/summary.json"))["completed"].get<bool>());
  std::unique_ptr<FrameSource> source = open_frame_source(data + "/video.mp4");
  Frame f;
  while (source->next(&f) && f.index < 300) system.track(f.gray, f.timestamp_s);
  EXPECT_GE(list_submap_files(out + "/submaps").size(), 1u);
  EXPECT_FALSE(nlohmann::json::parse(file_bytes(out + "/summary.json"))["completed"].get<bool>());
  system.save(out);  // finishes first
  EXPECT_TRUE(nlohmann::json::parse(file_bytes(out + "/summary.json"))["completed"].get<bool>());
  EXPECT_TRUE(std::filesystem::exists(out + "/trajectory.txt"));
}

// Each misuse is one srslam::Error with the message the CLI would give, and changes nothing.
TEST_F(SystemApi, RefusesWhatItCannotTrack) {
  const std::string calib = (dir_ / "calib.yaml").string();
  EXPECT_THROW(
      {
        try {
          System s(calib);
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find(calib), std::string::npos) << e.what();
          throw;
        }
      },
      Error);
  write_text("calib.yaml",
             "%YAML:1.0\nCamera.width: 64\nCamera.height: 48\nCamera.fx: 50.0\nCamera.fy: 50.0\nCamera.cx: 31.5\n"
             "Camera.cy: 23.5\nCamera.k1: 0.0\nCamera.k2: 0.0\nCamera.p1: 0.0\nCamera.p2: 0.0\nCamera.k3: 0.0\n");
  System s(calib);
  const auto message = [&](const cv::Mat& image, double t) {
    try {
      s.track(image, t);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message(cv::Mat(40, 64, CV_8UC1, cv::Scalar(0)), 0.0).find("64×40 but"), std::string::npos);
  EXPECT_NE(message(cv::Mat(48, 64, CV_32FC1, cv::Scalar(0)), 0.0).find("8-bit"), std::string::npos);
  EXPECT_NE(message(cv::Mat(), 0.0).find("empty"), std::string::npos);
  EXPECT_EQ(s.frames(), 0);
  EXPECT_NO_THROW(s.track(cv::Mat(48, 64, CV_8UC1, cv::Scalar(128)), 1.0));
  EXPECT_NE(message(cv::Mat(48, 64, CV_8UC1, cv::Scalar(128)), 1.0).find("increase"), std::string::npos);
  EXPECT_EQ(s.frames(), 1);
  s.finish();
  EXPECT_NE(message(cv::Mat(48, 64, CV_8UC1, cv::Scalar(128)), 2.0).find("finish()"), std::string::npos);
  // A moved-from System says so instead of crashing.
  System moved = std::move(s);
  EXPECT_EQ(moved.frames(), 1);
  EXPECT_NE(message(cv::Mat(48, 64, CV_8UC1, cv::Scalar(128)), 3.0).find("moved from"), std::string::npos);
}

}  // namespace
}  // namespace srslam
