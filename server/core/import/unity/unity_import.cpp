#include "core/import/unity/unity_import.h"

#include <algorithm>
#include <filesystem>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include "core/import/unity/unity_clip.h"
#include "core/import/unity/unity_fields.h"
#include "core/import/unity/unity_yaml.h"

namespace posecast {

namespace fs = std::filesystem;
using unity::AssetDatabase;
using unity::describe;
using unity::FieldReader;
using unity::File;
using unity::Object;
using unity::Ref;

namespace {

enum ClassId : int {
  kAnimationClip = 74,
  kAnimatorController = 91,
  kMonoBehaviour = 114,
  kBlendTree = 206,
  kAvatarMask = 319,
  kAvatarMaskLegacy = 1011,
  kStateTransition = 1101,
  kState = 1102,
  kStateMachine = 1107,
  kRoutingTransition = 1109,
};

std::string class_name(int id) {
  switch (id) {
    case kAnimationClip: return "AnimationClip (74)";
    case kAnimatorController: return "AnimatorController (91)";
    case kMonoBehaviour: return "MonoBehaviour (114)";
    case kBlendTree: return "BlendTree (206)";
    case kAvatarMask: return "AvatarMask (319)";
    case kAvatarMaskLegacy: return "AvatarMask (1011)";
    case kStateTransition: return "AnimatorStateTransition (1101)";
    case kState: return "AnimatorState (1102)";
    case kStateMachine: return "AnimatorStateMachine (1107)";
    case kRoutingTransition: return "AnimatorTransition (1109)";
    default: return "class " + std::to_string(id);
  }
}

std::string join(const std::string& a, const std::string& b) { return a.empty() ? b : a + "/" + b; }

// A resolved reference.
struct Target {
  enum class Kind { kNull, kObject, kModelSubAsset, kMissingGuid, kError } kind = Kind::kNull;
  const File* file = nullptr;
  const Object* object = nullptr;
  std::string guid;
  std::int64_t file_id = 0;
  int type = 0;            // the reference's type (2 native asset, 3 imported-model sub-asset)
  std::string asset_path;  // for kModelSubAsset
};

// Per layer: where every state / machine object sits (path from the layer's root machine).
struct LayerIndex {
  std::unordered_map<const Object*, std::string> state_path;
  std::unordered_map<const Object*, std::string> machine_path;
};

class Importer {
 public:
  Importer(AssetDatabase& db, const UnityImportOptions& options, Diagnostics& diag)
      : db_(db), options_(options), diag_(diag) {}

  bool run(const std::string& controller_path, UnityImport& out);

 private:
  Target resolve(const File& from, FieldReader& r, const std::string& field, const Ref& ref);
  bool expect_class(FieldReader& r, const std::string& field, const Target& t, std::initializer_list<int> classes);

  bool read_layer(const File& f, const YAML::Node& layer, std::size_t index, FieldReader& r, Layer& out,
                  LayerIndex& idx);
  bool index_machine(const File& f, const Object& m, const std::string& path, LayerIndex& idx,
                     std::unordered_set<const Object*>& seen);
  bool read_machine(const File& f, const Object& m, const std::string& path, bool root, const LayerIndex& idx,
                    const std::string& layer_name, StateMachine& out);
  bool read_state(const File& f, const Object& s, const std::string& path, const LayerIndex& idx, State& out);
  bool read_conditions(FieldReader& r, const YAML::Node& body, std::vector<Condition>& out);
  bool read_target(const File& f, FieldReader& r, const YAML::Node& body, const LayerIndex& idx,
                   TransitionTarget& out);
  bool read_state_transition(const File& f, const Target& t, const LayerIndex& idx, StateTransition& out);
  bool read_routing_transition(const File& f, const Target& t, const LayerIndex& idx, RoutingTransition& out);
  bool read_motion(const File& f, FieldReader& r, const std::string& field, const Ref& ref, const std::string& user,
                   Motion& out, int depth);
  bool read_tree(const Target& t, const std::string& user, std::shared_ptr<BlendTree>& out, int depth);
  bool read_clip_object(const Target& t, std::string& name);
  bool read_mask(const Target& t, AvatarMask& out);
  std::string unresolved_name(const Target& t, const std::string& user, const std::string& reason);
  std::string unique_clip_name(const std::string& wanted);
  void visit(const Object* o) {
    visited_.insert(o);
    current_ = describe(*o);
  }

 public:
  const std::string& current_object() const { return current_; }

 private:

