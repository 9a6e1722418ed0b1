#pragma once
// Settings files are YAML read with cv::FileStorage, like the calibration files, with flat
// dotted keys ("filter.sigma_acc_mps2: 1.0"). Every component asks for its own keys; once all
// have asked, finish() rejects any key nobody asked for, so a typo never silently becomes a default.
#include <memory>
#include <set>
#include <string>

namespace cv {
class FileStorage;
}

namespace srslam {

class ConfigReader {
 public:
  // An empty path gives a reader with no keys (all defaults). Throws InputError for a
  // missing or unparsable file.
  explicit ConfigReader(const std::string& path);
  ~ConfigReader();

  double get_double(const std::string& key, double default_value);
  int get_int(const std::string& key, int default_value);
  bool get_bool(const std::string& key, bool default_value);
  std::string get_string(const std::string& key, const std::string& default_value);

  // Throws InputError naming the first key that no component read.
  void finish() const;

  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::unique_ptr<cv::FileStorage> fs_;
  std::set<std::string> present_;
  std::set<std::string> used_;
};

}  // namespace srslam
