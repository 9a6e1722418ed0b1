#include "apps/pipeline/global_worker.hpp"

namespace srslam {

GlobalWorker::GlobalWorker(const GlobalMapperOptions& options, bool inline_mode)
    : mapper_(options), inline_(inline_mode) {
  if (!inline_) thread_ = std::thread([this] { loop(); });
}

GlobalWorker::~GlobalWorker() { finish(); }

void GlobalWorker::submit(Submap submap) {
  if (inline_) {
    updates_.push_back(mapper_.add_submap(submap));
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    queue_.push_back(std::move(submap));
  }
  wake_.notify_one();
}

void GlobalWorker::loop() {
  for (;;) {
    Submap next;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping and drained
      next = std::move(queue_.front());
      queue_.pop_front();
    }
    GlobalUpdate u = mapper_.add_submap(next);
    std::lock_guard<std::mutex> lock(mutex_);
    updates_.push_back(std::move(u));
  }
}

const GlobalMapper& GlobalWorker::finish() {
  if (thread_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_one();
    thread_.join();
  }
  return mapper_;
}

}  // namespace srslam
