#pragma once
// The project's text formats (TUM trajectories, observations, landmarks) share one shape:
// whitespace-separated numbers, one record per line, '#' starting a comment. One reader
// parses them all so every format reports a bad line the same way.
#include <functional>
#include <string>
#include <vector>

namespace srslam {

// Calls on_line(values, line_number) for every non-blank, non-comment line of the file.
// Throws InputError "FILE:LINE: ..." for a field that is not a finite number, and
// "FILE: cannot open" when the file cannot be read.
void for_each_data_line(const std::string& path,
                        const std::function<void(const std::vector<double>&, long)>& on_line);

// Parses one whitespace-separated line; returns false (with the offending token in bad_token)
// if a field is not a finite number.
bool parse_number_fields(const std::string& line, std::vector<double>* values, std::string* bad_token);

}  // namespace srslam
