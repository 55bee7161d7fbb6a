#include "vulkan/vulkan_backend.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <iostream>
#include <set>
#include <thread>

#include "core/runtime/cpu/state_machine_stage.h"
#include "core/runtime/cpu/thread_pool.h"
#include "vulkan/gpu_state_machine.h"

namespace posecast::vk {

struct VulkanBackend::RigGpu {
  std::shared_ptr<const BakedRig> rig;  // the rig these copies were built for
  std::uint32_t units = 0;              // unit_count they were built for
  std::unique_ptr<GpuStateMachine> sm;  // StateMachineStage::kGpu
  std::unique_ptr<GpuPoseEvaluator> pose;  // after sm: destroyed first, it waits for the GPU
  std::vector<std::uint32_t> all;       // 0..units-1: the readback list of Readback::kEverything
  // Units created or destroyed since the copies were last brought up to date (apply_unit_edits),
  // recorded by on_units_created / on_unit_destroyed: the moves of units whose state is on the
  // GPU, in order, the slots whose state is WorldData's (created since), and the unit count they
  // leave. Kept per edit, not per unit: a tick's few edits cost nothing in a world of a million.
  bool edits = false;
  std::vector<UnitMove> moves;
  std::set<std::uint32_t> from_host;
  std::uint32_t edited_units = 0;
  std::vector<std::uint32_t> subscribed;  // this tick's valid subscribed slots (Readback::kEvents)
  std::vector<PassTiming> timings;      // last tick
  // The tick in flight (begin_tick .. finish_tick).
  PoseRunOptions run;
  bool in_flight = false;      // submitted; results not yet in WorldData
  bool host_advanced = false;  // StateMachineStage::kCpu: this tick's state machines already ran
  // This tick's writes, taken out of WorldData so that the host can queue the next tick's;
  // swapped (not copied) each tick, so both keep their capacity.
  std::vector<ParameterWrite> writes;
  std::vector<LayerWeightWrite> weights;
};

VulkanBackend::VulkanBackend(std::unique_ptr<VulkanContext> owned, VulkanContext& ctx, VulkanBackendOptions options)
    : owned_ctx_(std::move(owned)), ctx_(&ctx), options_(std::move(options)) {
  if (const char* env = std::getenv("POSECAST_GPU_UNIT_EDITS"); env != nullptr && std::string(env) == "0")
    options_.units_in_place = false;
}

VulkanBackend::~VulkanBackend() {
  wait_idle();
  rigs_.clear();
  sm_pipelines_.reset();  // GPU resources go before an owned context
}

VkExpected<std::unique_ptr<VulkanBackend>> VulkanBackend::create(VulkanBackendOptions options) {
  ContextOptions co;
  co.device_selector = options.device_selector;
  co.validation = options.validation;
  co.shader_statistics = options.shader_statistics;
  co.fence_poll_us = options.fence_poll_us;
  auto ctx = VulkanContext::create(co);
  if (!ctx.ok()) return ctx.status();
  std::unique_ptr<VulkanContext> owned = ctx.take();
  VulkanContext& ref = *owned;
  return std::unique_ptr<VulkanBackend>(new VulkanBackend(std::move(owned), ref, std::move(options)));
}

std::unique_ptr<VulkanBackend> VulkanBackend::create(VulkanContext& ctx, VulkanBackendOptions options) {
  return std::unique_ptr<VulkanBackend>(new VulkanBackend(nullptr, ctx, std::move(options)));
}

std::string_view VulkanBackend::name() const { return fell_back_ ? "cpu" : "vulkan"; }

void VulkanBackend::log(const std::string& line) const {
  if (options_.log) {
    options_.log(line);
  } else {
    std::cerr << "posecast: " << line << "\n";
  }
}

VkStatus VulkanBackend::hook(std::string_view step) const {
  if (!failure_hook_) return {};
  const VkResult r = failure_hook_(step);
  if (r == VK_SUCCESS) return {};
  return VkStatus::failure(r, "injected failure at " + std::string(step));
}

void VulkanBackend::subscribe(std::uint32_t rig, std::span<const std::uint32_t> slots) {
  if (cpu_) cpu_->subscribe(rig, slots);
  if (subscribed_.size() <= rig) subscribed_.resize(rig + 1);
  keep_subscription(subscribed_[rig], slots);  // so the readback copies of threads never meet
}

void VulkanBackend::on_world_changed(WorldData& /*world*/) { dirty_ = true; }

void VulkanBackend::wait_idle() const {
  if (ctx_) vkDeviceWaitIdle(ctx_->device());  // returns at once on a lost device
}

void VulkanBackend::fall_back(const VkStatus& why) {
  wait_idle();  // a tick may still run on the GPU: its buffers go below
  fell_back_ = true;
  in_flight_ = false;
  fallback_reason_ = why.message;
  log("Vulkan backend failed (" + why.message + "); the world continues on the CPU backend");
  rigs_.clear();
  sm_pipelines_.reset();
  // With Readback::kEvents the host reads only the subscribed units' poses each tick, so the CPU
  // evaluates only theirs where a rig's poses are memoryless (and the rest at a sync), as the GPU
  // did: a million dense64 units, 1,000 of them read, took 162 ms per tick with every pose and
  // 6.4 ms with the read ones only, on a 16-core host (docs/performance.md).
  CpuBackendOptions co;
  co.threads = options_.fallback_threads;
  co.poses_of_read_units_only = options_.readback == Readback::kEvents && !options_.evaluate_every_pose;
  cpu_ = std::make_unique<CpuBackend>(co);
  for (std::size_t rig = 0; rig < subscribed_.size(); ++rig) cpu_->subscribe(static_cast<std::uint32_t>(rig), subscribed_[rig]);
}

VkStatus VulkanBackend::resync(WorldData& world) {
  VkStatus s = hook("resync");
  if (!s.ok()) return s;
  rigs_.resize(world.rigs.size());
  for (std::size_t i = 0; i < world.rigs.size(); ++i) {
    RigInstances& r = world.rigs[i];
    std::unique_ptr<RigGpu>& g = rigs_[i];
    if (g) g->edits = false;  // WorldData is complete here: everything is uploaded from it
    if (!g || g->rig != r.rig || g->units != r.unit_count) {
      g = std::make_unique<RigGpu>();
      g->rig = r.rig;
      g->units = r.unit_count;
      if (r.unit_count == 0) continue;
      s = build_rig(*g, r.unit_count, std::max(r.unit_count, r.reserved_units));
      if (!s.ok()) return s;
      ++stats_.rebuilds;
      set_units(*g, r.unit_count);
    }
    if (r.unit_count == 0) continue;
    if (options_.evaluate_poses) {
      std::span<const baked::PoseTransform> frozen;
      if (r.rig->needs_frozen_pose) frozen = r.frozen_poses;
      s = g->pose->upload_state(r.local_poses, frozen, r.float_curves);
      if (!s.ok()) return s;
    }
    if (g->sm) {
      s = g->sm->upload_state(r.params, r.layer_states);
      if (!s.ok()) return s;
    }
  }
  dirty_ = false;
  host_stale_ = false;
  return {};
}

// New GPU copies of rig `g` for `units` units (their state not yet uploaded) with room for
// `capacity`; where that much does not fit (device memory, a descriptor's range), room for `units`.
// g's own copies are replaced only where this succeeds.
VkStatus VulkanBackend::build_rig(RigGpu& g, std::uint32_t units, std::uint32_t capacity) {
  std::unique_ptr<GpuPoseEvaluator> pose;
  std::unique_ptr<GpuStateMachine> sm;
  VkStatus s = build_copies(g, units, capacity, pose, sm);
  if (!s.ok()) return s;
  g.sm.reset();  // it refers to the old evaluator's buffers
  g.pose = std::move(pose);
  g.sm = std::move(sm);
  return {};
}

VkStatus VulkanBackend::build_copies(const RigGpu& g, std::uint32_t units, std::uint32_t capacity,
                                     std::unique_ptr<GpuPoseEvaluator>& pose_out,
                                     std::unique_ptr<GpuStateMachine>& sm_out) {
  // State machines alone: no pose buffers, so they do not cap the units that fit.
  const PoseStorage storage = options_.evaluate_poses ? PoseStorage::kPoses : PoseStorage::kInputsOnly;
  const bool gpu_sm = options_.state_machines == StateMachineStage::kGpu && !g.rig->layers.empty();
  if (gpu_sm && !sm_pipelines_) {
    auto p = GpuStateMachinePipelines::create(*ctx_, options_.state_machine_local_size);
    if (!p.ok()) return p.status();
    sm_pipelines_ = p.take();
  }
  auto build = [&](std::uint32_t room) -> VkStatus {
    auto pose = GpuPoseEvaluator::create(*ctx_, g.rig, units, options_.pose_passes, storage, room);
    if (!pose.ok()) return pose.status();
    if (options_.evaluate_every_pose) pose.value()->set_evaluate_every_unit(true);
    std::unique_ptr<GpuStateMachine> sm;
    // A rig without layers has no state machines to run (its units hold the bind pose): the
    // host's empty pass stands in for them, as with StateMachineStage::kCpu.
    if (gpu_sm) {
      auto m = GpuStateMachine::create(*ctx_, sm_pipelines_, g.rig, units, pose.value()->contributor_buffer(),
                                       pose.value()->request_buffer(), options_.initial_event_capacity, room);
      if (!m.ok()) return m.status();
      sm = m.take();
    }
    pose_out = pose.take();
    sm_out = std::move(sm);
    return {};
  };
  const std::uint32_t exact = std::max(units, 1u);
  const std::uint32_t room = std::max(capacity, exact);
  VkStatus s = build(room);
  if (!s.ok() && room > exact) s = build(exact);
  return s;
}

void VulkanBackend::set_units(RigGpu& g, std::uint32_t units) {
  g.units = units;
  for (auto u = static_cast<std::uint32_t>(g.all.size()); u < units; ++u) g.all.push_back(u);  // 0..units-1
  g.all.resize(units);
}

// The rig whose edit is to be recorded, or null where the next tick instead rebuilds or re-uploads
// every rig from WorldData (the form before; a resync already pending, which uploads every unit
// from WorldData; after a fallback, where nothing is on the GPU).
VulkanBackend::RigGpu* VulkanBackend::edit_target(WorldData& world, std::uint32_t rig) {
  if (!options_.units_in_place) {
    on_world_changed(world);
    return nullptr;
  }
  if (fell_back_ || dirty_ || rig >= rigs_.size() || !rigs_[rig]) {
    dirty_ = true;
    return nullptr;
  }
  RigGpu& g = *rigs_[rig];
  if (!g.edits) {
    g.edits = true;
    g.moves.clear();
    g.from_host.clear();
    g.edited_units = g.units;
  }
  return &g;
}

// Rig `g`'s units' state moved on the device into buffers with room for `capacity` (the caller
// applies the pending edits first). On failure g keeps its copies as they were.
VkStatus VulkanBackend::grow_rig(RigGpu& g, std::uint32_t capacity) {
  std::unique_ptr<GpuPoseEvaluator> pose;
  std::unique_ptr<GpuStateMachine> sm;
  VkStatus s = hook("grow");
  if (s.ok()) s = build_copies(g, g.units, capacity, pose, sm);
  if (!s.ok()) return s;
  if (g.units > 0) {
    s = pose->copy_units_from(*g.pose);
    if (s.ok() && sm && g.sm) s = sm->copy_units_from(*g.sm);
    if (!s.ok()) return s;
  }
  g.sm = std::move(sm);
  g.pose = std::move(pose);
  ++stats_.regrows;
  return {};
}

void VulkanBackend::before_units_change(WorldData& world, std::uint32_t rig, std::uint32_t units_after) {
  if (!options_.units_in_place) {
    sync_to_world(world);
    return;
  }
  finish_tick(world);
  if (fell_back_) {
    cpu_->before_units_change(world, rig, units_after);  // the poses it left out
    return;
  }
  if (dirty_ || rig >= rigs_.size() || !rigs_[rig] || rig >= world.rigs.size()) return;
  RigGpu& g = *rigs_[rig];
  if (!g.pose || units_after <= g.pose->capacity()) return;
  // Growing past the room: the edits so far (which fit) and the larger buffers now, before the
  // World changes anything, so that where the larger buffers cannot be had every unit's state
  // can still come back into WorldData, and the rig is rebuilt from it (at its exact size, or on
  // the CPU if even that fails), losing nothing.
  const RigInstances& r = world.rigs[rig];
  VkStatus s = apply_unit_edits(world);
  if (!s.ok()) {
    fall_back(s);
    if (host_stale_) log("unit state since the last readback was lost; units continue from it");
    return;
  }
  s = grow_rig(g, std::max({units_after, 2 * g.pose->capacity(), r.reserved_units}));
  if (s.ok()) return;
  sync_to_world(world);
  dirty_ = true;
}

void VulkanBackend::on_units_created(WorldData& world, std::uint32_t rig, std::uint32_t first,
                                     std::uint32_t count) {
  RigGpu* g = edit_target(world, rig);
  if (!g) return;
  if (first != g->edited_units) {  // not appended at the end: rebuild from WorldData
    g->edits = false;
    dirty_ = true;
    return;
  }
  for (std::uint32_t u = first; u < first + count; ++u) g->from_host.insert(u);
  g->edited_units = first + count;
}

void VulkanBackend::on_unit_destroyed(WorldData& world, std::uint32_t rig, std::uint32_t slot,
                                      std::uint32_t last) {
  RigGpu* g = edit_target(world, rig);
  if (!g) return;
  if (last + 1 != g->edited_units || slot > last) {  // not the World's swap-remove: rebuild from WorldData
    g->edits = false;
    dirty_ = true;
    return;
  }
  const bool last_from_host = g->from_host.erase(last) > 0;
  if (slot != last) {
    if (last_from_host) {
      g->from_host.insert(slot);
    } else {
      g->moves.push_back({last, slot});
      g->from_host.erase(slot);
    }
  }
  g->edited_units = last;
}

// The unit edits recorded since the last tick, applied to the GPU's copies: moves on the device,
// then the created units' rows from WorldData. No other unit's state goes through the host.
VkStatus VulkanBackend::apply_unit_edits(WorldData& world) {
  for (std::size_t i = 0; i < rigs_.size() && i < world.rigs.size(); ++i) {
    RigGpu* g = rigs_[i].get();
    if (!g || !g->edits) continue;
    RigInstances& r = world.rigs[i];
    VkStatus s = hook("resync");
    if (!s.ok()) return s;
    const std::uint32_t n = r.unit_count;
    if (g->edited_units != n) {
      return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                               "unit edits of rig " + std::to_string(i) + " do not match its unit count");
    }
    if (n > 0 && !g->pose) {
      // The rig had no units at its last build: every unit is WorldData's, uploaded below.
      s = build_rig(*g, 0, std::max(n, r.reserved_units));
      if (!s.ok()) return s;
      ++stats_.rebuilds;
    } else if (g->pose && n > g->pose->capacity()) {
      // before_units_change grows the buffers before a unit is created beyond their room.
      return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                               "unit edits of rig " + std::to_string(i) + ": " + std::to_string(n) +
                                   " units, room for " + std::to_string(g->pose->capacity()));
    }
    if (g->pose) {
      host_slots_.assign(g->from_host.begin(), g->from_host.end());  // ascending
      UnitEdits e;
      e.moves = g->moves;
      e.host_slots = host_slots_;
      e.unit_count = n;
      PoseUnitRows rows;
      rows.contributors = r.contributors;
      rows.requests = r.pose_requests;
      rows.local = r.local_poses;
      rows.model = r.model_poses;
      rows.skin = r.skinning;
      rows.frozen = r.frozen_poses;
      rows.float_curves = r.float_curves;
      s = g->pose->edit_units(e, rows);
      if (s.ok() && g->sm) s = g->sm->edit_units(e, r.params, r.layer_states);
      if (!s.ok()) return s;
    }
    set_units(*g, n);
    g->edits = false;
    g->moves.clear();
    g->from_host.clear();
    ++stats_.unit_edits;
  }
  return {};
}

