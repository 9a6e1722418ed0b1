// The catalogue of bad input, each case run through the srslam
// executable as a user would meet it: a non-zero exit, exactly one line on stderr naming the
// file, line or key, and, once a run has started, OUT/summary.json saying "completed": false
// with the files written before still readable. The parser-level cases that the module tests
// already hold are listed where they are (docs/reliability.md); here they are checked once
// more at the level of the command, where the one-line rule and the exit code are decided.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/calibration_io.hpp"
#include "common/submap_io.hpp"
#include "datasets/frame_source.hpp"
#include "tests/support/process_support.hpp"
#include "tests/support/render_cache.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

struct Outcome {
  bool exited = false;  // false: killed by a signal, or not started
  int code = -1;
  std::string err;
};

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs SRSLAM_BINARY with `args` and the environment variables `env` set for it alone.
Outcome run_srslam(const fs::path& scratch, const std::vector<std::string>& args,
                   const std::vector<std::pair<std::string, std::string>>& env = {}) {
  static int runs = 0;
  const std::string n = std::to_string(++runs);
  const std::string out_path = (scratch / ("stdout_" + n)).string(), err_path = (scratch / ("stderr_" + n)).string();
  for (const auto& [key, value] : env) setenv(key.c_str(), value.c_str(), 1);
  const pid_t pid = spawn_process(SRSLAM_BINARY, args, out_path, err_path);
  for (const auto& [key, value] : env) unsetenv(key.c_str());
  Outcome r;
  if (pid < 0) {
    ADD_FAILURE() << "cannot start " << SRSLAM_BINARY;
    return r;
  }
  const int status = wait_for_process(pid);
  r.exited = status != -1 && WIFEXITED(status);
  r.code = r.exited ? WEXITSTATUS(status) : -1;
  if (status != -1 && WIFSIGNALED(status)) ADD_FAILURE() << "srslam killed by signal " << WTERMSIG(status);
  r.err = read_bytes(err_path);
  return r;
}

// A failure as the catalogue wants it: exit 2 (InputError), one line "srslam: error: …" that
// contains every one of `names`.
void expect_one_line_error(const Outcome& r, const std::vector<std::string>& names) {
  ASSERT_TRUE(r.exited);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line:\n" << r.err;
  EXPECT_EQ(r.err.rfind("srslam: error: ", 0), 0u) << r.err;
  for (const std::string& name : names) EXPECT_NE(r.err.find(name), std::string::npos) << "no '" << name << "' in: " << r.err;
}

nlohmann::json summary_of(const std::string& out) {
  const std::string text = read_bytes(fs::path(out) / "summary.json");
  EXPECT_FALSE(text.empty()) << out << "/summary.json is missing";
  return text.empty() ? nlohmann::json::object() : nlohmann::json::parse(text);
}

// A run that started and stopped early: it says so, and what it wrote first still reads.
void expect_stopped_early(const std::string& out) {
  const nlohmann::json s = summary_of(out);
  EXPECT_EQ(s.value("completed", true), false) << s.dump();
  nlohmann::json manifest;
  EXPECT_NO_THROW(manifest = nlohmann::json::parse(read_bytes(fs::path(out) / "run.json")));
  EXPECT_TRUE(manifest.is_object());
  for (const std::string& file : list_submap_files(out + "/submaps")) EXPECT_NO_THROW((void)read_submap(file)) << file;
}

class BadInput : public TempDirTest {
 protected:
  // One small rendered loop for the whole suite (tests/support/render_cache.hpp): 60 frames of
  // 320 × 240, procedural textures. The tests only copy from it.
  static void SetUpTestSuite() {
    shared_ = cached_render("bad_input_loop60", {"--scenario", "loop", "--render", "--frames", "60", "--seed", "1",
                                                 "--image-width", "320", "--image-height", "240", "--procedural-textures"});
    ASSERT_FALSE(shared_.empty()) << "srslam simulate --render failed";
    // Its frames as images, for the folder cases.
    cv::VideoCapture capture(rendered_video(), cv::CAP_FFMPEG);
    cv::Mat image;
    for (int i = 0; i < 60 && capture.read(image); ++i) frames_.push_back(image.clone());
    ASSERT_EQ(frames_.size(), 60u);
  }
  static void TearDownTestSuite() { frames_.clear(); }

  static std::string rendered() { return shared_; }
  static std::string rendered_video() { return shared_ + "/video.mp4"; }
  static std::string rendered_calib() { return shared_ + "/calib.yaml"; }

