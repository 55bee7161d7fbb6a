// Test harness for the state-machine stage: synthetic clips baked by hand into a BakedRig, a
// controller built in C++ and baked with bake_controller, and one RigInstances driven through
// apply_pending_writes / update_state_machines.
#pragma once

#include <gtest/gtest.h>

#include <bit>
#include <memory>
#include <string>
#include <vector>

#include "core/asset/rig.h"
#include "core/bake/baked_rig.h"
#include "core/bake/controller_baker.h"
#include "core/runtime/cpu/state_machine_stage.h"

namespace posecast::test {

struct ClipSpec {
  std::string name;
  float duration = 1.0f;
  bool loop = true;
  std::vector<float> events;  // event times (seconds), sorted
  float start_time = 0.0f;
};

// Fills the clip part of a BakedRig (names in the string table, events) without curves.
inline void add_clips(BakedRig& out, const std::vector<ClipSpec>& clips) {
  for (const ClipSpec& c : clips) {
    baked::BakedClip bc{};
    bc.name_id = static_cast<std::uint32_t>(out.strings.size());
    out.strings.push_back(c.name);
    bc.start_time = c.start_time;
    bc.duration = c.duration;
    bc.inv_duration = 1.0f / c.duration;
    bc.flags = c.loop ? baked::CLIP_FLAG_LOOP : 0u;
    bc.first_event = static_cast<std::uint32_t>(out.events.size());
    bc.event_count = static_cast<std::uint32_t>(c.events.size());
    for (std::size_t i = 0; i < c.events.size(); ++i) {
      baked::BakedEvent e{};
      e.time = c.events[i];
      e.name_id = static_cast<std::uint32_t>(out.strings.size());
      out.strings.push_back(c.name + ".event" + std::to_string(i));
      e.string_id = baked::PC_NONE;
      out.events.push_back(e);
    }
    out.clips.push_back(bc);
  }
}

inline std::vector<ClipSpec> default_clips() {
  return {{"A", 1.0f, true, {}}, {"B", 1.0f, true, {}}, {"C", 1.0f, true, {}}, {"D", 1.0f, true, {}}};
}

// Authoring helpers.
inline State state(const std::string& name, const std::string& clip = "") {
  State s;
  s.name = name;
  s.motion.clip = clip;
  return s;
}
inline StateTransition to_state(const std::string& path) {
  StateTransition t;
  t.target.kind = TransitionTarget::Kind::kState;
  t.target.path = path;
  return t;
}
inline StateTransition to_machine(const std::string& path) {
  StateTransition t;
  t.target.kind = TransitionTarget::Kind::kStateMachine;
  t.target.path = path;
  return t;
}
inline StateTransition to_exit() {
  StateTransition t;
  t.target.kind = TransitionTarget::Kind::kExit;
  return t;
}
inline Condition cond(const std::string& param, ConditionMode mode = ConditionMode::kIf, float threshold = 0.0f) {
  return Condition{mode, param, threshold};
}
inline Parameter param(const std::string& name, ParameterType type, float def = 0.0f) {
  Parameter p;
  p.name = name;
  p.type = type;
  p.default_float = def;
  p.default_int = static_cast<std::int32_t>(def);
  p.default_bool = def != 0.0f;
  return p;
}
inline Layer layer(const std::string& name) {
  Layer l;
  l.name = name;
  l.state_machine.name = name;
  return l;
}

// A one-layer controller whose root machine holds `states`, the first being the default.
inline Controller single_layer(std::vector<Parameter> params, std::vector<State> states) {
  Controller c;
  c.parameters = std::move(params);
  Layer l = layer("Base Layer");
  l.state_machine.states = std::move(states);
  l.state_machine.default_state = l.state_machine.states[0].name;
  c.layers = {l};
  return c;
}

class Sim {
 public:
  explicit Sim(const Controller& c, const std::vector<ClipSpec>& clips = default_clips(), std::uint32_t units = 1) {
    rig_.name = "test";
    rig_.controller = c;
    auto baked = std::make_shared<BakedRig>();
    baked->name = "test";
    add_clips(*baked, clips);
    ok_ = bake_controller(rig_, *baked, diag_);
    if (!ok_) return;
    baked_ = baked;
    inst_.rig = baked_;
    inst_.unit_count = units;
    const std::uint32_t pc = inst_.parameter_count();
    const std::uint32_t lc = inst_.layer_count();
    inst_.params.assign(static_cast<std::size_t>(units) * pc, 0u);
    inst_.consumed_triggers.assign(static_cast<std::size_t>(units) * pc, 0u);
    inst_.layer_states.assign(static_cast<std::size_t>(units) * lc, baked::LayerState{});
    inst_.pose_requests.assign(static_cast<std::size_t>(units) * lc, baked::LayerPoseRequest{});
    inst_.contributors.assign(static_cast<std::size_t>(units) * baked_->contributors_per_unit, baked::Contributor{});
    for (std::uint32_t u = 0; u < units; ++u) cpu::init_unit(inst_, u);
  }

