#pragma once
// A rendered dataset made once per build of the srslam executable and shared by the tests
// (and the test processes ctest starts one per test) that only read it. It lives under
// SRSLAM_TEST_CACHE (the build tree), named after the render and the executable's size and
// time, so a rebuilt renderer makes a fresh one; it is rendered into a private folder first
// and renamed into place, so concurrent tests never see a partial one.
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "tests/support/process_support.hpp"

namespace srslam {

// The folder `srslam simulate <simulate_args> --out FOLDER` writes; "" when rendering failed.
inline std::string cached_render(const std::string& name, const std::vector<std::string>& simulate_args) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const auto stamp = fs::last_write_time(SRSLAM_BINARY, ec).time_since_epoch().count();
  const fs::path root = SRSLAM_TEST_CACHE;
  const fs::path final_dir =
      root / (name + "-" + std::to_string(fs::file_size(SRSLAM_BINARY, ec)) + "-" + std::to_string(stamp));
  if (fs::is_directory(final_dir)) return final_dir.string();
  fs::create_directories(root, ec);
  const fs::path work = root / (name + ".partial." + std::to_string(::getpid()));
  fs::remove_all(work, ec);
  fs::create_directories(work, ec);
  std::vector<std::string> args{"simulate"};
  args.insert(args.end(), simulate_args.begin(), simulate_args.end());
  args.push_back("--out");
  args.push_back((work / "data").string());
  const pid_t pid = spawn_process(SRSLAM_BINARY, args, (work / "stdout").string(), (work / "stderr").string());
  const int status = pid < 0 ? -1 : wait_for_process(pid);
  if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    fs::remove_all(work, ec);
    return "";
  }
  fs::rename(work / "data", final_dir, ec);  // fails when another process was first: use its copy
  fs::remove_all(work, ec);
  return fs::is_directory(final_dir) ? final_dir.string() : "";
}

}  // namespace srslam
