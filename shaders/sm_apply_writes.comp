#version 450
// Pass "upload": one invocation per deduplicated write of this tick (P8: the host kept the last
// write of each word): parameter words into params_in, layer weights into states_in.
#extension GL_GOOGLE_include_directive : require
#include "sm_common.glsl"

layout(local_size_x = 64) in;

void main() {
  uint i = invocation_index();
  if (i < pc.param_write_count) {
    params_in[writes[2u * i]] = writes[2u * i + 1u];
  } else if (i < pc.param_write_count + pc.weight_write_count) {
    // (unit * layer_count + layer): LayerState::weight is component 2 of the layer's word 2.
    uint at = writes[2u * i];
    uint unit = at / pc.layer_count, layer = at - unit * pc.layer_count;
    states_in_bits[4u * ((3u * layer + 2u) * pc.unit_stride + unit) + 2u] = writes[2u * i + 1u];
  }
}
