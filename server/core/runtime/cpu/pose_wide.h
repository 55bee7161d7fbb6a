// Hierarchy and skinning of W units at once, one unit per vector lane (SoA): to_mat3x4
// (hierarchy.h), model = parent x local and skin = model x inverse bind (cpu::mul), each lane
// performing exactly the scalar operations in the scalar order, so the results are
// bit-identical to hierarchy.cpp (tests/unit/pose_simd_test.cpp).
//
// This header is compiled once per instruction set: pose_stage.cpp (SSE2, W = 4) and
// pose_stage_avx2.cpp (-mavx2, W = 8). The kernel part (POSECAST_POSE_WIDE_KERNEL) has
// internal linkage and uses only intrinsics, and pose_stage_avx2.cpp exports nothing but
// hierarchy_skin_avx2_x8, so no AVX2 code can be picked by the linker for an SSE2 caller.
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/bake/baked_layout.h"

namespace posecast::cpu::wide {

// One call's data: units u .. u+W-1 are consecutive (unit stride = n joints).
struct HierarchyArgs {
  const baked::BakedJoint* joints;  // n joints (parents)
  const baked::Mat3x4* inv_bind;    // n
  std::uint32_t n;                  // joints per unit
  const baked::PoseTransform* local;  // first unit's joint 0
  baked::Mat3x4* model;             // first unit's joint 0
  baked::Mat3x4* skin;              // first unit's joint 0
  float* soa;                       // n * 12 * W floats, aligned to 32 bytes (model rows, SoA)
};

// Floats of HierarchyArgs::soa for n joints at width w.
inline constexpr std::size_t soa_floats(std::uint32_t n, std::uint32_t w) { return std::size_t{n} * 12u * w; }

void hierarchy_skin_sse2_x4(const HierarchyArgs& a);
void hierarchy_skin_avx2_x8(const HierarchyArgs& a);  // only where the CPU has AVX2
bool cpu_has_avx2();

}  // namespace posecast::cpu::wide

// The kernel, for the two TUs that instantiate it (define POSECAST_POSE_WIDE_KERNEL first).
#ifdef POSECAST_POSE_WIDE_KERNEL
namespace posecast::cpu::wide {
namespace {

// O: V (vector), W (lanes), add/sub/mul/set1/load/store, load_pose (10 components of W units'
// PoseTransform at one joint), store_mat (12 components -> W units' Mat3x4 at one joint).
template <class O>
__attribute__((always_inline)) inline void to_mat(const typename O::V p[10], typename O::V m[12]) {
  using V = typename O::V;
  const V one = O::set1(1.0f), two = O::set1(2.0f);
  const V x = p[3], y = p[4], z = p[5], w = p[6];
  const V xx = O::mul(x, x), yy = O::mul(y, y), zz = O::mul(z, z);
  const V xy = O::mul(x, y), xz = O::mul(x, z), yz = O::mul(y, z);
  const V wx = O::mul(w, x), wy = O::mul(w, y), wz = O::mul(w, z);
  m[0] = O::mul(O::sub(one, O::mul(two, O::add(yy, zz))), p[7]);
  m[1] = O::mul(O::mul(two, O::sub(xy, wz)), p[8]);
  m[2] = O::mul(O::mul(two, O::add(xz, wy)), p[9]);
  m[3] = p[0];
  m[4] = O::mul(O::mul(two, O::add(xy, wz)), p[7]);
  m[5] = O::mul(O::sub(one, O::mul(two, O::add(xx, zz))), p[8]);
  m[6] = O::mul(O::mul(two, O::sub(yz, wx)), p[9]);
  m[7] = p[1];
  m[8] = O::mul(O::mul(two, O::sub(xz, wy)), p[7]);
  m[9] = O::mul(O::mul(two, O::add(yz, wx)), p[8]);
  m[10] = O::mul(O::sub(one, O::mul(two, O::add(xx, yy))), p[9]);
  m[11] = p[2];
}

// c = a * b (cpu::mul): c[r][j] = ((a_r0*b0j + a_r1*b1j) + a_r2*b2j) + a_r3*e_j, e = (0,0,0,1);
// a_r3*1 is a_r3 exactly, a_r3*0 is kept (it decides the sign of zero and NaN propagation).
template <class O>
__attribute__((always_inline)) inline void mat_mul(const typename O::V a[12], const typename O::V b[12],
                                                   typename O::V c[12]) {
  using V = typename O::V;
  const V zero = O::set1(0.0f);
#pragma GCC unroll 3
  for (int r = 0; r < 3; ++r) {
    const V a0 = a[4 * r], a1 = a[4 * r + 1], a2 = a[4 * r + 2], a3 = a[4 * r + 3];
    const V z = O::mul(a3, zero);
#pragma GCC unroll 4
    for (int j = 0; j < 4; ++j) {
      const V s = O::add(O::add(O::mul(a0, b[j]), O::mul(a1, b[4 + j])), O::mul(a2, b[8 + j]));
      c[4 * r + j] = O::add(s, j == 3 ? a3 : z);
    }
  }
}

template <class O>
void hierarchy_skin(const HierarchyArgs& a) {
  using V = typename O::V;
  const std::uint32_t n = a.n;
  const std::size_t pose_stride = std::size_t{n} * (sizeof(baked::PoseTransform) / sizeof(float));
  const std::size_t mat_stride = std::size_t{n} * 12u;
  V* soa = reinterpret_cast<V*>(__builtin_assume_aligned(a.soa, 32));
  for (std::uint32_t j = 0; j < n; ++j) {
    V p[10];
    O::load_pose(a.local[j].t, pose_stride, p);
    V* m = soa + 12u * j;
    const std::uint32_t parent = a.joints[j].parent;
    if (parent == baked::PC_NONE) {
      to_mat<O>(p, m);
    } else {
      V l[12];
      to_mat<O>(p, l);
      mat_mul<O>(soa + 12u * parent, l, m);
    }
    O::store_mat(m, a.model[j].m, mat_stride);
    const float* ib = a.inv_bind[j].m;
    V b[12], s[12];
#pragma GCC unroll 12
    for (int i = 0; i < 12; ++i) b[i] = O::set1(ib[i]);
    mat_mul<O>(m, b, s);
    O::store_mat(s, a.skin[j].m, mat_stride);
  }
}

}  // namespace
}  // namespace posecast::cpu::wide
#endif