VkStatus VulkanBackend::download(WorldData& world) {
  VkStatus s = hook("sync");
  if (!s.ok()) return s;
  s = apply_unit_edits(world);  // the GPU's copies in WorldData's slots first
  if (!s.ok()) return s;
  ++stats_.downloads;
  for (std::size_t i = 0; i < world.rigs.size() && i < rigs_.size(); ++i) {
    RigInstances& r = world.rigs[i];
    RigGpu* g = rigs_[i].get();
    if (!g || !g->pose || g->units != r.unit_count) continue;
    if (options_.evaluate_poses) {
      std::span<baked::PoseTransform> frozen;
      if (r.rig->needs_frozen_pose) frozen = r.frozen_poses;
      s = g->pose->download_state(r.local_poses, r.model_poses, r.skinning, frozen, r.float_curves);
      if (!s.ok()) return s;
    }
    if (g->sm) {
      s = g->sm->download_state(r.params, r.layer_states, r.contributors, r.pose_requests);
      if (!s.ok()) return s;
    }
  }
  return {};
}

void VulkanBackend::sync_to_world(WorldData& world) {
  finish_tick(world);
  if (fell_back_) {
    cpu_->sync_to_world(world);
    return;
  }
  if (!host_stale_) return;
  const VkStatus s = download(world);
  host_stale_ = false;
  if (!s.ok()) {
    fall_back(s);
    log("unit state since the last readback was lost; units continue from it");
  }
}

