#include "common/submap_io.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "common/atomic_file.hpp"
#include "common/error.hpp"

namespace srslam {
namespace {

// Ids, frame numbers and counts are `long` in the record and i64 on disk; on the LP64
// platforms we build for the two are the same width, so no value can be lost either way.
static_assert(sizeof(long) == 8, "submap files store long as 64 bits");
static_assert(std::numeric_limits<double>::is_iec559, "doubles are stored as IEEE-754 bits");

constexpr char kMagic[8] = {'S', 'R', 'S', 'L', 'A', 'M', 'S', 'M'};
constexpr size_t kHeaderBytes = sizeof(kMagic) + 4 + 8;  // magic, version, payload length
constexpr size_t kChecksumBytes = 4;

constexpr std::array<uint32_t, 256> make_crc_table() {
  std::array<uint32_t, 256> table{};
  for (uint32_t n = 0; n < 256; ++n) {
    uint32_t c = n;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    table[n] = c;
  }
  return table;
}
constexpr std::array<uint32_t, 256> kCrcTable = make_crc_table();

// Appends fields byte by byte with shifts, so the file is little-endian whatever the host is.
class Writer {
 public:
  void u8(uint8_t v) { out_.push_back(static_cast<char>(v)); }
  void u32(uint32_t v) {
    for (int i = 0; i < 4; ++i) u8(static_cast<uint8_t>(v >> (8 * i)));
  }
  void u64(uint64_t v) {
    for (int i = 0; i < 8; ++i) u8(static_cast<uint8_t>(v >> (8 * i)));
  }
  void i64(int64_t v) { u64(static_cast<uint64_t>(v)); }
  void f64(double v) {
    uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);  // the bits themselves; no conversion may touch a NaN
    u64(bits);
  }
  void f64s(const double* v, size_t n) {
    for (size_t i = 0; i < n; ++i) f64(v[i]);
  }
  void count(size_t n) { u64(n); }
  void bytes(const void* data, size_t n) {
    if (n > 0) out_.append(static_cast<const char*>(data), n);  // empty vectors may give null
  }
  template <typename Derived>
  void matrix(const Eigen::PlainObjectBase<Derived>& m) {
    u64(static_cast<uint64_t>(m.rows()));
    u64(static_cast<uint64_t>(m.cols()));
    f64s(m.data(), static_cast<size_t>(m.size()));  // Eigen's default storage is column-major
  }
  void pose(const SE3& T) {
    f64s(T.rotation().matrix().data(), 9);
    f64s(T.translation().data(), 3);
  }

  std::string& out() { return out_; }

 private:
  std::string out_;
};

// Reads the payload back. Every size is checked against the bytes that remain before
// anything is allocated, so a damaged count can cost an error message but never memory.
class Reader {
 public:
  Reader(const std::string& bytes, size_t begin, size_t end, const std::string& source)
      : bytes_(bytes), pos_(begin), end_(end), source_(source) {}

  [[noreturn]] void fail(const std::string& field, const std::string& problem) const {
    throw InputError(source_ + ": corrupt payload: " + field + ": " + problem);
  }

