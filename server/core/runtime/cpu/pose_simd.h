// SSE2 forms of the pose math in pose_math.h / hierarchy.cpp. Each performs exactly the scalar
// operations, lane by lane and in the same order (horizontal sums are left-to-right scalar adds),
// so results are bit-identical to the scalar reference (checked by tests/unit/pose_simd_test.cpp).
#pragma once

#include <emmintrin.h>

#include "core/bake/baked_layout.h"
#include "core/runtime/math/pose_math.h"

namespace posecast::cpu::simd {

inline __m128 lane(__m128 v, int i) {
  switch (i) {
    case 1: return _mm_shuffle_ps(v, v, _MM_SHUFFLE(1, 1, 1, 1));
    case 2: return _mm_shuffle_ps(v, v, _MM_SHUFFLE(2, 2, 2, 2));
    case 3: return _mm_shuffle_ps(v, v, _MM_SHUFFLE(3, 3, 3, 3));
    default: return v;
  }
}
inline __m128 splat0(__m128 v) { return _mm_shuffle_ps(v, v, _MM_SHUFFLE(0, 0, 0, 0)); }

// ((p0 + p1) + p2) + p3 of p = a*b, in lane 0.
inline __m128 dot4_ss(__m128 a, __m128 b) {
  const __m128 p = _mm_mul_ps(a, b);
  return _mm_add_ss(_mm_add_ss(_mm_add_ss(p, lane(p, 1)), lane(p, 2)), lane(p, 3));
}

// pmath::inv_sqrt on each lane: the same bits.
inline __m128 inv_sqrt(__m128 x) {
  __m128 y = _mm_castsi128_ps(_mm_sub_epi32(_mm_set1_epi32(0x5f375a86), _mm_srli_epi32(_mm_castps_si128(x), 1)));
  const __m128 h = _mm_mul_ps(_mm_set1_ps(0.5f), x);
  for (int k = 0; k < 2; ++k) y = _mm_mul_ps(y, _mm_sub_ps(_mm_set1_ps(1.5f), _mm_mul_ps(_mm_mul_ps(h, y), y)));
  return _mm_add_ps(y, _mm_mul_ps(y, _mm_sub_ps(_mm_set1_ps(0.5f), _mm_mul_ps(_mm_mul_ps(h, y), y))));
}

// pmath::quat_normalize.
inline __m128 quat_normalize(__m128 q) {
  const __m128 n2 = dot4_ss(q, q);
  if (_mm_cvtss_f32(n2) > 1e-24f) return _mm_mul_ps(q, inv_sqrt(splat0(n2)));
  return _mm_setr_ps(0.0f, 0.0f, 0.0f, 1.0f);
}

// K4 for 4 components.
// k: the key's first plane (a); the others follow `plane` floats apart (SegmentRef::hermite_plane).
inline __m128 hermite(const float* k, std::uint32_t plane, __m128 s) {
  const __m128 a = _mm_loadu_ps(k), b = _mm_loadu_ps(k + plane), m0 = _mm_loadu_ps(k + 2 * plane),
               v0 = _mm_loadu_ps(k + 3 * plane);
  return _mm_add_ps(_mm_mul_ps(_mm_add_ps(_mm_mul_ps(_mm_add_ps(_mm_mul_ps(a, s), b), s), m0), s), v0);
}

// pmath::quat_slerp (not normalized) with both series factors in lanes 0 and 1 of one vector.
inline __m128 quat_slerp(const float* q0p, const float* q1p, float s) {
  const __m128 q0 = _mm_loadu_ps(q0p), q1 = _mm_loadu_ps(q1p);
  float x = _mm_cvtss_f32(dot4_ss(q0, q1));
  float sign = 1.0f;
  if (x < 0.0f) {
    x = -x;
    sign = -1.0f;
  }
  if (x > 1.0f) x = 1.0f;
  const float xm1s = x - 1.0f;
  const __m128 xm1 = _mm_set1_ps(xm1s);
  const __m128 u = _mm_setr_ps(1.0f - s, s, 0.0f, 0.0f);
  const __m128 uu = _mm_mul_ps(u, u);
  const __m128 one = _mm_set1_ps(1.0f);
  __m128 acc = one;
  for (int i = pmath::slerp_term_count(xm1s) - 1; i >= 0; --i) {
    const __m128 t = _mm_mul_ps(_mm_sub_ps(_mm_mul_ps(_mm_set1_ps(pmath::kSlerp.u[i]), uu), _mm_set1_ps(pmath::kSlerp.v[i])), xm1);
    acc = _mm_add_ps(one, _mm_mul_ps(t, acc));
  }
  const __m128 f = _mm_mul_ps(u, acc);
  const __m128 c0 = splat0(f);
  const __m128 c1 = _mm_mul_ps(_mm_set1_ps(sign), lane(f, 1));
  return _mm_add_ps(_mm_mul_ps(c0, q0), _mm_mul_ps(c1, q1));
}

// cpu::mul for row-major 3x4 matrices: c_r = ((a_r0*B0 + a_r1*B1) + a_r2*B2) + a_r3*(0,0,0,1).
inline void mul3x4(const float* a, const float* b, float* c) {
  const __m128 b0 = _mm_loadu_ps(b), b1 = _mm_loadu_ps(b + 4), b2 = _mm_loadu_ps(b + 8);
  const __m128 e = _mm_setr_ps(0.0f, 0.0f, 0.0f, 1.0f);
  for (int r = 0; r < 3; ++r) {
    const __m128 ar = _mm_loadu_ps(a + 4 * r);
    const __m128 x = _mm_add_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(splat0(ar), b0), _mm_mul_ps(lane(ar, 1), b1)),
                                           _mm_mul_ps(lane(ar, 2), b2)),
                                _mm_mul_ps(lane(ar, 3), e));
    _mm_storeu_ps(c + 4 * r, x);
  }
}

}  // namespace posecast::cpu::simd