VkStatus VulkanBackend::begin_rig(std::size_t index, RigGpu& g, RigInstances& r, float dt) {
  const bool everything = options_.readback == Readback::kEverything;
  PoseRunOptions& o = g.run;
  o = PoseRunOptions{};
  o.pose_passes = options_.evaluate_poses;
  if (!options_.evaluate_poses) {
    // State machines alone: no poses to read back (WorldData's keep their last values).
  } else if (everything) {
    o.readback_units = g.all;
    o.readback_frozen = r.rig->needs_frozen_pose;
  } else if (index < subscribed_.size()) {
    g.subscribed.clear();
    for (std::uint32_t slot : subscribed_[index])
      if (slot < r.unit_count) g.subscribed.push_back(slot);
    o.readback_units = g.subscribed;
  }
  VkStatus s;
  if (g.sm) {
    s = g.sm->prepare(r.pending_writes, r.pending_layer_weights, dt, everything);
    if (!s.ok()) return s;
    o.upload_inputs = false;
    o.before = g.sm.get();
    s = hook("tick");
    if (s.ok()) s = g.pose->submit(o);
    if (!s.ok()) return s;  // WorldData untouched: the CPU can run this tick from the start
    // The writes are in the GPU's upload buffer; keep them (for a CPU re-run after a failure)
    // and let the host queue the next tick's.
    g.writes.clear();
    g.weights.clear();
    std::swap(g.writes, r.pending_writes);
    std::swap(g.weights, r.pending_layer_weights);
    if (!everything) {
      // While the GPU runs: keep WorldData's parameters and layer weights as the host wrote
      // them, so World::parameter_bits is exact without a readback (only triggers that the
      // state machines consume are seen after a sync).
      const std::uint32_t pc = r.parameter_count(), lc = r.layer_count();
      for (const ParameterWrite& w : g.writes)
        if (w.slot < r.unit_count && w.parameter < pc) r.params[std::size_t{w.slot} * pc + w.parameter] = w.bits;
      for (const LayerWeightWrite& w : g.weights)
        if (w.slot < r.unit_count && w.layer < lc) r.layer_states[std::size_t{w.slot} * lc + w.layer].weight = w.weight;
    }
  } else {
    // State machines on the host (exactly the CPU backend's), poses on the GPU.
    for (const LayerWeightWrite& w : r.pending_layer_weights)
      r.layer_states[w.slot * r.layer_count() + w.layer].weight = w.weight;
    r.pending_layer_weights.clear();
    cpu::apply_pending_writes(r);
    r.fired.clear();
    cpu::update_state_machines(r, 0, r.unit_count, dt, r.fired);
    g.host_advanced = true;
    o.upload_inputs = true;
    o.contributors = r.contributors;
    o.requests = r.pose_requests;
    s = hook("tick");
    if (s.ok()) s = g.pose->submit(o);
    if (!s.ok()) return s;
  }
  g.in_flight = true;
  return {};
}

