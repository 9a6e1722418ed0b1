#include "apps/pipeline/global_worker.hpp"

#include <algorithm>
#include <cstdio>

namespace srslam {

GlobalWorker::GlobalWorker(const GlobalMapperOptions& options, const JoiningOptions& joining, bool join_after_loops,
                           bool inline_mode)
    : mapper_(options),
      joiner_(joining),
      joining_enabled_(joining.solver.max_iterations != 0),
      join_after_loops_(join_after_loops),
      inline_(inline_mode) {
  if (!inline_) thread_ = std::thread([this] { loop(); });
}

// Stops the thread only: a run that ends by an exception does not solve a join on the way out.
GlobalWorker::~GlobalWorker() { stop_thread(); }

void GlobalWorker::submit(Submap submap) {
  if (inline_) {
    process(std::move(submap), false);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    queue_.push_back(std::move(submap));
  }
  wake_.notify_one();
}

void GlobalWorker::join_now() {
  const JoinedMap& j = joiner_.join(mapper_);
  join_due_ = false;
  if (!j.usable)
    std::fprintf(stderr, "global: submap joining failed (%s: %s) over %ld submaps; the pose graph's answer stands\n",
                 to_string(j.solve.status), j.solve.message.c_str(), j.submaps);
}

void GlobalWorker::process(Submap submap, bool more_queued) {
  GlobalUpdate u = mapper_.add_submap(submap);
  const bool loop_accepted = std::any_of(u.candidates.begin(), u.candidates.end(),
                                         [](const LoopCandidateResult& c) { return c.outcome == LoopOutcome::kAccepted; });
  // A record the mapper refused (duplicate id, non-finite end pose) stays out of the join too.
  if (joining_enabled_ && (u.status == GlobalUpdateStatus::kOk || u.status == GlobalUpdateStatus::kSolverFailure))
    joiner_.add(std::move(submap));
  Snapshot now;
  for (const long id : mapper_.base_ids())
    if (const auto T = mapper_.base_pose(id)) now.bases[id] = *T;
  for (const LoopEdge& e : mapper_.accepted_loop_edges()) now.loops.emplace_back(e.old_id, e.new_id);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    updates_.push_back(std::move(u));
    snapshot_ = std::move(now);
  }
  join_due_ = joining_enabled_ && join_after_loops_ && (join_due_ || loop_accepted);
  if (join_due_ && !more_queued) join_now();
}

GlobalWorker::Snapshot GlobalWorker::snapshot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return snapshot_;
}

std::optional<Sim3> GlobalWorker::placed_base(long id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = snapshot_.bases.find(id);
  return it == snapshot_.bases.end() ? std::nullopt : std::optional<Sim3>(it->second);
}

void GlobalWorker::loop() {
  for (;;) {
    Submap next;
    bool more_queued = false;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping and drained
      next = std::move(queue_.front());
      queue_.pop_front();
      more_queued = !queue_.empty();
    }
    process(std::move(next), more_queued);
  }
}

void GlobalWorker::stop_thread() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_one();
  thread_.join();
}

const GlobalMapper& GlobalWorker::finish() {
  stop_thread();
  // Once at the end of the run, whatever the loops did; the thread has stopped, so this is the
  // only caller.
  if (!finished_) {
    finished_ = true;
    if (joining_enabled_ && joiner_.size() > 0) join_now();
  }
  return mapper_;
}

}  // namespace srslam
