#include "vulkan/gpu_state_machine.h"

#include <algorithm>
#include <bit>
#include <cstdlib>
#include <cstring>
#include <utility>

#include "vulkan/spirv_shaders.h"

namespace posecast::vk {

namespace {

// Mirrors `Push` in shaders/sm_common.glsl.
struct PushConstants {
  std::uint32_t unit_count;
  std::uint32_t param_count;
  std::uint32_t layer_count;
  std::uint32_t contributors_per_unit;
  std::uint32_t row_invocations;
  std::uint32_t param_write_count;
  std::uint32_t weight_write_count;
  std::uint32_t event_capacity;
  float dt;
  std::uint32_t blend_node_count;
  std::uint32_t blend_child_count;
  std::uint32_t unit_stride;
};

constexpr std::uint32_t kApplyWritesLocalSize = 64;  // local_size_x of sm_apply_writes.comp

template <class T>
VkDeviceSize bytes_of(const std::vector<T>& v) {
  return static_cast<VkDeviceSize>(v.size() * sizeof(T));
}

constexpr std::uint32_t kNoWord = 0xFFFFFFFFu;

// P8: the last write of each word wins. `last[word]` holds 1 + the host index of the word's
// latest write (0: none): two linear passes and no sort, because a large world writes a
// parameter of every unit every tick (a sort of 1M keys costs tens of ms). Emits (word, bits)
// pairs in the host order of the winning writes and leaves `last` all zero again.
template <class Write, class WordOf, class BitsOf>
std::uint32_t dedupe_writes(std::span<const Write> writes, std::vector<std::uint32_t>& last, WordOf word_of,
                            BitsOf bits_of, std::uint32_t* out) {
  for (std::size_t i = 0; i < writes.size(); ++i) {
    const std::uint32_t word = word_of(writes[i]);
    if (word != kNoWord) last[word] = static_cast<std::uint32_t>(i + 1);
  }
  std::uint32_t count = 0;
  for (std::size_t i = 0; i < writes.size(); ++i) {
    const std::uint32_t word = word_of(writes[i]);
    if (word == kNoWord || last[word] != i + 1) continue;
    out[2 * std::size_t{count}] = word;
    out[2 * std::size_t{count} + 1] = bits_of(writes[i]);
    ++count;
  }
  for (std::uint32_t c = 0; c < count; ++c) last[out[2 * std::size_t{c}]] = 0;
  return count;
}

constexpr VkBufferUsageFlags kStorage =
    VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT;

}  // namespace

VkExpected<std::shared_ptr<GpuStateMachinePipelines>> GpuStateMachinePipelines::create(VulkanContext& ctx,
                                                                                     std::uint32_t local_size) {
  auto p = std::make_shared<GpuStateMachinePipelines>();
  if (local_size == 0) {
    local_size = kDefaultLocalSize;
    if (const char* env = std::getenv("POSECAST_GPU_SM_LOCAL_SIZE"); env != nullptr && *env != '\0')
      local_size = static_cast<std::uint32_t>(std::strtoul(env, nullptr, 10));
  }
  const VkPhysicalDeviceLimits& lim = ctx.limits();
  p->local_size = std::clamp<std::uint32_t>(local_size, 1u,
                                            std::max(1u, std::min(lim.maxComputeWorkGroupSize[0], lim.maxComputeWorkGroupInvocations)));
  if (const char* env = std::getenv("POSECAST_GPU_SM_BUILTIN_DIVISION"); env != nullptr && std::strcmp(env, "1") == 0)
    p->builtin_division = true;
  auto layout = ctx.create_storage_set_layout(GpuStateMachine::kBindingCount, "state-machine set layout");
  if (!layout.ok()) return layout.status();
  p->set_layout = layout.take();
  auto pl = ctx.create_pipeline_layout(p->set_layout, sizeof(PushConstants), "state-machine pipeline layout");
  if (!pl.ok()) return pl.status();
  p->pipeline_layout = pl.take();
  auto p1 = ctx.create_compute_pipeline(p->pipeline_layout, spirv::sm_apply_writes_code(), "sm_apply_writes");
  if (!p1.ok()) return p1.status();
  p->apply_writes = p1.take();
  return p;
}

VkExpected<VkPipeline> GpuStateMachinePipelines::state_machine(VulkanContext& ctx, const StateMachineShape& shape) const {
  auto it = state_machines_.find(shape);
  if (it == state_machines_.end()) {
    const std::uint32_t spec[] = {shape.max_children, shape.max_leaves, shape.max_frames, shape.max_layers, local_size,
                                  shape.features, builtin_division ? 1u : 0u, shape.private_weights,
                                  shape.private_consumed_words, shape.select_max, shape.lazy_weights};
    auto made = ctx.create_compute_pipeline(pipeline_layout, spirv::state_machine_code(), "state_machine", spec);
    if (!made.ok()) return made.status();
    it = state_machines_.emplace(shape, made.take()).first;
  }
  return it->second.get();
}

StateMachineShape state_machine_shape(const BakedRig& rig) {
  StateMachineShape s;
  s.max_layers = std::max<std::uint32_t>(1, static_cast<std::uint32_t>(rig.layers.size()));
  for (const baked::BakedBlendNode& n : rig.blend_nodes) s.max_children = std::max(s.max_children, n.child_count);
  // As evaluate_motion walks a tree rooted at any node (a state's or a synced layer's motion):
  // frames on its stack (a child tree is entered while fewer than BLEND_MAX_DEPTH are) and clip
  // leaves (at most STATE_MAX_LEAVES). memo[(node, depth)] = leaves below; bounded work per node.
  const std::size_t nodes = rig.blend_nodes.size();
  std::vector<std::int64_t> memo(nodes * (baked::BLEND_MAX_DEPTH + 1), -1);
  auto walk = [&](auto&& self, std::uint32_t node, std::uint32_t depth) -> std::uint64_t {
    s.max_frames = std::max(s.max_frames, depth);
    std::int64_t& m = memo[node * (baked::BLEND_MAX_DEPTH + 1) + depth];
    if (m >= 0) return static_cast<std::uint64_t>(m);
    std::uint64_t leaves = 0;
    const baked::BakedBlendNode& n = rig.blend_nodes[node];
    for (std::uint32_t i = 0; i < n.child_count; ++i) {
      const std::size_t ci = std::size_t{n.first_child} + i;
      if (ci >= rig.blend_children.size()) break;
      const baked::BakedBlendChild& c = rig.blend_children[ci];
      if (c.motion_kind == baked::MOTION_CLIP) {
        ++leaves;
      } else if (c.motion_kind == baked::MOTION_BLEND_TREE && depth < baked::BLEND_MAX_DEPTH && c.motion_index < nodes) {
        leaves += self(self, c.motion_index, depth + 1);
      }
      leaves = std::min<std::uint64_t>(leaves, baked::STATE_MAX_LEAVES);
    }
    m = static_cast<std::int64_t>(leaves);
    return leaves;
  };
  for (std::uint32_t n = 0; n < nodes; ++n)
    s.max_leaves = std::max<std::uint32_t>(s.max_leaves, static_cast<std::uint32_t>(walk(walk, n, 1)));
  s.features = rig_features(rig);
  if (const char* env = std::getenv("POSECAST_GPU_SM_ALL_FEATURES"); env != nullptr && std::strcmp(env, "1") == 0)
    s.features = baked::SM_FEATURE_ALL;
  const std::size_t children = rig.blend_children.size();
  const std::size_t words = (rig.parameters.size() + 31) / 32;
  if (children <= StateMachineShape::kPrivateWeightsMax) s.private_weights = static_cast<std::uint32_t>(children);
  if (words <= StateMachineShape::kPrivateConsumedWordsMax) s.private_consumed_words = static_cast<std::uint32_t>(words);
  if (const char* env = std::getenv("POSECAST_GPU_SM_PRIVATE_SCRATCH"); env != nullptr && std::strcmp(env, "0") == 0)
    s.private_weights = s.private_consumed_words = 0;
  if (const char* env = std::getenv("POSECAST_GPU_SM_SELECT"); env != nullptr && std::strcmp(env, "0") == 0)
    s.select_max = 0;
  if (const char* env = std::getenv("POSECAST_GPU_SM_LAZY_WEIGHTS"); env != nullptr && std::strcmp(env, "1") == 0)
    s.lazy_weights = nodes <= StateMachineShape::kLazyWeightsMaxNodes ? 1u : 0u;
  return s;
}

std::uint32_t rig_features(const BakedRig& rig) {
  std::uint32_t f = 0;
  for (const baked::BakedTransition& t : rig.transitions) {
    if (t.interruption_source != baked::INTERRUPT_NONE) f |= baked::SM_FEATURE_INTERRUPTIONS;
    if (t.target_kind != baked::TARGET_STATE) f |= baked::SM_FEATURE_SUB_MACHINES;
  }
  for (const baked::BakedLayer& l : rig.layers) {
    if ((l.flags & baked::LAYER_FLAG_ANY_STATE_IGNORES_INTERRUPTION_SOURCE) != 0u) f |= baked::SM_FEATURE_INTERRUPTIONS;
    if (l.synced_layer != baked::PC_NONE) f |= baked::SM_FEATURE_SYNCED_LAYERS;
  }
  for (const baked::BakedBlendNode& n : rig.blend_nodes) {
    if (n.type == baked::BLEND_SIMPLE_DIRECTIONAL_2D || n.type == baked::BLEND_FREEFORM_DIRECTIONAL_2D ||
        n.type == baked::BLEND_FREEFORM_CARTESIAN_2D)
      f |= baked::SM_FEATURE_BLEND_2D;
    else if (n.type != baked::BLEND_1D)
      f |= baked::SM_FEATURE_BLEND_DIRECT;
  }
  for (const baked::BakedClip& c : rig.clips)
    if (c.event_count != 0) f |= baked::SM_FEATURE_CLIP_EVENTS;
  return f;
}

VkExpected<std::unique_ptr<GpuStateMachine>> GpuStateMachine::create(
    VulkanContext& ctx, std::shared_ptr<const GpuStateMachinePipelines> pipelines, std::shared_ptr<const BakedRig> rig,
    std::uint32_t unit_count, const Buffer& contributors, const Buffer& requests, std::uint32_t initial_event_capacity,
    std::uint32_t capacity) {
  std::unique_ptr<GpuStateMachine> sm(new GpuStateMachine(ctx));
  if (!pipelines) {
    auto p = GpuStateMachinePipelines::create(ctx);
    if (!p.ok()) return p.status();
    pipelines = p.take();
  }
  sm->pipelines_ = std::move(pipelines);
  VkStatus s = sm->init(std::move(rig), unit_count, std::max(capacity, unit_count), contributors, requests,
                        initial_event_capacity);
  if (!s.ok()) return s;
  return sm;
}

GpuStateMachine::~GpuStateMachine() = default;

VkStatus GpuStateMachine::init(std::shared_ptr<const BakedRig> rig, std::uint32_t unit_count, std::uint32_t capacity,
                               const Buffer& contributors, const Buffer& requests,
                               std::uint32_t initial_event_capacity) {
  if (!rig || capacity == 0 || rig->layers.empty()) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuStateMachine: no layers or zero units");
  }
  rig_ = std::move(rig);
  const BakedRig& r = *rig_;
  const StateMachineShape shape = state_machine_shape(r);
  auto sm = pipelines_->state_machine(ctx_, shape);
  if (!sm.ok()) return sm.status();
  state_machine_ = sm.value();
  unit_count_ = unit_count;
  capacity_ = capacity;
  param_count_ = static_cast<std::uint32_t>(r.parameters.size());
  layer_count_ = static_cast<std::uint32_t>(r.layers.size());
  contributors_ = &contributors;
  requests_ = &requests;
  // The shaders' record planes are capacity_ units apart in the evaluator's buffers too.
  const VkDeviceSize contributor_room = VkDeviceSize{capacity_} * r.contributors_per_unit * sizeof(baked::Contributor);
  const VkDeviceSize request_room = VkDeviceSize{capacity_} * layer_count_ * sizeof(baked::LayerPoseRequest);
  if (contributors.size() != std::max<VkDeviceSize>(contributor_room, 16) ||
      requests.size() != std::max<VkDeviceSize>(request_room, 16)) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                             "GpuStateMachine: the pose evaluator's contributor and request buffers are not sized for " +
                                 std::to_string(capacity_) + " units");
  }
  set_unit_count(unit_count);
  const VkDeviceSize range = ctx_.limits().maxStorageBufferRange;
  auto make = [&](Buffer& out, VkDeviceSize bytes, MemoryKind kind, const char* what) -> VkStatus {
    const VkDeviceSize size = std::max<VkDeviceSize>(bytes, 16);  // empty arrays still bind a buffer
    if (size > range) {
      return VkStatus::failure(VK_ERROR_OUT_OF_DEVICE_MEMORY,
                               std::string("GpuStateMachine: ") + what + " needs " + std::to_string(size) +
                                   " bytes, more than maxStorageBufferRange " + std::to_string(range));
    }
    VkExpected<Buffer> b = ctx_.create_buffer(size, kStorage, kind, what);
    if (!b.ok()) return b.status();
    out = b.take();
    return {};
  };
  struct Source {
    const void* data;
    VkDeviceSize bytes;
    const char* what;
  };
  const Source constants[] = {
      {r.parameters.data(), bytes_of(r.parameters), "parameters"},
      {r.conditions.data(), bytes_of(r.conditions), "conditions"},
      {r.transitions.data(), bytes_of(r.transitions), "transitions"},
      {r.routings.data(), bytes_of(r.routings), "routings"},
      {r.states.data(), bytes_of(r.states), "states"},
      {r.machines.data(), bytes_of(r.machines), "machines"},
      {r.layers.data(), bytes_of(r.layers), "layers"},
      {r.blend_nodes.data(), bytes_of(r.blend_nodes), "blend_nodes"},
      {r.blend_children.data(), bytes_of(r.blend_children), "blend_children"},
      {r.synced_motions.data(), bytes_of(r.synced_motions), "synced_motions"},
      {r.clips.data(), bytes_of(r.clips), "clips"},
      {r.events.data(), bytes_of(r.events), "events"},
  };
  owned_.resize(std::size(constants));
  for (std::size_t i = 0; i < std::size(constants); ++i) {
    VkStatus s = make(owned_[i], constants[i].bytes, MemoryKind::kDevice, constants[i].what);
    if (!s.ok()) return s;
    if (constants[i].bytes > 0) {
      s = ctx_.upload(owned_[i], 0, constants[i].data, constants[i].bytes, constants[i].what);
      if (!s.ok()) return s;
    }
  }
  // Every per-unit buffer and table has room for capacity_ units (unit_count_ of them in use).
  last_param_write_.assign(std::size_t{capacity_} * param_count_, 0);
  last_weight_write_.assign(std::size_t{capacity_} * layer_count_, 0);
  const VkDeviceSize param_bytes = VkDeviceSize{capacity_} * param_count_ * sizeof(std::uint32_t);
  const VkDeviceSize state_bytes = VkDeviceSize{capacity_} * layer_count_ * sizeof(baked::LayerState);
  for (int i = 0; i < 2; ++i) {
    VkStatus s = make(params_[i], param_bytes, MemoryKind::kDevice, "parameters (per unit)");
    if (s.ok()) s = make(states_[i], state_bytes, MemoryKind::kDevice, "layer states");
    if (!s.ok()) return s;
  }
  // Scratch the shader keeps in private memory needs no buffer (make binds 16 bytes).
  VkStatus s = make(consumed_, shape.private_consumed_words > 0 ? 0 : param_bytes, MemoryKind::kDevice,
                    "consumed triggers");
  if (s.ok())
    s = make(blend_weights_,
             shape.private_weights > 0 ? 0 : VkDeviceSize{capacity_} * r.blend_children.size() * sizeof(float),
             MemoryKind::kDevice, "blend weights");
  if (s.ok()) s = make(counter_, sizeof(std::uint32_t), MemoryKind::kDevice, "fired event counter");
  if (s.ok()) s = make(writes_, 16, MemoryKind::kUpload, "parameter writes");
  if (!s.ok()) return s;
  writes_capacity_ = 2;
  // Most ticks fire far fewer events than units; the list grows (and the pass re-runs) if not.
  s = grow_events(initial_event_capacity > 0
                      ? initial_event_capacity
                      : std::max<std::uint32_t>(1024, std::min<std::uint32_t>(capacity_, 1u << 20)));
  if (!s.ok()) return s;

  auto pool = ctx_.create_descriptor_pool(2, 2 * kBindingCount, "state-machine descriptor pool");
  if (!pool.ok()) return pool.status();
  descriptor_pool_ = pool.take();
  for (int i = 0; i < 2; ++i) {
    auto set = ctx_.allocate_descriptor_set(descriptor_pool_, pipelines_->set_layout, "state-machine set");
    if (!set.ok()) return set.status();
    sets_[i] = set.value();
  }
  write_sets();
  // Its own command buffer serves overflow re-runs; its timestamps go into the tick's.
  auto slot = CommandSlot::create(ctx_, kTimestampCount, "state machine");
  if (!slot.ok()) return slot.status();
  slot_ = slot.take();
  timings_.reserve(kTimestampCount - 1);
  return {};
}

