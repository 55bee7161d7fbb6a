// pose_math.h — the scalar float math of clip sampling and blending, written so that the GLSL
// port is a line-by-line transcription: only +, -, *, comparisons, integer bit operations and
// plain loops over fixed-size arrays; no division, square root or transcendental function (spec
// D2: GPUs round neither `/` nor sqrt correctly, so the one inverse square root, inv_sqrt, is
// built from operations every device rounds alike), no FMA (D1).
// Every function here is the *definition* of the evaluation order; SIMD code elsewhere must
// perform exactly the same operations per component.
#pragma once

#include <bit>
#include <cmath>
#include <cstdint>

#include "core/runtime/math/slerp_series.h"

namespace posecast::pmath {

// 1/sqrt(x) for normal x > 0 (D2: the pose math's one root), the same bits on every device,
// whose +, −, × and integer operations are all exact or correctly rounded (GPUs' `/` and sqrt
// are not: Vulkan allows 2.5 and 3 ulp, and NVIDIA's differ from IEEE). A first guess from the
// bits of x (the exponent halved and negated, 0x5f375a86: within 3.5 %), two Newton steps
// y·(1.5 − (x/2·y)·y), each squaring the error, and a third as a correction y + y·(0.5 − (x/2·y)·y),
// which the last rounding spoils least: within 1 ulp of 1/√x and correctly rounded for 85 % of
// x (1/sqrt(x) in two roundings: 73 %), exact where 1/√x is a power of two (x = 1 gives 1).
inline float inv_sqrt(float x) {
  const std::uint32_t i = 0x5f375a86u - (std::bit_cast<std::uint32_t>(x) >> 1);
  float y = std::bit_cast<float>(i);
  const float h = 0.5f * x;
  for (int k = 0; k < 2; ++k) y = y * (1.5f - (h * y) * y);
  return y + y * (0.5f - (h * y) * y);
}

inline float pc_clamp(float x, float lo, float hi) {
  // NaN-safe: a NaN input yields lo.
  float y = x > lo ? x : lo;
  return y < hi ? y : hi;
}

// Uniform bucket of time t in a BakedTimeGroup (K2 lookup start). Monotonic in t, so the baker
// can precompute, for every bucket, a key that is <= any t falling into it.
inline std::uint32_t bucket_index(float t, float t0, float bucket_scale, std::uint32_t bucket_count) {
  float x = pc_clamp((t - t0) * bucket_scale, 0.0f, static_cast<float>(bucket_count - 1u));
  return static_cast<std::uint32_t>(x);
}

// Normalized segment parameter s = (t - t_k) / Δ, clamped to [0,1] so that times before the
// first key give the first value (K2) and jumps (inv_dt = 0) give the later key.
inline float segment_param(float t, float t_k, float inv_dt) { return pc_clamp((t - t_k) * inv_dt, 0.0f, 1.0f); }

// K4: y = ((a*s + b)*s + m0)*s + v0.
inline float hermite(float a, float b, float m0, float v0, float s) { return ((a * s + b) * s + m0) * s + v0; }

// K7: q · inv_sqrt(|q|²), identity when |q| is ~0 (the order is part of the definition).
inline void quat_normalize(float q[4]) {
  float n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
  if (n2 > 1e-24f) {
    float inv = inv_sqrt(n2);
    q[0] = q[0] * inv;
    q[1] = q[1] * inv;
    q[2] = q[2] * inv;
    q[3] = q[3] * inv;
  } else {
    q[0] = 0.0f;
    q[1] = 0.0f;
    q[2] = 0.0f;
    q[3] = 1.0f;
  }
}

inline float quat_dot(const float a[4], const float b[4]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]; }

// Slerp weights without acos/sin (after D. Eberly, "A Fast and Accurate Algorithm for Computing
// SLERP"): sin(uθ)/sin θ = u·Π_i (1 + (u²−i²)/(i(2i+1))·(x−1)), x = cos θ ∈ [0,1], truncated
// after kSlerpTerms factors with the last one scaled by kSlerpMu (fitted: max error 3e-8 in
// double for all u, x in [0,1]). Hemisphere-corrected: q1 is negated when dot(q0,q1) < 0.
inline constexpr int kSlerpTerms = 16;
inline constexpr float kSlerpMu = 1.917f;

// Series constants u_i = 1/(i(2i+1)), v_i = i/(2i+1) (i = 1..kSlerpTerms, the last scaled by mu),
// evaluated once in float; a GLSL port copies the same float values as literals.
struct SlerpConstants {
  float u[kSlerpTerms];
  float v[kSlerpTerms];
};
inline constexpr SlerpConstants make_slerp_constants() {
  SlerpConstants k{};
  for (int i = 1; i <= kSlerpTerms; ++i) {
    const float fi = static_cast<float>(i);
    k.u[i - 1] = 1.0f / (fi * (2.0f * fi + 1.0f));
    k.v[i - 1] = fi / (2.0f * fi + 1.0f);
  }
  k.u[kSlerpTerms - 1] = k.u[kSlerpTerms - 1] * kSlerpMu;
  k.v[kSlerpTerms - 1] = k.v[kSlerpTerms - 1] * kSlerpMu;
  return k;
}
inline constexpr SlerpConstants kSlerp = make_slerp_constants();

