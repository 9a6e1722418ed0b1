#include "common/alignment.hpp"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "common/error.hpp"

namespace srslam {

AlignmentKind parse_alignment_kind(const std::string& name) {
  if (name == "sim3") return AlignmentKind::sim3;
  if (name == "se3") return AlignmentKind::se3;
  if (name == "none") return AlignmentKind::none;
  throw InputError("--align: unknown alignment '" + name + "' (known: sim3, se3, none)");
}

std::vector<PosePair> associate_by_timestamp(const Trajectory& gt, const Trajectory& est, double max_dt_s) {
  std::vector<PosePair> pairs;
  std::vector<bool> used(est.size(), false);
  // Both files are sorted by time (the reader enforces it), so one forward sweep suffices.
  size_t j = 0;
  for (size_t i = 0; i < gt.size(); ++i) {
    const double t = gt[i].timestamp_s;
    while (j + 1 < est.size() && est[j + 1].timestamp_s <= t) ++j;
    size_t best = est.size();
    double best_dt = max_dt_s;
    for (size_t k = j; k < std::min(est.size(), j + 2); ++k) {
      const double dt = std::abs(est[k].timestamp_s - t);
      if (!used[k] && dt <= best_dt) {
        best = k;
        best_dt = dt;
      }
    }
    if (best < est.size()) {
      used[best] = true;
      pairs.push_back({i, best});
    }
  }
  return pairs;
}

namespace {

// Scale (for sim3) and translation that best map est onto gt once the rotation is fixed.
void fit_scale_translation(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst, bool with_scale,
                           SimilarityTransform* out) {
  const Eigen::Vector3d ms = src.rowwise().mean(), md = dst.rowwise().mean();
  const Eigen::Matrix3Xd cs = src.colwise() - ms, cd = dst.colwise() - md;
  out->scale = with_scale ? (cd.cwiseProduct(out->rotation * cs)).sum() / cs.squaredNorm() : 1.0;
  out->translation = md - out->scale * out->rotation * ms;
}

}  // namespace

bool align_poses(const std::vector<StampedPose>& est, const std::vector<StampedPose>& gt, AlignmentKind kind,
                 SimilarityTransform* out) {
  *out = SimilarityTransform{};
  if (kind == AlignmentKind::none) return true;
  const Eigen::Index n = static_cast<Eigen::Index>(est.size());
  if (n < 3 || gt.size() != est.size()) return false;
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    src.col(i) = est[static_cast<size_t>(i)].position;
    dst.col(i) = gt[static_cast<size_t>(i)].position;
  }
  const Eigen::Matrix3Xd centred = src.colwise() - src.rowwise().mean();
  const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3Xd>(centred).singularValues();
  if (!(sv(0) > 1e-12)) return false;
  const bool with_scale = kind == AlignmentKind::sim3;
  if (sv(1) > 1e-9 * sv(0)) {
    const Eigen::Matrix4d T = Eigen::umeyama(src, dst, with_scale);
    out->scale = T.block<3, 1>(0, 0).norm();
    out->rotation = T.block<3, 3>(0, 0) / out->scale;
    out->translation = T.block<3, 1>(0, 3);
  } else {
    Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
    for (Eigen::Index i = 0; i < n; ++i)
      sum += gt[static_cast<size_t>(i)].orientation.toRotationMatrix() *
             est[static_cast<size_t>(i)].orientation.toRotationMatrix().transpose();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
    D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
    out->rotation = svd.matrixU() * D * svd.matrixV().transpose();
    fit_scale_translation(src, dst, with_scale, out);
  }
  return std::isfinite(out->scale) && out->scale > 0.0;
}

}  // namespace srslam
