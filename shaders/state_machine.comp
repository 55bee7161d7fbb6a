#version 450
// Pass "state_machine": one invocation per unit. A line-by-line port of
// server/core/runtime/cpu/state_machine_stage.cpp (U2 per layer, synced layers L8, P7),
// motion_eval.cpp (B2-B4 with an explicit stack) and blend_tree_weights.cpp (B10-B50) in the same
// fp32 order of operations: every float result is `precise` (no contraction or reassociation,
// D1); floor/sqrt/atan2 as server/core/runtime/math/scalar_math.h (D2). Function names follow the
// CPU code; where C++ passes pointers, indices into the buffers are passed instead.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#include "sm_common.glsl"

// The workgroup size, specialized by the host (GpuStateMachinePipelines::local_size): invocations
// are independent units, so it changes only how the driver packs them (on NVIDIA it also bounds
// the registers per invocation: 65,536 per SM / the workgroup size).
layout(local_size_x = 256, local_size_x_id = 4) in;

// Sizes of the per-invocation arrays, specialized per rig by GpuStateMachine (the rig's largest
// blend node, leaf count, tree depth and layer count; the defaults are the format's limits). The
// arrays live in each invocation's private memory: sized for the worst case they take ~6 KB per
// invocation, which GPUs keep in slow local memory; sized for the rig, a few hundred bytes. The
// limits' semantics (STATE_MAX_LEAVES, BLEND_MAX_DEPTH) do not change with the sizes.
layout(constant_id = 0) const uint kMaxChildren = BLEND_MAX_CHILDREN;
layout(constant_id = 1) const uint kMaxLeaves = STATE_MAX_LEAVES;
layout(constant_id = 2) const uint kMaxFrames = BLEND_MAX_DEPTH;
layout(constant_id = 3) const uint kMaxLayers = LAYER_MAX;
// The controller features the rig uses (SM_FEATURE_*, vk::rig_features): code for the
// others is left out where it could only find nothing, to cut code and spills (the same results).
layout(constant_id = 5) const uint kFeatures = SM_FEATURE_ALL;
bool uses(uint feature) { return (kFeatures & feature) != 0u; }
// The update's per-unit scratch, the blend weights of every node (compute_blend_weights) and the
// consumed triggers (P7), kept in the invocation's private memory when the host sizes it for the
// rig (GpuStateMachine: the rig's blend children, and its parameters in 32-bit words), instead of
// a device-memory round trip; 0 (the default, or a rig too large): the blend_weights and consumed
// buffers. The same values either way.
layout(constant_id = 7) const uint kPrivateWeights = 0u;
layout(constant_id = 8) const uint kPrivateConsumedWords = 0u;
float g_bw[kPrivateWeights > 0u ? kPrivateWeights : 1u];
uint g_consumed[kPrivateConsumedWords > 0u ? kPrivateConsumedWords : 1u];

// A private array indexed by a run-time value goes to local memory on NVIDIA (448 bytes per
// invocation for dense64 on the H100, 2026-12-23), one indexed by constants stays in registers.
// So the arrays are indexed through these: where the rig sizes an array to one element the
// index is 0; where it has at most kSelectMax elements (StateMachineShape::select_max), an access
// is a select over every element, unrolled. The values are the same either way.
layout(constant_id = 9) const uint kSelectMax = 0u;
uint layer_slot(uint l) { return kMaxLayers == 1u ? 0u : l; }
uint frame_slot(uint d) { return kMaxFrames == 1u ? 0u : d; }
uint consumed_word(uint p) { return kPrivateConsumedWords == 1u ? 0u : p >> 5u; }
float bw_at(uint k) {
  if (kPrivateWeights > kSelectMax) return g_bw[k];
  float r = g_bw[0];
  [[unroll]] for (uint j = 1u; j < kPrivateWeights; ++j)
    if (j == k) r = g_bw[j];
  return r;
}
void set_bw(uint k, float v) {
  if (kPrivateWeights > kSelectMax) {
    g_bw[k] = v;
    return;
  }
  [[unroll]] for (uint j = 0u; j < kPrivateWeights; ++j)
    if (j == k) g_bw[j] = v;
}

// The invocation's records as 16-byte words in their planes (sm_common.glsl): every load and
// store of a subgroup one contiguous range. Stored field by field, as structs side by side, every
// 32-bit store of a subgroup touched one sector per invocation: 0.80x of the pass on an H100
// with 16-byte words (2026-12-22), and on the same GPU the pass's memory traffic alone took 0.72x
// as long again with the words in planes instead of records side by side (2026-12-23,
// docs/performance.md).
uint g_unit;  // this invocation's unit slot

LayerState load_layer_state(uint l) {
  uint w = 3u * l * pc.unit_stride + g_unit;
  uvec4 a = states_in4[w], b = states_in4[w + pc.unit_stride], c = states_in4[w + 2u * pc.unit_stride];
  return LayerState(a.x, uintBitsToFloat(a.y), uintBitsToFloat(a.z), a.w, b.x, b.y, uintBitsToFloat(b.z),
                    uintBitsToFloat(b.w), uintBitsToFloat(c.x), uintBitsToFloat(c.y), uintBitsToFloat(c.z), c.w);
}

void store_layer_state(uint l, LayerState s) {
  uint w = 3u * l * pc.unit_stride + g_unit;
  states_out4[w] = uvec4(s.current_state, floatBitsToUint(s.tau), floatBitsToUint(s.tau_prev), s.flags);
  states_out4[w + pc.unit_stride] =
      uvec4(s.transition, s.dst_state, floatBitsToUint(s.dst_tau), floatBitsToUint(s.dst_tau_prev));
  states_out4[w + 2u * pc.unit_stride] = uvec4(floatBitsToUint(s.progress), floatBitsToUint(s.frozen_duration),
                                               floatBitsToUint(s.weight), s.source_list_owner);
}

// c: the contributor slot within the unit (its layer's first slot + the contributor's index).
void store_contributor(uint c, Contributor r) {
  contributors4[c * pc.unit_stride + g_unit] = uvec4(r.clip, floatBitsToUint(r.time), floatBitsToUint(r.weight), r.flags);
}

void store_pose_request(uint l, LayerPoseRequest r) {
  pose_requests4[l * pc.unit_stride + g_unit] =
      uvec4(r.contributor_count, floatBitsToUint(r.frozen_weight), r.flags, floatBitsToUint(r.layer_weight));
}

// ---- scalar_math.h ----------------------------------------------------------------------------
// The float values of the C++ constants, written with 9 significant digits (round-trip exact);
// the polynomial coefficients below are given by bit pattern.
const float kPi = 3.14159274;         // 0x40490FDB
const float kHalfPi = 1.57079637;     // 0x3FC90FDB
const float kQuarterPi = 0.785398185; // 0x3F490FDB

float floor_f(float x) { return floor(x); }
#include "exact_math.glsl"
// Every division of the update (D2) goes through div_d2. kBuiltinDivision (set by the host only
// on request, POSECAST_GPU_SM_BUILTIN_DIVISION=1, for devices whose `/` is correctly rounded, as
// llvmpipe's) uses `/`; otherwise the correctly rounded search. The one function with this
// branch is also how NVIDIA's compiler (driver 580) builds the update best: it then keeps div_rn
// out of line, one copy called from every site (53,888-byte binary, 98 registers, 128 bytes of
// stack) instead of inlining the search at each (71,808 bytes, 113 registers): 0.80x the
// pass's time within the tick on an H200 (docs/performance.md, 2026-12-23).
layout(constant_id = 6) const bool kBuiltinDivision = false;
float div_d2(float a, float b) { return kBuiltinDivision ? a / b : div_rn(a, b); }
float abs_f(float x) { return x < 0.0 ? -x : x; }
float min_f(float a, float b) { return b < a ? b : a; }
float max_f(float a, float b) { return a < b ? b : a; }
float clamp_f(float x, float lo, float hi) { return x < lo ? lo : (x > hi ? hi : x); }
float frac_f(float x) { precise float r = x - floor_f(x); return r; }

