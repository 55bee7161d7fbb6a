// validate_controller (declared in rig_loader.h): the semantic checks of a controller against its
// rig. Kept apart from rig_loader.cpp so that it links without the importers. Locations are the
// JSON pointers of the controller JSON format (docs/controller-format.md), which mirrors the
// Controller structure one to one, so they are exact for controllers from any source.
#include <cmath>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "core/import/json_reader.h"
#include "core/import/rig_loader.h"

namespace posecast {

namespace {

using json::child_pointer;

constexpr int kMaxTreeDepth = 32;
constexpr float kMinBlendCoordinate = 1e-18f;  // squares stay normal fp32 numbers
constexpr float kMaxBlendCoordinate = 1e18f;   // squares stay finite

std::vector<std::string> split_path(const std::string& path) {
  std::vector<std::string> parts;
  std::string cur;
  for (char ch : path) {
    if (ch == '/') {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += ch;
    }
  }
  parts.push_back(cur);
  return parts;
}

const StateMachine* child_machine(const StateMachine& m, const std::string& name) {
  for (const auto& c : m.machines) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

// Resolves "A/B/C" from `root`: all but the last part name child machines.
const StateMachine* find_machine(const StateMachine& root, const std::string& path) {
  const StateMachine* m = &root;
  for (const auto& part : split_path(path)) {
    m = child_machine(*m, part);
    if (!m) return nullptr;
  }
  return m;
}

const State* find_state(const StateMachine& root, const std::string& path) {
  auto parts = split_path(path);
  const StateMachine* m = &root;
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    m = child_machine(*m, parts[i]);
    if (!m) return nullptr;
  }
  for (const auto& s : m->states) {
    if (s.name == parts.back()) return &s;
  }
  return nullptr;
}

bool has_any_state(const StateMachine& m) {
  if (!m.states.empty()) return true;
  for (const auto& c : m.machines) {
    if (has_any_state(c)) return true;
  }
  return false;
}

const char* type_name(ParameterType t) {
  switch (t) {
    case ParameterType::kFloat: return "float";
    case ParameterType::kInt: return "int";
    case ParameterType::kBool: return "bool";
    case ParameterType::kTrigger: return "trigger";
  }
  return "invalid";
}

const char* mode_name(ConditionMode m) {
  switch (m) {
    case ConditionMode::kIf: return "if";
    case ConditionMode::kIfNot: return "ifNot";
    case ConditionMode::kGreater: return "greater";
    case ConditionMode::kLess: return "less";
    case ConditionMode::kEquals: return "equals";
    case ConditionMode::kNotEqual: return "notEqual";
  }
  return "invalid";
}

bool valid_mode(ConditionMode m) {
  switch (m) {
    case ConditionMode::kIf: case ConditionMode::kIfNot: case ConditionMode::kGreater:
    case ConditionMode::kLess: case ConditionMode::kEquals: case ConditionMode::kNotEqual: return true;
  }
  return false;
}

class Validator {
 public:
  Validator(const Controller& c, const Rig& rig, const std::string& file, Diagnostics& diag)
      : c_(c), rig_(rig), file_(file), diag_(diag) {}

  void run() {
    parameters();
    if (c_.layers.empty()) warn("/layers", "the controller has no layers: units hold the bind pose");
    std::set<std::string> layer_names;
    for (std::size_t i = 0; i < c_.layers.size(); ++i) {
      const std::string ptr = child_pointer("/layers", i);
      const Layer& l = c_.layers[i];
      if (l.name.empty()) err(ptr + "/name", "empty layer name");
      else if (!layer_names.insert(l.name).second) err(ptr + "/name", "duplicate layer name \"" + l.name + "\"");
      layer(i, ptr);
    }
  }

 private:
  void err(const std::string& at, const std::string& msg) { diag_.error(file_, at, msg); }
  void warn(const std::string& at, const std::string& msg) { diag_.warning(file_, at, msg); }

  void finite(float v, const std::string& at, const char* what) {
    if (!std::isfinite(v)) err(at, std::string(what) + " is " + std::to_string(v) + ", not a finite number");
  }

