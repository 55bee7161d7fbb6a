// Deep comparison of controllers for the round-trip tests: returns "" when equal, else the path
// of the first difference (blend trees are compared by value, not by pointer).
#pragma once

#include <string>

#include "core/asset/controller.h"

namespace posecast::test {

inline std::string diff_motion(const Motion& a, const Motion& b, const std::string& at);

#define POSECAST_CMP(field)                                                     \
  if (!(a.field == b.field)) return at + "." #field

inline std::string diff_tree(const BlendTree& a, const BlendTree& b, const std::string& at) {
  POSECAST_CMP(name);
  POSECAST_CMP(type);
  POSECAST_CMP(parameter);
  POSECAST_CMP(parameter_y);
  POSECAST_CMP(normalized_blend_values);
  POSECAST_CMP(children.size());
  for (std::size_t i = 0; i < a.children.size(); ++i) {
    const auto& x = a.children[i];
    const auto& y = b.children[i];
    const std::string c = at + ".children[" + std::to_string(i) + "]";
    if (x.threshold != y.threshold || x.position_x != y.position_x || x.position_y != y.position_y ||
        x.time_scale != y.time_scale || x.cycle_offset != y.cycle_offset || x.direct_parameter != y.direct_parameter) {
      return c;
    }
    if (auto d = diff_motion(x.motion, y.motion, c); !d.empty()) return d;
  }
  return "";
}

inline std::string diff_motion(const Motion& a, const Motion& b, const std::string& at) {
  POSECAST_CMP(clip);
  if (!a.tree != !b.tree) return at + ".tree";
  if (a.tree) return diff_tree(*a.tree, *b.tree, at + ".tree");
  return "";
}

inline std::string diff_conditions(const std::vector<Condition>& a, const std::vector<Condition>& b, const std::string& at) {
  if (a.size() != b.size()) return at + ".conditions.size()";
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].mode != b[i].mode || a[i].parameter != b[i].parameter || a[i].threshold != b[i].threshold) {
      return at + ".conditions[" + std::to_string(i) + "]";
    }
  }
  return "";
}

inline std::string diff_target(const TransitionTarget& a, const TransitionTarget& b, const std::string& at) {
  POSECAST_CMP(kind);
  POSECAST_CMP(path);
  return "";
}

inline std::string diff_transition(const StateTransition& a, const StateTransition& b, const std::string& at) {
  POSECAST_CMP(name);
  if (auto d = diff_target(a.target, b.target, at + ".target"); !d.empty()) return d;
  if (auto d = diff_conditions(a.conditions, b.conditions, at); !d.empty()) return d;
  POSECAST_CMP(has_exit_time);
  POSECAST_CMP(exit_time);
  POSECAST_CMP(has_fixed_duration);
  POSECAST_CMP(duration);
  POSECAST_CMP(offset);
  POSECAST_CMP(interruption_source);
  POSECAST_CMP(ordered_interruption);
  POSECAST_CMP(can_transition_to_self);
  POSECAST_CMP(mute);
  POSECAST_CMP(solo);
  return "";
}

inline std::string diff_routing(const RoutingTransition& a, const RoutingTransition& b, const std::string& at) {
  if (auto d = diff_target(a.target, b.target, at + ".target"); !d.empty()) return d;
  if (auto d = diff_conditions(a.conditions, b.conditions, at); !d.empty()) return d;
  POSECAST_CMP(mute);
  POSECAST_CMP(solo);
  return "";
}

