// The on-disk dataset: write then read is lossless to the printed precision, and every kind of
// damage is reported as an InputError naming the file and the line.
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/error.hpp"
#include "tests/support/test_support.hpp"
#include "common/text_table.hpp"
#include "datasets/dataset.hpp"
#include "datasets/synthetic_world.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;


std::vector<std::string> read_lines(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

void write_lines(const fs::path& path, const std::vector<std::string>& lines) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  for (const std::string& line : lines) out << line << '\n';
}

void overwrite_file(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

std::vector<std::string> fields_of(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> fields;
  std::string f;
  while (in >> f) fields.push_back(f);
  return fields;
}

std::string join(const std::vector<std::string>& fields) {
  std::string out;
  for (const std::string& f : fields) out += (out.empty() ? "" : " ") + f;
  return out;
}

class DatasetIo : public TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    root_ = dir_;
    SyntheticOptions o;
    o.frames = 12;
    o.seed = 7;
    o.known_point_count = 4;
    original_ = simulate_scenario("grid", o);
    ASSERT_EQ(original_.groundtruth.size(), 12u);
    ASSERT_GT(original_.observations.size(), 20u);
    ASSERT_GT(original_.landmarks.size(), 10u);
    clean_ = (root_ / "clean").string();
    write_dataset(clean_, original_);
  }
  // A fresh copy of the clean dataset, to damage one file of.
  fs::path copy(const std::string& name) const {
    const fs::path dir = root_ / name;
    fs::copy(clean_, dir, fs::copy_options::recursive);
    return dir;
  }

  // Replaces line `number` (1-based) of `file` in a copy, reads it, and returns the error.
  std::string error_after_editing(const std::string& file, long number,
                                  const std::function<std::string(const std::string&)>& edit) {
    const fs::path dir = copy("edit_" + file + "_" + std::to_string(++copies_));
    std::vector<std::string> lines = read_lines(dir / file);
    EXPECT_LE(number, static_cast<long>(lines.size()));
    if (number > static_cast<long>(lines.size())) return "<no such line>";
    lines[static_cast<size_t>(number - 1)] = edit(lines[static_cast<size_t>(number - 1)]);
    write_lines(dir / file, lines);
    return input_error_of([&] { read_dataset(dir.string()); });
  }

  // Changes field `index` of an observation line.
  std::string error_with_observation_field(long number, size_t index, const std::string& value) {
    return error_after_editing("observations.txt", number, [&](const std::string& line) {
      std::vector<std::string> f = fields_of(line);
      EXPECT_EQ(f.size(), 5u) << line;
      if (index < f.size()) f[index] = value;
      return join(f);
    });
  }

  fs::path root_;
  std::string clean_;
  Dataset original_;
  int copies_ = 0;
};

TEST_F(DatasetIo, WriteThenReadRoundTrips) {
  const Dataset d = read_dataset(clean_);

  const CameraIntrinsics& a = original_.calibration;
  const CameraIntrinsics& b = d.calibration;
  EXPECT_EQ(b.fx, a.fx);
  EXPECT_EQ(b.fy, a.fy);
  EXPECT_EQ(b.cx, a.cx);
  EXPECT_EQ(b.cy, a.cy);
  EXPECT_EQ(b.k1, a.k1);
  EXPECT_EQ(b.k2, a.k2);
  EXPECT_EQ(b.p1, a.p1);
  EXPECT_EQ(b.p2, a.p2);
  EXPECT_EQ(b.k3, a.k3);
  EXPECT_EQ(b.width, a.width);
  EXPECT_EQ(b.height, a.height);
  EXPECT_EQ(b.fps, a.fps);

  ASSERT_EQ(d.groundtruth.size(), original_.groundtruth.size());
  for (size_t i = 0; i < d.groundtruth.size(); ++i) {
    const StampedPose& p = d.groundtruth[i];
    const StampedPose& q = original_.groundtruth[i];
    EXPECT_NEAR(p.timestamp_s, q.timestamp_s, 1e-9) << "frame " << i;  // written with %.9f
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(p.position[k], q.position[k], 1e-15) << "frame " << i;
    EXPECT_NEAR(p.orientation.x(), q.orientation.x(), 1e-15) << "frame " << i;
    EXPECT_NEAR(p.orientation.y(), q.orientation.y(), 1e-15) << "frame " << i;
    EXPECT_NEAR(p.orientation.z(), q.orientation.z(), 1e-15) << "frame " << i;
    EXPECT_NEAR(p.orientation.w(), q.orientation.w(), 1e-15) << "frame " << i;
  }

  ASSERT_EQ(d.observations.size(), original_.observations.size());
  for (size_t i = 0; i < d.observations.size(); ++i) {
    const Observation& o = d.observations[i];
    const Observation& e = original_.observations[i];
    EXPECT_EQ(o.frame, e.frame) << "observation " << i;
    EXPECT_EQ(o.landmark_id, e.landmark_id) << "observation " << i;
    EXPECT_NEAR(o.uv.x(), e.uv.x(), 1e-6) << "observation " << i;  // written with %.6f
    EXPECT_NEAR(o.uv.y(), e.uv.y(), 1e-6) << "observation " << i;
  }

  const auto expect_same_points = [](const std::vector<Landmark>& got, const std::vector<Landmark>& want) {
    ASSERT_EQ(got.size(), want.size());
    for (size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].id, want[i].id);
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(got[i].position[k], want[i].position[k], 1e-15) << "point " << i;
    }
  };
  expect_same_points(d.landmarks, original_.landmarks);
  ASSERT_FALSE(original_.known_points.empty());
  expect_same_points(d.known_points, original_.known_points);

  // observations_of_frame partitions the sorted observations by frame.
  size_t total = 0;
  for (long f = 0; f < static_cast<long>(d.groundtruth.size()); ++f) {
    const auto [begin, end] = d.observations_of_frame(f);
    for (size_t i = begin; i < end; ++i) EXPECT_EQ(d.observations[i].frame, f);
    total += end - begin;
  }
  EXPECT_EQ(total, d.observations.size());
}