float atan_unit(float t_in) {
  precise float t = t_in;
  precise float base = 0.0;
  if (t > uintBitsToFloat(0x3ED413CDu)) {  // tan(pi/8)
    base = kQuarterPi;
    t = div_d2(t - 1.0, t + 1.0);
  }
  precise float z = t * t;
  precise float p = (((uintBitsToFloat(0x3DA4F0D1u) * z - uintBitsToFloat(0x3E0E1B85u)) * z +
                      uintBitsToFloat(0x3E4C925Fu)) * z - uintBitsToFloat(0x3EAAAA2Au)) * z * t + t;
  precise float r = base + p;
  return r;
}

float atan2_f(float y, float x) {
  float ax = abs_f(x);
  float ay = abs_f(y);
  float hi = max_f(ax, ay);
  if (hi == 0.0) return 0.0;
  float lo = min_f(ax, ay);
  precise float q = div_d2(lo, hi);
  precise float r = atan_unit(q);
  if (ay > ax) r = kHalfPi - r;
  if (x < 0.0) r = kPi - r;
  if (y < 0.0) r = -r;
  return r;
}

// ---- the unit being updated (C++ struct Unit) ---------------------------------------------------
uint g_pbase;  // unit * param_count
uint g_seq;    // events fired by this unit so far (their E6 rank)
// This unit's layer states during the update: read from states_in once and written to states_out
// once at the end, instead of a device-memory round trip for each read after a write.
LayerState g_ls[kMaxLayers];

// motion_eval.cpp: parameter_value
float parameter_value(uint p) {
  if (p == PC_NONE) return 0.0;
  uint bits = params_in[g_pbase + p];
  uint type = parameters[p].type;
  if (type == PARAM_FLOAT) return uintBitsToFloat(bits);
  if (type == PARAM_INT) return float(int(bits));
  return bits != 0u ? 1.0 : 0.0;
}

// ---- blend_tree_weights.cpp ------------------------------------------------------------------------
// w[i] = v for a run-time i (see kSelectMax).
void set_w(inout float w[kMaxChildren], uint i, float v) {
  if (kMaxChildren > kSelectMax) {
    w[i] = v;
    return;
  }
  [[unroll]] for (uint j = 0u; j < kMaxChildren; ++j)
    if (j == i) w[j] = v;
}

// `cb` = index of the node's first child in blend_children.
void blend_weights_1d(uint cb, uint n, float x_in, inout float w[kMaxChildren]) {
  [[unroll]] for (uint i = 0u; i < kMaxChildren; ++i) w[i] = 0.0;  // (all: constant indices)
  if (n == 0u) return;
  if (n == 1u) {
    w[0] = 1.0;
    return;
  }
  float x = clamp_f(x_in, blend_children[cb].threshold, blend_children[cb + n - 1u].threshold);
  precise float on = 0.0;
  for (uint i = 0u; i < n; ++i)
    if (blend_children[cb + i].threshold == x) on += 1.0;
  if (on > 0.0) {
    precise float share = div_d2(1.0, on);
    for (uint i = 0u; i < n; ++i)
      if (blend_children[cb + i].threshold == x) set_w(w, i, share);
    return;
  }
  for (uint i = 0u; i + 1u < n; ++i) {
    float t0 = blend_children[cb + i].threshold;
    float t1 = blend_children[cb + i + 1u].threshold;
    if (t0 < x && x < t1) {
      float inv = blend_children[cb + i].inv_gap;  // 1 / (t1 - t0), baked (D2: as div_rn)
      precise float a = (t1 - x) * inv;
      precise float b = (x - t0) * inv;
      set_w(w, i, a);
      set_w(w, i + 1u, b);
      return;
    }
  }
}

bool at_origin(uint c) { return blend_children[c].position_x == 0.0 && blend_children[c].position_y == 0.0; }

void blend_weights_simple_directional(uint cb, uint n, float bx, float by, inout float w[kMaxChildren]) {
  for (uint i = 0u; i < n; ++i) w[i] = 0.0;
  if (n == 0u) return;
  if (n == 1u) {
    w[0] = 1.0;
    return;
  }
  uint origin = PC_NONE;
  uint origin_count = 0u;
  for (uint i = 0u; i < n; ++i) {
    if (at_origin(cb + i)) {
      if (origin == PC_NONE) origin = i;
      ++origin_count;
    }
  }
  if (bx == 0.0 && by == 0.0) {
    if (origin != PC_NONE) {
      w[origin] = 1.0;
    } else {
      precise float share = div_d2(1.0, float(n));
      for (uint i = 0u; i < n; ++i) w[i] = share;
    }
    return;
  }
  if (origin_count > 1u) return;

  uint a = PC_NONE;
  uint b = PC_NONE;
  float best_a = 0.0;
  float best_b = 0.0;
  for (uint i = 0u; i < n; ++i) {
    if (at_origin(cb + i)) continue;
    float px = blend_children[cb + i].position_x;
    float py = blend_children[cb + i].position_y;
    precise float len2 = px * px + py * py;
    precise float inv_len = div_d2(1.0, sqrt_f(len2));
    precise float ux = px * inv_len;
    precise float uy = py * inv_len;
    precise float d = ux * bx + uy * by;
    precise float cr = ux * by - uy * bx;
    if (cr > 0.0) {
      if (a == PC_NONE || d > best_a) { a = i; best_a = d; }
    } else {
      if (b == PC_NONE || d > best_b) { b = i; best_b = d; }
    }
  }
  precise float center = 1.0;
  precise float wa = 0.0;
  precise float wb = 0.0;
  if (a != PC_NONE && b != PC_NONE) {
    float ax = blend_children[cb + a].position_x, ay = blend_children[cb + a].position_y;
    float qx = blend_children[cb + b].position_x, qy = blend_children[cb + b].position_y;
    precise float det = qy * ax - qx * ay;
    if (det != 0.0) {
      precise float na = qy * bx - qx * by;
      wa = div_d2(na, det);
      precise float nb = ax * by - ay * bx;
      wb = div_d2(nb, det);
      center = 1.0 - wa - wb;
      if (center < 0.0) {
        center = 0.0;
        precise float s = wa + wb;
        wa = div_d2(wa, s);
        wb = div_d2(wb, s);
      } else if (center > 1.0) {
        center = 1.0;
        wa = 0.0;
        wb = 0.0;
      }
    }
  }
  if (a != PC_NONE) { precise float v = w[a] + wa; w[a] = v; }
  if (b != PC_NONE) { precise float v = w[b] + wb; w[b] = v; }
  if (origin != PC_NONE) {
    precise float v = w[origin] + center;
    w[origin] = v;
  } else {
    precise float share = div_d2(center, float(n));
    for (uint i = 0u; i < n; ++i) { precise float v = w[i] + share; w[i] = v; }
  }
}

