#include "core/runtime/cpu/motion_eval.h"

#include <bit>

#include "core/runtime/cpu/blend_tree_weights.h"
#include "core/runtime/math/scalar_math.h"

namespace posecast::cpu {

using namespace baked;

float parameter_value(const BakedRig& rig, const std::uint32_t* params, std::uint32_t p) {
  if (p == PC_NONE) return 0.0f;
  const uint bits = params[p];
  const uint type = rig.parameters[p].type;
  if (type == PARAM_FLOAT) return std::bit_cast<float>(bits);
  if (type == PARAM_INT) return static_cast<float>(static_cast<std::int32_t>(bits));
  return bits != 0u ? 1.0f : 0.0f;
}

namespace {

struct Frame {
  uint node;
  uint next;           // next child to visit
  float weight;        // effective weight of this node
  float sign;
  float offset;
  float time_scale;    // this node's time scale in its parent (1 for the root)
  float acc;           // sum of w_i * |d_i| (B2)
  float wsum;          // sum of w_i (Direct)
  float w[BLEND_MAX_CHILDREN];
};

void node_weights(const BakedRig& rig, const uint* params, const BakedBlendNode& node, float* w) {
  const BakedBlendChild* c = rig.blend_children.data() + node.first_child;
  const uint n = node.child_count;
  const float x = parameter_value(rig, params, node.parameter_x);
  const float y = parameter_value(rig, params, node.parameter_y);
  switch (node.type) {
    case BLEND_1D: blend_weights_1d(c, n, x, w); break;
    case BLEND_SIMPLE_DIRECTIONAL_2D: blend_weights_simple_directional(c, n, x, y, w); break;
    case BLEND_FREEFORM_DIRECTIONAL_2D: blend_weights_freeform_directional(c, n, x, y, w); break;
    case BLEND_FREEFORM_CARTESIAN_2D: blend_weights_freeform_cartesian(c, n, x, y, w); break;
    default: {
      float values[BLEND_MAX_CHILDREN];
      for (uint i = 0; i < n; ++i) values[i] = parameter_value(rig, params, c[i].direct_parameter);
      blend_weights_direct(values, n, (node.flags & BLEND_FLAG_NORMALIZED) != 0u, w);
    }
  }
}

void push_frame(const BakedRig& rig, const uint* params, Frame* stack, uint& depth, uint node, float weight,
                float sign, float offset, float time_scale) {
  Frame& f = stack[depth++];
  f.node = node;
  f.next = 0;
  f.weight = weight;
  f.sign = sign;
  f.offset = offset;
  f.time_scale = time_scale;
  f.acc = 0.0f;
  f.wsum = 0.0f;
  node_weights(rig, params, rig.blend_nodes[node], f.w);
}

}  // namespace

void evaluate_motion(const BakedRig& rig, const uint* params, uint kind, uint index, MotionEval& out) {
  out.count = 0;
  out.duration = 1.0f;  // S2: no motion
  if (kind == MOTION_CLIP) {
    out.leaves[0] = {index, 1.0f, 1.0f, 0.0f};
    out.count = 1;
    out.duration = rig.clips[index].duration;
    return;
  }
  if (kind != MOTION_BLEND_TREE) return;

  Frame stack[BLEND_MAX_DEPTH];
  uint depth = 0;
  push_frame(rig, params, stack, depth, index, 1.0f, 1.0f, 0.0f, 1.0f);
  float duration = 1.0f;
  while (depth > 0) {
    Frame& f = stack[depth - 1];
    const BakedBlendNode& node = rig.blend_nodes[f.node];
    if (f.next == node.child_count) {
      // B2: this node's duration; Direct trees divide by the weight sum.
      float len = f.acc;
      if (node.type == BLEND_DIRECT) len = f.wsum > 0.0f ? f.acc / f.wsum : node.fallback_duration;
      const float ts = f.time_scale;
      --depth;
      if (depth == 0) {
        duration = len;
        break;
      }
      Frame& parent = stack[depth - 1];
      parent.acc += parent.w[parent.next - 1] * pcmath::abs_f(len / ts);
      continue;
    }
    const uint i = f.next++;
    const BakedBlendChild& c = rig.blend_children[node.first_child + i];
    const float wi = f.w[i];
    f.wsum += wi;
    if (wi == 0.0f) continue;  // B6: not sampled; its time is implied by tau
    const float eff = f.weight * wi;
    const float sign = c.time_scale < 0.0f ? -f.sign : f.sign;
    const float offset = f.offset + c.cycle_offset;
    if (c.motion_kind == MOTION_CLIP) {
      f.acc += wi * c.fixed_length;  // |clip duration / time_scale|, baked
      if (out.count < STATE_MAX_LEAVES) out.leaves[out.count++] = {c.motion_index, eff, sign, offset};
    } else if (c.motion_kind == MOTION_BLEND_TREE && depth < BLEND_MAX_DEPTH) {
      push_frame(rig, params, stack, depth, c.motion_index, eff, sign, offset, c.time_scale);
    } else {
      f.acc += wi * c.fixed_length;  // empty child: |1 / time_scale|, 1 s like an empty state (S2), baked
    }
  }
  // Guard: a zero or negative length (e.g. all-negative Direct weights) would stall or reverse time.
  out.duration = duration > 0.0f ? duration : 1.0f;
}

}  // namespace posecast::cpu