VkStatus GpuStateMachine::grow_events(std::uint32_t capacity) {
  const VkDeviceSize range = ctx_.limits().maxStorageBufferRange;
  const VkDeviceSize max_events = range / sizeof(baked::FiredEvent);
  if (capacity > max_events) capacity = static_cast<std::uint32_t>(max_events);
  // In host-visible memory: the pass writes the few events of a tick (a few kilobytes) across the
  // link itself, where copying them after it cost a fixed ~0.03 ms of GPU time per tick on an H100
  // (docs/performance.md). Coherent, so that no tick flushes or invalidates the whole list (up to
  // 36 MB) on devices whose cached host memory is not. The ranks start zeroed: finish() reads up
  // to the first 0.
  VkExpected<Buffer> f = ctx_.create_buffer(VkDeviceSize{capacity} * sizeof(baked::FiredEvent), kStorage,
                                            MemoryKind::kShared, "fired events");
  if (!f.ok()) return f.status();
  VkExpected<Buffer> q = ctx_.create_buffer(VkDeviceSize{capacity} * sizeof(std::uint32_t), kStorage,
                                            MemoryKind::kShared, "fired event ranks");
  if (!q.ok()) return q.status();
  std::memset(q.value().mapped(), 0, VkDeviceSize{capacity} * sizeof(std::uint32_t));
  fired_ = f.take();
  fired_seq_ = q.take();
  event_capacity_ = capacity;
  if (sets_[0] != VK_NULL_HANDLE) write_sets();
  return {};
}

