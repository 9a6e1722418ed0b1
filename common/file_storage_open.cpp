#include "common/file_storage_open.hpp"

#include <filesystem>
#include <fstream>
#include <iterator>

#include "common/error.hpp"

namespace srslam {
namespace {

// "%YAML:1.0" or "%YAML 1.2", optionally followed by blanks. OpenCV 4.6's YAML parser loops
// forever on some files whose directive runs into the first key ("%YAML:1.Mkey: …", found by
// fuzz_calibration), so anything else starting with '%' is refused before it gets there.
bool well_formed_yaml_directive(const std::string& line) {
  size_t i = 5;
  if (line.compare(0, 5, "%YAML") != 0 || i >= line.size() || (line[i] != ':' && line[i] != ' ')) return false;
  ++i;
  const auto digits = [&] {
    const size_t from = i;
    while (i < line.size() && line[i] >= '0' && line[i] <= '9') ++i;
    return i > from;
  };
  if (!digits() || i >= line.size() || line[i] != '.') return false;
  ++i;
  if (!digits()) return false;
  return line.find_first_not_of(" \t\r", i) == std::string::npos;
}

}  // namespace

void open_settings_storage(cv::FileStorage& storage, const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw InputError(path + ": cannot open " + what + ": no such file");
  if (!std::filesystem::is_regular_file(path, ec)) throw InputError(path + ": cannot open " + what + ": not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open " + what);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path + ": cannot read " + what);
  const size_t nul = text.find('\0');
  if (nul != std::string::npos)
    throw InputError(path + ": " + what + " is not a text file (a NUL byte at offset " + std::to_string(nul) + ")");
  // OpenCV skips a UTF-8 byte order mark before guessing the format; so do we, so that it can
  // never see an XML header we did not.
  if (text.compare(0, 3, "\xEF\xBB\xBF") == 0) text.erase(0, 3);
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] == '<')
    throw InputError(path + ": " + what + " looks like XML, which is not read; write it as YAML or JSON");
  if (text.compare(0, 1, "%") == 0 && !well_formed_yaml_directive(text.substr(0, text.find('\n'))))
    throw InputError(path + ": " + what + ": the first line is not a YAML directive like '%YAML:1.0'");
  const bool json = first != std::string::npos && text[first] == '{';
  // OpenCV reads YAML from memory only after its directive (otherwise it says no more than
  // "Unsupported file storage format"), and Kalibr, ROS and most YAML writers leave it out:
  // such a file gets the directive it lacks.
  if (!json && text.compare(0, 5, "%YAML") != 0) text.insert(0, "%YAML:1.0\n");
  int format = cv::FileStorage::FORMAT_YAML;
  if (json) {
    // OpenCV takes JSON only when '{' is the very first byte and the format is left to it.
    text.erase(0, first);
    format = cv::FileStorage::FORMAT_AUTO;
  }
  bool opened = false;
  try {
    // From memory: the bytes checked are the bytes parsed, even if the file changes meanwhile.
    opened = storage.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | format);
  } catch (const cv::Exception& e) {
    throw InputError(path + ": not a valid YAML/JSON " + what + " (OpenCV: " + e.err + ")");
  } catch (const std::exception& e) {
    // OpenCV's parser lets some damaged input out as a standard exception: std::length_error
    // for "%YAML:1.0\n :".
    throw InputError(path + ": not a valid YAML/JSON " + what + " (OpenCV: " + e.what() + ")");
  }
  if (!opened) throw InputError(path + ": cannot open " + what);
}

}  // namespace srslam
