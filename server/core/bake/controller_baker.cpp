// Controller baker: authoring Controller -> flat, index-addressed arrays (baked_layout.h).
// Machines and states are numbered depth-first per layer (a machine's own states, then its
// child machines), so every layer's states are contiguous and every state's transitions are
// contiguous in list order. Any error leaves `out` untouched.
#include "core/bake/controller_baker.h"

#include <algorithm>
#include <bit>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/runtime/math/scalar_math.h"

namespace posecast {

namespace {

using namespace baked;

struct MachineInfo {
  const StateMachine* sm = nullptr;
  uint layer = 0;
  uint parent = PC_NONE;
  uint index_in_parent = 0;  // child index within the parent's `machines` (exit routing, SM2)
  std::string display;       // "Base Layer.Sub" (SM5)
  std::string where;         // location for messages: layers[0].state_machine.machines[1]
};

struct StateInfo {
  const State* st = nullptr;
  uint machine = 0;
  std::string where;
};

// Controller arrays being built; moved into the BakedRig only when everything succeeded.
struct Tables {
  std::vector<BakedParameter> parameters;
  std::vector<std::string> parameter_names;
  std::vector<BakedCondition> conditions;
  std::vector<BakedTransition> transitions;
  std::vector<BakedRouting> routings;
  std::vector<BakedState> states;
  std::vector<BakedMachine> machines;
  std::vector<BakedLayer> layers;
  std::vector<BakedBlendNode> blend_nodes;
  std::vector<BakedBlendChild> blend_children;
  std::vector<float> mask_weights;
  std::vector<std::uint32_t> synced_motions;
  std::vector<std::string> strings;
};

// Result of baking one motion.
struct MotionBake {
  uint kind = MOTION_NONE;
  uint index = PC_NONE;
  uint leaf_count = 0;      // clip leaves below (contributor budget)
  bool all_loop = true;     // every leaf clip loops (S8)
  float first_duration = 1.0f;  // duration following first children (B2 Direct fallback)
};

class Baker {
 public:
  Baker(const Rig& rig, const BakedRig& in, Diagnostics& diag) : rig_(rig), in_(in), diag_(diag) {
    file_ = rig.manifest_path;
    t_.strings = in.strings;
    for (std::size_t i = 0; i < t_.strings.size(); ++i) string_ids_.emplace(t_.strings[i], static_cast<uint>(i));
  }

  bool run(BakedRig& out) {
    const Controller& c = rig_.controller;
    if (c.layers.size() > LAYER_MAX)
      error("layers", "controller has " + std::to_string(c.layers.size()) + " layers; at most " +
                          std::to_string(LAYER_MAX) + " are supported");
    bake_parameters(c);
    for (std::size_t l = 0; l < c.layers.size(); ++l) number_layer(static_cast<uint>(l));
    if (errors_) return false;
    for (std::size_t l = 0; l < c.layers.size(); ++l) bake_layer(static_cast<uint>(l));
    if (!errors_) bake_synced_layers();
    if (errors_) return false;

    uint per_unit = 0;
    for (const BakedLayer& L : t_.layers) per_unit += L.max_contributors;
    bool frozen = false;
    for (const BakedTransition& tr : t_.transitions)
      if (!(tr.flags & TRANS_IGNORED) && tr.interruption_source != INTERRUPT_NONE) frozen = true;
    for (const BakedLayer& L : t_.layers)
      if ((L.flags & LAYER_FLAG_ANY_STATE_IGNORES_INTERRUPTION_SOURCE) && L.any_state_count > 0) frozen = true;

    out.parameters = std::move(t_.parameters);
    out.parameter_names = std::move(t_.parameter_names);
    out.conditions = std::move(t_.conditions);
    out.transitions = std::move(t_.transitions);
    out.routings = std::move(t_.routings);
    out.states = std::move(t_.states);
    out.machines = std::move(t_.machines);
    out.layers = std::move(t_.layers);
    out.blend_nodes = std::move(t_.blend_nodes);
    out.blend_children = std::move(t_.blend_children);
    out.mask_weights = std::move(t_.mask_weights);
    out.synced_motions = std::move(t_.synced_motions);
    out.strings = std::move(t_.strings);
    out.contributors_per_unit = per_unit;
    out.needs_frozen_pose = frozen;
    return true;
  }