// Found by fuzz_dataset: a pixel the reader accepts (any finite value) overflowed the writer's
// line buffer, and the truncated observations.txt did not read back.
TEST_F(DatasetIo, ExtremeFinitePixelsReadBack) {
  Dataset d = original_;
  d.observations.front().uv = Eigen::Vector2d(-1.7976931348623157e308, 2e152);
  const std::string dir = (root_ / "extreme").string();
  write_dataset(dir, d);
  const Dataset back = read_dataset(dir);
  ASSERT_EQ(back.observations.size(), d.observations.size());
  EXPECT_EQ(back.observations.front().uv, d.observations.front().uv);  // %.6f is exact for these
}

TEST_F(DatasetIo, ObservationNanNamesFileAndLine) {
  const std::string e = error_with_observation_field(5, 3, "nan");
  EXPECT_NE(e.find("observations.txt:5"), std::string::npos) << e;
  EXPECT_NE(e.find("nan"), std::string::npos) << e;
}

TEST_F(DatasetIo, ObservationNonNumberNamesFileAndLine) {
  const std::string e = error_with_observation_field(7, 2, "abc");
  EXPECT_NE(e.find("observations.txt:7"), std::string::npos) << e;
  EXPECT_NE(e.find("'abc'"), std::string::npos) << e;
}

TEST_F(DatasetIo, ObservationFrameBeyondLastFrame) {
  const std::string frames = std::to_string(original_.groundtruth.size());
  const std::string e = error_with_observation_field(4, 0, frames);
  EXPECT_NE(e.find("observations.txt:4"), std::string::npos) << e;
  EXPECT_NE(e.find("frame index"), std::string::npos) << e;
}

TEST_F(DatasetIo, ObservationNegativeLandmarkId) {
  const std::string e = error_with_observation_field(6, 2, "-3");
  EXPECT_NE(e.find("observations.txt:6"), std::string::npos) << e;
  EXPECT_NE(e.find("landmark id"), std::string::npos) << e;
}

TEST_F(DatasetIo, ObservationTimestampNotMatchingFrame) {
  const std::string e = error_with_observation_field(3, 1, "99.5");
  EXPECT_NE(e.find("observations.txt:3"), std::string::npos) << e;
  EXPECT_NE(e.find("timestamp"), std::string::npos) << e;
}

TEST_F(DatasetIo, ObservationWrongFieldCount) {
  const std::string e = error_after_editing("observations.txt", 8, [](const std::string& line) {
    std::vector<std::string> f = fields_of(line);
    f.pop_back();
    return join(f);
  });
  EXPECT_NE(e.find("observations.txt:8"), std::string::npos) << e;
  EXPECT_NE(e.find("5 fields"), std::string::npos) << e;
}

TEST_F(DatasetIo, ObservationFramesOutOfOrder) {
  const fs::path dir = copy("unsorted");
  std::vector<std::string> lines = read_lines(dir / "observations.txt");
  // Insert a copy of the first frame-0 observation just before the first one of frame 2.
  size_t first_obs = 0, first_of_frame2 = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].empty() || lines[i][0] == '#') continue;
    const long frame = std::stol(fields_of(lines[i])[0]);
    if (first_obs == 0 && frame == 0) first_obs = i;
    if (frame == 2) {
      first_of_frame2 = i;
      break;
    }
  }
  ASSERT_GT(first_obs, 0u);
  ASSERT_GT(first_of_frame2, first_obs);
  lines.insert(lines.begin() + static_cast<long>(first_of_frame2), lines[first_obs]);
  write_lines(dir / "observations.txt", lines);
  const std::string e = input_error_of([&] { read_dataset(dir.string()); });
  const std::string line = std::to_string(first_of_frame2 + 1);
  EXPECT_NE(e.find("observations.txt:" + line + ":"), std::string::npos) << e << " (expected line " << line << ")";
  EXPECT_NE(e.find("sorted"), std::string::npos) << e;
}

