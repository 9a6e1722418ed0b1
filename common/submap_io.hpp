#pragma once
// The on-disk form of a Submap: one binary file per submap, written atomically, so that a
// resumed run or the global layer reads either the whole record or an InputError — never a
// partly written or silently damaged one.
//
// Layout (all integers little-endian, doubles as their raw IEEE-754 bits so a read gives back
// exactly the bits that were written, NaN payloads and −0 included):
//   "SRSLAMSM"              8-byte magic
//   u32 format version      Submap::kFormatVersion
//   u64 payload length      bytes between this field and the checksum
//   payload                 the fields of Submap in declaration order (see submap_io.cpp)
//   u32 CRC-32 (IEEE)       over the payload
// A dynamic Eigen matrix is u64 rows, u64 cols, then the data in column-major order; a
// sequence is a u64 count and its elements; `long` is stored as i64.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "common/submap.hpp"

namespace srslam {

std::string serialize_submap(const Submap& submap);

// `source_name` only labels error messages (normally the path the bytes came from). Throws
// InputError, one line "SOURCE: problem", for anything that is not a valid record.
Submap deserialize_submap(const std::string& bytes, const std::string& source_name);

// Replaces `path` atomically (see common/atomic_file.hpp); the folder must exist.
void write_submap(const std::string& path, const Submap& submap);
// Throws InputError naming `path` when it is missing, unreadable or not a valid record.
Submap read_submap(const std::string& path);

// "submap_000042.bin": zero-padded to six digits so that a plain listing sorts by id.
// Ids are non-negative; a negative one is a programming error (std::invalid_argument).
std::string submap_file_name(long id);
// Paths (dir/name) of the files in `dir` named like submap_file_name produces, in id order.
// Anything else there (temporary files of an interrupted write, notes) is ignored. Throws
// InputError naming `dir` when it cannot be listed.
std::vector<std::string> list_submap_files(const std::string& dir);

// CRC-32 with the IEEE 802.3 polynomial (the zlib/PNG one): crc32_ieee("123456789") = 0xCBF43926.
uint32_t crc32_ieee(const char* data, size_t size);

}  // namespace srslam
