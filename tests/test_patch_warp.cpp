// Patch warping against exact renderings of a textured plane: the stored patch, warped by
// the homography between the two cameras, matches the second view (NCC near 1, at the true
// pixel); the same patch unwarped does not, under a roll, a change of scale and a tilt.
#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>

#include "local/frontend/patch_warp.hpp"
#include "tests/support/plane_scene.hpp"

namespace srslam {
namespace {

class PatchWarp : public ::testing::Test {
 protected:
  void SetUp() override {
    tex_ = plane_scene::texture(1000, 2.0, 11);
    T_W_C0_ = plane_scene::looking_at({0, 0, -1.5}, {0, 0, 0}, 0.0);
    img0_ = plane_scene::render(tex_, kTexel, k_, T_W_C0_);
  }
  static constexpr double kTexel = 0.002;  // 2 m of texture
  const CameraIntrinsics k_ = plane_scene::intrinsics();
  const PinholeRadTanCamera camera_{plane_scene::intrinsics()};
  const Eigen::Vector3d X_{0.0615, 0.0405, 0.0};  // at the integer pixel (340, 253) of the first view
  const Eigen::Vector3d n_{0, 0, -1};
  cv::Mat tex_, img0_;
  SE3 T_W_C0_;

  // The patch of X_ in the first view, and where X_ is there.
  StoredPatch stored(Eigen::Vector2d* u0) const {
    EXPECT_TRUE(camera_.project(T_W_C0_.inverse() * X_, u0));
    return store_patch(img0_, *u0, T_W_C0_, PatchWarpOptions(), ActiveSearchOptions());
  }
};

TEST_F(PatchWarp, WarpedTemplateMatchesTheSecondViewAndTheUnwarpedDoesNot) {
  const PatchWarpOptions wo;
  ActiveSearchOptions so;
  so.min_ncc = -1.0;  // report the best score even when it is poor
  Eigen::Vector2d u0;
  const StoredPatch patch = stored(&u0);
  ASSERT_TRUE(patch.valid());
  // Closer (1.5 m → about 1.05 m: the patch grows 1.4×), tilted by about 17° and rolled by 45°.
  const SE3 T_W_C1 = plane_scene::looking_at({0.35, -0.1, -1.0}, X_, 45.0 * M_PI / 180.0);
  const cv::Mat img1 = plane_scene::render(tex_, kTexel, k_, T_W_C1);
  Eigen::Matrix2d A;
  Eigen::Vector2d u1;
  ASSERT_EQ(view_change_affine(camera_, T_W_C0_, T_W_C1, X_, n_, so.patch_radius_px, &A, &u1), WarpStatus::ok);
  // The roll and the scale are in A: its singular values are about 1/1.4.
  const Eigen::Vector2d sv = Eigen::JacobiSVD<Eigen::Matrix2d>(A).singularValues();
  EXPECT_LT(sv(0), 0.85);
  EXPECT_GT(sv(1), 0.55);

  WarpStatus st = WarpStatus::not_projectable;
  const PatchTemplate warped = warp_template(patch, A, so.patch_radius_px, wo, &st);
  ASSERT_EQ(st, WarpStatus::ok);
  ASSERT_TRUE(warped.valid());
  const Eigen::Matrix2d S = Eigen::Matrix2d::Identity() * 9.0;  // a 9 px (3σ) search region
  const SearchResult w = search_in_ellipse(img1, warped, u1, S, so);
  ASSERT_TRUE(w.found);
  EXPECT_GT(w.ncc, 0.95);
  EXPECT_LT((w.pixel - u1).norm(), 0.5);

  const PatchTemplate plain = warp_template(patch, Eigen::Matrix2d::Identity(), so.patch_radius_px, wo);
  ASSERT_TRUE(plain.valid());
  const SearchResult p = search_in_ellipse(img1, plain, u1, S, so);
  EXPECT_LT(p.ncc, 0.75) << "the unwarped patch should not match a rolled, scaled view";
  EXPECT_GT(w.ncc - p.ncc, 0.2);  // measured: 0.979 against 0.681
  std::printf("warped NCC %.3f at %.2f px from the truth, unwarped NCC %.3f\n", w.ncc, (w.pixel - u1).norm(), p.ncc);
}

TEST_F(PatchWarp, IdentityViewGivesTheStoredTemplate) {
  const PatchWarpOptions wo;
  const ActiveSearchOptions so;
  Eigen::Vector2d u0;
  const StoredPatch patch = stored(&u0);
  ASSERT_TRUE(patch.valid());
  Eigen::Matrix2d A;
  ASSERT_EQ(view_change_affine(camera_, T_W_C0_, T_W_C0_, X_, n_, so.patch_radius_px, &A), WarpStatus::ok);
  EXPECT_LT((A - Eigen::Matrix2d::Identity()).norm(), 1e-6);
  const SearchResult r = search_in_ellipse(img0_, warp_template(patch, A, so.patch_radius_px, wo), u0,
                                           Eigen::Matrix2d::Identity() * 4.0, so);
  ASSERT_TRUE(r.found);
  EXPECT_GT(r.ncc, 0.99);
  EXPECT_LT((r.pixel - u0).norm(), 0.2);
}

TEST_F(PatchWarp, RefusesScalesBeyondTheLimitAndPatchesThatDoNotFit) {
  const PatchWarpOptions wo;
  const ActiveSearchOptions so;
  Eigen::Vector2d u0;
  const StoredPatch patch = stored(&u0);
  ASSERT_TRUE(patch.valid());
  WarpStatus st = WarpStatus::ok;
  EXPECT_FALSE(warp_template(patch, Eigen::Matrix2d::Identity() * 3.0, so.patch_radius_px, wo, &st).valid());
  EXPECT_EQ(st, WarpStatus::scale_out_of_range);
  EXPECT_FALSE(warp_template(patch, Eigen::Matrix2d::Identity() * 2.45, so.patch_radius_px, wo, &st).valid());
  EXPECT_EQ(st, WarpStatus::outside_stored_patch);  // 2.45 × 5 px reaches past the 12 px patch
  EXPECT_FALSE(store_patch(img0_, {5, 100}, T_W_C0_, wo, so).valid());  // too near the edge
  // A camera in the plane sees it edge-on.
  const SE3 edge = plane_scene::looking_at({0.06, -1.0, 0.0}, X_, 0.0);
  Eigen::Matrix2d A;
  EXPECT_NE(view_change_affine(camera_, T_W_C0_, edge, X_, n_, so.patch_radius_px, &A), WarpStatus::ok);
}

}  // namespace
}  // namespace srslam