TEST_F(DatasetIo, GroundtruthWithoutPoses) {
  const fs::path dir = copy("no_poses");
  overwrite_file(dir / "groundtruth.txt", "# timestamp tx ty tz qx qy qz qw\n\n");
  const std::string e = input_error_of([&] { read_dataset(dir.string()); });
  EXPECT_NE(e.find("groundtruth.txt"), std::string::npos) << e;
  EXPECT_NE(e.find("no poses"), std::string::npos) << e;
}

TEST_F(DatasetIo, GroundtruthLineWithSevenFields) {
  const std::string e = error_after_editing("groundtruth.txt", 3, [](const std::string& line) {
    std::vector<std::string> f = fields_of(line);
    f.pop_back();
    return join(f);
  });
  EXPECT_NE(e.find("groundtruth.txt:3"), std::string::npos) << e;
  EXPECT_NE(e.find("got 7"), std::string::npos) << e;
}

TEST_F(DatasetIo, GroundtruthQuaternionNotUnit) {
  const std::string e = error_after_editing("groundtruth.txt", 4, [](const std::string& line) {
    std::vector<std::string> f = fields_of(line);
    f[7] = "2";
    return join(f);
  });
  EXPECT_NE(e.find("groundtruth.txt:4"), std::string::npos) << e;
  EXPECT_NE(e.find("quaternion"), std::string::npos) << e;
}

TEST_F(DatasetIo, LandmarksDuplicateId) {
  const fs::path dir = copy("duplicate_landmark");
  std::vector<std::string> lines = read_lines(dir / "landmarks.txt");
  ASSERT_GT(lines.size(), 6u);
  std::vector<std::string> f = fields_of(lines[5]);
  f[0] = fields_of(lines[1])[0];  // line 6 takes the id of line 2
  lines[5] = join(f);
  write_lines(dir / "landmarks.txt", lines);
  const std::string e = input_error_of([&] { read_dataset(dir.string()); });
  EXPECT_NE(e.find("landmarks.txt:6"), std::string::npos) << e;
  EXPECT_NE(e.find("twice"), std::string::npos) << e;
}

TEST_F(DatasetIo, MissingObservationsFile) {
  const fs::path dir = copy("no_observations");
  fs::remove(dir / "observations.txt");
  const std::string e = input_error_of([&] { read_dataset(dir.string()); });
  EXPECT_NE(e.find((dir / "observations.txt").string()), std::string::npos) << e;
}

TEST_F(DatasetIo, MissingCalibration) {
  const fs::path dir = copy("no_calib");
  fs::remove(dir / "calib.yaml");
  const std::string e = input_error_of([&] { read_dataset(dir.string()); });
  EXPECT_NE(e.find((dir / "calib.yaml").string()), std::string::npos) << e;
}

TEST_F(DatasetIo, MissingFolder) {
  const std::string dir = (root_ / "does_not_exist").string();
  const std::string e = input_error_of([&] { read_dataset(dir); });
  EXPECT_NE(e.find(dir), std::string::npos) << e;
}

TEST_F(DatasetIo, ForEachDataLineSkipsCommentsBlanksAndCrlf) {
  const fs::path path = root_ / "table.txt";
  overwrite_file(path,
             "# header comment\r\n"
             "\r\n"
             "   \t \r\n"
             "1 2.5 -3e2\r\n"
             "  4\t5 # trailing comment\r\n"
             "# 99 99\n"
             "\n"
             "6");  // no final newline
  std::vector<std::vector<double>> rows;
  std::vector<long> numbers;
  for_each_data_line(path.string(), [&](const std::vector<double>& v, long line) {
    rows.push_back(v);
    numbers.push_back(line);
  });
  EXPECT_EQ(numbers, (std::vector<long>{4, 5, 8}));
  EXPECT_EQ(rows, (std::vector<std::vector<double>>{{1, 2.5, -300}, {4, 5}, {6}}));
}

TEST_F(DatasetIo, ForEachDataLineReportsBadTokenWithCrlf) {
  const fs::path path = root_ / "bad.txt";
  overwrite_file(path, "# c\r\n1 2\r\n\r\n3 inf\r\n");
  const std::string e = input_error_of([&] { for_each_data_line(path.string(), [](const std::vector<double>&, long) {}); });
  EXPECT_NE(e.find(path.string() + ":4"), std::string::npos) << e;
  EXPECT_NE(e.find("'inf'"), std::string::npos) << e;
  const std::string missing = (root_ / "none.txt").string();
  const std::string m = input_error_of([&] { for_each_data_line(missing, [](const std::vector<double>&, long) {}); });
  EXPECT_NE(m.find(missing), std::string::npos) << m;
}

}  // namespace
}  // namespace srslam
