#pragma once
// Opening an .mp4 for writing through FFmpeg: H.264 where this OpenCV build can encode it,
// MPEG-4 part 2 otherwise (Debian's OpenCV often lacks an H.264 encoder). Shared by the
// renderer and the annotated video of `srslam run --viz`.
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <string>

namespace srslam {

// Opens `writer` on `path` for colour frames of `size` at `fps`; returns the codec used
// ("avc1" or "mp4v"). Throws InputError naming the path when neither codec opens.
std::string open_mp4_writer(cv::VideoWriter& writer, const std::string& path, cv::Size size, double fps);

}  // namespace srslam
