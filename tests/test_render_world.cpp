// The renderer against oracles that do not use its homographies: a pixel's ray is intersected
// with the textured plane by hand and the texture sampled there; a marked wall point must
// appear where the camera model projects it (distortion included); and the written dataset
// reads back through the frame sources with the right frames, size, calibration and times.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>

#include <opencv2/imgproc.hpp>

#include "common/calibration_io.hpp"
#include "common/trajectory_io.hpp"
#include "datasets/frame_source.hpp"
#include "datasets/render_dataset.hpp"
#include "datasets/render_world.hpp"
#include "datasets/synthetic_world.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

CameraIntrinsics small_camera(bool distorted) {
  RenderDatasetOptions o;
  o.width_px = 320;
  o.height_px = 240;
  o.lens_distortion = distorted;
  return rendered_camera(o);
}

// Bilinear sample at pixel-centre coordinates (x, y), the interpolation warpPerspective does.
double bilinear(const cv::Mat& img, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0, fy = y - y0;
  const auto at = [&](int u, int v) {
    return static_cast<double>(img.at<uint8_t>(std::clamp(v, 0, img.rows - 1), std::clamp(u, 0, img.cols - 1)));
  };
  return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) + fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
}

// A smooth texture (so interpolation error is small against its contrast) with structure.
cv::Mat smooth_texture() {
  cv::Mat t = make_procedural_texture(256, 5);
  cv::GaussianBlur(t, t, cv::Size(0, 0), 2.0);
  return t;
}