  // The weights divide by differences and lengths of thresholds and positions (B11, B22, B30,
  // B40): a position of length 1e-45 squares to 0 and gave NaN poses, and one beyond 1e18
  // squares to infinity. A coordinate is 0 or a magnitude that keeps those fp32 terms finite.
  void blend_coordinate(float v, const std::string& at, const char* what) {
    const float m = std::fabs(v);
    if (std::isfinite(v) && v != 0.0f && (m < kMinBlendCoordinate || m > kMaxBlendCoordinate)) {
      std::ostringstream s;
      s << what << " " << v << " is out of range for the blend weights: use 0 or a magnitude in [1e-18, 1e18]";
      err(at, s.str());
    }
  }

  const Parameter* parameter(const std::string& name) const {
    const int i = c_.find_parameter(name);
    return i < 0 ? nullptr : &c_.parameters[static_cast<std::size_t>(i)];
  }

  // A parameter read as a number by a state or blend tree: must exist and be a float (B5).
  void float_parameter(const std::string& name, const std::string& at, const char* what) {
    const Parameter* p = parameter(name);
    if (!p) {
      err(at, std::string("unknown parameter \"") + name + "\" (" + what + ")");
    } else if (p->type != ParameterType::kFloat) {
      err(at, std::string(what) + " \"" + name + "\" is a " + type_name(p->type) + " parameter; it must be a float (B5)");
    }
  }

  void parameters() {
    std::set<std::string> names;
    for (std::size_t i = 0; i < c_.parameters.size(); ++i) {
      const Parameter& p = c_.parameters[i];
      const std::string ptr = child_pointer("/parameters", i);
      if (p.name.empty()) err(ptr + "/name", "empty parameter name");
      else if (!names.insert(p.name).second) err(ptr + "/name", "duplicate parameter name \"" + p.name + "\"");
      switch (p.type) {
        case ParameterType::kFloat: finite(p.default_float, ptr + "/default", "the default value"); break;
        case ParameterType::kInt: case ParameterType::kBool: case ParameterType::kTrigger: break;
        default: err(ptr + "/type", "invalid parameter type code " + std::to_string(static_cast<int>(p.type)));
      }
    }
  }

  void layer(std::size_t index, const std::string& ptr) {
    const Layer& l = c_.layers[index];
    finite(l.default_weight, ptr + "/defaultWeight", "the layer weight");
    if (std::isfinite(l.default_weight)) {
      if (index == 0 && l.default_weight != 1.0f) {
        warn(ptr + "/defaultWeight", "layer 0 always has weight 1; its default weight " +
                                         std::to_string(l.default_weight) + " is ignored (L2)");
      } else if (l.default_weight < 0.0f || l.default_weight > 1.0f) {
        warn(ptr + "/defaultWeight", "layer weight " + std::to_string(l.default_weight) + " is outside [0, 1]");
      }
    }
    if (l.blending != LayerBlending::kOverride && l.blending != LayerBlending::kAdditive) {
      err(ptr + "/blending", "invalid blending mode code " + std::to_string(static_cast<int>(l.blending)));
    }
    if (l.mask) mask(*l.mask, ptr + "/mask");

    if (l.synced_layer_index != -1) {
      synced_layer(index, ptr);
      return;
    }
    if (l.synced_affects_timing) {
      warn(ptr + "/syncedLayerAffectsTiming", "ignored: the layer is not synced (no \"syncedLayerIndex\")");
    }
    if (!l.synced_motions.empty()) {
      err(ptr + "/syncedMotions", "motion overrides need a synced layer (\"syncedLayerIndex\", L8)");
    }
    const std::string mptr = ptr + "/stateMachine";
    if (!has_any_state(l.state_machine)) warn(mptr, "the layer has no states: it contributes nothing");
    machine(l.state_machine, l.state_machine, mptr, true);
  }

