// read_calibration on arbitrary bytes: both accepted layouts (ORB-SLAM 'Camera.*' keys and
// OpenCV calibration output) go through this one entry point. An accepted file must hold
// intrinsics that write_calibration takes and that read back unchanged.
#include <cmath>
#include <cstdint>
#include <string>

#include "common/calibration_io.hpp"
#include "common/error.hpp"
#include "tests/fuzz/fuzz_support.hpp"

namespace {

bool same(const srslam::CameraIntrinsics& a, const srslam::CameraIntrinsics& b) {
  return a.fx == b.fx && a.fy == b.fy && a.cx == b.cx && a.cy == b.cy && a.k1 == b.k1 &&
         a.k2 == b.k2 && a.p1 == b.p1 && a.p2 == b.p2 && a.k3 == b.k3 && a.width == b.width &&
         a.height == b.height && a.fps == b.fps;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace srslam;
  const std::string path = fuzz::write_input("calib.yaml", data, size);
  CameraIntrinsics read;
  try {
    read = read_calibration(path);
  } catch (const InputError&) {
    return 0;
  }
  if (!(read.fx > 0 && read.fy > 0 && read.width > 0 && read.height > 0 && read.fps > 0))
    fuzz::finding("accepted a calibration with a non-positive focal length, size or fps");
  const std::string copy = fuzz::scratch_dir() + "/copy.yaml";
  write_calibration(copy, read);  // an InputError here escapes: the reader let bad values in
  if (!same(read_calibration(copy), read)) fuzz::finding("calibration changed on write and read");
  return 0;
}
