#pragma once
// A sequence of image files with known timestamps: the common end of the image folder, TUM
// and EuRoC layouts, which differ only in how they list their files.
#include <memory>
#include <string>
#include <vector>

#include "datasets/frame_source.hpp"

namespace srslam {

struct ImageEntry {
  std::string path;       // the image file
  double timestamp_s = 0;
  std::string listed_at;  // "rgb.txt:12" when a listing named it, for error messages
};

// Decodes the first image to learn the size (InputError if it does not decode) and fills
// info.image_size and info.frame_count; later images of another size are an InputError naming
// the file. Entries must be non-empty with strictly increasing timestamps (the callers check).
// A calibration in `info` for another size than the images is an error, or scaled to them
// with `rescale_calibration` (frame_source.hpp).
std::unique_ptr<FrameSource> open_image_sequence(std::vector<ImageEntry> entries, SourceInfo info,
                                                 bool rescale_calibration = false);

}  // namespace srslam
