// Active search against images whose true displacement is known: a template found again after
// a sub-pixel shift (to 0.15 px), never outside its ellipse, and never from a patch
// too flat to match.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "local/frontend/active_search.hpp"

namespace srslam {
namespace {

// Blurred uniform noise: texture with a correlation length of a few pixels.
cv::Mat texture(int w, int h, uint64_t seed) {
  cv::Mat noise(h, w, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat out;
  cv::GaussianBlur(noise, out, cv::Size(0, 0), 1.5);
  cv::normalize(out, out, 0, 255, cv::NORM_MINMAX);
  return out;
}

cv::Mat shifted(const cv::Mat& img, double dx, double dy) {
  cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, dy), out;
  cv::warpAffine(img, out, M, img.size(), cv::INTER_CUBIC, cv::BORDER_REFLECT);
  return out;
}

TEST(ActiveSearch, FindsASubPixelShiftInsideTheEllipse) {
  const ActiveSearchOptions o;
  const cv::Mat a = texture(320, 240, 3);
  const Eigen::Vector2d p(150, 110);
  const PatchTemplate t = cut_template(a, p, o);
  ASSERT_TRUE(t.valid());
  for (const auto& [dx, dy] : std::vector<std::pair<double, double>>{{3.3, -2.6}, {-7.8, 4.25}, {0.5, 0.5}}) {
    const cv::Mat b = shifted(a, dx, dy);
    const SearchResult r = search_in_ellipse(b, t, p, Eigen::Matrix2d::Identity() * 25.0, o);
    ASSERT_TRUE(r.found) << dx << ", " << dy;
    // A half-pixel shift is the worst case of an integer scan (measured: NCC 0.947, the
    // parabola 0.10 px off on this texture, whose correlation length is about 1.5 px).
    EXPECT_GT(r.ncc, 0.9);
    EXPECT_NEAR(r.pixel.x(), p.x() + dx, 0.15);
    EXPECT_NEAR(r.pixel.y(), p.y() + dy, 0.15);
    // Only the ellipse is scanned: about π·15² positions for 3σ = 15 px.
    EXPECT_LT(r.positions_tested, 800);
  }
}

TEST(ActiveSearch, NeverMatchesOutsideTheEllipse) {
  const ActiveSearchOptions o;
  const cv::Mat a = texture(320, 240, 4);
  const Eigen::Vector2d p(150, 110);
  const PatchTemplate t = cut_template(a, p, o);
  ASSERT_TRUE(t.valid());
  const cv::Mat b = shifted(a, 20, 0);  // the feature moved 20 px; the ellipse reaches 6 px
  const SearchResult r = search_in_ellipse(b, t, p, Eigen::Matrix2d::Identity() * 4.0, o);
  if (r.found) {
    EXPECT_LE((r.pixel - p).norm(), 6.0 + 1e-9);
  }
  EXPECT_LT(r.ncc, 0.95);
}

TEST(ActiveSearch, RefusesFlatPatchesAndBadInput) {
  const ActiveSearchOptions o;
  const cv::Mat flat(240, 320, CV_8UC1, cv::Scalar(128));
  EXPECT_FALSE(cut_template(flat, {100, 100}, o).valid());
  const cv::Mat a = texture(320, 240, 5);
  EXPECT_FALSE(cut_template(a, {2, 100}, o).valid());  // does not fit
  EXPECT_FALSE(cut_template(a, {NAN, 100}, o).valid());
  const PatchTemplate t = cut_template(a, {100, 100}, o);
  ASSERT_TRUE(t.valid());
  Eigen::Matrix2d indefinite;
  indefinite << 1, 2, 2, 1;
  EXPECT_FALSE(search_in_ellipse(a, t, {100, 100}, indefinite, o).found);
  EXPECT_FALSE(search_in_ellipse(a, t, {NAN, 100}, Eigen::Matrix2d::Identity(), o).found);
  EXPECT_FALSE(search_in_ellipse(a, t, {-500, -500}, Eigen::Matrix2d::Identity(), o).found);
}

}  // namespace
}  // namespace srslam
