#include "datasets/texture_bank.hpp"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

// Below this contrast a photograph is mostly flat and would only give the tracker nothing.
constexpr double kMinPhotoStddevGrey = 20.0;
constexpr int kMinPhotoSidePx = 128;

bool is_image_name(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".bmp" || ext == ".tif" || ext == ".tiff";
}

}  // namespace

cv::Mat make_procedural_texture(int size_px, uint64_t seed) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + 0x5851F42D4C957F2Dull);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const int n = size_px;
  // Band-limited noise: random values on a coarse grid, enlarged smoothly, at three scales.
  cv::Mat acc(n, n, CV_32F, cv::Scalar(0));
  for (int cells : {8, 24, 64}) {
    cv::Mat coarse(cells, cells, CV_32F);
    for (int r = 0; r < cells; ++r)
      for (int c = 0; c < cells; ++c) coarse.at<float>(r, c) = static_cast<float>(unit(rng) - 0.5);
    cv::Mat fine;
    cv::resize(coarse, fine, cv::Size(n, n), 0, 0, cv::INTER_CUBIC);
    acc += fine * (cells == 8 ? 80.0 : cells == 24 ? 60.0 : 40.0);
  }
  cv::Mat img;
  acc.convertTo(img, CV_8U, 1.0, 128.0);
  // Sharp-edged shapes make the corners the detector wants (noise alone has few).
  const int shapes = 60;
  for (int k = 0; k < shapes; ++k) {
    const cv::Point centre(static_cast<int>(unit(rng) * n), static_cast<int>(unit(rng) * n));
    const int half = 4 + static_cast<int>(unit(rng) * n / 14.0);
    const cv::Scalar grey(unit(rng) < 0.5 ? 20 + 60 * unit(rng) : 175 + 60 * unit(rng));
    if (unit(rng) < 0.6) {
      cv::rectangle(img, centre - cv::Point(half, half / 2 + 2), centre + cv::Point(half, half / 2 + 2), grey, cv::FILLED,
                    cv::LINE_AA);
    } else {
      cv::circle(img, centre, half, grey, cv::FILLED, cv::LINE_AA);
    }
  }
  // A coarse checker of random greys over a quarter of the texture: straight corners.
  const int cell = std::max(8, n / 16);
  for (int r = 0; r < n / 2; r += cell)
    for (int c = 0; c < n / 2; c += cell)
      if (((r / cell) + (c / cell)) % 2 == 0)
        cv::rectangle(img, cv::Rect(c, r, cell, cell), cv::Scalar(30 + 200 * unit(rng)), cv::FILLED);
  return img;
}

std::string default_texture_dir() {
  if (const char* data = std::getenv("SRSLAM_DATA")) return (fs::path(data) / "textures").string();
  return (fs::path("..") / "shared" / "datasets" / "textures").string();
}

TextureBank::TextureBank(const TextureBankOptions& o) {
  std::error_code error;
  if (!o.photo_dir.empty() && fs::is_directory(o.photo_dir, error)) {
    std::vector<fs::path> files;
    for (const fs::directory_entry& e : fs::directory_iterator(o.photo_dir, error))
      if (e.is_regular_file() && is_image_name(e.path())) files.push_back(e.path());
    std::sort(files.begin(), files.end());  // directory order is not reproducible
    for (const fs::path& f : files) {
      cv::Mat gray = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
      if (gray.empty() || std::min(gray.cols, gray.rows) < kMinPhotoSidePx) continue;
      cv::Scalar mean, stddev;
      cv::meanStdDev(gray, mean, stddev);
      if (stddev[0] < kMinPhotoStddevGrey) continue;
      const int side = std::max(gray.cols, gray.rows);
      if (side > o.max_photo_side_px) {
        const double s = static_cast<double>(o.max_photo_side_px) / side;
        cv::resize(gray, gray, cv::Size(), s, s, cv::INTER_AREA);
      }
      add(gray, f.filename().string());
      ++photo_count_;
    }
  }
  if (textures_.empty()) {
    if (o.procedural_count < 1 || o.procedural_size_px < 32)
      throw InputError("textures: need at least one procedural texture of at least 32 px");
    for (int k = 0; k < o.procedural_count; ++k)
      add(make_procedural_texture(o.procedural_size_px, o.seed * 1000 + static_cast<uint64_t>(k)),
          "procedural #" + std::to_string(k));
  }
}

TextureBank::TextureBank(const std::vector<cv::Mat>& images) {
  for (size_t k = 0; k < images.size(); ++k) {
    if (images[k].type() != CV_8UC1 || images[k].empty()) throw InputError("textures: each must be non-empty CV_8UC1");
    add(images[k], "given #" + std::to_string(k));
  }
  if (textures_.empty()) throw InputError("textures: none given");
}

void TextureBank::add(const cv::Mat& gray, const std::string& source) {
  Texture t;
  t.source = source;
  t.levels.push_back(gray.clone());
  while (std::min(t.levels.back().cols, t.levels.back().rows) >= 16) {
    cv::Mat down;
    cv::pyrDown(t.levels.back(), down);
    t.levels.push_back(down);
  }
  textures_.push_back(std::move(t));
}

}  // namespace srslam
