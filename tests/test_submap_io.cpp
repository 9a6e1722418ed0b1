#include "common/submap_io.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/error.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

// Offsets into the file of an otherwise empty submap, from the layout in submap_io.hpp.
constexpr size_t kHeader = 20;  // magic 8, version 4, length 8
constexpr size_t kVersionAt = 8, kLengthAt = 12;
constexpr size_t kLostFlagAt = kHeader + 16;        // after id, previous_id
constexpr size_t kTimestampCountAt = kHeader + 33;  // after the five scalars
// after poses, features, then (format 3) the end and start velocities, each a flag and 6 doubles
constexpr size_t kSqrtInfoRowsAt = kTimestampCountAt + 8 + 8 + 96 + 8 + 2 * (1 + 48);

// Doubles whose bits a careless reader would change: NaNs with payloads (both signs,
// signalling and quiet), ±0, ±inf, subnormals, and arbitrary bit patterns.
double awkward_double(std::mt19937_64& rng) {
  uint64_t bits = rng();
  switch (rng() % 6) {
    case 0: bits = 0x7FF0000000000000ull | (bits & 0x800FFFFFFFFFFFFFull) | 1; break;  // NaN
    case 1: bits = (bits & 1) ? 0x8000000000000000ull : 0x7FF0000000000000ull; break;  // −0, inf
    case 2: bits &= 0x800FFFFFFFFFFFFFull; break;                                     // subnormal
    case 3: return std::uniform_real_distribution<double>(-10, 10)(rng);
    default: break;                                                                   // any bits
  }
  double v;
  std::memcpy(&v, &bits, sizeof v);
  return v;
}

template <typename Derived>
void fill(Eigen::DenseBase<Derived>& m, std::mt19937_64& rng) {
  for (Eigen::Index i = 0; i < m.size(); ++i) m.derived().data()[i] = awkward_double(rng);
}

SE3 random_pose(std::mt19937_64& rng) {
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  fill(R, rng);
  fill(t, rng);
  return SE3(SO3(R), t);
}

Submap random_submap(uint64_t seed) {
  std::mt19937_64 rng(seed);
  const auto small = [&](int max) { return static_cast<int>(rng() % (max + 1)); };
  const auto any_long = [&] { return static_cast<long>(rng()); };
  Submap s;
  s.id = any_long();
  s.previous_id = any_long();
  s.closed_by_lost_track = rng() & 1;
  s.first_frame = any_long();
  s.last_frame = any_long();
  const int frames = small(30);
  for (int i = 0; i < frames; ++i) {
    s.frame_timestamps_s.push_back(awkward_double(rng));
    s.frame_poses_base.push_back(random_pose(rng));
  }
  s.end_pose_base = random_pose(rng);
  s.features.resize(small(40));
  for (SubmapFeature& f : s.features) {
    f.id = any_long();
    fill(f.position_base, rng);
    f.inherited = rng() & 1;
  }
  s.exports_end_velocity = rng() & 1;
  fill(s.end_velocity, rng);
  s.exports_start_velocity = rng() & 1;
  fill(s.start_velocity, rng);
  s.sqrt_information.resize(small(20), small(20));  // a zero dimension now and then
  fill(s.sqrt_information, rng);
  s.sqrt_information_offset.resize(small(20));
  fill(s.sqrt_information_offset, rng);
  s.null_directions_dropped = any_long();
  s.end_pose_sqrt_information.resize(small(7), small(7));
  fill(s.end_pose_sqrt_information, rng);
  s.handoff.mean.resize(small(25));
  fill(s.handoff.mean, rng);
  s.handoff.sqrt_covariance.resize(small(25), small(25));
  fill(s.handoff.sqrt_covariance, rng);
  fill(s.handoff.rotation_reference, rng);
  for (int i = small(10); i > 0; --i) {
    s.handoff.entry_ids.push_back(any_long());
    s.handoff.entry_kinds.push_back(static_cast<uint8_t>(rng()));
  }
  std::mt19937_64 run(rng());
  std::ostringstream state;
  state << run;
  s.handoff.rng_state = state.str() + std::string(1, '\0') + "\xff";  // any bytes survive
  s.appearance.descriptor_bytes = static_cast<int>(rng());
  s.run_counters = {any_long(), any_long(), any_long(), any_long(), any_long()};
  for (int i = small(10); i > 0; --i) {
    s.appearance.feature_ids.push_back(any_long());
    for (int b = 0; b < 32; ++b) s.appearance.descriptors.push_back(static_cast<uint8_t>(rng()));
  }
  s.front_end.present = rng() & 1;
  s.front_end.next_feature_id = any_long();
  for (int i = small(3); i > 0; --i) {
    SubmapPatch p;
    p.id = any_long();
    p.size_px = small(5);
    for (int b = p.size_px * p.size_px; b > 0; --b) p.pixels.push_back(static_cast<uint8_t>(rng()));
    fill(p.feature_px, rng);
    p.origin_px = Eigen::Vector2i(static_cast<int>(rng() % 1000) - 500, static_cast<int>(rng() % 1000));
    p.T_F_C0 = random_pose(rng);
    s.front_end.patches.push_back(p);
  }
  for (int i = small(3); i > 0; --i) {
    s.front_end.descriptor_ids.push_back(any_long());
    for (int b = 0; b < 32; ++b) s.front_end.descriptors.push_back(static_cast<uint8_t>(rng()));
  }
  s.frame_observations.resize(small(6));
  for (std::vector<SubmapObservation>& frame : s.frame_observations)
    for (int i = small(5); i > 0; --i) {
      SubmapObservation o;
      o.id = any_long();
      fill(o.pixel, rng);
      frame.push_back(o);
    }
  return s;
}