  AssetDatabase& db_;
  const UnityImportOptions& options_;
  Diagnostics& diag_;
  UnityImport result_;
  std::set<std::string> clip_names_;                            // every clip name handed out
  std::unordered_map<const Object*, std::string> clip_of_;      // AnimationClip object -> name
  std::unordered_map<std::string, std::size_t> unresolved_of_;  // guid:fileID -> index
  std::unordered_set<const Object*> visited_;
  std::unordered_set<const Object*> tree_stack_;
  std::string current_;  // the object being read, for errors thrown by yaml-cpp
};

Target Importer::resolve(const File& from, FieldReader& r, const std::string& field, const Ref& ref) {
  Target t;
  if (ref.is_null()) return t;
  t.file_id = ref.file_id;
  t.guid = ref.guid;
  t.type = ref.type;
  if (ref.guid.empty()) {
    const Object* o = from.find(ref.file_id);
    if (!o) {
      r.error(field, "dangling reference {fileID: " + std::to_string(ref.file_id) + "}: no such object in the file");
      t.kind = Target::Kind::kError;
      return t;
    }
    t.kind = Target::Kind::kObject;
    t.file = &from;
    t.object = o;
    return t;
  }
  const std::string path = db_.path_for_guid(ref.guid);
  if (path.empty()) {
    t.kind = Target::Kind::kMissingGuid;
    return t;
  }
  if (ref.type == 3) {
    t.kind = Target::Kind::kModelSubAsset;
    t.asset_path = path;
    return t;
  }
  const File* f = db_.load(path, diag_);
  if (!f) {
    r.error(field, "referenced asset " + path + " (guid " + ref.guid + ") cannot be read");
    t.kind = Target::Kind::kError;
    return t;
  }
  if (std::find(result_.files.begin(), result_.files.end(), path) == result_.files.end()) result_.files.push_back(path);
  const Object* o = f->find(ref.file_id);
  if (!o) {
    r.error(field, "dangling reference: no object &" + std::to_string(ref.file_id) + " in " + path + " (guid " +
                       ref.guid + ")");
    t.kind = Target::Kind::kError;
    return t;
  }
  t.kind = Target::Kind::kObject;
  t.file = f;
  t.object = o;
  return t;
}

bool Importer::expect_class(FieldReader& r, const std::string& field, const Target& t,
                            std::initializer_list<int> classes) {
  if (t.kind != Target::Kind::kObject) return false;
  for (int c : classes)
    if (t.object->class_id == c) {
      if (t.object->stripped) {
        r.error(field, "refers to a stripped object " + describe(*t.object) + " (no data in this file)");
        return false;
      }
      if (!t.object->body.IsMap()) {
        r.error(field, "refers to an empty object " + describe(*t.object));
        return false;
      }
      return true;
    }
  std::string want;
  for (int c : classes) want += (want.empty() ? "" : " or ") + class_name(c);
  r.error(field, "refers to " + describe(*t.object) + " in " + t.file->path + "; expected " + want);
  return false;
}

std::string Importer::unique_clip_name(const std::string& wanted) {
  std::string name = wanted.empty() ? std::string("clip") : wanted;
  for (int n = 2; clip_names_.count(name); ++n) name = wanted + "~" + std::to_string(n);
  clip_names_.insert(name);
  return name;
}

std::string Importer::unresolved_name(const Target& t, const std::string& user, const std::string& reason) {
  const std::string key = t.guid + ":" + std::to_string(t.file_id);
  if (auto it = unresolved_of_.find(key); it != unresolved_of_.end()) {
    result_.unresolved[it->second].used_by.push_back(user);
    return result_.unresolved[it->second].name;
  }
  UnityUnresolvedClip u;
  u.guid = t.guid;
  u.file_id = t.file_id;
  u.source = t.asset_path;
  u.reason = reason;
  u.missing_asset = t.kind == Target::Kind::kMissingGuid;
  u.used_by.push_back(user);
  std::string wanted;
  if (!t.asset_path.empty()) {
    const auto names = unity::model_clip_names(db_.meta_text(t.asset_path));
    if (auto it = names.find(t.file_id); it != names.end()) wanted = it->second;
  }
  if (wanted.empty()) {
    // The referencing state's name; blend-tree children keep their index path ("Walk[0]").
    const auto slash = user.rfind('/', user.find('['));
    wanted = slash == std::string::npos ? user : user.substr(slash + 1);
  }
  u.name = unique_clip_name(wanted);
  unresolved_of_.emplace(key, result_.unresolved.size());
  result_.unresolved.push_back(u);
  return u.name;
}

bool Importer::read_clip_object(const Target& t, std::string& name) {
  if (auto it = clip_of_.find(t.object); it != clip_of_.end()) {
    name = it->second;
    return true;
  }
  visit(t.object);
  unity::ClipReadResult res;
  if (!unity::read_clip(*t.object, t.file->path, options_, res, diag_)) return false;
  name = unique_clip_name(res.clip.name);
  if (name != res.clip.name)
    result_.ignored.push_back("clip '" + res.clip.name + "' in " + t.file->path + ": renamed '" + name +
                              "' (another clip has that name)");
  res.clip.name = name;
  clip_of_.emplace(t.object, name);
  if (options_.progress) options_.progress("clip " + name + " (" + t.file->path + ")");
  for (auto& s : res.ignored) result_.ignored.push_back(std::move(s));
  result_.track_paths[name] = res.track_paths;
  const std::size_t index = result_.clips.size();
  result_.clips.push_back(std::move(res.clip));
  if (res.has_additive_reference) {
    FieldReader r(diag_, t.file->path, describe(*t.object));
    const std::string field = "m_AnimationClipSettings.m_AdditiveReferencePoseClip";
    const Target rt = resolve(*t.file, r, field, res.additive_reference);
    std::string ref_name;
    switch (rt.kind) {
      case Target::Kind::kNull: ref_name = name; break;
      case Target::Kind::kObject:
        if (!expect_class(r, field, rt, {kAnimationClip}) || !read_clip_object(rt, ref_name)) return false;
        break;
      case Target::Kind::kModelSubAsset:
        ref_name = unresolved_name(rt, name + " (additive reference)", "clip inside an imported model (FBX)");
        break;
      case Target::Kind::kMissingGuid:
        ref_name = unresolved_name(rt, name + " (additive reference)", "guid not found in the Assets folder");
        break;
      case Target::Kind::kError: return false;
    }
    result_.clips[index].additive_reference_clip = ref_name;
  }
  return true;
}

bool Importer::read_motion(const File& f, FieldReader& r, const std::string& field, const Ref& ref,
                           const std::string& user, Motion& out, int depth) {
  out = Motion{};
  const Target t = resolve(f, r, field, ref);
  switch (t.kind) {
    case Target::Kind::kNull: return true;
    case Target::Kind::kError: return false;
    case Target::Kind::kModelSubAsset:
      out.clip = unresolved_name(t, user, "clip inside an imported model (FBX); its data is not YAML");
      return true;
    case Target::Kind::kMissingGuid:
      if (t.type == 3) {
        out.clip = unresolved_name(t, user, "clip inside an imported model (FBX) whose .meta is not in the Assets folder");
        return true;
      }
      if (t.file_id / 100000 == kAnimationClip) {
        out.clip = unresolved_name(t, user, "guid not found in the Assets folder (.anim missing)");
        return true;
      }
      r.error(field, "guid " + t.guid + " not found in the Assets folder (referenced object &" +
                         std::to_string(t.file_id) + ")");
      return false;
    case Target::Kind::kObject: break;
  }
  if (!expect_class(r, field, t, {kAnimationClip, kBlendTree})) return false;
  if (t.object->class_id == kAnimationClip) return read_clip_object(t, out.clip);
  return read_tree(t, user, out.tree, depth + 1);
}

bool Importer::read_tree(const Target& t, const std::string& user, std::shared_ptr<BlendTree>& out, int depth) {
  const Object& o = *t.object;
  FieldReader r(diag_, t.file->path, describe(o));
  if (tree_stack_.count(&o) || depth > 64) {
    r.error("", "blend tree contains itself");
    return false;
  }
  tree_stack_.insert(&o);
  visit(&o);
  const YAML::Node& b = o.body;
  auto tree = std::make_shared<BlendTree>();
  tree->name = r.string(b, "m_Name", "m_Name");
  const int type = r.i32(b, "m_BlendType", 0, "m_BlendType");
  if (type < 0 || type > 4) r.error("m_BlendType", "unknown blend type " + std::to_string(type) + " (0..4)");
  tree->type = static_cast<BlendTreeType>(std::clamp(type, 0, 4));
  // B7: fields a type does not use hold stale values; keep only the used ones.
  if (tree->type != BlendTreeType::kDirect) tree->parameter = r.string(b, "m_BlendParameter", "m_BlendParameter");
  if (tree->type != BlendTreeType::kDirect && tree->type != BlendTreeType::kSimple1D)
    tree->parameter_y = r.string(b, "m_BlendParameterY", "m_BlendParameterY");
  tree->normalized_blend_values = r.flag(b, "m_NormalizedBlendValues", false, "m_NormalizedBlendValues");
  const auto childs = r.list(b, "m_Childs", "m_Childs");
  for (std::size_t i = 0; i < childs.size(); ++i) {
    const std::string field = "m_Childs[" + std::to_string(i) + "]";
    const YAML::Node& c = childs[i];
    ChildMotion cm;
    const Ref mref = r.ref(c, "m_Motion", field + ".m_Motion");
    if (!read_motion(*t.file, r, field + ".m_Motion", mref, user + "[" + std::to_string(i) + "]", cm.motion, depth)) {
      r.ok = false;
      continue;
    }
    cm.threshold = r.f32(c, "m_Threshold", 0.0f, field + ".m_Threshold");
    if (YAML::Node p = c["m_Position"]; p && p.IsMap()) {
      cm.position_x = r.f32(p, "x", 0.0f, field + ".m_Position.x");
      cm.position_y = r.f32(p, "y", 0.0f, field + ".m_Position.y");
    }
    cm.time_scale = r.f32(c, "m_TimeScale", 1.0f, field + ".m_TimeScale");
    cm.cycle_offset = r.f32(c, "m_CycleOffset", 0.0f, field + ".m_CycleOffset");
    if (tree->type == BlendTreeType::kDirect)
      cm.direct_parameter = r.string(c, "m_DirectBlendParameter", field + ".m_DirectBlendParameter");
    if (r.flag(c, "m_Mirror", false, field + ".m_Mirror"))
      result_.ignored.push_back(user + "[" + std::to_string(i) + "] m_Mirror: mirroring applies to humanoid motions only (S9)");
    tree->children.push_back(std::move(cm));
  }
  tree_stack_.erase(&o);
  if (!r.ok) return false;
  if (tree->children.empty()) {
    result_.ignored.push_back(user + ": empty blend tree '" + tree->name + "' behaves as no motion (16.6)");
    out = nullptr;
    return true;
  }
  out = std::move(tree);
  return true;
}

bool Importer::read_conditions(FieldReader& r, const YAML::Node& body, std::vector<Condition>& out) {
  const auto list = r.list(body, "m_Conditions", "m_Conditions");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string field = "m_Conditions[" + std::to_string(i) + "]";
    Condition c;
    const int mode = r.i32(list[i], "m_ConditionMode", 1, field + ".m_ConditionMode");
    switch (mode) {
      case 1: c.mode = ConditionMode::kIf; break;
      case 2: c.mode = ConditionMode::kIfNot; break;
      case 3: c.mode = ConditionMode::kGreater; break;
      case 4: c.mode = ConditionMode::kLess; break;
      case 6: c.mode = ConditionMode::kEquals; break;
      case 7: c.mode = ConditionMode::kNotEqual; break;
      case 5:
        r.error(field + ".m_ConditionMode", "condition mode 5 (exit time stored as a condition) is the legacy Unity 4 "
                                            "format; re-save the controller in Unity 5 or later");
        continue;
      default: r.error(field + ".m_ConditionMode", "unknown condition mode " + std::to_string(mode)); continue;
    }
    c.parameter = r.string(list[i], "m_ConditionEvent", field + ".m_ConditionEvent");
    c.threshold = r.f32(list[i], "m_EventTreshold", 0.0f, field + ".m_EventTreshold");
    if (c.parameter.empty()) r.error(field + ".m_ConditionEvent", "condition without a parameter");
    out.push_back(c);
  }
  return r.ok;
}

bool Importer::read_target(const File& f, FieldReader& r, const YAML::Node& body, const LayerIndex& idx,
                           TransitionTarget& out) {
  if (r.flag(body, "m_IsExit", false, "m_IsExit")) {
    out.kind = TransitionTarget::Kind::kExit;
    out.path.clear();
    return true;
  }
  const Ref ds = r.ref(body, "m_DstState", "m_DstState");
  const Ref dm = r.ref(body, "m_DstStateMachine", "m_DstStateMachine");
  if (!ds.is_null()) {
    const Target t = resolve(f, r, "m_DstState", ds);
    if (t.kind == Target::Kind::kMissingGuid) r.error("m_DstState", "guid " + t.guid + " not found");
    if (!expect_class(r, "m_DstState", t, {kState})) return false;
    auto it = idx.state_path.find(t.object);
    if (it == idx.state_path.end()) {
      r.error("m_DstState", "destination " + describe(*t.object) + " is not a state of this layer");
      return false;
    }
    out.kind = TransitionTarget::Kind::kState;
    out.path = it->second;
    return true;
  }
  if (!dm.is_null()) {
    const Target t = resolve(f, r, "m_DstStateMachine", dm);
    if (t.kind == Target::Kind::kMissingGuid) r.error("m_DstStateMachine", "guid " + t.guid + " not found");
    if (!expect_class(r, "m_DstStateMachine", t, {kStateMachine})) return false;
    auto it = idx.machine_path.find(t.object);
    if (it == idx.machine_path.end()) {
      r.error("m_DstStateMachine", "destination " + describe(*t.object) + " is not a state machine of this layer");
      return false;
    }
    out.kind = TransitionTarget::Kind::kStateMachine;
    out.path = it->second;
    return true;
  }
  r.error("", "transition has no destination (m_DstState, m_DstStateMachine and m_IsExit are all empty)");
  return false;
}

bool Importer::read_state_transition(const File& f, const Target& t, const LayerIndex& idx, StateTransition& out) {
  const Object& o = *t.object;
  visit(&o);
  FieldReader r(diag_, t.file->path, describe(o));
  const YAML::Node& b = o.body;
  StateTransition tr;
  tr.name = r.string(b, "m_Name", "m_Name");
  read_conditions(r, b, tr.conditions);
  read_target(f, r, b, idx, tr.target);
  tr.solo = r.flag(b, "m_Solo", false, "m_Solo");
  tr.mute = r.flag(b, "m_Mute", false, "m_Mute");
  tr.duration = r.f32(b, "m_TransitionDuration", 0.0f, "m_TransitionDuration");
  tr.has_fixed_duration = r.flag(b, "m_HasFixedDuration", false, "m_HasFixedDuration");
  tr.offset = r.f32(b, "m_TransitionOffset", 0.0f, "m_TransitionOffset");
  tr.exit_time = r.f32(b, "m_ExitTime", 0.0f, "m_ExitTime");
  tr.has_exit_time = r.flag(b, "m_HasExitTime", false, "m_HasExitTime");
  const int src = r.i32(b, "m_InterruptionSource", 0, "m_InterruptionSource");
  if (src < 0 || src > 4) r.error("m_InterruptionSource", "unknown interruption source " + std::to_string(src) + " (0..4)");
  tr.interruption_source = static_cast<InterruptionSource>(std::clamp(src, 0, 4));
  tr.ordered_interruption = r.flag(b, "m_OrderedInterruption", true, "m_OrderedInterruption");
  tr.can_transition_to_self = r.flag(b, "m_CanTransitionToSelf", true, "m_CanTransitionToSelf");
  if (!r.ok) return false;
  out = std::move(tr);
  return true;
}

bool Importer::read_routing_transition(const File& f, const Target& t, const LayerIndex& idx, RoutingTransition& out) {
  const Object& o = *t.object;
  visit(&o);
  FieldReader r(diag_, t.file->path, describe(o));
  const YAML::Node& b = o.body;
  RoutingTransition tr;
  read_conditions(r, b, tr.conditions);
  read_target(f, r, b, idx, tr.target);
  tr.solo = r.flag(b, "m_Solo", false, "m_Solo");
  tr.mute = r.flag(b, "m_Mute", false, "m_Mute");
  if (!r.ok) return false;
  out = std::move(tr);
  return true;
}

bool Importer::index_machine(const File& f, const Object& m, const std::string& path, LayerIndex& idx,
                             std::unordered_set<const Object*>& seen) {
  FieldReader r(diag_, f.path, describe(m));
  if (!seen.insert(&m).second) {
    r.error("", "state machine is referenced twice (cycle or shared sub-machine)");
    return false;
  }
  idx.machine_path.emplace(&m, path);
  std::set<std::string> state_names, machine_names;
  const auto states = r.list(m.body, "m_ChildStates", "m_ChildStates");
  for (std::size_t i = 0; i < states.size(); ++i) {
    const std::string field = "m_ChildStates[" + std::to_string(i) + "].m_State";
    const Target t = resolve(f, r, field, r.ref(states[i], "m_State", field));
    if (t.kind == Target::Kind::kNull) {
      r.error(field, "null state");
      continue;
    }
    if (!expect_class(r, field, t, {kState})) continue;
    FieldReader sr(diag_, t.file->path, describe(*t.object));
    const std::string name = sr.string(t.object->body, "m_Name", "m_Name");
    if (name.empty() || name.find('/') != std::string::npos) {
      sr.error("m_Name", "state names must be non-empty and must not contain '/'");
      r.ok = false;
      continue;
    }
    if (!state_names.insert(name).second) {
      r.error(field, "two states named '" + name + "' in this state machine");
      continue;
    }
    if (!idx.state_path.emplace(t.object, join(path, name)).second) {
      r.error(field, describe(*t.object) + " is a child of two state machines");
      continue;
    }
  }
  const auto machines = r.list(m.body, "m_ChildStateMachines", "m_ChildStateMachines");
  for (std::size_t i = 0; i < machines.size(); ++i) {
    const std::string field = "m_ChildStateMachines[" + std::to_string(i) + "].m_StateMachine";
    const Target t = resolve(f, r, field, r.ref(machines[i], "m_StateMachine", field));
    if (t.kind == Target::Kind::kNull) {
      r.error(field, "null state machine");
      continue;
    }
    if (!expect_class(r, field, t, {kStateMachine})) continue;
    FieldReader mr(diag_, t.file->path, describe(*t.object));
    const std::string name = mr.string(t.object->body, "m_Name", "m_Name");
    if (name.empty() || name.find('/') != std::string::npos) {
      mr.error("m_Name", "state machine names must be non-empty and must not contain '/'");
      r.ok = false;
      continue;
    }
    if (!machine_names.insert(name).second) {
      r.error(field, "two state machines named '" + name + "' in this state machine");
      continue;
    }
    if (!index_machine(*t.file, *t.object, join(path, name), idx, seen)) r.ok = false;
  }
  return r.ok;
}

bool Importer::read_state(const File& f, const Object& s, const std::string& path, const LayerIndex& idx, State& out) {
  visit(&s);
  FieldReader r(diag_, f.path, describe(s));
  const YAML::Node& b = s.body;
  State st;
  st.name = r.string(b, "m_Name", "m_Name");
  st.speed = r.f32(b, "m_Speed", 1.0f, "m_Speed");
  st.cycle_offset = r.f32(b, "m_CycleOffset", 0.0f, "m_CycleOffset");
  st.write_defaults = r.flag(b, "m_WriteDefaultValues", true, "m_WriteDefaultValues");
  st.tag = r.string(b, "m_Tag", "m_Tag");
  auto param = [&](const char* active, const char* name, std::string& dst) {
    const std::string p = r.string(b, name, name);
    if (r.flag(b, active, false, active)) {
      if (p.empty()) r.error(active, std::string("active but ") + name + " is empty");
      dst = p;
    }
  };
  param("m_SpeedParameterActive", "m_SpeedParameter", st.speed_parameter);
  param("m_CycleOffsetParameterActive", "m_CycleOffsetParameter", st.cycle_offset_parameter);
  param("m_TimeParameterActive", "m_TimeParameter", st.time_parameter);  // older files lack it: inactive
  if (r.flag(b, "m_Mirror", false, "m_Mirror") || r.flag(b, "m_MirrorParameterActive", false, "m_MirrorParameterActive"))
    result_.ignored.push_back("state " + path + " m_Mirror: mirroring applies to humanoid motions only (S9)");
  if (r.flag(b, "m_IKOnFeet", false, "m_IKOnFeet"))
    result_.ignored.push_back("state " + path + " m_IKOnFeet: foot IK is out of scope (L10)");
  if (!r.list(b, "m_StateMachineBehaviours", "m_StateMachineBehaviours").empty())
    result_.ignored.push_back("state " + path + " m_StateMachineBehaviours: StateMachineBehaviour scripts do not run on the server");
  read_motion(f, r, "m_Motion", r.ref(b, "m_Motion", "m_Motion"), path, st.motion, 0);
  const auto trs = r.list(b, "m_Transitions", "m_Transitions");
  for (std::size_t i = 0; i < trs.size(); ++i) {
    const std::string field = "m_Transitions[" + std::to_string(i) + "]";
    const Target t = resolve(f, r, field, r.ref_value(trs[i], field));
    if (t.kind == Target::Kind::kNull) {
      r.error(field, "null transition");
      continue;
    }
    if (!expect_class(r, field, t, {kStateTransition})) continue;
    StateTransition tr;
    if (read_state_transition(*t.file, t, idx, tr)) st.transitions.push_back(std::move(tr));
    else r.ok = false;
  }
  if (!r.ok) return false;
  out = std::move(st);
  return true;
}

bool Importer::read_machine(const File& f, const Object& m, const std::string& path, bool root, const LayerIndex& idx,
                            const std::string& layer_name, StateMachine& out) {
  visit(&m);
  FieldReader r(diag_, f.path, describe(m));
  const YAML::Node& b = m.body;
  StateMachine sm;
  sm.name = r.string(b, "m_Name", "m_Name");
  const std::string shown = layer_name + (path.empty() ? "" : "/" + path);
  std::vector<const Object*> child_states, child_machines;
  for (const auto& c : r.list(b, "m_ChildStates", "m_ChildStates")) {
    Target t = resolve(f, r, "m_ChildStates", r.ref(c, "m_State", "m_ChildStates"));
    child_states.push_back(t.object);
  }
  for (const auto& c : r.list(b, "m_ChildStateMachines", "m_ChildStateMachines")) {
    Target t = resolve(f, r, "m_ChildStateMachines", r.ref(c, "m_StateMachine", "m_ChildStateMachines"));
    child_machines.push_back(t.object);
  }
  if (!r.ok) return false;
  for (const Object* s : child_states) {
    State st;
    if (read_state(f, *s, idx.state_path.at(s), idx, st)) sm.states.push_back(std::move(st));
    else r.ok = false;
  }
  for (const Object* cm : child_machines) {
    StateMachine child;
    if (read_machine(f, *cm, idx.machine_path.at(cm), false, idx, layer_name, child)) sm.machines.push_back(std::move(child));
    else r.ok = false;
  }
  sm.exit_routing.resize(child_machines.size());
  // Any State (T3: honoured on the root only; kept as they are elsewhere, and reported).
  const auto any = r.list(b, "m_AnyStateTransitions", "m_AnyStateTransitions");
  if (!root && !any.empty())
    result_.ignored.push_back("machine " + shown + " m_AnyStateTransitions: Any State transitions of a child machine are ignored (T3)");
  for (std::size_t i = 0; i < any.size(); ++i) {
    const std::string field = "m_AnyStateTransitions[" + std::to_string(i) + "]";
    const Target t = resolve(f, r, field, r.ref_value(any[i], field));
    if (t.kind == Target::Kind::kNull) continue;
    if (!expect_class(r, field, t, {kStateTransition})) continue;
    StateTransition tr;
    if (read_state_transition(*t.file, t, idx, tr)) sm.any_state_transitions.push_back(std::move(tr));
    else r.ok = false;
  }
  const auto entry = r.list(b, "m_EntryTransitions", "m_EntryTransitions");
  for (std::size_t i = 0; i < entry.size(); ++i) {
    const std::string field = "m_EntryTransitions[" + std::to_string(i) + "]";
    const Target t = resolve(f, r, field, r.ref_value(entry[i], field));
    if (t.kind == Target::Kind::kNull) continue;
    if (!expect_class(r, field, t, {kRoutingTransition})) continue;
    RoutingTransition tr;
    if (read_routing_transition(*t.file, t, idx, tr)) sm.entry_transitions.push_back(std::move(tr));
    else r.ok = false;
  }
  // m_StateMachineTransitions: [{first: child machine, second: [1109...]}] (or {} when empty).
  const auto smt = r.list(b, "m_StateMachineTransitions", "m_StateMachineTransitions");
  for (std::size_t i = 0; i < smt.size(); ++i) {
    const std::string field = "m_StateMachineTransitions[" + std::to_string(i) + "]";
    const Target key = resolve(f, r, field + ".first", r.ref(smt[i], "first", field + ".first"));
    if (key.kind != Target::Kind::kObject) {
      if (key.kind == Target::Kind::kNull) r.error(field + ".first", "null state machine");
      continue;
    }
    if (!expect_class(r, field + ".first", key, {kStateMachine})) continue;
    const auto pos = std::find(child_machines.begin(), child_machines.end(), key.object);
    if (pos == child_machines.end()) {
      result_.ignored.push_back("machine " + shown + " " + field + ": routing for " + describe(*key.object) +
                                ", which is not a child of this machine (stale entry)");
      continue;
    }
    auto& routes = sm.exit_routing[static_cast<std::size_t>(pos - child_machines.begin())];
    const auto second = r.list(smt[i], "second", field + ".second");
    for (std::size_t j = 0; j < second.size(); ++j) {
      const std::string f2 = field + ".second[" + std::to_string(j) + "]";
      const Target t = resolve(f, r, f2, r.ref_value(second[j], f2));
      if (t.kind == Target::Kind::kNull) continue;
      if (!expect_class(r, f2, t, {kRoutingTransition})) continue;
      RoutingTransition tr;
      if (read_routing_transition(*t.file, t, idx, tr)) routes.push_back(std::move(tr));
      else r.ok = false;
    }
  }
  if (!r.list(b, "m_StateMachineBehaviours", "m_StateMachineBehaviours").empty())
    result_.ignored.push_back("machine " + shown + " m_StateMachineBehaviours: StateMachineBehaviour scripts do not run on the server");
  // Default state: a state of this machine (relative path).
  const Ref def = r.ref(b, "m_DefaultState", "m_DefaultState");
  if (!def.is_null()) {
    const Target t = resolve(f, r, "m_DefaultState", def);
    if (expect_class(r, "m_DefaultState", t, {kState})) {
      auto it = idx.state_path.find(t.object);
      const std::string prefix = path.empty() ? "" : path + "/";
      if (it == idx.state_path.end() || it->second.rfind(prefix, 0) != 0)
        r.error("m_DefaultState", describe(*t.object) + " is not a state of this machine");
      else
        sm.default_state = it->second.substr(prefix.size());
    }
  } else if (!sm.states.empty()) {
    r.error("m_DefaultState", "a state machine with states needs a default state");
  }
  if (!r.ok) return false;
  out = std::move(sm);
  return true;
}

bool Importer::read_mask(const Target& t, AvatarMask& out) {
  const Object& o = *t.object;
  visit(&o);
  FieldReader r(diag_, t.file->path, describe(o));
  AvatarMask mask;
  mask.name = r.string(o.body, "m_Name", "m_Name");
  std::map<std::string, std::pair<float, std::string>> seen;  // joint -> weight, path
  const auto elems = r.list(o.body, "m_Elements", "m_Elements");
  for (std::size_t i = 0; i < elems.size(); ++i) {
    const std::string field = "m_Elements[" + std::to_string(i) + "]";
    const std::string path = r.string(elems[i], "m_Path", field + ".m_Path");
    const float w = r.f32(elems[i], "m_Weight", 1.0f, field + ".m_Weight");
    if (path.empty()) continue;  // the animated object itself (root); not a joint
    const auto slash = path.rfind('/');
    const std::string joint = slash == std::string::npos ? path : path.substr(slash + 1);
    if (auto it = seen.find(joint); it != seen.end()) {
      if (it->second.first != w)
        r.error(field, "paths '" + it->second.second + "' and '" + path + "' both end in joint '" + joint +
                           "' with different weights; masks bind by the last path component");
      continue;
    }
    seen.emplace(joint, std::make_pair(w, path));
    mask.joints.push_back({joint, w});
  }
  // A mask without a transform list does not restrict transforms (only humanoid body parts).
  mask.default_weight = mask.joints.empty() ? 1.0f : 0.0f;
  if (o.body["m_Mask"])
    result_.ignored.push_back("mask '" + mask.name + "' m_Mask: humanoid body-part flags apply to humanoid rigs only (L7)");
  if (!r.ok) return false;
  out = std::move(mask);
  return true;
}

bool Importer::read_layer(const File& f, const YAML::Node& layer, std::size_t index, FieldReader& r, Layer& out,
                          LayerIndex& idx) {
  const std::string field = "m_AnimatorLayers[" + std::to_string(index) + "]";
  Layer l;
  l.name = r.string(layer, "m_Name", field + ".m_Name");
  l.default_weight = r.f32(layer, "m_DefaultWeight", 0.0f, field + ".m_DefaultWeight");
  const int blending = r.i32(layer, "m_BlendingMode", 0, field + ".m_BlendingMode");
  if (blending != 0 && blending != 1) r.error(field + ".m_BlendingMode", "must be 0 (override) or 1 (additive)");
  l.blending = blending == 1 ? LayerBlending::kAdditive : LayerBlending::kOverride;
  l.synced_layer_index = r.i32(layer, "m_SyncedLayerIndex", -1, field + ".m_SyncedLayerIndex");
  l.synced_affects_timing = r.flag(layer, "m_SyncedLayerAffectsTiming", false, field + ".m_SyncedLayerAffectsTiming");
  if (r.flag(layer, "m_IKPass", false, field + ".m_IKPass"))
    result_.ignored.push_back("layer '" + l.name + "' m_IKPass: IK is out of scope (L10)");
  if (!r.list(layer, "m_Behaviours", field + ".m_Behaviours").empty())
    result_.ignored.push_back("layer '" + l.name + "' m_Behaviours: synced-layer StateMachineBehaviours do not run on the server");
  const Ref mref = r.ref(layer, "m_Mask", field + ".m_Mask");
  const Target mt = resolve(f, r, field + ".m_Mask", mref);
  if (mt.kind == Target::Kind::kMissingGuid || mt.kind == Target::Kind::kModelSubAsset) {
    r.error(field + ".m_Mask", "avatar mask guid " + mt.guid + " not found in the Assets folder");
  } else if (mt.kind == Target::Kind::kObject) {
    if (expect_class(r, field + ".m_Mask", mt, {kAvatarMask, kAvatarMaskLegacy})) {
      AvatarMask mask;
      if (read_mask(mt, mask)) l.mask = std::move(mask);
      else r.ok = false;
    }
  }
  if (l.synced_layer_index < 0) {
    const Ref smref = r.ref(layer, "m_StateMachine", field + ".m_StateMachine");
    if (smref.is_null()) {
      r.error(field + ".m_StateMachine", "a layer that is not synced needs a state machine");
      return false;
    }
    const Target st = resolve(f, r, field + ".m_StateMachine", smref);
    if (st.kind == Target::Kind::kMissingGuid) r.error(field + ".m_StateMachine", "guid " + st.guid + " not found");
    if (!expect_class(r, field + ".m_StateMachine", st, {kStateMachine})) return false;
    std::unordered_set<const Object*> seen;
    if (!index_machine(*st.file, *st.object, "", idx, seen)) return false;
    if (!read_machine(*st.file, *st.object, "", true, idx, l.name, l.state_machine)) return false;
  }
  if (!r.ok) return false;
  out = std::move(l);
  return true;
}

bool Importer::run(const std::string& controller_path, UnityImport& out) {
  const File* f = db_.load(controller_path, diag_);
  if (!f) return false;
  result_.files.push_back(controller_path);
  // Unity 4 (legacy Mecanim) controllers: same class IDs, other class names (16.1).
  for (const Object& o : f->objects) {
    if ((o.class_id == kStateTransition && o.type_name == "Transition") ||
        (o.class_id == kState && o.type_name == "State") ||
        (o.class_id == kStateMachine && o.type_name == "StateMachine")) {
      diag_.error(controller_path, describe(o),
                  "Unity 4 (legacy Mecanim) controller format is not supported; open the project in Unity 5 or "
                  "later and re-save the controller");
      return false;
    }
  }
  const Object* ctrl = f->find(9100000);
  if (!ctrl || ctrl->class_id != kAnimatorController) {
    ctrl = nullptr;
    for (const Object& o : f->objects)
      if (o.class_id == kAnimatorController) {
        ctrl = &o;
        break;
      }
  }
  if (!ctrl) {
    diag_.error(controller_path, "", "no AnimatorController (!u!91) object in the file");
    return false;
  }
  visit(ctrl);
  FieldReader r(diag_, controller_path, describe(*ctrl));
  const YAML::Node& b = ctrl->body;
  if (!b["m_AnimatorLayers"] && b["m_Layers"]) {
    r.error("m_Layers", "Unity 4 (legacy Mecanim) controller format is not supported; re-save in Unity 5 or later");
    return false;
  }
  Controller c;
  c.name = r.string(b, "m_Name", "m_Name");
  const auto params = r.list(b, "m_AnimatorParameters", "m_AnimatorParameters");
  for (std::size_t i = 0; i < params.size(); ++i) {
    const std::string field = "m_AnimatorParameters[" + std::to_string(i) + "]";
    Parameter p;
    p.name = r.string(params[i], "m_Name", field + ".m_Name");
    const int type = r.i32(params[i], "m_Type", 1, field + ".m_Type");
    if (type != 1 && type != 3 && type != 4 && type != 9) {
      r.error(field + ".m_Type", "unknown parameter type " + std::to_string(type) + " (1 float, 3 int, 4 bool, 9 trigger)");
      continue;
    }
    p.type = static_cast<ParameterType>(type);
    p.default_float = r.f32(params[i], "m_DefaultFloat", 0.0f, field + ".m_DefaultFloat");
    p.default_int = r.i32(params[i], "m_DefaultInt", 0, field + ".m_DefaultInt");
    p.default_bool = r.flag(params[i], "m_DefaultBool", false, field + ".m_DefaultBool");
    for (const Parameter& q : c.parameters)
      if (q.name == p.name) r.error(field + ".m_Name", "duplicate parameter '" + p.name + "'");
    c.parameters.push_back(p);
  }
  const auto layers = r.list(b, "m_AnimatorLayers", "m_AnimatorLayers");
  std::vector<LayerIndex> indices(layers.size());
  std::vector<YAML::Node> synced_motions(layers.size());
  for (std::size_t i = 0; i < layers.size(); ++i) {
    if (options_.progress) options_.progress("layer " + std::to_string(i + 1) + "/" + std::to_string(layers.size()));
    Layer l;
    if (read_layer(*f, layers[i], i, r, l, indices[i])) c.layers.push_back(std::move(l));
    else r.ok = false;
  }
  if (!r.ok) return false;
  // L8: synced layers name states of their source layer.
  for (std::size_t i = 0; i < c.layers.size(); ++i) {
    Layer& l = c.layers[i];
    if (l.synced_layer_index < 0) continue;
    const std::string field = "m_AnimatorLayers[" + std::to_string(i) + "]";
    if (static_cast<std::size_t>(l.synced_layer_index) >= c.layers.size() ||
        c.layers[static_cast<std::size_t>(l.synced_layer_index)].synced_layer_index >= 0) {
      r.error(field + ".m_SyncedLayerIndex", "must name a layer that is not itself synced");
      continue;
    }
    const LayerIndex& src = indices[static_cast<std::size_t>(l.synced_layer_index)];
    const auto motions = r.list(layers[i], "m_Motions", field + ".m_Motions");
    for (std::size_t j = 0; j < motions.size(); ++j) {
      const std::string mf = field + ".m_Motions[" + std::to_string(j) + "]";
      const Target st = resolve(*f, r, mf + ".m_State", r.ref(motions[j], "m_State", mf + ".m_State"));
      if (!expect_class(r, mf + ".m_State", st, {kState})) continue;
      auto it = src.state_path.find(st.object);
      if (it == src.state_path.end()) {
        r.error(mf + ".m_State", describe(*st.object) + " is not a state of the source layer");
        continue;
      }
      Layer::MotionOverride mo;
      mo.state_path = it->second;
      if (read_motion(*f, r, mf + ".m_Motion", r.ref(motions[j], "m_Motion", mf + ".m_Motion"),
                      l.name + "/" + it->second, mo.motion, 0))
        l.synced_motions.push_back(std::move(mo));
    }
  }
  // Warn about conditions on unknown parameters (validate_controller rejects them, C6).
  if (!r.ok) return false;
  std::size_t orphans = 0;
  for (const Object& o : f->objects)
    if (!visited_.count(&o)) ++orphans;
  if (orphans)
    result_.ignored.push_back(std::to_string(orphans) + " object(s) in " + controller_path +
                              " not referenced by the controller's layers (leftovers of editing)");
  result_.controller = std::move(c);
  out = std::move(result_);
  return true;
}

std::string find_assets_root(const std::string& controller_path) {
  fs::path p = fs::absolute(controller_path).parent_path();
  for (fs::path q = p; !q.empty(); q = q.parent_path()) {
    if (q.filename() == "Assets") return q.string();
    if (q == q.root_path()) break;
  }
  return p.string();
}

}  // namespace