void GpuStateMachine::write_sets() {
  for (int c = 0; c < 2; ++c) {
    VkBuffer h[kBindingCount];
    for (std::uint32_t i = 0; i < kParamsIn; ++i) h[i] = owned_[i].get();
    h[kParamsIn] = params_[c].get();
    h[kParamsOut] = params_[1 - c].get();
    h[kStatesIn] = states_[c].get();
    h[kStatesOut] = states_[1 - c].get();
    h[kConsumed] = consumed_.get();
    h[kContributors] = contributors_->get();
    h[kRequests] = requests_->get();
    h[kFired] = fired_.get();
    h[kFiredSeq] = fired_seq_.get();
    h[kCounter] = counter_.get();
    h[kWrites] = writes_.get();
    h[kBlendWeights] = blend_weights_.get();
    ctx_.write_storage_set(sets_[c], h);
  }
}

VkStatus GpuStateMachine::upload_state(std::span<const std::uint32_t> params,
                                       std::span<const baked::LayerState> layer_states) {
  if (params.size() != std::size_t{unit_count_} * param_count_ ||
      layer_states.size() != std::size_t{unit_count_} * layer_count_) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuStateMachine::upload_state: wrong sizes");
  }
  const std::array<UnitArray, 2> a = unit_arrays(params, layer_states);
  VkStatus s = upload_units(ctx_, a[0], unit_count_, "parameters (per unit)");
  if (!s.ok()) return s;
  return upload_units(ctx_, a[1], unit_count_, "layer states");
}

