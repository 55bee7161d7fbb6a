// ThreadPool: a fixed set of workers that run one parallel-for at a time. The calling thread
// takes part, so a pool of 1 runs everything inline.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace posecast {

class ThreadPool {
 public:
  explicit ThreadPool(unsigned threads);  // threads >= 1, including the caller
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  unsigned size() const { return static_cast<unsigned>(workers_.size()) + 1; }

  // Calls fn(chunk_begin, chunk_end, worker_index) for consecutive chunks of [0, count) of at
  // most `chunk` items; returns when all are done. worker_index < size().
  void parallel_for(std::uint32_t count, std::uint32_t chunk,
                    const std::function<void(std::uint32_t, std::uint32_t, unsigned)>& fn);

 private:
  void worker_loop(unsigned index);
  void run_chunks(unsigned worker);

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable done_;
  const std::function<void(std::uint32_t, std::uint32_t, unsigned)>* job_ = nullptr;
  std::uint32_t count_ = 0;
  std::uint32_t chunk_ = 1;
  std::atomic<std::uint32_t> next_{0};
  unsigned busy_ = 0;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
};

}  // namespace posecast
