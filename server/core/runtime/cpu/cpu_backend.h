// CpuBackend: the reference implementation of the tick. Work is split into chunks of units that
// worker threads take in turn; nothing is allocated per tick.
#pragma once

#include <memory>
#include <span>
#include <vector>

#include "core/runtime/backend.h"

namespace posecast {

class ThreadPool;
struct CpuBackendScratch;

struct CpuBackendOptions {
  unsigned threads = 0;  // worker threads, the caller's included; 0 = hardware concurrency
  // Where a rig's local poses are memoryless (local_poses_memoryless: no later tick reads them),
  // evaluate each tick only the poses of the subscribed units (Backend::subscribe), and the
  // others' at sync_to_world, from the last tick's contributors: the same bits as evaluating every
  // unit every tick. The state machines still run for every unit. As VulkanBackend does with
  // Readback::kEvents, and its fallback inherits that; posecastd --poses streamed.
  bool poses_of_read_units_only = false;
};

class CpuBackend final : public Backend {
 public:
  explicit CpuBackend(unsigned threads = 0);  // 0 = hardware concurrency
  explicit CpuBackend(CpuBackendOptions options);
  ~CpuBackend() override;
  std::string_view name() const override { return "cpu"; }
  void tick(WorldData& world, float dt) override;
  // One tick of one rig's units (tick() without advancing world.tick), every unit's poses
  // evaluated: what another backend runs when it falls back to the CPU in the middle of a tick.
  void tick_rig(RigInstances& r, float dt);
  void subscribe(std::uint32_t rig, std::span<const std::uint32_t> slots) override;
  // Evaluates the poses that the last tick left out (poses_of_read_units_only).
  void sync_to_world(WorldData& world) override;
  unsigned threads() const;
  // Whether rig `rig`'s ticks evaluate only its subscribed units' poses (memoryless rigs with
  // CpuBackendOptions::poses_of_read_units_only), for tests and benchmark records.
  bool poses_of_read_units_only(const RigInstances& r) const;

 private:
  // tick_rig with poses evaluated only at `pose_slots` (ascending, unique, < r.unit_count; null:
  // every unit).
  void run_rig(RigInstances& r, float dt, const std::vector<std::uint32_t>* pose_slots);
  void evaluate_all_poses(RigInstances& r);

  CpuBackendOptions options_;
  std::unique_ptr<ThreadPool> pool_;
  std::unique_ptr<CpuBackendScratch> scratch_;
  std::vector<std::vector<std::uint32_t>> subscribed_;  // per rig, ascending and unique
  std::vector<unsigned char> stale_;                    // per rig: some unit's poses not yet evaluated
  std::vector<std::uint32_t> slots_;                    // tick's scratch: the subscribed slots in range
};

}  // namespace posecast
