#include "datasets/render_dataset.hpp"

#include <cmath>
#include <filesystem>
#include <random>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/calibration_io.hpp"
#include "common/error.hpp"
#include "datasets/mp4_writer.hpp"
#include "datasets/synthetic_paths.hpp"
#include "datasets/synthetic_world.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

void check_options(const RenderDatasetOptions& o) {
  if (o.scenario != "loop" && o.scenario != "figure8")
    throw InputError("--scenario: rendering supports loop and figure8, not '" + o.scenario + "'");
  if (o.frames < 0) throw InputError("--frames: must be non-negative");
  if (o.width_px < 32 || o.height_px < 32 || o.width_px > 8192 || o.height_px > 8192)
    throw InputError("--image-width/--image-height: must be in 32..8192 px");
  if (!(o.horizontal_fov_deg > 10 && o.horizontal_fov_deg < 150)) throw InputError("fov: must be in (10, 150) degrees");
  if (!(o.fps > 0 && o.fps <= 1000)) throw InputError("fps: must be in (0, 1000]");
  if (!(o.noise_sigma_grey >= 0 && o.noise_sigma_grey <= 100)) throw InputError("--image-noise: must be in [0, 100]");
  if (!(o.blur_sigma_px >= 0 && o.blur_sigma_px <= 20)) throw InputError("--blur: must be in [0, 20] px");
  if (!(o.lap_s > 0)) throw InputError("--lap-seconds: must be positive");
  const double half_room = 0.5 * std::min(o.room.width_m, o.room.depth_m);
  if (!(o.path_radius_m > 0 && o.path_radius_m < half_room - 0.5))
    throw InputError("path radius: must be positive and leave 0.5 m to the walls");
  if (!(o.camera_height_m > 0.2 && o.camera_height_m < o.room.height_m - 0.2))
    throw InputError("camera height: must leave 0.2 m to floor and ceiling");
}

}  // namespace

CameraIntrinsics rendered_camera(const RenderDatasetOptions& o) {
  CameraIntrinsics k = synthetic_camera(o.lens_distortion);  // the distortion coefficients
  k.width = o.width_px;
  k.height = o.height_px;
  k.fx = k.fy = 0.5 * o.width_px / std::tan(0.5 * o.horizontal_fov_deg * M_PI / 180.0);
  k.cx = 0.5 * (o.width_px - 1);
  k.cy = 0.5 * (o.height_px - 1);
  k.fps = o.fps;
  return k;
}

Trajectory rendered_camera_path(const RenderDatasetOptions& o) {
  check_options(o);
  // The synthetic loops' shapes, scaled into the room, so the rendered and the observation
  // datasets move alike.
  const ClosedPath path = o.scenario == "loop" ? make_circle_path(o.path_radius_m) : make_figure_eight_path(o.path_radius_m);
  const double speed = path.length_m() / o.lap_s;
  const long frames = o.frames > 0 ? o.frames : static_cast<long>(std::ceil(o.lap_s * o.fps * 7.0 / 6.0));
  Trajectory out;
  for (long f = 0; f < frames; ++f) {
    const double t = f / o.fps, s = speed * t;
    const Eigen::Vector2d xy = path.position(s), tg = path.tangent(s), left(-tg.y(), tg.x());
    // As in the loop scenario: looking to the right of the motion (outwards on the circle),
    // horizontal, with a vertical bob of whole periods per lap so the loop closes exactly.
    const double z = o.camera_height_m + 0.1 * std::sin(2 * M_PI * 3 * s / path.length_m());
    const Eigen::Vector3d z_c(-left.x(), -left.y(), 0), y_c(0, 0, -1);
    Eigen::Matrix3d R;
    R.col(0) = y_c.cross(z_c);
    R.col(1) = y_c;
    R.col(2) = z_c;
    StampedPose p;
    p.timestamp_s = t;
    p.position = Eigen::Vector3d(xy.x(), xy.y(), z);
    p.orientation = Eigen::Quaterniond(R).normalized();
    out.push_back(p);
  }
  return out;
}