inline std::string diff_machine(const StateMachine& a, const StateMachine& b, const std::string& at) {
  POSECAST_CMP(name);
  POSECAST_CMP(default_state);
  POSECAST_CMP(states.size());
  for (std::size_t i = 0; i < a.states.size(); ++i) {
    const State& x = a.states[i];
    const State& y = b.states[i];
    const std::string s = at + ".states[" + std::to_string(i) + "]";
    if (x.name != y.name || x.speed != y.speed || x.speed_parameter != y.speed_parameter ||
        x.cycle_offset != y.cycle_offset || x.cycle_offset_parameter != y.cycle_offset_parameter ||
        x.time_parameter != y.time_parameter || x.write_defaults != y.write_defaults || x.tag != y.tag ||
        x.transitions.size() != y.transitions.size()) {
      return s;
    }
    if (auto d = diff_motion(x.motion, y.motion, s); !d.empty()) return d;
    for (std::size_t k = 0; k < x.transitions.size(); ++k) {
      if (auto d = diff_transition(x.transitions[k], y.transitions[k], s + ".transitions[" + std::to_string(k) + "]");
          !d.empty()) {
        return d;
      }
    }
  }
  POSECAST_CMP(machines.size());
  for (std::size_t i = 0; i < a.machines.size(); ++i) {
    if (auto d = diff_machine(a.machines[i], b.machines[i], at + ".machines[" + std::to_string(i) + "]"); !d.empty()) return d;
    static const std::vector<RoutingTransition> kNone;
    const auto& ra = i < a.exit_routing.size() ? a.exit_routing[i] : kNone;
    const auto& rb = i < b.exit_routing.size() ? b.exit_routing[i] : kNone;
    if (ra.size() != rb.size()) return at + ".exit_routing[" + std::to_string(i) + "].size()";
    for (std::size_t k = 0; k < ra.size(); ++k) {
      if (auto d = diff_routing(ra[k], rb[k], at + ".exit_routing[" + std::to_string(i) + "][" + std::to_string(k) + "]");
          !d.empty()) {
        return d;
      }
    }
  }
  POSECAST_CMP(any_state_transitions.size());
  for (std::size_t i = 0; i < a.any_state_transitions.size(); ++i) {
    if (auto d = diff_transition(a.any_state_transitions[i], b.any_state_transitions[i],
                                 at + ".any_state_transitions[" + std::to_string(i) + "]");
        !d.empty()) {
      return d;
    }
  }
  POSECAST_CMP(entry_transitions.size());
  for (std::size_t i = 0; i < a.entry_transitions.size(); ++i) {
    if (auto d = diff_routing(a.entry_transitions[i], b.entry_transitions[i], at + ".entry_transitions[" + std::to_string(i) + "]");
        !d.empty()) {
      return d;
    }
  }
  return "";
}

inline std::string diff_controller(const Controller& a, const Controller& b) {
  const std::string at = "controller";
  POSECAST_CMP(name);
  POSECAST_CMP(options.any_state_ignores_interruption_source);
  POSECAST_CMP(parameters.size());
  for (std::size_t i = 0; i < a.parameters.size(); ++i) {
    const auto& x = a.parameters[i];
    const auto& y = b.parameters[i];
    if (x.name != y.name || x.type != y.type || x.default_float != y.default_float || x.default_int != y.default_int ||
        x.default_bool != y.default_bool) {
      return at + ".parameters[" + std::to_string(i) + "]";
    }
  }
  POSECAST_CMP(layers.size());
  for (std::size_t i = 0; i < a.layers.size(); ++i) {
    const Layer& x = a.layers[i];
    const Layer& y = b.layers[i];
    const std::string l = at + ".layers[" + std::to_string(i) + "]";
    if (x.name != y.name || x.default_weight != y.default_weight || x.blending != y.blending ||
        x.synced_layer_index != y.synced_layer_index || x.synced_affects_timing != y.synced_affects_timing ||
        x.mask.has_value() != y.mask.has_value() || x.synced_motions.size() != y.synced_motions.size()) {
      return l;
    }
    if (x.mask) {
      if (x.mask->name != y.mask->name || x.mask->default_weight != y.mask->default_weight ||
          x.mask->joints.size() != y.mask->joints.size()) {
        return l + ".mask";
      }
      for (std::size_t k = 0; k < x.mask->joints.size(); ++k) {
        if (x.mask->joints[k].joint != y.mask->joints[k].joint || x.mask->joints[k].weight != y.mask->joints[k].weight) {
          return l + ".mask.joints[" + std::to_string(k) + "]";
        }
      }
    }
    for (std::size_t k = 0; k < x.synced_motions.size(); ++k) {
      const std::string m = l + ".synced_motions[" + std::to_string(k) + "]";
      if (x.synced_motions[k].state_path != y.synced_motions[k].state_path) return m;
      if (auto d = diff_motion(x.synced_motions[k].motion, y.synced_motions[k].motion, m); !d.empty()) return d;
    }
    if (auto d = diff_machine(x.state_machine, y.state_machine, l + ".state_machine"); !d.empty()) return d;
  }
  return "";
}

#undef POSECAST_CMP

}  // namespace posecast::test