  Outcome run(const std::vector<std::string>& args, const std::vector<std::pair<std::string, std::string>>& env = {}) {
    return run_srslam(dir_, args, env);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  // A folder of the first `n` rendered frames as PNG (000000.png, …), with calib.yaml.
  std::string image_folder(const std::string& name, int n) const {
    const fs::path folder = dir_ / name;
    fs::create_directories(folder);
    for (int i = 0; i < n; ++i) {
      char file[32];
      std::snprintf(file, sizeof file, "%06d.png", i);
      EXPECT_TRUE(cv::imwrite((folder / file).string(), frames_[static_cast<size_t>(i)]));
    }
    fs::copy_file(rendered_calib(), folder / "calib.yaml");
    return folder.string();
  }

  // The rendered video's calibration with its text edited: `from` replaced by `to`.
  std::string edited_calib(const std::string& name, const std::string& from, const std::string& to) const {
    std::string text = read_bytes(rendered_calib());
    const size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
    return write_text(name, text);
  }

  // A simulated observation dataset (tumble, 300 frames: several submaps).
  std::string observation_dataset(const std::string& name) {
    const std::string out = path(name);
    const Outcome r = run({"simulate", "--scenario", "tumble", "--frames", "300", "--seed", "5", "--out", out});
    EXPECT_TRUE(r.exited && r.code == 0) << r.err;
    return out;
  }

  static std::string shared_;
  static std::vector<cv::Mat> frames_;
};

std::string BadInput::shared_;
std::vector<cv::Mat> BadInput::frames_;

// --- video ----------------------------------------------------------------------------------

TEST_F(BadInput, VideoMissing) {
  const std::string missing = path("no_such_video.mp4");
  expect_one_line_error(run({"run", "--input", missing, "--calib", rendered_calib(), "--out", path("out")}),
                        {missing, "no such file"});
  EXPECT_FALSE(fs::exists(path("out")));  // nothing was started, so nothing was written
}

TEST_F(BadInput, VideoUnreadableTextFile) {
  const std::string text = write_text("notes.mp4", "this is not a video\n");
  expect_one_line_error(run({"run", "--input", text, "--calib", rendered_calib(), "--out", path("out")}),
                        {text, "cannot open as a video"});
  EXPECT_FALSE(fs::exists(path("out")));
}

TEST_F(BadInput, VideoEmptyFile) {
  const std::string empty = write_text("empty.mp4", "");
  expect_one_line_error(run({"run", "--input", empty, "--calib", rendered_calib(), "--out", path("out")}),
                        {empty, "empty file (0 bytes)"});
}

// The renderer's .mp4 keeps its index (the moov atom) at the end: cut in half, nothing of it
// can be found, so it is an error, not a shorter run.
TEST_F(BadInput, VideoTruncatedMp4LosesItsIndex) {
  const std::string cut = path("cut.mp4");
  fs::copy_file(rendered_video(), cut);
  fs::resize_file(cut, fs::file_size(cut) / 2);
  expect_one_line_error(run({"run", "--input", cut, "--calib", rendered_calib(), "--out", path("out")}),
                        {cut, "cannot open as a video"});
}

// A container that announces its frame count up front (MJPG in AVI) and is cut: the run uses
// the frames that decode, warns once, exits 0 and says `truncated: true`.
TEST_F(BadInput, VideoTruncatedAviRunsOnTheFramesThatDecode) {
  const fs::path folder = dir_ / "avi";
  fs::create_directories(folder);
  const std::string video = (folder / "video.avi").string();
  {
    cv::VideoWriter writer(video, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0, cv::Size(320, 240));
    if (!writer.isOpened()) GTEST_SKIP() << "cv::VideoWriter cannot write MJPG here";
    for (const cv::Mat& f : frames_) writer.write(f);
  }
  fs::copy_file(rendered_calib(), folder / "calib.yaml");
  fs::resize_file(video, fs::file_size(video) / 2);
  if (open_frame_source(folder.string())->info().frame_count != 60)
    GTEST_SKIP() << "this FFmpeg does not report the header's frame count of a cut AVI";
  const Outcome r = run({"run", "--input", folder.string(), "--out", path("out"), "--deterministic"});
  ASSERT_TRUE(r.exited);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.rfind("srslam: warning: " + folder.string(), 0), 0u) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  EXPECT_NE(r.err.find("truncated"), std::string::npos) << r.err;
  const nlohmann::json s = summary_of(path("out"));
  EXPECT_EQ(s.value("completed", false), true);
  EXPECT_EQ(s.value("truncated", false), true);
  EXPECT_GT(s.value("frames", 0L), 5);
  EXPECT_LT(s.value("frames", 60L), 60);
}