void nearest_child(uint cb, uint n, float bx, float by, inout float w[kMaxChildren]) {
  uint best = 0u;
  float best_d = 0.0;
  for (uint i = 0u; i < n; ++i) {
    precise float dx = bx - blend_children[cb + i].position_x;
    precise float dy = by - blend_children[cb + i].position_y;
    precise float d = dx * dx + dy * dy;
    if (i == 0u || d < best_d) { best = i; best_d = d; }
  }
  for (uint i = 0u; i < n; ++i) w[i] = 0.0;
  w[best] = 1.0;
}

void normalize_or_nearest(uint cb, uint n, float bx, float by, inout float w[kMaxChildren]) {
  precise float sum = 0.0;
  for (uint i = 0u; i < n; ++i) sum += w[i];
  if (sum > 0.0) {
    for (uint i = 0u; i < n; ++i) { precise float v = div_d2(w[i], sum); w[i] = v; }
  } else {
    nearest_child(cb, n, bx, by, w);
  }
}

void blend_weights_freeform_cartesian(uint cb, uint n, float bx, float by, inout float w[kMaxChildren]) {
  if (n == 0u) return;
  for (uint i = 0u; i < n; ++i) {
    precise float ox = bx - blend_children[cb + i].position_x;
    precise float oy = by - blend_children[cb + i].position_y;
    float h = 1.0;
    for (uint j = 0u; j < n; ++j) {
      if (j == i) continue;
      precise float vx = blend_children[cb + j].position_x - blend_children[cb + i].position_x;
      precise float vy = blend_children[cb + j].position_y - blend_children[cb + i].position_y;
      precise float len2 = vx * vx + vy * vy;
      if (len2 == 0.0) continue;
      precise float dot_ov = ox * vx + oy * vy;
      precise float term = 1.0 - div_d2(dot_ov, len2);
      h = min_f(h, term);
    }
    w[i] = h > 0.0 ? h : 0.0;
  }
  normalize_or_nearest(cb, n, bx, by, w);
}

float signed_angle(float ax, float ay, float cx, float cy) {
  if ((ax == 0.0 && ay == 0.0) || (cx == 0.0 && cy == 0.0)) return 0.0;
  precise float y = ax * cy - ay * cx;
  precise float x = ax * cx + ay * cy;
  return atan2_f(y, x);
}

void blend_weights_freeform_directional(uint cb, uint n, float bx, float by, inout float w[kMaxChildren]) {
  if (n == 0u) return;
  precise float r = sqrt_f(bx * bx + by * by);
  bool b_zero = bx == 0.0 && by == 0.0;
  for (uint i = 0u; i < n; ++i) {
    float pix = blend_children[cb + i].position_x;
    float piy = blend_children[cb + i].position_y;
    precise float ri = sqrt_f(pix * pix + piy * piy);
    bool i_zero = pix == 0.0 && piy == 0.0;
    float theta_ib = signed_angle(pix, piy, bx, by);
    precise float h = 1.0 - div_d2(abs_f(theta_ib), kPi);
    for (uint j = 0u; j < n; ++j) {
      if (j == i) continue;
      float pjx = blend_children[cb + j].position_x;
      float pjy = blend_children[cb + j].position_y;
      precise float rj = sqrt_f(pjx * pjx + pjy * pjy);
      bool j_zero = pjx == 0.0 && pjy == 0.0;
      precise float rsum = ri + rj;
      if (rsum == 0.0) continue;
      precise float s = div_d2(2.0, rsum);
      float vij_x = signed_angle(pix, piy, pjx, pjy);
      precise float vij_y = (rj - ri) * s;
      float vio_x = theta_ib;
      precise float vio_y = (r - ri) * s;
      if (i_zero) {
        vij_x = signed_angle(pjx, pjy, bx, by);
        vio_x = 0.0;
      } else if (j_zero) {
        vij_x = theta_ib;
        vio_x = theta_ib;
      } else if (vij_x == 0.0 || b_zero) {
        vio_x = vij_x;
      }
      precise float len2 = vij_x * vij_x + vij_y * vij_y;
      if (len2 == 0.0) continue;
      precise float dot_v = vio_x * vij_x + vio_y * vij_y;
      precise float term = 1.0 - div_d2(dot_v, len2);
      h = min_f(h, term);
    }
    w[i] = h > 0.0 ? h : 0.0;
  }
  normalize_or_nearest(cb, n, bx, by, w);
}

void blend_weights_direct(float values[kMaxChildren], uint n, bool normalized, inout float w[kMaxChildren]) {
  precise float sum = 0.0;
  for (uint i = 0u; i < n; ++i) {
    w[i] = values[i];
    sum += values[i];
  }
  if (normalized && sum != 0.0)
    for (uint i = 0u; i < n; ++i) { precise float v = div_d2(values[i], sum); w[i] = v; }
}

// ---- motion_eval.cpp ---------------------------------------------------------------------------------
struct MotionLeaf {
  uint clip;
  float weight;
  float sign;
  float offset;
};

// MotionEval storage: slot 0 = current instance, 1 = destination instance, 2 = scratch. Global
// (not passed by value) so that no function copies 64 leaves.
const uint ME_CUR = 0u;
const uint ME_DST = 1u;
const uint ME_TMP = 2u;
// Which motion (kind, index) each slot holds, PC_NONE for none: an evaluation is a pure function
// of the motion and the update's parameter snapshot (P7), so write_pose and the synced layers reuse
// the slot update_layer filled instead of walking the same tree again (as cpu::MotionSlots).
struct MotionSlot {
  uint kind;
  uint index;
  uint count;  // leaves
  float duration;
};
MotionSlot g_me[3];
MotionLeaf g_leaves[3u * kMaxLeaves];  // slot m's at m * kMaxLeaves
// Through constant indices only (see kSelectMax): the slots always, the leaves where few.
MotionSlot slot_at(uint m) {
  MotionSlot r = g_me[0];
  [[unroll]] for (uint a = 1u; a < 3u; ++a)
    if (a == m) r = g_me[a];
  return r;
}
void set_slot(uint m, MotionSlot s) {
  [[unroll]] for (uint a = 0u; a < 3u; ++a)
    if (a == m) g_me[a] = s;
}
MotionLeaf leaf_at(uint m, uint i) {
  uint k = m * kMaxLeaves + i;
  if (3u * kMaxLeaves > kSelectMax) return g_leaves[k];
  MotionLeaf r = g_leaves[0];
  [[unroll]] for (uint j = 1u; j < 3u * kMaxLeaves; ++j)
    if (j == k) r = g_leaves[j];
  return r;
}
void set_leaf(uint m, uint i, MotionLeaf v) {
  uint k = m * kMaxLeaves + i;
  if (3u * kMaxLeaves > kSelectMax) {
    g_leaves[k] = v;
    return;
  }
  [[unroll]] for (uint j = 0u; j < 3u * kMaxLeaves; ++j)
    if (j == k) g_leaves[j] = v;
}

struct Frame {
  uint node;
  uint next;
  float weight;
  float sign;
  float offset;
  float time_scale;
  float acc;
  float wsum;
};


void node_weights(uint node_index, inout float w[kMaxChildren]) {
  BakedBlendNode node = blend_nodes[node_index];
  uint cb = node.first_child;
  uint n = node.child_count;
  float x = parameter_value(node.parameter_x);
  float y = parameter_value(node.parameter_y);
  if (node.type == BLEND_1D) {
    blend_weights_1d(cb, n, x, w);
  } else if (uses(SM_FEATURE_BLEND_2D) && node.type == BLEND_SIMPLE_DIRECTIONAL_2D) {
    blend_weights_simple_directional(cb, n, x, y, w);
  } else if (uses(SM_FEATURE_BLEND_2D) && node.type == BLEND_FREEFORM_DIRECTIONAL_2D) {
    blend_weights_freeform_directional(cb, n, x, y, w);
  } else if (uses(SM_FEATURE_BLEND_2D) && node.type == BLEND_FREEFORM_CARTESIAN_2D) {
    blend_weights_freeform_cartesian(cb, n, x, y, w);
  } else if (uses(SM_FEATURE_BLEND_DIRECT)) {
    float values[kMaxChildren];
    for (uint i = 0u; i < n; ++i) values[i] = parameter_value(blend_children[cb + i].direct_parameter);
    blend_weights_direct(values, n, (node.flags & BLEND_FLAG_NORMALIZED) != 0u, w);
  }
}

