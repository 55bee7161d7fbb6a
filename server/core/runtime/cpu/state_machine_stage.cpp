// State-machine stage (spec §2-§13). Per unit: every non-synced layer runs U2 (advance, progress,
// events, choose, start, contributors), then synced layers mirror their source layer (L8), then
// consumed triggers are cleared (P7). All loops have fixed bounds (baked_layout.h limits), nothing
// allocates except appending fired events, and the order of float operations is the order written.
#include "core/runtime/cpu/state_machine_stage.h"

#include "core/runtime/cpu/motion_eval.h"
#include "core/runtime/math/scalar_math.h"

namespace posecast::cpu {

using namespace baked;

namespace {

// ---- per-instance flags ------------------------------------------------------------------------
// The current and destination instance each have a NEW bit (created this update, not advanced:
// U4) and a HAS_PREV bit (tau_prev is a real previous evaluation: T6).
struct InstanceBits {
  uint is_new;
  uint has_prev;
};
constexpr InstanceBits kCur{LAYER_STATE_CUR_NEW, LAYER_STATE_CUR_HAS_PREV};
constexpr InstanceBits kDst{LAYER_STATE_DST_NEW, LAYER_STATE_DST_HAS_PREV};

// Times of a running state instance, as seen by exit-time tests.
struct InstanceTimes {
  float tau;
  float tau_prev;
  bool has_prev;
  bool looping;
};

// This update's motion evaluations, by motion (kind, index): an evaluation is a pure function of
// the motion and the parameter snapshot (P7), so write_pose and the synced layers reuse what
// update_layer evaluated instead of walking the same tree again. kCur and kDst hold the layer's
// instances, kTmp anything else (the GPU keeps the same three slots: state_machine.comp's
// motion_slot). A reference from get() is valid until the next get() that misses.
struct MotionSlots {
  static constexpr uint kCur = 0, kDst = 1, kTmp = 2;
  MotionEval me[3];
  uint kind[3] = {PC_NONE, PC_NONE, PC_NONE};
  uint index[3] = {PC_NONE, PC_NONE, PC_NONE};

