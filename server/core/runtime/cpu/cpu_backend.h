// CpuBackend: the reference implementation of the tick. Work is split into chunks of units that
// worker threads take in turn; nothing is allocated per tick.
#pragma once

#include <memory>

#include "core/runtime/backend.h"

namespace posecast {

class ThreadPool;
struct CpuBackendScratch;

class CpuBackend final : public Backend {
 public:
  explicit CpuBackend(unsigned threads = 0);  // 0 = hardware concurrency
  ~CpuBackend() override;
  std::string_view name() const override { return "cpu"; }
  void tick(WorldData& world, float dt) override;
  // One tick of one rig's units (tick() without advancing world.tick): what another backend
  // runs when it falls back to the CPU in the middle of a tick.
  void tick_rig(RigInstances& r, float dt);
  unsigned threads() const;

 private:
  std::unique_ptr<ThreadPool> pool_;
  std::unique_ptr<CpuBackendScratch> scratch_;
};

}  // namespace posecast
