#pragma once
// Where the shared data for tests lives (docs/architecture.md): SRSLAM_DATA, else
// ../shared/datasets beside the source tree. A test whose data is absent skips, saying so.
#include <cstdlib>
#include <string>

namespace srslam {

inline std::string shared_data_dir() {
  if (const char* from_env = std::getenv("SRSLAM_DATA")) return from_env;
  return std::string(SRSLAM_SOURCE_DIR) + "/../shared/datasets";
}

}  // namespace srslam