  void synced_layer(std::size_t index, const std::string& ptr) {
    const Layer& l = c_.layers[index];
    const int src = l.synced_layer_index;
    const std::string at = ptr + "/syncedLayerIndex";
    if (index == 0) {
      err(at, "layer 0 cannot be a synced layer");
      return;
    }
    if (src < 0 || static_cast<std::size_t>(src) >= c_.layers.size()) {
      err(at, "synced layer index " + std::to_string(src) + " is out of range (the controller has " +
                  std::to_string(c_.layers.size()) + " layers)");
      return;
    }
    if (static_cast<std::size_t>(src) == index) {
      err(at, "a layer cannot be synced to itself");
      return;
    }
    const Layer& source = c_.layers[static_cast<std::size_t>(src)];
    if (source.synced_layer_index != -1) {
      err(at, "layer " + std::to_string(src) + " (\"" + source.name +
                  "\") is itself a synced layer; sync to the layer that owns the state machine");
      return;
    }
    if (has_any_state(l.state_machine)) {
      warn(ptr + "/stateMachine", "ignored: a synced layer mirrors the state machine of layer " + std::to_string(src));
    }
    std::set<std::string> seen;
    for (std::size_t i = 0; i < l.synced_motions.size(); ++i) {
      const auto& mov = l.synced_motions[i];
      const std::string mptr = child_pointer(ptr + "/syncedMotions", i);
      if (!find_state(source.state_machine, mov.state_path)) {
        err(mptr + "/state", "no state \"" + mov.state_path + "\" in the state machine of layer " + std::to_string(src) +
                                 " (\"" + source.name + "\")");
      } else if (!seen.insert(mov.state_path).second) {
        err(mptr + "/state", "second motion override for state \"" + mov.state_path + "\"");
      }
      motion(mov.motion, mptr);
    }
  }

  void mask(const AvatarMask& m, const std::string& ptr) {
    finite(m.default_weight, ptr + "/defaultWeight", "the mask default weight");
    std::set<std::string> seen;
    for (std::size_t i = 0; i < m.joints.size(); ++i) {
      const auto& e = m.joints[i];
      const std::string at = child_pointer(ptr + "/joints", i);
      if (e.joint.empty()) {
        err(at, "empty joint name");
      } else if (!has_joint(e.joint)) {
        err(at, "unknown joint \"" + e.joint + "\" (not in skeleton \"" + rig_.skeleton.name + "\")");
      } else if (!seen.insert(e.joint).second) {
        err(at, "joint \"" + e.joint + "\" is listed twice");
      }
      finite(e.weight, at, "the joint weight");
      if (std::isfinite(e.weight) && (e.weight < 0.0f || e.weight > 1.0f)) {
        warn(at, "mask weight " + std::to_string(e.weight) + " is outside [0, 1]");
      }
    }
  }

  bool has_joint(const std::string& name) const {
    for (const auto& j : rig_.skeleton.joint_names) {
      if (j == name) return true;
    }
    return false;
  }

  bool has_clip(const std::string& name) const {
    for (const auto& clip : rig_.clips) {
      if (clip.name == name) return true;
    }
    return false;
  }

  void name_check(const std::string& name, const std::string& at, const char* what) {
    if (name.empty()) err(at, std::string("empty ") + what + " name");
    else if (name.find('/') != std::string::npos) err(at, std::string(what) + " name \"" + name + "\" contains '/', the path separator");
  }

  // `root`: the layer's root machine (paths are resolved from it); `m` is at `ptr`.
  void machine(const StateMachine& root, const StateMachine& m, const std::string& ptr, bool is_root) {
    if (!is_root) name_check(m.name, ptr + "/name", "state machine");
    std::set<std::string> names;
    for (std::size_t i = 0; i < m.states.size(); ++i) {
      const std::string sptr = child_pointer(ptr + "/states", i);
      const std::string& n = m.states[i].name;
      name_check(n, sptr + "/name", "state");
      if (!n.empty() && !names.insert(n).second) err(sptr + "/name", "duplicate state name \"" + n + "\" in this state machine");
    }
    for (std::size_t i = 0; i < m.machines.size(); ++i) {
      const std::string& n = m.machines[i].name;
      if (!n.empty() && !names.insert(n).second) {
        err(child_pointer(ptr + "/stateMachines", i) + "/name",
            "\"" + n + "\" names another state or state machine of this machine (paths would be ambiguous)");
      }
    }
    // Default state (SM1): relative to this machine.
    if (has_any_state(m)) {
      if (m.default_state.empty()) err(ptr + "/defaultState", "no default state");
      else if (!find_state(m, m.default_state)) err(ptr + "/defaultState", "default state \"" + m.default_state + "\" is not a state of this machine");
    } else if (!m.default_state.empty()) {
      err(ptr + "/defaultState", "default state \"" + m.default_state + "\" given but the machine has no states");
    }
    for (std::size_t i = 0; i < m.states.size(); ++i) state(root, m.states[i], child_pointer(ptr + "/states", i));

    if (!m.any_state_transitions.empty() && !is_root) {
      warn(ptr + "/anyStateTransitions", "Any State transitions of a child state machine are ignored; put them on the "
                                         "layer's root state machine (T3)");
    }
    for (std::size_t i = 0; i < m.any_state_transitions.size(); ++i) {
      transition(root, m.any_state_transitions[i], child_pointer(ptr + "/anyStateTransitions", i), true);
    }
    for (std::size_t i = 0; i < m.entry_transitions.size(); ++i) {
      const std::string at = child_pointer(ptr + "/entryTransitions", i);
      routing(root, m.entry_transitions[i], at);
      const auto& t = m.entry_transitions[i].target;
      if (t.kind == TransitionTarget::Kind::kStateMachine && find_machine(root, t.path) == &m) {
        warn(at + "/destinationStateMachine", "an entry transition into its own state machine loops; the runtime cuts it after 16 hops (SM4)");
      }
    }
    if (m.exit_routing.size() > m.machines.size()) {
      err(ptr + "/stateMachines", "exit routing given for " + std::to_string(m.exit_routing.size()) +
                                      " child machines, but there are " + std::to_string(m.machines.size()));
    }
    for (std::size_t i = 0; i < m.machines.size(); ++i) {
      const std::string cptr = child_pointer(ptr + "/stateMachines", i);
      machine(root, m.machines[i], cptr, false);
      if (i < m.exit_routing.size()) {
        for (std::size_t k = 0; k < m.exit_routing[i].size(); ++k) {
          routing(root, m.exit_routing[i][k], child_pointer(cptr + "/exitTransitions", k));
        }
      }
    }
  }