VkStatus GpuStateMachine::download_state(std::span<std::uint32_t> params, std::span<baked::LayerState> layer_states,
                                         std::span<baked::Contributor> contributors,
                                         std::span<baked::LayerPoseRequest> requests) {
  auto bad = [](std::size_t n, VkDeviceSize bytes, std::size_t elem) { return n != 0 && n * elem != bytes; };
  if (bad(params.size(), VkDeviceSize{unit_count_} * param_count_ * 4, 4) ||
      bad(layer_states.size(), VkDeviceSize{unit_count_} * layer_count_ * sizeof(baked::LayerState),
          sizeof(baked::LayerState)) ||
      bad(contributors.size(), contributor_bytes_, sizeof(baked::Contributor)) ||
      bad(requests.size(), request_bytes_, sizeof(baked::LayerPoseRequest))) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuStateMachine::download_state: wrong sizes");
  }
  const std::array<UnitArray, 2> a = unit_arrays({}, {});
  const std::array<UnitArray, 2> inputs = pose_input_arrays();
  VkStatus s;
  if (!params.empty()) s = download_units(ctx_, a[0], unit_count_, params.data(), "parameters (per unit)");
  if (s.ok() && !layer_states.empty()) s = download_units(ctx_, a[1], unit_count_, layer_states.data(), "layer states");
  if (s.ok() && !contributors.empty()) s = download_units(ctx_, inputs[0], unit_count_, contributors.data(), "contributors");
  if (s.ok() && !requests.empty()) s = download_units(ctx_, inputs[1], unit_count_, requests.data(), "pose requests");
  return s;
}