// Bitwise, so NaN == NaN and −0 != +0: a round trip must give back the very same bits.
bool same_bits(const double* a, const double* b, Eigen::Index n) {
  return n == 0 || std::memcmp(a, b, sizeof(double) * static_cast<size_t>(n)) == 0;
}
template <typename A, typename B>
::testing::AssertionResult same_matrix(const A& a, const B& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    return ::testing::AssertionFailure() << a.rows() << "x" << a.cols() << " vs " << b.rows()
                                         << "x" << b.cols();
  if (!same_bits(a.data(), b.data(), a.size())) return ::testing::AssertionFailure() << "bits";
  return ::testing::AssertionSuccess();
}
bool same_pose(const SE3& a, const SE3& b) {
  return same_matrix(a.rotation().matrix(), b.rotation().matrix()) &&
         same_matrix(a.translation(), b.translation());
}

void expect_identical(const Submap& a, const Submap& b) {
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.previous_id, b.previous_id);
  EXPECT_EQ(a.closed_by_lost_track, b.closed_by_lost_track);
  EXPECT_EQ(a.first_frame, b.first_frame);
  EXPECT_EQ(a.last_frame, b.last_frame);
  ASSERT_EQ(a.frame_timestamps_s.size(), b.frame_timestamps_s.size());
  EXPECT_TRUE(same_bits(a.frame_timestamps_s.data(), b.frame_timestamps_s.data(),
                        static_cast<Eigen::Index>(a.frame_timestamps_s.size())));
  ASSERT_EQ(a.frame_poses_base.size(), b.frame_poses_base.size());
  for (size_t i = 0; i < a.frame_poses_base.size(); ++i)
    EXPECT_TRUE(same_pose(a.frame_poses_base[i], b.frame_poses_base[i])) << "pose " << i;
  EXPECT_TRUE(same_pose(a.end_pose_base, b.end_pose_base));
  ASSERT_EQ(a.features.size(), b.features.size());
  for (size_t i = 0; i < a.features.size(); ++i) {
    EXPECT_EQ(a.features[i].id, b.features[i].id);
    EXPECT_TRUE(same_matrix(a.features[i].position_base, b.features[i].position_base));
    EXPECT_EQ(a.features[i].inherited, b.features[i].inherited);
  }
  EXPECT_EQ(a.exports_end_velocity, b.exports_end_velocity);
  EXPECT_TRUE(same_matrix(a.end_velocity, b.end_velocity));
  EXPECT_EQ(a.exports_start_velocity, b.exports_start_velocity);
  EXPECT_TRUE(same_matrix(a.start_velocity, b.start_velocity));
  EXPECT_TRUE(same_matrix(a.sqrt_information, b.sqrt_information));
  EXPECT_TRUE(same_matrix(a.sqrt_information_offset, b.sqrt_information_offset));
  EXPECT_EQ(a.null_directions_dropped, b.null_directions_dropped);
  EXPECT_TRUE(same_matrix(a.end_pose_sqrt_information, b.end_pose_sqrt_information));
  EXPECT_TRUE(same_matrix(a.handoff.mean, b.handoff.mean));
  EXPECT_TRUE(same_matrix(a.handoff.sqrt_covariance, b.handoff.sqrt_covariance));
  EXPECT_TRUE(same_matrix(a.handoff.rotation_reference, b.handoff.rotation_reference));
  EXPECT_EQ(a.handoff.entry_ids, b.handoff.entry_ids);
  EXPECT_EQ(a.handoff.entry_kinds, b.handoff.entry_kinds);
  EXPECT_EQ(a.handoff.rng_state, b.handoff.rng_state);
  EXPECT_EQ(a.appearance.feature_ids, b.appearance.feature_ids);
  EXPECT_EQ(a.appearance.descriptors, b.appearance.descriptors);
  EXPECT_EQ(a.appearance.descriptor_bytes, b.appearance.descriptor_bytes);
  ASSERT_EQ(a.frame_observations.size(), b.frame_observations.size());
  for (size_t f = 0; f < a.frame_observations.size(); ++f) {
    ASSERT_EQ(a.frame_observations[f].size(), b.frame_observations[f].size()) << f;
    for (size_t i = 0; i < a.frame_observations[f].size(); ++i) {
      EXPECT_EQ(a.frame_observations[f][i].id, b.frame_observations[f][i].id);
      EXPECT_TRUE(same_matrix(a.frame_observations[f][i].pixel, b.frame_observations[f][i].pixel));
    }
  }
  EXPECT_EQ(a.front_end.present, b.front_end.present);
  EXPECT_EQ(a.front_end.next_feature_id, b.front_end.next_feature_id);
  ASSERT_EQ(a.front_end.patches.size(), b.front_end.patches.size());
  for (size_t i = 0; i < a.front_end.patches.size(); ++i) {
    const SubmapPatch &p = a.front_end.patches[i], &q = b.front_end.patches[i];
    EXPECT_EQ(p.id, q.id);
    EXPECT_EQ(p.size_px, q.size_px);
    EXPECT_EQ(p.pixels, q.pixels);
    EXPECT_TRUE(same_matrix(p.feature_px, q.feature_px));
    EXPECT_EQ(p.origin_px, q.origin_px);
    EXPECT_TRUE(same_pose(p.T_F_C0, q.T_F_C0));
  }
  EXPECT_EQ(a.front_end.descriptor_ids, b.front_end.descriptor_ids);
  EXPECT_EQ(a.front_end.descriptors, b.front_end.descriptors);
  EXPECT_EQ(a.run_counters.frames_tracked, b.run_counters.frames_tracked);
  EXPECT_EQ(a.run_counters.numerical_recoveries, b.run_counters.numerical_recoveries);
  EXPECT_EQ(a.run_counters.max_state_dim, b.run_counters.max_state_dim);
  EXPECT_EQ(a.run_counters.handoff_failures, b.run_counters.handoff_failures);
  EXPECT_EQ(a.run_counters.null_directions_dropped, b.run_counters.null_directions_dropped);
}

