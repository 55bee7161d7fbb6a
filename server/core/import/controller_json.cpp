// The controller JSON format: docs/controller-format.md (schema: docs/controller.schema.json).
// The reader is strict (unknown fields, wrong types and non-finite numbers are errors) so that
// the documentation, the schema and the parser cannot drift apart unnoticed.
#include "core/import/controller_json.h"

#include "core/import/json_reader.h"

namespace posecast {

namespace {

using json::Json;
using json::ObjectReader;

// Deeper nesting than this is refused: it would only come from generated or hostile files, and
// the readers recurse.
constexpr int kMaxNesting = 32;

const std::vector<std::pair<const char*, ParameterType>> kParameterTypes = {
    {"float", ParameterType::kFloat}, {"int", ParameterType::kInt},
    {"bool", ParameterType::kBool}, {"trigger", ParameterType::kTrigger}};
const std::vector<std::pair<const char*, ConditionMode>> kConditionModes = {
    {"if", ConditionMode::kIf}, {"ifNot", ConditionMode::kIfNot}, {"greater", ConditionMode::kGreater},
    {"less", ConditionMode::kLess}, {"equals", ConditionMode::kEquals}, {"notEqual", ConditionMode::kNotEqual}};
const std::vector<std::pair<const char*, InterruptionSource>> kInterruptionSources = {
    {"none", InterruptionSource::kNone}, {"source", InterruptionSource::kSource},
    {"destination", InterruptionSource::kDestination},
    {"sourceThenDestination", InterruptionSource::kSourceThenDestination},
    {"destinationThenSource", InterruptionSource::kDestinationThenSource}};
const std::vector<std::pair<const char*, BlendTreeType>> kBlendTreeTypes = {
    {"simple1D", BlendTreeType::kSimple1D}, {"simpleDirectional2D", BlendTreeType::kSimpleDirectional2D},
    {"freeformDirectional2D", BlendTreeType::kFreeformDirectional2D},
    {"freeformCartesian2D", BlendTreeType::kFreeformCartesian2D}, {"direct", BlendTreeType::kDirect}};
const std::vector<std::pair<const char*, LayerBlending>> kBlendings = {
    {"override", LayerBlending::kOverride}, {"additive", LayerBlending::kAdditive}};

template <typename E>
const char* enum_name(const std::vector<std::pair<const char*, E>>& names, E value) {
  for (const auto& [n, v] : names) {
    if (v == value) return n;
  }
  return "invalid";
}

class Parser {
 public:
  Parser(const std::string& file, Diagnostics& diag) : file_(file), diag_(diag) {}

