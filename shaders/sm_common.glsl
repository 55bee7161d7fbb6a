// Shared declarations of the state-machine passes (GpuStateMachine): the baked controller
// buffers (baked_layout.h, uploaded unchanged from BakedRig), the double-buffered unit state, the
// pose evaluator's contributor/request buffers, the compact fired-event list and the writes.
#include "core/bake/baked_layout.h"

layout(std430, set = 0, binding = 0) readonly buffer ParametersBuf { BakedParameter parameters[]; };
layout(std430, set = 0, binding = 1) readonly buffer ConditionsBuf { BakedCondition conditions[]; };
layout(std430, set = 0, binding = 2) readonly buffer TransitionsBuf { BakedTransition transitions[]; };
layout(std430, set = 0, binding = 3) readonly buffer RoutingsBuf { BakedRouting routings[]; };
layout(std430, set = 0, binding = 4) readonly buffer StatesBuf { BakedState states[]; };
layout(std430, set = 0, binding = 5) readonly buffer MachinesBuf { BakedMachine machines[]; };
layout(std430, set = 0, binding = 6) readonly buffer LayersBuf { BakedLayer layers[]; };
layout(std430, set = 0, binding = 7) readonly buffer BlendNodesBuf { BakedBlendNode blend_nodes[]; };
layout(std430, set = 0, binding = 8) readonly buffer BlendChildrenBuf { BakedBlendChild blend_children[]; };
layout(std430, set = 0, binding = 9) readonly buffer SyncedBuf { uint synced_motions[]; };
layout(std430, set = 0, binding = 10) readonly buffer ClipsBuf { BakedClip clips[]; };
layout(std430, set = 0, binding = 11) readonly buffer EventsBuf { BakedEvent events[]; };
layout(std430, set = 0, binding = 12) buffer ParamsInBuf { uint params_in[]; };     // this tick's snapshot (P7)
layout(std430, set = 0, binding = 13) buffer ParamsOutBuf { uint params_out[]; };   // after trigger clearing
layout(std430, set = 0, binding = 16) buffer ConsumedBuf { uint consumed[]; };      // per unit and parameter
layout(std430, set = 0, binding = 19) buffer FiredBuf { FiredEvent fired[]; };
layout(std430, set = 0, binding = 20) buffer FiredSeqBuf { uint fired_seq[]; };     // per event: 1 + its rank in its unit
layout(std430, set = 0, binding = 21) buffer CounterBuf { uint fired_count; };      // may exceed the capacity
layout(std430, set = 0, binding = 22) readonly buffer WritesBuf { uint writes[]; }; // (word index, bits) pairs
layout(std430, set = 0, binding = 23) buffer BlendWeightsBuf { float blend_weights[]; };  // unit * child_count + child
// The per-unit records in planes of 16-byte words (docs/vulkan-backend.md, "Record planes"):
// word w of unit u's records at w * unit_stride + u, so that a subgroup's load or store of one
// word is one contiguous range. A LayerState is 3 words (word 3 * layer + k), a Contributor and
// a LayerPoseRequest 1 (word = contributor slot, layer).
layout(std430, set = 0, binding = 14) buffer StatesInWords { uvec4 states_in4[]; };
layout(std430, set = 0, binding = 15) buffer StatesOutWords { uvec4 states_out4[]; };
layout(std430, set = 0, binding = 14) buffer StatesInBits { uint states_in_bits[]; };  // sm_apply_writes
layout(std430, set = 0, binding = 17) buffer ContributorWords { uvec4 contributors4[]; };
layout(std430, set = 0, binding = 18) buffer RequestWords { uvec4 pose_requests4[]; };

layout(push_constant) uniform Push {
  uint unit_count;
  uint param_count;
  uint layer_count;
  uint contributors_per_unit;
  uint row_invocations;     // invocations per dispatch row (2D dispatch)
  uint param_write_count;   // writes[0 .. 2*param_write_count): into params_in
  uint weight_write_count;  // then layer weights: (unit*layer_count + layer, float bits) into states_in
  uint event_capacity;      // entries of fired / fired_seq
  float dt;
  uint blend_node_count;    // rig's blend nodes
  uint blend_child_count;   // rig's blend children: stride of a unit's blend_weights
  uint unit_stride;         // units per record plane (the buffers' capacity)
} pc;

uint invocation_index() { return gl_GlobalInvocationID.y * pc.row_invocations + gl_GlobalInvocationID.x; }
