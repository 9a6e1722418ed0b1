// Crash safety of `srslam run` on image inputs: a rendered video with a revisit is killed with
// SIGKILL before its first close, between closes and right after a close (while the inline
// global layer solves), an image folder, a TUM and an EuRoC layout and a truncated video once
// each; `srslam run --resume`
// then finishes with trajectory*.txt, map.ply and every submap file byte-identical to the run
// that was never interrupted (--deterministic), and no file the killed run left is changed.
// Also: a resumed run killed again resumes again; SIGTERM stops a run cleanly ("completed":
// false, exit 143) and it resumes the same way; a resume against a changed video or an edited
// calibration is refused with a message that names the change.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <random>
#include <thread>

#include "common/submap_io.hpp"
#include "tests/support/process_support.hpp"
#include "tests/support/render_cache.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

size_t submap_count(const std::string& out) {
  std::error_code ec;
  if (!fs::is_directory(out + "/submaps", ec)) return 0;
  return list_submap_files(out + "/submaps").size();
}

// Every output the resume must reproduce, by name.
std::map<std::string, std::string> outputs_of(const std::string& out) {
  std::map<std::string, std::string> files;
  for (const char* f : {"trajectory.txt", "trajectory_joined.txt", "trajectory_open_loop.txt", "map.ply"})
    files[f] = file_bytes(out + "/" + f);
  for (const std::string& f : list_submap_files(out + "/submaps"))
    files["submaps/" + fs::path(f).filename().string()] = file_bytes(f);
  return files;
}

class VideoResume : public TempDirTest {
 public:
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  int run_to_end(const std::vector<std::string>& args, const std::string& log) {
    const pid_t pid = spawn_process(SRSLAM_BINARY, args, path(log + ".out"), path(log + ".err"));
    return pid < 0 ? -1 : wait_for_process(pid);
  }

  // Starts `srslam run` (or a resume) and sends `signal` once `ready` holds and a further
  // `delay_ms` passed; returns its exit status and whether the signal met a running process.
  std::pair<int, bool> interrupt(const std::vector<std::string>& args, const std::string& log,
                                 const std::function<bool()>& ready, int delay_ms, int signal) {
    const pid_t pid = spawn_process(SRSLAM_BINARY, args, path(log + ".out"), path(log + ".err"));
    if (pid < 0) return {-1, false};
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    while (!ready() && std::chrono::steady_clock::now() < give_up && waitpid(pid, nullptr, WNOHANG) == 0)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    const bool running = kill(pid, signal) == 0;
    const int status = wait_for_process(pid);
    return {status, running && (WIFSIGNALED(status) || (WIFEXITED(status) && WEXITSTATUS(status) == 128 + signal))};
  }

  // Kills a run of `input` after `after` submaps (+ delay), checks what it left, resumes it and
  // compares with `whole`. Returns whether the kill met a running process.
  bool kill_and_resume(const std::string& input, const std::string& name, size_t after, int delay_ms,
                       const std::map<std::string, std::string>& whole) {
    const std::string out = path(name);
    const auto [status, hit] = interrupt(
        {"run", "--input", input, "--out", out, "--deterministic"}, name,
        [&] { return after == 0 ? fs::exists(out + "/run.json") : submap_count(out) >= after; }, delay_ms, SIGKILL);
    std::map<std::string, std::string> left;
    if (fs::is_directory(out + "/submaps"))
      for (const std::string& f : list_submap_files(out + "/submaps")) {
        EXPECT_NO_THROW(read_submap(f)) << f;
        left[f] = file_bytes(f);
      }
    if (!fs::exists(out + "/run.json")) return hit;
    if (WIFSIGNALED(status) && fs::exists(out + "/summary.json"))
      EXPECT_EQ(file_bytes(out + "/summary.json").find("\"completed\": true"), std::string::npos);
    EXPECT_EQ(run_to_end({"run", "--resume", out}, name + "_resume"), 0) << file_bytes(path(name + "_resume.err"));
    EXPECT_TRUE(outputs_of(out) == whole) << name << ": the resumed outputs differ from the uninterrupted run's";
    for (const auto& [f, bytes] : left) EXPECT_TRUE(file_bytes(f) == bytes) << f << " was changed by the resume";
    return hit;
  }

  std::string rendered() {
    const std::string data = cached_render(
        "loop600_procedural", {"--scenario", "loop", "--render", "--frames", "600", "--seed", "1", "--procedural-textures"});
    EXPECT_FALSE(data.empty());
    return data;
  }

  // The first `frames` frames of the rendered video as PNG files beside its calibration.
  std::string image_folder(const std::string& video_dir, int frames) {
    const std::string folder = path("images");
    fs::create_directories(folder);
    cv::VideoCapture cap(video_dir + "/video.mp4");
    cv::Mat frame;
    for (int i = 0; i < frames && cap.read(frame); ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "/%06d.png", i);
      cv::imwrite(folder + name, frame);
    }
    fs::copy_file(video_dir + "/calib.yaml", folder + "/calib.yaml");
    return folder;
  }
};