  void state(const StateMachine& root, const State& s, const std::string& ptr) {
    motion(s.motion, ptr);
    finite(s.speed, ptr + "/speed", "the speed");
    finite(s.cycle_offset, ptr + "/cycleOffset", "the cycle offset");
    if (!s.speed_parameter.empty()) float_parameter(s.speed_parameter, ptr + "/speedParameter", "speed multiplier parameter");
    if (!s.cycle_offset_parameter.empty()) float_parameter(s.cycle_offset_parameter, ptr + "/cycleOffsetParameter", "cycle offset parameter");
    if (!s.time_parameter.empty()) float_parameter(s.time_parameter, ptr + "/timeParameter", "motion time parameter");
    for (std::size_t i = 0; i < s.transitions.size(); ++i) {
      transition(root, s.transitions[i], child_pointer(ptr + "/transitions", i), false);
    }
  }

  void motion(const Motion& m, const std::string& owner_ptr) {
    if (!m.clip.empty() && m.tree) {
      err(owner_ptr, "a motion is a clip or a blend tree, not both");
      return;
    }
    if (!m.clip.empty()) {
      if (!has_clip(m.clip)) {
        std::string names;
        for (const auto& clip : rig_.clips) names += (names.empty() ? "" : ", ") + clip.name;
        err(owner_ptr + "/clip", "unknown clip \"" + m.clip + "\" (the rig's clips: " + (names.empty() ? "none" : names) + ")");
      }
    } else if (m.tree) {
      std::vector<const BlendTree*> path;
      tree(*m.tree, owner_ptr + "/blendTree", path);
    }
  }

