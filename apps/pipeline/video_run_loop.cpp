#include "apps/pipeline/video_run_loop.hpp"

#include <filesystem>

#include "common/calibration_io.hpp"
#include "common/error.hpp"
#include "datasets/layout_sources.hpp"

namespace srslam {

bool is_observation_dataset(const std::string& path) {
  return std::filesystem::is_regular_file(std::filesystem::path(path) / "observations.txt");
}

VideoInput open_video_input(const std::string& path, const std::string& calib_path, double fps, bool rescale_calib) {
  VideoInput in;
  FrameSourceOptions so;
  so.fps = fps;
  so.rescale_calibration = rescale_calib;
  in.source = open_frame_source(path, so);
  const SourceInfo& info = in.source->info();
  std::string from;
  if (!calib_path.empty()) {
    in.calibration = read_calibration(calib_path);
    from = calib_path;
  } else if (info.calibration) {
    in.calibration = *info.calibration;
    from = info.calibration_path;
  } else if (std::filesystem::is_regular_file(std::filesystem::path(path).parent_path() / "calib.yaml")) {
    // A video file given directly: the calibration beside it, as in a video folder.
    from = (std::filesystem::path(path).parent_path() / "calib.yaml").string();
    in.calibration = read_calibration(from);
  } else {
    throw InputError(path + ": no calibration in this layout or beside the file; give one with --calib FILE");
  }
  in.calibration = calibration_for_frames(in.calibration, from, info.image_size, path, rescale_calib);
  if (info.fps > 0) in.calibration.fps = info.fps;
  if (info.groundtruth_format == GroundTruthFormat::tum) in.groundtruth = read_tum_trajectory(info.groundtruth_path);
  if (info.groundtruth_format == GroundTruthFormat::euroc_csv)
    in.groundtruth = read_euroc_groundtruth(info.groundtruth_path);
  return in;
}

nlohmann::json video_loop_json(const VideoLoopResult& v) {
  const VideoFrameStats& t = v.totals;
  return {{"frames_updated", v.frames_updated},
          {"truncated", v.truncated},
          {"predicted_in_image", t.predicted_in_image},
          {"searched", t.searched},
          {"found", t.found},
          {"warp_refused", t.warp_refused},
          {"warp_unavailable", t.warp_unavailable},
          {"detected", t.detected},
          {"gated_out", v.gated_out},
          {"ransac_rejected", v.ransac_rejected},
          {"ransac_rescued", v.rescued},
          {"ransac_hypotheses", v.hypotheses},
          {"ransac_hypothesis_failures", v.hypothesis_failures}};
}

}  // namespace srslam
