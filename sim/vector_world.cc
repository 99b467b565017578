#include "sim/vector_world.h"

#include <cstdlib>

namespace rbs::sim {

VectorWorld::VectorWorld(const World& prototype, int n, std::uint64_t base_seed, int threads)
    : worlds_(static_cast<size_t>(n), prototype),
      next_seed_(static_cast<size_t>(n)),
      base_seed_(base_seed),
      threads_(threads < 1 ? 1 : threads) {
  if (n < 1) std::abort();  // programmer error: an empty batch
  if (threads_ > n) threads_ = n;
  for (int w = 1; w < threads_; ++w) pool_.emplace_back([this, w] { WorkerLoop(w); });
}

VectorWorld::~VectorWorld() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_start_.notify_all();
  for (std::thread& t : pool_) t.join();
}

// Worker w handles worlds w, w + K, w + 2K, ...
void VectorWorld::WorkerLoop(int worker) {
  std::uint64_t seen = 0;
  while (true) {
    const std::function<void(int)>* job;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_start_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      job = job_;
    }
    for (int i = worker; i < size(); i += threads_) (*job)(i);
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (--pending_ == 0) cv_done_.notify_one();
    }
  }
}

void VectorWorld::RunParallel(const std::function<void(int)>& body) {
  if (threads_ == 1) {
    for (int i = 0; i < size(); ++i) body(i);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    job_ = &body;
    pending_ = threads_ - 1;
    ++generation_;
  }
  cv_start_.notify_all();
  for (int i = 0; i < size(); i += threads_) body(i);
  std::unique_lock<std::mutex> lock(mu_);
  cv_done_.wait(lock, [&] { return pending_ == 0; });
}

void VectorWorld::Reset(std::span<double> observations) {
  if (observations.size() < static_cast<size_t>(size()) * kObservationSize) std::abort();
  RunParallel([&](int i) {
    worlds_[i].Reset(base_seed_ + static_cast<std::uint64_t>(i));
    next_seed_[i] = base_seed_ + static_cast<std::uint64_t>(i + size());
    worlds_[i].Observation(observations.subspan(static_cast<size_t>(i) * kObservationSize,
                                                kObservationSize));
  });
}

void VectorWorld::Step(std::span<const Action> actions, std::span<StepResult> results,
                       std::span<double> observations) {
  if (actions.size() < worlds_.size() || results.size() < worlds_.size() ||
      observations.size() < worlds_.size() * kObservationSize) {
    std::abort();  // programmer error: short buffers
  }
  RunParallel([&](int i) {
    World& w = worlds_[i];
    results[i] = w.Step(actions[i]);
    if (results[i].terminated || results[i].truncated) {
      w.Reset(next_seed_[i]);
      next_seed_[i] += static_cast<std::uint64_t>(size());
    }
    w.Observation(observations.subspan(static_cast<size_t>(i) * kObservationSize,
                                       kObservationSize));
  });
}

}  // namespace rbs::sim
