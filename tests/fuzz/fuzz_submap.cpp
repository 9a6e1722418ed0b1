// deserialize_submap on arbitrary bytes. A random change almost never survives the CRC, so each
// input is tried twice: as it is (the header checks), and with its length field and checksum
// made to match (the payload reader behind them). Whatever is accepted must serialize back to
// exactly the same bytes: the format keeps every bit.
#include <cstdint>
#include <string>

#include "common/error.hpp"
#include "common/submap_io.hpp"
#include "tests/fuzz/fuzz_support.hpp"

namespace {

constexpr size_t kHeaderBytes = 20;  // magic 8, version 4, payload length 8 (submap_io.hpp)
constexpr size_t kChecksumBytes = 4;

void put_le(std::string& bytes, size_t at, uint64_t value, int width) {
  for (int i = 0; i < width; ++i) bytes[at + i] = static_cast<char>(value >> (8 * i));
}

void check(const std::string& bytes) {
  srslam::Submap submap;
  try {
    submap = srslam::deserialize_submap(bytes, "fuzz");
  } catch (const srslam::InputError&) {
    return;
  }
  if (srslam::serialize_submap(submap) != bytes)
    srslam::fuzz::finding("an accepted submap does not serialize back to the same bytes");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string bytes(reinterpret_cast<const char*>(data), size);
  check(bytes);
  if (size >= kHeaderBytes + kChecksumBytes) {
    const size_t payload = size - kHeaderBytes - kChecksumBytes;
    put_le(bytes, kHeaderBytes - 8, payload, 8);
    put_le(bytes, kHeaderBytes + payload, srslam::crc32_ieee(bytes.data() + kHeaderBytes, payload), 4);
    check(bytes);
  }
  return 0;
}
