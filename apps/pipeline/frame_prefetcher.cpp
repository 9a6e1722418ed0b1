#include "apps/pipeline/frame_prefetcher.hpp"

namespace srslam {

FramePrefetcher::FramePrefetcher(FrameSource& source, long max_frames, size_t queue_frames)
    : source_(source), max_frames_(max_frames), capacity_(queue_frames > 0 ? queue_frames : 1) {
  thread_ = std::thread([this] { decode(); });
}

FramePrefetcher::~FramePrefetcher() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void FramePrefetcher::decode() {
  long delivered = 0;
  try {
    for (;;) {
      if (max_frames_ > 0 && delivered >= max_frames_) break;
      Frame f;
      if (!source_.next(&f)) break;
      ++delivered;
      std::unique_lock<std::mutex> lock(mutex_);
      changed_.wait(lock, [&] { return stop_ || queue_.size() < capacity_; });
      if (stop_) return;
      queue_.push_back(std::move(f));
      changed_.notify_all();
    }
  } catch (...) {
    std::lock_guard<std::mutex> lock(mutex_);
    error_ = std::current_exception();
  }
  std::lock_guard<std::mutex> lock(mutex_);
  done_ = true;
  changed_.notify_all();
}

bool FramePrefetcher::next(Frame* out) {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return !queue_.empty() || done_; });
  if (!queue_.empty()) {
    *out = std::move(queue_.front());
    queue_.pop_front();
    changed_.notify_all();
    return true;
  }
  if (error_) std::rethrow_exception(error_);
  return false;
}

}  // namespace srslam
