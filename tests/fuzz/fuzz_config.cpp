// ConfigReader on arbitrary bytes, then every key asked for as each of the four types and
// finish() called, as a component would. Each call may refuse its key with InputError.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "common/config.hpp"
#include "common/error.hpp"
#include "common/file_storage_open.hpp"
#include "tests/fuzz/fuzz_support.hpp"

namespace {

template <typename Call>
void refused_or_done(Call call) {
  try {
    call();
  } catch (const srslam::InputError&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace srslam;
  const std::string path = fuzz::write_input("settings.yaml", data, size);
  std::unique_ptr<ConfigReader> reader;
  try {
    reader = std::make_unique<ConfigReader>(path);
  } catch (const InputError&) {
    return 0;
  }
  // The reader accepted the file, so OpenCV parses it: list its top-level keys, one that is
  // absent, and the reader's own (the keys of sections, dotted).
  std::vector<std::string> keys{"absent.key"};
  {
    cv::FileStorage fs;
    open_settings_storage(fs, path, "config file");  // as the reader did: an InputError here is a finding
    const cv::FileNode root = fs.root();
    if (root.isMap())
      for (const std::string& key : root.keys()) keys.push_back(key);
  }
  for (const std::string& key : reader->keys()) keys.push_back(key);  // sections' keys, dotted
  refused_or_done([&] { reader->finish(); });
  for (const std::string& key : keys) {
    refused_or_done([&] { reader->get_double(key, 0.5); });
    refused_or_done([&] { reader->get_int(key, 3); });
    refused_or_done([&] { reader->get_bool(key, true); });
    refused_or_done([&] { reader->get_string(key, "default"); });
  }
  try {
    reader->finish();  // every key has now been asked for
  } catch (const InputError& e) {
    fuzz::finding(std::string("finish() after asking for every key: ") + e.what());
  }
  return 0;
}