void put_u64(std::string& bytes, size_t at, uint64_t v) {
  for (int i = 0; i < 8; ++i) bytes[at + i] = static_cast<char>(static_cast<uint8_t>(v >> (8 * i)));
}
// After a test edits the payload on purpose: fix the length and checksum so that only the
// payload parser stands between the edit and the caller.
std::string reseal(std::string bytes_without_crc) {
  const size_t payload = bytes_without_crc.size() - kHeader;
  put_u64(bytes_without_crc, kLengthAt, payload);
  const uint32_t crc = crc32_ieee(bytes_without_crc.data() + kHeader, payload);
  for (int i = 0; i < 4; ++i) bytes_without_crc.push_back(static_cast<char>(crc >> (8 * i)));
  return bytes_without_crc;
}
std::string unsealed_empty() {
  const std::string bytes = serialize_submap(Submap{});
  return bytes.substr(0, bytes.size() - 4);
}

class SubmapIo : public TempDirTest {
 protected:
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  // The message must be one line that starts with the file's name.
  ::testing::AssertionResult names_file(const std::string& message, const std::string& file) {
    if (message.rfind(file + ": ", 0) != 0 || message.find('\n') != std::string::npos)
      return ::testing::AssertionFailure() << "message: " << message;
    return ::testing::AssertionSuccess();
  }
};

