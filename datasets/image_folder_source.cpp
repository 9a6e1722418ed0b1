#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <vector>

#include "common/calibration_io.hpp"
#include "common/error.hpp"
#include "datasets/image_sequence_source.hpp"
#include "datasets/layout_sources.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

std::string lower_extension(const std::string& name) {
  std::string ext = fs::path(name).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

bool all_digits(const std::string& text) {
  return !text.empty() &&
         std::all_of(text.begin(), text.end(), [](unsigned char c) { return std::isdigit(c); });
}

// The time a file name carries, if it carries one (see open_image_folder for the rule).
bool timestamp_from_stem(const std::string& stem, double* seconds) {
  const size_t dot = stem.find('.');
  if (dot == std::string::npos) {
    if (stem.size() < 16 || !all_digits(stem)) return false;
    *seconds = std::strtod(stem.c_str(), nullptr) * 1e-9;
    return true;
  }
  if (!all_digits(stem.substr(0, dot)) || !all_digits(stem.substr(dot + 1))) return false;
  *seconds = std::strtod(stem.c_str(), nullptr);
  return true;
}

}  // namespace

bool is_image_file_name(const std::string& name) {
  static const char* const kExtensions[] = {".png", ".jpg", ".jpeg", ".bmp", ".tif",
                                            ".tiff", ".pgm", ".ppm", ".pnm", ".webp"};
  const std::string ext = lower_extension(name);
  return std::any_of(std::begin(kExtensions), std::end(kExtensions),
                     [&](const char* e) { return ext == e; });
}

bool is_video_file_name(const std::string& name) {
  static const char* const kExtensions[] = {".mp4", ".m4v", ".mov", ".avi",
                                            ".mkv", ".webm", ".mpg", ".mpeg"};
  const std::string ext = lower_extension(name);
  return std::any_of(std::begin(kExtensions), std::end(kExtensions),
                     [&](const char* e) { return ext == e; });
}

std::unique_ptr<FrameSource> open_image_folder(const std::string& dir,
                                               const FrameSourceOptions& options) {
  SourceInfo info;
  info.kind = SourceKind::image_folder;
  info.path = dir;
  std::vector<fs::path> images;
  long entries_seen = 0;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
    ++entries_seen;
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.' || !entry.is_regular_file()) continue;
    if (is_image_file_name(name)) {
      images.push_back(entry.path());
    } else {
      ++info.skipped_files;
    }
  }
  if (error) throw InputError(dir + ": cannot list folder (" + error.message() + ")");
  if (entries_seen == 0) throw InputError(dir + ": empty folder");
  if (images.empty()) {
    throw InputError(dir + ": no image files (" + std::to_string(info.skipped_files) +
                     " other files skipped)");
  }
  std::sort(images.begin(), images.end());

  const std::string calib = (fs::path(dir) / "calib.yaml").string();
  if (fs::is_regular_file(calib)) {
    info.calibration = read_calibration(calib);
    info.calibration_path = calib;
  }
  info.fps = options.fps > 0 ? options.fps : (info.calibration ? info.calibration->fps : 30.0);

  std::vector<ImageEntry> entries(images.size());
  bool named_times = true;
  for (size_t i = 0; i < images.size(); ++i) {
    entries[i].path = images[i].string();
    named_times = named_times && timestamp_from_stem(images[i].stem().string(), &entries[i].timestamp_s);
  }
  if (named_times) {
    // Sorting by name equals sorting by time only for names of equal width.
    std::stable_sort(entries.begin(), entries.end(), [](const ImageEntry& a, const ImageEntry& b) {
      return a.timestamp_s < b.timestamp_s;
    });
    for (size_t i = 1; i < entries.size(); ++i) {
      if (!(entries[i].timestamp_s > entries[i - 1].timestamp_s)) {
        throw InputError(entries[i].path + ": same time as " + entries[i - 1].path +
                         " (timestamps are taken from the file names)");
      }
    }
    info.timestamps = TimestampOrigin::file_names;
  } else {
    for (size_t i = 0; i < entries.size(); ++i) entries[i].timestamp_s = static_cast<double>(i) / info.fps;
    info.timestamps = TimestampOrigin::fps;
  }
  return open_image_sequence(std::move(entries), std::move(info), options.rescale_calibration);
}

}  // namespace srslam