VkStatus GpuStateMachine::prepare(std::span<const ParameterWrite> writes, std::span<const LayerWeightWrite> weights,
                                  float dt, bool readback_state) {
  dt_ = dt;
  readback_state_ = readback_state;
  const std::size_t need = writes.size() + weights.size();
  if (need >= 0xFFFFFFFFu) return VkStatus::failure(VK_ERROR_OUT_OF_HOST_MEMORY, "GpuStateMachine: too many writes");
  if (need > writes_capacity_) {
    const std::uint32_t cap = static_cast<std::uint32_t>(std::max<std::size_t>(need, 2 * writes_capacity_));
    VkExpected<Buffer> b = ctx_.create_buffer(VkDeviceSize{cap} * 8, kStorage, MemoryKind::kUpload, "parameter writes");
    if (!b.ok()) return b.status();
    writes_ = b.take();
    writes_capacity_ = cap;
    write_sets();
  }
  auto* out = static_cast<std::uint32_t*>(writes_.mapped());
  const std::uint32_t pw = dedupe_writes(
      writes, last_param_write_,
      [&](const ParameterWrite& w) {
        return w.slot < unit_count_ && w.parameter < param_count_ ? w.slot * param_count_ + w.parameter : kNoWord;
      },
      [](const ParameterWrite& w) { return w.bits; }, out);
  const std::uint32_t ww = dedupe_writes(
      weights, last_weight_write_,
      [&](const LayerWeightWrite& w) {
        return w.slot < unit_count_ && w.layer < layer_count_ ? w.slot * layer_count_ + w.layer : kNoWord;
      },
      [](const LayerWeightWrite& w) { return std::bit_cast<std::uint32_t>(w.weight); }, out + 2 * std::size_t{pw});
  recorded_writes_[0] = pw;
  recorded_writes_[1] = ww;
  if (readback_state_ && !state_readback_.get()) {
    // Room for capacity_ units' contributors and requests: the unit count may grow into it.
    const VkDeviceSize bytes = params_[0].size() + states_[0].size() +
                               VkDeviceSize{capacity_} * rig_->contributors_per_unit * sizeof(baked::Contributor) +
                               VkDeviceSize{capacity_} * layer_count_ * sizeof(baked::LayerPoseRequest);
    VkExpected<Buffer> b = ctx_.create_buffer(bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryKind::kReadback,
                                              "state readback");
    if (!b.ok()) return b.status();
    state_readback_ = b.take();
  }
  return {};
}

