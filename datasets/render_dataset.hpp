#pragma once
// A rendered video dataset with exact ground truth: a camera going round a loop inside a
// textured room (render_world.hpp), written as the folder the frame sources read as
// "rendered" (frame_source.hpp): video.mp4, groundtruth.txt (TUM, t = index / fps) and
// calib.yaml.
#include <cstdint>
#include <string>

#include "common/camera.hpp"
#include "common/trajectory_io.hpp"
#include "datasets/render_world.hpp"

namespace srslam {

struct RenderDatasetOptions {
  std::string scenario = "loop";  // loop or figure8: the synthetic paths, scaled into the room
  long frames = 0;                // 0: one lap and a sixth, so the start is seen again
  uint64_t seed = 1;
  int width_px = 640, height_px = 480;
  double horizontal_fov_deg = 70.0;
  double fps = 30.0;
  bool lens_distortion = false;  // the coefficients of synthetic_camera(true)
  double noise_sigma_grey = 2.0; // additive Gaussian noise per pixel, grey levels
  double blur_sigma_px = 0.5;    // Gaussian blur before noise (defocus; also softens tile seams)
  double lap_s = 20.0;           // time for one lap of the path
  double camera_height_m = 1.5;
  double path_radius_m = 1.6;    // loop: the circle; figure8: half its width
  std::string texture_dir;       // photographs; empty: default_texture_dir()
  bool procedural_textures_only = false;
  RoomOptions room;
};

struct RenderDatasetReport {
  long frames = 0;
  std::string codec;     // "avc1" (H.264) or "mp4v" (MPEG-4 part 2)
  int photo_textures = 0;
  int procedural_textures = 0;
  size_t quads = 0;
  double path_length_m = 0;
};

// The camera of the rendered datasets (pinhole from the field of view, optional distortion).
CameraIntrinsics rendered_camera(const RenderDatasetOptions& options);

// Poses for frames 0..frames-1 at t = index / fps; the path closes after lap_s.
Trajectory rendered_camera_path(const RenderDatasetOptions& options);

// Adds blur and seeded noise (a stream per frame, so any frame can be re-made alone).
cv::Mat degrade_frame(const cv::Mat& clean, const RenderDatasetOptions& options, long frame_index);

// Writes DIR/video.mp4 (H.264 when the writer has it, MPEG-4 otherwise), DIR/groundtruth.txt
// and DIR/calib.yaml; creates DIR. Throws InputError naming the option or file at fault.
RenderDatasetReport write_rendered_dataset(const std::string& dir, const RenderDatasetOptions& options);

}  // namespace srslam
