// Writes the seed corpus of fuzz_submap: a few small valid submap files, made by this build's
// serializer so they follow the current format version. Usage: make_submap_seeds DIR
#include <cstdio>
#include <string>

#include "common/submap_io.hpp"

int main(int argc, char** argv) {
  using namespace srslam;
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_submap_seeds DIR\n");
    return 2;
  }
  const std::string dir = argv[1];

  Submap empty;
  write_submap(dir + "/empty.bin", empty);

  Submap s;
  s.id = 3;
  s.previous_id = 2;
  s.first_frame = 10;
  s.last_frame = 11;
  s.frame_timestamps_s = {0.5, 0.533333};
  s.frame_poses_base = {SE3(), SE3()};
  s.features = {{7, Eigen::Vector3d(1, 2, 3), true}, {9, Eigen::Vector3d(-1, 0, 4), false}};
  s.exports_end_velocity = true;  // format 3: the hand-off velocities in the export
  s.end_velocity << 0.5, 0, 1, 0, 0.1, 0;
  s.exports_start_velocity = true;
  s.start_velocity << 0.4, 0, 1, 0, 0.1, 0;
  s.sqrt_information = Eigen::MatrixXd::Identity(3, s.exported_columns());
  s.null_directions_dropped = 1;
  s.handoff.mean = Eigen::VectorXd::LinSpaced(4, 0, 1);
  s.handoff.sqrt_covariance = Eigen::MatrixXd::Identity(4, 4);
  s.handoff.entry_ids = {7};
  s.handoff.entry_kinds = {1};
  s.handoff.rng_state = "12345";
  s.appearance.feature_ids = {7};
  s.appearance.descriptors.assign(4, 0xA5);
  s.appearance.descriptor_bytes = 4;
  write_submap(dir + "/small.bin", s);

  s.closed_by_lost_track = true;
  s.previous_id = -1;
  s.sqrt_information.resize(0, s.exported_columns());
  s.appearance = SubmapAppearance();
  write_submap(dir + "/lost_track.bin", s);
  return 0;
}
