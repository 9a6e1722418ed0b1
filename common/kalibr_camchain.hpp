#pragma once
// Kalibr's camchain.yaml as a calibration: the first camera's block, cam0, with camera_model
// pinhole, distortion_model radtan (or none), intrinsics [fu, fv, pu, pv], distortion_coeffs
// [k1, k2, r1, r2] and resolution [width, height]; fps is 30 (a camchain has no rate; a
// video's own replaces it). Read with yaml-cpp: OpenCV's YAML reader refuses the block
// sequences Kalibr writes for its transforms.
#include <string>

#include "common/camera.hpp"

namespace srslam {

// True when PATH has a top-level `cam0:` key (a camchain), judged from its text alone.
bool is_kalibr_camchain(const std::string& path);

// Throws InputError "PATH: key 'cam0.KEY': problem" (or "PATH:LINE: ..." for a YAML error).
CameraIntrinsics read_kalibr_camchain(const std::string& path);

}  // namespace srslam
