#include "common/text_table.hpp"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "common/error.hpp"

namespace srslam {

bool parse_number_fields(const std::string& line, std::vector<double>* values, std::string* bad_token) {
  values->clear();
  std::istringstream in(line);
  std::string token;
  while (in >> token) {
    char* end = nullptr;
    // errno is not consulted: glibc sets ERANGE for an inexact subnormal too, which is a
    // finite number the writer may have printed; overflow comes back as ±inf.
    const double v = std::strtod(token.c_str(), &end);
    if (end != token.c_str() + token.size() || !std::isfinite(v)) {
      *bad_token = token;
      return false;
    }
    values->push_back(v);
  }
  return true;
}

void for_each_data_line(const std::string& path,
                        const std::function<void(const std::vector<double>&, long)>& on_line) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open");
  std::string line;
  std::vector<double> values;
  std::string bad;
  long number = 0;
  while (std::getline(in, line)) {
    ++number;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    if (!parse_number_fields(line, &values, &bad))
      throw InputError(where(path, number) + ": '" + bad + "' is not a finite number");
    on_line(values, number);
  }
  if (in.bad()) throw InputError(path + ": read error");
}

}  // namespace srslam
