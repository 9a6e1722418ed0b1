#include "apps/pipeline/run_manifest.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "common/submap_io.hpp"

namespace srslam {

namespace {

std::string manifest_path(const std::string& out) { return out + "/run.json"; }
std::string config_copy_path(const std::string& out) { return out + "/run_config.yaml"; }

std::string read_whole(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot read");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

template <typename T>
T required(const nlohmann::json& j, const std::string& path, const char* key) {
  if (!j.contains(key)) throw InputError(path + ": key '" + key + "' is missing");
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    throw InputError(path + ": key '" + key + "' has the wrong type");
  }
}

}  // namespace

nlohmann::json input_fingerprint(const std::string& input, const CameraIntrinsics& c) {
  namespace fs = std::filesystem;
  long files = 0;
  uintmax_t bytes = 0;
  long long newest_ns = 0;
  const auto count = [&](const fs::path& p) {
    std::error_code ec;
    if (!fs::is_regular_file(p, ec)) return;
    ++files;
    bytes += fs::file_size(p, ec);
    const auto t = fs::last_write_time(p, ec).time_since_epoch();
    newest_ns = std::max<long long>(newest_ns, std::chrono::duration_cast<std::chrono::nanoseconds>(t).count());
  };
  std::error_code ec;
  if (fs::is_directory(input, ec)) {
    for (fs::recursive_directory_iterator it(input, ec), end; it != end && !ec; it.increment(ec)) count(it->path());
  } else {
    count(input);
  }
  return {{"input", {{"files", files}, {"bytes", bytes}, {"modified_ns", newest_ns}}},
          {"calibration",
           {{"width", c.width}, {"height", c.height}, {"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx}, {"cy", c.cy},
            {"k1", c.k1}, {"k2", c.k2}, {"p1", c.p1}, {"p2", c.p2}, {"k3", c.k3}, {"fps", c.fps}}}};
}

void check_resumed_input(const std::string& out, const nlohmann::json& now) {
  const std::string path = manifest_path(out);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(read_whole(path));
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(path + ": not valid JSON (byte " + std::to_string(e.byte) + ")");
  }
  if (!j.is_object() || !j.contains("fingerprint")) return;
  const nlohmann::json& was = j["fingerprint"];
  const std::string input = j.value("input", std::string("the input"));
  // The calibration first: edited in place, it also changes a folder input's bytes.
  for (const auto& [key, value] : was["calibration"].items())
    if (now["calibration"][key] != value)
      throw InputError(out + ": --resume: the calibration changed since the run started (" + key + " " + value.dump() +
                       " then, " + now["calibration"][key].dump() + " now); start a new run");
  for (const char* key : {"files", "bytes", "modified_ns"})
    if (was["input"][key] != now["input"][key])
      throw InputError(out + ": --resume: " + input + " changed since the run started (" + key + " " +
                       was["input"][key].dump() + " then, " + now["input"][key].dump() + " now); start a new run");
}

void write_run_manifest(const RunOptions& o, const nlohmann::json& fingerprint) {
  // Absolute paths: a resume may be started from another working directory.
  const auto absolute = [](const std::string& p) {
    return p.empty() ? p : std::filesystem::absolute(p).lexically_normal().string();
  };
  nlohmann::json j;
  j["input"] = absolute(o.input_dir);
  j["calib"] = absolute(o.calib_path);
  j["fps"] = o.fps;
  j["rescale_calib"] = o.rescale_calib;
  j["frame_faults"] = o.frame_faults;
  j["faults"] = {{"update_failure_every", o.faults.update_failure_every},
                 {"nan_observation_fraction", o.faults.nan_observation_fraction}};
  j["gt"] = absolute(o.gt_path);
  j["has_config"] = !o.config_path.empty();
  j["deterministic"] = o.deterministic;
  j["no_loop_closure"] = o.no_loop_closure;
  j["single_map"] = o.single_map;
  j["max_frames"] = o.max_frames;
  j["fingerprint"] = fingerprint;
  // The config as it was, not its path: the file may change before the run is resumed.
  if (!o.config_path.empty()) write_file_atomically(config_copy_path(o.out_dir), read_whole(o.config_path));
  write_file_atomically(manifest_path(o.out_dir), j.dump(2) + "\n");
}

RunOptions read_run_manifest(const std::string& out) {
  const std::string path = manifest_path(out);
  if (!std::filesystem::is_regular_file(path))
    throw InputError(path + ": not found: nothing to resume (the run wrote no output yet, or it was not started by srslam run)");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(read_whole(path));
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(path + ": not valid JSON (byte " + std::to_string(e.byte) + ")");
  }
  if (!j.is_object()) throw InputError(path + ": top level must be an object");
  RunOptions o;
  o.out_dir = out;
  o.input_dir = required<std::string>(j, path, "input");
  o.calib_path = required<std::string>(j, path, "calib");
  o.fps = required<double>(j, path, "fps");
  // Written since the frame-fault hook; absent in the manifests of older runs.
  if (j.contains("rescale_calib")) o.rescale_calib = required<bool>(j, path, "rescale_calib");
  if (j.contains("frame_faults")) o.frame_faults = required<std::vector<std::string>>(j, path, "frame_faults");
  if (j.contains("faults")) {
    const nlohmann::json f = required<nlohmann::json>(j, path, "faults");
    o.faults.update_failure_every = required<long>(f, path, "update_failure_every");
    o.faults.nan_observation_fraction = required<double>(f, path, "nan_observation_fraction");
  }
  o.gt_path = required<std::string>(j, path, "gt");
  if (required<bool>(j, path, "has_config")) o.config_path = config_copy_path(out);
  o.deterministic = required<bool>(j, path, "deterministic");
  o.no_loop_closure = required<bool>(j, path, "no_loop_closure");
  o.single_map = required<bool>(j, path, "single_map");
  o.max_frames = required<long>(j, path, "max_frames");
  return o;
}

std::vector<Submap> read_closed_submaps(const std::string& submap_dir) {
  std::vector<Submap> out;
  for (const std::string& file : list_submap_files(submap_dir)) {
    Submap s = read_submap(file);
    const long expected_id = static_cast<long>(out.size());
    if (s.id != expected_id)
      throw InputError(file + ": holds submap " + std::to_string(s.id) + " where submap " +
                       std::to_string(expected_id) + " was expected (a file is missing)");
    const long expected_first = out.empty() ? s.first_frame : out.back().last_frame + 1;
    if (s.first_frame != expected_first)
      throw InputError(file + ": starts at frame " + std::to_string(s.first_frame) + ", not at frame " +
                       std::to_string(expected_first) + " after the previous submap");
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace srslam