// Child weights of every blend node of the rig at this update's parameter snapshot (P7: the
// parameters do not change during the update, so each node's weights are the same wherever
// evaluate_motion meets it). Computed once per unit, at one place (compute_node_weights): for
// every node up front, or (kLazyBlendWeights) where the walk first enters it; then read by the walk.
uint g_wbase;  // unit * blend_child_count
float child_weight(uint node_first_child, uint i) {
  if (kPrivateWeights > 0u) return bw_at(node_first_child + i);
  return blend_weights[g_wbase + node_first_child + i];
}

void compute_node_weights(uint nd) {
  float w[kMaxChildren];
  node_weights(nd, w);
  uint first = blend_nodes[nd].first_child;
  uint count = blend_nodes[nd].child_count;
  uint bound = kMaxChildren <= kSelectMax ? kMaxChildren : count;  // constant where small
  [[unroll]] for (uint i = 0u; i < bound; ++i) {
    if (i < count) {
      if (kPrivateWeights > 0u)
        set_bw(first + i, w[i]);
      else
        blend_weights[g_wbase + first + i] = w[i];
    }
  }
}

// StateMachineShape::lazy_weights (on request, rigs of at most 32 blend nodes): a node's weights
// are computed where evaluate_motion first enters it (as cpu::push_frame), so a unit pays for the
// trees of its current and destination states, not every tree of the controller. Off by default:
// on dense64 it measured slower (119 registers against 80 on an H200). With it off, this shape of
// the code (compute_node_weights called from two sites, one dead) is also how NVIDIA's compiler
// (driver 580) builds the update best, as with div_d2: 80 registers and a 50,048-byte binary
// against 98 and 53,888 with the loop body inline, 0.86x the pass's time within the tick on an
// H100 (2026-12-24, docs/performance.md).
layout(constant_id = 10) const bool kLazyBlendWeights = false;
uint g_weights_done;  // kLazyBlendWeights: bit nd set once node nd's weights are computed this update

void compute_blend_weights() {
  if (kLazyBlendWeights) {
    g_weights_done = 0u;
    return;
  }
  for (uint nd = 0u; nd < pc.blend_node_count; ++nd) compute_node_weights(nd);
}

void ensure_node_weights(uint nd) {
  if (!kLazyBlendWeights || (g_weights_done & (1u << nd)) != 0u) return;
  g_weights_done |= 1u << nd;
  compute_node_weights(nd);
}

Frame g_stack[kMaxFrames];

void push_frame(inout uint depth, uint node, float weight, float sign, float offset, float time_scale) {
  uint d = frame_slot(depth++);
  g_stack[d].node = node;
  g_stack[d].next = 0u;
  g_stack[d].weight = weight;
  g_stack[d].sign = sign;
  g_stack[d].offset = offset;
  g_stack[d].time_scale = time_scale;
  g_stack[d].acc = 0.0;
  g_stack[d].wsum = 0.0;
}

// Writes slot `m`. The frame push is deferred to the top of the loop so that the node weights
// are computed at one place (same operations, same order as the C++ recursion-free walk).
void evaluate_motion(uint kind, uint index, uint m) {
  MotionSlot ms = MotionSlot(kind, index, 0u, 1.0);
  if (kind == MOTION_CLIP) {
    set_leaf(m, 0u, MotionLeaf(index, 1.0, 1.0, 0.0));
    ms.count = 1u;
    ms.duration = clips[index].duration;
    set_slot(m, ms);
    return;
  }
  if (kind != MOTION_BLEND_TREE) {
    set_slot(m, ms);
    return;
  }

  uint depth = 0u;
  bool push = true;
  uint p_node = index;
  float p_weight = 1.0, p_sign = 1.0, p_offset = 0.0, p_ts = 1.0;
  float duration = 1.0;
  for (;;) {
    if (push) {
      push_frame(depth, p_node, p_weight, p_sign, p_offset, p_ts);
      ensure_node_weights(p_node);  // before the first child_weight of the node (kLazyBlendWeights)
      push = false;
    }
    uint fi = frame_slot(depth - 1u);
    BakedBlendNode node = blend_nodes[g_stack[fi].node];
    if (g_stack[fi].next == node.child_count) {
      precise float len = g_stack[fi].acc;
      if (uses(SM_FEATURE_BLEND_DIRECT) && node.type == BLEND_DIRECT)
        len = g_stack[fi].wsum > 0.0 ? div_d2(g_stack[fi].acc, g_stack[fi].wsum) : node.fallback_duration;
      float ts = g_stack[fi].time_scale;
      --depth;
      // Trees of one frame (no child trees: kMaxFrames 1) always end at the root, so the compiler
      // drops the parent's update and its division.
      if (depth == 0u || kMaxFrames == 1u) {
        duration = len;
        break;
      }
      uint pi = frame_slot(depth - 1u);
      precise float q = div_d2(len, ts);
      uint parent_first = blend_nodes[g_stack[pi].node].first_child;
      precise float acc = g_stack[pi].acc + child_weight(parent_first, g_stack[pi].next - 1u) * abs_f(q);
      g_stack[pi].acc = acc;
      continue;
    }
    uint i = g_stack[fi].next++;
    BakedBlendChild c = blend_children[node.first_child + i];
    float wi = child_weight(node.first_child, i);
    precise float wsum = g_stack[fi].wsum + wi;
    g_stack[fi].wsum = wsum;
    if (wi == 0.0) continue;
    precise float eff = g_stack[fi].weight * wi;
    float sign = c.time_scale < 0.0 ? -g_stack[fi].sign : g_stack[fi].sign;
    precise float offset = g_stack[fi].offset + c.cycle_offset;
    if (c.motion_kind == MOTION_CLIP) {
      precise float acc = g_stack[fi].acc + wi * c.fixed_length;  // |duration / time_scale|, baked
      g_stack[fi].acc = acc;
      uint n = ms.count;
      if (n < STATE_MAX_LEAVES && n < kMaxLeaves) {
        set_leaf(m, n, MotionLeaf(c.motion_index, eff, sign, offset));
        ms.count = n + 1u;
      }
    } else if (c.motion_kind == MOTION_BLEND_TREE && depth < BLEND_MAX_DEPTH && depth < kMaxFrames) {
      push = true;
      p_node = c.motion_index;
      p_weight = eff;
      p_sign = sign;
      p_offset = offset;
      p_ts = c.time_scale;
    } else {
      precise float acc = g_stack[fi].acc + wi * c.fixed_length;  // |1 / time_scale|, baked
      g_stack[fi].acc = acc;
    }
  }
  ms.duration = duration > 0.0 ? duration : 1.0;
  set_slot(m, ms);
}

// The slot holding motion (kind, index): one that already does, else ME_TMP evaluated now. The
// slot is valid until the next evaluation into it.
uint motion_slot(uint kind, uint index) {
  uint found = PC_NONE;
  [[unroll]] for (uint m = 0u; m < 3u; ++m)
    if (found == PC_NONE && g_me[m].kind == kind && g_me[m].index == index) found = m;
  if (found != PC_NONE) return found;
  evaluate_motion(kind, index, ME_TMP);
  return ME_TMP;
}

