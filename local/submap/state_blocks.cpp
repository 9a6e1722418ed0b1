#include "local/submap/state_blocks.hpp"

namespace srslam {

std::map<long, size_t> entry_index(const MapLayout& layout) {
  std::map<long, size_t> m;
  for (size_t k = 0; k < layout.entries.size(); ++k) m[layout.entries[k].id] = k;
  return m;
}

std::vector<Eigen::Index> columns_of(const MapEntry& e) {
  std::vector<Eigen::Index> c;
  for (Eigen::Index i = 0; i < entry_dim(e.kind); ++i) c.push_back(e.offset + i);
  return c;
}

Eigen::MatrixXd select_block(const Eigen::MatrixXd& P, const std::vector<Eigen::Index>& idx) {
  const Eigen::Index n = static_cast<Eigen::Index>(idx.size());
  Eigen::MatrixXd out(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) out(i, j) = P(idx[static_cast<size_t>(i)], idx[static_cast<size_t>(j)]);
  return out;
}

void append_static_entry(MapLayout* layout, long id) {
  MapEntry e;
  e.id = id;
  e.kind = MapEntryKind::xyz;
  e.offset = layout->map_dim();
  layout->entries.push_back(e);
}

}  // namespace srslam