  uint8_t u8(const char* field) {
    need(field, 1);
    return static_cast<uint8_t>(bytes_[pos_++]);
  }
  uint64_t u64(const char* field) {
    need(field, 8);
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= uint64_t{static_cast<uint8_t>(bytes_[pos_++])} << (8 * i);
    return v;
  }
  long i64(const char* field) { return static_cast<long>(u64(field)); }
  bool boolean(const char* field) {
    const uint8_t v = u8(field);
    if (v > 1) fail(field, "flag byte " + std::to_string(v) + " is neither 0 nor 1");
    return v == 1;
  }
  void f64s(const char* field, double* out, size_t n) {
    need(field, n * 8);  // callers have bounded n, so this cannot overflow
    for (size_t i = 0; i < n; ++i) {
      const uint64_t bits = u64(field);
      std::memcpy(out + i, &bits, sizeof bits);
    }
  }
  // A sequence length, refused unless that many elements of `element_bytes` can still follow.
  size_t count(const char* field, size_t element_bytes) {
    const uint64_t n = u64(field);
    if (n > left() / element_bytes)
      fail(field, "count " + std::to_string(n) + " of " + std::to_string(element_bytes) +
                      "-byte elements exceeds the " + std::to_string(left()) + " bytes left");
    return static_cast<size_t>(n);
  }
  void bytes(const char* field, void* out, size_t n) {
    need(field, n);
    if (n == 0) return;  // `out` may be null for an empty vector, which memcpy must not see
    std::memcpy(out, bytes_.data() + pos_, n);
    pos_ += n;
  }
  void matrix(const char* field, Eigen::MatrixXd& m) {
    const auto [rows, cols] = dimensions(field);
    m.resize(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
    f64s(field, m.data(), rows * cols);
  }
  void vector(const char* field, Eigen::VectorXd& v) {
    const auto [rows, cols] = dimensions(field);
    if (cols != 1) fail(field, "a vector with " + std::to_string(cols) + " columns");
    v.resize(static_cast<Eigen::Index>(rows));
    f64s(field, v.data(), rows);
  }
  void matrix3(const char* field, Eigen::Matrix3d& m) {
    const auto [rows, cols] = dimensions(field);
    if (rows != 3 || cols != 3)
      fail(field, "expected 3x3, found " + std::to_string(rows) + "x" + std::to_string(cols));
    f64s(field, m.data(), 9);
  }
  SE3 pose(const char* field) {
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    f64s(field, R.data(), 9);
    f64s(field, t.data(), 3);
    return SE3(SO3(R), t);  // this constructor stores R as given: no re-projection
  }

  size_t left() const { return end_ - pos_; }

 private:
  void need(const char* field, size_t n) const {
    if (n > left())
      fail(field,
           "needs " + std::to_string(n) + " more bytes, " + std::to_string(left()) + " left");
  }
  // rows × cols doubles must fit in what is left; dividing instead of multiplying keeps a
  // pair of huge dimensions from overflowing into a small product.
  std::pair<size_t, size_t> dimensions(const char* field) {
    const uint64_t rows = u64(field), cols = u64(field);
    const uint64_t room = left() / 8;
    if (rows > room || cols > room || (rows != 0 && cols > room / rows))
      fail(field, std::to_string(rows) + "x" + std::to_string(cols) + " doubles exceed the " +
                      std::to_string(left()) + " bytes left");
    return {static_cast<size_t>(rows), static_cast<size_t>(cols)};
  }

  const std::string& bytes_;
  size_t pos_, end_;
  const std::string& source_;
};

uint32_t read_u32(const std::string& bytes, size_t at) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= uint32_t{static_cast<uint8_t>(bytes[at + i])} << (8 * i);
  return v;
}
uint64_t read_u64(const std::string& bytes, size_t at) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= uint64_t{static_cast<uint8_t>(bytes[at + i])} << (8 * i);
  return v;
}

void write_payload(Writer& w, const Submap& s) {
  w.i64(s.id);
  w.i64(s.previous_id);
  w.u8(s.closed_by_lost_track ? 1 : 0);
  w.i64(s.first_frame);
  w.i64(s.last_frame);
  w.count(s.frame_timestamps_s.size());
  w.f64s(s.frame_timestamps_s.data(), s.frame_timestamps_s.size());
  w.count(s.frame_poses_base.size());
  for (const SE3& T : s.frame_poses_base) w.pose(T);
  w.pose(s.end_pose_base);

  w.count(s.features.size());
  for (const SubmapFeature& f : s.features) {
    w.i64(f.id);
    w.f64s(f.position_base.data(), 3);
    w.u8(f.inherited ? 1 : 0);
  }
  w.u8(s.exports_end_velocity ? 1 : 0);
  w.f64s(s.end_velocity.data(), 6);
  w.u8(s.exports_start_velocity ? 1 : 0);
  w.f64s(s.start_velocity.data(), 6);
  w.matrix(s.sqrt_information);
  w.matrix(s.sqrt_information_offset);
  w.i64(s.null_directions_dropped);
  w.matrix(s.end_pose_sqrt_information);

  const SubmapHandoff& h = s.handoff;
  w.matrix(h.mean);
  w.matrix(h.sqrt_covariance);
  w.matrix(h.rotation_reference);
  w.count(h.entry_ids.size());
  for (long id : h.entry_ids) w.i64(id);
  w.count(h.entry_kinds.size());
  w.bytes(h.entry_kinds.data(), h.entry_kinds.size());
  w.count(h.rng_state.size());
  w.bytes(h.rng_state.data(), h.rng_state.size());

  const SubmapRunCounters& c = s.run_counters;
  for (long v : {c.frames_tracked, c.numerical_recoveries, c.max_state_dim, c.handoff_failures,
                 c.null_directions_dropped})
    w.i64(v);

  const SubmapAppearance& a = s.appearance;
  w.count(a.feature_ids.size());
  for (long id : a.feature_ids) w.i64(id);
  w.count(a.descriptors.size());
  w.bytes(a.descriptors.data(), a.descriptors.size());
  w.i64(a.descriptor_bytes);

  w.count(s.frame_observations.size());
  for (const std::vector<SubmapObservation>& frame : s.frame_observations) {
    w.count(frame.size());
    for (const SubmapObservation& o : frame) {
      w.i64(o.id);
      w.f64s(o.pixel.data(), 2);
    }
  }

  const SubmapFrontEndState& fe = s.front_end;
  w.u8(fe.present ? 1 : 0);
  w.i64(fe.next_feature_id);
  w.count(fe.patches.size());
  for (const SubmapPatch& p : fe.patches) {
    w.i64(p.id);
    w.i64(p.size_px);
    w.count(p.pixels.size());
    w.bytes(p.pixels.data(), p.pixels.size());
    w.f64s(p.feature_px.data(), 2);
    w.i64(p.origin_px.x());
    w.i64(p.origin_px.y());
    w.pose(p.T_F_C0);
  }
  w.count(fe.descriptor_ids.size());
  for (long id : fe.descriptor_ids) w.i64(id);
  w.count(fe.descriptors.size());
  w.bytes(fe.descriptors.data(), fe.descriptors.size());
}