  void controller(const Json& j, Controller& c) {
    ObjectReader o(j, "", file_, diag_);
    if (!o.valid()) return;
    std::string schema;
    o.read_string("$schema", schema);  // editor hint only
    o.read_string("name", c.name);
    if (const Json* a = o.get_array("parameters")) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        c.parameters.emplace_back();
        parameter((*a)[i], json::child_pointer(o.pointer("parameters"), i), c.parameters.back());
      }
    }
    if (const Json* a = o.get_array("layers")) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        c.layers.emplace_back();
        layer((*a)[i], json::child_pointer(o.pointer("layers"), i), c.layers.back());
      }
    }
    if (const Json* opt = o.get("options")) {
      ObjectReader oo(*opt, o.pointer("options"), file_, diag_);
      oo.read_bool("anyStateIgnoresInterruptionSource", c.options.any_state_ignores_interruption_source);
      oo.finish();
    }
    o.finish();
  }

 private:
  void parameter(const Json& j, const std::string& ptr, Parameter& p) {
    ObjectReader o(j, ptr, file_, diag_);
    if (!o.valid()) return;
    o.read_string("name", p.name, true);
    const bool typed = o.read_enum("type", p.type, kParameterTypes, true) && o.has("type");
    if (const Json* d = o.get("default"); d && typed) {
      const std::string at = o.pointer("default");
      switch (p.type) {
        case ParameterType::kFloat: json::as_float(*d, at, file_, diag_, p.default_float); break;
        case ParameterType::kInt: o.read_int("default", p.default_int); break;
        case ParameterType::kBool:
        case ParameterType::kTrigger: o.read_bool("default", p.default_bool); break;
      }
    }
    o.finish();
  }

  void layer(const Json& j, const std::string& ptr, Layer& l) {
    ObjectReader o(j, ptr, file_, diag_);
    if (!o.valid()) return;
    o.read_string("name", l.name, true);
    o.read_float("defaultWeight", l.default_weight);
    o.read_enum("blending", l.blending, kBlendings);
    if (const Json* m = o.get("mask")) {
      l.mask.emplace();
      mask(*m, o.pointer("mask"), *l.mask);
    }
    o.read_int("syncedLayerIndex", l.synced_layer_index);
    o.read_bool("syncedLayerAffectsTiming", l.synced_affects_timing);
    const bool synced = l.synced_layer_index >= 0;
    if (const Json* a = o.get_array("syncedMotions")) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        const std::string at = json::child_pointer(o.pointer("syncedMotions"), i);
        ObjectReader mo((*a)[i], at, file_, diag_);
        if (!mo.valid()) continue;
        Layer::MotionOverride mov;
        mo.read_string("state", mov.state_path, true);
        motion(mo, mov.motion, 0);
        mo.finish();
        l.synced_motions.push_back(std::move(mov));
      }
    }
    if (const Json* sm = o.get("stateMachine", !synced)) {
      if (synced) {
        o.error(o.pointer("stateMachine"), "a synced layer has no state machine of its own (L8); remove it or "
                                           "remove \"syncedLayerIndex\"");
      } else {
        machine(*sm, o.pointer("stateMachine"), l.state_machine, nullptr, 0);
      }
    }
    o.finish();
  }

  void mask(const Json& j, const std::string& ptr, AvatarMask& m) {
    ObjectReader o(j, ptr, file_, diag_);
    if (!o.valid()) return;
    o.read_string("name", m.name);
    o.read_float("defaultWeight", m.default_weight);
    if (const Json* a = o.get_array("joints")) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        const std::string at = json::child_pointer(o.pointer("joints"), i);
        AvatarMask::Entry e;
        if ((*a)[i].is_string()) {
          e.joint = (*a)[i].get<std::string>();
        } else {
          ObjectReader eo((*a)[i], at, file_, diag_);
          if (!eo.valid()) continue;
          eo.read_string("joint", e.joint, true);
          eo.read_float("weight", e.weight);
          eo.finish();
        }
        m.joints.push_back(std::move(e));
      }
    }
    o.finish();
  }

  // `exit_routing`: where this machine's "exitTransitions" go (its parent's list for it); null
  // for a layer's root machine, which has no parent.
  void machine(const Json& j, const std::string& ptr, StateMachine& m,
               std::vector<RoutingTransition>* exit_routing, int depth) {
    if (depth > kMaxNesting) {
      diag_.error(file_, ptr, "state machines nested deeper than " + std::to_string(kMaxNesting));
      return;
    }
    ObjectReader o(j, ptr, file_, diag_);
    if (!o.valid()) return;
    o.read_string("name", m.name, depth > 0);
    const bool has_default = o.read_string("defaultState", m.default_state) && o.has("defaultState");
    if (const Json* a = o.get_array("states")) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        m.states.emplace_back();
        state((*a)[i], json::child_pointer(o.pointer("states"), i), m.states.back());
      }
    }
    if (!has_default && !m.states.empty()) m.default_state = m.states.front().name;  // Unity: first state added
    if (const Json* a = o.get_array("stateMachines")) {
      std::vector<std::vector<RoutingTransition>> routing(a->size());
      bool any_routing = false;
      for (std::size_t i = 0; i < a->size(); ++i) {
        m.machines.emplace_back();
        machine((*a)[i], json::child_pointer(o.pointer("stateMachines"), i), m.machines.back(), &routing[i],
                depth + 1);
        any_routing = any_routing || !routing[i].empty();
      }
      if (any_routing) m.exit_routing = std::move(routing);
    }
    if (const Json* a = o.get_array("anyStateTransitions")) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        m.any_state_transitions.emplace_back();
        transition((*a)[i], json::child_pointer(o.pointer("anyStateTransitions"), i), m.any_state_transitions.back());
      }
    }
    if (const Json* a = o.get_array("entryTransitions")) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        m.entry_transitions.emplace_back();
        routing((*a)[i], json::child_pointer(o.pointer("entryTransitions"), i), m.entry_transitions.back());
      }
    }
    if (const Json* a = o.get_array("exitTransitions")) {
      if (!exit_routing) {
        o.error(o.pointer("exitTransitions"),
                "a layer's root state machine has no parent to exit to: Exit re-enters it through its "
                "Entry (SM2); \"exitTransitions\" is only allowed on child state machines");
      } else {
        for (std::size_t i = 0; i < a->size(); ++i) {
          exit_routing->emplace_back();
          routing((*a)[i], json::child_pointer(o.pointer("exitTransitions"), i), exit_routing->back());
        }
      }
    }
    o.finish();
  }

  void state(const Json& j, const std::string& ptr, State& s) {
    ObjectReader o(j, ptr, file_, diag_);
    if (!o.valid()) return;
    o.read_string("name", s.name, true);
    motion(o, s.motion, 0);
    o.read_float("speed", s.speed);
    o.read_string("speedParameter", s.speed_parameter);
    o.read_float("cycleOffset", s.cycle_offset);
    o.read_string("cycleOffsetParameter", s.cycle_offset_parameter);
    o.read_string("timeParameter", s.time_parameter);
    o.read_bool("writeDefaults", s.write_defaults);
    o.read_string("tag", s.tag);
    if (const Json* a = o.get_array("transitions")) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        s.transitions.emplace_back();
        transition((*a)[i], json::child_pointer(o.pointer("transitions"), i), s.transitions.back());
      }
    }
    o.finish();
  }

  // "clip" or "blendTree" on the object `o` (a state, a blend-tree child, a synced motion).
  void motion(ObjectReader& o, Motion& m, int depth) {
    const bool has_clip = o.has("clip");
    const bool has_tree = o.has("blendTree");
    if (has_clip && has_tree) {
      o.error(o.pointer(), "a motion is a \"clip\" or a \"blendTree\", not both");
      o.get("clip");
      o.get("blendTree");
      return;
    }
    if (has_clip) {
      o.read_string("clip", m.clip);
      if (m.clip.empty() && o.get("clip")->is_string()) {
        o.error(o.pointer("clip"), "empty clip name (omit \"clip\" for a state without motion)");
      }
    }
    if (const Json* t = o.get("blendTree")) {
      auto tree = std::make_shared<BlendTree>();
      blend_tree(*t, o.pointer("blendTree"), *tree, depth);
      m.tree = std::move(tree);
    }
  }

  void blend_tree(const Json& j, const std::string& ptr, BlendTree& t, int depth) {
    if (depth > kMaxNesting) {
      diag_.error(file_, ptr, "blend trees nested deeper than " + std::to_string(kMaxNesting));
      return;
    }
    ObjectReader o(j, ptr, file_, diag_);
    if (!o.valid()) return;
    o.read_string("name", t.name);
    o.read_enum("type", t.type, kBlendTreeTypes, true);
    o.read_string("parameter", t.parameter);
    o.read_string("parameterY", t.parameter_y);
    o.read_bool("normalizedBlendValues", t.normalized_blend_values);
    if (const Json* a = o.get_array("children", true)) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        const std::string at = json::child_pointer(o.pointer("children"), i);
        ObjectReader co((*a)[i], at, file_, diag_);
        if (!co.valid()) continue;
        ChildMotion c;
        motion(co, c.motion, depth + 1);
        co.read_float("threshold", c.threshold);
        if (const Json* p = co.get("position")) {
          if (!p->is_array() || p->size() != 2) {
            co.error(co.pointer("position"), "expected [x, y], got " + p->dump());
          } else {
            json::as_float((*p)[0], json::child_pointer(co.pointer("position"), 0), file_, diag_, c.position_x);
            json::as_float((*p)[1], json::child_pointer(co.pointer("position"), 1), file_, diag_, c.position_y);
          }
        }
        co.read_float("timeScale", c.time_scale);
        co.read_float("cycleOffset", c.cycle_offset);
        co.read_string("directParameter", c.direct_parameter);
        co.finish();
        t.children.push_back(std::move(c));
      }
    }
    o.finish();
  }

  void conditions(ObjectReader& o, std::vector<Condition>& out) {
    const Json* a = o.get_array("conditions");
    if (!a) return;
    for (std::size_t i = 0; i < a->size(); ++i) {
      ObjectReader co((*a)[i], json::child_pointer(o.pointer("conditions"), i), file_, diag_);
      if (!co.valid()) continue;
      Condition c;
      co.read_string("parameter", c.parameter, true);
      co.read_enum("mode", c.mode, kConditionModes, true);
      co.read_float("threshold", c.threshold);
      co.finish();
      out.push_back(std::move(c));
    }
  }

  void target(ObjectReader& o, TransitionTarget& t) {
    int count = 0;
    if (o.has("destinationState")) {
      ++count;
      t.kind = TransitionTarget::Kind::kState;
      o.read_string("destinationState", t.path);
    }
    if (o.has("destinationStateMachine")) {
      ++count;
      t.kind = TransitionTarget::Kind::kStateMachine;
      o.read_string("destinationStateMachine", t.path);
    }
    bool is_exit = false;
    if (o.read_bool("isExit", is_exit) && is_exit) {
      ++count;
      t.kind = TransitionTarget::Kind::kExit;
      t.path.clear();
    }
    if (count != 1 && o.valid()) {
      o.error(o.pointer(), count == 0 ? "no destination: give \"destinationState\", \"destinationStateMachine\" "
                                        "or \"isExit\": true"
                                      : "more than one destination: give only one of \"destinationState\", "
                                        "\"destinationStateMachine\", \"isExit\"");
    }
  }

  void transition(const Json& j, const std::string& ptr, StateTransition& t) {
    ObjectReader o(j, ptr, file_, diag_);
    if (!o.valid()) return;
    o.read_string("name", t.name);
    target(o, t.target);
    conditions(o, t.conditions);
    o.read_bool("hasExitTime", t.has_exit_time);
    o.read_float("exitTime", t.exit_time);
    o.read_bool("hasFixedDuration", t.has_fixed_duration);
    o.read_float("duration", t.duration);
    o.read_float("offset", t.offset);
    o.read_enum("interruptionSource", t.interruption_source, kInterruptionSources);
    o.read_bool("orderedInterruption", t.ordered_interruption);
    o.read_bool("canTransitionToSelf", t.can_transition_to_self);
    o.read_bool("mute", t.mute);
    o.read_bool("solo", t.solo);
    o.finish();
  }

  void routing(const Json& j, const std::string& ptr, RoutingTransition& t) {
    ObjectReader o(j, ptr, file_, diag_);
    if (!o.valid()) return;
    target(o, t.target);
    conditions(o, t.conditions);
    o.read_bool("mute", t.mute);
    o.read_bool("solo", t.solo);
    o.finish();
  }

  const std::string& file_;
  Diagnostics& diag_;
};

