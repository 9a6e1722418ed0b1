#pragma once
// What the fuzz targets share. Most readers only take a path, so each fuzzing process gets a
// private scratch folder (on /dev/shm when it exists, so a write costs no disk I/O) and every
// input is written there first. The rule all targets check: an input either parses or is
// refused with InputError. Anything else that escapes - another exception type, a crash, a
// sanitizer report - ends the run as a finding.
#include <stdlib.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace srslam::fuzz {

// Created on first use; removed at a normal exit. After a crash it stays, with the input in it.
inline const std::string& scratch_dir() {
  struct Dir {
    std::string path;
    Dir() {
      namespace fs = std::filesystem;
      const char* tmpdir = std::getenv("TMPDIR");
      std::string base = tmpdir && *tmpdir ? tmpdir : fs::is_directory("/dev/shm") ? "/dev/shm" : "/tmp";
      std::string pattern = base + "/srslam_fuzz_XXXXXX";
      if (!mkdtemp(pattern.data())) {
        std::perror(("fuzz: cannot create a folder under " + base).c_str());
        std::abort();
      }
      path = pattern;
    }
    ~Dir() {
      std::error_code ignored;
      std::filesystem::remove_all(path, ignored);
    }
  };
  static const Dir dir;
  return dir.path;
}

// Writes the bytes to scratch_dir()/name (replacing it) and returns the path.
inline std::string write_input(const std::string& name, const char* data, size_t size) {
  const std::string path = scratch_dir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(data, static_cast<std::streamsize>(size));
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
  return path;
}

inline std::string write_input(const std::string& name, const uint8_t* data, size_t size) {
  return write_input(name, reinterpret_cast<const char*>(data), size);
}

// A broken property of a result that was accepted: report it the way a crash is reported.
[[noreturn]] inline void finding(const std::string& what) {
  std::fprintf(stderr, "fuzz finding: %s\n", what.c_str());
  std::abort();
}

}  // namespace srslam::fuzz