 private:
  void error(const std::string& where, const std::string& what) {
    diag_.error(file_, where, what);
    ++errors_;
  }
  void warning(const std::string& where, const std::string& what) { diag_.warning(file_, where, what); }

  uint intern(const std::string& s) {
    auto it = string_ids_.find(s);
    if (it != string_ids_.end()) return it->second;
    const uint id = static_cast<uint>(t_.strings.size());
    t_.strings.push_back(s);
    string_ids_.emplace(s, id);
    return id;
  }

  int find_param(const std::string& name) const {
    for (std::size_t i = 0; i < t_.parameter_names.size(); ++i)
      if (t_.parameter_names[i] == name) return static_cast<int>(i);
    return -1;
  }

  int find_clip(const std::string& name) const {
    for (std::size_t i = 0; i < in_.clips.size(); ++i) {
      const uint id = in_.clips[i].name_id;
      if (id < in_.strings.size() && in_.strings[id] == name) return static_cast<int>(i);
    }
    return -1;
  }

  // ---- parameters (P1, P2) -----------------------------------------------------------------
  void bake_parameters(const Controller& c) {
    for (std::size_t i = 0; i < c.parameters.size(); ++i) {
      const Parameter& p = c.parameters[i];
      const std::string where = "parameters[" + std::to_string(i) + "]";
      if (p.name.empty()) error(where, "parameter has no name");
      if (find_param(p.name) >= 0) error(where, "duplicate parameter name \"" + p.name + "\"");
      BakedParameter bp{};
      switch (p.type) {
        case ParameterType::kFloat: bp.type = PARAM_FLOAT; bp.default_bits = std::bit_cast<uint>(p.default_float); break;
        case ParameterType::kInt: bp.type = PARAM_INT; bp.default_bits = static_cast<uint>(p.default_int); break;
        case ParameterType::kBool: bp.type = PARAM_BOOL; bp.default_bits = p.default_bool ? 1u : 0u; break;
        case ParameterType::kTrigger: bp.type = PARAM_TRIGGER; bp.default_bits = p.default_bool ? 1u : 0u; break;
        default: error(where, "parameter \"" + p.name + "\" has an unknown type code " +
                              std::to_string(static_cast<int>(p.type)));
      }
      t_.parameters.push_back(bp);
      t_.parameter_names.push_back(p.name);
    }
  }

  // ---- numbering (pass 1) --------------------------------------------------------------------
  void number_layer(uint l) {
    const Layer& layer = rig_.controller.layers[l];
    layer_root_.push_back(PC_NONE);
    layer_first_state_.push_back(static_cast<uint>(states_.size()));
    const std::string where = "layers[" + std::to_string(l) + "]";
    if (layer.synced_layer_index >= 0) {
      layer_state_end_.push_back(static_cast<uint>(states_.size()));
      return;
    }
    layer_root_[l] = static_cast<uint>(machines_.size());
    number_machine(layer.state_machine, l, PC_NONE, 0, layer.name, where + ".state_machine");
    layer_state_end_.push_back(static_cast<uint>(states_.size()));
  }

  void number_machine(const StateMachine& sm, uint layer, uint parent, uint index_in_parent,
                      const std::string& display, const std::string& where) {
    const uint self = static_cast<uint>(machines_.size());
    machines_.push_back({&sm, layer, parent, index_in_parent, display, where});
    for (std::size_t i = 0; i < sm.states.size(); ++i) {
      const std::string w = where + ".states[" + std::to_string(i) + "]";
      for (std::size_t j = 0; j < i; ++j)
        if (sm.states[j].name == sm.states[i].name)
          error(w, "duplicate state name \"" + sm.states[i].name + "\" in machine \"" + display + "\"");
      states_.push_back({&sm.states[i], self, w});
    }
    for (std::size_t i = 0; i < sm.machines.size(); ++i) {
      const StateMachine& child = sm.machines[i];
      for (std::size_t j = 0; j < i; ++j)
        if (sm.machines[j].name == child.name)
          error(where + ".machines[" + std::to_string(i) + "]",
                "duplicate state machine name \"" + child.name + "\" in machine \"" + display + "\"");
      number_machine(child, layer, self, static_cast<uint>(i), display + "." + child.name,
                     where + ".machines[" + std::to_string(i) + "]");
    }
  }