void clear_motion_slot(uint m) {
  set_slot(m, MotionSlot(PC_NONE, PC_NONE, 0u, 1.0));
}

// ---- state_machine_stage.cpp ----------------------------------------------------------------------
struct InstanceTimes {
  float tau;
  float tau_prev;
  bool has_prev;
  bool looping;
};

// Conditions (C1-C6)
bool condition_passes(BakedCondition c) {
  float v = parameter_value(c.parameter);
  if (c.mode == COND_IF) return v != 0.0;
  if (c.mode == COND_IF_NOT) return v == 0.0;
  if (c.mode == COND_GREATER) return v > c.threshold;
  if (c.mode == COND_LESS) return v < c.threshold;
  if (c.mode == COND_EQUALS) return v == c.threshold;
  if (c.mode == COND_NOT_EQUAL) return v != c.threshold;
  return false;
}

bool conditions_pass(uint first, uint count) {
  for (uint i = 0u; i < count; ++i)
    if (!condition_passes(conditions[first + i])) return false;
  return true;
}

void consume_triggers(uint first, uint count) {
  for (uint i = 0u; i < count; ++i) {
    BakedCondition c = conditions[first + i];
    if (c.param_type != PARAM_TRIGGER || c.mode == COND_IF_NOT) continue;
    if (kPrivateConsumedWords > 0u)
      g_consumed[consumed_word(c.parameter)] |= 1u << (c.parameter & 31u);
    else
      consumed[g_pbase + c.parameter] = 1u;
  }
}

bool was_consumed(uint p) {
  if (kPrivateConsumedWords > 0u) return (g_consumed[consumed_word(p)] & (1u << (p & 31u))) != 0u;
  return consumed[g_pbase + p] != 0u;
}

// Routing (SM1-SM4)
struct Route {
  uint state;
  uint routings[ROUTING_MAX_HOPS];
  uint routing_count;
};

bool routing_passes(BakedRouting r) {
  return (r.flags & TRANS_IGNORED) == 0u && conditions_pass(r.first_condition, r.condition_count);
}

