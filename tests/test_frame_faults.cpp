// Lost tracking never kills a run: frame faults injected into a
// small rendered loop (datasets/frame_faults.hpp, `srslam run --inject-frame-fault`) each end
// the current submap, and the run still completes.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/submap_io.hpp"
#include "datasets/frame_faults.hpp"
#include "tests/support/process_support.hpp"
#include "tests/support/render_cache.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

// --- the wrapper ----------------------------------------------------------------------------

class FrameFaultSource : public TempDirTest {
 protected:
  // Ten textured 64 × 48 frames, 000000.png …; timestamps index / 30.
  std::string folder() const {
    cv::RNG rng(7);
    for (int i = 0; i < 10; ++i) {
      cv::Mat image(48, 64, CV_8UC1);
      rng.fill(image, cv::RNG::UNIFORM, 20, 240);
      char name[32];
      std::snprintf(name, sizeof name, "%06d.png", i);
      EXPECT_TRUE(cv::imwrite((dir_ / name).string(), image));
    }
    return dir_.string();
  }
};

TEST_F(FrameFaultSource, EachKindDamagesItsRangeOnly) {
  const std::string dir = folder();
  std::vector<Frame> clean;
  {
    auto source = open_frame_source(dir);
    Frame f;
    while (source->next(&f)) clean.push_back(f);
  }
  ASSERT_EQ(clean.size(), 10u);
  auto source = with_frame_faults(open_frame_source(dir), {parse_frame_fault("blank:1:2"), parse_frame_fault("drop:4:3"),
                                                           parse_frame_fault("occlude:7:1"), parse_frame_fault("blur:8:1")});
  EXPECT_EQ(source->info().frame_count, 7);
  std::vector<Frame> got;
  Frame f;
  while (source->next(&f)) got.push_back(f);
  ASSERT_EQ(got.size(), 7u);  // 0 1 2 3 7 8 9 of the source
  const int from_source[] = {0, 1, 2, 3, 7, 8, 9};
  for (size_t k = 0; k < got.size(); ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(got[k].index, static_cast<long>(k));  // consecutive: a drop leaves no gap in the indices
    const Frame& c = clean[static_cast<size_t>(from_source[k])];
    EXPECT_EQ(got[k].timestamp_s, c.timestamp_s);  // ... only in the times
    const int source_index = from_source[k];
    const double differing = cv::countNonZero(got[k].gray != c.gray) / static_cast<double>(c.gray.total());
    if (source_index == 1 || source_index == 2) {
      EXPECT_EQ(cv::countNonZero(got[k].gray), 0);
    } else if (source_index == 7) {
      EXPECT_GE(cv::countNonZero(got[k].gray == 0) / static_cast<double>(c.gray.total()), 0.8);
      EXPECT_EQ(got[k].gray.at<uint8_t>(0, 0), c.gray.at<uint8_t>(0, 0));  // the border is kept
    } else if (source_index == 8) {
      EXPECT_GT(differing, 0.5);
    } else {
      EXPECT_EQ(differing, 0.0);
    }
  }
}

TEST(FrameFaultParse, NamesTheOptionAndTheText) {
  const FrameFault f = parse_frame_fault("drop:200:30");
  EXPECT_EQ(f.kind, FrameFaultKind::drop);
  EXPECT_EQ(f.first, 200);
  EXPECT_EQ(f.count, 30);
  for (const char* bad : {"smear:1:2", "blank:1", "blank:-1:2", "blank:1:0", "blank:a:2", "blank:1:2:3", ""}) {
    const std::string message = input_error_of([&] { parse_frame_fault(bad); });
    EXPECT_EQ(message.rfind("--inject-frame-fault: '" + std::string(bad) + "': ", 0), 0u) << message;
  }
}

// --- runs on a rendered loop ----------------------------------------------------------------

struct Finished {
  int code = -1;
  std::string err;
  nlohmann::json summary;
  std::vector<Submap> submaps;
};