TEST(Crc32, MatchesTheStandardCheckValue) {
  EXPECT_EQ(crc32_ieee("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(crc32_ieee("", 0), 0u);
}

TEST(SubmapSerialization, RandomSubmapsRoundTripBitExactly) {
  for (uint64_t seed = 1; seed <= 50; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const Submap original = random_submap(seed);
    const std::string bytes = serialize_submap(original);
    const Submap back = deserialize_submap(bytes, "memory");
    expect_identical(original, back);
    EXPECT_EQ(serialize_submap(back), bytes);
  }
}

TEST(SubmapSerialization, EmptySubmapRoundTrips) {
  const Submap empty;
  const std::string bytes = serialize_submap(empty);
  expect_identical(empty, deserialize_submap(bytes, "memory"));
}

TEST(SubmapSerialization, EmptyMatricesKeepTheirShape) {
  Submap s;
  s.sqrt_information.resize(0, 7);
  s.handoff.sqrt_covariance.resize(5, 0);
  const Submap back = deserialize_submap(serialize_submap(s), "memory");
  EXPECT_EQ(back.sqrt_information.rows(), 0);
  EXPECT_EQ(back.sqrt_information.cols(), 7);
  EXPECT_EQ(back.handoff.sqrt_covariance.rows(), 5);
  EXPECT_EQ(back.handoff.sqrt_covariance.cols(), 0);
}

TEST_F(SubmapIo, RoundTripsBitExactlyThroughTheDisk) {
  for (uint64_t seed = 100; seed < 110; ++seed) {
    const Submap original = random_submap(seed);
    const std::string file = path(submap_file_name(static_cast<long>(seed)));
    write_submap(file, original);
    expect_identical(original, read_submap(file));
  }
  write_submap(path("empty.bin"), Submap{});
  expect_identical(Submap{}, read_submap(path("empty.bin")));
}

std::string file_bytes(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Every position is damaged in memory and parsed under the file's name; the whole header,
// the checksum and a spread of payload positions also go through an actual file, since
// rewriting the file thousands of times costs seconds on a journalled disk.
bool also_on_disk(size_t at, size_t size) {
  return at < kHeader + 16 || at + 8 >= size || at % 61 == 0;
}

TEST_F(SubmapIo, EveryFlippedByteIsReported) {
  const std::string file = path("submap_000007.bin");
  write_submap(file, random_submap(7));
  const std::string good = file_bytes(file);
  ASSERT_GT(good.size(), kHeader + 4);
  for (size_t at = 0; at < good.size(); ++at) {
    for (const int mask : {0x01, 0x80, 0xFF}) {
      std::string bad = good;
      bad[at] = static_cast<char>(bad[at] ^ mask);
      const std::string message = input_error_of([&] { deserialize_submap(bad, file); });
      ASSERT_TRUE(names_file(message, file)) << "byte " << at << " mask " << mask;
      if (also_on_disk(at, good.size())) {
        write_text("submap_000007.bin", bad);
        EXPECT_EQ(input_error_of([&] { read_submap(file); }), message);
      }
      // A version flipped to an older readable one (5 → 4) parses the payload as that format,
      // which then has bytes left over.
      const bool older_readable = at == kVersionAt && (static_cast<uint8_t>(bad[at]) == 4);
      const char* expected = at < kVersionAt  ? "wrong magic"
                             : older_readable ? "unexpected bytes after the last field"
                             : at < kLengthAt ? "unsupported format version"
                             : at < kHeader   ? ""  // too long or too short a payload
                                              : "checksum mismatch (file is corrupt)";
      EXPECT_NE(message.find(expected), std::string::npos) << "byte " << at << ": " << message;
      if (at >= kLengthAt && at < kHeader) {
        EXPECT_TRUE(message.find("truncated") != std::string::npos ||
                    message.find("length mismatch") != std::string::npos)
            << message;
      }
    }
  }
}

TEST_F(SubmapIo, EveryTruncationIsReported) {
  const std::string file = path("cut.bin");
  write_submap(file, random_submap(8));
  const std::string good = file_bytes(file);
  for (size_t length = 0; length < good.size(); ++length) {
    const std::string cut = good.substr(0, length);
    const std::string message = input_error_of([&] { deserialize_submap(cut, file); });
    ASSERT_TRUE(names_file(message, file)) << "length " << length;
    EXPECT_NE(message.find("truncated"), std::string::npos) << message;
    if (also_on_disk(length, good.size())) {
      write_text("cut.bin", cut);
      EXPECT_EQ(input_error_of([&] { read_submap(file); }), message);
    }
  }
}

TEST_F(SubmapIo, TrailingBytesAreALengthMismatch) {
  const std::string file = write_text("long.bin", serialize_submap(random_submap(9)) + "x");
  const std::string message = input_error_of([&] { read_submap(file); });
  EXPECT_TRUE(names_file(message, file));
  EXPECT_NE(message.find("length mismatch"), std::string::npos) << message;
}

TEST_F(SubmapIo, WrongVersionIsNamed) {
  std::string bytes = serialize_submap(random_submap(10));
  // 4 is read (its fixture below); 3 and earlier are not, nor is any later version.
  for (const uint32_t version : {0u, 1u, 3u, Submap::kFormatVersion + 1, 4294967295u}) {
    for (int i = 0; i < 4; ++i) bytes[kVersionAt + i] = static_cast<char>(version >> (8 * i));
    const std::string file = write_text("future.bin", bytes);
    const std::string message = input_error_of([&] { read_submap(file); });
    EXPECT_TRUE(names_file(message, file));
    EXPECT_NE(message.find("unsupported format version " + std::to_string(version)),
              std::string::npos)
        << message;
  }
}

TEST_F(SubmapIo, ForeignFileIsNotASubmap) {
  const std::string file = write_text("foreign.bin", "# timestamp tx ty tz qx qy qz qw\n");
  EXPECT_TRUE(names_file(input_error_of([&] { read_submap(file); }), file));
  EXPECT_NE(input_error_of([&] { read_submap(file); }).find("wrong magic"), std::string::npos);
}

// Sealed files with absurd content: the checksum matches, so only the parser's own checks
// stand between a huge count and a huge allocation.
TEST(SubmapSerialization, AbsurdSizesAreRefusedBeforeAllocating) {
  std::string bytes = unsealed_empty();
  put_u64(bytes, kTimestampCountAt, uint64_t{1} << 61);
  std::string message = input_error_of([&] { deserialize_submap(reseal(bytes), "big.bin"); });
  EXPECT_NE(message.find("big.bin: corrupt payload: frame_timestamps_s: count"), std::string::npos)
      << message;

  // Dimensions whose product overflows 64 bits to something small must not slip through.
  for (const auto& [rows, cols] :
       {std::pair<uint64_t, uint64_t>{uint64_t{1} << 32, uint64_t{1} << 32},
        {uint64_t{1} << 40, 0},
        {1, uint64_t{1} << 62}}) {
    bytes = unsealed_empty();
    put_u64(bytes, kSqrtInfoRowsAt, rows);
    put_u64(bytes, kSqrtInfoRowsAt + 8, cols);
    message = input_error_of([&] { deserialize_submap(reseal(bytes), "big.bin"); });
    EXPECT_NE(message.find("big.bin: corrupt payload: sqrt_information"), std::string::npos)
        << rows << "x" << cols << ": " << message;
  }
}

TEST(SubmapSerialization, MalformedSealedPayloadsAreReported) {
  std::string bytes = unsealed_empty();
  bytes[kLostFlagAt] = 2;
  EXPECT_NE(input_error_of([&] { deserialize_submap(reseal(bytes), "f"); }).find("neither 0 nor 1"),
            std::string::npos);

  bytes = unsealed_empty() + "extra";
  EXPECT_NE(
      input_error_of([&] { deserialize_submap(reseal(bytes), "f"); }).find("unexpected bytes"),
      std::string::npos);

  bytes = unsealed_empty();
  bytes.resize(bytes.size() - 3);  // the last field cut short, yet length and checksum agree
  const std::string message = input_error_of([&] { deserialize_submap(reseal(bytes), "f"); });
  EXPECT_EQ(message.rfind("f: corrupt payload: front_end.descriptors", 0), 0u) << message;
}

TEST_F(SubmapIo, MissingOrUnreadableFilesAreReported) {
  const std::string missing = path("submap_000001.bin");
  std::string message = input_error_of([&] { read_submap(missing); });
  EXPECT_TRUE(names_file(message, missing));
  EXPECT_NE(message.find("No such file"), std::string::npos) << message;
  message = input_error_of([&] { read_submap(dir_.string()); });
  EXPECT_TRUE(names_file(message, dir_.string()));
}

TEST_F(SubmapIo, WriteReplacesTheFileAtomically) {
  const std::string file = path(submap_file_name(3));
  write_submap(file, random_submap(1));
  const Submap second = random_submap(2);
  write_submap(file, second);
  expect_identical(second, read_submap(file));
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir_)) names.push_back(entry.path().filename());
  EXPECT_EQ(names, std::vector<std::string>{"submap_000003.bin"});  // no temporary left behind

  const std::string nowhere = path("no_such_folder/submap_000000.bin");
  EXPECT_TRUE(names_file(input_error_of([&] { write_submap(nowhere, second); }), nowhere));
}

TEST(SubmapFileName, IsZeroPaddedToSixDigits) {
  EXPECT_EQ(submap_file_name(0), "submap_000000.bin");
  EXPECT_EQ(submap_file_name(42), "submap_000042.bin");
  EXPECT_EQ(submap_file_name(999999), "submap_999999.bin");
  EXPECT_EQ(submap_file_name(1234567), "submap_1234567.bin");
  EXPECT_THROW(submap_file_name(-1), std::invalid_argument);
}

TEST_F(SubmapIo, ListingSortsByIdAndIgnoresOtherFiles) {
  for (const long id : {10L, 2L, 1000000L, 0L, 999999L})
    write_submap(path(submap_file_name(id)), Submap{});
  for (const char* other : {"submap_000003.bin.tmp.123", "notes.txt", "submap_12.bin",
                            "submap_0000001.bin", "submap_00000x.bin"})
    write_text(other, "");
  fs::create_directory(dir_ / "submap_000005.bin");
  std::vector<std::string> expected;
  for (const long id : {0L, 2L, 10L, 999999L, 1000000L})
    expected.push_back(path(submap_file_name(id)));
  EXPECT_EQ(list_submap_files(dir_.string()), expected);

  const std::string missing = path("absent");
  EXPECT_TRUE(names_file(input_error_of([&] { list_submap_files(missing); }), missing));
}

// Records of every format version from 4 on stay readable: tests/data holds one small record per
// version, written once by that version's writer (FixtureRecord, below, is what was written), and
// each is read back here and checked against the values written, as literals, so that a change
// of the reader that loses an old format fails here. Each change of the format bumps
// Submap::kFormatVersion once and adds a fixture of the new version beside the old ones (run
// DISABLED_WriteTodaysFixture once, check the file in); the old fixtures stay and keep passing.
//
// Formats 2 and 3 have no fixture: the reader refuses any version before 4 as "unsupported
// format version" (WrongVersionIsNamed), so records of those formats are not readable today.
// Format 5 added frame_observations; a format-4 record reads without them.
Submap fixture_record() {
  Eigen::Matrix3d R;
  R << 0.6, -0.8, 0.0, 0.8, 0.6, 0.0, 0.0, 0.0, 1.0;  // 53.13° about z
  Submap s;
  s.id = 7;
  s.previous_id = 6;
  s.first_frame = 140;
  s.last_frame = 142;
  s.frame_timestamps_s = {7.0, 7.03125, 7.0625};
  for (int i = 0; i < 3; ++i)
    s.frame_poses_base.push_back(SE3(SO3(i == 0 ? Eigen::Matrix3d(Eigen::Matrix3d::Identity()) : R),
                                     Eigen::Vector3d(0.25 * i, -0.125 * i, 0.5 * i)));
  s.end_pose_base = SE3(SO3(R), Eigen::Vector3d(0.75, -0.5, 1.5));
  s.features = {{101, Eigen::Vector3d(1.0, 2.0, 8.0), true}, {205, Eigen::Vector3d(-1.5, 0.25, 6.5), false}};
  s.exports_end_velocity = true;
  s.end_velocity << 0.5, 0.0, 0.25, 0.0, 0.125, -0.0625;
  s.exports_start_velocity = true;
  s.start_velocity << 0.375, 0.0, 0.25, 0.0, 0.0625, 0.0;
  const Eigen::Index n = s.exported_columns();  // 24
  s.sqrt_information = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = i; j < n; ++j) s.sqrt_information(i, j) = i == j ? 10.0 + i : 0.5 / (1 + j - i);
  s.sqrt_information_offset = Eigen::VectorXd::Constant(n, 0.0);
  s.sqrt_information_offset(3) = -0.25;
  s.null_directions_dropped = 1;
  s.end_pose_sqrt_information = 4.0 * Eigen::MatrixXd::Identity(6, 6);
  s.end_pose_sqrt_information(0, 5) = 0.5;
  s.handoff.mean = Eigen::VectorXd::LinSpaced(5, 0.0, 1.0);
  s.handoff.sqrt_covariance = 0.5 * Eigen::MatrixXd::Identity(5, 5);
  s.handoff.rotation_reference = R;
  s.handoff.entry_ids = {101, 205};
  s.handoff.entry_kinds = {0, 1};
  s.handoff.rng_state = "5489 17";
  s.run_counters = {143, 2, 58, 0, 1};
  s.appearance.feature_ids = {101};
  for (int b = 0; b < 32; ++b) s.appearance.descriptors.push_back(static_cast<uint8_t>(7 * b));
  return s;
}

