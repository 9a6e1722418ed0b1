#pragma once
// Settings files are YAML (or JSON) read with cv::FileStorage, like the calibration files. A key
// may sit in a section: `submap.max_features` is `max_features` in the mapping `submap:`
//   submap:
//     max_features: 60
// (a flat `submap.max_features: 60` is the same key). Every component asks for its own keys;
// once all have asked, finish() rejects any key nobody asked for, inside a section or not, so a
// typo never silently becomes a default.
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

namespace cv {
class FileStorage;
class FileNode;
}  // namespace cv

namespace srslam {

class ConfigReader {
 public:
  // An empty path gives a reader with no keys (all defaults). Throws InputError for a
  // missing or unparsable file, and for a key written twice (flat and in its section).
  explicit ConfigReader(const std::string& path);
  ~ConfigReader();

  double get_double(const std::string& key, double default_value);
  int get_int(const std::string& key, int default_value);
  bool get_bool(const std::string& key, bool default_value);
  std::string get_string(const std::string& key, const std::string& default_value);

  // Throws InputError "PATH: key 'KEY' WHY" when the file has `key` (a key that is no longer
  // read, with what to write instead).
  void refuse_key(const std::string& key, const std::string& why) const;

  // Throws InputError naming the first key that no component read.
  void finish() const;

  // Every key of the file, sections flattened to dotted names, sorted.
  std::vector<std::string> keys() const;

  const std::string& path() const { return path_; }

 private:
  const cv::FileNode& node(const std::string& key) const;
  void add_keys(const cv::FileNode& map, const std::string& prefix);

  std::string path_;
  std::unique_ptr<cv::FileStorage> fs_;
  std::map<std::string, std::unique_ptr<cv::FileNode>> present_;
  std::set<std::string> used_;
};

}  // namespace srslam
