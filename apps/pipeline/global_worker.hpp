#pragma once
// The global layer beside the tracker (docs/architecture.md): closed submaps go into a queue that
// a thread of its own feeds to the GlobalMapper, so the tracker never waits for a solve. In
// deterministic mode the same calls are made inline, in the same order, at each submap close.
//
// Schedule: the mapper solves the Sim(3) pose graph at every submap; the joining problem is
// solved when the run ends and, with join_after_loops, after every update that accepted a loop.
// Nothing reads a join but the outputs, and each join starts from the pose graph's answer, so
// the joins after loops change no output: they cost the global layer work that grows with the
// map (a join re-solves every submap), and are off by default. On the thread,
// a join that is due while more submaps are already queued waits until the queue is drained
// (it would be stale at once, and the layer must not fall behind the tracker); inline, it runs
// at once, so deterministic runs make the same solves in the same order.
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>
#include <vector>

#include "global/mapper/global_mapper.hpp"
#include "global/mapper/submap_joiner.hpp"

namespace srslam {

class GlobalWorker {
 public:
  GlobalWorker(const GlobalMapperOptions& options, const JoiningOptions& joining, bool join_after_loops,
               bool inline_mode);
  ~GlobalWorker();
  GlobalWorker(const GlobalWorker&) = delete;
  GlobalWorker& operator=(const GlobalWorker&) = delete;

  void submit(Submap submap);
  // Waits for the queue to drain, solves the final join and stops the thread; the mapper and
  // the joiner are then safe to read.
  const GlobalMapper& finish();
  const SubmapJoiner& joiner() const { return joiner_; }
  // After finish() only.
  const GlobalMapper& mapper() const { return mapper_; }
  const std::vector<GlobalUpdate>& updates() const { return updates_; }

  // What the layer has placed so far, safe to read from the tracker's thread while the worker
  // runs: a copy taken after each submap's update (the pose graph's bases in the first base's
  // frame, and the accepted loops as old → new base ids).
  struct Snapshot {
    std::map<long, Sim3> bases;
    std::vector<std::pair<long, long>> loops;
  };
  Snapshot snapshot() const;
  // One base of the snapshot, without copying the rest.
  std::optional<Sim3> placed_base(long id) const;

 private:
  void loop();
  // The mapper, then the joiner, for one submap; `more_queued`: a join that is due waits.
  void process(Submap submap, bool more_queued);
  void join_now();
  void stop_thread();  // after draining the queue

  GlobalMapper mapper_;
  SubmapJoiner joiner_;
  bool joining_enabled_;  // joining.max_iterations 0 turns the joining off
  bool join_after_loops_;
  bool inline_;
  bool join_due_ = false;
  bool finished_ = false;
  std::vector<GlobalUpdate> updates_;
  Snapshot snapshot_;  // under mutex_
  std::deque<Submap> queue_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace srslam
