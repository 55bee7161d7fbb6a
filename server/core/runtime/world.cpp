#include "core/runtime/world.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/runtime/cpu/cpu_backend.h"
#include "core/runtime/cpu/hierarchy.h"
#include "core/runtime/cpu/state_machine_stage.h"

namespace posecast {

namespace {

baked::Mat3x4 identity3x4() {
  baked::Mat3x4 m{};
  m.m[0] = m.m[5] = m.m[10] = 1.0f;
  return m;
}

std::uint32_t float_bits(float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}

// Moves the per-unit block of `count` elements at slot `from` to slot `to`.
template <class T>
void move_block(std::vector<T>& v, std::size_t count, std::uint32_t from, std::uint32_t to) {
  if (count == 0 || from == to) return;
  std::copy_n(v.begin() + static_cast<std::ptrdiff_t>(from * count), count,
              v.begin() + static_cast<std::ptrdiff_t>(to * count));
}

// Calls f(array, elements per unit) for every per-unit array of `r`: the one list of them.
template <class F>
void for_each_unit_array(RigInstances& r, F&& f) {
  const BakedRig& rig = *r.rig;
  const std::size_t layers = rig.layers.size();
  const std::size_t joints = rig.joint_count();
  f(r.params, rig.parameters.size());
  f(r.root_transforms, 1);
  f(r.layer_states, layers);
  f(r.frozen_poses, rig.needs_frozen_pose ? layers * joints : 0);
  f(r.contributors, rig.contributors_per_unit);
  f(r.pose_requests, layers);
  f(r.consumed_triggers, rig.parameters.size());
  f(r.local_poses, joints);
  f(r.model_poses, joints);
  f(r.skinning, joints);
  f(r.float_curves, rig.float_curve_names.size());
}

void resize_all(RigInstances& r, std::uint32_t units) {
  for_each_unit_array(r, [&](auto& v, std::size_t per_unit) { v.resize(units * per_unit); });
}

}  // namespace

World::World(WorldOptions options)
    : options_(options), backend_(std::make_unique<CpuBackend>(options.threads)) {}

World::~World() = default;

RigId World::add_rig(std::shared_ptr<const BakedRig> rig) {
  backend_->sync_to_world(data_);
  RigInstances r;
  r.rig = std::move(rig);
  data_.rigs.push_back(std::move(r));
  slot_to_unit_.emplace_back();
  backend_->on_world_changed(data_);
  read_units_dirty_ = read_units_set_;
  return static_cast<RigId>(data_.rigs.size() - 1);
}

UnitId World::create_unit(RigId rig_id) {
  if (rig_id >= data_.rigs.size()) return kInvalidUnit;
  RigInstances& r = data_.rigs[rig_id];
  const BakedRig& rig = *r.rig;
  backend_->before_units_change(data_, rig_id, r.unit_count + 1);
  const std::uint32_t slot = r.unit_count;
  resize_all(r, slot + 1);
  r.unit_count = slot + 1;

  r.root_transforms[slot] = identity3x4();
  const std::uint32_t joints = rig.joint_count();
  for (std::uint32_t j = 0; j < joints; ++j) {
    baked::PoseTransform& p = r.local_poses[slot * joints + j];
    const baked::BakedJoint& b = rig.joints[j];
    std::copy_n(b.bind_t, 3, p.t);
    std::copy_n(b.bind_r, 4, p.r);
    std::copy_n(b.bind_s, 3, p.s);
  }
  std::span<const baked::PoseTransform> local(r.local_poses.data() + slot * joints, joints);
  std::span<baked::Mat3x4> model(r.model_poses.data() + slot * joints, joints);
  cpu::local_to_model(rig, local, model);
  cpu::skinning_matrices(rig, model, std::span<baked::Mat3x4>(r.skinning.data() + slot * joints, joints));
  cpu::init_unit(r, slot);

  const UnitId id = static_cast<UnitId>(units_.size());
  units_.push_back({rig_id, slot, true});
  slot_to_unit_[rig_id].push_back(id);
  backend_->on_units_created(data_, rig_id, slot, 1);
  return id;
}

void World::reserve_units(RigId rig_id, std::uint32_t units) {
  if (rig_id >= data_.rigs.size()) return;
  RigInstances& r = data_.rigs[rig_id];
  r.reserved_units = std::max(r.reserved_units, units);
  // At least doubling where it grows, so that reserving a little more request after request
  // (CreateUnits of one unit) stays amortized as create_unit's own growth is.
  auto room = [](auto& v, std::size_t need) {
    if (need > v.capacity()) v.reserve(std::max(need, 2 * v.capacity()));
  };
  for_each_unit_array(r, [&](auto& v, std::size_t per_unit) { room(v, std::size_t{units} * per_unit); });
  room(slot_to_unit_[rig_id], units);
  room(units_, units_.size() + (units > r.unit_count ? units - r.unit_count : 0));
}

bool World::destroy_unit(UnitId unit) {
  const UnitLocation* loc = locate(unit);
  if (!loc) return false;
  const RigId rig_id = loc->rig;
  const std::uint32_t slot = loc->slot;
  backend_->before_units_change(data_, rig_id, data_.rigs[rig_id].unit_count - 1);
  RigInstances& r = data_.rigs[rig_id];
  const std::uint32_t last = r.unit_count - 1;

  // Queued writes of the destroyed unit are dropped; those of the moved unit follow it.
  std::erase_if(r.pending_writes, [&](const ParameterWrite& w) { return w.slot == slot; });
  std::erase_if(r.pending_layer_weights, [&](const LayerWeightWrite& w) { return w.slot == slot; });
  for (auto& w : r.pending_writes)
    if (w.slot == last) w.slot = slot;
  for (auto& w : r.pending_layer_weights)
    if (w.slot == last) w.slot = slot;

  for_each_unit_array(r, [&](auto& v, std::size_t per_unit) { move_block(v, per_unit, last, slot); });
  // Events of the last tick refer to slots; drop the destroyed unit's and re-point the moved one's.
  std::erase_if(r.fired, [&](const baked::FiredEvent& e) { return e.unit == slot; });
  for (auto& e : r.fired)
    if (e.unit == last) e.unit = slot;

  std::vector<UnitId>& slots = slot_to_unit_[rig_id];
  const UnitId moved = slots[last];
  slots[slot] = moved;
  units_[moved].slot = slot;
  slots.pop_back();
  units_[unit].alive = false;
  r.unit_count = last;
  read_units_dirty_ = read_units_set_;  // the moved unit's slot
  resize_all(r, last);
  backend_->on_unit_destroyed(data_, rig_id, slot, last);
  return true;
}

const World::UnitLocation* World::locate(UnitId unit) const {
  if (unit >= units_.size() || !units_[unit].alive) return nullptr;
  return &units_[unit];
}

bool World::alive(UnitId unit) const { return locate(unit) != nullptr; }

std::optional<World::Slot> World::slot_of(UnitId unit) const {
  const UnitLocation* loc = locate(unit);
  if (!loc) return std::nullopt;
  return Slot{loc->rig, loc->slot};
}

void World::sync() { backend_->sync_to_world(data_); }

std::size_t World::unit_count() const {
  std::size_t n = 0;
  for (const auto& r : data_.rigs) n += r.unit_count;
  return n;
}

bool World::set_parameter(UnitId unit, std::uint32_t parameter, ParameterValue value) {
  const UnitLocation* loc = locate(unit);
  if (!loc) return false;
  RigInstances& r = data_.rigs[loc->rig];
  if (parameter >= r.rig->parameters.size()) return false;
  const std::uint32_t type = r.rig->parameters[parameter].type;
  std::uint32_t bits = 0;
  switch (type) {
    case baked::PARAM_FLOAT:
      if (value.kind == ParameterValue::Kind::kFloat) {
        if (!std::isfinite(value.f)) return false;
        bits = float_bits(value.f);
      } else if (value.kind == ParameterValue::Kind::kInt) {
        bits = float_bits(static_cast<float>(value.i));
      } else {
        return false;
      }
      break;
    case baked::PARAM_INT:
      if (value.kind != ParameterValue::Kind::kInt) return false;
      bits = static_cast<std::uint32_t>(value.i);
      break;
    case baked::PARAM_BOOL:
    case baked::PARAM_TRIGGER:
      if (value.kind != ParameterValue::Kind::kBool) return false;
      bits = value.b ? 1u : 0u;
      break;
    default:
      return false;
  }
  r.pending_writes.push_back({loc->slot, parameter, bits});
  return true;
}

bool World::set_parameter(UnitId unit, std::string_view parameter, ParameterValue value) {
  const UnitLocation* loc = locate(unit);
  if (!loc) return false;
  const int index = data_.rigs[loc->rig].rig->find_parameter(std::string(parameter));
  if (index < 0) return false;
  return set_parameter(unit, static_cast<std::uint32_t>(index), value);
}

namespace {
int trigger_index(const BakedRig& rig, std::string_view name) {
  const int index = rig.find_parameter(std::string(name));
  if (index < 0 || rig.parameters[static_cast<std::size_t>(index)].type != baked::PARAM_TRIGGER) return -1;
  return index;
}
}  // namespace

bool World::set_trigger(UnitId unit, std::string_view parameter) {
  const UnitLocation* loc = locate(unit);
  if (!loc) return false;
  const int index = trigger_index(*data_.rigs[loc->rig].rig, parameter);
  return index >= 0 && set_parameter(unit, static_cast<std::uint32_t>(index), ParameterValue::from_bool(true));
}

bool World::reset_trigger(UnitId unit, std::string_view parameter) {
  const UnitLocation* loc = locate(unit);
  if (!loc) return false;
  const int index = trigger_index(*data_.rigs[loc->rig].rig, parameter);
  return index >= 0 && set_parameter(unit, static_cast<std::uint32_t>(index), ParameterValue::from_bool(false));
}

bool World::set_layer_weight(UnitId unit, std::uint32_t layer, float weight) {
  const UnitLocation* loc = locate(unit);
  if (!loc || !std::isfinite(weight)) return false;
  RigInstances& r = data_.rigs[loc->rig];
  // L2: layer 0 always has weight 1.
  if (layer == 0 || layer >= r.rig->layers.size()) return false;
  r.pending_layer_weights.push_back({loc->slot, layer, weight});
  return true;
}

bool World::set_root_transform(UnitId unit, const baked::Mat3x4& root) {
  const UnitLocation* loc = locate(unit);
  if (!loc) return false;
  for (float v : root.m)
    if (!std::isfinite(v)) return false;
  data_.rigs[loc->rig].root_transforms[loc->slot] = root;
  return true;
}

std::optional<std::uint32_t> World::parameter_bits(UnitId unit, std::uint32_t parameter) const {
  const UnitLocation* loc = locate(unit);
  if (!loc) return std::nullopt;
  const RigInstances& r = data_.rigs[loc->rig];
  if (parameter >= r.parameter_count()) return std::nullopt;
  return r.params[loc->slot * r.parameter_count() + parameter];
}

void World::tick(float dt) {
  begin_tick(dt);
  finish_tick();
}

void World::read_poses_of(std::span<const UnitId> units) {
  read_units_.assign(units.begin(), units.end());
  read_units_set_ = true;
  read_units_dirty_ = true;
}

void World::begin_tick(float dt) {
  if (!(dt >= 0.0f) || !std::isfinite(dt)) dt = 0.0f;
  if (read_units_dirty_) {
    // Slots as of this tick: destroyed units may have moved others since read_poses_of.
    read_slots_.resize(data_.rigs.size());
    for (auto& slots : read_slots_) slots.clear();
    for (UnitId u : read_units_)
      if (const UnitLocation* loc = locate(u)) read_slots_[loc->rig].push_back(loc->slot);
    for (std::size_t r = 0; r < read_slots_.size(); ++r) backend_->subscribe(static_cast<std::uint32_t>(r), read_slots_[r]);
    read_units_dirty_ = false;
  }
  backend_->begin_tick(data_, dt);
}

void World::finish_tick() { backend_->finish_tick(data_); }

std::span<const baked::PoseTransform> World::local_pose(UnitId unit) const {
  const UnitLocation* loc = locate(unit);
  if (!loc) return {};
  const RigInstances& r = data_.rigs[loc->rig];
  return {r.local_poses.data() + loc->slot * r.joint_count(), r.joint_count()};
}

std::span<const baked::Mat3x4> World::model_pose(UnitId unit) const {
  const UnitLocation* loc = locate(unit);
  if (!loc) return {};
  const RigInstances& r = data_.rigs[loc->rig];
  return {r.model_poses.data() + loc->slot * r.joint_count(), r.joint_count()};
}

std::span<const baked::Mat3x4> World::skinning_matrices(UnitId unit) const {
  const UnitLocation* loc = locate(unit);
  if (!loc) return {};
  const RigInstances& r = data_.rigs[loc->rig];
  return {r.skinning.data() + loc->slot * r.joint_count(), r.joint_count()};
}

std::span<const float> World::float_curves(UnitId unit) const {
  const UnitLocation* loc = locate(unit);
  if (!loc) return {};
  const RigInstances& r = data_.rigs[loc->rig];
  const std::size_t n = r.rig->float_curve_names.size();
  return {r.float_curves.data() + loc->slot * n, n};
}

std::optional<UnitDebugView> World::debug_view(UnitId unit) const {
  const UnitLocation* loc = locate(unit);
  if (!loc) return std::nullopt;
  const RigInstances& r = data_.rigs[loc->rig];
  const BakedRig& rig = *r.rig;
  UnitDebugView view;
  view.unit = unit;
  view.rig = rig.name;
  view.tick = data_.tick;
  std::uint32_t contributor_base = loc->slot * rig.contributors_per_unit;
  for (std::uint32_t l = 0; l < rig.layers.size(); ++l) {
    const baked::LayerState& s = r.layer_states[loc->slot * rig.layers.size() + l];
    LayerDebugView lv;
    lv.layer = rig.string(rig.layers[l].name_id);
    lv.weight = s.weight;
    const bool started = (s.flags & baked::LAYER_STATE_STARTED) != 0;
    const bool frozen = (s.flags & baked::LAYER_STATE_FROM_FROZEN) != 0;
    if (started && !frozen && s.current_state < rig.states.size()) {
      lv.current_state = rig.string(rig.states[s.current_state].name_id);
      lv.normalized_time = s.tau;
    }
    if ((s.flags & baked::LAYER_STATE_IN_TRANSITION) && s.dst_state < rig.states.size()) {
      lv.next_state = rig.string(rig.states[s.dst_state].name_id);
      lv.transition_progress = s.progress;
      lv.next_normalized_time = s.dst_tau;
      const baked::BakedTransition& t = rig.transitions[s.transition];
      const std::string& name = rig.string(t.name_id);
      lv.transition = !name.empty() ? name : (frozen ? "(frozen) -> " : lv.current_state + " -> ") + lv.next_state;
    }
    const baked::LayerPoseRequest& req = r.pose_requests[loc->slot * rig.layers.size() + l];
    for (std::uint32_t c = 0; c < req.contributor_count; ++c) {
      const baked::Contributor& k = r.contributors[contributor_base + c];
      lv.clips.push_back({rig.string(rig.clips[k.clip].name_id), k.time, k.weight});
    }
    contributor_base += rig.layers[l].max_contributors;
    view.layers.push_back(std::move(lv));
  }
  return view;
}

std::vector<WorldEvent> World::events() const {
  std::vector<WorldEvent> out;
  for (std::size_t ri = 0; ri < data_.rigs.size(); ++ri) {
    const RigInstances& r = data_.rigs[ri];
    const BakedRig& rig = *r.rig;
    for (const baked::FiredEvent& e : r.fired) {
      WorldEvent w;
      w.unit = slot_to_unit_[ri][e.unit];
      w.kind = e.kind == baked::FIRED_ANIMATION_EVENT ? WorldEvent::Kind::kAnimationEvent
               : e.kind == baked::FIRED_STATE_ENTER  ? WorldEvent::Kind::kStateEnter
                                                      : WorldEvent::Kind::kStateExit;
      w.layer = e.layer;
      if (e.state < rig.states.size()) w.state = rig.string(rig.states[e.state].name_id);
      if (e.clip < rig.clips.size()) w.clip = rig.string(rig.clips[e.clip].name_id);
      if (e.event_index < rig.events.size()) {
        w.payload = &rig.events[e.event_index];
        w.name = rig.string(w.payload->name_id);
      }
      w.weight = e.weight;
      w.layer_weight = e.layer_weight;
      out.push_back(w);
    }
  }
  return out;
}

std::string_view World::backend_name() const { return backend_->name(); }

void World::set_backend(std::unique_ptr<Backend> backend) {
  if (!backend) return;
  backend_->sync_to_world(data_);
  backend_ = std::move(backend);
  backend_->on_world_changed(data_);
  read_units_dirty_ = read_units_set_;
}

}  // namespace posecast
