#pragma once
// Grey textures for the rendered worlds. Photographs give the patch matcher real image
// statistics, so they are used when a folder of them exists (read in place at run time,
// never copied into the repository); otherwise textures are generated from a seed, with
// enough corners that the front end has something to track either way.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace srslam {

struct TextureBankOptions {
  std::string photo_dir;            // empty or missing: procedural textures only
  int procedural_count = 12;        // generated when no photograph is usable
  int procedural_size_px = 512;     // side of a generated texture
  int max_photo_side_px = 1024;     // larger photographs are shrunk (memory, mipmap cost)
  uint64_t seed = 1;
};

// One texture and its mipmap chain: level k is the texture shrunk 2^k times, so a plane seen
// from far away is sampled without aliasing (flicker would look like false motion).
struct Texture {
  std::string source;               // file name, or "procedural #k"
  std::vector<cv::Mat> levels;      // CV_8UC1; levels[0] is full resolution
  int width() const { return levels.front().cols; }
  int height() const { return levels.front().rows; }
};

class TextureBank {
 public:
  explicit TextureBank(const TextureBankOptions& options);
  // Textures given directly (tests): each CV_8UC1.
  explicit TextureBank(const std::vector<cv::Mat>& images);

  size_t size() const { return textures_.size(); }
  const Texture& at(size_t k) const { return textures_[k % textures_.size()]; }
  int photo_count() const { return photo_count_; }

 private:
  void add(const cv::Mat& gray, const std::string& source);
  std::vector<Texture> textures_;
  int photo_count_ = 0;
};

// A seeded texture with corners at many scales: noise blobs, a checker of random greys and
// scattered rectangles and discs. Same seed, same pixels.
cv::Mat make_procedural_texture(int size_px, uint64_t seed);

// The default folder of photographs: $SRSLAM_DATA/textures, else ../shared/datasets/textures.
std::string default_texture_dir();

}  // namespace srslam