  bool ok() const { return ok_; }
  const Diagnostics& diag() const { return diag_; }
  const BakedRig& rig() const { return *baked_; }
  RigInstances& inst() { return inst_; }

  // One update; returns the fired events of it.
  const std::vector<baked::FiredEvent>& tick(float dt = 0.1f) {
    fired_.clear();
    cpu::apply_pending_writes(inst_);
    cpu::update_state_machines(inst_, 0, inst_.unit_count, dt, fired_);
    ++updates_;
    return fired_;
  }
  void ticks(int n, float dt = 0.1f) {
    for (int i = 0; i < n; ++i) tick(dt);
  }
  int updates() const { return updates_; }

  std::uint32_t param_index(const std::string& n) const {
    for (std::size_t i = 0; i < baked_->parameter_names.size(); ++i)
      if (baked_->parameter_names[i] == n) return static_cast<std::uint32_t>(i);
    ADD_FAILURE() << "no parameter " << n;
    return 0;
  }
  void set_bits(const std::string& n, std::uint32_t bits, std::uint32_t unit = 0) {
    inst_.pending_writes.push_back({unit, param_index(n), bits});
  }
  void set_bool(const std::string& n, bool v, std::uint32_t unit = 0) { set_bits(n, v ? 1u : 0u, unit); }
  void set_trigger(const std::string& n, std::uint32_t unit = 0) { set_bits(n, 1u, unit); }
  void set_float(const std::string& n, float v, std::uint32_t unit = 0) { set_bits(n, std::bit_cast<std::uint32_t>(v), unit); }
  void set_int(const std::string& n, std::int32_t v, std::uint32_t unit = 0) { set_bits(n, static_cast<std::uint32_t>(v), unit); }
  std::uint32_t param_bits(const std::string& n, std::uint32_t unit = 0) const {
    return inst_.params[static_cast<std::size_t>(unit) * baked_->parameters.size() + param_index(n)];
  }
  bool trigger_set(const std::string& n, std::uint32_t unit = 0) const { return param_bits(n, unit) != 0u; }

  const baked::LayerState& ls(std::uint32_t layer = 0, std::uint32_t unit = 0) const {
    return inst_.layer_states[static_cast<std::size_t>(unit) * baked_->layers.size() + layer];
  }
  baked::LayerState& ls_mut(std::uint32_t layer = 0, std::uint32_t unit = 0) {
    return inst_.layer_states[static_cast<std::size_t>(unit) * baked_->layers.size() + layer];
  }
  std::string state_name(std::uint32_t s) const {
    return s == baked::PC_NONE ? std::string("<none>") : baked_->strings[baked_->states[s].name_id];
  }
  std::string current(std::uint32_t layer = 0) const { return state_name(ls(layer).current_state); }
  std::string next(std::uint32_t layer = 0) const {
    return in_transition(layer) ? state_name(ls(layer).dst_state) : std::string("<none>");
  }
  bool in_transition(std::uint32_t layer = 0) const { return (ls(layer).flags & baked::LAYER_STATE_IN_TRANSITION) != 0u; }
  bool from_frozen(std::uint32_t layer = 0) const { return (ls(layer).flags & baked::LAYER_STATE_FROM_FROZEN) != 0u; }
  std::uint32_t state_index(const std::string& full) const {
    for (std::size_t i = 0; i < baked_->states.size(); ++i)
      if (baked_->strings[baked_->states[i].name_id] == full) return static_cast<std::uint32_t>(i);
    ADD_FAILURE() << "no state " << full;
    return baked::PC_NONE;
  }
  std::uint32_t clip_index(const std::string& name) const {
    for (std::size_t i = 0; i < baked_->clips.size(); ++i)
      if (baked_->strings[baked_->clips[i].name_id] == name) return static_cast<std::uint32_t>(i);
    ADD_FAILURE() << "no clip " << name;
    return baked::PC_NONE;
  }

  const baked::LayerPoseRequest& request(std::uint32_t layer = 0, std::uint32_t unit = 0) const {
    return inst_.pose_requests[static_cast<std::size_t>(unit) * baked_->layers.size() + layer];
  }
  // The contributors of a layer this update.
  std::vector<baked::Contributor> contributors(std::uint32_t layer = 0, std::uint32_t unit = 0) const {
    std::size_t base = static_cast<std::size_t>(unit) * baked_->contributors_per_unit;
    for (std::uint32_t l = 0; l < layer; ++l) base += baked_->layers[l].max_contributors;
    const auto& req = request(layer, unit);
    return {inst_.contributors.begin() + static_cast<std::ptrdiff_t>(base),
            inst_.contributors.begin() + static_cast<std::ptrdiff_t>(base + req.contributor_count)};
  }

 private:
  Rig rig_;
  Diagnostics diag_;
  bool ok_ = false;
  std::shared_ptr<const BakedRig> baked_;
  RigInstances inst_;
  std::vector<baked::FiredEvent> fired_;
  int updates_ = 0;
};

}  // namespace posecast::test
