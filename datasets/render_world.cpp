#include "datasets/render_world.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <opencv2/imgproc.hpp>

#include "common/error.hpp"

namespace srslam {
namespace {

cv::Rect2d full_window(const Texture& t) { return cv::Rect2d(0, 0, t.width(), t.height()); }

cv::Rect2d effective_window(const TexturedQuad& q, const Texture& t) {
  return q.window.area() > 0 ? q.window : full_window(t);
}

// Sutherland-Hodgman against z >= near: a convex polygon stays convex.
std::vector<Eigen::Vector3d> clip_near(const std::vector<Eigen::Vector3d>& poly, double near) {
  std::vector<Eigen::Vector3d> out;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector3d& a = poly[i];
    const Eigen::Vector3d& b = poly[(i + 1) % poly.size()];
    const bool a_in = a.z() >= near, b_in = b.z() >= near;
    if (a_in) out.push_back(a);
    if (a_in != b_in) out.push_back(a + (b - a) * ((near - a.z()) / (b.z() - a.z())));
  }
  return out;
}

void add_rect(RenderWorld* w, const Eigen::Vector3d& origin, const Eigen::Vector3d& edge_u,
              const Eigen::Vector3d& edge_v, const TextureBank& bank, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  TexturedQuad q;
  q.origin = origin;
  q.edge_u = edge_u;
  q.edge_v = edge_v;
  q.texture = static_cast<size_t>(unit(*rng) * static_cast<double>(bank.size())) % bank.size();
  const Texture& t = bank.at(q.texture);
  // A window of 45-90 % of the texture's shorter side, with the quad's aspect ratio: tiles
  // sharing a photo still differ, and the photo is never stretched more than the quad is.
  const double aspect = edge_u.norm() / edge_v.norm();
  const double shorter = std::min<double>(t.width(), t.height());
  double h = shorter * (0.45 + 0.45 * unit(*rng)), wdt = h * aspect;
  if (wdt > t.width()) {
    wdt = t.width();
    h = wdt / aspect;
  }
  if (h > t.height()) {
    h = t.height();
    wdt = h * aspect;
  }
  q.window = cv::Rect2d(unit(*rng) * (t.width() - wdt), unit(*rng) * (t.height() - h), wdt, h);
  w->quads.push_back(q);
}

// A rectangle of size (a, b) along unit axes (du, dv) from `corner`, cut into tiles of about tile_m.
void add_tiled(RenderWorld* w, const Eigen::Vector3d& corner, const Eigen::Vector3d& du, double a,
               const Eigen::Vector3d& dv, double b, double tile_m, const TextureBank& bank, std::mt19937_64* rng) {
  const int nu = std::max(1, static_cast<int>(std::lround(a / tile_m)));
  const int nv = std::max(1, static_cast<int>(std::lround(b / tile_m)));
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j)
      add_rect(w, corner + du * (a * i / nu) + dv * (b * j / nv), du * (a / nu), dv * (b / nv), bank, rng);
}

}  // namespace

Eigen::Vector3d TexturedQuad::point_at_texel(const cv::Rect2d& full, double a, double b) const {
  const cv::Rect2d win = window.area() > 0 ? window : full;
  return origin + edge_u * ((a - win.x) / win.width) + edge_v * ((b - win.y) / win.height);
}