  void tree(const BlendTree& t, const std::string& ptr, std::vector<const BlendTree*>& path) {
    for (const BlendTree* p : path) {
      if (p == &t) {
        err(ptr, "the blend tree contains itself");
        return;
      }
    }
    if (path.size() >= kMaxTreeDepth) {
      err(ptr, "blend trees nested deeper than " + std::to_string(kMaxTreeDepth));
      return;
    }
    path.push_back(&t);
    const bool is_1d = t.type == BlendTreeType::kSimple1D;
    const bool is_direct = t.type == BlendTreeType::kDirect;
    const bool is_2d = t.type == BlendTreeType::kSimpleDirectional2D || t.type == BlendTreeType::kFreeformDirectional2D ||
                       t.type == BlendTreeType::kFreeformCartesian2D;
    if (!is_1d && !is_direct && !is_2d) {
      err(ptr + "/type", "invalid blend tree type code " + std::to_string(static_cast<int>(t.type)));
    }
    if (t.children.empty()) warn(ptr + "/children", "an empty blend tree behaves as no motion (16.6)");
    if (is_1d || is_2d) float_parameter(t.parameter, ptr + "/parameter", "blend parameter");
    if (is_2d) float_parameter(t.parameter_y, ptr + "/parameterY", "blend parameter Y");

    for (std::size_t i = 0; i < t.children.size(); ++i) {
      const ChildMotion& c = t.children[i];
      const std::string cptr = child_pointer(ptr + "/children", i);
      finite(c.threshold, cptr + "/threshold", "the threshold");
      finite(c.position_x, cptr + "/position/0", "the x position");
      finite(c.position_y, cptr + "/position/1", "the y position");
      if (is_1d) blend_coordinate(c.threshold, cptr + "/threshold", "the threshold");
      if (is_2d) {
        blend_coordinate(c.position_x, cptr + "/position/0", "the x position");
        blend_coordinate(c.position_y, cptr + "/position/1", "the y position");
      }
      finite(c.time_scale, cptr + "/timeScale", "the time scale");
      finite(c.cycle_offset, cptr + "/cycleOffset", "the cycle offset");
      if (c.time_scale == 0.0f) warn(cptr + "/timeScale", "time scale 0 is treated as 0.01 (B2)");
      if (is_direct) float_parameter(c.direct_parameter, cptr + "/directParameter", "direct blend parameter");
      if (c.motion.empty()) warn(cptr, "the child has no motion");
      if (is_1d) {
        for (std::size_t k = 0; k < i; ++k) {
          if (t.children[k].threshold == c.threshold && std::isfinite(c.threshold)) {
            warn(cptr + "/threshold", "threshold " + std::to_string(c.threshold) + " repeats child " + std::to_string(k) +
                                          "'s; duplicates share the weight (B12)");
            break;
          }
        }
      }
      if (is_2d) {
        for (std::size_t k = 0; k < i; ++k) {
          if (t.children[k].position_x == c.position_x && t.children[k].position_y == c.position_y) {
            warn(cptr + "/position", "position coincides with child " + std::to_string(k) +
                                         "'s; such pairs are skipped in the weights (B25, B31)");
            break;
          }
        }
      }
      if (!c.motion.clip.empty() || c.motion.tree) {
        if (!c.motion.clip.empty() && c.motion.tree) {
          err(cptr, "a motion is a clip or a blend tree, not both");
        } else if (!c.motion.clip.empty()) {
          motion(c.motion, cptr);
        } else {
          tree(*c.motion.tree, cptr + "/blendTree", path);
        }
      }
    }
    if (is_2d && t.children.size() > 1) {
      std::size_t at_origin = 0;
      for (const auto& c : t.children) at_origin += (c.position_x == 0.0f && c.position_y == 0.0f) ? 1 : 0;
      if (t.type == BlendTreeType::kSimpleDirectional2D && at_origin > 1) {
        warn(ptr + "/children", "more than one child at the origin: all weights are 0 away from the origin (B21)");
      }
      if (t.type == BlendTreeType::kFreeformDirectional2D && at_origin == 0) {
        warn(ptr + "/children", "no child at (0, 0): weights are discontinuous near the origin (B44)");
      }
    }
    path.pop_back();
  }

  void conditions(const std::vector<Condition>& list, const std::string& ptr) {
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Condition& c = list[i];
      const std::string at = child_pointer(ptr + "/conditions", i);
      finite(c.threshold, at + "/threshold", "the threshold");
      if (!valid_mode(c.mode)) {
        err(at + "/mode", "invalid condition mode code " + std::to_string(static_cast<int>(c.mode)) +
                              (static_cast<int>(c.mode) == 5 ? " (legacy exit-time condition: use hasExitTime)" : ""));
        continue;
      }
      const Parameter* p = parameter(c.parameter);
      if (!p) {
        err(at + "/parameter", c.parameter.empty() ? "empty parameter name" : "unknown parameter \"" + c.parameter + "\"");
        continue;
      }
      bool allowed = false;  // C3: what the editor offers
      switch (p->type) {
        case ParameterType::kFloat: allowed = c.mode == ConditionMode::kGreater || c.mode == ConditionMode::kLess; break;
        case ParameterType::kInt:
          allowed = c.mode == ConditionMode::kGreater || c.mode == ConditionMode::kLess ||
                    c.mode == ConditionMode::kEquals || c.mode == ConditionMode::kNotEqual;
          break;
        case ParameterType::kBool: allowed = c.mode == ConditionMode::kIf || c.mode == ConditionMode::kIfNot; break;
        case ParameterType::kTrigger: allowed = c.mode == ConditionMode::kIf; break;
      }
      if (!allowed) {
        std::string how;
        if (c.mode == ConditionMode::kIf) how = p->type == ParameterType::kTrigger ? "" : "true when the value is not 0";
        else if (c.mode == ConditionMode::kIfNot) how = p->type == ParameterType::kTrigger ? "true while the trigger is not set, and never consumes it" : "true when the value is 0";
        else if (p->type == ParameterType::kBool || p->type == ParameterType::kTrigger) how = "compares 0/1 with the threshold";
        else how = "exact float comparison";
        warn(at + "/mode", std::string("condition mode \"") + mode_name(c.mode) + "\" on " + type_name(p->type) +
                               " parameter \"" + p->name + "\" is not offered by Unity's editor (C3); it evaluates as: " + how + " (C4)");
      }
    }
  }