VkStatus VulkanBackend::finish_rig(RigGpu& g, RigInstances& r) {
  const bool everything = options_.readback == Readback::kEverything;
  const PoseRunOptions& o = g.run;
  VkStatus s = hook("finish");
  if (s.ok()) s = g.pose->wait();
  if (s.ok() && g.sm) s = g.sm->finish(r.fired);
  if (!s.ok()) return s;
  g.in_flight = false;
  g.host_advanced = false;
  g.writes.clear();
  g.weights.clear();
  if (everything && g.sm) {
    g.sm->copy_state(r.params, r.layer_states, r.contributors, r.pose_requests);
  } else if (!everything) {
    host_stale_ = true;
  }
  const std::size_t joints = r.joint_count();
  if (!options_.evaluate_poses) {
    // nothing read back (begin_rig)
  } else if (everything) {
    const std::size_t n = std::size_t{r.unit_count} * joints;
    std::memcpy(r.local_poses.data(), g.pose->local(0).data(), n * sizeof(baked::PoseTransform));
    std::memcpy(r.model_poses.data(), g.pose->model(0).data(), n * sizeof(baked::Mat3x4));
    std::memcpy(r.skinning.data(), g.pose->skin(0).data(), n * sizeof(baked::Mat3x4));
    if (o.readback_frozen) {
      std::span<const baked::PoseTransform> f = g.pose->frozen();
      std::memcpy(r.frozen_poses.data(), f.data(), f.size_bytes());
    }
    if (!r.float_curves.empty()) std::memcpy(r.float_curves.data(), g.pose->float_curves(0).data(), r.float_curves.size() * sizeof(float));
  } else {
    const std::size_t floats = r.rig->float_curve_names.size();
    auto copy_units = [&](std::uint32_t begin, std::uint32_t end, unsigned /*worker*/) {
      for (std::uint32_t i = begin; i < end; ++i) {
        const std::size_t at = std::size_t{g.subscribed[i]} * joints;
        std::memcpy(r.local_poses.data() + at, g.pose->local(i).data(), joints * sizeof(baked::PoseTransform));
        std::memcpy(r.model_poses.data() + at, g.pose->model(i).data(), joints * sizeof(baked::Mat3x4));
        std::memcpy(r.skinning.data() + at, g.pose->skin(i).data(), joints * sizeof(baked::Mat3x4));
        if (floats > 0)
          std::memcpy(r.float_curves.data() + std::size_t{g.subscribed[i]} * floats, g.pose->float_curves(i).data(),
                      floats * sizeof(float));
      }
    };
    const auto units = static_cast<std::uint32_t>(g.subscribed.size());
    if (units >= kParallelReadbackUnits && readback_pool()) {
      readback_pool_->parallel_for(units, 32, copy_units);  // distinct slots: no two chunks write the same bytes
    } else {
      copy_units(0, units, 0);
    }
  }
  g.timings.clear();
  if (g.sm) g.timings = g.sm->timings();
  for (const PassTiming& t : g.pose->timings()) {
    if (g.sm && std::strcmp(t.name, "upload") == 0) continue;  // nothing uploaded by the pose stage
    // The state machines' commands, recorded into the pose command buffer: timed by their own.
    if (std::strcmp(t.name, GpuPoseEvaluator::kBeforeInterval) == 0) continue;
    if (!options_.evaluate_poses && std::strcmp(t.name, "readback") != 0) continue;
    g.timings.push_back(t);
  }
  return {};
}

