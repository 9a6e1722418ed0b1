// The video front end end to end: a rendered textured plane seen by a camera moving sideways
// is tracked from the first frame without a known target (inverse-depth start-up, arbitrary
// scale), and the estimated motion points the way the camera went; the first seconds of the
// real lab_wall video are tracked (skipped visibly when the data is absent).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "apps/pipeline/pipeline_config.hpp"
#include "apps/pipeline/run_pipeline.hpp"
#include "common/calibration_io.hpp"
#include "apps/pipeline/frame_prefetcher.hpp"
#include "apps/pipeline/tracking_session.hpp"
#include "apps/pipeline/video_run_loop.hpp"
#include "tests/support/plane_scene.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

std::string data_dir() {
  if (const char* from_env = std::getenv("SRSLAM_DATA")) return from_env;
  return std::string(SRSLAM_SOURCE_DIR) + "/../shared/datasets";
}

// Positions of every frame in the first base, through the chain of submap bases.
std::vector<Eigen::Vector3d> chained_positions(const std::vector<Submap>& submaps) {
  std::vector<Eigen::Vector3d> out;
  SE3 T_0_base;
  for (const Submap& s : submaps) {
    for (const SE3& T : s.frame_poses_base) out.push_back((T_0_base * T).translation());
    T_0_base = T_0_base * s.end_pose_base;
  }
  return out;
}

// 0.3 m/s sideways at 1.5 m from the plane, with a slow yaw.
SE3 sideways_pose(double t) {
  return SE3(SO3::exp(Eigen::Vector3d(0, 0.05 * t, 0)), Eigen::Vector3d(0.3 * t, 0, -1.5));
}

TEST(VideoFrontEnd, TracksARenderedPlaneFromTheFirstFrameAndRecoversTheDirectionOfMotion) {
  const cv::Mat tex = plane_scene::texture(2000, 3.0, 5);
  const CameraIntrinsics k = plane_scene::intrinsics();
  const PinholeRadTanCamera camera(k);
  PipelineConfig cfg = video_pipeline_defaults();
  SubmapBuilder builder(camera, cfg.local);
  VideoFrontEnd front(camera, cfg.video, cfg.local.tracker.map);
  const long frames = 90;
  std::vector<Submap> submaps;
  long tracked = 0;
  for (long f = 0; f < frames; ++f) {
    const double t = f / 30.0;
    const cv::Mat img = plane_scene::render(tex, 0.002, k, sideways_pose(t));
    if (f == 0) builder.start(0, t, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), {});
    VideoFrameResult r = front.process(builder, f, t, img);
    tracked += r.report.tracker.tracked;
    for (Submap& s : r.closed) submaps.push_back(std::move(s));
  }
  builder.finish();
  for (Submap& s : builder.take_closed()) submaps.push_back(std::move(s));
  // The first frame is the start (nothing to update); the next ones gather features.
  EXPECT_GE(tracked, frames - 5);
  for (const Submap& s : submaps) EXPECT_FALSE(s.closed_by_lost_track) << "submap " << s.id;
  const std::vector<Eigen::Vector3d> p = chained_positions(submaps);
  ASSERT_EQ(static_cast<long>(p.size()), frames);
  const Eigen::Vector3d d = p.back() - p.front();
  ASSERT_GT(d.norm(), 0.0);
  // Up to scale, the camera went along its x axis.
  EXPECT_GT(d.normalized().x(), 0.95) << d.transpose();
}

TEST(VideoFrontEnd, TracksTheFirstFramesOfLabWall) {
  const std::filesystem::path video = std::filesystem::path(data_dir()) / "lab_wall" / "lab_wall.mp4";
  if (!std::filesystem::exists(video)) GTEST_SKIP() << video.string() << " not found (set SRSLAM_DATA)";
  VideoInput in = open_video_input(video.string(), "", 0.0);
  PipelineConfig cfg = video_pipeline_defaults();
  TrackingSessionOptions so;
  so.deterministic = true;
  TrackingSession session(in.calibration, cfg, so);
  FramePrefetcher frames(*in.source, 150);
  Frame f;
  double last_t = 0;
  while (frames.next(&f)) {
    session.track_image(f.index, f.timestamp_s, f.gray);
    last_t = f.timestamp_s;
  }
  session.finish();
  const VideoLoopResult r = session.video_result();
  const std::vector<FrameTime>& frame_times = session.image_frames().frame_times;
  EXPECT_EQ(r.frames, 150);
  ASSERT_EQ(frame_times.size(), 150u);
  EXPECT_EQ(frame_times.front().frame, 0);
  EXPECT_EQ(frame_times.back().frame, 149);
  EXPECT_GT(frame_times.back().state_size, 12);
  EXPECT_FALSE(r.truncated);
  EXPECT_GE(r.frames_tracked, 140);
  EXPECT_GT(r.totals.found, 0);
  ASSERT_GT(session.submaps_closed(), 0);
  const Trajectory t = session.trajectory();
  ASSERT_FALSE(t.empty());
  EXPECT_DOUBLE_EQ(t.back().timestamp_s, last_t);
}

}  // namespace
}  // namespace srslam

namespace srslam {
namespace {

using RunOnImages = TempDirTest;

// `srslam run` on an image folder with its calib.yaml: the video path of the pipeline writes
// one pose per frame and the summary keys the README lists.
TEST_F(RunOnImages, WritesEveryPoseAndTheFrameCounts) {
  const cv::Mat tex = plane_scene::texture(2000, 3.0, 6);
  const CameraIntrinsics k = plane_scene::intrinsics();
  const std::filesystem::path in = dir_ / "frames";
  std::filesystem::create_directories(in);
  const long frames = 45;
  for (long f = 0; f < frames; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04ld.png", f);  // not numeric: index / 30 fps
    ASSERT_TRUE(cv::imwrite((in / name).string(), plane_scene::render(tex, 0.002, k, sideways_pose(f / 30.0))));
  }
  write_calibration((in / "calib.yaml").string(), k);
  RunOptions o;
  o.input_dir = in.string();
  o.out_dir = (dir_ / "out").string();
  o.progress = false;
  o.deterministic = true;
  ASSERT_EQ(run_slam(o), 0);
  const nlohmann::json s = nlohmann::json::parse(std::ifstream(dir_ / "out" / "summary.json"));
  EXPECT_TRUE(s.at("completed").get<bool>());
  EXPECT_EQ(s.at("frames").get<long>(), frames);
  EXPECT_GE(s.at("frames_tracked").get<long>(), frames - 3);
  EXPECT_LE(s.at("frames_tracked").get<long>(), frames - 1);  // the first frame is the start
  EXPECT_GT(s.at("fps").get<double>(), 0.0);
  EXPECT_GT(s.at("front_end").at("found").get<long>(), 0);
  std::ifstream traj(dir_ / "out" / "trajectory.txt");
  long poses = 0;
  for (std::string line; std::getline(traj, line);) poses += !line.empty() && line[0] != '#';
  EXPECT_EQ(poses, frames);
}

}  // namespace
}  // namespace srslam
