#pragma once
// Which older submaps look like a new one: nearest neighbours of the new submap's binary
// (ORB, 256-bit) descriptors among all stored submaps' descriptors, counted per submap.
//
// Why our own locality-sensitive hashing and not cv::flann::Index with LSH parameters: the
// index grows by one submap at a time for the whole run, and cv::flann::Index is built once
// over a fixed matrix (adding means rebuilding, O(total descriptors) at every submap close,
// O(n²) over a run); its hash bits are drawn from the C library's rand(), so the ranking
// could differ between runs. It lives in common/ because both layers query it: the global layer
// for loop candidates between whole submaps, the video front end for recall (one corner at a
// time against the old submaps' features, local/frontend/video_front_end.hpp). Bit-sampling LSH for
// Hamming space is short to write: `tables` hash tables, each keyed by `key_bits` bits of the
// descriptor picked once from a fixed seed. A descriptor is compared (full Hamming distance)
// only with the entries that share its key in some table, so a query
// costs tables × (entries / 2^key_bits) comparisons: with 10 bits, 16 tables and a thousand
// submaps of 50 features, about 800 per descriptor (the 1000-decoy test: under a millisecond
// for a whole submap). A true match at Hamming distance d shares a key with probability
// (1 − d/256)^key_bits per table: at the acceptance limit d = 50 that is 0.11 per table and
// 0.86 over 16 tables (0.96 at d = 40). 12 bits and 10 tables, tried first, kept only 0.54 at
// d = 50, and the sparse video features cannot spare half of their few true matches.
//
// Matching rule, per query descriptor and per candidate submap: the best entry of that submap
// within max_hamming_distance, kept when the second best of the same submap is clearly worse
// (Lowe's ratio on Hamming distances). The ratio is taken within a submap, not across the
// whole index, because a place seen twice is in two submaps and the second would void the
// first's match.
//
// Deterministic: the key bits come from std::mt19937_64 by plain modulo, buckets are arrays
// filled in insertion order, and ties are broken by the lower submap index.
#include <array>
#include <cstdint>
#include <vector>

namespace srslam {

constexpr int kAppearanceDescriptorBytes = 32;
using BinaryDescriptor = std::array<std::uint8_t, kAppearanceDescriptorBytes>;

int hamming_distance(const BinaryDescriptor& a, const BinaryDescriptor& b);

struct AppearanceIndexOptions {
  int key_bits = 10;  // bits per hash key, 1..24 (a table has 2^key_bits buckets)
  int tables = 16;
  std::uint64_t seed = 0x5eed5eedULL;     // which bits the keys sample
  int max_hamming_distance = 50;          // bits, of 256
  double ratio = 0.8;                     // best < ratio · second best, within one submap
};

struct AppearanceMatch {
  int query = 0;  // index into the query's descriptors
  int entry = 0;  // index into the matched submap's descriptors, as it was added
  int distance = 0;
};

struct AppearanceNeighbour {
  int submap = 0;  // the caller's index, as given to add()
  int entry = 0;   // within that submap, as it was added
  int distance = 0;
};

struct AppearanceCandidate {
  int submap = 0;  // the caller's index, as given to add()
  std::vector<AppearanceMatch> matches;  // ascending query index
};

class AppearanceIndex {
 public:
  explicit AppearanceIndex(const AppearanceIndexOptions& options = {});

  // Adds a submap's descriptors under the caller's index `submap` (any non-negative value,
  // typically increasing: the arrival index).
  void add(int submap, const std::vector<BinaryDescriptor>& descriptors);

  // The submaps with at least min_matches matches to `query`, most matches first (ties: the
  // lower index), at most max_candidates of them. A submap whose index is < skipped.size()
  // and whose skipped[index] is non-zero is left out. Each stored entry is matched at most
  // once per submap (its closest query descriptor keeps it).
  std::vector<AppearanceCandidate> query(const std::vector<BinaryDescriptor>& query, const std::vector<char>& skipped,
                                         int min_matches, int max_candidates) const;

  // The stored entries that share a hash key with `descriptor` in at least one table and are
  // within max_distance bits of it, nearest first (ties: the order they were added). An entry
  // the hashing does not bring up is missed, with the probability given above; this is the
  // primitive under query(), and what the video front end's recall asks one corner at a time.
  std::vector<AppearanceNeighbour> neighbours(const BinaryDescriptor& descriptor, int max_distance) const;

  long size() const { return static_cast<long>(entries_.size()); }

 private:
  struct Entry {
    int submap = 0;
    int index = 0;  // within its submap
    BinaryDescriptor descriptor{};
  };
  std::uint32_t key(int table, const BinaryDescriptor& d) const;

  AppearanceIndexOptions options_;
  std::vector<std::vector<int>> bits_;                 // per table: bit positions, 0..255
  std::vector<std::vector<std::vector<int>>> buckets_;  // per table, per key: entry indices
  std::vector<Entry> entries_;
};

}  // namespace srslam