// What format 5 added to the fixture record.
Submap fixture_record_v5() {
  Submap s = fixture_record();
  s.frame_observations = {{{101, Eigen::Vector2d(320.5, 240.25)}, {205, Eigen::Vector2d(100.0, 50.75)}},
                          {},
                          {{205, Eigen::Vector2d(101.5, 51.0)}}};
  s.front_end.present = true;
  s.front_end.next_feature_id = 206;
  SubmapPatch p;
  p.id = 205;
  p.size_px = 2;
  p.pixels = {10, 20, 30, 40};
  p.feature_px = Eigen::Vector2d(101.5, 51.0);
  p.origin_px = Eigen::Vector2i(90, 40);
  p.T_F_C0 = SE3(SO3(), Eigen::Vector3d(0.5, 0.0, -0.25));
  s.front_end.patches = {p};
  s.front_end.descriptor_ids = {205};
  for (int b = 0; b < 32; ++b) s.front_end.descriptors.push_back(static_cast<uint8_t>(3 * b));
  return s;
}

std::string fixture_path(uint32_t version) {
  return std::string(SRSLAM_SOURCE_DIR) + "/tests/data/submap_format_v" + std::to_string(version) + ".bin";
}

TEST(SubmapFormatFixtures, DISABLED_WriteTodaysFixture) {
  write_submap(fixture_path(Submap::kFormatVersion), fixture_record_v5());
}