TEST(RenderWorld, RenderedPixelEqualsTextureSampleAtTheRayPlaneIntersection) {
  const TextureBank bank(std::vector<cv::Mat>{smooth_texture()});
  RenderWorld world;
  TexturedQuad q;  // an oblique 1.2 m x 0.9 m plate about 1.5 m ahead: magnified, so level 0
  q.origin = Eigen::Vector3d(-0.6, -0.45, 1.3);
  q.edge_u = Eigen::Vector3d(1.2, 0.0, 0.35);
  q.edge_v = Eigen::Vector3d(0.0, 0.9, 0.1);
  world.quads.push_back(q);
  const CameraIntrinsics k = small_camera(false);
  const WorldRenderer renderer(world, bank, k);
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  const Eigen::Vector3d r = Eigen::Vector3d::Zero();
  const cv::Mat img = renderer.render(R, r);
  const cv::Mat& tex = bank.at(0).levels[0];
  const Eigen::Vector3d n = q.edge_u.cross(q.edge_v);
  double worst = 0;
  int checked = 0;
  for (int v = 10; v < k.height - 10; v += 7)
    for (int u = 10; u < k.width - 10; u += 7) {
      const Eigen::Vector3d ray((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
      const double lambda = n.dot(q.origin) / n.dot(ray);
      const Eigen::Vector3d X = lambda * ray - q.origin;
      // Plane coordinates along the (non-orthogonal in general) edges: solve the 2x2 system.
      Eigen::Matrix<double, 3, 2> E;
      E << q.edge_u, q.edge_v;
      const Eigen::Vector2d ab = E.colPivHouseholderQr().solve(X);
      if (ab.minCoeff() < 0.02 || ab.maxCoeff() > 0.98) continue;  // edges of the plate
      const double expected = bilinear(tex, ab.x() * tex.cols - 0.5, ab.y() * tex.rows - 0.5);
      worst = std::max(worst, std::abs(expected - img.at<uint8_t>(v, u)));
      ++checked;
    }
  EXPECT_GT(checked, 300);
  std::cout << "[  NOTE    ] " << checked << " pixels, worst difference " << worst << " grey levels\n";
  // warpPerspective interpolates with 1/32-texel weights and rounds to 8 bits.
  EXPECT_LE(worst, 2.0);
}

TEST(RenderWorld, NearerQuadHidesFartherOneAndQuadsBehindTheCameraAreClipped) {
  cv::Mat dark(64, 64, CV_8UC1, cv::Scalar(40)), bright(64, 64, CV_8UC1, cv::Scalar(220));
  const TextureBank bank(std::vector<cv::Mat>{dark, bright});
  RenderWorld world;
  TexturedQuad near_q, far_q, crossing;
  near_q.origin = Eigen::Vector3d(-0.2, -0.2, 1.0);  // listed first: order must not matter
  near_q.edge_u = Eigen::Vector3d(0.4, 0, 0);
  near_q.edge_v = Eigen::Vector3d(0, 0.4, 0);
  near_q.texture = 1;
  far_q.origin = Eigen::Vector3d(-5, -5, 3.0);
  far_q.edge_u = Eigen::Vector3d(10, 0, 0);
  far_q.edge_v = Eigen::Vector3d(0, 10, 0);
  far_q.texture = 0;
  // A floor from behind the camera to far ahead: without clipping its back half would fold in.
  crossing.origin = Eigen::Vector3d(-1, 0.5, -2.0);
  crossing.edge_u = Eigen::Vector3d(2, 0, 0);
  crossing.edge_v = Eigen::Vector3d(0, 0, 4.0);
  crossing.texture = 1;
  world.quads = {near_q, far_q, crossing};
  const CameraIntrinsics k = small_camera(false);
  const cv::Mat img = WorldRenderer(world, bank, k).render(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  EXPECT_EQ(img.at<uint8_t>(static_cast<int>(k.cy), static_cast<int>(k.cx)), 220);  // the near plate
  EXPECT_EQ(img.at<uint8_t>(20, 20), 40);                                           // the far wall
  // The floor (y = 0.5) is only below the horizon; above it the far wall shows.
  const int row_below = static_cast<int>(k.cy + k.fy * 0.5 / 1.5);
  const int column = static_cast<int>(k.cx) - 60;  // beside the plate, over the floor
  EXPECT_EQ(img.at<uint8_t>(row_below, column), 220);
  EXPECT_EQ(img.at<uint8_t>(static_cast<int>(k.cy) - 40, column), 40);
}

// A dark wall with one bright dot: its intensity centroid must sit where the model projects
// the dot's centre, with and without lens distortion.
void expect_dot_where_camera_projects(bool distorted) {
  cv::Mat tex(200, 200, CV_8UC1, cv::Scalar(10));
  const double dot_a = 140.0, dot_b = 60.0;  // area coordinates of the dot's centre
  cv::circle(tex, cv::Point(static_cast<int>(dot_a * 16), static_cast<int>(dot_b * 16)), 3 * 16, cv::Scalar(250),
             cv::FILLED, cv::LINE_AA, 4);
  const TextureBank bank(std::vector<cv::Mat>{tex});
  RenderWorld world;
  TexturedQuad wall;  // a 4 m wall 2 m ahead of a camera that looks at it obliquely
  wall.origin = Eigen::Vector3d(-2, -1.5, 2.0);
  wall.edge_u = Eigen::Vector3d(4, 0, 0);
  wall.edge_v = Eigen::Vector3d(0, 3, 0);
  world.quads.push_back(wall);
  const CameraIntrinsics k = small_camera(distorted);
  const PinholeRadTanCamera cam(k);
  const double yaw = 0.25;
  Eigen::Matrix3d R;
  R << std::cos(yaw), 0, std::sin(yaw), 0, 1, 0, -std::sin(yaw), 0, std::cos(yaw);
  const Eigen::Vector3d r(-0.3, 0.1, 0.2);
  const cv::Mat img = WorldRenderer(world, bank, k).render(R, r);
  // Texel centre convention: area coordinate a is texel a - 0.5; the circle is drawn centred
  // on pixel (dot_a, dot_b), i.e. area coordinates (dot_a + 0.5, dot_b + 0.5).
  const Eigen::Vector3d X = wall.point_at_texel(cv::Rect2d(0, 0, 200, 200), dot_a + 0.5, dot_b + 0.5);
  Eigen::Vector2d uv;
  ASSERT_TRUE(cam.project(R.transpose() * (X - r), &uv));
  ASSERT_TRUE(cam.is_in_image(uv, 20));
  double sum = 0, su = 0, sv = 0;
  for (int v = static_cast<int>(uv.y()) - 12; v <= static_cast<int>(uv.y()) + 12; ++v)
    for (int u = static_cast<int>(uv.x()) - 12; u <= static_cast<int>(uv.x()) + 12; ++u) {
      const double w = std::max(0, img.at<uint8_t>(v, u) - 10);
      sum += w;
      su += w * u;
      sv += w * v;
    }
  ASSERT_GT(sum, 1000.0) << "no dot near the projected point";
  std::cout << "[  NOTE    ] dot centroid - projection: " << su / sum - uv.x() << ", " << sv / sum - uv.y() << " px\n";
  EXPECT_NEAR(su / sum, uv.x(), 0.3);
  EXPECT_NEAR(sv / sum, uv.y(), 0.3);
}

TEST(RenderWorld, WallPointAppearsWhereTheCameraModelProjectsIt) { expect_dot_where_camera_projects(false); }
TEST(RenderWorld, WallPointAppearsWhereTheDistortedCameraModelProjectsIt) { expect_dot_where_camera_projects(true); }

TEST(RenderWorld, RoomRenderIsDeterministicAndCoversTheView) {
  RenderDatasetOptions o;
  o.width_px = 160;
  o.height_px = 120;
  o.procedural_textures_only = true;
  TextureBankOptions tb;
  tb.procedural_count = 3;
  tb.procedural_size_px = 128;
  const TextureBank bank(tb), bank_again(tb);
  const RenderWorld world = make_room_world(o.room, bank), world_again = make_room_world(o.room, bank_again);
  const Trajectory path = rendered_camera_path(o);
  const StampedPose& p = path[37];
  const WorldRenderer renderer(world, bank, rendered_camera(o)), renderer_again(world_again, bank_again, rendered_camera(o));
  const cv::Mat a = degrade_frame(renderer.render(p.orientation.toRotationMatrix(), p.position), o, 37);
  const cv::Mat b = degrade_frame(renderer_again.render(p.orientation.toRotationMatrix(), p.position), o, 37);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  // Inside a closed room every pixel sees a surface (textures never reach 0 before noise).
  const cv::Mat clean = renderer.render(p.orientation.toRotationMatrix(), p.position);
  EXPECT_EQ(cv::countNonZero(clean == 0), 0);
  cv::Scalar mean, stddev;
  cv::meanStdDev(clean, mean, stddev);
  EXPECT_GT(stddev[0], 15.0) << "the view should be textured";
}

TEST(RenderWorld, PathClosesAfterOneLap) {
  RenderDatasetOptions o;
  o.frames = static_cast<long>(o.lap_s * o.fps) + 1;
  const Trajectory path = rendered_camera_path(o);
  ASSERT_EQ(static_cast<long>(path.size()), o.frames);
  EXPECT_LT((path.back().position - path.front().position).norm(), 1e-9);
  EXPECT_LT(path.back().orientation.angularDistance(path.front().orientation), 1e-9);
}

class RenderDatasetTest : public TempDirTest {};

TEST_F(RenderDatasetTest, WrittenFolderReadsBackAsARenderedSource) {
  RenderDatasetOptions o;
  o.frames = 12;
  o.width_px = 160;
  o.height_px = 120;
  o.procedural_textures_only = true;  // the test must not depend on ../shared
  const RenderDatasetReport report = write_rendered_dataset(dir_.string(), o);
  EXPECT_EQ(report.frames, 12);
  EXPECT_TRUE(report.codec == "avc1" || report.codec == "mp4v") << report.codec;
  EXPECT_FALSE(std::filesystem::exists(dir_ / "video.partial.mp4"));

  std::unique_ptr<FrameSource> source = open_frame_source(dir_.string());
  EXPECT_EQ(source->info().kind, SourceKind::rendered);
  ASSERT_TRUE(source->info().calibration.has_value());
  EXPECT_DOUBLE_EQ(source->info().calibration->fx, rendered_camera(o).fx);
  EXPECT_EQ(source->info().groundtruth_format, GroundTruthFormat::tum);
  long frames = 0;
  Frame f;
  while (source->next(&f)) {
    EXPECT_EQ(f.gray.cols, 160);
    EXPECT_EQ(f.gray.rows, 120);
    EXPECT_NEAR(f.timestamp_s, frames / o.fps, 1e-3);
    ++frames;
  }
  EXPECT_EQ(frames, 12);
  EXPECT_FALSE(source->truncated());

  const Trajectory gt = read_tum_trajectory((dir_ / "groundtruth.txt").string());
  ASSERT_EQ(gt.size(), 12u);
  for (size_t i = 0; i < gt.size(); ++i) EXPECT_NEAR(gt[i].timestamp_s, i / o.fps, 1e-9);
  const Trajectory expected = rendered_camera_path(o);
  EXPECT_LT((gt[5].position - expected[5].position).norm(), 1e-9);
}

TEST_F(RenderDatasetTest, UnsupportedScenarioIsAnInputErrorNamingTheOption) {
  RenderDatasetOptions o;
  o.scenario = "tumble";
  EXPECT_NE(input_error_of([&] { write_rendered_dataset(dir_.string(), o); }).find("--scenario"), std::string::npos);
}

TEST_F(RenderDatasetTest, MissingTextureFolderIsAnInputErrorNamingIt) {
  RenderDatasetOptions o;
  o.frames = 2;
  o.texture_dir = (dir_ / "no_such_textures").string();
  const std::string message = input_error_of([&] { write_rendered_dataset((dir_ / "out").string(), o); });
  EXPECT_NE(message.find("--textures"), std::string::npos) << message;
  EXPECT_NE(message.find("no_such_textures"), std::string::npos) << message;
}

}  // namespace
}  // namespace srslam
