#version 450
// Pass "float curves" (dispatched with the pose pass): one invocation per (unit, float curve
// slot), the float part of cpu::evaluate_poses (server/core/runtime/cpu/pose_stage.cpp) in the
// same order of operations: per layer, Q2 weighted sum of the contributors' values (L6: a
// contributor that does not animate the curve passes the value below through; L5 additive:
// value minus the reference clip's value at its reference time; I6: a frozen pose contributes the
// value below), then composite onto the unit's value (L4 override / L5 additive; L7: masks do not
// apply to floats). Values persist across ticks like local poses (float_curves, binding 19).
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

layout(local_size_x = 64) in;

const bool kOneOverrideLayer = false;  // see pose_fused.comp
const bool kOneSegmentGroup = false;
#include "pose_sample_blend.glsl"

void main() {
  uint count = pc.float_curve_count;
  uint i = invocation_index();
  if (count == 0u || i >= pc.unit_count * count) return;
  uint unit = i / count;
  uint f = i - unit * count;
  precise float out_v = float_curves[i];
  uint slot = 0u;  // the layer's first contributor slot within the unit
  for (uint l = 0u; l < pc.layer_count; ++l) {
    BakedLayer layer = layers[l];
    LayerPoseRequest req = request_at(unit, l);
    uint first_contrib = slot;
    slot += layer.max_contributors;
    uint n = min(req.contributor_count, layer.max_contributors);
    bool has_frozen = pc.has_frozen != 0u && (req.flags & (LAYER_POSE_USE_FROZEN | LAYER_POSE_CAPTURE_FROZEN)) != 0u;
    bool use_frozen = has_frozen && (req.flags & LAYER_POSE_USE_FROZEN) != 0u;
    if (n == 0u && !use_frozen) continue;
    bool additive = layer.blending == LAYER_ADDITIVE;
    precise float acc = 0.0;
    bool first = true;
    bool written = false;
    if (use_frozen) {
      float value = additive ? 0.0 : out_v;
      acc = req.frozen_weight * value;
      first = false;
    }
    for (uint c = 0u; c < n; ++c) {
      Contributor con = contributor_at(unit, first_contrib + c);
      BakedClip clip = clips[con.clip];
      uint ci = clip.first_float_curve + f;
      bool wd = (con.flags & CONTRIB_WRITE_DEFAULTS) != 0u;
      precise float value;
      if ((channels[ci].flags & CHANNEL_FLAG_ANIMATED) != 0u || wd) {
        float v = eval_channel(ci, con.time).x;
        written = true;
        if (additive) {
          float ref = eval_channel(clips[clip.reference_clip].first_float_curve + f, clip.reference_time).x;
          value = v - ref;
        } else {
          value = v;
        }
      } else {
        value = additive ? 0.0 : out_v;
      }
      acc = first ? con.weight * value : acc + con.weight * value;
      first = false;
    }
    float w_layer = l == 0u ? 1.0 : req.layer_weight;  // L2
    if (w_layer > 0.0 && written) {
      if (additive) {
        out_v = out_v + w_layer * acc;
      } else if (w_layer >= 1.0) {
        out_v = acc;
      } else {
        out_v = pc_lerp(out_v, acc, w_layer);
      }
    }
  }
  float_curves[i] = out_v;
}