// Bytes overwritten in the middle: frames decode before and after the damage, so it is not a
// cut but a damaged file; the run stops at the damage and says so.
TEST_F(BadInput, VideoCorruptInTheMiddle) {
  const std::string damaged = path("damaged.mp4");
  fs::copy_file(rendered_video(), damaged);
  {
    std::fstream f(damaged, std::ios::binary | std::ios::in | std::ios::out);
    const auto size = static_cast<std::streamoff>(fs::file_size(damaged));
    f.seekp(size * 2 / 5);
    const std::string junk(static_cast<size_t>(size / 4), 'X');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  const std::string out = path("out");
  expect_one_line_error(run({"run", "--input", damaged, "--calib", rendered_calib(), "--out", out}),
                        {damaged, "damaged in the middle"});
  expect_stopped_early(out);
  EXPECT_NE(summary_of(out).value("error", std::string()).find("damaged"), std::string::npos);
}

// --- image folders --------------------------------------------------------------------------

TEST_F(BadInput, FolderOfNonImages) {
  const fs::path folder = dir_ / "docs";
  fs::create_directories(folder);
  std::ofstream(folder / "README.txt") << "notes\n";
  std::ofstream(folder / "list.csv") << "a,b\n";
  expect_one_line_error(run({"run", "--input", folder.string(), "--calib", rendered_calib(), "--out", path("out")}),
                        {folder.string(), "no image files", "2 other files"});
}

// A file named like an image that is not one, met in the middle of the run.
TEST_F(BadInput, FolderWithANonImageNamedLikeOne) {
  const std::string folder = image_folder("images", 24);
  const std::string fake = folder + "/000012.png";
  std::ofstream(fake, std::ios::trunc) << "not a png\n";
  const std::string out = path("out");
  expect_one_line_error(run({"run", "--input", folder, "--out", out}), {fake, "cannot read or decode"});
  expect_stopped_early(out);
}

TEST_F(BadInput, FolderWithMixedImageSizes) {
  const std::string folder = image_folder("images", 24);
  const std::string odd = folder + "/000015.png";
  cv::Mat small;
  cv::resize(frames_[15], small, cv::Size(160, 120));
  ASSERT_TRUE(cv::imwrite(odd, small));
  const std::string out = path("out");
  expect_one_line_error(run({"run", "--input", folder, "--out", out}), {odd, "160x120", "320x240"});
  expect_stopped_early(out);
}

TEST_F(BadInput, EmptyFolder) {
  const std::string folder = path("nothing");
  fs::create_directories(folder);
  expect_one_line_error(run({"run", "--input", folder, "--calib", rendered_calib(), "--out", path("out")}),
                        {folder, "empty folder"});
}

// --- calibration ----------------------------------------------------------------------------

// A calibration for 640 × 480 on frames of 320 × 240: an error naming both sizes and the flag.
TEST_F(BadInput, CalibrationSizeDiffersFromTheFrames) {
  CameraIntrinsics big = read_calibration(rendered_calib());
  big.width = 640;
  big.height = 480;
  const std::string calib = path("calib_640.yaml");
  write_calibration(calib, big);
  expect_one_line_error(run({"run", "--input", rendered_video(), "--calib", calib, "--out", path("out")}),
                        {calib, "640x480", "320x240", "--rescale-calib"});
  // The layout's own calib.yaml of another size: the same rule.
  const std::string folder = image_folder("images", 4);
  write_calibration(folder + "/calib.yaml", big);
  expect_one_line_error(run({"run", "--input", folder, "--out", path("out2")}),
                        {folder + "/calib.yaml", "640x480", "320x240", "--rescale-calib"});
}

TEST_F(BadInput, RescaleCalibScalesACalibrationOfTheSameAspect) {
  const CameraIntrinsics small = read_calibration(rendered_calib());
  CameraIntrinsics big = small;
  big.width = 640;
  big.height = 480;
  big.fx = big.fy = 2 * small.fx;
  big.cx = 2 * small.cx + 0.5;  // pixel centres: (c + 0.5)·2 − 0.5
  big.cy = 2 * small.cy + 0.5;
  const CameraIntrinsics back = rescale_calibration(big, cv::Size(320, 240), "big.yaml");
  EXPECT_DOUBLE_EQ(back.fx, small.fx);
  EXPECT_DOUBLE_EQ(back.fy, small.fy);
  EXPECT_DOUBLE_EQ(back.cx, small.cx);
  EXPECT_DOUBLE_EQ(back.cy, small.cy);
  EXPECT_EQ(back.width, 320);
  EXPECT_EQ(back.height, 240);
  EXPECT_NE(input_error_of([&] { rescale_calibration(big, cv::Size(320, 180), "big.yaml"); }).find("big.yaml: "), std::string::npos);

  const std::string calib = path("calib_640.yaml");
  write_calibration(calib, big);
  const Outcome r = run({"run", "--input", rendered_video(), "--calib", calib, "--rescale-calib", "--out", path("out"),
                         "--max-frames", "20", "--deterministic"});
  ASSERT_TRUE(r.exited);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(summary_of(path("out")).value("completed", false), true);
  // Another aspect ratio is a crop, not a scaling: refused even with the flag.
  big.height = 360;
  write_calibration(calib, big);
  expect_one_line_error(run({"run", "--input", rendered_video(), "--calib", calib, "--rescale-calib", "--out", path("out2")}),
                        {calib, "aspect ratio"});
}

// The parser cases (also in test_calibration_io at the level of read_calibration): here, the
// command's exit and its single line.
TEST_F(BadInput, CalibrationMissingKeyNanNegativeFocalOrUnparsable) {
  const std::string fx_line = read_bytes(rendered_calib()).substr(read_bytes(rendered_calib()).find("Camera.fx:"));
  const std::string fx = fx_line.substr(0, fx_line.find('\n'));
  const struct {
    std::string file, from, to, named;
  } cases[] = {
      {"missing_key.yaml", fx + "\n", "", "Camera.fx"},
      {"nan.yaml", fx, "Camera.fx: .nan", "Camera.fx"},
      {"negative.yaml", fx, "Camera.fx: -228.5", "Camera.fx"},
      {"unparsable.yaml", "Camera.type", "Camera.type: [unclosed\n  {", ""},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.file);
    const std::string calib = edited_calib(c.file, c.from, c.to);
    std::vector<std::string> names{calib};
    if (!c.named.empty()) names.push_back(c.named);
    expect_one_line_error(run({"run", "--input", rendered_video(), "--calib", calib, "--out", path("out")}), names);
    EXPECT_FALSE(fs::exists(path("out")));
  }
}