constexpr size_t kPoseBytes = 12 * 8;
constexpr size_t kFeatureBytes = 8 + 3 * 8 + 1;
constexpr size_t kObservationBytes = 8 + 2 * 8;
constexpr size_t kPatchMinBytes = 8 + 8 + 8 + 2 * 8 + 2 * 8 + kPoseBytes;
constexpr uint32_t kOldestReadableVersion = 4;

Submap read_payload(Reader& r, uint32_t version) {
  Submap s;
  s.id = r.i64("id");
  s.previous_id = r.i64("previous_id");
  s.closed_by_lost_track = r.boolean("closed_by_lost_track");
  s.first_frame = r.i64("first_frame");
  s.last_frame = r.i64("last_frame");
  s.frame_timestamps_s.resize(r.count("frame_timestamps_s", 8));
  r.f64s("frame_timestamps_s", s.frame_timestamps_s.data(), s.frame_timestamps_s.size());
  const size_t poses = r.count("frame_poses_base", kPoseBytes);
  s.frame_poses_base.reserve(poses);
  for (size_t i = 0; i < poses; ++i) s.frame_poses_base.push_back(r.pose("frame_poses_base"));
  s.end_pose_base = r.pose("end_pose_base");

  s.features.resize(r.count("features", kFeatureBytes));
  for (SubmapFeature& f : s.features) {
    f.id = r.i64("features");
    r.f64s("features", f.position_base.data(), 3);
    f.inherited = r.boolean("features.inherited");
  }
  s.exports_end_velocity = r.boolean("exports_end_velocity");
  r.f64s("end_velocity", s.end_velocity.data(), 6);
  s.exports_start_velocity = r.boolean("exports_start_velocity");
  r.f64s("start_velocity", s.start_velocity.data(), 6);
  r.matrix("sqrt_information", s.sqrt_information);
  r.vector("sqrt_information_offset", s.sqrt_information_offset);
  s.null_directions_dropped = r.i64("null_directions_dropped");
  r.matrix("end_pose_sqrt_information", s.end_pose_sqrt_information);

  SubmapHandoff& h = s.handoff;
  r.vector("handoff.mean", h.mean);
  r.matrix("handoff.sqrt_covariance", h.sqrt_covariance);
  r.matrix3("handoff.rotation_reference", h.rotation_reference);
  h.entry_ids.resize(r.count("handoff.entry_ids", 8));
  for (long& id : h.entry_ids) id = r.i64("handoff.entry_ids");
  h.entry_kinds.resize(r.count("handoff.entry_kinds", 1));
  r.bytes("handoff.entry_kinds", h.entry_kinds.data(), h.entry_kinds.size());
  h.rng_state.resize(r.count("handoff.rng_state", 1));
  r.bytes("handoff.rng_state", h.rng_state.data(), h.rng_state.size());

  SubmapRunCounters& c = s.run_counters;
  c.frames_tracked = r.i64("run_counters.frames_tracked");
  c.numerical_recoveries = r.i64("run_counters.numerical_recoveries");
  c.max_state_dim = r.i64("run_counters.max_state_dim");
  c.handoff_failures = r.i64("run_counters.handoff_failures");
  c.null_directions_dropped = r.i64("run_counters.null_directions_dropped");

  SubmapAppearance& a = s.appearance;
  a.feature_ids.resize(r.count("appearance.feature_ids", 8));
  for (long& id : a.feature_ids) id = r.i64("appearance.feature_ids");
  a.descriptors.resize(r.count("appearance.descriptors", 1));
  r.bytes("appearance.descriptors", a.descriptors.data(), a.descriptors.size());
  const long descriptor_bytes = r.i64("appearance.descriptor_bytes");
  if (descriptor_bytes < std::numeric_limits<int>::min() ||
      descriptor_bytes > std::numeric_limits<int>::max())
    r.fail("appearance.descriptor_bytes", std::to_string(descriptor_bytes) + " is out of range");
  a.descriptor_bytes = static_cast<int>(descriptor_bytes);

  if (version >= 5) {
    s.frame_observations.resize(r.count("frame_observations", 8));
    for (std::vector<SubmapObservation>& frame : s.frame_observations) {
      frame.resize(r.count("frame_observations", kObservationBytes));
      for (SubmapObservation& o : frame) {
        o.id = r.i64("frame_observations");
        r.f64s("frame_observations", o.pixel.data(), 2);
      }
    }
    SubmapFrontEndState& fe = s.front_end;
    fe.present = r.boolean("front_end.present");
    fe.next_feature_id = r.i64("front_end.next_feature_id");
    fe.patches.resize(r.count("front_end.patches", kPatchMinBytes));
    for (SubmapPatch& p : fe.patches) {
      p.id = r.i64("front_end.patches");
      const long size = r.i64("front_end.patches.size_px");
      if (size < 0 || size > 1024) r.fail("front_end.patches.size_px", std::to_string(size) + " is out of range");
      p.size_px = static_cast<int>(size);
      p.pixels.resize(r.count("front_end.patches.pixels", 1));
      if (p.pixels.size() != static_cast<size_t>(size * size))
        r.fail("front_end.patches.pixels", std::to_string(p.pixels.size()) + " bytes for a " + std::to_string(size) +
                                               "-pixel square");
      r.bytes("front_end.patches.pixels", p.pixels.data(), p.pixels.size());
      r.f64s("front_end.patches.feature_px", p.feature_px.data(), 2);
      const long ox = r.i64("front_end.patches.origin_px"), oy = r.i64("front_end.patches.origin_px");
      if (ox < std::numeric_limits<int>::min() || ox > std::numeric_limits<int>::max() ||
          oy < std::numeric_limits<int>::min() || oy > std::numeric_limits<int>::max())
        r.fail("front_end.patches.origin_px", "out of range");
      p.origin_px = Eigen::Vector2i(static_cast<int>(ox), static_cast<int>(oy));
      p.T_F_C0 = r.pose("front_end.patches.T_F_C0");
    }
    fe.descriptor_ids.resize(r.count("front_end.descriptor_ids", 8));
    for (long& id : fe.descriptor_ids) id = r.i64("front_end.descriptor_ids");
    fe.descriptors.resize(r.count("front_end.descriptors", 1));
    r.bytes("front_end.descriptors", fe.descriptors.data(), fe.descriptors.size());
  }

  if (r.left() != 0)
    r.fail("end", std::to_string(r.left()) + " unexpected bytes after the last field");
  return s;
}

}  // namespace