RenderWorld make_room_world(const RoomOptions& o, const TextureBank& bank) {
  if (!(o.width_m > 0 && o.depth_m > 0 && o.height_m > 0 && o.tile_m > 0))
    throw InputError("room: width, depth, height and tile size must be positive");
  std::mt19937_64 rng(o.seed * 0xD1B54A32D192ED03ull + 17);
  RenderWorld w;
  const double x0 = -0.5 * o.width_m, y0 = -0.5 * o.depth_m, x1 = -x0, y1 = -y0, H = o.height_m;
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitX(), ey = Eigen::Vector3d::UnitY(), ez = Eigen::Vector3d::UnitZ();
  // Texture v runs downwards on walls (top of the photo at the ceiling), as a picture hangs.
  add_tiled(&w, Eigen::Vector3d(x0, y0, H), ex, o.width_m, -ez, H, o.tile_m, bank, &rng);
  add_tiled(&w, Eigen::Vector3d(x1, y1, H), -ex, o.width_m, -ez, H, o.tile_m, bank, &rng);
  add_tiled(&w, Eigen::Vector3d(x0, y1, H), -ey, o.depth_m, -ez, H, o.tile_m, bank, &rng);
  add_tiled(&w, Eigen::Vector3d(x1, y0, H), ey, o.depth_m, -ez, H, o.tile_m, bank, &rng);
  add_tiled(&w, Eigen::Vector3d(x0, y0, 0), ex, o.width_m, ey, o.depth_m, o.tile_m, bank, &rng);
  add_tiled(&w, Eigen::Vector3d(x0, y0, H), ex, o.width_m, ey, o.depth_m, o.tile_m, bank, &rng);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int k = 0; k < o.box_count; ++k) {
    // Spread evenly in angle (with jitter) so every part of a lap sees some object.
    const double angle = 2 * M_PI * (k + 0.3 * unit(rng)) / std::max(1, o.box_count);
    const double radius = o.box_min_radius_m + (o.box_max_radius_m - o.box_min_radius_m) * unit(rng);
    const double sx = o.box_min_size_m + (o.box_max_size_m - o.box_min_size_m) * unit(rng);
    const double sy = o.box_min_size_m + (o.box_max_size_m - o.box_min_size_m) * unit(rng);
    const double sz = o.box_min_size_m + (o.box_max_size_m - o.box_min_size_m) * unit(rng) * 1.5;
    const double yaw = M_PI * unit(rng);
    const Eigen::Vector3d u(std::cos(yaw), std::sin(yaw), 0), v(-std::sin(yaw), std::cos(yaw), 0);
    const Eigen::Vector3d c(radius * std::cos(angle), radius * std::sin(angle), 0);
    const Eigen::Vector3d b = c - 0.5 * sx * u - 0.5 * sy * v;  // bottom corner
    const Eigen::Vector3d top(0, 0, sz);
    add_rect(&w, b + top, u * sx, -top, bank, &rng);
    add_rect(&w, b + u * sx + top, v * sy, -top, bank, &rng);
    add_rect(&w, b + u * sx + v * sy + top, -u * sx, -top, bank, &rng);
    add_rect(&w, b + v * sy + top, -v * sy, -top, bank, &rng);
    add_rect(&w, b + top, u * sx, v * sy, bank, &rng);
  }
  return w;
}

WorldRenderer::WorldRenderer(const RenderWorld& world, const TextureBank& bank, const CameraIntrinsics& k)
    : world_(world), bank_(bank), camera_(k) {
  for (const TexturedQuad& q : world_.quads)
    if (q.texture >= bank_.size()) throw InputError("render world: a quad names texture " + std::to_string(q.texture) +
                                                    " of " + std::to_string(bank_.size()));
  distorted_ = k.k1 != 0 || k.k2 != 0 || k.k3 != 0 || k.p1 != 0 || k.p2 != 0;
  if (!distorted_) {
    canvas_size_ = cv::Size(k.width, k.height);
    canvas_cx_ = k.cx;
    canvas_cy_ = k.cy;
    return;
  }
  // For each output pixel, the undistorted pinhole pixel it shows; the canvas is grown to the
  // extent of those (plus a margin for interpolation).
  map_x_.create(k.height, k.width, CV_32F);
  map_y_.create(k.height, k.width, CV_32F);
  std::vector<Eigen::Vector2d> xy(static_cast<size_t>(k.width) * k.height);
  std::vector<bool> ok(xy.size(), false);
  double min_x = 0, max_x = 0, min_y = 0, max_y = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const UndistortResult r = camera_.unproject(Eigen::Vector2d(u, v));
      const size_t i = static_cast<size_t>(v) * k.width + u;
      if (!r.ok()) continue;
      ok[i] = true;
      xy[i] = r.normalized;
      min_x = std::min(min_x, k.fx * xy[i].x());
      max_x = std::max(max_x, k.fx * xy[i].x());
      min_y = std::min(min_y, k.fy * xy[i].y());
      max_y = std::max(max_y, k.fy * xy[i].y());
    }
  const int margin = 2;
  canvas_cx_ = std::ceil(-min_x) + margin;
  canvas_cy_ = std::ceil(-min_y) + margin;
  canvas_size_ = cv::Size(static_cast<int>(canvas_cx_ + std::ceil(max_x)) + margin + 1,
                          static_cast<int>(canvas_cy_ + std::ceil(max_y)) + margin + 1);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const size_t i = static_cast<size_t>(v) * k.width + u;
      map_x_.at<float>(v, u) = ok[i] ? static_cast<float>(k.fx * xy[i].x() + canvas_cx_) : -10.f;
      map_y_.at<float>(v, u) = ok[i] ? static_cast<float>(k.fy * xy[i].y() + canvas_cy_) : -10.f;
    }
}

