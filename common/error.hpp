#pragma once
// Errors that come from outside the program (files, flags, data) are exceptions of one type,
// caught once in main and printed as a single line. Numerical trouble inside the filters is
// not an exception: it is a returned status (see local/sqrt/factor_status.hpp).
#include <stdexcept>
#include <string>

namespace srslam {

class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

// "FILE:LINE: problem" or "FILE: key 'K': problem", the shape every bad-input message takes.
inline std::string where(const std::string& file, long line) {
  return file + ":" + std::to_string(line);
}

}  // namespace srslam
