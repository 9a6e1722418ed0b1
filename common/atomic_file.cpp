#include "common/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "common/error.hpp"

namespace srslam {

namespace {

// Test-only hook (docs/reliability.md): SRSLAM_FAIL_WRITE_AFTER=N makes every atomic write
// after the first N of the process fail as a full disk would (ENOSPC), before anything of it
// reaches the target. Unset or not a number: no effect.
bool injected_write_failure() {
  static const long limit = [] {
    const char* text = std::getenv("SRSLAM_FAIL_WRITE_AFTER");
    if (!text || !*text) return -1L;
    char* end = nullptr;
    const long n = std::strtol(text, &end, 10);
    return *end == '\0' && n >= 0 ? n : -1L;
  }();
  static std::atomic<long> writes{0};
  return limit >= 0 && writes.fetch_add(1) >= limit;
}

}  // namespace

void write_file_atomically(const std::string& path, const std::string& content) {
  if (injected_write_failure())
    throw InputError(path + ": write failed: " + std::strerror(ENOSPC) + " (injected by SRSLAM_FAIL_WRITE_AFTER)");
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw InputError(path + ": cannot write: " + std::strerror(errno));
  size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string why = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      throw InputError(path + ": write failed: " + why);
    }
    done += static_cast<size_t>(n);
  }
  // Without the fsync a crash after the rename can leave an empty file under the final name.
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw InputError(path + ": flush failed: " + why);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw InputError(path + ": rename failed: " + why);
  }
}

void ensure_directory(const std::string& path) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec || !std::filesystem::is_directory(path))
    throw InputError(path + ": cannot create output folder" + (ec ? ": " + ec.message() : ""));
}

}  // namespace srslam