// ---- writing -------------------------------------------------------------------------------

Json write_tree(const BlendTree& t);

void write_motion(const Motion& m, Json& o) {
  if (!m.clip.empty()) o["clip"] = m.clip;
  else if (m.tree) o["blendTree"] = write_tree(*m.tree);
}

Json write_tree(const BlendTree& t) {
  Json o = Json::object();
  if (!t.name.empty()) o["name"] = t.name;
  o["type"] = enum_name(kBlendTreeTypes, t.type);
  if (!t.parameter.empty()) o["parameter"] = t.parameter;
  if (!t.parameter_y.empty()) o["parameterY"] = t.parameter_y;
  if (t.normalized_blend_values) o["normalizedBlendValues"] = true;
  Json children = Json::array();
  for (const ChildMotion& c : t.children) {
    Json co = Json::object();
    write_motion(c.motion, co);
    if (c.threshold != 0.0f) co["threshold"] = json::float_value(c.threshold);
    if (c.position_x != 0.0f || c.position_y != 0.0f) {
      co["position"] = Json::array({json::float_value(c.position_x), json::float_value(c.position_y)});
    }
    if (c.time_scale != 1.0f) co["timeScale"] = json::float_value(c.time_scale);
    if (c.cycle_offset != 0.0f) co["cycleOffset"] = json::float_value(c.cycle_offset);
    if (!c.direct_parameter.empty()) co["directParameter"] = c.direct_parameter;
    children.push_back(std::move(co));
  }
  o["children"] = std::move(children);
  return o;
}

