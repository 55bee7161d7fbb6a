#version 450
// Test shader of exact_math.glsl (tests/unit/vulkan_exact_math_test.cpp): each case is
// (x bits, y bits, first guess bits, kind); kind 0: div_rn_from(x, y, guess), 1: sqrt_rn_from(x,
// guess), 2: div_rn(x, y) from the device's own `/`, 3: sqrt_f(x) from its own sqrt.
#extension GL_GOOGLE_include_directive : require

layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer CasesBuf { uvec4 cases[]; };
layout(std430, set = 0, binding = 1) writeonly buffer ResultsBuf { uint results[]; };
layout(push_constant) uniform Push { uint count; } pc;

#include "exact_math.glsl"

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= pc.count) return;
  uvec4 c = cases[i];
  float x = uintBitsToFloat(c.x), y = uintBitsToFloat(c.y), guess = uintBitsToFloat(c.z);
  float r;
  if (c.w == 0u) r = div_rn_from(x, y, guess);
  else if (c.w == 1u) r = sqrt_rn_from(x, guess);
  else if (c.w == 2u) r = div_rn(x, y);
  else r = sqrt_f(x);
  results[i] = floatBitsToUint(r);
}