  std::string state_display(uint s) const { return machines_[states_[s].machine].display + "." + states_[s].st->name; }

  uint child_machine(uint m, const std::string& name) const {
    const StateMachine* sm = machines_[m].sm;
    for (std::size_t i = 0; i < sm->machines.size(); ++i) {
      if (sm->machines[i].name != name) continue;
      for (uint k = m + 1; k < machines_.size(); ++k)
        if (machines_[k].parent == m && machines_[k].index_in_parent == i) return k;
    }
    return PC_NONE;
  }

  uint state_in_machine(uint m, const std::string& name) const {
    for (uint s = 0; s < states_.size(); ++s)
      if (states_[s].machine == m && states_[s].st->name == name) return s;
    return PC_NONE;
  }

  static std::vector<std::string> split_path(const std::string& path) {
    std::vector<std::string> parts;
    std::size_t start = 0;
    while (start <= path.size()) {
      const std::size_t slash = path.find('/', start);
      const std::size_t end = slash == std::string::npos ? path.size() : slash;
      parts.push_back(path.substr(start, end - start));
      if (slash == std::string::npos) break;
      start = slash + 1;
    }
    return parts;
  }

  // Resolves "Sub/Inner/State" (want_state) or "Sub/Inner" relative to machine `m`.
  uint resolve(uint m, const std::string& path, bool want_state) const {
    if (path.empty()) return want_state ? PC_NONE : m;
    const std::vector<std::string> parts = split_path(path);
    for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
      m = child_machine(m, parts[i]);
      if (m == PC_NONE) return PC_NONE;
    }
    return want_state ? state_in_machine(m, parts.back()) : child_machine(m, parts.back());
  }

  // ---- conditions (C1-C6) --------------------------------------------------------------------
  void bake_conditions(const std::vector<Condition>& conds, const std::string& where, uint& first, uint& count) {
    first = static_cast<uint>(t_.conditions.size());
    count = static_cast<uint>(conds.size());
    for (std::size_t i = 0; i < conds.size(); ++i) {
      const Condition& c = conds[i];
      const std::string w = where + ".conditions[" + std::to_string(i) + "]";
      BakedCondition bc{};
      bc.mode = static_cast<uint>(c.mode);
      bc.threshold = c.threshold;
      const int p = find_param(c.parameter);
      if (p < 0) {
        error(w, "condition names unknown parameter \"" + c.parameter + "\"");
        bc.parameter = 0;
      } else {
        bc.parameter = static_cast<uint>(p);
        bc.param_type = t_.parameters[static_cast<std::size_t>(p)].type;
      }
      switch (bc.mode) {
        case COND_IF: case COND_IF_NOT: case COND_GREATER: case COND_LESS: case COND_EQUALS: case COND_NOT_EQUAL: break;
        case 5: error(w, "legacy exit-time condition (mode 5) is not supported; use has_exit_time"); break;
        default: error(w, "unknown condition mode " + std::to_string(bc.mode));
      }
      t_.conditions.push_back(bc);
    }
  }

