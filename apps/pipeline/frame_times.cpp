#include "apps/pipeline/frame_times.hpp"

#include <cstdio>

#include "common/atomic_file.hpp"

namespace srslam {

std::vector<double> frame_ms(const std::vector<FrameTime>& times) {
  std::vector<double> ms;
  ms.reserve(times.size());
  for (const FrameTime& t : times) ms.push_back(t.ms);
  return ms;
}

long submap_of_frame(long frame, const std::vector<Submap>& closed, long current_submap) {
  for (const Submap& s : closed)
    if (s.first_frame <= frame && frame <= s.last_frame) return s.id;
  return current_submap;
}

void write_frame_times_csv(const std::string& path, const std::vector<FrameTime>& times) {
  std::string text = "frame,ms,state_size,visible_features,submap,global_ms\n";
  char line[160];
  for (const FrameTime& t : times) {
    std::snprintf(line, sizeof line, "%ld,%.4f,%ld,%ld,%ld,%.4f\n", t.frame, t.ms, t.state_size, t.visible_features,
                  t.submap, t.global_ms);
    text += line;
  }
  write_file_atomically(path, text);
}

}  // namespace srslam