void GpuStateMachine::dispatch(VkCommandBuffer cb, VkPipeline p, std::uint32_t local_size, std::uint32_t invocations,
                               std::uint32_t param_writes, std::uint32_t weight_writes) {
  const std::uint32_t max_x = std::max<std::uint32_t>(ctx_.limits().maxComputeWorkGroupCount[0], 1u);
  const std::uint32_t groups = (invocations + local_size - 1) / local_size;
  const std::uint32_t gx = std::min(groups, max_x);
  const std::uint32_t gy = (groups + gx - 1) / gx;
  const PushConstants push{unit_count_,
                           param_count_,
                           layer_count_,
                           rig_->contributors_per_unit,
                           gx * local_size,
                           param_writes,
                           weight_writes,
                           event_capacity_,
                           dt_,
                           static_cast<std::uint32_t>(rig_->blend_nodes.size()),
                           static_cast<std::uint32_t>(rig_->blend_children.size()),
                           capacity_};
  vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, p);
  vkCmdPushConstants(cb, pipelines_->pipeline_layout.get(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push), &push);
  vkCmdDispatch(cb, gx, gy, 1);
}

// The state_machine dispatch and the copy of the event list (shared by record() and a re-run).
void GpuStateMachine::record_state_machine(VkCommandBuffer cb) {
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipelines_->pipeline_layout.get(), 0, 1, &sets_[cur_], 0, nullptr);
  dispatch(cb, state_machine_, pipelines_->local_size, unit_count_, recorded_writes_[0], recorded_writes_[1]);
}

void GpuStateMachine::record(VkCommandBuffer cb) {
  std::uint32_t ts = 0;
  const bool timestamps = slot_.has_timestamps();
  auto stamp = [&](VkPipelineStageFlagBits stage) {
    if (timestamps) vkCmdWriteTimestamp(cb, stage, slot_.timestamps.get(), ts++);
  };
  if (timestamps) vkCmdResetQueryPool(cb, slot_.timestamps.get(), 0, kTimestampCount);
  stamp(VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT);
  // Pass "upload": the deduplicated writes (host-visible buffer, written before submission).
  vkCmdFillBuffer(cb, counter_.get(), 0, sizeof(std::uint32_t), 0u);
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipelines_->pipeline_layout.get(), 0, 1, &sets_[cur_], 0, nullptr);
  const std::uint32_t writes = recorded_writes_[0] + recorded_writes_[1];
  if (writes > 0)
    dispatch(cb, pipelines_->apply_writes.get(), kApplyWritesLocalSize, writes, recorded_writes_[0], recorded_writes_[1]);
  memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
          VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
          VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
  stamp(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
  // Pass "state_machine".
  record_state_machine(cb);
  stamp(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
  // Contributors/requests feed the pose passes; the state goes to the host by copies, the event
  // list, in host-visible memory, directly.
  memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
          VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_HOST_BIT,
          VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_HOST_READ_BIT);
  if (readback_state_) {
    // The tick's outputs, each array compact (unit_count_ units), in readback_arrays' order.
    VkDeviceSize at = 0;
    for (const UnitArray& a : readback_arrays()) {
      record_copy_to_compact(cb, a, unit_count_, state_readback_, at);
      at += VkDeviceSize{unit_count_} * a.unit_bytes;
    }
  }
  // The pose evaluator ends the command buffer with transfer -> host.
}

