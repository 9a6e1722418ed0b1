#pragma once
// Union–find over indices 0 … n−1, for the connected parts the global problems give a gauge
// each. The smaller root wins a join, so a part's root is its lowest index: a label that does
// not depend on the order of the joins.
#include <cstddef>
#include <numeric>
#include <vector>

namespace srslam {

struct DisjointSets {
  std::vector<std::size_t> parent;
  explicit DisjointSets(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), std::size_t{0}); }
  std::size_t find(std::size_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  }
  void join(std::size_t a, std::size_t b) {
    a = find(a);
    b = find(b);
    if (a < b) parent[b] = a;
    else parent[a] = b;
  }
};

}  // namespace srslam