Eigen::Matrix3d WorldRenderer::texture_to_pinhole(size_t qi, int level, const Eigen::Matrix3d& R_wc,
                                                  const Eigen::Vector3d& r_w, double cx, double cy) const {
  const TexturedQuad& q = world_.quads[qi];
  const Texture& t = bank_.at(q.texture);
  const cv::Rect2d win = effective_window(q, t);
  // pyrDown puts level-k texel j at level-0 texel 2^k j (centre convention), so level-0 area
  // coordinate a = 2^k j + 0.5.
  const double scale = std::ldexp(1.0, level);
  Eigen::Matrix3d M;
  M.col(0) = q.edge_u * (scale / win.width);
  M.col(1) = q.edge_v * (scale / win.height);
  M.col(2) = q.origin - r_w + q.edge_u * ((0.5 - win.x) / win.width) + q.edge_v * ((0.5 - win.y) / win.height);
  Eigen::Matrix3d K;
  const CameraIntrinsics& k = camera_.intrinsics();
  K << k.fx, 0, cx, 0, k.fy, cy, 0, 0, 1;
  return K * R_wc.transpose() * M;
}

void WorldRenderer::render_pinhole(const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& r_w, cv::Mat* image) const {
  const CameraIntrinsics& k = camera_.intrinsics();
  image->create(canvas_size_, CV_8UC1);
  image->setTo(0);
  cv::Mat inv_depth(canvas_size_, CV_32F, cv::Scalar(0));  // 0: nothing seen yet (infinitely far)
  const Eigen::Matrix3d R_cw = R_wc.transpose();
  const cv::Rect canvas_rect(0, 0, canvas_size_.width, canvas_size_.height);
  cv::Mat patch, mask;
  for (size_t qi = 0; qi < world_.quads.size(); ++qi) {
    const TexturedQuad& q = world_.quads[qi];
    const std::vector<Eigen::Vector3d> corners = {
        R_cw * (q.origin - r_w), R_cw * (q.origin + q.edge_u - r_w), R_cw * (q.origin + q.edge_u + q.edge_v - r_w),
        R_cw * (q.origin + q.edge_v - r_w)};
    const std::vector<Eigen::Vector3d> poly = clip_near(corners, kNearPlaneM);
    if (poly.size() < 3) continue;
    std::vector<cv::Point2d> px;
    double min_u = 1e30, max_u = -1e30, min_v = 1e30, max_v = -1e30;
    for (const Eigen::Vector3d& p : poly) {
      px.emplace_back(k.fx * p.x() / p.z() + canvas_cx_, k.fy * p.y() / p.z() + canvas_cy_);
      min_u = std::min(min_u, px.back().x);
      max_u = std::max(max_u, px.back().x);
      min_v = std::min(min_v, px.back().y);
      max_v = std::max(max_v, px.back().y);
    }
    // Clamp before converting: a vertex just past the near plane projects very far out.
    const auto clampi = [](double x, int lo, int hi) { return static_cast<int>(std::clamp(x, double(lo), double(hi))); };
    const int u0 = clampi(std::floor(min_u), 0, canvas_size_.width), u1 = clampi(std::ceil(max_u) + 1, 0, canvas_size_.width);
    const int v0 = clampi(std::floor(min_v), 0, canvas_size_.height), v1 = clampi(std::ceil(max_v) + 1, 0, canvas_size_.height);
    const cv::Rect roi = cv::Rect(u0, v0, u1 - u0, v1 - v0) & canvas_rect;
    if (roi.area() <= 0) continue;

    // Plane n . X = d in the camera frame; along the ray (x, y, 1) of a pixel, 1/z = n.(x, y, 1)/d,
    // which is affine in the pixel: the depth test costs three multiply-adds.
    const Eigen::Vector3d n = R_cw * q.edge_u.cross(q.edge_v);
    const double d = n.dot(corners[0]);
    if (std::abs(d) < 1e-12) continue;  // seen edge-on
    const double ia = n.x() / (k.fx * d), ib = n.y() / (k.fy * d);
    const double ic = (n.z() - n.x() * canvas_cx_ / k.fx - n.y() * canvas_cy_ / k.fy) / d;

    // Mipmap level from the texels one pixel spans at the centre of the visible part.
    const Texture& t = bank_.at(q.texture);
    Eigen::Matrix3d H0 = texture_to_pinhole(qi, 0, R_wc, r_w, canvas_cx_, canvas_cy_);
    const Eigen::Matrix3d Hinv = H0.inverse();
    cv::Point2d centre(0, 0);
    for (const cv::Point2d& p : px) centre += p * (1.0 / px.size());
    const auto to_tex = [&](double u, double v) {
      const Eigen::Vector3d s = Hinv * Eigen::Vector3d(u, v, 1);
      return Eigen::Vector2d(s.x() / s.z(), s.y() / s.z());
    };
    const Eigen::Vector2d s0 = to_tex(centre.x, centre.y);
    const Eigen::Vector2d du = to_tex(centre.x + 1, centre.y) - s0, dv = to_tex(centre.x, centre.y + 1) - s0;
    const double texels_per_px = std::sqrt(std::abs(du.x() * dv.y() - du.y() * dv.x()));
    int level = texels_per_px > 1 ? static_cast<int>(std::floor(std::log2(texels_per_px))) : 0;
    level = std::clamp(level, 0, static_cast<int>(t.levels.size()) - 1);

    Eigen::Matrix3d H = texture_to_pinhole(qi, level, R_wc, r_w, canvas_cx_, canvas_cy_);
    Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
    shift(0, 2) = -roi.x;
    shift(1, 2) = -roi.y;
    H = shift * H;
    cv::Mat Hcv(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Hcv.at<double>(r, c) = H(r, c);
    cv::warpPerspective(t.levels[static_cast<size_t>(level)], patch, Hcv, roi.size(), cv::INTER_LINEAR,
                        cv::BORDER_REFLECT);

    // Coverage of the clipped polygon, drawn with 4 fractional bits so edges sit to 1/16 px.
    mask.create(roi.size(), CV_8UC1);
    mask.setTo(0);
    std::vector<cv::Point> fixed;
    for (const cv::Point2d& p : px) {
      const double x = std::clamp(p.x - roi.x, -4.0 * canvas_size_.width, 5.0 * canvas_size_.width);
      const double y = std::clamp(p.y - roi.y, -4.0 * canvas_size_.height, 5.0 * canvas_size_.height);
      fixed.emplace_back(static_cast<int>(std::lround(x * 16)), static_cast<int>(std::lround(y * 16)));
    }
    cv::fillConvexPoly(mask, fixed, cv::Scalar(255), cv::LINE_8, 4);

    for (int v = 0; v < roi.height; ++v) {
      const uint8_t* m = mask.ptr<uint8_t>(v);
      const uint8_t* src = patch.ptr<uint8_t>(v);
      uint8_t* dst = image->ptr<uint8_t>(roi.y + v) + roi.x;
      float* z = inv_depth.ptr<float>(roi.y + v) + roi.x;
      const double row = ib * (roi.y + v) + ic;
      for (int u = 0; u < roi.width; ++u) {
        if (!m[u]) continue;
        const float iz = static_cast<float>(ia * (roi.x + u) + row);
        if (iz > z[u]) {
          z[u] = iz;
          dst[u] = src[u];
        }
      }
    }
  }
}

cv::Mat WorldRenderer::render(const Eigen::Matrix3d& R_wc, const Eigen::Vector3d& r_w) const {
  cv::Mat canvas;
  render_pinhole(R_wc, r_w, &canvas);
  if (!distorted_) return canvas;
  cv::Mat out;
  cv::remap(canvas, out, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  return out;
}

}  // namespace srslam