  const MotionEval& evaluate(const BakedRig& rig, const uint* params, uint k, uint i, uint slot) {
    kind[slot] = k;
    index[slot] = i;
    evaluate_motion(rig, params, k, i, me[slot]);
    return me[slot];
  }
  const MotionEval& get(const BakedRig& rig, const uint* params, uint k, uint i) {
    for (uint m = 0; m < 3; ++m)
      if (kind[m] == k && index[m] == i) return me[m];
    return evaluate(rig, params, k, i, kTmp);
  }
  void clear(uint slot) {
    kind[slot] = index[slot] = PC_NONE;
    me[slot].count = 0;
    me[slot].duration = 1.0f;
  }
};

struct Unit {
  const BakedRig& rig;
  const uint* params;  // the parameter snapshot of this update (P7)
  uint* consumed;      // per parameter: 1 if a taken transition consumed this trigger
  uint slot;
  float dt;
  std::vector<FiredEvent>* fired;
  MotionSlots& motions;  // this unit's evaluations so far (cleared per unit)
};

// ---- conditions (C1-C6) --------------------------------------------------------------------------
bool condition_passes(const Unit& u, const BakedCondition& c) {
  const float v = parameter_value(u.rig, u.params, c.parameter);
  switch (c.mode) {
    case COND_IF: return v != 0.0f;
    case COND_IF_NOT: return v == 0.0f;
    case COND_GREATER: return v > c.threshold;
    case COND_LESS: return v < c.threshold;
    case COND_EQUALS: return v == c.threshold;
    case COND_NOT_EQUAL: return v != c.threshold;
    default: return false;
  }
}

bool conditions_pass(const Unit& u, uint first, uint count) {
  for (uint i = 0; i < count; ++i)
    if (!condition_passes(u, u.rig.conditions[first + i])) return false;
  return true;  // C1: empty list is true
}

// P4: every trigger a taken list references is consumed, except through IfNot (C4).
void consume_triggers(Unit& u, uint first, uint count) {
  for (uint i = 0; i < count; ++i) {
    const BakedCondition& c = u.rig.conditions[first + i];
    if (c.param_type == PARAM_TRIGGER && c.mode != COND_IF_NOT) u.consumed[c.parameter] = 1u;
  }
}

// ---- routing (SM1-SM4) ---------------------------------------------------------------------------
struct Route {
  uint state;                      // resolved destination
  uint routings[ROUTING_MAX_HOPS]; // routing transitions taken on the way (their triggers are consumed)
  uint routing_count;
};

bool routing_passes(const Unit& u, const BakedRouting& r) {
  return (r.flags & TRANS_IGNORED) == 0u && conditions_pass(u, r.first_condition, r.condition_count);
}

// Resolves a target to a concrete state. False when a machine cannot be entered (no states) or the
// route needs more than ROUTING_MAX_HOPS hops (SM4: the transition is then ignored).
bool resolve_route(const Unit& u, uint kind, uint index, Route& route) {
  route.routing_count = 0;
  for (uint hop = 0; hop <= ROUTING_MAX_HOPS; ++hop) {
    if (kind == TARGET_STATE) {
      route.state = index;
      return true;
    }
    if (hop == ROUTING_MAX_HOPS) break;
    const BakedMachine& m = u.rig.machines[index];
    uint first = 0;
    uint count = 0;
    uint fallback_kind = TARGET_STATE;
    uint fallback_index = m.default_state;
    if (kind == TARGET_MACHINE) {  // SM1: Entry, else the default state
      first = m.first_entry;
      count = m.entry_count;
      if (m.default_state == PC_NONE) fallback_kind = PC_NONE;
    } else {  // TARGET_EXIT (SM2): routings on the machine's node, else the parent's Entry
      if (m.parent == PC_NONE) {  // exit from the root re-enters the root
        kind = TARGET_MACHINE;
        continue;
      }
      first = m.first_exit_routing;
      count = m.exit_routing_count;
      fallback_kind = TARGET_MACHINE;
      fallback_index = m.parent;
    }
    bool picked = false;
    for (uint i = 0; i < count; ++i) {
      const BakedRouting& r = u.rig.routings[first + i];
      if (!routing_passes(u, r)) continue;
      route.routings[route.routing_count++] = first + i;
      kind = r.target_kind;
      index = r.target_index;
      picked = true;
      break;
    }
    if (!picked) {
      if (fallback_kind == PC_NONE) return false;
      kind = fallback_kind;
      index = fallback_index;
    }
  }
  return false;
}

// ---- exit time (T5, T6) --------------------------------------------------------------------------
bool exit_time_crossed(float e, const InstanceTimes& t) {
  if (!t.has_prev) return false;  // T6: never on the first evaluation
  const float a = t.tau_prev;
  const float b = t.tau;
  if (a == b) return false;
  const bool forward = b > a;
  if (t.looping && e < 1.0f) {
    // Some integer k with a < k + e <= b (mirrored when going backwards); the nearest marks to a
    // are among k0-1 .. k0+1, which also absorbs rounding of a - e.
    const float k0 = pcmath::floor_f(a - e);
    for (int d = -1; d <= 1; ++d) {
      const float m = k0 + static_cast<float>(d) + e;
      if (forward ? (a < m && m <= b) : (b <= m && m < a)) return true;
    }
    return false;
  }
  return forward ? (a < e && e <= b) : (b <= e && e < a);
}

// ---- state time (S1-S7) ---------------------------------------------------------------------------
float state_speed(const Unit& u, const BakedState& s) {
  const float mult = s.speed_parameter != PC_NONE ? parameter_value(u.rig, u.params, s.speed_parameter) : 1.0f;
  return s.speed * mult;
}

float state_cycle_offset(const Unit& u, const BakedState& s) {
  return s.cycle_offset_parameter != PC_NONE ? parameter_value(u.rig, u.params, s.cycle_offset_parameter)
                                             : s.cycle_offset;
}

// L(S) including synced layers that affect timing (L9), in layer order.
float state_length(const Unit& u, uint layer, uint state, float own_length, const LayerState* layer_states) {
  float len = own_length;
  const uint layer_count = static_cast<uint>(u.rig.layers.size());
  for (uint k = 0; k < layer_count; ++k) {
    const BakedLayer& L = u.rig.layers[k];
    if (L.synced_layer != layer || (L.flags & LAYER_FLAG_SYNC_AFFECTS_TIMING) == 0u) continue;
    const uint base = L.first_synced_motion + 2u * state;
    const MotionEval& me = u.motions.get(u.rig, u.params, u.rig.synced_motions[base], u.rig.synced_motions[base + 1]);
    const float w = layer_states[k].weight;
    len = (1.0f - w) * len + w * me.duration;
  }
  return len;
}

float state_length_now(const Unit& u, uint layer, uint state, const LayerState* layer_states) {
  const BakedState& s = u.rig.states[state];
  const float own = u.motions.get(u.rig, u.params, s.motion_kind, s.motion_index).duration;
  return state_length(u, layer, state, own, layer_states);
}

void advance_instance(const Unit& u, const BakedState& s, float length, float& tau, float& tau_prev, uint& flags,
                      InstanceBits bits) {
  if (flags & bits.is_new) {
    flags &= ~bits.is_new;  // first evaluation: tau_prev is only the start point (U4)
  } else {
    flags |= bits.has_prev;
  }
  tau_prev = tau;
  if (s.time_parameter != PC_NONE) {
    tau = parameter_value(u.rig, u.params, s.time_parameter);  // S5
  } else {
    tau = tau + u.dt * state_speed(u, s) / length;  // S3
  }
}

// S7 with B3: clip-local time of a leaf at normalized time tau.
float leaf_phase(const BakedClip& clip, const MotionLeaf& leaf, float tau, float state_offset) {
  return leaf.sign * tau + state_offset + leaf.offset + clip.cycle_offset;
}

float clip_time(const BakedClip& clip, float phase) {
  const float f = (clip.flags & CLIP_FLAG_LOOP) ? pcmath::frac_f(phase) : pcmath::clamp_f(phase, 0.0f, 1.0f);
  return clip.start_time + f * clip.duration;
}

// ---- events (E2-E6) -----------------------------------------------------------------------------
void fire(Unit& u, uint kind, uint layer, uint state, uint clip, uint event_index, float weight, float layer_weight) {
  u.fired->push_back({u.slot, kind, layer, state, clip, event_index, weight, layer_weight});
}

void clip_events(Unit& u, uint layer, uint state, uint clip_index, float a, float b, bool first, float weight,
                 float layer_weight) {
  const BakedClip& clip = u.rig.clips[clip_index];
  if (clip.event_count == 0) return;
  const bool forward = b >= a;
  const bool loop = (clip.flags & CLIP_FLAG_LOOP) != 0u;
  if (!loop) {
    a = pcmath::clamp_f(a, 0.0f, 1.0f);
    b = pcmath::clamp_f(b, 0.0f, 1.0f);
  }
  // Loop counts k whose copy of the clip the interval touches (one copy for a clamped clip).
  // An integer counter bounds the loop even where k + 1 == k in fp32.
  const float k_first = loop ? pcmath::floor_f(a) : 0.0f;
  const float span = pcmath::abs_f((loop ? pcmath::floor_f(b) : 0.0f) - k_first);
  const uint loops = span < static_cast<float>(EVENT_MAX_LOOPS) ? static_cast<uint>(span) : EVENT_MAX_LOOPS;
  const float step = forward ? 1.0f : -1.0f;
  const uint n = clip.event_count;
  for (uint i = 0; i <= loops; ++i) {
    const float k = k_first + step * static_cast<float>(i);
    for (uint j = 0; j < n; ++j) {
      const uint ei = clip.first_event + (forward ? j : n - 1 - j);  // time order in play direction
      const float e = k + (u.rig.events[ei].time - clip.start_time) * clip.inv_duration;
      const bool hit = forward ? ((first ? a <= e : a < e) && e <= b) : ((first ? e <= a : e < a) && e >= b);
      if (hit) fire(u, FIRED_ANIMATION_EVENT, layer, state, clip_index, ei, weight, layer_weight);
    }
  }
}

// Events of one advanced instance: every leaf with effective weight > 0 (E4).
void instance_events(Unit& u, uint layer, uint state, const MotionEval& me, float tau_prev, float tau, bool has_prev,
                     float instance_weight, float layer_weight) {
  const float state_offset = state_cycle_offset(u, u.rig.states[state]);
  for (uint i = 0; i < me.count; ++i) {
    const MotionLeaf& leaf = me.leaves[i];
    const float w = instance_weight * leaf.weight;
    if (w <= 0.0f) continue;
    const BakedClip& clip = u.rig.clips[leaf.clip];
    clip_events(u, layer, state, leaf.clip, leaf_phase(clip, leaf, tau_prev, state_offset),
                leaf_phase(clip, leaf, tau, state_offset), !has_prev, w, layer_weight);
  }
}

// ---- contributors (Q1) ---------------------------------------------------------------------------
void emit_contributors(const Unit& u, uint state, const MotionEval& me, float tau, float instance_weight,
                       Contributor* out, uint& count, uint capacity) {
  const BakedState& s = u.rig.states[state];
  const float state_offset = state_cycle_offset(u, s);
  const uint flags = (s.flags & STATE_WRITE_DEFAULTS) ? CONTRIB_WRITE_DEFAULTS : 0u;
  for (uint i = 0; i < me.count; ++i) {
    const MotionLeaf& leaf = me.leaves[i];
    const float w = instance_weight * leaf.weight;
    if (w == 0.0f || count >= capacity) continue;  // B6
    const BakedClip& clip = u.rig.clips[leaf.clip];
    out[count++] = {leaf.clip, clip_time(clip, leaf_phase(clip, leaf, tau, state_offset)), w, flags};
  }
}

// Where a layer's state motions come from: the states' own, or a synced layer's overrides (L8).
struct MotionSource {
  const BakedRig* rig;
  uint synced_base;  // PC_NONE: the states' own motions; else first_synced_motion of a synced layer
  const MotionEval& eval(const Unit& u, uint state) const {
    if (synced_base == PC_NONE) {
      const BakedState& s = rig->states[state];
      return u.motions.get(*rig, u.params, s.motion_kind, s.motion_index);
    }
    const uint base = synced_base + 2u * state;
    return u.motions.get(*rig, u.params, rig->synced_motions[base], rig->synced_motions[base + 1]);
  }
};

// Writes the layer's contributors (Q1 order: source or frozen pose, then destination) and pose
// request for layer state `ls`.
void write_pose(const Unit& u, const LayerState& ls, const MotionSource& motions, bool capture, Contributor* out,
                uint capacity, LayerPoseRequest& req) {
  uint count = 0;
  req.flags = capture ? LAYER_POSE_CAPTURE_FROZEN : 0u;
  req.frozen_weight = 0.0f;
  req.layer_weight = ls.weight;
  if (ls.flags & LAYER_STATE_STARTED) {
    const bool in_tr = (ls.flags & LAYER_STATE_IN_TRANSITION) != 0u;
    const float p = ls.progress;
    if (ls.flags & LAYER_STATE_FROM_FROZEN) {
      req.flags |= LAYER_POSE_USE_FROZEN;
      req.frozen_weight = 1.0f - p;
    } else {
      emit_contributors(u, ls.current_state, motions.eval(u, ls.current_state), ls.tau, in_tr ? 1.0f - p : 1.0f, out,
                        count, capacity);
    }
    if (in_tr)
      emit_contributors(u, ls.dst_state, motions.eval(u, ls.dst_state), ls.dst_tau, p, out, count, capacity);
  }
  req.contributor_count = count;
}

// ---- choosing (T1-T8, I2-I5) -------------------------------------------------------------------
struct Choice {
  uint transition = PC_NONE;
  Route route;
};

// T2, T5-T8, T4, I5 for one candidate. `times` is null when the owning instance is stopped.
bool candidate_passes(const Unit& u, uint ti, const InstanceTimes* times, uint self_state, uint active_dst,
                      Route& route) {
  const BakedTransition& t = u.rig.transitions[ti];
  if (t.flags & TRANS_IGNORED) return false;
  if (t.flags & TRANS_HAS_EXIT_TIME) {
    if (times == nullptr || !exit_time_crossed(t.exit_time, *times)) return false;  // T7
  }
  if (!conditions_pass(u, t.first_condition, t.condition_count)) return false;
  if (!resolve_route(u, t.target_kind, t.target_index, route)) return false;
  if ((t.flags & TRANS_FROM_ANY_STATE) && (t.flags & TRANS_CAN_TRANSITION_TO_SELF) == 0u && route.state == self_state)
    return false;  // T4
  if (active_dst != PC_NONE && route.state == active_dst) return false;  // I5
  return true;
}

// Scans transitions [first, first + min(count, limit)) in order (limit: ordered interruption, I3),
// skipping transition `exclude` (the active one: T never interrupts itself, I5). Returns true
// and fills `c` on the first candidate that passes.
bool scan_list(const Unit& u, uint first, uint count, uint limit, uint exclude, const InstanceTimes* times,
               uint self_state, uint active_dst, Choice& c) {
  for (uint i = 0; i < count && i < limit; ++i) {
    if (first + i == exclude) continue;
    if (candidate_passes(u, first + i, times, self_state, active_dst, c.route)) {
      c.transition = first + i;
      return true;
    }
  }
  return false;
}

InstanceTimes times_of(const BakedRig& rig, uint state, float tau, float tau_prev, uint flags, uint has_prev_bit) {
  return {tau, tau_prev, (flags & has_prev_bit) != 0u, (rig.states[state].flags & STATE_LOOPING) != 0u};
}

// ---- one layer -------------------------------------------------------------------------------------
struct LayerPass {
  LayerState pre;   // after progress (U2.2), before choosing: the basis of events and of a captured pose
  bool advanced;    // the layer's instances advanced this update
  bool captured;    // an interruption froze the pre-choose pose (I6)
};

void enter_instance_events(Unit& u, uint layer, uint state, float layer_weight) {
  fire(u, FIRED_STATE_ENTER, layer, state, PC_NONE, PC_NONE, 0.0f, layer_weight);
}
void exit_instance_events(Unit& u, uint layer, uint state, float layer_weight) {
  fire(u, FIRED_STATE_EXIT, layer, state, PC_NONE, PC_NONE, 0.0f, layer_weight);
}

void update_layer(Unit& u, uint l, LayerState* layer_states, LayerPass& pass) {
  const BakedRig& rig = u.rig;
  const BakedLayer& layer = rig.layers[l];
  LayerState& ls = layer_states[l];
  pass.advanced = false;
  pass.captured = false;

  if ((ls.flags & LAYER_STATE_STARTED) == 0u) {
    // SM7: enter the root machine; the entered instance is created, not advanced (U4).
    Route route;
    if (resolve_route(u, TARGET_MACHINE, layer.root_machine, route)) {
      for (uint i = 0; i < route.routing_count; ++i) {
        const BakedRouting& r = rig.routings[route.routings[i]];
        consume_triggers(u, r.first_condition, r.condition_count);
      }
      ls.current_state = route.state;
      ls.tau = 0.0f;
      ls.tau_prev = 0.0f;
      ls.flags = LAYER_STATE_STARTED | LAYER_STATE_CUR_NEW;
      ls.transition = PC_NONE;
      ls.dst_state = PC_NONE;
      ls.progress = 0.0f;
      enter_instance_events(u, l, route.state, ls.weight);
    }
    pass.pre = ls;
    return;
  }

  // U2.1: advance the playing instances.
  const bool frozen = (ls.flags & LAYER_STATE_FROM_FROZEN) != 0u;
  bool in_tr = (ls.flags & LAYER_STATE_IN_TRANSITION) != 0u;
  u.motions.clear(MotionSlots::kCur);
  u.motions.clear(MotionSlots::kDst);
  const MotionEval& cur_me = u.motions.me[MotionSlots::kCur];
  const MotionEval& dst_me = u.motions.me[MotionSlots::kDst];
  if (!frozen) {
    const BakedState& s = rig.states[ls.current_state];
    u.motions.evaluate(rig, u.params, s.motion_kind, s.motion_index, MotionSlots::kCur);
    const float len = state_length(u, l, ls.current_state, cur_me.duration, layer_states);
    advance_instance(u, s, len, ls.tau, ls.tau_prev, ls.flags, kCur);
  }
  if (in_tr) {
    const BakedState& s = rig.states[ls.dst_state];
    u.motions.evaluate(rig, u.params, s.motion_kind, s.motion_index, MotionSlots::kDst);
    const float len = state_length(u, l, ls.dst_state, dst_me.duration, layer_states);
    advance_instance(u, s, len, ls.dst_tau, ls.dst_tau_prev, ls.flags, kDst);
  }
  pass.advanced = true;

  // U2.2: transition progress (TT2, I8) and completion (TT6).
  bool cur_is_dst_eval = false;
  if (in_tr) {
    const BakedTransition& t = rig.transitions[ls.transition];
    if (frozen) {
      ls.progress = ls.frozen_duration > 0.0f ? ls.progress + u.dt / ls.frozen_duration : 1.0f;
    } else if (t.flags & TRANS_FIXED_DURATION) {
      ls.progress = t.duration > 0.0f ? ls.progress + u.dt / t.duration : 1.0f;
    } else {
      ls.progress = t.duration > 0.0f ? ls.progress + pcmath::abs_f(ls.tau - ls.tau_prev) / t.duration : 1.0f;
    }
    if (ls.progress >= 1.0f) {
      if (!frozen) exit_instance_events(u, l, ls.current_state, ls.weight);
      ls.current_state = ls.dst_state;
      ls.tau = ls.dst_tau;
      ls.tau_prev = ls.dst_tau_prev;
      uint f = ls.flags & ~(LAYER_STATE_CUR_NEW | LAYER_STATE_CUR_HAS_PREV | LAYER_STATE_DST_NEW |
                            LAYER_STATE_DST_HAS_PREV | LAYER_STATE_IN_TRANSITION | LAYER_STATE_FROM_FROZEN);
      if (ls.flags & LAYER_STATE_DST_HAS_PREV) f |= LAYER_STATE_CUR_HAS_PREV;
      if (ls.flags & LAYER_STATE_DST_NEW) f |= LAYER_STATE_CUR_NEW;
      ls.flags = f;
      ls.transition = PC_NONE;
      ls.dst_state = PC_NONE;
      ls.progress = 0.0f;
      in_tr = false;
      cur_is_dst_eval = true;
    }
  }
  const MotionEval& cur_eval = cur_is_dst_eval ? dst_me : cur_me;
  const bool cur_running = (ls.flags & LAYER_STATE_FROM_FROZEN) == 0u;

  // Events of this update's time advance (E2-E6): source before destination.
  if (cur_running)
    instance_events(u, l, ls.current_state, cur_eval, ls.tau_prev, ls.tau, (ls.flags & LAYER_STATE_CUR_HAS_PREV) != 0u,
                    in_tr ? 1.0f - ls.progress : 1.0f, ls.weight);
  if (in_tr)
    instance_events(u, l, ls.dst_state, dst_me, ls.dst_tau_prev, ls.dst_tau, (ls.flags & LAYER_STATE_DST_HAS_PREV) != 0u,
                    ls.progress, ls.weight);
  pass.pre = ls;

  // U2.3: choose at most one transition.
  Choice choice;
  const uint any_first = layer.first_any_state;
  const uint any_count = layer.any_state_count;
  if (!in_tr) {
    const InstanceTimes cur_t = times_of(rig, ls.current_state, ls.tau, ls.tau_prev, ls.flags, LAYER_STATE_CUR_HAS_PREV);
    const BakedState& s = rig.states[ls.current_state];
    // T1: Any State first, then the current state's list.
    if (!scan_list(u, any_first, any_count, any_count, PC_NONE, &cur_t, ls.current_state, PC_NONE, choice))
      scan_list(u, s.first_transition, s.transition_count, s.transition_count, PC_NONE, &cur_t, ls.current_state,
                PC_NONE, choice);
  } else {
    const BakedTransition& t = rig.transitions[ls.transition];
    const bool any_ignores = (layer.flags & LAYER_FLAG_ANY_STATE_IGNORES_INTERRUPTION_SOURCE) != 0u;
    const InstanceTimes dst_t = times_of(rig, ls.dst_state, ls.dst_tau, ls.dst_tau_prev, ls.flags, LAYER_STATE_DST_HAS_PREV);
    bool found = false;
    // I4: Any State first when the transition can be interrupted at all (or by configuration).
    if (t.interruption_source != INTERRUPT_NONE || any_ignores)
      found = scan_list(u, any_first, any_count, any_count, ls.transition, &dst_t, ls.dst_state, ls.dst_state, choice);
    // I2/I3: the source list (the list the active transition came from) and the destination list.
    InstanceTimes src_t{};
    const InstanceTimes* src_times = nullptr;
    if (!frozen && ls.source_list_owner == ls.current_state) {
      src_t = times_of(rig, ls.current_state, ls.tau, ls.tau_prev, ls.flags, LAYER_STATE_CUR_HAS_PREV);
      src_times = &src_t;  // stopped instances (frozen) have no exit-time crossing (I6)
    }
    uint src_first = any_first;
    uint src_count = any_count;
    if (ls.source_list_owner != PC_NONE) {
      src_first = rig.states[ls.source_list_owner].first_transition;
      src_count = rig.states[ls.source_list_owner].transition_count;
    }
    const uint src_limit = (t.flags & TRANS_ORDERED_INTERRUPTION) ? t.list_index : src_count;
    const BakedState& ds = rig.states[ls.dst_state];
    uint lists[2] = {PC_NONE, PC_NONE};
    switch (t.interruption_source) {
      case INTERRUPT_SOURCE: lists[0] = INTERRUPT_SOURCE; break;
      case INTERRUPT_DESTINATION: lists[0] = INTERRUPT_DESTINATION; break;
      case INTERRUPT_SOURCE_THEN_DESTINATION: lists[0] = INTERRUPT_SOURCE; lists[1] = INTERRUPT_DESTINATION; break;
      case INTERRUPT_DESTINATION_THEN_SOURCE: lists[0] = INTERRUPT_DESTINATION; lists[1] = INTERRUPT_SOURCE; break;
      default: break;
    }
    for (uint k = 0; k < 2 && !found; ++k) {
      if (lists[k] == INTERRUPT_SOURCE)
        found = scan_list(u, src_first, src_count, src_limit, ls.transition, src_times, ls.dst_state, ls.dst_state,
                          choice);
      else if (lists[k] == INTERRUPT_DESTINATION)
        found = scan_list(u, ds.first_transition, ds.transition_count, ds.transition_count, ls.transition, &dst_t,
                          ls.dst_state, ls.dst_state, choice);
    }
  }
  if (choice.transition == PC_NONE) return;

  // U2.4 / T9: consume triggers (P4), then start the transition (TT3) or interrupt (I6).
  const BakedTransition& nt = rig.transitions[choice.transition];
  consume_triggers(u, nt.first_condition, nt.condition_count);
  for (uint i = 0; i < choice.route.routing_count; ++i) {
    const BakedRouting& r = rig.routings[choice.route.routings[i]];
    consume_triggers(u, r.first_condition, r.condition_count);
  }
  const uint dest = choice.route.state;
  if (in_tr) {
    // I6/I7: the pose of this update becomes the frozen pose; the old instances stop.
    float len_src = 0.0f;
    if (!(nt.flags & TRANS_FIXED_DURATION)) {  // I8: source length frozen now
      const uint owner = nt.list_owner != PC_NONE ? nt.list_owner : ls.dst_state;
      len_src = state_length_now(u, l, owner, layer_states);
    }
    if (!frozen) exit_instance_events(u, l, ls.current_state, ls.weight);
    exit_instance_events(u, l, ls.dst_state, ls.weight);
    ls.frozen_duration = (nt.flags & TRANS_FIXED_DURATION) ? nt.duration : nt.duration * len_src;
    ls.flags |= LAYER_STATE_FROM_FROZEN;
    ls.flags &= ~(LAYER_STATE_CUR_NEW | LAYER_STATE_CUR_HAS_PREV);
    pass.captured = true;
  }
  ls.flags |= LAYER_STATE_IN_TRANSITION | LAYER_STATE_DST_NEW;
  ls.flags &= ~LAYER_STATE_DST_HAS_PREV;
  ls.transition = choice.transition;
  ls.source_list_owner = nt.list_owner;
  ls.dst_state = dest;
  ls.dst_tau = nt.offset;
  ls.dst_tau_prev = nt.offset;
  ls.progress = 0.0f;
  enter_instance_events(u, l, dest, ls.weight);
  const bool immediate = (ls.flags & LAYER_STATE_FROM_FROZEN) ? !(ls.frozen_duration > 0.0f) : !(nt.duration > 0.0f);
  if (immediate) {  // U3: a zero-length transition completes in the update that starts it
    if (!(ls.flags & LAYER_STATE_FROM_FROZEN)) exit_instance_events(u, l, ls.current_state, ls.weight);
    ls.current_state = dest;
    ls.tau = nt.offset;
    ls.tau_prev = nt.offset;
    ls.flags = (ls.flags & ~(LAYER_STATE_IN_TRANSITION | LAYER_STATE_FROM_FROZEN | LAYER_STATE_DST_NEW |
                             LAYER_STATE_CUR_HAS_PREV)) |
               LAYER_STATE_CUR_NEW;
    ls.transition = PC_NONE;
    ls.dst_state = PC_NONE;
    pass.captured = false;  // nothing blends from the frozen pose
  }
}

}  // namespace

void apply_pending_writes(RigInstances& r) {
  const uint pc = r.parameter_count();
  for (const ParameterWrite& w : r.pending_writes)
    if (w.slot < r.unit_count && w.parameter < pc) r.params[static_cast<std::size_t>(w.slot) * pc + w.parameter] = w.bits;
  r.pending_writes.clear();
}

void init_unit(RigInstances& r, std::uint32_t slot) {
  const BakedRig& rig = *r.rig;
  const uint pc = r.parameter_count();
  for (uint p = 0; p < pc; ++p) r.params[static_cast<std::size_t>(slot) * pc + p] = rig.parameters[p].default_bits;
  const uint lc = r.layer_count();
  for (uint l = 0; l < lc; ++l) {
    LayerState& ls = r.layer_states[static_cast<std::size_t>(slot) * lc + l];
    ls = LayerState{};
    ls.current_state = PC_NONE;
    ls.transition = PC_NONE;
    ls.dst_state = PC_NONE;
    ls.source_list_owner = PC_NONE;
    ls.weight = rig.layers[l].default_weight;  // L2 (1 for layer 0)
    r.pose_requests[static_cast<std::size_t>(slot) * lc + l] = LayerPoseRequest{};
  }
}

void update_state_machines(RigInstances& r, std::uint32_t begin, std::uint32_t end, float dt,
                           std::vector<FiredEvent>& fired) {
  const BakedRig& rig = *r.rig;
  const uint pc = r.parameter_count();
  const uint lc = r.layer_count();
  // Contributor slot offsets per layer (Σ_{l<L} max_contributors).
  uint layer_offset[LAYER_MAX];
  uint acc = 0;
  for (uint l = 0; l < lc && l < LAYER_MAX; ++l) {
    layer_offset[l] = acc;
    acc += rig.layers[l].max_contributors;
  }
  LayerPass passes[LAYER_MAX];
  MotionSlots motions;
  for (uint slot = begin; slot < end; ++slot) {
    uint* params = r.params.data() + static_cast<std::size_t>(slot) * pc;
    uint* consumed = r.consumed_triggers.data() + static_cast<std::size_t>(slot) * pc;
    for (uint p = 0; p < pc; ++p) consumed[p] = 0u;
    for (uint m = 0; m < 3; ++m) motions.clear(m);
    Unit u{rig, params, consumed, slot, dt, &fired, motions};
    LayerState* states = r.layer_states.data() + static_cast<std::size_t>(slot) * lc;
    Contributor* contribs = r.contributors.data() + static_cast<std::size_t>(slot) * rig.contributors_per_unit;
    LayerPoseRequest* requests = r.pose_requests.data() + static_cast<std::size_t>(slot) * lc;

    for (uint l = 0; l < lc; ++l) {
      const BakedLayer& layer = rig.layers[l];
      if (layer.synced_layer != PC_NONE) continue;
      update_layer(u, l, states, passes[l]);
      const MotionSource own{&rig, PC_NONE};
      write_pose(u, passes[l].captured ? passes[l].pre : states[l], own, passes[l].captured,
                 contribs + layer_offset[l], layer.max_contributors, requests[l]);
    }
    // L8: synced layers mirror their source layer with their own motions, weight and frozen pose.
    for (uint l = 0; l < lc; ++l) {
      const BakedLayer& layer = rig.layers[l];
      if (layer.synced_layer == PC_NONE) continue;
      const uint src = layer.synced_layer;
      const LayerPass& sp = passes[src];
      const float weight = states[l].weight;
      const MotionSource synced{&rig, layer.first_synced_motion};
      if (sp.advanced) {  // events of the mirrored instances with this layer's leaves
        const LayerState& pre = sp.pre;
        const bool in_tr = (pre.flags & LAYER_STATE_IN_TRANSITION) != 0u;
        if ((pre.flags & LAYER_STATE_FROM_FROZEN) == 0u)
          instance_events(u, l, pre.current_state, synced.eval(u, pre.current_state), pre.tau_prev, pre.tau,
                          (pre.flags & LAYER_STATE_CUR_HAS_PREV) != 0u, in_tr ? 1.0f - pre.progress : 1.0f, weight);
        if (in_tr)
          instance_events(u, l, pre.dst_state, synced.eval(u, pre.dst_state), pre.dst_tau_prev, pre.dst_tau,
                          (pre.flags & LAYER_STATE_DST_HAS_PREV) != 0u, pre.progress, weight);
      }
      states[l] = states[src];
      states[l].weight = weight;
      LayerState basis = sp.captured ? sp.pre : states[src];
      basis.weight = weight;
      write_pose(u, basis, synced, sp.captured, contribs + layer_offset[l], layer.max_contributors, requests[l]);
    }
    // P7: triggers consumed by any layer are cleared after all layers chose.
    for (uint p = 0; p < pc; ++p)
      if (consumed[p]) params[p] = 0u;
  }
}

}  // namespace posecast::cpu
