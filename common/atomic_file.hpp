#pragma once
// Every output file is written whole or not at all: a reader (or a resumed run) never sees a
// half-written trajectory or submap. The content goes to a temporary file in the same folder,
// is flushed to disk, and is renamed over the target, which POSIX makes atomic.
#include <string>

namespace srslam {

// Throws InputError naming the path when the folder cannot be written or the disk is full.
void write_file_atomically(const std::string& path, const std::string& content);

// Creates the folder and its parents; throws InputError naming it when that fails.
void ensure_directory(const std::string& path);

}  // namespace srslam
