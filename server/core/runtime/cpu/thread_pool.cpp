#include "core/runtime/cpu/thread_pool.h"

namespace posecast {

ThreadPool::ThreadPool(unsigned threads) {
  if (threads < 1) threads = 1;
  for (unsigned i = 1; i < threads; ++i) workers_.emplace_back([this, i] { worker_loop(i); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  for (auto& t : workers_) t.join();
}

void ThreadPool::run_chunks(unsigned worker) {
  for (;;) {
    std::uint32_t begin = next_.fetch_add(chunk_, std::memory_order_relaxed);
    if (begin >= count_) break;
    std::uint32_t end = begin + chunk_ < count_ ? begin + chunk_ : count_;
    (*job_)(begin, end, worker);
  }
}

void ThreadPool::worker_loop(unsigned index) {
  std::uint64_t seen = 0;
  for (;;) {
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
    }
    run_chunks(index);
    {
      std::lock_guard lock(mutex_);
      if (--busy_ == 0) done_.notify_one();
    }
  }
}

void ThreadPool::parallel_for(std::uint32_t count, std::uint32_t chunk,
                              const std::function<void(std::uint32_t, std::uint32_t, unsigned)>& fn) {
  if (count == 0) return;
  if (chunk == 0) chunk = 1;
  if (workers_.empty() || count <= chunk) {
    for (std::uint32_t b = 0; b < count; b += chunk) fn(b, b + chunk < count ? b + chunk : count, 0);
    return;
  }
  {
    std::lock_guard lock(mutex_);
    job_ = &fn;
    count_ = count;
    chunk_ = chunk;
    next_.store(0, std::memory_order_relaxed);
    busy_ = static_cast<unsigned>(workers_.size());
    ++generation_;
  }
  wake_.notify_all();
  run_chunks(0);
  std::unique_lock lock(mutex_);
  done_.wait(lock, [&] { return busy_ == 0; });
  job_ = nullptr;
}

}  // namespace posecast
