#pragma once
// The global layer beside the tracker (ARCHITECTURE.md): closed submaps go into a queue that
// a thread of its own feeds to the GlobalMapper, so the tracker never waits for a solve. In
// deterministic mode the same calls are made inline, in the same order, at each submap close.
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include "global/global_mapper.hpp"

namespace srslam {

class GlobalWorker {
 public:
  GlobalWorker(const GlobalMapperOptions& options, bool inline_mode);
  ~GlobalWorker();
  GlobalWorker(const GlobalWorker&) = delete;
  GlobalWorker& operator=(const GlobalWorker&) = delete;

  void submit(Submap submap);
  // Waits for the queue to drain and the thread to stop; the mapper is then safe to read.
  const GlobalMapper& finish();
  const std::vector<GlobalUpdate>& updates() const { return updates_; }

 private:
  void loop();

  GlobalMapper mapper_;
  bool inline_;
  std::vector<GlobalUpdate> updates_;
  std::deque<Submap> queue_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace srslam
