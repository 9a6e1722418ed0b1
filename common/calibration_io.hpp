#pragma once
// Camera calibration files, read through cv::FileStorage (YAML or JSON; XML is refused, see
// common/file_storage_open.hpp).
#include <string>

#include "common/camera.hpp"

namespace srslam {

// Accepts either
//  (a) ORB-SLAM style: Camera.fx fy cx cy k1 k2 p1 p2 width height (required), Camera.k3
//      (default 0), Camera.fps (default 30), Camera.type (if present, must be "PinHole");
//  (b) OpenCV calibration output: camera_matrix (3x3, no skew), distortion_coefficients
//      (4 or 5 values; longer vectors only if the extra terms are zero), image_width,
//      image_height; fps is then 30.
//  (c) Kalibr camchain (camchain.yaml, no %YAML directive needed): cam0 with camera_model
//      pinhole, distortion_model radtan (or none), intrinsics [fu, fv, pu, pv],
//      distortion_coeffs [k1, k2, r1, r2], resolution [width, height]; fps is then 30. Only
//      cam0 is read.
// The format is (b) when the file has a camera_matrix key, (c) when it has a cam0 map. Any problem - missing or unreadable
// file, parse error, missing key, non-numeric, NaN/inf, non-positive focal length, size or
// fps - throws InputError "PATH: key 'KEY': problem" (or "PATH: problem" for file-level ones).
CameraIntrinsics read_calibration(const std::string& path);

// Writes format (a) with full double precision, atomically (PATH.tmp, then rename), so a
// reader never sees a half-written file. Throws InputError for intrinsics that
// read_calibration would reject, or when the file cannot be written.
void write_calibration(const std::string& path, const CameraIntrinsics& intrinsics);

}  // namespace srslam
