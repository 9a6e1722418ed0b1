// read_dataset on a folder made from arbitrary bytes. The table readers are not exposed one by
// one, so the input is cut at '|' into groundtruth.txt, observations.txt, landmarks.txt and
// known_points.txt (a missing part means a missing file); calib.yaml is always the same valid
// file, since fuzz_calibration covers it. An accepted dataset must satisfy what the header
// promises, and write_dataset must turn it into a folder that reads back.
#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <set>
#include <string>

#include "common/error.hpp"
#include "datasets/dataset.hpp"
#include "tests/fuzz/fuzz_support.hpp"

namespace {

const char kCalibration[] =
    "%YAML:1.0\n"
    "Camera.fx: 200.0\nCamera.fy: 200.0\nCamera.cx: 160.0\nCamera.cy: 120.0\n"
    "Camera.k1: 0.0\nCamera.k2: 0.0\nCamera.p1: 0.0\nCamera.p2: 0.0\n"
    "Camera.width: 320\nCamera.height: 240\n";

void check_ids(const std::vector<srslam::Landmark>& points) {
  std::set<long> ids;
  for (const srslam::Landmark& p : points)
    if (p.id < 0 || !ids.insert(p.id).second || !p.position.allFinite())
      srslam::fuzz::finding("accepted a point with a negative or repeated id or a non-finite position");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace srslam;
  namespace fs = std::filesystem;
  const std::string dir = fuzz::scratch_dir() + "/dataset";
  std::error_code ignored;
  fs::remove_all(dir, ignored);
  fs::create_directory(dir);
  fuzz::write_input("dataset/calib.yaml", kCalibration, sizeof kCalibration - 1);
  const char* const names[] = {"groundtruth.txt", "observations.txt", "landmarks.txt",
                               "known_points.txt"};
  const std::string input(reinterpret_cast<const char*>(data), size);
  size_t begin = 0;
  for (const char* name : names) {
    if (begin > input.size()) break;
    const size_t cut = std::min(input.find('|', begin), input.size());
    const std::string part = input.substr(begin, cut - begin);
    fuzz::write_input(std::string("dataset/") + name, part.data(), part.size());
    begin = cut + 1;
  }

  Dataset d;
  try {
    d = read_dataset(dir);
  } catch (const InputError&) {
    return 0;
  }
  const long frames = static_cast<long>(d.groundtruth.size());
  if (frames == 0) fuzz::finding("accepted a dataset without frames");
  size_t covered = 0;
  for (long f = 0; f < frames; ++f) {
    const auto [first, last] = d.observations_of_frame(f);
    if (first != covered || last < first) fuzz::finding("observations are not grouped by frame");
    for (size_t i = first; i < last; ++i)
      if (d.observations[i].frame != f || d.observations[i].landmark_id < 0 ||
          !d.observations[i].uv.allFinite())
        fuzz::finding("an accepted observation is out of range");
    covered = last;
  }
  if (covered != d.observations.size()) fuzz::finding("observations outside the frames");
  check_ids(d.landmarks);
  check_ids(d.known_points);

  const std::string copy = fuzz::scratch_dir() + "/copy";
  fs::remove_all(copy, ignored);  // no file of the previous input may survive into this one
  write_dataset(copy, d);
  Dataset again;
  try {
    again = read_dataset(copy);
  } catch (const InputError& e) {
    fuzz::finding(std::string("a written dataset does not read back: ") + e.what());
  }
  if (again.groundtruth.size() != d.groundtruth.size() ||
      again.observations.size() != d.observations.size() ||
      again.landmarks.size() != d.landmarks.size() ||
      again.known_points.size() != d.known_points.size())
    fuzz::finding("a written dataset reads back with other sizes");
  return 0;
}