bool import_unity_controller(const std::string& controller_path, const std::string& assets_root,
                             const UnityImportOptions& options, UnityImport& out, Diagnostics& diag) {
  Diagnostics local;
  AssetDatabase db;
  const std::string root = assets_root.empty() ? find_assets_root(controller_path) : assets_root;
  if (options.progress) options.progress("indexing .meta files under " + root);
  struct Ctx {
    const UnityImportOptions* o;
  } ctx{&options};
  db.index(root, local,
           options.progress ? +[](std::size_t n, void* p) {
             static_cast<Ctx*>(p)->o->progress("  " + std::to_string(n) + " .meta files");
           } : nullptr,
           &ctx);
  if (options.progress) options.progress(std::to_string(db.guid_count()) + " assets indexed");
  Importer imp(db, options, local);
  UnityImport result;
  bool ok = false;
  try {
    ok = imp.run(controller_path, result) && local.ok();
  } catch (const YAML::Exception& e) {
    // yaml-cpp throws on some malformed shapes (a subscript on a scalar, ...).
    local.error(controller_path, imp.current_object(),
                std::string("unexpected YAML structure (in this object or one it references): ") + e.what());
    ok = false;
  }
  diag.append(local);
  if (!ok) return false;
  out = std::move(result);
  return true;
}