  // ---- motions and blend trees (§13) ---------------------------------------------------------
  MotionBake bake_motion(const Motion& motion, uint depth, const std::string& where) {
    MotionBake r;
    if (!motion.clip.empty()) {
      if (motion.tree) warning(where, "motion names both a clip and a blend tree; the clip is used");
      const int clip = find_clip(motion.clip);
      if (clip < 0) {
        error(where, "motion names unknown clip \"" + motion.clip + "\"");
        return r;
      }
      const BakedClip& bc = in_.clips[static_cast<std::size_t>(clip)];
      r.kind = MOTION_CLIP;
      r.index = static_cast<uint>(clip);
      r.leaf_count = 1;
      r.all_loop = (bc.flags & CLIP_FLAG_LOOP) != 0;
      r.first_duration = bc.duration;
      return r;
    }
    if (!motion.tree) return r;
    const BlendTree& tree = *motion.tree;
    if (tree.children.empty()) {  // 16.6: an empty tree behaves as no motion
      warning(where, "blend tree \"" + tree.name + "\" has no children; treated as no motion");
      return r;
    }
    if (depth >= BLEND_MAX_DEPTH) {
      error(where, "blend tree \"" + tree.name + "\" nests deeper than " + std::to_string(BLEND_MAX_DEPTH) + " levels");
      return r;
    }
    if (tree.children.size() > BLEND_MAX_CHILDREN) {
      error(where, "blend tree \"" + tree.name + "\" has " + std::to_string(tree.children.size()) +
                       " children; at most " + std::to_string(BLEND_MAX_CHILDREN) + " are supported");
      return r;
    }
    BakedBlendNode node{};
    node.parameter_x = PC_NONE;
    node.parameter_y = PC_NONE;
    node.flags = tree.normalized_blend_values ? BLEND_FLAG_NORMALIZED : 0u;
    switch (tree.type) {
      case BlendTreeType::kSimple1D: node.type = BLEND_1D; break;
      case BlendTreeType::kSimpleDirectional2D: node.type = BLEND_SIMPLE_DIRECTIONAL_2D; break;
      case BlendTreeType::kFreeformDirectional2D: node.type = BLEND_FREEFORM_DIRECTIONAL_2D; break;
      case BlendTreeType::kFreeformCartesian2D: node.type = BLEND_FREEFORM_CARTESIAN_2D; break;
      case BlendTreeType::kDirect: node.type = BLEND_DIRECT; break;
      default: error(where, "blend tree \"" + tree.name + "\" has unknown type " + std::to_string(static_cast<int>(tree.type)));
        return r;
    }
    auto param = [&](const std::string& name, const char* what) -> uint {
      const int p = find_param(name);
      if (p < 0) {
        error(where, "blend tree \"" + tree.name + "\" " + what + " names unknown parameter \"" + name + "\"");
        return PC_NONE;
      }
      if (t_.parameters[static_cast<std::size_t>(p)].type != PARAM_FLOAT)
        warning(where, "blend tree \"" + tree.name + "\" " + what + " \"" + name + "\" is not a float parameter (B5)");
      return static_cast<uint>(p);
    };
    if (node.type != BLEND_DIRECT) node.parameter_x = param(tree.parameter, "parameter");
    if (node.type != BLEND_DIRECT && node.type != BLEND_1D) node.parameter_y = param(tree.parameter_y, "parameter_y");

    // B10: 1D children sorted by threshold (stable).
    std::vector<std::size_t> order(tree.children.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    if (node.type == BLEND_1D)
      std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
        return tree.children[a].threshold < tree.children[b].threshold;
      });

    const uint node_index = static_cast<uint>(t_.blend_nodes.size());
    node.first_child = static_cast<uint>(t_.blend_children.size());
    node.child_count = static_cast<uint>(tree.children.size());
    t_.blend_nodes.push_back(node);
    t_.blend_children.resize(t_.blend_children.size() + tree.children.size());
    r.kind = MOTION_BLEND_TREE;
    r.index = node_index;
    bool any_leaf = false;
    for (std::size_t k = 0; k < order.size(); ++k) {
      const ChildMotion& cm = tree.children[order[k]];
      const std::string w = where + ".tree.children[" + std::to_string(order[k]) + "]";
      BakedBlendChild ch{};
      ch.threshold = cm.threshold;
      ch.position_x = cm.position_x;
      ch.position_y = cm.position_y;
      ch.time_scale = cm.time_scale == 0.0f ? 0.01f : cm.time_scale;  // B2
      ch.cycle_offset = cm.cycle_offset;
      ch.direct_parameter = PC_NONE;
      if (node.type == BLEND_DIRECT && !cm.direct_parameter.empty()) ch.direct_parameter = param(cm.direct_parameter, "direct parameter");
      const MotionBake sub = bake_motion(cm.motion, depth + 1, w);
      ch.motion_kind = sub.kind;
      ch.motion_index = sub.index;
      t_.blend_children[node.first_child + k] = ch;
      r.leaf_count += sub.leaf_count;
      if (sub.leaf_count > 0) {
        any_leaf = true;
        r.all_loop = r.all_loop && sub.all_loop;
      }
      if (k == 0) r.first_duration = sub.first_duration / (ch.time_scale < 0.0f ? -ch.time_scale : ch.time_scale);
    }
    if (!any_leaf) r.all_loop = false;
    t_.blend_nodes[node_index].fallback_duration = r.first_duration;
    bake_child_constants(std::span<BakedBlendChild>(t_.blend_children).subspan(node.first_child, node.child_count),
                         node.type == BLEND_1D, in_.clips);
    return r;
  }

