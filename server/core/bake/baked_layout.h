// baked_layout.h — THE buffer layouts shared by the baker, the CPU backend and the GLSL shaders.
//
// This file is valid C++ and valid GLSL (450, included with GL_GOOGLE_include_directive).
// Rules that keep std430 and C++ identical:
//   * struct members are only 4-byte scalars (uint, int, float) or fixed arrays of them;
//   * no vec3/vec4/bool members (their std430 alignment differs from C++);
//   * every struct's size is a multiple of 4 bytes (tests/unit/vulkan_layout_test.cpp compares
//     every struct's std430 offsets and size with C++'s).
//   * PoseTransform, LayerState, Contributor and LayerPoseRequest are also moved as whole words by
//     shaders that unpack them in declaration order (pose_fused.comp's store_local,
//     state_machine.comp's load_layer_state / store_layer_state / store_contributor /
//     store_pose_request): a field added or moved there must be added or moved there too.
// All indices are rig-local (into the rig's own arrays) unless stated otherwise.
// PC_NONE marks an absent index.
#ifndef POSECAST_BAKED_LAYOUT_H
#define POSECAST_BAKED_LAYOUT_H

#ifdef __cplusplus
#include <cstdint>
namespace posecast::baked {
using uint = std::uint32_t;
#define PC_CONST inline constexpr uint
#define PC_CONSTF inline constexpr float
#else
#define PC_CONST const uint
#define PC_CONSTF const float
#endif

PC_CONST PC_NONE = 0xFFFFFFFFu;

// ---------------------------------------------------------------------------------------------
// Skeleton
// ---------------------------------------------------------------------------------------------
struct BakedJoint {
  uint parent;       // parent joint index, PC_NONE for a root; parent < own index
  uint depth;        // 0 for roots
  float bind_t[3];   // bind-pose local translation
  float bind_r[4];   // bind-pose local rotation, quaternion x,y,z,w
  float bind_s[3];   // bind-pose local scale
};

// 3x4 affine matrix, row-major: rows[r*4 + c]; the implicit fourth row is (0,0,0,1).
// Used for inverse bind, model-space and skinning matrices.
struct Mat3x4 {
  float m[12];
};

// Local joint transform: translation, rotation (x,y,z,w), scale.
struct PoseTransform {
  float t[3];
  float r[4];
  float s[3];
};

// ---------------------------------------------------------------------------------------------
// Clips and curves
// ---------------------------------------------------------------------------------------------
PC_CONST CLIP_FLAG_LOOP = 1u;

// Channel slots of a clip are dense: channel (clip.first_channel + joint*3 + CHANNEL_SLOT_*).
PC_CONST CHANNEL_SLOT_TRANSLATION = 0u;
PC_CONST CHANNEL_SLOT_ROTATION = 1u;
PC_CONST CHANNEL_SLOT_SCALE = 2u;
PC_CONST CHANNELS_PER_JOINT = 3u;

struct BakedClip {
  uint first_channel;      // into channels: joint_count * 3 entries
  uint first_float_curve;  // into channels: float_curve_count entries (1 component)
  uint float_curve_count;
  uint first_event;        // into events, sorted by time
  uint event_count;
  uint reference_pose;     // into reference_poses: joint_count PoseTransforms (L5 additive reference)
  float start_time;        // K9
  float duration;          // K9, > 0 (S2: zero length baked as 1/sample_rate)
  float inv_duration;      // 1 / duration, computed once by the baker
  float cycle_offset;      // clip-level cycle offset (added to the state's, 16.7)
  uint flags;              // CLIP_FLAG_*
  uint name_id;            // into the host-side string table
  uint first_time_group;   // this clip's time groups are [first_time_group, +time_group_count)
  uint time_group_count;   // (one K2 lookup per group per sample)
  uint reference_clip;     // L5 reference clip (this clip when none is set); float curves use it
  float reference_time;    // L5 reference time (clip-local seconds)
};

// Key times shared by several channels (glTF samplers often share one input accessor).
// Segment lookup per K2: the last key with time <= t, found through a uniform bucket index so
// that the cost does not grow with the key count:
//   b = clamp(uint((t - t0) * bucket_scale), 0, bucket_count - 1); k = buckets[first_bucket + b];
//   while (k + 1 < key_count && times[first_time + k + 1] <= t) ++k;
struct BakedTimeGroup {
  uint first_time;    // into key_times and key_inv_dt (key_count entries each)
  uint key_count;     // >= 1
  uint first_bucket;  // into buckets (bucket_count entries)
  uint bucket_count;  // >= 1: one per key, or up to 8 per key (or 16384) where keys crowd
  float t0;           // time of the first key
  float bucket_scale; // buckets per second
  uint coeff_stride;  // Hermite channels of this group interleaved in its coefficient block (>= 1;
                      // see CHANNEL_MODE_HERMITE)
};

PC_CONST CHANNEL_MODE_CONSTANT = 0u;  // coeffs[first_coeff .. +4): the value
PC_CONST CHANNEL_MODE_HERMITE = 1u;   // per key k: a[4], b[4], m0[4], v0[4], plane p (a = 0 .. v0 = 3)
                                      // at first_coeff + (4k + p) * 4 * S, S = its time group's
                                      // coeff_stride: the group's S Hermite channels side by side
                                      // (S = 1: 16 floats per key at first_coeff + 16k);
                                      // y = ((a*s + b)*s + m0)*s + v0 (K4); step and linear
                                      // segments are baked into the same form; the last key's
                                      // segment is constant (a = b = m0 = 0).
PC_CONST CHANNEL_MODE_SLERP = 2u;     // per key k: 4 floats (quaternion x,y,z,w) at first_coeff + 4k;
                                      // segment k = slerp(q_k, q_k+1, s) (glTF LINEAR rotation)
PC_CONST CHANNEL_FLAG_ANIMATED = 1u;  // the clip writes this property (L6); else it holds the default
PC_CONST CHANNEL_FLAG_ROTATION = 2u;  // normalize after evaluation (K7)

// A joint's three channel records in one 16-byte word, for the GPU's sampling (GpuPoseEvaluator
// derives them from `channels` at upload; the CPU reads `channels`): joint_channels[clip *
// joint_count + joint] = (t, r, s, 0), each (first_coeff / 4) | mode << JOINT_CHANNEL_MODE_SHIFT |
// (JOINT_CHANNEL_ANIMATED where CHANNEL_FLAG_ANIMATED). The slot (CHANNEL_SLOT_*) says which one
// normalizes (K7, the rotation); the time group is the clip's one (used where every clip has one).
PC_CONST JOINT_CHANNEL_COEFF_MASK = 0x1fffffffu;
PC_CONST JOINT_CHANNEL_ANIMATED = 0x20000000u;
PC_CONST JOINT_CHANNEL_MODE_SHIFT = 30u;

struct BakedChannel {
  uint mode;        // CHANNEL_MODE_*
  uint time_group;  // into time_groups (PC_NONE for constant)
  uint first_coeff; // into coeffs
  uint flags;       // CHANNEL_FLAG_*
};

PC_CONST EVENT_HAS_INT = 1u;
PC_CONST EVENT_HAS_FLOAT = 2u;
PC_CONST EVENT_HAS_STRING = 4u;

struct BakedEvent {
  float time;       // clip-local seconds
  uint name_id;     // string table
  int int_value;
  float float_value;
  uint string_id;   // string table, PC_NONE if absent
  uint flags;       // EVENT_HAS_*
};

// ---------------------------------------------------------------------------------------------
// Controller (§1–§13)
// ---------------------------------------------------------------------------------------------
PC_CONST PARAM_FLOAT = 1u;
PC_CONST PARAM_INT = 3u;
PC_CONST PARAM_BOOL = 4u;
PC_CONST PARAM_TRIGGER = 9u;

// Parameter values are stored per unit as 32-bit words: float bits for floats, two's-complement
// for ints, 0/1 for bools and triggers.
struct BakedParameter {
  uint type;          // PARAM_*
  uint default_bits;  // initial value word (P2)
};

PC_CONST COND_IF = 1u;
PC_CONST COND_IF_NOT = 2u;
PC_CONST COND_GREATER = 3u;
PC_CONST COND_LESS = 4u;
PC_CONST COND_EQUALS = 6u;
PC_CONST COND_NOT_EQUAL = 7u;

struct BakedCondition {
  uint mode;       // COND_*
  uint parameter;  // parameter index
  float threshold;
  uint param_type; // copy of the parameter's type, so evaluation needs one load
};

// Runtime bounds (fixed-size stacks and scratch arrays in the state-machine stage; the baker
// rejects controllers that exceed them).
PC_CONST BLEND_MAX_CHILDREN = 32u;  // children of one blend node
PC_CONST BLEND_MAX_DEPTH = 8u;      // nesting of blend trees below a state's motion
PC_CONST STATE_MAX_LEAVES = 64u;    // clip leaves under one state's motion
PC_CONST ROUTING_MAX_HOPS = 16u;    // SM4: Entry/Exit hops of one transition
PC_CONST LAYER_MAX = 32u;           // layers of one controller
PC_CONST EVENT_MAX_LOOPS = 8u;      // E3: whole loops of one clip whose events fire in one update

PC_CONST TARGET_STATE = 0u;
PC_CONST TARGET_MACHINE = 1u;  // enter through the machine's Entry (SM1)
PC_CONST TARGET_EXIT = 2u;     // leave the source's machine (SM2)

PC_CONST TRANS_HAS_EXIT_TIME = 1u;
PC_CONST TRANS_FIXED_DURATION = 2u;
PC_CONST TRANS_ORDERED_INTERRUPTION = 4u;
PC_CONST TRANS_CAN_TRANSITION_TO_SELF = 8u;
PC_CONST TRANS_IGNORED = 16u;     // muted, excluded by solo, or neither exit time nor conditions (T2)
PC_CONST TRANS_FROM_ANY_STATE = 32u;

PC_CONST INTERRUPT_NONE = 0u;
PC_CONST INTERRUPT_SOURCE = 1u;
PC_CONST INTERRUPT_DESTINATION = 2u;
PC_CONST INTERRUPT_SOURCE_THEN_DESTINATION = 3u;
PC_CONST INTERRUPT_DESTINATION_THEN_SOURCE = 4u;

struct BakedTransition {
  uint target_kind;     // TARGET_*
  uint target_index;    // state or machine index; for TARGET_EXIT the machine being exited
  uint first_condition;
  uint condition_count;
  uint flags;           // TRANS_*
  float exit_time;
  float duration;
  float offset;
  uint interruption_source;  // INTERRUPT_*
  uint list_owner;      // state index that owns the list, or PC_NONE for the layer's Any State list
  uint list_index;      // position in that list (I3)
  uint name_id;
};

// Entry transitions and transitions on a child machine node (SM1, SM2).
struct BakedRouting {
  uint target_kind;     // TARGET_STATE or TARGET_MACHINE (TARGET_EXIT: leave the parent too)
  uint target_index;
  uint first_condition;
  uint condition_count;
  uint flags;           // TRANS_IGNORED only
};

PC_CONST MOTION_NONE = 0u;
PC_CONST MOTION_CLIP = 1u;
PC_CONST MOTION_BLEND_TREE = 2u;

PC_CONST STATE_WRITE_DEFAULTS = 1u;
PC_CONST STATE_LOOPING = 2u;       // S8, derived by the baker

struct BakedState {
  uint machine;            // owning machine
  uint layer;
  uint motion_kind;        // MOTION_*
  uint motion_index;       // clip or blend node
  float speed;
  uint speed_parameter;    // PC_NONE if inactive
  float cycle_offset;
  uint cycle_offset_parameter;  // PC_NONE if inactive
  uint time_parameter;     // PC_NONE if inactive (S5)
  uint first_transition;   // transitions of this state, in list order
  uint transition_count;
  uint flags;              // STATE_*
  uint name_id;            // full path (SM5)
  uint leaf_count;         // number of clip leaves under the motion (contributor budget)
};

struct BakedMachine {
  uint parent;             // PC_NONE for a layer's root machine
  uint layer;
  uint default_state;      // state index (resolved by the baker)
  uint first_entry;        // into routings
  uint entry_count;
  uint first_exit_routing; // routings on this machine's node in its parent, taken when it exits (SM2)
  uint exit_routing_count;
  uint name_id;
};

PC_CONST LAYER_OVERRIDE = 0u;
PC_CONST LAYER_ADDITIVE = 1u;
PC_CONST LAYER_FLAG_SYNC_AFFECTS_TIMING = 1u;
PC_CONST LAYER_FLAG_ANY_STATE_IGNORES_INTERRUPTION_SOURCE = 2u;

struct BakedLayer {
  uint root_machine;
  uint first_any_state;    // into transitions
  uint any_state_count;
  float default_weight;    // 1 for layer 0 (L2)
  uint blending;           // LAYER_*
  uint mask;               // into mask_weights (joint_count floats), PC_NONE = all 1
  uint synced_layer;       // PC_NONE if not synced (L8)
  uint first_synced_motion;// synced layers: state_count entries of (motion_kind, motion_index) pairs
  uint flags;              // LAYER_FLAG_*
  uint max_contributors;   // contributor slots this layer needs per unit
  uint name_id;
};

PC_CONST BLEND_1D = 0u;
PC_CONST BLEND_SIMPLE_DIRECTIONAL_2D = 1u;
PC_CONST BLEND_FREEFORM_DIRECTIONAL_2D = 2u;
PC_CONST BLEND_FREEFORM_CARTESIAN_2D = 3u;
PC_CONST BLEND_DIRECT = 4u;
PC_CONST BLEND_FLAG_NORMALIZED = 1u;

// Controller features a rig uses: GpuStateMachine specializes state_machine.comp on them
// (vk::rig_features), so the code of a feature the rig never uses is left out. For such a
// rig that code could only ever find nothing (no transition can be interrupted, every target is
// a state, ...): the results are the same; what changes is how much code the compiler must fit
// into its registers (spills).
PC_CONST SM_FEATURE_INTERRUPTIONS = 1u;   // a transition with an interruption_source, or a layer
                                          // flagged LAYER_FLAG_ANY_STATE_IGNORES_INTERRUPTION_SOURCE
PC_CONST SM_FEATURE_SUB_MACHINES = 2u;    // a transition whose target is not a state (SM1-SM4)
PC_CONST SM_FEATURE_SYNCED_LAYERS = 4u;   // L8
PC_CONST SM_FEATURE_BLEND_2D = 8u;        // a 2D blend node (B20-B40)
PC_CONST SM_FEATURE_BLEND_DIRECT = 16u;   // a direct blend node (B50), or a node of no 1D/2D type
PC_CONST SM_FEATURE_CLIP_EVENTS = 32u;    // a clip with animation events (E2-E6)
PC_CONST SM_FEATURE_ALL = 63u;

struct BakedBlendNode {
  uint type;            // BLEND_*
  uint parameter_x;     // PC_NONE if unused
  uint parameter_y;
  uint first_child;     // into blend_children (1D: sorted by threshold, B10)
  uint child_count;
  uint flags;           // BLEND_FLAG_*
  float fallback_duration;  // B2 Direct with sum of weights 0: first child's duration (following
                            // first children down to a clip), seconds
};

struct BakedBlendChild {
  uint motion_kind;     // MOTION_*
  uint motion_index;
  float threshold;
  float position_x;
  float position_y;
  float time_scale;     // B2: 0 already replaced by 0.01
  float cycle_offset;
  uint direct_parameter;// PC_NONE if unused
  // Constants of the update baked once (bake_child_constants), so that neither backend divides
  // per unit and tick (on NVIDIA the correctly rounded division, D2, took a fifth of the state
  // machines' time: docs/performance.md): the length the child adds to its node's (B2) where it
  // is not walked, |clip duration / time_scale| for a clip and |1 / time_scale| otherwise (empty,
  // or a tree at BLEND_MAX_DEPTH); and for a 1D node's child i below the last,
  // 1 / (threshold[i+1] - threshold[i]) (B12).
  float fixed_length;
  float inv_gap;
};

// ---------------------------------------------------------------------------------------------
// Per-unit runtime state (lives in the world; the GPU keeps the same arrays)
// ---------------------------------------------------------------------------------------------
PC_CONST LAYER_STATE_STARTED = 1u;        // the root machine has been entered (SM7)
PC_CONST LAYER_STATE_CUR_HAS_PREV = 2u;   // current instance has a tau_prev (U4)
PC_CONST LAYER_STATE_IN_TRANSITION = 4u;
PC_CONST LAYER_STATE_DST_HAS_PREV = 8u;
PC_CONST LAYER_STATE_FROM_FROZEN = 16u;   // the transition blends from the frozen pose (I6)
PC_CONST LAYER_STATE_CUR_NEW = 32u;       // current instance was created this update (U4)
PC_CONST LAYER_STATE_DST_NEW = 64u;

struct LayerState {
  uint current_state;
  float tau;             // current instance's normalized time
  float tau_prev;
  uint flags;            // LAYER_STATE_*
  uint transition;       // active transition, PC_NONE if none
  uint dst_state;
  float dst_tau;
  float dst_tau_prev;
  float progress;        // p in [0,1)
  float frozen_duration; // I8: seconds, for normalized transitions from a frozen pose
  float weight;          // layer weight (host-settable; L2)
  uint source_list_owner;// the list the active transition came from (I7), PC_NONE = Any State
};

// One clip sample the pose stage must take for a unit's layer (Q1 order).
PC_CONST CONTRIB_WRITE_DEFAULTS = 1u;  // the owning state writes defaults (L6)

struct Contributor {
  uint clip;
  float time;     // clip-local seconds, already looped or clamped (S7)
  float weight;   // effective weight in the layer: transition weight x leaf weight (Q1)
  uint flags;     // CONTRIB_*
};

PC_CONST LAYER_POSE_CAPTURE_FROZEN = 1u;  // store this update's layer pose as the frozen pose (I6)
PC_CONST LAYER_POSE_USE_FROZEN = 2u;      // blend the stored frozen pose with frozen_weight first

struct LayerPoseRequest {
  uint contributor_count;  // contributors at [unit][layer] slot range
  float frozen_weight;     // 1 - p2 when LAYER_POSE_USE_FROZEN
  uint flags;              // LAYER_POSE_*
  float layer_weight;
};

PC_CONST FIRED_ANIMATION_EVENT = 0u;
PC_CONST FIRED_STATE_ENTER = 1u;
PC_CONST FIRED_STATE_EXIT = 2u;

struct FiredEvent {
  uint unit;          // unit slot within its rig
  uint kind;          // FIRED_*
  uint layer;
  uint state;
  uint clip;          // PC_NONE for state enter/exit
  uint event_index;   // into events (global for the rig), PC_NONE for state enter/exit
  float weight;       // leaf effective weight (E4)
  float layer_weight;
};

#ifdef __cplusplus
}  // namespace posecast::baked
#endif
#endif  // POSECAST_BAKED_LAYOUT_H