TEST(SubmapFormatFixtures, Version4IsRead) {
  const std::string file = fixture_path(4);
  std::ifstream in(file, std::ios::binary);
  ASSERT_TRUE(in) << file;
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), kVersionAt + 4);
  EXPECT_EQ(bytes[kVersionAt], 4);  // little-endian u32
  EXPECT_EQ(bytes.substr(kVersionAt + 1, 3), std::string(3, '\0'));

  const Submap s = read_submap(file);
  EXPECT_EQ(s.id, 7);
  EXPECT_EQ(s.previous_id, 6);
  EXPECT_FALSE(s.closed_by_lost_track);
  EXPECT_EQ(s.first_frame, 140);
  EXPECT_EQ(s.last_frame, 142);
  EXPECT_EQ(s.frame_timestamps_s, (std::vector<double>{7.0, 7.03125, 7.0625}));
  ASSERT_EQ(s.frame_poses_base.size(), 3u);
  EXPECT_EQ(s.frame_poses_base[0].rotation().matrix(), Eigen::Matrix3d::Identity());
  EXPECT_EQ(s.frame_poses_base[2].translation(), Eigen::Vector3d(0.5, -0.25, 1.0));
  EXPECT_EQ(s.end_pose_base.rotation().matrix()(0, 1), -0.8);
  EXPECT_EQ(s.end_pose_base.translation(), Eigen::Vector3d(0.75, -0.5, 1.5));
  ASSERT_EQ(s.features.size(), 2u);
  EXPECT_EQ(s.features[1].id, 205);
  EXPECT_EQ(s.features[1].position_base, Eigen::Vector3d(-1.5, 0.25, 6.5));
  EXPECT_TRUE(s.features[0].inherited);
  EXPECT_FALSE(s.features[1].inherited);
  EXPECT_TRUE(s.exports_end_velocity && s.exports_start_velocity);
  EXPECT_EQ(s.end_velocity(5), -0.0625);
  EXPECT_EQ(s.start_velocity(0), 0.375);
  ASSERT_EQ(s.sqrt_information.rows(), 24);
  ASSERT_EQ(s.sqrt_information.cols(), 24);
  EXPECT_EQ(s.sqrt_information(0, 0), 10.0);
  EXPECT_EQ(s.sqrt_information(23, 23), 33.0);
  EXPECT_EQ(s.sqrt_information(2, 3), 0.25);
  EXPECT_EQ(s.sqrt_information(3, 2), 0.0);
  EXPECT_EQ(s.sqrt_information_offset.size(), 24);
  EXPECT_EQ(s.sqrt_information_offset(3), -0.25);
  EXPECT_EQ(s.null_directions_dropped, 1);
  ASSERT_EQ(s.end_pose_sqrt_information.rows(), 6);
  EXPECT_EQ(s.end_pose_sqrt_information(0, 5), 0.5);
  EXPECT_EQ(s.end_pose_sqrt_information(5, 5), 4.0);
  ASSERT_EQ(s.handoff.mean.size(), 5);
  EXPECT_EQ(s.handoff.mean(4), 1.0);
  EXPECT_EQ(s.handoff.sqrt_covariance(2, 2), 0.5);
  EXPECT_EQ(s.handoff.rotation_reference(1, 0), 0.8);
  EXPECT_EQ(s.handoff.entry_ids, (std::vector<long>{101, 205}));
  EXPECT_EQ(s.handoff.entry_kinds, (std::vector<uint8_t>{0, 1}));
  EXPECT_EQ(s.handoff.rng_state, "5489 17");
  EXPECT_EQ(s.run_counters.frames_tracked, 143);
  EXPECT_EQ(s.run_counters.max_state_dim, 58);
  EXPECT_EQ(s.appearance.feature_ids, std::vector<long>{101});
  ASSERT_EQ(s.appearance.descriptors.size(), 32u);
  EXPECT_EQ(s.appearance.descriptors[31], 217);
  EXPECT_EQ(s.appearance.descriptor_bytes, 32);
  EXPECT_TRUE(s.frame_observations.empty());  // format 4 has none
  EXPECT_FALSE(s.front_end.present);
}