bool import_unity_clip(const std::string& anim_path, const UnityImportOptions& options, Clip& out,
                       std::vector<std::string>& track_paths, Diagnostics& diag) {
  Diagnostics local;
  AssetDatabase db;
  const File* f = db.load(anim_path, local);
  if (!f) {
    diag.append(local);
    return false;
  }
  const Object* o = f->find(7400000);
  if (!o || o->class_id != kAnimationClip) {
    o = nullptr;
    for (const Object& x : f->objects)
      if (x.class_id == kAnimationClip) {
        if (o) {
          local.error(anim_path, "", "several AnimationClip objects; none is the main object &7400000");
          diag.append(local);
          return false;
        }
        o = &x;
      }
  }
  if (!o) {
    local.error(anim_path, "", "no AnimationClip (!u!74) object in the file");
    diag.append(local);
    return false;
  }
  unity::ClipReadResult res;
  bool ok = false;
  try {
    ok = unity::read_clip(*o, anim_path, options, res, local);
  } catch (const YAML::Exception& e) {
    local.error(anim_path, describe(*o), std::string("unexpected YAML structure: ") + e.what());
  }
  diag.append(local);
  if (!ok) return false;
  out = std::move(res.clip);
  track_paths = std::move(res.track_paths);
  return true;
}