// The shaders' copy of the same values (slerp_series.h) must be these bits.
inline constexpr float kSlerpShaderU[kSlerpTerms] = {PC_SLERP_U_VALUES};
inline constexpr float kSlerpShaderV[kSlerpTerms] = {PC_SLERP_V_VALUES};
inline constexpr bool slerp_shader_constants_match() {
  for (int i = 0; i < kSlerpTerms; ++i)
    if (kSlerpShaderU[i] != kSlerp.u[i] || kSlerpShaderV[i] != kSlerp.v[i]) return false;
  return true;
}
static_assert(slerp_shader_constants_match(), "slerp_series.h differs from make_slerp_constants()");

// Fewer factors for nearer quaternions: the factors past the n-th change the product by less than
// the 16-term fit's own error (3e-8 in double, all u) where xm1 >= kSlerpMinXm1For<n>Terms, and
// keyed rotations rarely turn far between keys (of the shipped models' 3,372 linear rotation
// segments, 8 turn past 49°, none past 102°). So the series runs 4, 8 or 16 factors; each form
// starts from 1 at its last factor and goes on as the 16 do (the 16-term result is unchanged), and
// the choice is a comparison of the same float on every backend, so the same bits (D4). A NaN
// takes all 16.
inline constexpr float kSlerpMinXm1For4Terms = PC_SLERP_MIN_XM1_FOR_4_TERMS;  // turns of up to ~49° between keys
inline constexpr float kSlerpMinXm1For8Terms = PC_SLERP_MIN_XM1_FOR_8_TERMS;  // up to ~102°
inline constexpr int slerp_term_count(float xm1) {
  return xm1 >= kSlerpMinXm1For4Terms ? 4 : xm1 >= kSlerpMinXm1For8Terms ? 8 : kSlerpTerms;
}

// sin(u·θ)/sin θ for xm1 = cos θ − 1.
inline float slerp_factor(float u, float xm1) {
  float acc = 1.0f;
  for (int i = slerp_term_count(xm1) - 1; i >= 0; --i) acc = 1.0f + (kSlerp.u[i] * (u * u) - kSlerp.v[i]) * xm1 * acc;
  return u * acc;
}

// out = slerp(q0, q1, s) on the shorter arc; not normalized (the caller normalizes, K7).
inline void quat_slerp(const float q0[4], const float q1[4], float s, float out[4]) {
  float x = quat_dot(q0, q1);
  float sign = 1.0f;
  if (x < 0.0f) {
    x = -x;
    sign = -1.0f;
  }
  if (x > 1.0f) x = 1.0f;
  float xm1 = x - 1.0f;
  float c0 = slerp_factor(1.0f - s, xm1);
  float c1 = sign * slerp_factor(s, xm1);
  for (int c = 0; c < 4; ++c) out[c] = c0 * q0[c] + c1 * q1[c];
}

// Hamilton product a ⊗ b (x,y,z,w).
inline void quat_mul(const float a[4], const float b[4], float out[4]) {
  float x = a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1];
  float y = a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0];
  float z = a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3];
  float w = a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2];
  out[0] = x;
  out[1] = y;
  out[2] = z;
  out[3] = w;
}

// Conjugate = inverse for unit quaternions.
inline void quat_conjugate(const float q[4], float out[4]) {
  out[0] = -q[0];
  out[1] = -q[1];
  out[2] = -q[2];
  out[3] = q[3];
}

// Hemisphere-corrected nlerp: normalize(a·(1−w) + b'·w), b' = −b if dot(a,b) < 0 (Q3, L4).
inline void quat_nlerp(const float a[4], const float b[4], float w, float out[4]) {
  float sign = quat_dot(a, b) < 0.0f ? -w : w;
  float wa = 1.0f - w;
  for (int c = 0; c < 4; ++c) out[c] = a[c] * wa + b[c] * sign;
  quat_normalize(out);
}

// L5: pow(q, a) = nlerp(identity, q, a), hemisphere-corrected.
inline void quat_pow_nlerp(const float q[4], float a, float out[4]) {
  const float identity[4] = {0.0f, 0.0f, 0.0f, 1.0f};
  quat_nlerp(identity, q, a, out);
}

inline float lerp(float a, float b, float w) { return a * (1.0f - w) + b * w; }

}  // namespace posecast::pmath
