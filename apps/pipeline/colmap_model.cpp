#include "apps/pipeline/colmap_model.hpp"

#include <Eigen/Geometry>
#include <cstdarg>
#include <cstdio>

#include "common/atomic_file.hpp"

namespace srslam {
namespace {

std::string line(const char* format, ...) __attribute__((format(printf, 1, 2)));
std::string line(const char* format, ...) {
  char buf[512];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buf, sizeof buf, format, args);
  va_end(args);
  return buf;
}

// COLMAP's half-pixel shift (see the header).
constexpr double kColmapPixelShift = 0.5;

std::string cameras_txt(const CameraIntrinsics& c) {
  std::string out = "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n# Number of cameras: 1\n";
  const double cx = c.cx + kColmapPixelShift, cy = c.cy + kColmapPixelShift;
  if (c.k3 == 0.0)
    out += line("1 OPENCV %d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", c.width, c.height, c.fx, c.fy, cx,
                cy, c.k1, c.k2, c.p1, c.p2);
  else
    out += line("1 FULL_OPENCV %d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g 0 0 0\n", c.width, c.height,
                c.fx, c.fy, cx, cy, c.k1, c.k2, c.p1, c.p2, c.k3);
  return out;
}

std::string images_txt(const ColmapModel& m) {
  std::size_t observations = 0;
  for (const ColmapImage& im : m.images) observations += im.points2d.size();
  std::string out = "# Image list with two lines of data per image:\n#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n";
  out += line("# Number of images: %zu, mean observations per image: %.3f\n", m.images.size(),
              m.images.empty() ? 0.0 : static_cast<double>(observations) / static_cast<double>(m.images.size()));
  for (std::size_t i = 0; i < m.images.size(); ++i) {
    const ColmapImage& im = m.images[i];
    const SE3 T_C_W = im.T_W_C.inverse();
    const Eigen::Quaterniond q(T_C_W.rotation().matrix());
    const Eigen::Vector3d& t = T_C_W.translation();
    out += line("%zu %.17g %.17g %.17g %.17g %.17g %.17g %.17g 1 %s\n", i + 1, q.w(), q.x(), q.y(), q.z(), t.x(), t.y(),
                t.z(), im.name.c_str());
    std::string points;
    for (const auto& [uv, id] : im.points2d)
      points += line("%s%.17g %.17g %ld", points.empty() ? "" : " ", uv.x() + kColmapPixelShift,
                     uv.y() + kColmapPixelShift, id);
    out += points + "\n";
  }
  return out;
}

std::string points_txt(const ColmapModel& m) {
  std::size_t track = 0;
  for (const ColmapPoint& p : m.points) track += p.track.size();
  std::string out = "# 3D point list with one line of data per point:\n#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n";
  out += line("# Number of points: %zu, mean track length: %.3f\n", m.points.size(),
              m.points.empty() ? 0.0 : static_cast<double>(track) / static_cast<double>(m.points.size()));
  for (const ColmapPoint& p : m.points) {
    out += line("%ld %.17g %.17g %.17g 128 128 128 %.17g", p.id, p.position.x(), p.position.y(), p.position.z(),
                p.error_px);
    for (const auto& [image, index] : p.track) out += line(" %ld %ld", image, index);
    out += "\n";
  }
  return out;
}

}  // namespace

void write_colmap_text_model(const std::string& dir, const ColmapModel& model) {
  write_file_atomically(dir + "/cameras.txt", cameras_txt(model.intrinsics));
  write_file_atomically(dir + "/images.txt", images_txt(model));
  write_file_atomically(dir + "/points3D.txt", points_txt(model));
}

}  // namespace srslam
