#pragma once
// A video file read through cv::VideoCapture's FFmpeg backend.
#include <memory>
#include <string>

#include "datasets/frame_source.hpp"

namespace srslam {

// Opens `path` and decodes its first frame (and second, to judge the container's timestamps);
// throws InputError when either opening or the first frame fails. info().kind is video.
std::unique_ptr<FrameSource> open_video_source(const std::string& path,
                                               const FrameSourceOptions& options);

}  // namespace srslam