// A GPU step of the tick in flight failed. WorldData holds the last completed tick for every rig
// not yet finished, so the CPU computes this tick for those from there: with the writes the GPU
// had taken (writes queued since stay for the next tick), or, where the host already ran the
// state machines (StateMachineStage::kCpu), only the poses.
void VulkanBackend::recover(WorldData& world, const VkStatus& why) {
  struct Held {
    bool done = false, host_advanced = false, taken = false;
    std::vector<ParameterWrite> writes;
    std::vector<LayerWeightWrite> weights;
  };
  std::vector<Held> held(world.rigs.size());
  for (std::size_t i = 0; i < world.rigs.size() && i < rigs_.size(); ++i) {
    RigGpu* g = rigs_[i].get();
    if (!g) continue;
    Held& h = held[i];
    h.done = tick_started_[i] && !g->in_flight;
    h.host_advanced = g->host_advanced;
    h.taken = g->in_flight && g->sm;
    if (h.taken) {
      h.writes = std::move(g->writes);
      h.weights = std::move(g->weights);
    }
  }
  fall_back(why);
  for (std::size_t i = 0; i < world.rigs.size(); ++i) {
    RigInstances& r = world.rigs[i];
    Held& h = held[i];
    if (h.done) continue;
    if (h.host_advanced) {
      scratch_.reserve(r.joint_count(), static_cast<std::uint32_t>(r.rig->float_curve_names.size()));
      cpu::evaluate_poses(r, 0, r.unit_count, scratch_);
    } else if (h.taken) {
      std::swap(r.pending_writes, h.writes);  // this tick's writes in front; the newer ones wait
      std::swap(r.pending_layer_weights, h.weights);
      cpu_->tick_rig(r, tick_dt_);
      std::swap(r.pending_writes, h.writes);
      std::swap(r.pending_layer_weights, h.weights);
    } else {
      cpu_->tick_rig(r, tick_dt_);
    }
  }
  ++world.tick;
}