  // Checks that a target resolves (paths from the layer's root machine).
  void target(const StateMachine& root, const TransitionTarget& t, const std::string& ptr, bool allow_exit) {
    switch (t.kind) {
      case TransitionTarget::Kind::kState:
        if (t.path.empty()) err(ptr + "/destinationState", "empty destination state path");
        else if (!find_state(root, t.path)) err(ptr + "/destinationState", "no state \"" + t.path + "\" in this layer (paths start at the layer's root state machine)");
        break;
      case TransitionTarget::Kind::kStateMachine: {
        const StateMachine* m = t.path.empty() ? nullptr : find_machine(root, t.path);
        if (t.path.empty()) err(ptr + "/destinationStateMachine", "empty destination state machine path");
        else if (!m) err(ptr + "/destinationStateMachine", "no state machine \"" + t.path + "\" in this layer (paths start at the layer's root state machine)");
        else if (!has_any_state(*m)) err(ptr + "/destinationStateMachine", "state machine \"" + t.path + "\" has no states to enter");
        break;
      }
      case TransitionTarget::Kind::kExit:
        if (!allow_exit) err(ptr + "/isExit", "this transition cannot go to Exit (only a state's own transitions can)");
        else if (!t.path.empty()) err(ptr + "/isExit", "an Exit destination has no path (got \"" + t.path + "\")");
        break;
      default: err(ptr, "invalid destination kind code " + std::to_string(static_cast<int>(t.kind)));
    }
  }

  void transition(const StateMachine& root, const StateTransition& t, const std::string& ptr, bool any_state) {
    target(root, t.target, ptr, !any_state);
    conditions(t.conditions, ptr);
    if (!t.has_exit_time && t.conditions.empty()) {
      warn(ptr, "the transition has neither an exit time nor conditions: it is ignored at runtime (T2a)");
    }
    finite(t.exit_time, ptr + "/exitTime", "the exit time");
    if (std::isfinite(t.exit_time) && t.exit_time < 0.0f) err(ptr + "/exitTime", "negative exit time " + std::to_string(t.exit_time));
    finite(t.duration, ptr + "/duration", "the duration");
    if (std::isfinite(t.duration) && t.duration < 0.0f) err(ptr + "/duration", "negative duration " + std::to_string(t.duration));
    finite(t.offset, ptr + "/offset", "the offset");
    if (std::isfinite(t.offset) && (t.offset < 0.0f || t.offset > 1.0f)) {
      warn(ptr + "/offset", "offset " + std::to_string(t.offset) + " is outside [0, 1] (Unity's editor clamps it)");
    }
    if (static_cast<int>(t.interruption_source) > 4) {
      err(ptr + "/interruptionSource", "invalid interruption source code " + std::to_string(static_cast<int>(t.interruption_source)));
    }
  }

  void routing(const StateMachine& root, const RoutingTransition& t, const std::string& ptr) {
    target(root, t.target, ptr, false);
    conditions(t.conditions, ptr);
  }

  const Controller& c_;
  const Rig& rig_;
  const std::string& file_;
  Diagnostics& diag_;
};

}  // namespace

bool validate_controller(const Controller& controller, const Rig& rig, const std::string& file, Diagnostics& diag) {
  Diagnostics local;
  Validator(controller, rig, file, local).run();
  diag.append(local);
  return local.ok();
}

}  // namespace posecast
