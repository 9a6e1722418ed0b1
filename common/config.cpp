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
  if (root.isMap()) add_keys(root, "");  // keys() of an empty document's root throws a cv::Exception
}

ConfigReader::~ConfigReader() = default;

void ConfigReader::add_keys(const cv::FileNode& map, const std::string& prefix) {
  for (const std::string& name : map.keys()) {
    const cv::FileNode child = map[name];
    const std::string key = prefix + name;
    if (child.isMap()) {  // a section; an empty one ("submap: {}") holds no key
      if (!child.empty()) add_keys(child, key + ".");
      continue;
    }
    if (present_.count(key)) throw InputError(path_ + ": key '" + key + "' is given twice");
    present_.emplace(key, std::make_unique<cv::FileNode>(child));
  }
}

const cv::FileNode& ConfigReader::node(const std::string& key) const { return *present_.at(key); }

double ConfigReader::get_double(const std::string& key, double default_value) {
  used_.insert(key);
  if (!present_.count(key)) return default_value;
  const cv::FileNode& n = node(key);
  if (!n.isReal() && !n.isInt()) throw InputError(path_ + ": key '" + key + "': not a number");
  const double v = static_cast<double>(n);
  if (!std::isfinite(v)) throw InputError(path_ + ": key '" + key + "': not a finite number");
  return v;
}

int ConfigReader::get_int(const std::string& key, int default_value) {
  used_.insert(key);
  if (!present_.count(key)) return default_value;
  const cv::FileNode& n = node(key);
  if (!n.isInt()) throw InputError(path_ + ": key '" + key + "': not an integer");
  return static_cast<int>(n);
}

bool ConfigReader::get_bool(const std::string& key, bool default_value) {
  used_.insert(key);
  if (!present_.count(key)) return default_value;
  const cv::FileNode& n = node(key);
  if (n.isInt()) {
    // Only 0 and 1, as the message below says: a 2 or -1 is more likely a misplaced number.
    const int i = static_cast<int>(n);
    if (i == 0 || i == 1) return i == 1;
  }
  if (n.isString()) {
    const std::string s = static_cast<std::string>(n);
    if (s == "true") return true;
    if (s == "false") return false;
  }
  throw InputError(path_ + ": key '" + key + "': not a boolean (true/false/0/1)");
}

std::string ConfigReader::get_string(const std::string& key, const std::string& default_value) {
  used_.insert(key);
  if (!present_.count(key)) return default_value;
  const cv::FileNode& n = node(key);
  if (!n.isString()) throw InputError(path_ + ": key '" + key + "': not a string");
  return static_cast<std::string>(n);
}

void ConfigReader::refuse_key(const std::string& key, const std::string& why) const {
  if (present_.count(key)) throw InputError(path_ + ": key '" + key + "' " + why);
}

void ConfigReader::finish() const {
  for (const auto& [key, n] : present_)
    if (!used_.count(key)) throw InputError(path_ + ": unknown key '" + key + "'");
}

std::vector<std::string> ConfigReader::keys() const {
  std::vector<std::string> out;
  for (const auto& [key, n] : present_) out.push_back(key);
  return out;
}

}  // namespace srslam