void VulkanBackend::tick(WorldData& world, float dt) {
  begin_tick(world, dt);
  finish_tick(world);
}

void VulkanBackend::begin_tick(WorldData& world, float dt) {
  finish_tick(world);  // one tick in flight at a time
  if (!fell_back_ && dirty_) {
    const VkStatus s = resync(world);
    if (!s.ok()) fall_back(s);  // WorldData is complete here (synced before every change but unit edits)
  } else if (!fell_back_) {
    const VkStatus s = apply_unit_edits(world);
    if (!s.ok()) {
      fall_back(s);
      if (host_stale_) log("unit state since the last readback was lost; units continue from it");
    }
  }
  if (fell_back_) {
    cpu_->tick(world, dt);
    return;
  }
  tick_dt_ = dt;
  in_flight_ = true;
  tick_started_.assign(world.rigs.size(), 0);
  for (std::size_t i = 0; i < world.rigs.size(); ++i) {
    RigInstances& r = world.rigs[i];
    tick_started_[i] = 1;
    if (r.unit_count == 0) {
      r.pending_writes.clear();
      r.pending_layer_weights.clear();
      r.fired.clear();
      continue;
    }
    const VkStatus s = begin_rig(i, *rigs_[i], r, dt);
    if (!s.ok()) {
      tick_started_[i] = 0;  // not in flight: the CPU runs it
      for (std::size_t k = i + 1; k < tick_started_.size(); ++k) tick_started_[k] = 0;
      recover(world, s);
      return;
    }
  }
}

