#pragma once
// Decoding on its own thread (docs/architecture.md: decoding lab_wall runs at about 370 frames/s
// on one core, the ceiling of a whole run if it shared the tracker's core). A bounded queue
// between the decoder and the tracker keeps memory flat.
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>

#include "datasets/frame_source.hpp"

namespace srslam {

class FramePrefetcher {
 public:
  // Starts decoding at once; at most max_frames (0: all) are delivered.
  FramePrefetcher(FrameSource& source, long max_frames, size_t queue_frames = 8);
  ~FramePrefetcher();
  FramePrefetcher(const FramePrefetcher&) = delete;
  FramePrefetcher& operator=(const FramePrefetcher&) = delete;

  // The next frame in order; false at the end. Rethrows what the decoder threw (an image that
  // does not decode), here on the caller's thread.
  bool next(Frame* out);

 private:
  void decode();

  FrameSource& source_;
  long max_frames_;
  size_t capacity_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Frame> queue_;
  bool done_ = false, stop_ = false;
  std::exception_ptr error_;
  std::thread thread_;
};

}  // namespace srslam
