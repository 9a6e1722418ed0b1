#pragma once
// The folder layouts open_frame_source recognises, each turned into an image sequence.
#include <memory>
#include <string>

#include "common/trajectory_io.hpp"
#include "datasets/frame_source.hpp"

namespace srslam {

// By extension, case-insensitive: png jpg jpeg bmp tif tiff pgm ppm pnm webp.
bool is_image_file_name(const std::string& name);
// By extension: mp4 m4v mov avi mkv webm mpg mpeg.
bool is_video_file_name(const std::string& name);

// Image files in `dir` (not recursive), sorted by name. Other regular files are skipped and
// counted in info().skipped_files (folders hold READMEs, listings, calibrations); hidden
// files and sub-folders are ignored. DIR/calib.yaml, if present, is the calibration.
// Timestamps come from the names when every stem is a number with a decimal point
// (seconds, "1305031102.175304") or an integer of 16 digits or more (nanoseconds, EuRoC);
// otherwise they are index/fps (names like 000123.png are frame numbers, not times).
std::unique_ptr<FrameSource> open_image_folder(const std::string& dir,
                                               const FrameSourceOptions& options);

// DIR/rgb.txt: "timestamp filename" lines, '#' comments, paths relative to DIR; timestamps
// strictly increasing; every listed file must exist. DIR/groundtruth.txt when present.
std::unique_ptr<FrameSource> open_tum_folder(const std::string& dir,
                                             const FrameSourceOptions& options);

// DIR/mav0/cam0/data.csv ("timestamp_ns,filename", images in mav0/cam0/data/) and
// DIR/mav0/cam0/sensor.yaml (the calibration); ground truth from
// mav0/state_groundtruth_estimate0/data.csv when present.
std::unique_ptr<FrameSource> open_euroc_folder(const std::string& dir,
                                               const FrameSourceOptions& options);

// EuRoC's sensor.yaml: intrinsics [fu, fv, cu, cv], distortion_coefficients [k1, k2, p1, p2],
// resolution [w, h], rate_hz; camera_model pinhole and distortion_model radial-tangential
// when given. InputError "PATH: key 'K': problem".
CameraIntrinsics read_euroc_sensor_yaml(const std::string& path);

// EuRoC's state_groundtruth_estimate0/data.csv as a TUM-style trajectory: ns -> s and
// (w, x, y, z) -> Eigen's quaternion. Note these are poses of the body (IMU) frame, not the
// camera; the body-to-camera transform is T_BS in sensor.yaml. InputError "FILE:LINE".
Trajectory read_euroc_groundtruth(const std::string& path);

}  // namespace srslam
