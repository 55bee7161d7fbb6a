// The AVX2 instantiation of pose_wide.h (8 units per vector). This file alone is compiled with
// -mavx2 (server/core/CMakeLists.txt); it is called only when wide::cpu_has_avx2() says so.
#define POSECAST_POSE_WIDE_KERNEL
#include "core/runtime/cpu/pose_wide.h"

#include <immintrin.h>

namespace posecast::cpu::wide {
namespace {

// 4x4 transposes inside each 128-bit half (the _MM_TRANSPOSE4_PS sequence on both halves).
inline void transpose_halves(__m256& r0, __m256& r1, __m256& r2, __m256& r3) {
  const __m256 t0 = _mm256_unpacklo_ps(r0, r1), t1 = _mm256_unpacklo_ps(r2, r3);
  const __m256 t2 = _mm256_unpackhi_ps(r0, r1), t3 = _mm256_unpackhi_ps(r2, r3);
  r0 = _mm256_shuffle_ps(t0, t1, _MM_SHUFFLE(1, 0, 1, 0));
  r1 = _mm256_shuffle_ps(t0, t1, _MM_SHUFFLE(3, 2, 3, 2));
  r2 = _mm256_shuffle_ps(t2, t3, _MM_SHUFFLE(1, 0, 1, 0));
  r3 = _mm256_shuffle_ps(t2, t3, _MM_SHUFFLE(3, 2, 3, 2));
}

// Lanes 0..3 = units 0..3 (low half), lanes 4..7 = units 4..7 (high half).
inline __m256 pair(const float* lo, const float* hi) {
  return _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(lo)), _mm_loadu_ps(hi), 1);
}

struct Avx2 {
  using V = __m256;
  static V add(V a, V b) { return _mm256_add_ps(a, b); }
  static V sub(V a, V b) { return _mm256_sub_ps(a, b); }
  static V mul(V a, V b) { return _mm256_mul_ps(a, b); }
  static V set1(float x) { return _mm256_set1_ps(x); }
  // p: t0 t1 t2 r0 r1 r2 r3 s0 s1 s2 of unit 0; unit u at p + u * stride. Three in-bounds
  // 4-float loads per unit: [t0 t1 t2 r0], [r0 r1 r2 r3], [r3 s0 s1 s2].
  // 4 floats at p + o of 8 units (stride apart), transposed: r[k] = component o + k of each unit.
  static void load4(const float* p, std::size_t stride, std::size_t o, V r[4]) {
#pragma GCC unroll 4
    for (std::size_t u = 0; u < 4; ++u) r[u] = pair(p + u * stride + o, p + (u + 4) * stride + o);
    transpose_halves(r[0], r[1], r[2], r[3]);
  }
  // p: t0 t1 t2 r0 r1 r2 r3 s0 s1 s2 of unit 0; unit u at p + u * stride. Three in-bounds
  // 4-float loads per unit: [t0 t1 t2 r0], [r0 r1 r2 r3], [r3 s0 s1 s2].
  static void load_pose(const float* p, std::size_t stride, V out[10]) {
    V a[4], b[4], c[4];
    load4(p, stride, 0, a);
    load4(p, stride, 3, b);
    load4(p, stride, 6, c);
    out[0] = a[0], out[1] = a[1], out[2] = a[2];
    out[3] = b[0], out[4] = b[1], out[5] = b[2], out[6] = b[3];
    out[7] = c[1], out[8] = c[2], out[9] = c[3];
  }
  static void store_mat(const V m[12], float* p, std::size_t stride) {
#pragma GCC unroll 3
    for (std::size_t row = 0; row < 3; ++row) {
      V r0 = m[4 * row], r1 = m[4 * row + 1], r2 = m[4 * row + 2], r3 = m[4 * row + 3];
      transpose_halves(r0, r1, r2, r3);
      const V rs[4] = {r0, r1, r2, r3};
#pragma GCC unroll 4
      for (std::size_t u = 0; u < 4; ++u) {
        _mm_storeu_ps(p + u * stride + 4 * row, _mm256_castps256_ps128(rs[u]));
        _mm_storeu_ps(p + (u + 4) * stride + 4 * row, _mm256_extractf128_ps(rs[u], 1));
      }
    }
  }
};

}  // namespace

void hierarchy_skin_avx2_x8(const HierarchyArgs& a) { hierarchy_skin<Avx2>(a); }

}  // namespace posecast::cpu::wide