uint32_t crc32_ieee(const char* data, size_t size) {
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < size; ++i)
    c = kCrcTable[(c ^ static_cast<uint8_t>(data[i])) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::string serialize_submap(const Submap& submap) {
  Writer w;
  w.bytes(kMagic, sizeof kMagic);
  w.u32(Submap::kFormatVersion);
  w.u64(0);  // payload length, patched below once known
  write_payload(w, submap);
  std::string& out = w.out();
  const uint64_t payload = out.size() - kHeaderBytes;
  for (int i = 0; i < 8; ++i)
    out[kHeaderBytes - 8 + i] = static_cast<char>(static_cast<uint8_t>(payload >> (8 * i)));
  w.u32(crc32_ieee(out.data() + kHeaderBytes, payload));
  return std::move(out);
}

Submap deserialize_submap(const std::string& bytes, const std::string& source_name) {
  const auto fail = [&](const std::string& problem) {
    throw InputError(source_name + ": " + problem);
  };
  const size_t size = bytes.size();
  // The header is checked field by field so that a short file still gets the most specific
  // complaint: a foreign file is "wrong magic" however short it is.
  const size_t magic_seen = std::min(size, sizeof kMagic);
  if (std::memcmp(bytes.data(), kMagic, magic_seen) != 0) fail("not a submap file (wrong magic)");
  if (size == 0) fail("truncated (empty file)");
  if (size < sizeof kMagic + 4)
    fail("truncated (" + std::to_string(size) + " bytes, shorter than the header)");
  const uint32_t version = read_u32(bytes, sizeof kMagic);
  if (version < kOldestReadableVersion || version > Submap::kFormatVersion)
    fail("unsupported format version " + std::to_string(version) + " (this build reads versions " +
         std::to_string(kOldestReadableVersion) + " to " + std::to_string(Submap::kFormatVersion) + ")");
  if (size < kHeaderBytes + kChecksumBytes)
    fail("truncated (" + std::to_string(size) + " bytes, shorter than header and checksum)");
  const uint64_t announced = read_u64(bytes, kHeaderBytes - 8);
  const size_t present = size - kHeaderBytes - kChecksumBytes;
  if (announced > present)
    fail("truncated (header announces a " + std::to_string(announced) + "-byte payload, " +
         std::to_string(present) + " bytes present)");
  if (announced < present)
    fail("length mismatch (header announces a " + std::to_string(announced) + "-byte payload, " +
         std::to_string(present) + " bytes present)");
  if (crc32_ieee(bytes.data() + kHeaderBytes, present) != read_u32(bytes, kHeaderBytes + present))
    fail("checksum mismatch (file is corrupt)");
  // Past the checksum a bad field means a writer bug or a deliberate edit, not a disk
  // accident; it is still reported, never trusted.
  Reader reader(bytes, kHeaderBytes, kHeaderBytes + present, source_name);
  return read_payload(reader, version);
}

void write_submap(const std::string& path, const Submap& submap) {
  write_file_atomically(path, serialize_submap(submap));
}

Submap read_submap(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(path + ": is a folder, not a submap file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open: " + std::strerror(errno));
  in.seekg(0, std::ios::end);
  const std::streamoff length = in.tellg();
  in.seekg(0, std::ios::beg);
  if (!in || length < 0) throw InputError(path + ": cannot read (not a regular file?)");
  std::string bytes(static_cast<size_t>(length), '\0');  // sized by the file, not by its content
  if (!in.read(bytes.data(), length)) throw InputError(path + ": read failed");
  return deserialize_submap(bytes, path);
}

std::string submap_file_name(long id) {
  if (id < 0) throw std::invalid_argument("submap_file_name: negative id " + std::to_string(id));
  char name[40];
  std::snprintf(name, sizeof name, "submap_%06ld.bin", id);
  return name;
}

std::vector<std::string> list_submap_files(const std::string& dir) {
  namespace fs = std::filesystem;
  const std::string prefix = "submap_", suffix = ".bin";
  // Only names submap_file_name could have produced: at least six digits, and no leading zero
  // beyond the padding. Then a longer number is a larger id and equal lengths sort as text.
  const auto digits_of = [&](const std::string& name) -> std::string {
    if (name.size() < prefix.size() + 6 + suffix.size()) return "";
    if (name.compare(0, prefix.size(), prefix) != 0) return "";
    if (name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) return "";
    const std::string digits =
        name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
    if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
      return "";
    if (digits.size() > 6 && digits[0] == '0') return "";
    return digits;
  };

  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) throw InputError(dir + ": cannot list submaps: " + ec.message());
  std::vector<std::pair<std::string, std::string>> found;  // (digits, path)
  for (; it != fs::directory_iterator(); it.increment(ec)) {
    if (ec) throw InputError(dir + ": cannot list submaps: " + ec.message());
    std::error_code type_ec;
    if (!it->is_regular_file(type_ec)) continue;
    std::string digits = digits_of(it->path().filename().string());
    if (!digits.empty()) found.emplace_back(std::move(digits), it->path().string());
  }
  if (ec) throw InputError(dir + ": cannot list submaps: " + ec.message());
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) {
    if (a.first.size() != b.first.size()) return a.first.size() < b.first.size();
    return a.first < b.first;
  });
  std::vector<std::string> paths;
  paths.reserve(found.size());
  for (auto& entry : found) paths.push_back(std::move(entry.second));
  return paths;
}

}  // namespace srslam