TEST_F(VideoResume, KilledVideoRunsResumeToTheSameBytes) {
  const std::string data = rendered();
  ASSERT_EQ(run_to_end({"run", "--input", data, "--out", path("whole"), "--deterministic"}, "whole"), 0)
      << file_bytes(path("whole.err"));
  const std::map<std::string, std::string> whole = outputs_of(path("whole"));
  const size_t submaps = submap_count(path("whole"));
  ASSERT_GE(submaps, 4u);
  std::mt19937 rng(20261222);
  int hits = 0;
  // Before the first close; between closes; right after a close, where the inline global
  // layer solves the pose graph.
  hits += kill_and_resume(data, "before_first", 0, 20, whole);
  hits += kill_and_resume(data, "between", 1, 40 + static_cast<int>(rng() % 60), whole);
  hits += kill_and_resume(data, "at_close", submaps - 2, 0, whole);
  EXPECT_GE(hits, 2);

  // A resumed run killed again, then resumed again.
  const std::string out = path("twice");
  interrupt({"run", "--input", data, "--out", out, "--deterministic"}, "twice1", [&] { return submap_count(out) >= 1; },
            0, SIGKILL);
  const size_t first = submap_count(out);
  interrupt({"run", "--resume", out}, "twice2", [&] { return submap_count(out) > first; }, 0, SIGKILL);
  ASSERT_EQ(run_to_end({"run", "--resume", out}, "twice3"), 0) << file_bytes(path("twice3.err"));
  EXPECT_TRUE(outputs_of(out) == whole);
}

TEST_F(VideoResume, SigtermStopsCleanlyAndTheRunResumes) {
  const std::string data = rendered();
  ASSERT_EQ(run_to_end({"run", "--input", data, "--out", path("whole"), "--deterministic"}, "whole"), 0);
  const std::string out = path("term");
  const auto [status, hit] = interrupt({"run", "--input", data, "--out", out, "--deterministic"}, "term",
                                       [&] { return submap_count(out) >= 2; }, 0, SIGTERM);
  ASSERT_TRUE(hit) << "the run ended before the signal";
  ASSERT_TRUE(WIFEXITED(status)) << "SIGTERM killed the run instead of stopping it";
  EXPECT_EQ(WEXITSTATUS(status), 128 + SIGTERM);
  const std::string err = file_bytes(path("term.err"));
  EXPECT_NE(err.find("stopped by SIGTERM"), std::string::npos) << err;
  EXPECT_NE(err.find("--resume"), std::string::npos) << err;
  const std::string summary = file_bytes(out + "/summary.json");
  EXPECT_NE(summary.find("\"completed\": false"), std::string::npos) << summary;
  EXPECT_NE(summary.find("\"interrupted\": \"SIGTERM\""), std::string::npos) << summary;
  ASSERT_EQ(run_to_end({"run", "--resume", out}, "term_resume"), 0) << file_bytes(path("term_resume.err"));
  EXPECT_TRUE(outputs_of(out) == outputs_of(path("whole")));
}

// An uninterrupted run of `input`, then one killed after its first close and resumed: the same bytes.
void expect_resumes(VideoResume* t, const std::string& input, const std::string& name) {
  ASSERT_EQ(t->run_to_end({"run", "--input", input, "--out", t->path(name + "_whole"), "--deterministic"}, name + "_whole"), 0)
      << file_bytes(t->path(name + "_whole.err"));
  ASSERT_GE(submap_count(t->path(name + "_whole")), 2u) << name;
  t->kill_and_resume(input, name + "_killed", 1, 10, outputs_of(t->path(name + "_whole")));
}