void write_target(const TransitionTarget& t, Json& o) {
  switch (t.kind) {
    case TransitionTarget::Kind::kState: o["destinationState"] = t.path; break;
    case TransitionTarget::Kind::kStateMachine: o["destinationStateMachine"] = t.path; break;
    case TransitionTarget::Kind::kExit: o["isExit"] = true; break;
  }
}

void write_conditions(const std::vector<Condition>& conditions, Json& o) {
  if (conditions.empty()) return;
  Json a = Json::array();
  for (const Condition& c : conditions) {
    Json co = Json::object();
    co["parameter"] = c.parameter;
    co["mode"] = enum_name(kConditionModes, c.mode);
    if (c.threshold != 0.0f) co["threshold"] = json::float_value(c.threshold);
    a.push_back(std::move(co));
  }
  o["conditions"] = std::move(a);
}

Json write_transition(const StateTransition& t) {
  const StateTransition d;
  Json o = Json::object();
  if (!t.name.empty()) o["name"] = t.name;
  write_target(t.target, o);
  write_conditions(t.conditions, o);
  if (t.has_exit_time != d.has_exit_time) o["hasExitTime"] = t.has_exit_time;
  if (t.exit_time != d.exit_time) o["exitTime"] = json::float_value(t.exit_time);
  if (t.has_fixed_duration != d.has_fixed_duration) o["hasFixedDuration"] = t.has_fixed_duration;
  if (t.duration != d.duration) o["duration"] = json::float_value(t.duration);
  if (t.offset != d.offset) o["offset"] = json::float_value(t.offset);
  if (t.interruption_source != d.interruption_source) {
    o["interruptionSource"] = enum_name(kInterruptionSources, t.interruption_source);
  }
  if (t.ordered_interruption != d.ordered_interruption) o["orderedInterruption"] = t.ordered_interruption;
  if (t.can_transition_to_self != d.can_transition_to_self) o["canTransitionToSelf"] = t.can_transition_to_self;
  if (t.mute) o["mute"] = true;
  if (t.solo) o["solo"] = true;
  return o;
}

