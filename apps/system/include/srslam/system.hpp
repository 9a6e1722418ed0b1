#pragma once
// srslam as a library: monocular SLAM on frames you give it, one at a time.
//
//   srslam::System system("calib.yaml");                  // or (calib, config, output folder)
//   for (each frame) {
//     srslam::FrameResult r = system.track(image, t_s);   // cv::Mat, 8-bit grey or BGR
//     if (r.tracked) use(Eigen::Matrix4d(r.T_world_camera));
//   }
//   system.finish();                                      // the last submap, the final solve
//   system.save("out");                                   // what `srslam run --out out` writes
//
// This header needs Eigen and OpenCV's core only, and holds no type that depends on how the
// library was compiled: the poses are Eigen::DontAlign matrices, and everything else is behind
// a pointer. A program built with other compiler flags (no -march=native, say) can use it.
//
// Threads: a System is used from one thread at a time (no call may overlap another on the same
// System). Inside, the global layer runs on a thread of its own unless `deterministic` is set;
// track() never waits for it. Separate System objects are independent.
//
// Errors (an unreadable calibration, a frame of the wrong size, a time that goes back, a disk
// that refuses a file) are srslam::Error, with the one-line message `srslam run` prints for
// the same problem. A refused frame changes nothing; after an error part way through a frame
// or a finish() (a file that could not be written) the System refuses every further call.
#include <Eigen/Core>
#include <limits>
#include <memory>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>
#include <vector>

// The library is built with hidden symbols; these are what it exports.
#define SRSLAM_API __attribute__((visibility("default")))

namespace srslam {

class SRSLAM_API Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what);
  ~Error() override;
};

// Rigid camera-to-world transform [R t; 0 1]: the camera centre is t. Converts to Eigen::Matrix4d.
using Pose4d = Eigen::Matrix<double, 4, 4, Eigen::DontAlign>;
using Point3d = Eigen::Matrix<double, 3, 1, Eigen::DontAlign>;

struct FrameResult {
  bool tracked = false;  // the filter updated with enough matched features in this frame
  // The camera in the world of the outputs (the first camera's frame, up to the monocular
  // scale), as the global layer places the frame's submap now. All NaN when that submap has no
  // place in the world yet: it started afresh after a lost track, and no loop has joined it.
  Pose4d T_world_camera = Pose4d::Constant(std::numeric_limits<double>::quiet_NaN());
  long submap = -1;  // the submap the frame went to
};

struct StampedCameraPose {
  double t_s = 0;   // the time given to track()
  Pose4d T_world_camera = Pose4d::Identity();
};

struct LoopClosure {
  long old_submap = -1;  // the loop joins the base of old_submap to that of new_submap
  long new_submap = -1;
};

struct SystemOptions {
  std::string config_path;  // optional YAML of tunables, as `srslam run --config`
  // Optional: closed submaps are written to OUTPUT/submaps as they close, crash-safe as with
  // `srslam run --out` (each file is complete or absent), and summary.json says
  // "completed": false until save() writes the rest there.
  std::string output_dir;
  bool deterministic = false;  // the global layer inline at each close: the same bits every run
};

class SRSLAM_API System {
 public:
  // Reads the calibration (OpenCV YAML, the format `srslam run --calib` takes).
  explicit System(const std::string& calibration_path, const std::string& config_path = "",
                  const std::string& output_dir = "");
  System(const std::string& calibration_path, const SystemOptions& options);
  ~System();
  System(System&&) noexcept;
  System& operator=(System&&) noexcept;
  System(const System&) = delete;
  System& operator=(const System&) = delete;

  // One frame: 8-bit, one channel (grey) or three (BGR), of the calibration's size; t_s in
  // seconds, increasing from frame to frame. The image is only read.
  FrameResult track(const cv::Mat& image, double t_s);
  // Closes the last submap and runs the global layer's final solve. After it, track() refuses
  // and trajectory() is what trajectory.txt holds. Calling it again does nothing.
  void finish();
  // Writes what `srslam run --out` writes, but run.json (which names an input file) and the
  // figures against a ground truth: trajectory.txt, map.ply, submaps/, summary.json, ... It
  // calls finish() first if needed.
  void save(const std::string& output_dir);

  // Every frame so far in the world of the outputs, by time (frames whose submap has no
  // place in the world are left out).
  std::vector<StampedCameraPose> trajectory() const;
  // The mapped points of the closed submaps, in the world.
  std::vector<Point3d> map_points() const;
  // The loops the global layer has accepted so far.
  std::vector<LoopClosure> loops() const;
  long frames() const;  // track() calls so far

 private:
  class Impl;
  Impl& impl() const;  // throws Error on a moved-from System
  std::unique_ptr<Impl> impl_;
};

}  // namespace srslam
