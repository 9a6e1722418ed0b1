// Tracks a video with the installed srslam and writes its outputs:
//   track_video VIDEO CALIB.yaml OUT
// prints "frames F tracked T loops L last camera at X Y Z" and writes what `srslam run --out OUT`
// writes.
#include <srslam/system.hpp>

#include <cmath>
#include <cstdio>
#include <opencv2/videoio.hpp>

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: track_video VIDEO CALIB.yaml OUT\n");
    return 2;
  }
  try {
    cv::VideoCapture video(argv[1]);
    if (!video.isOpened()) {
      std::fprintf(stderr, "track_video: %s: cannot open\n", argv[1]);
      return 1;
    }
    const double fps = video.get(cv::CAP_PROP_FPS) > 0 ? video.get(cv::CAP_PROP_FPS) : 30.0;
    srslam::System system(argv[2]);
    cv::Mat image;  // BGR, as OpenCV decodes it
    long tracked = 0;
    Eigen::Matrix4d last = Eigen::Matrix4d::Identity();
    for (long k = 0; video.read(image); ++k) {
      const srslam::FrameResult r = system.track(image, static_cast<double>(k) / fps);
      tracked += r.tracked;
      if (r.tracked && std::isfinite(r.T_world_camera(0, 3))) last = r.T_world_camera;  // NaN: not placed yet
    }
    system.finish();
    system.save(argv[3]);
    std::printf("frames %ld tracked %ld loops %zu last camera at %.3f %.3f %.3f\n", system.frames(), tracked,
                system.loops().size(), last(0, 3), last(1, 3), last(2, 3));
  } catch (const srslam::Error& e) {
    std::fprintf(stderr, "track_video: %s\n", e.what());
    return 1;
  }
  return 0;
}
