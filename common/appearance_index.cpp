#include "common/appearance_index.hpp"

#include <algorithm>
#include <cstring>
#include <map>
#include <random>
#include <utility>

namespace srslam {

int hamming_distance(const BinaryDescriptor& a, const BinaryDescriptor& b) {
  int bits = 0;
  for (int w = 0; w < kAppearanceDescriptorBytes; w += 8) {
    std::uint64_t x = 0, y = 0;
    std::memcpy(&x, a.data() + w, 8);
    std::memcpy(&y, b.data() + w, 8);
    bits += __builtin_popcountll(x ^ y);
  }
  return bits;
}

AppearanceIndex::AppearanceIndex(const AppearanceIndexOptions& options) : options_(options) {
  options_.key_bits = std::clamp(options_.key_bits, 1, 24);
  options_.tables = std::max(1, options_.tables);
  std::mt19937_64 rng(options_.seed);
  const int total_bits = 8 * kAppearanceDescriptorBytes;
  bits_.resize(static_cast<size_t>(options_.tables));
  for (std::vector<int>& bits : bits_) {
    // Distinct bits within a key: a repeated bit would only halve the buckets in use.
    std::vector<char> used(static_cast<size_t>(total_bits), 0);
    while (static_cast<int>(bits.size()) < options_.key_bits) {
      const int b = static_cast<int>(rng() % static_cast<std::uint64_t>(total_bits));
      if (used[static_cast<size_t>(b)]) continue;
      used[static_cast<size_t>(b)] = 1;
      bits.push_back(b);
    }
  }
  buckets_.assign(static_cast<size_t>(options_.tables),
                  std::vector<std::vector<int>>(static_cast<size_t>(1) << options_.key_bits));
}

std::uint32_t AppearanceIndex::key(int table, const BinaryDescriptor& d) const {
  std::uint32_t k = 0;
  for (const int b : bits_[static_cast<size_t>(table)])
    k = (k << 1) | ((d[static_cast<size_t>(b >> 3)] >> (b & 7)) & 1u);
  return k;
}

void AppearanceIndex::add(int submap, const std::vector<BinaryDescriptor>& descriptors) {
  for (size_t i = 0; i < descriptors.size(); ++i) {
    const int e = static_cast<int>(entries_.size());
    entries_.push_back(Entry{submap, static_cast<int>(i), descriptors[i]});
    for (int t = 0; t < options_.tables; ++t) buckets_[static_cast<size_t>(t)][key(t, descriptors[i])].push_back(e);
  }
}

std::vector<AppearanceNeighbour> AppearanceIndex::neighbours(const BinaryDescriptor& descriptor,
                                                             int max_distance) const {
  std::vector<int> near;
  for (int t = 0; t < options_.tables; ++t) {
    const std::vector<int>& bucket = buckets_[static_cast<size_t>(t)][key(t, descriptor)];
    near.insert(near.end(), bucket.begin(), bucket.end());
  }
  std::sort(near.begin(), near.end());
  near.erase(std::unique(near.begin(), near.end()), near.end());
  std::vector<std::pair<int, int>> by_distance;  // (distance, entry): sorted, ties in insertion order
  for (const int e : near) {
    const int d = hamming_distance(descriptor, entries_[static_cast<size_t>(e)].descriptor);
    if (d <= max_distance) by_distance.emplace_back(d, e);
  }
  std::sort(by_distance.begin(), by_distance.end());
  std::vector<AppearanceNeighbour> out;
  out.reserve(by_distance.size());
  for (const auto& [d, e] : by_distance) {
    const Entry& entry = entries_[static_cast<size_t>(e)];
    out.push_back(AppearanceNeighbour{entry.submap, entry.index, d});
  }
  return out;
}

std::vector<AppearanceCandidate> AppearanceIndex::query(const std::vector<BinaryDescriptor>& query,
                                                        const std::vector<char>& skipped, int min_matches,
                                                        int max_candidates) const {
  const auto is_skipped = [&](int submap) {
    return submap >= 0 && submap < static_cast<int>(skipped.size()) && skipped[static_cast<size_t>(submap)] != 0;
  };
  std::map<int, std::vector<AppearanceMatch>> by_submap;  // ordered: deterministic output
  std::vector<AppearanceNeighbour> hits;
  for (size_t q = 0; q < query.size(); ++q) {
    hits = neighbours(query[q], 8 * kAppearanceDescriptorBytes);  // all: a far second best still counts
    hits.erase(std::remove_if(hits.begin(), hits.end(), [&](const AppearanceNeighbour& h) { return is_skipped(h.submap); }),
               hits.end());
    // Grouped by submap, nearest first within each (stable: the distance order is kept).
    std::stable_sort(hits.begin(), hits.end(),
                     [](const AppearanceNeighbour& a, const AppearanceNeighbour& b) { return a.submap < b.submap; });
    for (size_t i = 0; i < hits.size();) {
      size_t j = i + 1;
      while (j < hits.size() && hits[j].submap == hits[i].submap) ++j;
      const AppearanceNeighbour& best = hits[i];
      // A second best that the hashing did not bring up counts as far: the test then rests on
      // the absolute distance alone.
      const bool distinct = j == i + 1 || best.distance < options_.ratio * hits[i + 1].distance;
      if (best.distance <= options_.max_hamming_distance && distinct)
        by_submap[best.submap].push_back(AppearanceMatch{static_cast<int>(q), best.entry, best.distance});
      i = j;
    }
  }

  std::vector<AppearanceCandidate> out;
  for (auto& [submap, matches] : by_submap) {
    // One query per stored entry: the closest keeps it (ties: the lower query index).
    std::sort(matches.begin(), matches.end(), [](const AppearanceMatch& a, const AppearanceMatch& b) {
      if (a.entry != b.entry) return a.entry < b.entry;
      return a.distance != b.distance ? a.distance < b.distance : a.query < b.query;
    });
    matches.erase(std::unique(matches.begin(), matches.end(),
                              [](const AppearanceMatch& a, const AppearanceMatch& b) { return a.entry == b.entry; }),
                  matches.end());
    if (static_cast<int>(matches.size()) < min_matches) continue;
    std::sort(matches.begin(), matches.end(),
              [](const AppearanceMatch& a, const AppearanceMatch& b) { return a.query < b.query; });
    out.push_back(AppearanceCandidate{submap, std::move(matches)});
  }
  std::stable_sort(out.begin(), out.end(), [](const AppearanceCandidate& a, const AppearanceCandidate& b) {
    return a.matches.size() > b.matches.size();  // stable: equal counts stay in ascending submap order
  });
  if (out.size() > static_cast<size_t>(std::max(0, max_candidates))) out.resize(static_cast<size_t>(std::max(0, max_candidates)));
  return out;
}

}  // namespace srslam
