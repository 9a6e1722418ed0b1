#include "local/frontend/patch_warp.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace srslam {

StoredPatch store_patch(const cv::Mat& gray, const Eigen::Vector2d& pixel, const SE3& T_F_C0,
                        const PatchWarpOptions& o, const ActiveSearchOptions& search) {
  StoredPatch s;
  if (!pixel.allFinite() || !cut_template(gray, pixel, search).valid()) return s;
  const int R = o.stored_radius_px;
  const int cx = static_cast<int>(std::lround(pixel.x())), cy = static_cast<int>(std::lround(pixel.y()));
  if (cx - R < 0 || cy - R < 0 || cx + R >= gray.cols || cy + R >= gray.rows) return s;
  s.patch = gray(cv::Rect(cx - R, cy - R, 2 * R + 1, 2 * R + 1)).clone();
  s.feature_px = pixel;
  s.origin_px = Eigen::Vector2i(cx - R, cy - R);
  s.T_F_C0 = T_F_C0;
  return s;
}

namespace {

// The C0 pixel of the plane point that C1 sees at u1.
WarpStatus map_to_initial(const PinholeRadTanCamera& camera, const SE3& T_F_C0, const SE3& T_F_C1,
                          const Eigen::Vector3d& X, const Eigen::Vector3d& n, const Eigen::Vector2d& u1,
                          Eigen::Vector2d* u0) {
  const UndistortResult b = camera.unproject(u1);
  if (!b.ok()) return WarpStatus::not_projectable;
  const Eigen::Vector3d o = T_F_C1.translation();
  const Eigen::Vector3d d = T_F_C1.rotation().matrix() * b.bearing;
  const double nd = n.dot(d);
  // A ray that grazes the plane: the patch is seen edge-on, and no template can represent it.
  if (!(std::abs(nd) > 1e-3)) return WarpStatus::plane_edge_on;
  const double lambda = n.dot(X - o) / nd;
  if (!(lambda > 0)) return WarpStatus::not_projectable;
  const Eigen::Vector3d P0 = T_F_C0.inverse() * (o + lambda * d);
  if (!camera.project(P0, u0)) return WarpStatus::not_projectable;
  return WarpStatus::ok;
}

}  // namespace

WarpStatus view_change_affine(const PinholeRadTanCamera& camera, const SE3& T_F_C0, const SE3& T_F_C1,
                              const Eigen::Vector3d& X, const Eigen::Vector3d& n, double h, Eigen::Matrix2d* A,
                              Eigen::Vector2d* u1_out) {
  Eigen::Vector2d u1;
  if (!camera.project(T_F_C1.inverse() * X, &u1)) return WarpStatus::not_projectable;
  if (u1_out) *u1_out = u1;
  for (int axis = 0; axis < 2; ++axis) {
    Eigen::Vector2d step = Eigen::Vector2d::Zero(), plus, minus;
    step(axis) = h;
    WarpStatus s = map_to_initial(camera, T_F_C0, T_F_C1, X, n, u1 + step, &plus);
    if (s != WarpStatus::ok) return s;
    s = map_to_initial(camera, T_F_C0, T_F_C1, X, n, u1 - step, &minus);
    if (s != WarpStatus::ok) return s;
    A->col(axis) = (plus - minus) / (2 * h);
  }
  return A->allFinite() ? WarpStatus::ok : WarpStatus::not_projectable;
}

PatchTemplate warp_template(const StoredPatch& stored, const Eigen::Matrix2d& A, int r, const PatchWarpOptions& o,
                            WarpStatus* status) {
  PatchTemplate t;
  const auto fail = [&](WarpStatus s) {
    if (status) *status = s;
    return PatchTemplate();
  };
  if (!stored.valid() || !A.allFinite()) return fail(WarpStatus::not_projectable);
  const Eigen::Vector2d sv = Eigen::JacobiSVD<Eigen::Matrix2d>(A).singularValues();
  if (!(sv(0) <= o.max_scale_change && sv(1) >= 1.0 / o.max_scale_change)) return fail(WarpStatus::scale_out_of_range);
  // Where the template's centre and corners read in the stored patch.
  const Eigen::Vector2d c = stored.feature_px - stored.origin_px.cast<double>();
  const double reach = std::abs(A(0, 0)) * r + std::abs(A(0, 1)) * r, reach_y = std::abs(A(1, 0)) * r + std::abs(A(1, 1)) * r;
  const double last = stored.patch.cols - 1;
  if (c.x() - reach < 0 || c.x() + reach > last || c.y() - reach_y < 0 || c.y() + reach_y > last)
    return fail(WarpStatus::outside_stored_patch);
  // dst → src: src = A (dst − (r, r)) + c.
  const cv::Mat M = (cv::Mat_<double>(2, 3) << A(0, 0), A(0, 1), c.x() - r * (A(0, 0) + A(0, 1)),  //
                     A(1, 0), A(1, 1), c.y() - r * (A(1, 0) + A(1, 1)));
  cv::warpAffine(stored.patch, t.patch, M, cv::Size(2 * r + 1, 2 * r + 1), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REPLICATE);
  if (status) *status = WarpStatus::ok;
  return t;
}

}  // namespace srslam
