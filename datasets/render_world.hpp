#pragma once
// A world of textured planar quads and a renderer for it: each quad's texture is carried into
// the camera by the homography of its plane (cv::warpPerspective), quads are clipped at a near
// plane so parts behind the camera never fold into view, and a per-pixel inverse-depth buffer
// decides which quad is seen. Lens distortion is applied afterwards by remapping a pinhole
// render large enough to cover the distorted field of view.
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "common/camera.hpp"
#include "datasets/texture_bank.hpp"

namespace srslam {

// Corners origin, origin + edge_u, origin + edge_u + edge_v, origin + edge_v (world, metres).
// The texture window (level-0 texels, area coordinates: texel i covers [i, i + 1)) is
// stretched over the quad: window.x maps to origin, window.x + window.width to origin + edge_u.
struct TexturedQuad {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d edge_u = Eigen::Vector3d::UnitX();
  Eigen::Vector3d edge_v = Eigen::Vector3d::UnitY();
  size_t texture = 0;
  cv::Rect2d window;  // empty: the whole texture

  // The world point at area coordinates (a, b) of the level-0 texture.
  Eigen::Vector3d point_at_texel(const cv::Rect2d& full_window, double a, double b) const;
};

struct RenderWorld {
  std::vector<TexturedQuad> quads;
};

struct RoomOptions {
  double width_m = 8.0;   // along world x, centred on 0
  double depth_m = 8.0;   // along world y, centred on 0
  double height_m = 3.0;  // floor at z = 0, ceiling at z = height_m
  // Walls, floor and ceiling are tiled, so each tile gets its own texture window: one photo
  // stretched over a whole wall would be magnified into blur.
  double tile_m = 1.0;
  int box_count = 5;
  double box_min_size_m = 0.4, box_max_size_m = 0.9;
  // Boxes stand between these distances from the room's centre (the camera path stays inside
  // the inner one), so they occlude walls without ever touching the camera.
  double box_min_radius_m = 2.6, box_max_radius_m = 3.4;
  uint64_t seed = 1;
};

// Walls, floor, ceiling and boxes with seeded texture windows from `bank`.
RenderWorld make_room_world(const RoomOptions& options, const TextureBank& bank);

class WorldRenderer {
 public:
  // Near plane of the clipping [m]: closer geometry is cut, as a real lens would blur it anyway.
  static constexpr double kNearPlaneM = 0.05;

  // Throws InputError for an intrinsics the camera model rejects.
  WorldRenderer(const RenderWorld& world, const TextureBank& bank, const CameraIntrinsics& intrinsics);

  // The view of a camera at r_w with camera-to-world rotation R_wc (x right, y down, z
  // forward), CV_8UC1 of the intrinsics' size; pixels that see nothing are 0.
  cv::Mat render(const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& r_w) const;

  // The homography from level-`level` texel coordinates (pixel-centre convention) of quad q to
  // pinhole pixels of the undistorted camera; exposed for tests.
  Eigen::Matrix3d texture_to_pinhole(size_t q, int level, const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& r_w,
                                     double cx, double cy) const;

 private:
  void render_pinhole(const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& r_w, cv::Mat* image) const;

  const RenderWorld& world_;
  const TextureBank& bank_;
  PinholeRadTanCamera camera_;
  bool distorted_ = false;
  // The pinhole canvas (same focal lengths; larger when distortion pulls in a wider field).
  cv::Size canvas_size_;
  double canvas_cx_ = 0, canvas_cy_ = 0;
  cv::Mat map_x_, map_y_;  // distorted output pixel -> canvas pixel
};

}  // namespace srslam