std::vector<std::string> find_unity_controllers(const std::string& folder) {
  std::vector<std::string> out;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(folder, fs::directory_options::skip_permission_denied, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
    if (it->is_regular_file(ec) && it->path().extension() == ".controller") out.push_back(it->path().string());
  std::sort(out.begin(), out.end());
  return out;
}

namespace {
void rename_motion(Motion& m, const std::map<std::string, std::string>& ren) {
  if (!m.clip.empty())
    if (auto it = ren.find(m.clip); it != ren.end()) m.clip = it->second;
  if (m.tree)
    for (auto& c : m.tree->children) rename_motion(c.motion, ren);
}
void rename_machine(StateMachine& sm, const std::map<std::string, std::string>& ren) {
  for (auto& s : sm.states) rename_motion(s.motion, ren);
  for (auto& m : sm.machines) rename_machine(m, ren);
}
}  // namespace

std::vector<std::pair<std::string, std::string>> match_unresolved_clips(
    std::vector<UnityUnresolvedClip>& unresolved, const std::map<std::string, std::string>& mapping,
    const std::vector<std::string>& available) {
  std::vector<std::pair<std::string, std::string>> matched;
  std::vector<UnityUnresolvedClip> left;
  auto has = [&](const std::string& n) { return std::find(available.begin(), available.end(), n) != available.end(); };
  for (auto& u : unresolved) {
    std::string target;
    if (auto it = mapping.find(u.name); it != mapping.end()) target = it->second;
    else if (auto it2 = mapping.find(u.guid + ":" + std::to_string(u.file_id)); it2 != mapping.end()) target = it2->second;
    else if (has(u.name)) target = u.name;
    if (!target.empty() && has(target)) matched.emplace_back(u.name, target);
    else left.push_back(std::move(u));
  }
  unresolved = std::move(left);
  return matched;
}

namespace {
void clear_motion(Motion& m, const std::set<std::string>& names) {
  if (!m.clip.empty() && names.count(m.clip)) m.clip.clear();
  if (m.tree)
    for (auto& c : m.tree->children) clear_motion(c.motion, names);
}
void clear_machine(StateMachine& sm, const std::set<std::string>& names) {
  for (auto& s : sm.states) clear_motion(s.motion, names);
  for (auto& m : sm.machines) clear_machine(m, names);
}
bool is_additive_reference(const UnityUnresolvedClip& u) {
  for (const auto& user : u.used_by)
    if (user.ends_with(" (additive reference)")) return true;
  return false;
}
}  // namespace

std::vector<UnityUnresolvedClip> clear_missing_motions(Controller& controller,
                                                       std::vector<UnityUnresolvedClip>& unresolved) {
  std::vector<UnityUnresolvedClip> cleared, left;
  std::set<std::string> names;
  for (auto& u : unresolved) {
    if (u.missing_asset && !is_additive_reference(u)) {
      names.insert(u.name);
      cleared.push_back(std::move(u));
    } else {
      left.push_back(std::move(u));
    }
  }
  unresolved = std::move(left);
  for (auto& l : controller.layers) {
    clear_machine(l.state_machine, names);
    for (auto& mo : l.synced_motions) clear_motion(mo.motion, names);
  }
  return cleared;
}

void bind_unresolved_clips(Controller& controller, std::vector<UnityUnresolvedClip>& unresolved,
                           const std::map<std::string, std::string>& mapping,
                           const std::vector<std::string>& available) {
  std::map<std::string, std::string> ren;
  for (auto& [from, to] : match_unresolved_clips(unresolved, mapping, available)) ren[from] = to;
  for (auto& l : controller.layers) {
    rename_machine(l.state_machine, ren);
    for (auto& mo : l.synced_motions) rename_motion(mo.motion, ren);
  }
}

}  // namespace posecast