TEST(SubmapFormatFixtures, Version5IsRead) {
  const Submap s = read_submap(fixture_path(5));
  EXPECT_EQ(s.id, 7);
  EXPECT_EQ(s.features[1].position_base, Eigen::Vector3d(-1.5, 0.25, 6.5));
  EXPECT_EQ(s.appearance.descriptors[31], 217);
  ASSERT_EQ(s.frame_observations.size(), 3u);
  ASSERT_EQ(s.frame_observations[0].size(), 2u);
  EXPECT_EQ(s.frame_observations[0][1].id, 205);
  EXPECT_EQ(s.frame_observations[0][1].pixel, Eigen::Vector2d(100.0, 50.75));
  EXPECT_TRUE(s.frame_observations[1].empty());
  EXPECT_EQ(s.frame_observations[2][0].pixel, Eigen::Vector2d(101.5, 51.0));
  EXPECT_TRUE(s.front_end.present);
  EXPECT_EQ(s.front_end.next_feature_id, 206);
  ASSERT_EQ(s.front_end.patches.size(), 1u);
  EXPECT_EQ(s.front_end.patches[0].pixels, (std::vector<uint8_t>{10, 20, 30, 40}));
  EXPECT_EQ(s.front_end.patches[0].origin_px, Eigen::Vector2i(90, 40));
  EXPECT_EQ(s.front_end.patches[0].T_F_C0.translation(), Eigen::Vector3d(0.5, 0.0, -0.25));
  EXPECT_EQ(s.front_end.descriptors[31], 93);
}

// The record the fixture of today's version holds is what fixture_record() builds today, bit for bit.
TEST(SubmapFormatFixtures, TodaysFixtureIsWhatTodaysWriterWrites) {
  std::ifstream in(fixture_path(Submap::kFormatVersion), std::ios::binary);
  ASSERT_TRUE(in) << "no fixture of format " << Submap::kFormatVersion << " in tests/data";
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(bytes, serialize_submap(fixture_record_v5()));
}

}  // namespace
}  // namespace srslam
