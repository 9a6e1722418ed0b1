#include "common/map_ply.hpp"

#include <cstdio>

#include "common/atomic_file.hpp"

namespace srslam {

std::string format_map_ply(const std::vector<PlyPoint>& points) {
  std::string out = "ply\nformat ascii 1.0\ncomment srslam map: kind 0 = landmark, 1 = submap base\n";
  out += "element vertex " + std::to_string(points.size()) + "\n";
  out += "property double x\nproperty double y\nproperty double z\n";
  out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += "property int id\nproperty uchar kind\nend_header\n";
  char line[256];
  for (const PlyPoint& p : points) {
    const int r = p.kind == 1 ? 230 : 160, g = p.kind == 1 ? 40 : 160, b = p.kind == 1 ? 40 : 160;
    // %.17g: a reader gets the same doubles back, so two deterministic runs compare byte for byte.
    std::snprintf(line, sizeof(line), "%.17g %.17g %.17g %d %d %d %ld %d\n", p.position.x(), p.position.y(),
                  p.position.z(), r, g, b, p.id, p.kind);
    out += line;
  }
  return out;
}

void write_map_ply(const std::string& path, const std::vector<PlyPoint>& points) {
  write_file_atomically(path, format_map_ply(points));
}

}  // namespace srslam