// --- data files -----------------------------------------------------------------------------

TEST_F(BadInput, GroundTruthEmptyOrMalformed) {
  const std::string empty = write_text("empty_gt.txt", "");
  expect_one_line_error(run({"run", "--input", rendered(), "--gt", empty, "--out", path("out")}), {empty, "no poses"});
  const std::string comments = write_text("comments_gt.txt", "# timestamp tx ty tz qx qy qz qw\n");
  expect_one_line_error(run({"run", "--input", rendered(), "--gt", comments, "--out", path("out")}), {comments, "no poses"});
  const std::string short_line = write_text("short_gt.txt", "0 0 0 0 0 0 0 1\n0.1 1 2 3\n");
  expect_one_line_error(run({"run", "--input", rendered(), "--gt", short_line, "--out", path("out")}),
                        {short_line + ":2", "8 fields"});
  const std::string nan = write_text("nan_gt.txt", "0 0 0 nan 0 0 0 1\n");
  expect_one_line_error(run({"run", "--input", rendered(), "--gt", nan, "--out", path("out")}), {nan + ":1"});
  // The layout's own ground truth, empty.
  const fs::path copy = dir_ / "rendered_copy";
  fs::copy(rendered(), copy);
  std::ofstream(copy / "groundtruth.txt", std::ios::trunc);
  expect_one_line_error(run({"run", "--input", copy.string(), "--out", path("out")}),
                        {(copy / "groundtruth.txt").string(), "no poses"});
  EXPECT_FALSE(fs::exists(path("out")));
}