std::uint32_t GpuStateMachine::listed_events() const {
  const auto* seq = static_cast<const std::uint32_t*>(fired_seq_.mapped());
  std::uint32_t n = 0;
  while (n < event_capacity_ && seq[n] != 0) ++n;
  return n;
}

VkStatus GpuStateMachine::finish(std::vector<baked::FiredEvent>& fired) {
  VkStatus s;
  if (readback_state_) s = state_readback_.invalidate();
  if (!s.ok()) return s;
  timings_.clear();
  if (slot_.has_timestamps()) {
    std::uint64_t stamps[kTimestampCount] = {};
    VkResult r = vkGetQueryPoolResults(ctx_.device(), slot_.timestamps.get(), 0, kTimestampCount, sizeof(stamps), stamps,
                                       sizeof(std::uint64_t), VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT);
    if (r != VK_SUCCESS) return VkStatus::failure(r, "vkGetQueryPoolResults (state machine)");
    const double ns = static_cast<double>(ctx_.info().timestamp_period_ns);
    timings_.push_back({"upload", static_cast<double>(stamps[1] - stamps[0]) * ns * 1e-6});
    timings_.push_back({"state_machine", static_cast<double>(stamps[2] - stamps[1]) * ns * 1e-6});
  }
  // The appends took consecutive entries from 0: the list ends at the first rank of 0. A full list
  // may have dropped events: the counter (downloaded only then) says how many fired. If more than
  // it holds, grow it and re-run the pass on the same (double-buffered) inputs, which rewrites the
  // same outputs and the complete list.
  std::uint32_t count = listed_events();
  if (count == event_capacity_ && count > 0) {
    std::uint32_t fired_count = 0;
    s = ctx_.download(counter_, 0, &fired_count, sizeof fired_count, "fired event counter");
    if (!s.ok()) return s;
    if (fired_count > event_capacity_) {
      ++overflow_reruns_;
      s = grow_events(std::max(fired_count + fired_count / 2, 2 * event_capacity_));
      if (!s.ok()) return s;
      if (fired_count > event_capacity_) {
        return VkStatus::failure(VK_ERROR_OUT_OF_DEVICE_MEMORY, "GpuStateMachine: " + std::to_string(fired_count) +
                                                                    " events exceed the largest list");
      }
      VkCommandBuffer cb = slot_.cmd.handle;
      s = slot_.begin("state-machine re-run");
      if (!s.ok()) return s;
      vkCmdFillBuffer(cb, counter_.get(), 0, sizeof(std::uint32_t), 0u);
      memory_barrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                     VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
      record_state_machine(cb);
      memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_HOST_BIT,
                     VK_ACCESS_HOST_READ_BIT);
      s = slot_.end("state-machine re-run");
      if (s.ok()) s = ctx_.submit(slot_.cmd, slot_.fence, "state-machine re-run");
      if (s.ok()) s = ctx_.wait_and_reset(slot_.fence, UINT64_MAX, "state-machine re-run");
      if (!s.ok()) return s;
      count = listed_events();
      if (count != fired_count) {
        return VkStatus::failure(VK_ERROR_UNKNOWN, "GpuStateMachine: the re-run listed " + std::to_string(count) +
                                                       " events of " + std::to_string(fired_count));
      }
    }
  }
  const auto* ev = static_cast<const baked::FiredEvent*>(fired_.mapped());
  auto* seq = static_cast<std::uint32_t*>(fired_seq_.mapped());
  order_.clear();
  for (std::uint32_t i = 0; i < count; ++i) order_.push_back({std::uint64_t{ev[i].unit} << 32 | (seq[i] - 1), i});
  std::sort(order_.begin(), order_.end());
  fired.clear();
  for (const auto& [key, i] : order_) fired.push_back(ev[i]);
  // The next tick's list ends where its own appends end.
  std::memset(seq, 0, std::size_t{count} * sizeof(std::uint32_t));
  cur_ = 1 - cur_;
  return {};
}