TEST_F(VideoResume, EveryImageLayoutAndATruncatedVideoResume) {
  const std::string data = rendered();
  const std::string folder = image_folder(data, 300);
  expect_resumes(this, folder, "folder");

  // A TUM RGB-D layout (rgb.txt, rgb/) and an EuRoC one (mav0/cam0/data.csv, sensor.yaml) of
  // the same frames.
  const std::string tum = path("tum"), euroc = path("euroc");
  fs::create_directories(tum + "/rgb");
  fs::create_directories(euroc + "/mav0/cam0/data");
  std::ofstream rgb(tum + "/rgb.txt"), csv(euroc + "/mav0/cam0/data.csv");
  rgb << "# timestamp filename\n";
  csv << "#timestamp [ns],filename\n";
  for (int i = 0; i < 300; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d.png", i);
    fs::copy_file(folder + "/" + name, tum + "/rgb/" + name);
    const long long ns = 1403636579000000000LL + 33333333LL * i;
    fs::copy_file(folder + "/" + name, euroc + "/mav0/cam0/data/" + std::to_string(ns) + ".png");
    char stamp[32];
    std::snprintf(stamp, sizeof stamp, "%.6f", 1305031102.0 + i / 30.0);
    rgb << stamp << " rgb/" << name << "\n";
    csv << ns << "," << ns << ".png\n";
  }
  rgb.close();
  csv.close();
  fs::copy_file(data + "/calib.yaml", tum + "/calib.yaml");
  std::ofstream(euroc + "/mav0/cam0/sensor.yaml")
      << "%YAML:1.0\nsensor_type: camera\nrate_hz: 30\nresolution: [640, 480]\ncamera_model: pinhole\n"
      << "intrinsics: [457.00736215747668, 457.00736215747668, 319.5, 239.5]\n"
      << "distortion_model: radial-tangential\ndistortion_coefficients: [0.0, 0.0, 0.0, 0.0]\n";
  expect_resumes(this, tum, "tum");
  expect_resumes(this, euroc, "euroc");

  // An MJPG AVI of the same frames, cut in half: the run stops where decoding stops.
  const std::string avi_dir = path("avi");
  fs::create_directories(avi_dir);
  {
    cv::VideoWriter writer(avi_dir + "/video.avi", cv::CAP_FFMPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0,
                           cv::Size(640, 480));
    if (!writer.isOpened()) GTEST_SKIP() << "cv::VideoWriter cannot write MJPG here";
    for (int i = 0; i < 300; ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "/%06d.png", i);
      writer.write(cv::imread(folder + name));
    }
  }
  fs::copy_file(data + "/calib.yaml", avi_dir + "/calib.yaml");
  fs::resize_file(avi_dir + "/video.avi", fs::file_size(avi_dir + "/video.avi") * 2 / 3);
  ASSERT_EQ(run_to_end({"run", "--input", avi_dir, "--out", path("avi_whole"), "--deterministic"}, "avi_whole"), 0)
      << file_bytes(path("avi_whole.err"));
  ASSERT_GE(submap_count(path("avi_whole")), 2u);
  kill_and_resume(avi_dir, "avi_killed", 1, 10, outputs_of(path("avi_whole")));
}

// Without --deterministic the resumed run is not bit for bit the uninterrupted one (the global
// layer's thread decides when it solves), but it completes and passes the rendered loop's own
// acceptance (tests/test_rendered_loop.cpp): ATE ≤ 1 % of the path, ≥ 97 % of frames tracked.
TEST_F(VideoResume, AThreadedRunResumesWithinTheSameAccuracy) {
  const std::string data = rendered();
  const std::string out = path("threaded");
  interrupt({"run", "--input", data, "--out", out}, "threaded", [&] { return submap_count(out) >= 2; }, 30, SIGKILL);
  ASSERT_EQ(run_to_end({"run", "--resume", out}, "threaded_resume"), 0) << file_bytes(path("threaded_resume.err"));
  std::ifstream in(out + "/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_TRUE(s["completed"].get<bool>());
  EXPECT_EQ(s["frames"].get<long>(), 600);
  EXPECT_GE(s["frames_tracked"].get<long>(), 582);
  EXPECT_LE(s["ate"]["ate_percent_of_path"].get<double>(), 1.0);
}

TEST_F(VideoResume, AChangedInputIsRefused) {
  const std::string data = rendered();
  const std::string folder = image_folder(data, 200);
  const std::string out = path("run");
  interrupt({"run", "--input", folder, "--out", out, "--deterministic"}, "run", [&] { return submap_count(out) >= 1; }, 0,
            SIGKILL);
  ASSERT_TRUE(fs::exists(out + "/run.json"));
  // The calibration edited since: refused, naming it.
  const std::string calib = file_bytes(folder + "/calib.yaml");
  std::string edited = calib;
  const std::size_t at = edited.find("Camera.fx:");
  ASSERT_NE(at, std::string::npos);
  edited.insert(edited.find(':', at) + 2, "1");  // 457.0… → 1457.0…
  std::ofstream(folder + "/calib.yaml", std::ios::trunc) << edited;
  EXPECT_NE(run_to_end({"run", "--resume", out}, "edited"), 0);
  std::string err = file_bytes(path("edited.err"));
  EXPECT_NE(err.find("calibration changed"), std::string::npos) << err;
  EXPECT_NE(err.find("fx"), std::string::npos) << err;
  std::ofstream(folder + "/calib.yaml", std::ios::trunc) << calib;
  // Another image in the folder: refused, naming the input.
  fs::copy_file(folder + "/000000.png", folder + "/000200.png");
  EXPECT_NE(run_to_end({"run", "--resume", out}, "changed"), 0);
  err = file_bytes(path("changed.err"));
  EXPECT_NE(err.find(folder), std::string::npos) << err;
  EXPECT_NE(err.find("changed since the run started"), std::string::npos) << err;
}

}  // namespace
}  // namespace srslam
