#include "common/config.hpp"

#include <cmath>
#include <opencv2/core.hpp>

#include "common/error.hpp"
#include "common/file_storage_open.hpp"

namespace srslam {

ConfigReader::ConfigReader(const std::string& path) : path_(path) {
  if (path.empty()) return;
  fs_ = std::make_unique<cv::FileStorage>();
  open_settings_storage(*fs_, path, "config file");
  const cv::FileNode root = fs_->root();
  if (!root.isMap() && !root.empty()) throw InputError(path + ": top level must be a map of keys");
  if (root.isMap())  // keys() of an empty document's root throws a cv::Exception
    for (const std::string& key : root.keys()) present_.insert(key);
}

ConfigReader::~ConfigReader() = default;

double ConfigReader::get_double(const std::string& key, double default_value) {
  used_.insert(key);
  if (!present_.count(key)) return default_value;
  const cv::FileNode node = (*fs_)[key];
  if (!node.isReal() && !node.isInt())
    throw InputError(path_ + ": key '" + key + "': not a number");
  const double v = static_cast<double>(node);
  if (!std::isfinite(v)) throw InputError(path_ + ": key '" + key + "': not a finite number");
  return v;
}

int ConfigReader::get_int(const std::string& key, int default_value) {
  used_.insert(key);
  if (!present_.count(key)) return default_value;
  const cv::FileNode node = (*fs_)[key];
  if (!node.isInt()) throw InputError(path_ + ": key '" + key + "': not an integer");
  return static_cast<int>(node);
}

bool ConfigReader::get_bool(const std::string& key, bool default_value) {
  used_.insert(key);
  if (!present_.count(key)) return default_value;
  const cv::FileNode node = (*fs_)[key];
  if (node.isInt()) {
    // Only 0 and 1, as the message below says: a 2 or -1 is more likely a misplaced number.
    const int i = static_cast<int>(node);
    if (i == 0 || i == 1) return i == 1;
  }
  if (node.isString()) {
    const std::string s = static_cast<std::string>(node);
    if (s == "true") return true;
    if (s == "false") return false;
  }
  throw InputError(path_ + ": key '" + key + "': not a boolean (true/false/0/1)");
}

std::string ConfigReader::get_string(const std::string& key, const std::string& default_value) {
  used_.insert(key);
  if (!present_.count(key)) return default_value;
  const cv::FileNode node = (*fs_)[key];
  if (!node.isString()) throw InputError(path_ + ": key '" + key + "': not a string");
  return static_cast<std::string>(node);
}

void ConfigReader::finish() const {
  for (const std::string& key : present_)
    if (!used_.count(key)) throw InputError(path_ + ": key '" + key + "': unknown setting");
}

}  // namespace srslam