void VulkanBackend::finish_tick(WorldData& world) {
  if (!in_flight_) return;
  for (std::size_t i = 0; i < world.rigs.size(); ++i) {
    RigGpu& g = *rigs_[i];
    if (!g.in_flight) continue;
    const VkStatus s = finish_rig(g, world.rigs[i]);
    if (!s.ok()) {
      recover(world, s);
      return;
    }
  }
  in_flight_ = false;
  ++world.tick;
}

std::uint32_t VulkanBackend::event_overflow_reruns(std::uint32_t rig) const {
  if (rig >= rigs_.size() || !rigs_[rig] || !rigs_[rig]->sm) return 0;
  return rigs_[rig]->sm->overflow_reruns();
}

std::uint32_t VulkanBackend::event_capacity(std::uint32_t rig) const {
  if (rig >= rigs_.size() || !rigs_[rig] || !rigs_[rig]->sm) return 0;
  return rigs_[rig]->sm->event_capacity();
}

std::uint32_t VulkanBackend::fused_workgroup_cap(std::uint32_t rig) const {
  if (rig >= rigs_.size() || !rigs_[rig] || !rigs_[rig]->pose || !rigs_[rig]->pose->fused()) return 0;
  return rigs_[rig]->pose->fused_workgroup_cap();
}

