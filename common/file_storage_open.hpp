#pragma once
// Opening a settings file (calibration, run config, EuRoC sensor.yaml) with cv::FileStorage
// without handing it input its parsers are known to crash on. OpenCV 4.6's XML parser
// dereferences a null pointer on a damaged header (fuzz_calibration found `<?xml vern=` with
// a NUL byte), so files are read as YAML or JSON only, chosen by their first character, and
// text with a NUL byte is refused before any parser sees it. Its YAML parser also loops forever
// on a damaged "%YAML" directive line, so that line must be well formed.
#include <opencv2/core.hpp>
#include <string>

namespace srslam {

// Opens `path` for reading into `storage`. Throws InputError "PATH: <what>: ..." when the file
// is missing, not text, XML, or refused by the parser (OpenCV's exceptions included).
void open_settings_storage(cv::FileStorage& storage, const std::string& path, const std::string& what);

}  // namespace srslam