Json write_routing(const RoutingTransition& t) {
  Json o = Json::object();
  write_target(t.target, o);
  write_conditions(t.conditions, o);
  if (t.mute) o["mute"] = true;
  if (t.solo) o["solo"] = true;
  return o;
}

Json write_state(const State& s) {
  const State d;
  Json o = Json::object();
  o["name"] = s.name;
  write_motion(s.motion, o);
  if (s.speed != d.speed) o["speed"] = json::float_value(s.speed);
  if (!s.speed_parameter.empty()) o["speedParameter"] = s.speed_parameter;
  if (s.cycle_offset != d.cycle_offset) o["cycleOffset"] = json::float_value(s.cycle_offset);
  if (!s.cycle_offset_parameter.empty()) o["cycleOffsetParameter"] = s.cycle_offset_parameter;
  if (!s.time_parameter.empty()) o["timeParameter"] = s.time_parameter;
  if (s.write_defaults != d.write_defaults) o["writeDefaults"] = s.write_defaults;
  if (!s.tag.empty()) o["tag"] = s.tag;
  if (!s.transitions.empty()) {
    Json a = Json::array();
    for (const auto& t : s.transitions) a.push_back(write_transition(t));
    o["transitions"] = std::move(a);
  }
  return o;
}

Json write_machine(const StateMachine& m, const std::vector<RoutingTransition>* exit_routing) {
  Json o = Json::object();
  if (!m.name.empty()) o["name"] = m.name;
  // Always written: the reader's default (the first state) would differ for an empty one.
  o["defaultState"] = m.default_state;
  if (!m.states.empty()) {
    Json a = Json::array();
    for (const auto& s : m.states) a.push_back(write_state(s));
    o["states"] = std::move(a);
  }
  if (!m.machines.empty()) {
    Json a = Json::array();
    for (std::size_t i = 0; i < m.machines.size(); ++i) {
      a.push_back(write_machine(m.machines[i], i < m.exit_routing.size() ? &m.exit_routing[i] : nullptr));
    }
    o["stateMachines"] = std::move(a);
  }
  if (!m.any_state_transitions.empty()) {
    Json a = Json::array();
    for (const auto& t : m.any_state_transitions) a.push_back(write_transition(t));
    o["anyStateTransitions"] = std::move(a);
  }
  if (!m.entry_transitions.empty()) {
    Json a = Json::array();
    for (const auto& t : m.entry_transitions) a.push_back(write_routing(t));
    o["entryTransitions"] = std::move(a);
  }
  if (exit_routing && !exit_routing->empty()) {
    Json a = Json::array();
    for (const auto& t : *exit_routing) a.push_back(write_routing(t));
    o["exitTransitions"] = std::move(a);
  }
  return o;
}

}  // namespace