cv::Mat degrade_frame(const cv::Mat& clean, const RenderDatasetOptions& o, long frame_index) {
  cv::Mat img;
  if (o.blur_sigma_px > 0) cv::GaussianBlur(clean, img, cv::Size(0, 0), o.blur_sigma_px);
  else img = clean.clone();
  if (o.noise_sigma_grey > 0) {
    std::seed_seq seq{static_cast<uint32_t>(o.seed), static_cast<uint32_t>(o.seed >> 32),
                      static_cast<uint32_t>(frame_index), 0x6e6f6973u};
    std::mt19937_64 rng(seq);
    std::normal_distribution<float> noise(0.f, static_cast<float>(o.noise_sigma_grey));
    for (int v = 0; v < img.rows; ++v) {
      uint8_t* p = img.ptr<uint8_t>(v);
      for (int u = 0; u < img.cols; ++u) p[u] = cv::saturate_cast<uint8_t>(p[u] + noise(rng));
    }
  }
  return img;
}

RenderDatasetReport write_rendered_dataset(const std::string& dir, const RenderDatasetOptions& o) {
  check_options(o);
  const Trajectory truth = rendered_camera_path(o);
  const CameraIntrinsics k = rendered_camera(o);

  // A folder named explicitly must exist; only the default one may be absent (then generated).
  if (!o.procedural_textures_only && !o.texture_dir.empty() && !fs::is_directory(o.texture_dir))
    throw InputError("--textures: " + o.texture_dir + ": no such folder");
  TextureBankOptions tb;
  tb.photo_dir = o.procedural_textures_only ? "" : (o.texture_dir.empty() ? default_texture_dir() : o.texture_dir);
  tb.seed = o.seed;
  const TextureBank bank(tb);
  RoomOptions room = o.room;
  room.seed = o.seed;
  const RenderWorld world = make_room_world(room, bank);
  const WorldRenderer renderer(world, bank, k);

  std::error_code error;
  fs::create_directories(dir, error);
  if (!fs::is_directory(dir)) throw InputError(dir + ": cannot create the output folder");
  // Written under a temporary name (FFmpeg picks the container from the extension) and renamed
  // at the end, so a video.mp4 in the folder is always a complete one.
  const std::string partial = (fs::path(dir) / "video.partial.mp4").string();
  const std::string final_path = (fs::path(dir) / "video.mp4").string();
  cv::VideoWriter writer;
  RenderDatasetReport report;
  report.codec = open_mp4_writer(writer, partial, cv::Size(k.width, k.height), o.fps);

  cv::Mat bgr;
  for (size_t f = 0; f < truth.size(); ++f) {
    const StampedPose& p = truth[f];
    const cv::Mat frame = degrade_frame(renderer.render(p.orientation.toRotationMatrix(), p.position), o, static_cast<long>(f));
    cv::cvtColor(frame, bgr, cv::COLOR_GRAY2BGR);
    writer.write(bgr);
  }
  writer.release();
  fs::rename(partial, final_path, error);
  if (error) throw InputError(final_path + ": cannot rename from " + partial + " (" + error.message() + ")");
  write_tum_trajectory((fs::path(dir) / "groundtruth.txt").string(), truth);
  write_calibration((fs::path(dir) / "calib.yaml").string(), k);

  report.frames = static_cast<long>(truth.size());
  report.photo_textures = bank.photo_count();
  report.procedural_textures = static_cast<int>(bank.size()) - bank.photo_count();
  report.quads = world.quads.size();
  report.path_length_m =
      (o.scenario == "loop" ? make_circle_path(o.path_radius_m) : make_figure_eight_path(o.path_radius_m)).length_m() *
      truth.size() / (o.lap_s * o.fps);
  return report;
}

}  // namespace srslam