VulkanBackend::PosePassForm VulkanBackend::pose_pass_form(std::uint32_t rig) const {
  if (rig >= rigs_.size() || !rigs_[rig] || !rigs_[rig]->pose) return {};
  const GpuPoseEvaluator& e = *rigs_[rig]->pose;
  if (!e.fused()) return {"separate", 0, false, 0};
  return {e.one_layer_pass() ? "pose_one_layer" : "pose_fused", e.fused_local_size(), e.list_matrices_pass(),
          e.one_layer_property_modes()};
}

bool VulkanBackend::poses_of_read_units_only(std::uint32_t rig) const {
  return rig < rigs_.size() && rigs_[rig] && rigs_[rig]->pose && rigs_[rig]->pose->evaluates_read_units_only();
}

std::uint32_t VulkanBackend::state_machine_local_size() const { return sm_pipelines_ ? sm_pipelines_->local_size : 0; }
bool VulkanBackend::state_machine_builtin_division() const { return sm_pipelines_ && sm_pipelines_->builtin_division; }

ThreadPool* VulkanBackend::readback_pool() {
  if (!readback_pool_) {
    const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
    const unsigned threads = options_.readback_threads > 0 ? options_.readback_threads : std::min(16u, cores);
    if (threads <= 1) return nullptr;
    readback_pool_ = std::make_unique<ThreadPool>(threads);
  }
  return readback_pool_.get();
}

std::optional<SubmissionLatency> VulkanBackend::submission_latency(std::uint32_t rig) const {
  if (rig >= rigs_.size() || !rigs_[rig] || !rigs_[rig]->pose) return std::nullopt;
  return rigs_[rig]->pose->latency();
}

std::vector<PassTiming> VulkanBackend::timings(std::uint32_t rig) const {
  if (rig >= rigs_.size() || !rigs_[rig]) return {};
  return rigs_[rig]->timings;
}

}  // namespace posecast::vk
