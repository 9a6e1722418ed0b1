// ConfigReader: typed keys with defaults, and every mistake in a settings file reported as an
// InputError naming the file and the key.
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include <gtest/gtest.h>

#include "common/config.hpp"
#include "common/error.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;


const char* const kSettings =
    "%YAML:1.0\n"
    "filter.sigma_acc_mps2: 1.5\n"
    "filter.max_iterations: 7\n"
    "filter.whole_real: 3.0\n"
    "run.verbose: true\n"
    "run.quiet: false\n"
    "run.one: 1\n"
    "run.zero: 0\n"
    "run.two: 2\n"
    "run.name: \"tumble\"\n"
    "run.bare_word: maybe\n"
    "run.not_finite: .nan\n";

class Config : public TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    settings_ = write("settings.yaml", kSettings);
  }
  std::string write(const std::string& name, const std::string& text) const { return write_text(name, text); }

  std::string settings_;
};

TEST_F(Config, ReadsKnownKeysOfEachType) {
  ConfigReader c(settings_);
  EXPECT_EQ(c.path(), settings_);
  EXPECT_EQ(c.get_double("filter.sigma_acc_mps2", -1.0), 1.5);
  EXPECT_EQ(c.get_double("filter.max_iterations", -1.0), 7.0);  // an integer is a number too
  EXPECT_EQ(c.get_int("filter.max_iterations", -1), 7);
  EXPECT_EQ(c.get_bool("run.verbose", false), true);
  EXPECT_EQ(c.get_bool("run.quiet", true), false);
  EXPECT_EQ(c.get_bool("run.one", false), true);
  EXPECT_EQ(c.get_bool("run.zero", true), false);
  EXPECT_EQ(c.get_string("run.name", "grid"), "tumble");
  EXPECT_EQ(c.get_string("run.bare_word", ""), "maybe");
}

TEST_F(Config, AbsentKeysGiveDefaults) {
  ConfigReader c(settings_);
  EXPECT_EQ(c.get_double("filter.absent", 2.25), 2.25);
  EXPECT_EQ(c.get_int("filter.absent_int", -42), -42);
  EXPECT_EQ(c.get_bool("run.absent", true), true);
  EXPECT_EQ(c.get_bool("run.absent", false), false);
  EXPECT_EQ(c.get_string("run.absent_name", "loop"), "loop");
}

TEST_F(Config, FinishAcceptsWhenEveryKeyWasRead) {
  const std::string path = write("small.yaml", "%YAML:1.0\na.x: 1.0\nb.y: 2\n");
  ConfigReader c(path);
  EXPECT_EQ(c.get_double("a.x", 0.0), 1.0);
  EXPECT_EQ(c.get_int("b.y", 0), 2);
  EXPECT_EQ(c.get_int("c.absent", 3), 3);
  EXPECT_NO_THROW(c.finish());
}

TEST_F(Config, FinishNamesTheUnknownKey) {
  const std::string path = write("typo.yaml", "%YAML:1.0\nfilter.sigma_acc_mps2: 1.0\nfilter.sigma_acc_mps: 2.0\n");
  ConfigReader c(path);
  EXPECT_EQ(c.get_double("filter.sigma_acc_mps2", 0.0), 1.0);
  const std::string e = input_error_of([&] { c.finish(); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("'filter.sigma_acc_mps'"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown"), std::string::npos) << e;
}

TEST_F(Config, WrongTypesNameTheKey) {
  ConfigReader c(settings_);
  const auto expect_names = [&](const std::string& key, const std::function<void()>& call) {
    SCOPED_TRACE("key " + key);
    const std::string e = input_error_of(call);
    EXPECT_NE(e.find(settings_), std::string::npos) << e;
    EXPECT_NE(e.find("'" + key + "'"), std::string::npos) << e;
  };
  expect_names("run.name", [&] { c.get_double("run.name", 0.0); });
  expect_names("run.not_finite", [&] { c.get_double("run.not_finite", 0.0); });
  expect_names("filter.sigma_acc_mps2", [&] { c.get_int("filter.sigma_acc_mps2", 0); });
  expect_names("filter.whole_real", [&] { c.get_int("filter.whole_real", 0); });
  expect_names("run.name", [&] { c.get_int("run.name", 0); });
  expect_names("run.bare_word", [&] { c.get_bool("run.bare_word", false); });
  expect_names("filter.sigma_acc_mps2", [&] { c.get_bool("filter.sigma_acc_mps2", false); });
  expect_names("run.two", [&] { c.get_bool("run.two", false); });  // only 0 and 1 are booleans
  expect_names("filter.max_iterations", [&] { c.get_string("filter.max_iterations", ""); });
}

TEST_F(Config, UnparsableFileNamesThePath) {
  const std::string path = write("broken.yaml", "%YAML:1.0\nfilter.a: [1.0, 2.0\nfilter.b: {x: 1\n");
  const std::string e = input_error_of([&] { ConfigReader c(path); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
}

TEST_F(Config, TopLevelSequenceNamesThePath) {
  const std::string path = write("list.yaml", "%YAML:1.0\n- 1\n- 2\n");
  const std::string e = input_error_of([&] { ConfigReader c(path); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
}

TEST_F(Config, MissingFileNamesThePath) {
  const std::string path = (dir_ / "absent.yaml").string();
  const std::string e = input_error_of([&] { ConfigReader c(path); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
}

// Found by fuzz_config: an empty document made keys() throw a cv::Exception, and a damaged
// key made OpenCV's parser throw std::length_error; neither was an InputError.
TEST_F(Config, EmptyDocumentGivesDefaults) {
  ConfigReader c(write("empty.yaml", "%YAML:1.0\n"));
  EXPECT_EQ(c.get_double("filter.sigma_acc_mps2", 0.5), 0.5);
  EXPECT_NO_THROW(c.finish());
}

TEST_F(Config, ParserFailureOutsideOpenCvExceptionsNamesThePath) {
  const std::string path = write("damaged_key.yaml", "%YAML:1.\n{ :");
  const std::string e = input_error_of([&] { ConfigReader c(path); });
  EXPECT_EQ(e.rfind(path + ": ", 0), 0u) << e;
}

TEST_F(Config, EmptyPathGivesDefaults) {
  ConfigReader c("");
  EXPECT_EQ(c.path(), "");
  EXPECT_EQ(c.get_double("filter.sigma_acc_mps2", 0.5), 0.5);
  EXPECT_EQ(c.get_int("filter.max_iterations", 10), 10);
  EXPECT_EQ(c.get_bool("run.verbose", true), true);
  EXPECT_EQ(c.get_string("run.name", "grid"), "grid");
  EXPECT_NO_THROW(c.finish());
}

}  // namespace
}  // namespace srslam
