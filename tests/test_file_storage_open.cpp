// Settings files reach cv::FileStorage only as YAML or JSON text: the input that crashed
// OpenCV's XML parser (found by fuzz_calibration) and the other refusals each give one
// InputError naming the file; YAML and JSON still parse.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "common/error.hpp"
#include "common/file_storage_open.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

class SettingsStorage : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("srslam_storage_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& bytes) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path, std::ios::binary) << bytes;
    return path;
  }
  // The message of the InputError open_settings_storage throws, or "" when it opens.
  std::string refusal(const std::string& path) {
    cv::FileStorage storage;
    try {
      open_settings_storage(storage, path, "test file");
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

TEST_F(SettingsStorage, CrashingXmlHeaderIsRefusedBeforeOpenCv) {
  const std::string path = write("crash.yaml", std::string("<?xml vern=\0", 12));
  const std::string m = refusal(path);
  EXPECT_NE(m.find(path), std::string::npos) << m;
  EXPECT_NE(m.find("NUL byte at offset 11"), std::string::npos) << m;
}

TEST_F(SettingsStorage, XmlIsRefusedByName) {
  const std::string path = write("c.xml", "\n  <?xml version=\"1.0\"?>\n<opencv_storage><fx>1</fx></opencv_storage>\n");
  EXPECT_NE(refusal(path).find("looks like XML"), std::string::npos);
  // Behind a byte order mark, which OpenCV skips before it guesses the format.
  const std::string bom = write("bom.yaml", "\xEF\xBB\xBF<?xml version=\"1.0\"?>\n<opencv_storage/>\n");
  EXPECT_NE(refusal(bom).find("looks like XML"), std::string::npos);
}

TEST_F(SettingsStorage, MissingAndFolderAreRefused) {
  EXPECT_NE(refusal((dir_ / "none.yaml").string()).find("no such file"), std::string::npos);
  EXPECT_NE(refusal(dir_.string()).find("not a regular file"), std::string::npos);
}

TEST_F(SettingsStorage, YamlAndJsonParse) {
  cv::FileStorage yaml;
  open_settings_storage(yaml, write("a.yaml", "%YAML:1.0\nfx: 412.5\n"), "test file");
  EXPECT_EQ(static_cast<double>(yaml["fx"]), 412.5);
  cv::FileStorage json;
  open_settings_storage(json, write("a.json", "  {\"fx\": 7.25}\n"), "test file");
  EXPECT_EQ(static_cast<double>(json["fx"]), 7.25);
}

// YAML without its directive (as Kalibr and ROS write it) is read as YAML; an empty file and
// a comment alone open with no keys, which the reader of each file then names as missing.
TEST_F(SettingsStorage, YamlWithoutItsDirectiveIsReadAsYaml) {
  cv::FileStorage plain;
  open_settings_storage(plain, write("plain.yaml", "linearity_threshold: 0.1\ncam0:\n  resolution: [752, 480]\n"),
                        "test file");
  EXPECT_DOUBLE_EQ(static_cast<double>(plain["linearity_threshold"]), 0.1);
  EXPECT_EQ(plain["cam0"]["resolution"].size(), 2u);
  for (const std::string& bytes : {std::string(), std::string("# only a comment\n")}) {
    SCOPED_TRACE(bytes);
    cv::FileStorage empty;
    open_settings_storage(empty, write("empty.yaml", bytes), "test file");
    EXPECT_TRUE(empty["linearity_threshold"].isNone());
  }
}

// Found by fuzz_calibration: OpenCV's YAML parser never returned on this file.
TEST_F(SettingsStorage, DamagedYamlDirectiveIsRefusedBeforeOpenCvLoopsOnIt) {
  const std::string path = write("loop.yaml",
                                 "%YAML:1.Mtype_idL:1ix: !!opencv-\n   rows: 3\n   cols: 3\n   dt: f\n"
                                 "   data: [ 458.654, 0., 367.215, 0., 457.296, 248.375, 0.,10., 1. ]\nd.\n-");
  EXPECT_NE(refusal(path).find("not a YAML directive"), std::string::npos);
  cv::FileStorage ok;
  open_settings_storage(ok, write("ok.yaml", "%YAML 1.2  \r\nfx: 2\n"), "test file");
  EXPECT_EQ(static_cast<double>(ok["fx"]), 2.0);
}

TEST_F(SettingsStorage, DamagedYamlIsAnInputError) {
  const std::string path = write("bad.yaml", "%YAML:1.0\n :");
  const std::string m = refusal(path);
  EXPECT_NE(m.find(path), std::string::npos) << m;
}

}  // namespace
}  // namespace srslam
