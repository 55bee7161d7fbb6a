#include "core/runtime/cpu/cpu_backend.h"

#include <algorithm>
#include <thread>
#include <vector>

#include "core/bake/baked_rig.h"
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

CpuBackend::CpuBackend(unsigned threads) : CpuBackend(CpuBackendOptions{threads, false}) {}

CpuBackend::CpuBackend(CpuBackendOptions options)
    : options_(options),
      pool_(std::make_unique<ThreadPool>(options.threads ? options.threads
                                                         : std::max(1u, std::thread::hardware_concurrency()))),
      scratch_(std::make_unique<CpuBackendScratch>()) {
  scratch_->pose.resize(pool_->size());
}

CpuBackend::~CpuBackend() = default;

unsigned CpuBackend::threads() const { return pool_->size(); }

bool CpuBackend::poses_of_read_units_only(const RigInstances& r) const {
  return options_.poses_of_read_units_only && r.rig && local_poses_memoryless(*r.rig);
}

void CpuBackend::subscribe(std::uint32_t rig, std::span<const std::uint32_t> slots) {
  if (subscribed_.size() <= rig) subscribed_.resize(rig + 1);
  keep_subscription(subscribed_[rig], slots);
}

void CpuBackend::tick(WorldData& world, float dt) {
  if (stale_.size() < world.rigs.size()) stale_.resize(world.rigs.size(), 0);
  for (std::size_t i = 0; i < world.rigs.size(); ++i) {
    RigInstances& r = world.rigs[i];
    if (!poses_of_read_units_only(r)) {
      tick_rig(r, dt);
      stale_[i] = 0;
      continue;
    }
    slots_.clear();
    if (i < subscribed_.size())
      for (std::uint32_t s : subscribed_[i])
        if (s < r.unit_count) slots_.push_back(s);
    run_rig(r, dt, &slots_);
    // The units left out keep an older tick's poses until sync_to_world evaluates them.
    stale_[i] = slots_.size() < r.unit_count ? 1 : 0;
  }
  ++world.tick;
}

void CpuBackend::sync_to_world(WorldData& world) {
  for (std::size_t i = 0; i < world.rigs.size() && i < stale_.size(); ++i) {
    if (!stale_[i]) continue;
    // The contributors in WorldData are the last tick's, and a memoryless rig's poses depend on
    // nothing else: evaluating them now gives the bits that tick would have given.
    evaluate_all_poses(world.rigs[i]);
    stale_[i] = 0;
  }
}

void CpuBackend::evaluate_all_poses(RigInstances& r) {
  if (r.unit_count == 0) return;
  for (auto& s : scratch_->pose) s.reserve(r.joint_count(), static_cast<std::uint32_t>(r.rig->float_curve_names.size()));
  pool_->parallel_for(r.unit_count, kChunk, [&](std::uint32_t begin, std::uint32_t end, unsigned worker) {
    cpu::evaluate_poses(r, begin, end, scratch_->pose[worker]);
  });
}

void CpuBackend::tick_rig(RigInstances& r, float dt) { run_rig(r, dt, nullptr); }

// pose_slots null: every unit's poses.
void CpuBackend::run_rig(RigInstances& r, float dt, const std::vector<std::uint32_t>* pose_slots) {
  const bool every_pose = pose_slots == nullptr;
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
    if (every_pose) {
      cpu::evaluate_poses(r, begin, end, scratch_->pose[worker]);
      return;
    }
    // The subscribed units of this chunk, in runs of consecutive slots (evaluate_poses works on
    // several units at once).
    auto it = std::lower_bound(pose_slots->begin(), pose_slots->end(), begin);
    while (it != pose_slots->end() && *it < end) {
      const std::uint32_t first = *it;
      std::uint32_t last = first + 1;
      for (++it; it != pose_slots->end() && *it == last && last < end; ++it) ++last;
      cpu::evaluate_poses(r, first, last, scratch_->pose[worker]);
    }
  });
  for (std::uint32_t c = 0; c < chunks; ++c)
    r.fired.insert(r.fired.end(), scratch_->events[c].begin(), scratch_->events[c].end());
}

}  // namespace posecast