  // ---- transitions (T2-T4, TT, I) ------------------------------------------------------------
  // Bakes one ordered list; `owner` is the state index or PC_NONE for Any State.
  void bake_transition_list(const std::vector<StateTransition>& list, uint layer, uint owner, uint exit_machine,
                            const std::string& where) {
    const std::string from = owner == PC_NONE ? std::string("Any State") : "state \"" + state_display(owner) + "\"";
    bool solo = false;
    for (const StateTransition& t : list) solo = solo || t.solo;
    for (std::size_t i = 0; i < list.size(); ++i) {
      const StateTransition& t = list[i];
      const std::string w = where + "[" + std::to_string(i) + "]";
      BakedTransition bt{};
      const std::string what = "transition " + std::to_string(i) + (t.name.empty() ? "" : " \"" + t.name + "\"") +
                               " of " + from;
      resolve_target(t.target, layer, exit_machine, w, what, bt.target_kind, bt.target_index, false);
      bake_conditions(t.conditions, w, bt.first_condition, bt.condition_count);
      bt.flags = 0;
      if (t.has_exit_time) bt.flags |= TRANS_HAS_EXIT_TIME;
      if (t.has_fixed_duration) bt.flags |= TRANS_FIXED_DURATION;
      if (t.ordered_interruption) bt.flags |= TRANS_ORDERED_INTERRUPTION;
      if (t.can_transition_to_self) bt.flags |= TRANS_CAN_TRANSITION_TO_SELF;
      if (owner == PC_NONE) bt.flags |= TRANS_FROM_ANY_STATE;
      // T2
      if (t.mute || (solo && !t.solo) || (!t.has_exit_time && t.conditions.empty())) bt.flags |= TRANS_IGNORED;
      if (!t.has_exit_time && t.conditions.empty() && !t.mute)
        warning(w, "transition has neither exit time nor conditions and is ignored (T2)");
      if (t.duration < 0.0f) error(w, "transition duration is negative");
      bt.exit_time = t.exit_time;
      bt.duration = t.duration;
      bt.offset = t.offset;
      bt.interruption_source = static_cast<uint>(t.interruption_source);
      if (bt.interruption_source > INTERRUPT_DESTINATION_THEN_SOURCE)
        error(w, "unknown interruption source " + std::to_string(bt.interruption_source));
      bt.list_owner = owner;
      bt.list_index = static_cast<uint>(i);
      bt.name_id = intern(t.name);
      t_.transitions.push_back(bt);
    }
  }

  void bake_routing_list(const std::vector<RoutingTransition>& list, uint layer, uint exit_machine, bool allow_exit,
                         const std::string& where) {
    bool solo = false;
    for (const RoutingTransition& t : list) solo = solo || t.solo;
    for (std::size_t i = 0; i < list.size(); ++i) {
      const RoutingTransition& t = list[i];
      const std::string w = where + "[" + std::to_string(i) + "]";
      BakedRouting br{};
      resolve_target(t.target, layer, exit_machine, w, "routing transition " + std::to_string(i), br.target_kind,
                     br.target_index, !allow_exit);
      bake_conditions(t.conditions, w, br.first_condition, br.condition_count);
      br.flags = (t.mute || (solo && !t.solo)) ? TRANS_IGNORED : 0u;
      t_.routings.push_back(br);
    }
  }

