// Controller: the authoring description of an animator controller, in the model of Unity's
// Animator (../shared/spec/animator-semantics.md §1). Importers (controller JSON, Unity YAML)
// produce it; bake_controller turns it into flat buffers. References between objects are by
// index into the owning vector, or by name where the source format uses names (parameters,
// clips, joints), resolved and checked by validate_controller.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace posecast {

// P1 (codes match Unity's serialized values).
enum class ParameterType : std::uint8_t { kFloat = 1, kInt = 3, kBool = 4, kTrigger = 9 };

struct Parameter {
  std::string name;
  ParameterType type = ParameterType::kFloat;
  float default_float = 0.0f;
  std::int32_t default_int = 0;
  bool default_bool = false;  // also a trigger's initial state (P2)
};

// C2 (codes match Unity's serialized values; 5 = legacy exit-time condition, rejected at load).
enum class ConditionMode : std::uint8_t {
  kIf = 1, kIfNot = 2, kGreater = 3, kLess = 4, kEquals = 6, kNotEqual = 7,
};

struct Condition {
  ConditionMode mode = ConditionMode::kIf;
  std::string parameter;  // by name (C6: unknown names are a load error in posecast, see docs)
  float threshold = 0.0f;
};

// I1 (codes match Unity's serialized values).
enum class InterruptionSource : std::uint8_t {
  kNone = 0, kSource = 1, kDestination = 2, kSourceThenDestination = 3, kDestinationThenSource = 4,
};

// Where a transition goes. Exactly one of: a state, a state machine (its Entry, SM1), or Exit (SM2).
struct TransitionTarget {
  enum class Kind : std::uint8_t { kState, kStateMachine, kExit };
  Kind kind = Kind::kState;
  // Path of the target from the layer's root machine: "Locomotion/Run" (state) or "Combat"
  // (machine); names are separated by '/'. Empty for kExit.
  std::string path;
};

// M4: AnimatorStateTransition (class 1101): timing + conditions. Source is implicit (the list
// that holds it: a state's transitions or the root machine's Any State list).
struct StateTransition {
  std::string name;  // optional, for messages and debug views
  TransitionTarget target;
  std::vector<Condition> conditions;
  bool has_exit_time = false;
  float exit_time = 0.75f;        // normalized (T5)
  bool has_fixed_duration = true;  // TT1
  float duration = 0.25f;          // seconds, or fraction of the source's length
  float offset = 0.0f;             // normalized start of the destination (TT3)
  InterruptionSource interruption_source = InterruptionSource::kNone;
  bool ordered_interruption = true;   // I3
  bool can_transition_to_self = true; // T4 (Any State only)
  bool mute = false;                  // T2
  bool solo = false;                  // T2
};

// M4: AnimatorTransition (class 1109): routing only (Entry transitions and the transitions on
// a child state machine node that are taken when it exits).
struct RoutingTransition {
  TransitionTarget target;
  std::vector<Condition> conditions;
  bool mute = false;
  bool solo = false;
};

// §13 (codes match Unity's m_BlendType).
enum class BlendTreeType : std::uint8_t {
  kSimple1D = 0, kSimpleDirectional2D = 1, kFreeformDirectional2D = 2, kFreeformCartesian2D = 3, kDirect = 4,
};

struct BlendTree;

// A motion: a clip (by name), a blend tree, or nothing.
struct Motion {
  std::string clip;                  // non-empty: a clip
  std::shared_ptr<BlendTree> tree;   // non-null: a blend tree
  bool empty() const { return clip.empty() && !tree; }
};

struct ChildMotion {  // D-CM
  Motion motion;
  float threshold = 0.0f;    // 1D
  float position_x = 0.0f;   // 2D
  float position_y = 0.0f;
  float time_scale = 1.0f;   // B2 (0 is treated as 0.01)
  float cycle_offset = 0.0f; // B3
  std::string direct_parameter;  // Direct (B50)
};

struct BlendTree {
  std::string name;
  BlendTreeType type = BlendTreeType::kSimple1D;
  std::string parameter;    // x (float parameter, B5)
  std::string parameter_y;  // y for 2D types
  bool normalized_blend_values = false;  // Direct (B50)
  std::vector<ChildMotion> children;
};

struct State {  // M3
  std::string name;
  Motion motion;
  float speed = 1.0f;
  std::string speed_parameter;   // non-empty: multiplier parameter active (S1)
  float cycle_offset = 0.0f;
  std::string cycle_offset_parameter;  // non-empty: active (S6)
  std::string time_parameter;    // non-empty: Motion Time active (S5)
  bool write_defaults = true;    // L6
  std::string tag;
  std::vector<StateTransition> transitions;  // ordered: list order = priority
};

struct StateMachine {  // M2
  std::string name;
  std::vector<State> states;
  std::vector<StateMachine> machines;  // child state machines
  std::vector<StateTransition> any_state_transitions;  // honoured on the root machine only (T3)
  std::vector<RoutingTransition> entry_transitions;    // SM1
  // SM2: for child machine i, the routing transitions taken when it exits (index = child index).
  std::vector<std::vector<RoutingTransition>> exit_routing;
  std::string default_state;  // path relative to this machine ("Idle", "Sub/Idle")
};

enum class LayerBlending : std::uint8_t { kOverride = 0, kAdditive = 1 };

// L7: an avatar mask: transform weights by joint name. Joints not listed get `default_weight`.
struct AvatarMask {
  std::string name;
  struct Entry { std::string joint; float weight = 1.0f; };
  std::vector<Entry> joints;
  float default_weight = 0.0f;
};

struct Layer {
  std::string name;
  float default_weight = 1.0f;  // L2: ignored for layer 0 (always 1)
  LayerBlending blending = LayerBlending::kOverride;
  std::optional<AvatarMask> mask;
  StateMachine state_machine;  // unused when synced
  // L8: synced layers mirror another layer's state machine with per-state motion overrides.
  int synced_layer_index = -1;
  bool synced_affects_timing = false;  // L9
  struct MotionOverride { std::string state_path; Motion motion; };
  std::vector<MotionOverride> synced_motions;
};

struct ControllerOptions {
  // I4 / Z1: let Any State interrupt transitions whose interruption source is None.
  bool any_state_ignores_interruption_source = false;
};

struct Controller {
  std::string name;
  std::vector<Parameter> parameters;
  std::vector<Layer> layers;
  ControllerOptions options;

  int find_parameter(const std::string& name) const;  // -1 if absent
};

}  // namespace posecast