bool parse_controller_json(const std::string& text, const std::string& file, Controller& out, Diagnostics& diag) {
  Json j;
  if (!json::parse(text, file, j, diag)) return false;
  Diagnostics local;
  Controller c;
  Parser(file, local).controller(j, c);
  diag.append(local);
  if (!local.ok()) return false;
  out = std::move(c);
  return true;
}

bool load_controller_json(const std::string& path, Controller& out, Diagnostics& diag) {
  std::string text;
  if (!json::read_file(path, text, diag)) return false;
  return parse_controller_json(text, path, out, diag);
}

std::string controller_to_json(const Controller& c) {
  Json o = Json::object();
  if (!c.name.empty()) o["name"] = c.name;
  Json params = Json::array();
  for (const Parameter& p : c.parameters) {
    Json po = Json::object();
    po["name"] = p.name;
    po["type"] = enum_name(kParameterTypes, p.type);
    switch (p.type) {
      case ParameterType::kFloat:
        if (p.default_float != 0.0f) po["default"] = json::float_value(p.default_float);
        break;
      case ParameterType::kInt:
        if (p.default_int != 0) po["default"] = p.default_int;
        break;
      case ParameterType::kBool:
      case ParameterType::kTrigger:
        if (p.default_bool) po["default"] = true;
        break;
    }
    params.push_back(std::move(po));
  }
  o["parameters"] = std::move(params);
  Json layers = Json::array();
  for (const Layer& l : c.layers) {
    const Layer d;
    Json lo = Json::object();
    lo["name"] = l.name;
    if (l.default_weight != d.default_weight) lo["defaultWeight"] = json::float_value(l.default_weight);
    if (l.blending != d.blending) lo["blending"] = enum_name(kBlendings, l.blending);
    if (l.mask) {
      Json mo = Json::object();
      if (!l.mask->name.empty()) mo["name"] = l.mask->name;
      if (l.mask->default_weight != 0.0f) mo["defaultWeight"] = json::float_value(l.mask->default_weight);
      Json joints = Json::array();
      for (const auto& e : l.mask->joints) {
        if (e.weight == 1.0f) {
          joints.push_back(e.joint);
        } else {
          joints.push_back(Json{{"joint", e.joint}, {"weight", json::float_value(e.weight)}});
        }
      }
      mo["joints"] = std::move(joints);
      lo["mask"] = std::move(mo);
    }
    if (l.synced_layer_index >= 0) {
      lo["syncedLayerIndex"] = l.synced_layer_index;
      if (l.synced_affects_timing) lo["syncedLayerAffectsTiming"] = true;
      Json motions = Json::array();
      for (const auto& mov : l.synced_motions) {
        Json mo = Json::object();
        mo["state"] = mov.state_path;
        write_motion(mov.motion, mo);
        motions.push_back(std::move(mo));
      }
      if (!motions.empty()) lo["syncedMotions"] = std::move(motions);
    } else {
      // Kept even though meaningless off a synced layer, so that validation sees them.
      if (l.synced_affects_timing) lo["syncedLayerAffectsTiming"] = true;
      if (!l.synced_motions.empty()) {
        Json motions = Json::array();
        for (const auto& mov : l.synced_motions) {
          Json mo = Json::object();
          mo["state"] = mov.state_path;
          write_motion(mov.motion, mo);
          motions.push_back(std::move(mo));
        }
        lo["syncedMotions"] = std::move(motions);
      }
      lo["stateMachine"] = write_machine(l.state_machine, nullptr);
    }
    layers.push_back(std::move(lo));
  }
  o["layers"] = std::move(layers);
  if (c.options.any_state_ignores_interruption_source) {
    o["options"] = Json{{"anyStateIgnoresInterruptionSource", true}};
  }
  return o.dump(2) + "\n";
}

}  // namespace posecast