  void resolve_target(const TransitionTarget& target, uint layer, uint exit_machine, const std::string& where,
                      const std::string& what, uint& kind, uint& index, bool exit_forbidden) {
    const uint root = layer_root_[layer];
    const std::string& layer_name = rig_.controller.layers[layer].name;
    switch (target.kind) {
      case TransitionTarget::Kind::kState:
        kind = TARGET_STATE;
        index = resolve(root, target.path, true);
        if (index == PC_NONE)
          error(where, what + ": target state \"" + target.path + "\" does not exist in layer \"" + layer_name + "\"");
        break;
      case TransitionTarget::Kind::kStateMachine:
        kind = TARGET_MACHINE;
        index = resolve(root, target.path, false);
        if (index == PC_NONE)
          error(where, what + ": target state machine \"" + target.path + "\" does not exist in layer \"" + layer_name +
                           "\"");
        break;
      case TransitionTarget::Kind::kExit:
        kind = TARGET_EXIT;
        index = exit_machine;
        if (exit_forbidden) error(where, what + ": an Entry transition cannot target Exit");
        break;
      default:
        error(where, "unknown target kind");
        kind = TARGET_STATE;
        index = 0;
    }
  }

  // ---- layers -------------------------------------------------------------------------------
  void bake_layer(uint l) {
    const Layer& layer = rig_.controller.layers[l];
    const std::string where = "layers[" + std::to_string(l) + "]";
    BakedLayer bl{};
    bl.root_machine = layer_root_[l];
    bl.default_weight = l == 0 ? 1.0f : layer.default_weight;  // L2
    bl.blending = layer.blending == LayerBlending::kAdditive ? LAYER_ADDITIVE : LAYER_OVERRIDE;
    bl.mask = PC_NONE;
    bl.synced_layer = PC_NONE;
    bl.first_synced_motion = PC_NONE;
    bl.flags = 0;
    if (layer.synced_affects_timing) bl.flags |= LAYER_FLAG_SYNC_AFFECTS_TIMING;
    if (rig_.controller.options.any_state_ignores_interruption_source)
      bl.flags |= LAYER_FLAG_ANY_STATE_IGNORES_INTERRUPTION_SOURCE;
    bl.name_id = intern(layer.name);
    if (layer.mask) bl.mask = bake_mask(*layer.mask, where + ".mask");
    bl.first_any_state = static_cast<uint>(t_.transitions.size());
    bl.any_state_count = 0;

    if (layer.synced_layer_index >= 0) {
      const int src = layer.synced_layer_index;
      const int n = static_cast<int>(rig_.controller.layers.size());
      if (l == 0) error(where, "the base layer cannot be a synced layer");
      if (src >= n || src == static_cast<int>(l))
        error(where, "synced_layer_index " + std::to_string(src) + " does not name another layer");
      else if (rig_.controller.layers[static_cast<std::size_t>(src)].synced_layer_index >= 0)
        error(where, "synced_layer_index " + std::to_string(src) + " names a layer that is itself synced");
      else
        bl.synced_layer = static_cast<uint>(src);
      t_.layers.push_back(bl);
      return;
    }

    // Machines of this layer, in numbering order (BakedMachine index == machines_ index).
    const uint first_machine = layer_root_[l];
    uint end_machine = first_machine;
    while (end_machine < machines_.size() && machines_[end_machine].layer == l) ++end_machine;
    const uint first_state_of_layer = layer_first_state_[l];
    uint max_leaves = 0;

    // States first (their transitions are contiguous, in state order).
    for (uint s = first_state_of_layer; s < layer_state_end_[l]; ++s) {
      const State& st = *states_[s].st;
      const std::string& w = states_[s].where;
      BakedState bs{};
      bs.machine = states_[s].machine;
      bs.layer = l;
      const MotionBake mb = bake_motion(st.motion, 0, w + ".motion");
      if (mb.leaf_count > STATE_MAX_LEAVES)
        error(w, "state \"" + st.name + "\" has " + std::to_string(mb.leaf_count) + " clip leaves; at most " +
                     std::to_string(STATE_MAX_LEAVES) + " are supported");
      bs.motion_kind = mb.kind;
      bs.motion_index = mb.index;
      bs.leaf_count = mb.leaf_count;
      bs.speed = st.speed;
      bs.speed_parameter = optional_param(st.speed_parameter, w, "speed_parameter");
      bs.cycle_offset = st.cycle_offset;
      bs.cycle_offset_parameter = optional_param(st.cycle_offset_parameter, w, "cycle_offset_parameter");
      bs.time_parameter = optional_param(st.time_parameter, w, "time_parameter");
      bs.flags = 0;
      if (st.write_defaults) bs.flags |= STATE_WRITE_DEFAULTS;
      if (mb.kind != MOTION_NONE && mb.leaf_count > 0 && mb.all_loop) bs.flags |= STATE_LOOPING;  // S8
      bs.name_id = intern(state_display(s));
      max_leaves = std::max(max_leaves, mb.leaf_count);
      t_.states.push_back(bs);
    }
    for (uint s = first_state_of_layer; s < layer_state_end_[l]; ++s) {
      BakedState& bs = t_.states[s];
      bs.first_transition = static_cast<uint>(t_.transitions.size());
      bs.transition_count = static_cast<uint>(states_[s].st->transitions.size());
      bake_transition_list(states_[s].st->transitions, l, s, states_[s].machine, states_[s].where + ".transitions");
    }
    // Any State: root only (T3).
    bl.first_any_state = static_cast<uint>(t_.transitions.size());
    bl.any_state_count = static_cast<uint>(layer.state_machine.any_state_transitions.size());
    bake_transition_list(layer.state_machine.any_state_transitions, l, PC_NONE, first_machine,
                         where + ".state_machine.any_state_transitions");

    for (uint m = first_machine; m < end_machine; ++m) {
      const MachineInfo& mi = machines_[m];
      BakedMachine bm{};
      bm.parent = mi.parent;
      bm.layer = l;
      bm.name_id = intern(mi.display);
      if (mi.parent != PC_NONE && !mi.sm->any_state_transitions.empty())
        warning(mi.where + ".any_state_transitions",
                "Any State transitions on child state machine \"" + mi.display + "\" are ignored (T3)");
      // Default state: path relative to the machine; empty = its first state.
      bm.default_state = PC_NONE;
      if (!mi.sm->default_state.empty()) {
        bm.default_state = resolve(m, mi.sm->default_state, true);
        if (bm.default_state == PC_NONE)
          error(mi.where + ".default_state", "default state \"" + mi.sm->default_state + "\" does not exist in \"" +
                                                 mi.display + "\"");
      } else if (!mi.sm->states.empty()) {
        bm.default_state = state_in_machine(m, mi.sm->states[0].name);
      } else if (!mi.sm->machines.empty() && mi.sm->entry_transitions.empty()) {
        error(mi.where + ".default_state", "state machine \"" + mi.display +
                                               "\" has no states of its own, no default state and no Entry transitions");
      } else if (!mi.sm->machines.empty()) {
        warning(mi.where + ".default_state", "state machine \"" + mi.display +
                                                 "\" has no default state: it is entered only when an Entry transition passes");
      }
      bm.first_entry = static_cast<uint>(t_.routings.size());
      bm.entry_count = static_cast<uint>(mi.sm->entry_transitions.size());
      bake_routing_list(mi.sm->entry_transitions, l, m, false, mi.where + ".entry_transitions");
      bm.first_exit_routing = static_cast<uint>(t_.routings.size());
      bm.exit_routing_count = 0;
      if (mi.parent != PC_NONE) {
        const StateMachine& parent = *machines_[mi.parent].sm;
        if (mi.index_in_parent < parent.exit_routing.size()) {
          const auto& list = parent.exit_routing[mi.index_in_parent];
          bm.exit_routing_count = static_cast<uint>(list.size());
          bake_routing_list(list, l, mi.parent, true,
                            machines_[mi.parent].where + ".exit_routing[" + std::to_string(mi.index_in_parent) + "]");
        }
      }
      if (mi.sm->exit_routing.size() > mi.sm->machines.size())
        error(mi.where + ".exit_routing", "exit_routing has more entries than the machine has child machines");
      t_.machines.push_back(bm);
    }
    bl.max_contributors = 2 * max_leaves;  // source + destination (frozen poses need no slots)
    t_.layers.push_back(bl);
  }