bool resolve_route(uint kind_in, uint index_in, inout Route route) {
  uint kind = kind_in;
  uint index = index_in;
  route.routing_count = 0u;
  for (uint hop = 0u; hop <= ROUTING_MAX_HOPS; ++hop) {
    if (kind == TARGET_STATE) {
      route.state = index;
      return true;
    }
    if (hop == ROUTING_MAX_HOPS) break;
    BakedMachine m = machines[index];
    uint first = 0u;
    uint count = 0u;
    uint fallback_kind = TARGET_STATE;
    uint fallback_index = m.default_state;
    if (kind == TARGET_MACHINE) {
      first = m.first_entry;
      count = m.entry_count;
      if (m.default_state == PC_NONE) fallback_kind = PC_NONE;
    } else {
      if (m.parent == PC_NONE) {
        kind = TARGET_MACHINE;
        continue;
      }
      first = m.first_exit_routing;
      count = m.exit_routing_count;
      fallback_kind = TARGET_MACHINE;
      fallback_index = m.parent;
    }
    bool picked = false;
    for (uint i = 0u; i < count; ++i) {
      BakedRouting r = routings[first + i];
      if (!routing_passes(r)) continue;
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

// Exit time (T5, T6)
bool exit_time_crossed(float e, InstanceTimes t) {
  if (!t.has_prev) return false;
  float a = t.tau_prev;
  float b = t.tau;
  if (a == b) return false;
  bool forward = b > a;
  if (t.looping && e < 1.0) {
    precise float ae = a - e;
    float k0 = floor_f(ae);
    for (int d = -1; d <= 1; ++d) {
      precise float m = k0 + float(d) + e;
      if (forward ? (a < m && m <= b) : (b <= m && m < a)) return true;
    }
    return false;
  }
  return forward ? (a < e && e <= b) : (b <= e && e < a);
}

// State time (S1-S7)
float state_speed(BakedState s) {
  float mult = s.speed_parameter != PC_NONE ? parameter_value(s.speed_parameter) : 1.0;
  precise float r = s.speed * mult;
  return r;
}

float state_cycle_offset(BakedState s) {
  return s.cycle_offset_parameter != PC_NONE ? parameter_value(s.cycle_offset_parameter) : s.cycle_offset;
}

float state_length(uint layer, uint state, float own_length) {
  precise float len = own_length;
  if (!uses(SM_FEATURE_SYNCED_LAYERS)) return len;
  for (uint k = 0u; k < pc.layer_count; ++k) {
    BakedLayer L = layers[k];
    if (L.synced_layer != layer || (L.flags & LAYER_FLAG_SYNC_AFFECTS_TIMING) == 0u) continue;
    uint base = L.first_synced_motion + 2u * state;
    uint m = motion_slot(synced_motions[base], synced_motions[base + 1u]);
    float w = g_ls[layer_slot(k)].weight;
    len = (1.0 - w) * len + w * slot_at(m).duration;
  }
  return len;
}

float state_length_now(uint layer, uint state) {
  BakedState s = states[state];
  float own = slot_at(motion_slot(s.motion_kind, s.motion_index)).duration;
  return state_length(layer, state, own);
}

void advance_instance(BakedState s, float len, inout float tau, inout float tau_prev, inout uint flags, uint is_new,
                      uint has_prev) {
  if ((flags & is_new) != 0u) {
    flags &= ~is_new;
  } else {
    flags |= has_prev;
  }
  tau_prev = tau;
  if (s.time_parameter != PC_NONE) {
    tau = parameter_value(s.time_parameter);
  } else {
    precise float step = pc.dt * state_speed(s);
    precise float t = tau + div_d2(step, len);
    tau = t;
  }
}

float leaf_phase(BakedClip clip, MotionLeaf leaf, float tau, float state_offset) {
  precise float r = leaf.sign * tau + state_offset + leaf.offset + clip.cycle_offset;
  return r;
}

float clip_time(BakedClip clip, float phase) {
  float f = (clip.flags & CLIP_FLAG_LOOP) != 0u ? frac_f(phase) : clamp_f(phase, 0.0, 1.0);
  precise float r = clip.start_time + f * clip.duration;
  return r;
}

// Events (E2-E6): appended to the compact list, which lives in host-visible memory, with this
// unit's running rank + 1: the host takes the entries up to the first rank of 0 (it zeroes the
// ranks it read), so that no copy and no count need follow the pass (GpuStateMachine::finish).
void fire(uint kind, uint layer, uint state, uint clip, uint event_index, float weight, float layer_weight) {
  uint at = atomicAdd(fired_count, 1u);
  if (at < pc.event_capacity) {
    fired[at] = FiredEvent(g_unit, kind, layer, state, clip, event_index, weight, layer_weight);
    fired_seq[at] = g_seq + 1u;
  }
  ++g_seq;
}

void clip_events(uint layer, uint state, uint clip_index, float a_in, float b_in, bool first, float weight,
                 float layer_weight) {
  BakedClip clip = clips[clip_index];
  if (clip.event_count == 0u) return;
  float a = a_in;
  float b = b_in;
  bool forward = b >= a;
  bool loop = (clip.flags & CLIP_FLAG_LOOP) != 0u;
  if (!loop) {
    a = clamp_f(a, 0.0, 1.0);
    b = clamp_f(b, 0.0, 1.0);
  }
  float k_first = loop ? floor_f(a) : 0.0;
  precise float span_d = (loop ? floor_f(b) : 0.0) - k_first;
  float span = abs_f(span_d);
  uint loops = span < float(EVENT_MAX_LOOPS) ? uint(span) : EVENT_MAX_LOOPS;
  float step = forward ? 1.0 : -1.0;
  uint n = clip.event_count;
  for (uint i = 0u; i <= loops; ++i) {
    precise float k = k_first + step * float(i);
    for (uint j = 0u; j < n; ++j) {
      uint ei = clip.first_event + (forward ? j : n - 1u - j);
      precise float e = k + (events[ei].time - clip.start_time) * clip.inv_duration;
      bool hit = forward ? ((first ? a <= e : a < e) && e <= b) : ((first ? e <= a : e < a) && e >= b);
      if (hit) fire(FIRED_ANIMATION_EVENT, layer, state, clip_index, ei, weight, layer_weight);
    }
  }
}

void instance_events(uint layer, uint state, uint m, float tau_prev, float tau, bool has_prev,
                     float instance_weight, float layer_weight) {
  if (!uses(SM_FEATURE_CLIP_EVENTS)) return;
  float state_offset = state_cycle_offset(states[state]);
  uint count = slot_at(m).count;
  for (uint i = 0u; i < kMaxLeaves; ++i) {  // (count <= kMaxLeaves; a constant bound unrolls)
    if (i >= count) break;
    MotionLeaf leaf = leaf_at(m, i);
    precise float w = instance_weight * leaf.weight;
    if (w <= 0.0) continue;
    BakedClip clip = clips[leaf.clip];
    clip_events(layer, state, leaf.clip, leaf_phase(clip, leaf, tau_prev, state_offset),
                leaf_phase(clip, leaf, tau, state_offset), !has_prev, w, layer_weight);
  }
}

// Contributors (Q1): `out_base` = first contributor slot of the layer within the unit.
void emit_contributors(uint state, uint m, float tau, float instance_weight, uint out_base, inout uint count,
                       uint capacity) {
  BakedState s = states[state];
  float state_offset = state_cycle_offset(s);
  uint flags = (s.flags & STATE_WRITE_DEFAULTS) != 0u ? CONTRIB_WRITE_DEFAULTS : 0u;
  uint leaves = slot_at(m).count;
  for (uint i = 0u; i < kMaxLeaves; ++i) {
    if (i >= leaves) break;
    MotionLeaf leaf = leaf_at(m, i);
    precise float w = instance_weight * leaf.weight;
    if (w == 0.0 || count >= capacity) continue;
    BakedClip clip = clips[leaf.clip];
    store_contributor(out_base + count++,
                      Contributor(leaf.clip, clip_time(clip, leaf_phase(clip, leaf, tau, state_offset)), w, flags));
  }
}

// MotionSource: synced_base == PC_NONE for the states' own motions, else a synced layer's.
// Returns the slot that holds the evaluation.
uint motion_eval_of(uint synced_base, uint state) {
  uint kind, index;
  if (synced_base == PC_NONE) {
    kind = states[state].motion_kind;
    index = states[state].motion_index;
  } else {
    uint base = synced_base + 2u * state;
    kind = synced_motions[base];
    index = synced_motions[base + 1u];
  }
  return motion_slot(kind, index);
}

void write_pose(LayerState ls, uint synced_base, bool capture, uint out_base, uint capacity, uint layer_index) {
  uint count = 0u;
  LayerPoseRequest req;
  req.flags = capture ? LAYER_POSE_CAPTURE_FROZEN : 0u;
  req.frozen_weight = 0.0;
  req.layer_weight = ls.weight;
  if ((ls.flags & LAYER_STATE_STARTED) != 0u) {
    bool in_tr = (ls.flags & LAYER_STATE_IN_TRANSITION) != 0u;
    float p = ls.progress;
    if ((ls.flags & LAYER_STATE_FROM_FROZEN) != 0u) {
      req.flags |= LAYER_POSE_USE_FROZEN;
      precise float fw = 1.0 - p;
      req.frozen_weight = fw;
    }
    // Source (unless frozen), then destination: one evaluation site for both.
    [[dont_unroll]] for (uint inst = 0u; inst < 2u; ++inst) {
      if (inst == 0u ? (ls.flags & LAYER_STATE_FROM_FROZEN) != 0u : !in_tr) continue;
      uint st = inst == 0u ? ls.current_state : ls.dst_state;
      uint m = motion_eval_of(synced_base, st);
      precise float iw = inst == 0u ? (in_tr ? 1.0 - p : 1.0) : p;
      emit_contributors(st, m, inst == 0u ? ls.tau : ls.dst_tau, iw, out_base, count, capacity);
    }
  }
  req.contributor_count = count;
  store_pose_request(layer_index, req);
}

// Choosing (T1-T8, I2-I5)
struct Choice {
  uint transition;
  Route route;
};

bool candidate_passes(uint ti, bool has_times, InstanceTimes times, uint self_state, uint active_dst, inout Route route) {
  BakedTransition t = transitions[ti];
  if ((t.flags & TRANS_IGNORED) != 0u) return false;
  if ((t.flags & TRANS_HAS_EXIT_TIME) != 0u) {
    if (!has_times || !exit_time_crossed(t.exit_time, times)) return false;
  }
  if (!conditions_pass(t.first_condition, t.condition_count)) return false;
  if (!uses(SM_FEATURE_SUB_MACHINES)) {  // every target is a state: resolve_route's first hop
    route.state = t.target_index;
    route.routing_count = 0u;
  } else if (!resolve_route(t.target_kind, t.target_index, route)) {
    return false;
  }
  if ((t.flags & TRANS_FROM_ANY_STATE) != 0u && (t.flags & TRANS_CAN_TRANSITION_TO_SELF) == 0u && route.state == self_state)
    return false;
  if (active_dst != PC_NONE && route.state == active_dst) return false;
  return true;
}

bool scan_list(uint first, uint count, uint limit, uint exclude, bool has_times, InstanceTimes times, uint self_state,
               uint active_dst, inout Choice c) {
  for (uint i = 0u; i < count && i < limit; ++i) {
    if (first + i == exclude) continue;
    if (candidate_passes(first + i, has_times, times, self_state, active_dst, c.route)) {
      c.transition = first + i;
      return true;
    }
  }
  return false;
}

InstanceTimes times_of(uint state, float tau, float tau_prev, uint flags, uint has_prev_bit) {
  return InstanceTimes(tau, tau_prev, (flags & has_prev_bit) != 0u, (states[state].flags & STATE_LOOPING) != 0u);
}

// One layer
struct LayerPass {
  LayerState pre;
  bool advanced;
  bool captured;
};

LayerPass g_passes[kMaxLayers];

void enter_instance_events(uint layer, uint state, float layer_weight) {
  fire(FIRED_STATE_ENTER, layer, state, PC_NONE, PC_NONE, 0.0, layer_weight);
}
void exit_instance_events(uint layer, uint state, float layer_weight) {
  fire(FIRED_STATE_EXIT, layer, state, PC_NONE, PC_NONE, 0.0, layer_weight);
}

// U2 for layer l on g_ls[l]; the pass record goes to g_passes[l].
void update_layer(uint l) {
  BakedLayer layer = layers[l];
  uint li = layer_slot(l);
  LayerState ls = g_ls[li];
  g_passes[li].advanced = false;
  g_passes[li].captured = false;

  if ((ls.flags & LAYER_STATE_STARTED) == 0u) {
    Route route;
    if (resolve_route(TARGET_MACHINE, layer.root_machine, route)) {
      for (uint i = 0u; i < route.routing_count; ++i) {
        BakedRouting r = routings[route.routings[i]];
        consume_triggers(r.first_condition, r.condition_count);
      }
      ls.current_state = route.state;
      ls.tau = 0.0;
      ls.tau_prev = 0.0;
      ls.flags = LAYER_STATE_STARTED | LAYER_STATE_CUR_NEW;
      ls.transition = PC_NONE;
      ls.dst_state = PC_NONE;
      ls.progress = 0.0;
      enter_instance_events(l, route.state, ls.weight);
    }
    g_passes[li].pre = ls;
    g_ls[li] = ls;
    return;
  }

  // U2.1
  bool frozen = (ls.flags & LAYER_STATE_FROM_FROZEN) != 0u;
  bool in_tr = (ls.flags & LAYER_STATE_IN_TRANSITION) != 0u;
  clear_motion_slot(ME_CUR);
  clear_motion_slot(ME_DST);
  [[dont_unroll]] for (uint inst = 0u; inst < 2u; ++inst) {  // current (unless frozen), then destination
    if (inst == 0u ? frozen : !in_tr) continue;
    uint st = inst == 0u ? ls.current_state : ls.dst_state;
    BakedState s = states[st];
    evaluate_motion(s.motion_kind, s.motion_index, inst);
    float len = state_length(l, st, slot_at(inst).duration);
    if (inst == 0u) {
      advance_instance(s, len, ls.tau, ls.tau_prev, ls.flags, LAYER_STATE_CUR_NEW, LAYER_STATE_CUR_HAS_PREV);
    } else {
      advance_instance(s, len, ls.dst_tau, ls.dst_tau_prev, ls.flags, LAYER_STATE_DST_NEW, LAYER_STATE_DST_HAS_PREV);
    }
  }
  g_passes[li].advanced = true;

  // U2.2
  bool cur_is_dst_eval = false;
  if (in_tr) {
    BakedTransition t = transitions[ls.transition];
    if (frozen) {
      precise float p = ls.progress + div_d2(pc.dt, ls.frozen_duration);
      ls.progress = ls.frozen_duration > 0.0 ? p : 1.0;
    } else if ((t.flags & TRANS_FIXED_DURATION) != 0u) {
      precise float p = ls.progress + div_d2(pc.dt, t.duration);
      ls.progress = t.duration > 0.0 ? p : 1.0;
    } else {
      precise float d = ls.tau - ls.tau_prev;
      precise float p = ls.progress + div_d2(abs_f(d), t.duration);
      ls.progress = t.duration > 0.0 ? p : 1.0;
    }
    if (ls.progress >= 1.0) {
      if (!frozen) exit_instance_events(l, ls.current_state, ls.weight);
      ls.current_state = ls.dst_state;
      ls.tau = ls.dst_tau;
      ls.tau_prev = ls.dst_tau_prev;
      uint f = ls.flags & ~(LAYER_STATE_CUR_NEW | LAYER_STATE_CUR_HAS_PREV | LAYER_STATE_DST_NEW |
                            LAYER_STATE_DST_HAS_PREV | LAYER_STATE_IN_TRANSITION | LAYER_STATE_FROM_FROZEN);
      if ((ls.flags & LAYER_STATE_DST_HAS_PREV) != 0u) f |= LAYER_STATE_CUR_HAS_PREV;
      if ((ls.flags & LAYER_STATE_DST_NEW) != 0u) f |= LAYER_STATE_CUR_NEW;
      ls.flags = f;
      ls.transition = PC_NONE;
      ls.dst_state = PC_NONE;
      ls.progress = 0.0;
      in_tr = false;
      cur_is_dst_eval = true;
    }
  }
  bool cur_running = (ls.flags & LAYER_STATE_FROM_FROZEN) == 0u;

  // Events: source (its evaluation is the destination's when the transition completed), then
  // destination; one call site for both.
  [[dont_unroll]] for (uint inst = 0u; inst < 2u; ++inst) {
    if (inst == 0u ? !cur_running : !in_tr) continue;
    if (inst == 0u) {
      precise float iw = in_tr ? 1.0 - ls.progress : 1.0;
      instance_events(l, ls.current_state, cur_is_dst_eval ? ME_DST : ME_CUR, ls.tau_prev, ls.tau,
                      (ls.flags & LAYER_STATE_CUR_HAS_PREV) != 0u, iw, ls.weight);
    } else {
      instance_events(l, ls.dst_state, ME_DST, ls.dst_tau_prev, ls.dst_tau, (ls.flags & LAYER_STATE_DST_HAS_PREV) != 0u,
                      ls.progress, ls.weight);
    }
  }
  g_passes[li].pre = ls;

  // U2.3
  Choice choice;
  choice.transition = PC_NONE;
  choice.route.routing_count = 0u;
  choice.route.state = PC_NONE;
  uint any_first = layer.first_any_state;
  uint any_count = layer.any_state_count;
  if (!in_tr) {
    InstanceTimes cur_t = times_of(ls.current_state, ls.tau, ls.tau_prev, ls.flags, LAYER_STATE_CUR_HAS_PREV);
    BakedState s = states[ls.current_state];
    if (!scan_list(any_first, any_count, any_count, PC_NONE, true, cur_t, ls.current_state, PC_NONE, choice))
      scan_list(s.first_transition, s.transition_count, s.transition_count, PC_NONE, true, cur_t, ls.current_state,
                PC_NONE, choice);
  } else if (uses(SM_FEATURE_INTERRUPTIONS)) {  // else nothing interrupts a transition (I1, I4)
    BakedTransition t = transitions[ls.transition];
    bool any_ignores = (layer.flags & LAYER_FLAG_ANY_STATE_IGNORES_INTERRUPTION_SOURCE) != 0u;
    InstanceTimes dst_t = times_of(ls.dst_state, ls.dst_tau, ls.dst_tau_prev, ls.flags, LAYER_STATE_DST_HAS_PREV);
    bool found = false;
    if (t.interruption_source != INTERRUPT_NONE || any_ignores)
      found = scan_list(any_first, any_count, any_count, ls.transition, true, dst_t, ls.dst_state, ls.dst_state, choice);
    InstanceTimes src_t = InstanceTimes(0.0, 0.0, false, false);
    bool src_has_times = false;
    if (!frozen && ls.source_list_owner == ls.current_state) {
      src_t = times_of(ls.current_state, ls.tau, ls.tau_prev, ls.flags, LAYER_STATE_CUR_HAS_PREV);
      src_has_times = true;
    }
    uint src_first = any_first;
    uint src_count = any_count;
    if (ls.source_list_owner != PC_NONE) {
      src_first = states[ls.source_list_owner].first_transition;
      src_count = states[ls.source_list_owner].transition_count;
    }
    uint src_limit = (t.flags & TRANS_ORDERED_INTERRUPTION) != 0u ? t.list_index : src_count;
    BakedState ds = states[ls.dst_state];
    uint lists[2] = uint[2](PC_NONE, PC_NONE);
    if (t.interruption_source == INTERRUPT_SOURCE) {
      lists[0] = INTERRUPT_SOURCE;
    } else if (t.interruption_source == INTERRUPT_DESTINATION) {
      lists[0] = INTERRUPT_DESTINATION;
    } else if (t.interruption_source == INTERRUPT_SOURCE_THEN_DESTINATION) {
      lists[0] = INTERRUPT_SOURCE;
      lists[1] = INTERRUPT_DESTINATION;
    } else if (t.interruption_source == INTERRUPT_DESTINATION_THEN_SOURCE) {
      lists[0] = INTERRUPT_DESTINATION;
      lists[1] = INTERRUPT_SOURCE;
    }
    for (uint k = 0u; k < 2u && !found; ++k) {
      if (lists[k] == INTERRUPT_SOURCE)
        found = scan_list(src_first, src_count, src_limit, ls.transition, src_has_times, src_t, ls.dst_state,
                          ls.dst_state, choice);
      else if (lists[k] == INTERRUPT_DESTINATION)
        found = scan_list(ds.first_transition, ds.transition_count, ds.transition_count, ls.transition, true, dst_t,
                          ls.dst_state, ls.dst_state, choice);
    }
  }
  if (choice.transition == PC_NONE) {
    g_ls[li] = ls;
    return;
  }

  // U2.4 / T9
  BakedTransition nt = transitions[choice.transition];
  consume_triggers(nt.first_condition, nt.condition_count);
  for (uint i = 0u; i < choice.route.routing_count; ++i) {
    BakedRouting r = routings[choice.route.routings[i]];
    consume_triggers(r.first_condition, r.condition_count);
  }
  uint dest = choice.route.state;
  // Only an interruption chooses while in a transition (U2.3): without the feature the compiler
  // can then drop the frozen-pose capture and the pass record it keeps alive (g_passes[li].pre).
  if (uses(SM_FEATURE_INTERRUPTIONS) && in_tr) {
    float len_src = 0.0;
    if ((nt.flags & TRANS_FIXED_DURATION) == 0u) {
      uint owner = nt.list_owner != PC_NONE ? nt.list_owner : ls.dst_state;
      len_src = state_length_now(l, owner);
    }
    if (!frozen) exit_instance_events(l, ls.current_state, ls.weight);
    exit_instance_events(l, ls.dst_state, ls.weight);
    precise float fd = nt.duration * len_src;
    ls.frozen_duration = (nt.flags & TRANS_FIXED_DURATION) != 0u ? nt.duration : fd;
    ls.flags |= LAYER_STATE_FROM_FROZEN;
    ls.flags &= ~(LAYER_STATE_CUR_NEW | LAYER_STATE_CUR_HAS_PREV);
    g_passes[li].captured = true;
  }
  ls.flags |= LAYER_STATE_IN_TRANSITION | LAYER_STATE_DST_NEW;
  ls.flags &= ~LAYER_STATE_DST_HAS_PREV;
  ls.transition = choice.transition;
  ls.source_list_owner = nt.list_owner;
  ls.dst_state = dest;
  ls.dst_tau = nt.offset;
  ls.dst_tau_prev = nt.offset;
  ls.progress = 0.0;
  enter_instance_events(l, dest, ls.weight);
  bool immediate = (ls.flags & LAYER_STATE_FROM_FROZEN) != 0u ? !(ls.frozen_duration > 0.0) : !(nt.duration > 0.0);
  if (immediate) {
    if ((ls.flags & LAYER_STATE_FROM_FROZEN) == 0u) exit_instance_events(l, ls.current_state, ls.weight);
    ls.current_state = dest;
    ls.tau = nt.offset;
    ls.tau_prev = nt.offset;
    ls.flags = (ls.flags & ~(LAYER_STATE_IN_TRANSITION | LAYER_STATE_FROM_FROZEN | LAYER_STATE_DST_NEW |
                             LAYER_STATE_CUR_HAS_PREV)) |
               LAYER_STATE_CUR_NEW;
    ls.transition = PC_NONE;
    ls.dst_state = PC_NONE;
    g_passes[li].captured = false;
  }
  g_ls[li] = ls;
}

void main() {
  uint slot = invocation_index();
  if (slot >= pc.unit_count) return;
  g_unit = slot;
  g_pbase = slot * pc.param_count;
  g_seq = 0u;
  g_wbase = slot * pc.blend_child_count;
  for (uint m = 0u; m < 3u; ++m) clear_motion_slot(m);
  compute_blend_weights();
  uint lc = pc.layer_count;
  uint pcount = pc.param_count;
  if (kPrivateConsumedWords > 0u) {
    [[unroll]] for (uint w = 0u; w < kPrivateConsumedWords; ++w) g_consumed[w] = 0u;
  } else {
    for (uint p = 0u; p < pcount; ++p) consumed[g_pbase + p] = 0u;
  }
  [[unroll]] for (uint l = 0u; l < kMaxLayers; ++l)
    if (l < lc) g_ls[l] = load_layer_state(l);

  uint layer_offset[kMaxLayers];
  uint acc = 0u;
  [[unroll]] for (uint l = 0u; l < kMaxLayers; ++l) {
    if (l < lc) {
      layer_offset[l] = acc;
      acc += layers[l].max_contributors;
    }
  }

  // Round 0: every non-synced layer (U2, then its pose); round 1: synced layers mirror their
  // source layer with their own motions, weight and frozen pose (L8). One call site each.
  uint rounds = uses(SM_FEATURE_SYNCED_LAYERS) ? 2u : 1u;
  [[dont_unroll]] for (uint round = 0u; round < rounds; ++round) {
    for (uint l = 0u; l < lc; ++l) {
      BakedLayer layer = layers[l];
      bool synced = layer.synced_layer != PC_NONE;
      if (synced != (round == 1u)) continue;
      uint src = synced ? layer.synced_layer : l;
      uint li = layer_slot(l), si = layer_slot(src);
      float weight = g_ls[li].weight;
      uint synced_base = synced ? layer.first_synced_motion : PC_NONE;
      if (!synced) {
        update_layer(l);
      } else if (g_passes[si].advanced) {  // events of the mirrored instances with this layer's leaves
        LayerState pre = g_passes[si].pre;
        bool in_tr = (pre.flags & LAYER_STATE_IN_TRANSITION) != 0u;
        [[dont_unroll]] for (uint inst = 0u; inst < 2u; ++inst) {
          if (inst == 0u ? (pre.flags & LAYER_STATE_FROM_FROZEN) != 0u : !in_tr) continue;
          uint st = inst == 0u ? pre.current_state : pre.dst_state;
          uint m = motion_eval_of(synced_base, st);
          precise float iw = inst == 0u ? (in_tr ? 1.0 - pre.progress : 1.0) : pre.progress;
          bool has_prev = (pre.flags & (inst == 0u ? LAYER_STATE_CUR_HAS_PREV : LAYER_STATE_DST_HAS_PREV)) != 0u;
          instance_events(l, st, m, inst == 0u ? pre.tau_prev : pre.dst_tau_prev, inst == 0u ? pre.tau : pre.dst_tau,
                          has_prev, iw, weight);
        }
      }
      if (synced) {
        LayerState mirrored = g_ls[si];
        mirrored.weight = weight;
        g_ls[li] = mirrored;
      }
      LayerState basis;  // (no ?: between a block struct and a local one: glslang emits invalid SPIR-V)
      if (g_passes[si].captured) {
        basis = g_passes[si].pre;
      } else {
        basis = g_ls[si];
      }
      if (synced) basis.weight = weight;
      write_pose(basis, synced_base, g_passes[si].captured, layer_offset[li], layer.max_contributors, l);
    }
  }
  for (uint p = 0u; p < pcount; ++p)
    params_out[g_pbase + p] = was_consumed(p) ? 0u : params_in[g_pbase + p];
  [[unroll]] for (uint l = 0u; l < kMaxLayers; ++l)
    if (l < lc) store_layer_state(l, g_ls[l]);
}
