// read_tum_trajectory on arbitrary bytes. An accepted trajectory must have unit quaternions and
// non-decreasing timestamps, and what format_tum_trajectory makes of it must read back.
#include <cmath>
#include <cstdint>
#include <string>

#include "common/error.hpp"
#include "common/trajectory_io.hpp"
#include "tests/fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace srslam;
  const std::string path = fuzz::write_input("trajectory.txt", data, size);
  Trajectory trajectory;
  try {
    trajectory = read_tum_trajectory(path);
  } catch (const InputError&) {
    return 0;
  }
  for (size_t i = 0; i < trajectory.size(); ++i) {
    const StampedPose& p = trajectory[i];
    if (!std::isfinite(p.timestamp_s) || !p.position.allFinite() ||
        std::abs(p.orientation.norm() - 1.0) > 1e-12)
      fuzz::finding("accepted pose " + std::to_string(i) + " is not finite or not unit");
    if (i > 0 && p.timestamp_s < trajectory[i - 1].timestamp_s)
      fuzz::finding("accepted timestamps that go backwards");
  }
  const std::string text = format_tum_trajectory(trajectory);
  const std::string copy = fuzz::write_input("copy.txt", text.data(), text.size());
  Trajectory again;
  try {
    again = read_tum_trajectory(copy);
  } catch (const InputError& e) {
    fuzz::finding(std::string("a formatted trajectory does not read back: ") + e.what());
  }
  if (again.size() != trajectory.size()) fuzz::finding("a formatted trajectory lost poses");
  return 0;
}
