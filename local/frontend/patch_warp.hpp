#pragma once
// Patch templates that follow the change of view (Davison et al. 2007, §3.4; Molton et al.
// 2004). A feature keeps the patch cut around it in the frame where it started; to match it
// in a later frame, that patch is resampled through the homography the feature's local plane
// induces between the initialising camera and the predicted one, so a rotation about the
// optical axis, a change of distance or a tilt changes the template as it changes the image.
//
// The plane goes through the feature's estimated 3D point; without an estimate of its
// orientation, its normal points at the initialising camera (the patch was seen face-on there,
// MonoSLAM's assumption). The template is 11 × 11 pixels, over which the homography (with the
// lens distortion) is replaced by its affine part at the feature: the perspective terms move
// its corners by a small fraction of a pixel.
#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "common/camera.hpp"
#include "common/se3.hpp"
#include "local/frontend/active_search.hpp"

namespace srslam {

struct PatchWarpOptions {
  int stored_radius_px = 12;      // the stored patch (25 × 25): room for the template to grow 2×
  double max_scale_change = 2.5;  // a template this much smaller or larger is refused
};

// The patch a feature keeps from the frame where it started.
struct StoredPatch {
  cv::Mat patch;                                     // CV_8UC1, (2R+1)², centred on `origin + R`
  Eigen::Vector2d feature_px = Eigen::Vector2d::Zero();  // the feature in the initialising image
  Eigen::Vector2i origin_px = Eigen::Vector2i::Zero();   // image pixel of patch(0, 0)
  SE3 T_F_C0;  // the initialising camera, in the frame F of the estimate (the submap base)
  bool valid() const { return !patch.empty(); }
};

// Cuts the stored patch around `pixel`; invalid when it does not fit in the image or its
// central template is too flat to match (ActiveSearchOptions::min_template_stddev).
StoredPatch store_patch(const cv::Mat& gray, const Eigen::Vector2d& pixel, const SE3& T_F_C0,
                        const PatchWarpOptions& options, const ActiveSearchOptions& search);

enum class WarpStatus { ok, not_projectable, plane_edge_on, scale_out_of_range, outside_stored_patch };

// A: offsets around the feature in the predicted image (C1) → offsets in the initialising
// image (C0), the affine part of the plane-induced map at the feature, by central differences
// over ± half_width_px. X_F and n_F: the plane's point and unit normal in F. `u1` (optional)
// receives the feature's projection into C1.
WarpStatus view_change_affine(const PinholeRadTanCamera& camera, const SE3& T_F_C0, const SE3& T_F_C1,
                              const Eigen::Vector3d& X_F, const Eigen::Vector3d& n_F, double half_width_px,
                              Eigen::Matrix2d* A, Eigen::Vector2d* u1 = nullptr);

// The template the feature should show in C1: (2r+1)² pixels, centred on the feature,
// resampled bilinearly from the stored patch through A. Invalid (with the status) when the
// scale leaves the allowed range or the template would read outside the stored patch.
PatchTemplate warp_template(const StoredPatch& stored, const Eigen::Matrix2d& A, int template_radius_px,
                            const PatchWarpOptions& options, WarpStatus* status = nullptr);

}  // namespace srslam
