#pragma once
// Running the srslam executable from a test as a user would, without a shell: stdin from
// /dev/null, stdout and stderr to files. Started and waited for separately, so that a test
// can also kill it mid-run.
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <string>
#include <vector>

extern char** environ;

namespace srslam {

// Starts `binary` with exactly `args`; returns its pid, or -1 when it cannot be started.
inline pid_t spawn_process(const std::string& binary, const std::vector<std::string>& args,
                           const std::string& stdout_path, const std::string& stderr_path) {
  std::vector<std::string> argv_text{binary};
  argv_text.insert(argv_text.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_text) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  return spawned == 0 ? pid : -1;
}

// Waits for `pid`; returns waitpid's status, or -1 when waiting failed. `usage`, when given,
// receives the child's own resource use (ru_maxrss: its peak resident set, in kB).
inline int wait_for_process(pid_t pid, struct rusage* usage = nullptr) {
  int status = 0;
  pid_t waited = 0;
  struct rusage ignored;
  do {
    waited = wait4(pid, &status, 0, usage ? usage : &ignored);
  } while (waited < 0 && errno == EINTR);
  return waited == pid ? status : -1;
}

}  // namespace srslam
