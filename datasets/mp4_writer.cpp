#include "datasets/mp4_writer.hpp"

#include "common/error.hpp"

namespace srslam {

std::string open_mp4_writer(cv::VideoWriter& writer, const std::string& path, cv::Size size, double fps) {
  for (const char* codec : {"avc1", "mp4v"}) {
    if (writer.open(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc(codec[0], codec[1], codec[2], codec[3]), fps, size,
                    true) &&
        writer.isOpened())
      return codec;
  }
  throw InputError(path + ": cv::VideoWriter can open neither H.264 (avc1) nor MPEG-4 (mp4v) for writing");
}

}  // namespace srslam