void GpuStateMachine::set_unit_count(std::uint32_t units) {
  unit_count_ = units;
  contributor_bytes_ = VkDeviceSize{unit_count_} * rig_->contributors_per_unit * sizeof(baked::Contributor);
  request_bytes_ = VkDeviceSize{unit_count_} * layer_count_ * sizeof(baked::LayerPoseRequest);
}

std::array<UnitArray, 2> GpuStateMachine::unit_arrays(std::span<const std::uint32_t> params,
                                                      std::span<const baked::LayerState> layer_states) const {
  // This tick's inputs: the pass rewrites every unit's outputs from them. Layer states in planes.
  return {UnitArray{&params_[cur_], VkDeviceSize{param_count_} * sizeof(std::uint32_t), params.data(),
                    params.size_bytes(), 0},
          UnitArray{&states_[cur_], VkDeviceSize{layer_count_} * sizeof(baked::LayerState), layer_states.data(),
                    layer_states.size_bytes(), capacity_}};
}

VkStatus GpuStateMachine::edit_units(const UnitEdits& edits, std::span<const std::uint32_t> params,
                                     std::span<const baked::LayerState> layer_states) {
  if (edits.unit_count > capacity_) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuStateMachine::edit_units: " +
                                                                 std::to_string(edits.unit_count) + " units, room for " +
                                                                 std::to_string(capacity_));
  }
  const std::array<UnitArray, 2> arrays = unit_arrays(params, layer_states);
  VkStatus s = apply_unit_edits(ctx_, slot_, edit_staging_, arrays, edits, "unit edits (state machines)");
  if (!s.ok()) return s;
  set_unit_count(edits.unit_count);
  return {};
}

VkStatus GpuStateMachine::copy_units_from(const GpuStateMachine& old) {
  if (old.rig_ != rig_ || old.unit_count_ > capacity_) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuStateMachine::copy_units_from: another rig or too many units");
  }
  const std::array<UnitArray, 2> from = old.unit_arrays({}, {}), to = unit_arrays({}, {});
  VkStatus s = copy_unit_rows(ctx_, slot_, from, to, old.unit_count_, "unit rows into larger buffers (state machines)");
  if (!s.ok()) return s;
  set_unit_count(old.unit_count_);
  return {};
}

void GpuStateMachine::copy_state(std::span<std::uint32_t> params, std::span<baked::LayerState> layer_states,
                                 std::span<baked::Contributor> contributors,
                                 std::span<baked::LayerPoseRequest> requests) const {
  if (!state_readback_.get()) return;
  const auto* bytes = static_cast<const unsigned char*>(state_readback_.mapped());
  void* out[] = {params.data(), layer_states.data(), contributors.data(), requests.data()};
  const VkDeviceSize room[] = {params.size_bytes(), layer_states.size_bytes(), contributors.size_bytes(),
                               requests.size_bytes()};
  VkDeviceSize at = 0;
  const std::array<UnitArray, 4> arrays = readback_arrays();
  for (std::size_t i = 0; i < arrays.size(); ++i) {
    const VkDeviceSize n = VkDeviceSize{unit_count_} * arrays[i].unit_bytes;
    if (room[i] >= n) rows_from_compact(arrays[i], bytes + at, unit_count_, out[i]);
    at += n;
  }
}

std::array<UnitArray, 2> GpuStateMachine::pose_input_arrays() const {
  return {UnitArray{contributors_, VkDeviceSize{rig_->contributors_per_unit} * sizeof(baked::Contributor), nullptr, 0,
                    capacity_},
          UnitArray{requests_, VkDeviceSize{layer_count_} * sizeof(baked::LayerPoseRequest), nullptr, 0, capacity_}};
}

std::array<UnitArray, 4> GpuStateMachine::readback_arrays() const {
  // What the tick writes (record(), before finish() swaps the buffers: [1 - cur_]); copy_state
  // uses only their layouts.
  const int out = 1 - cur_;
  const std::array<UnitArray, 2> inputs = pose_input_arrays();
  return {UnitArray{&params_[out], VkDeviceSize{param_count_} * sizeof(std::uint32_t), nullptr, 0, 0},
          UnitArray{&states_[out], VkDeviceSize{layer_count_} * sizeof(baked::LayerState), nullptr, 0, capacity_},
          inputs[0], inputs[1]};
}

}  // namespace posecast::vk