// An observation dataset whose observations.txt has a NaN pixel, a frame that is not in
// groundtruth.txt, or garbage (each also in test_dataset_io, at the level of read_dataset).
TEST_F(BadInput, ObservationLinesWithNanUnknownFramesOrGarbage) {
  const std::string base = observation_dataset("d");
  const std::string observations = read_bytes(fs::path(base) / "observations.txt");
  // The first data line, rewritten three ways.
  size_t start = 0;
  long line = 1;
  while (observations[start] == '#') {
    start = observations.find('\n', start) + 1;
    ++line;
  }
  const size_t end = observations.find('\n', start);
  std::istringstream fields(observations.substr(start, end - start));
  std::string frame, time, id, u, v;
  fields >> frame >> time >> id >> u >> v;
  const struct {
    std::string name, replacement, named;
  } cases[] = {
      {"nan", frame + " " + time + " " + id + " nan " + v, ""},
      {"unknown_frame", "99999 " + time + " " + id + " " + u + " " + v, "99999"},
      {"garbage", frame + " " + time + " " + id + " 12abc " + v, ""},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path d = dir_ / ("d_" + c.name);
    fs::copy(base, d);
    std::string text = observations;
    text.replace(start, end - start, c.replacement);
    std::ofstream(d / "observations.txt", std::ios::binary | std::ios::trunc) << text;
    std::vector<std::string> names{(d / "observations.txt").string() + ":" + std::to_string(line)};
    if (!c.named.empty()) names.push_back(c.named);
    expect_one_line_error(run({"run", "--input", d.string(), "--out", path("out_" + c.name)}), names);
    EXPECT_FALSE(fs::exists(path("out_" + c.name)));
  }
}

// --- settings and output --------------------------------------------------------------------

// A video run reads its config over the video defaults; an unknown key is refused there too
// (test_cli: the same for an observation dataset; test_config: the parser).
TEST_F(BadInput, ConfigWithUnknownKeyOnAVideoRun) {
  const std::string cfg = write_text("bad.yaml", "%YAML:1.0\n---\nfrontend:\n  max_measured_featurez: 20\n");
  expect_one_line_error(run({"run", "--input", rendered(), "--config", cfg, "--out", path("out")}),
                        {cfg, "unknown key 'frontend.max_measured_featurez'"});
  EXPECT_FALSE(fs::exists(path("out")));
}

// An output folder under a regular file cannot be created, whoever runs the test (root
// ignores permission bits, so chmod would not do).
TEST_F(BadInput, OutputFolderThatCannotBeWritten) {
  const std::string file = write_text("a_file", "x");
  const std::string out = file + "/out";
  expect_one_line_error(run({"run", "--input", rendered(), "--out", out}), {out, "cannot create output folder"});
  expect_one_line_error(run({"run", "--input", observation_dataset("d"), "--out", out}), {out});
}

// SRSLAM_FAIL_WRITE_AFTER=N (common/atomic_file.cpp) fails every atomic write after the N-th,
// as a full disk would. A run with a config writes run_config.yaml, run.json, summary.json
// ("completed": false), then each submap as it closes (20 features a submap here, so that 300
// frames make several): with N = 4 the second submap's write fails.
TEST_F(BadInput, WriteFailureInTheMiddleOfARun) {
  const std::string d = observation_dataset("d");
  const std::string cfg = write_text("small_submaps.yaml", "%YAML:1.0\n---\nsubmap:\n  max_features: 20\n");
  const std::string out = path("out");
  const Outcome r = run({"run", "--input", d, "--out", out, "--deterministic", "--config", cfg},
                        {{"SRSLAM_FAIL_WRITE_AFTER", "4"}});
  expect_one_line_error(r, {out + "/submaps/submap_000001.bin", "write failed", "SRSLAM_FAIL_WRITE_AFTER"});
  const nlohmann::json s = summary_of(out);
  EXPECT_EQ(s.value("completed", true), false);
  const std::vector<std::string> written = list_submap_files(out + "/submaps");
  ASSERT_EQ(written.size(), 1u);
  EXPECT_EQ(read_submap(written[0]).id, 0);
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(out))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();  // no half-written file left

  // Later in the run, at the first output after the last submap: every submap reads back and
  // the summary still says the run did not complete.
  const Outcome full = run({"run", "--input", d, "--out", path("full"), "--deterministic", "--config", cfg});
  ASSERT_EQ(full.code, 0) << full.err;
  const long submaps = static_cast<long>(list_submap_files(path("full") + "/submaps").size());
  ASSERT_GE(submaps, 3);
  const std::string late = path("late");
  const Outcome r2 = run({"run", "--input", d, "--out", late, "--deterministic", "--config", cfg},
                         {{"SRSLAM_FAIL_WRITE_AFTER", std::to_string(3 + submaps)}});
  expect_one_line_error(r2, {late + "/trajectory.txt", "write failed"});
  expect_stopped_early(late);
  EXPECT_EQ(static_cast<long>(list_submap_files(late + "/submaps").size()), submaps);
  for (const std::string& file : list_submap_files(late + "/submaps"))
    EXPECT_EQ(read_bytes(file), read_bytes(path("full") + "/submaps/" + fs::path(file).filename().string())) << file;
}

}  // namespace
}  // namespace srslam