  uint optional_param(const std::string& name, const std::string& where, const char* what) {
    if (name.empty()) return PC_NONE;
    const int p = find_param(name);
    if (p < 0) {
      error(where, std::string(what) + " names unknown parameter \"" + name + "\"");
      return PC_NONE;
    }
    return static_cast<uint>(p);
  }

  uint bake_mask(const AvatarMask& mask, const std::string& where) {
    const uint first = static_cast<uint>(t_.mask_weights.size());
    const std::size_t n = in_.joint_names.size();
    t_.mask_weights.resize(t_.mask_weights.size() + n, mask.default_weight);
    for (std::size_t i = 0; i < mask.joints.size(); ++i) {
      const auto& e = mask.joints[i];
      std::size_t j = 0;
      while (j < n && in_.joint_names[j] != e.joint) ++j;
      if (j == n) {
        warning(where + ".joints[" + std::to_string(i) + "]",
                "mask \"" + mask.name + "\" names joint \"" + e.joint + "\" that the skeleton lacks");
        continue;
      }
      t_.mask_weights[first + j] = e.weight;
    }
    return first;
  }

  // L8: synced layers get one (motion_kind, motion_index) pair per state of the rig.
  void bake_synced_layers() {
    const Controller& c = rig_.controller;
    for (std::size_t l = 0; l < c.layers.size(); ++l) {
      BakedLayer& bl = t_.layers[l];
      if (bl.synced_layer == PC_NONE) continue;
      const Layer& layer = c.layers[l];
      const std::string where = "layers[" + std::to_string(l) + "].synced_motions";
      bl.first_synced_motion = static_cast<uint>(t_.synced_motions.size());
      std::vector<MotionBake> per_state(t_.states.size());
      for (std::size_t i = 0; i < layer.synced_motions.size(); ++i) {
        const auto& o = layer.synced_motions[i];
        const std::string w = where + "[" + std::to_string(i) + "]";
        const uint s = resolve(layer_root_[bl.synced_layer], o.state_path, true);
        if (s == PC_NONE) {
          error(w, "state \"" + o.state_path + "\" does not exist in synced source layer \"" +
                       c.layers[bl.synced_layer].name + "\"");
          continue;
        }
        per_state[s] = bake_motion(o.motion, 0, w + ".motion");
      }
      uint max_leaves = 0;
      for (const MotionBake& mb : per_state) {
        t_.synced_motions.push_back(mb.kind);
        t_.synced_motions.push_back(mb.index);
        max_leaves = std::max(max_leaves, mb.leaf_count);
      }
      bl.max_contributors = 2 * max_leaves;
    }
  }