std::string contents(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class FrameFaultRun : public ::testing::Test {
 public:
  static constexpr long kFrames = 150;
  static constexpr long kFirst = 60;  // every fault starts here, a second after the start of tracking

  static void SetUpTestSuite() {
    std::string pattern = (fs::temp_directory_path() / "srslam_frame_faults_XXXXXX").string();
    ASSERT_NE(mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
    rendered_ = cached_render("frame_faults_loop150", {"--scenario", "loop", "--render", "--frames", std::to_string(kFrames),
                                                       "--seed", "1", "--image-width", "320", "--image-height", "240",
                                                       "--procedural-textures"});
    ASSERT_FALSE(rendered_.empty()) << "srslam simulate --render failed";
  }
  static void TearDownTestSuite() {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }

  // Runs srslam; for a `run`, reads back its summary and submaps.
  static Finished run(const std::string& name, const std::vector<std::string>& args) {
    const std::string out_path = (dir_ / (name + ".stdout")).string(), err_path = (dir_ / (name + ".stderr")).string();
    Finished r;
    const pid_t pid = spawn_process(SRSLAM_BINARY, args, out_path, err_path);
    if (pid < 0) {
      ADD_FAILURE() << "cannot start " << SRSLAM_BINARY;
      return r;
    }
    const int status = wait_for_process(pid);
    if (status != -1 && WIFSIGNALED(status)) ADD_FAILURE() << name << ": killed by signal " << WTERMSIG(status);
    r.code = status != -1 && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.err = contents(err_path);
    if (args.front() == "run" && r.code == 0) {
      r.summary = nlohmann::json::parse(contents(dir_ / name / "summary.json"));
      for (const std::string& file : list_submap_files((dir_ / name / "submaps").string()))
        r.submaps.push_back(read_submap(file));
    }
    return r;
  }

  static Finished run_with_fault(const std::string& name, const std::string& fault) {
    std::vector<std::string> args{"run", "--input", rendered_, "--out", (dir_ / name).string(),
                                  "--deterministic"};
    if (!fault.empty()) {
      args.push_back("--inject-frame-fault");
      args.push_back(fault);
    }
    return run(name, args);
  }

  // Whether a submap ends between `from` and `to` (frames of the run, inclusive), or ends as lost.
  static bool submap_ends_within(const Finished& r, long from, long to) {
    for (const Submap& s : r.submaps)
      if (s.closed_by_lost_track || (s.last_frame >= from && s.last_frame <= to && s.last_frame + 1 < r.summary["frames"].get<long>()))
        return true;
    return false;
  }

  static fs::path dir_;
  static std::string rendered_;
};

fs::path FrameFaultRun::dir_;
std::string FrameFaultRun::rendered_;

// The submap ends at the fault (lost after 10 untracked frames, `lost_after_untracked_frames`)
// and the run completes: exit 0, `completed: true`, every frame accounted for.
void expect_fault_ends_submap(const std::string& kind, long count, long frames_delivered) {
  SCOPED_TRACE(kind);
  const std::string fault = kind + ":" + std::to_string(FrameFaultRun::kFirst) + ":" + std::to_string(count);
  const Finished r = FrameFaultRun::run_with_fault(kind, fault);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(r.summary.value("completed", false), true);
  EXPECT_EQ(r.summary.value("frames", 0L), frames_delivered);
  ASSERT_TRUE(r.summary.contains("frame_faults"));
  EXPECT_EQ(r.summary["frame_faults"][0]["kind"], kind);
  // In the run's own frame numbers a drop is at kFirst, the other faults cover [kFirst, kFirst + count).
  const long last = FrameFaultRun::kFirst + (kind == "drop" ? 0 : count) + 15;
  EXPECT_TRUE(FrameFaultRun::submap_ends_within(r, FrameFaultRun::kFirst - 1, last))
      << r.submaps.size() << " submaps; none ends in frames " << FrameFaultRun::kFirst - 1 << ".." << last;
  EXPECT_GE(r.submaps.size(), 2u);
}

TEST_F(FrameFaultRun, WithoutFaultsNoSubmapEndsThere) {
  const Finished r = run_with_fault("clean", "");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(r.summary.contains("frame_faults"));
  EXPECT_FALSE(submap_ends_within(r, kFirst - 1, kFirst + 30 + 15));  // so the faults below are what ends them
}

TEST_F(FrameFaultRun, BlankFramesEndTheSubmap) { expect_fault_ends_submap("blank", 20, kFrames); }
// A second of frames missing: the constant-velocity prediction either carries the filter over
// the gap (it re-acquires its features within a few frames) or the submap ends as lost there.
// Which one happens depends on how well the map knew its depths; either way the run completes
// and nothing after the gap is lost.
TEST_F(FrameFaultRun, ThirtyDroppedFramesAreBridgedOrEndTheSubmap) {
  const Finished r = run_with_fault("drop", "drop:" + std::to_string(kFirst) + ":30");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.summary.value("completed", false), true);
  EXPECT_EQ(r.summary.value("frames", 0L), kFrames - 30);
  const long untracked = r.summary.value("frames", 0L) - r.summary.value("frames_tracked", 0L);
  const bool bridged = r.submaps.size() == 1 && untracked <= 10;
  EXPECT_TRUE(bridged || submap_ends_within(r, kFirst - 1, kFirst + 15))
      << r.submaps.size() << " submaps, " << untracked << " frames untracked";
  EXPECT_LE(untracked, 15);
}
TEST_F(FrameFaultRun, HeavyBlurEndsTheSubmap) { expect_fault_ends_submap("blur", 20, kFrames); }
TEST_F(FrameFaultRun, OcclusionEndsTheSubmap) { expect_fault_ends_submap("occlude", 20, kFrames); }

// The global layer links the submaps started after the fault back to the map before it when
// the place is seen again (appearance loops): 700 frames, a lap and a sixth, blank frames in
// the first lap, and a loop edge from a submap after the fault to one before it.
TEST_F(FrameFaultRun, LostTrackSubmapIsLinkedBackWhenThePlaceIsSeenAgain) {
  const std::string lap = cached_render("frame_faults_loop700", {"--scenario", "loop", "--render", "--frames", "700",
                                                                 "--seed", "1", "--image-width", "320", "--image-height",
                                                                 "240", "--procedural-textures"});
  ASSERT_FALSE(lap.empty());
  const Finished r = run("relink", {"run", "--input", lap, "--out", (dir_ / "relink").string(), "--deterministic",
                                    "--inject-frame-fault", "blank:300:20"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.summary.value("completed", false), true);
  long first_after_fault = -1;
  bool lost = false;
  for (const Submap& m : r.submaps) {
    lost = lost || (m.closed_by_lost_track && m.last_frame >= 300 && m.last_frame <= 335);
    if (m.first_frame >= 300 && first_after_fault < 0) first_after_fault = m.id;
  }
  EXPECT_TRUE(lost) << "no submap ended as lost at the fault";
  ASSERT_GE(first_after_fault, 1);
  bool linked = false;
  for (const nlohmann::json& e : r.summary["loop_edges"])
    linked = linked || (e["new_submap"].get<long>() >= first_after_fault && e["old_submap"].get<long>() < first_after_fault);
  EXPECT_TRUE(linked) << r.summary["loop_edges"].dump();
}

}  // namespace
}  // namespace srslam
