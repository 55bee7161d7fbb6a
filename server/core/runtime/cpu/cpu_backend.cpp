#include "core/runtime/cpu/cpu_backend.h"

#include <thread>
#include <vector>

#include "core/runtime/cpu/pose_stage.h"
#include "core/runtime/cpu/state_machine_stage.h"
#include "core/runtime/cpu/thread_pool.h"

namespace posecast {

namespace {
// Units per work item: large enough to amortise scheduling, small enough to balance 2..N cores.
constexpr std::uint32_t kChunk = 64;
}  // namespace

struct CpuBackendScratch {
  std::vector<cpu::PoseScratch> pose;                  // per worker
  std::vector<std::vector<baked::FiredEvent>> events;  // per chunk, concatenated in unit order (E6)
};

CpuBackend::CpuBackend(unsigned threads)
    : pool_(std::make_unique<ThreadPool>(threads ? threads : std::max(1u, std::thread::hardware_concurrency()))),
      scratch_(std::make_unique<CpuBackendScratch>()) {
  scratch_->pose.resize(pool_->size());
}

CpuBackend::~CpuBackend() = default;

unsigned CpuBackend::threads() const { return pool_->size(); }

void CpuBackend::tick(WorldData& world, float dt) {
  for (RigInstances& r : world.rigs) tick_rig(r, dt);
  ++world.tick;
}

void CpuBackend::tick_rig(RigInstances& r, float dt) {
  for (const LayerWeightWrite& w : r.pending_layer_weights)
    r.layer_states[w.slot * r.layer_count() + w.layer].weight = w.weight;
  r.pending_layer_weights.clear();
  cpu::apply_pending_writes(r);
  r.fired.clear();
  if (r.unit_count == 0) return;

  const std::uint32_t chunks = (r.unit_count + kChunk - 1) / kChunk;
  if (scratch_->events.size() < chunks) scratch_->events.resize(chunks);
  for (auto& s : scratch_->pose) s.reserve(r.joint_count(), static_cast<std::uint32_t>(r.rig->float_curve_names.size()));

  pool_->parallel_for(r.unit_count, kChunk, [&](std::uint32_t begin, std::uint32_t end, unsigned worker) {
    auto& events = scratch_->events[begin / kChunk];
    events.clear();
    cpu::update_state_machines(r, begin, end, dt, events);
    cpu::evaluate_poses(r, begin, end, scratch_->pose[worker]);
  });
  for (std::uint32_t c = 0; c < chunks; ++c)
    r.fired.insert(r.fired.end(), scratch_->events[c].begin(), scratch_->events[c].end());
}

}  // namespace posecast