  const Rig& rig_;
  const BakedRig& in_;
  Diagnostics& diag_;
  std::string file_;
  Tables t_;
  std::unordered_map<std::string, uint> string_ids_;
  std::vector<MachineInfo> machines_;
  std::vector<StateInfo> states_;
  std::vector<uint> layer_root_;
  std::vector<uint> layer_first_state_;
  std::vector<uint> layer_state_end_;
  int errors_ = 0;
};

}  // namespace

bool bake_controller(const Rig& rig, BakedRig& out, Diagnostics& diag) {
  Baker baker(rig, out, diag);
  return baker.run(out);
}

void bake_child_constants(std::span<BakedBlendChild> children, bool one_d, std::span<const BakedClip> clips) {
  using pcmath::abs_f;  // the runtime's, as motion_eval used it
  for (std::size_t i = 0; i < children.size(); ++i) {
    BakedBlendChild& c = children[i];
    const bool clip = c.motion_kind == MOTION_CLIP && c.motion_index < clips.size();
    c.fixed_length = abs_f((clip ? clips[c.motion_index].duration : 1.0f) / c.time_scale);
    c.inv_gap = one_d && i + 1 < children.size() ? 1.0f / (children[i + 1].threshold - c.threshold) : 0.0f;
  }
}

}  // namespace posecast
