// pose_math.glsl — line-by-line GLSL transcription of server/core/runtime/math/pose_math.h (the
// CPU's definition of the evaluation order, branch `pose`): only +, -, *, comparisons, integer
// bit operations and fixed loops; no division, square root or transcendental function (D2);
// every result `precise` (no FMA, D1). So every device gives the CPU's bits (D4).

// pmath::inv_sqrt: 1/sqrt(x) for normal x > 0 from a first guess in the bits of x, two Newton
// steps and a correction step, as the CPU. NVIDIA's `/` and sqrt, which the shaders used until
// 2026-12-25, are not correctly rounded, and poses there differed from the CPU's in their last bits.
float inv_sqrt(float x) {
  precise float y = uintBitsToFloat(0x5f375a86u - (floatBitsToUint(x) >> 1u));
  precise float h = 0.5 * x;
  for (int k = 0; k < 2; ++k) {
    precise float hy = h * y;
    precise float t = hy * y;
    precise float u = 1.5 - t;
    y = y * u;
  }
  precise float hy = h * y;
  precise float t = hy * y;
  precise float r = 0.5 - t;
  precise float c = y * r;
  precise float o = y + c;
  return o;
}

float pc_clamp(float x, float lo, float hi) {
  // NaN-safe: a NaN input yields lo.
  float y = x > lo ? x : lo;
  return y < hi ? y : hi;
}

uint bucket_index(float t, float t0, float bucket_scale, uint bucket_count) {
  precise float x = pc_clamp((t - t0) * bucket_scale, 0.0, float(bucket_count - 1u));
  return uint(x);
}

float segment_param(float t, float t_k, float inv_dt) {
  precise float s = (t - t_k) * inv_dt;
  return pc_clamp(s, 0.0, 1.0);
}

float hermite(float a, float b, float m0, float v0, float s) {
  precise float y = ((a * s + b) * s + m0) * s + v0;
  return y;
}

// K7: q · inv_sqrt(|q|²), as pmath::quat_normalize.
vec4 quat_normalize(vec4 q) {
  precise float n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
  if (n2 > 1e-24) {
    precise float inv = inv_sqrt(n2);
    precise vec4 o = vec4(q[0] * inv, q[1] * inv, q[2] * inv, q[3] * inv);
    return o;
  }
  return vec4(0.0, 0.0, 0.0, 1.0);
}

float quat_dot(vec4 a, vec4 b) {
  precise float d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
  return d;
}

const int kSlerpTerms = 16;
// u_i = 1/(i(2i+1)), v_i = i/(2i+1), the last scaled by mu: the CPU's values (pose_math.h).
#include "core/runtime/math/slerp_series.h"
const float kSlerpU[kSlerpTerms] = float[kSlerpTerms](PC_SLERP_U_VALUES);
const float kSlerpV[kSlerpTerms] = float[kSlerpTerms](PC_SLERP_V_VALUES);

const float kSlerpMinXm1For4Terms = PC_SLERP_MIN_XM1_FOR_4_TERMS;
const float kSlerpMinXm1For8Terms = PC_SLERP_MIN_XM1_FOR_8_TERMS;

// Factors from-1 down to `to` of both series (uu = (1-s)², s²) onto acc: pmath::slerp_factor's
// loop for both factors at once, component by component the same operations.
vec2 slerp_factors(vec2 acc, vec2 uu, float xm1, int from, int to) {
  precise vec2 a = acc;
  [[unroll]] for (int i = from - 1; i >= to; --i) a = 1.0 + (kSlerpU[i] * uu - kSlerpV[i]) * xm1 * a;
  return a;
}

// slerp(q0, q1, s) on the shorter arc; not normalized (the caller normalizes, K7). The series
// runs 4, 8 or 16 factors by pmath::slerp_term_count: the blocks a form skips start it from 1.
vec4 quat_slerp(vec4 q0, vec4 q1, float s) {
  precise float x = quat_dot(q0, q1);
  float sign = 1.0;
  if (x < 0.0) {
    x = -x;
    sign = -1.0;
  }
  if (x > 1.0) x = 1.0;
  precise float xm1 = x - 1.0;
  precise vec2 u = vec2(1.0 - s, s);
  precise vec2 uu = u * u;
  vec2 acc = vec2(1.0);
  if (!(xm1 >= kSlerpMinXm1For8Terms)) acc = slerp_factors(acc, uu, xm1, kSlerpTerms, 8);
  if (!(xm1 >= kSlerpMinXm1For4Terms)) acc = slerp_factors(acc, uu, xm1, 8, 4);
  acc = slerp_factors(acc, uu, xm1, 4, 0);
  precise float c0 = u.x * acc.x;
  precise float c1 = sign * (u.y * acc.y);
  precise vec4 o;
  for (int c = 0; c < 4; ++c) o[c] = c0 * q0[c] + c1 * q1[c];
  return o;
}

// Hamilton product a ⊗ b (x,y,z,w).
vec4 quat_mul(vec4 a, vec4 b) {
  precise float x = a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1];
  precise float y = a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0];
  precise float z = a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3];
  precise float w = a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2];
  return vec4(x, y, z, w);
}

vec4 quat_conjugate(vec4 q) { return vec4(-q[0], -q[1], -q[2], q[3]); }

// Hemisphere-corrected nlerp: normalize(a·(1−w) + b'·w), b' = −b if dot(a,b) < 0 (Q3, L4).
vec4 quat_nlerp(vec4 a, vec4 b, float w) {
  float sign = quat_dot(a, b) < 0.0 ? -w : w;
  precise float wa = 1.0 - w;
  precise vec4 o;
  for (int c = 0; c < 4; ++c) o[c] = a[c] * wa + b[c] * sign;
  return quat_normalize(o);
}

// L5: pow(q, a) = nlerp(identity, q, a), hemisphere-corrected.
vec4 quat_pow_nlerp(vec4 q, float a) { return quat_nlerp(vec4(0.0, 0.0, 0.0, 1.0), q, a); }

float pc_lerp(float a, float b, float w) {
  precise float r = a * (1.0 - w) + b * w;
  return r;
}
