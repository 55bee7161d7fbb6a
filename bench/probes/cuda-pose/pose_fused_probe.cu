// A CUDA transcription of shaders/pose_fused.comp on its 1M-unit dense64 path (one override layer,
// no read-back units), for Nsight Compute: ncu does not see Vulkan compute dispatches, so the
// pose pass's stall reasons can only be read off a CUDA kernel that makes the same loads and the
// same operations. NOT part of the build (CI has no CUDA); bench/probes/README.md says how to run
// it. The data imitates bench vulkan's dense64 rig (pose_workloads.cpp + dense64_with_controller):
// 4 clips of 31/41/51/61 Hermite keys, every joint's rotation and the root's translation Hermite
// in one time group per clip (coeff_stride 65), the other properties constant, two contributors
// per unit in slots of 4, write defaults; segments located on the host as pose_segments.comp does.
//
// Variants (template V), each timed; the poses are checked equal to variant 0 where they should be:
//   0 faithful: as pose_fused.comp
//   1 the segment loaded once per contributor (one time group per clip), not once per channel
//   2 no layer-0 overwrite check (the variant C of docs/performance.md, 2026-12-21)
//   3 keys read from one fixed key per channel (no scattered key loads: wrong poses)
//   4 stores only: every local pose written with a constant (the store pattern's own time)
//   5 1 + 2
//   6 the local pose stored as 5 x 8 bytes (STG.64) instead of 10 x 4
//   7 the local poses of a warp staged in shared memory and stored as 10 coalesced 128-byte rows
//   8 5 + 6
//   9, 10 stores only (as 4), as 6 and as 7
//   11 8 with pairs of joints stored as 5 aligned 16-byte chunks (2 shuffles, 3 STG.128 per warp)
//   12 11 with the channel records property-major (first_channel + slot * joints + joint)
//   13 8 with the local poses of a unit stored component-major (unit * 640 + component * 64 +
//      joint: every 32-bit store of a warp one 128-byte line; another layout, so not compared)
//   14 stores only, as 13
//   15 8 with each channel record read by one 16-byte load (3 x 4 bytes at a 48-byte lane stride
//      before: 96 sectors per warp and record, 48 now)
//   16 8 with the channel records property-major (12's records without 11's shuffles)
//   17 16 with 15's 16-byte loads (16 sectors per warp and record)
//   18 15 with the first two contributors' records and segments loaded before any arithmetic
//   19 18 with their channel records too (all but the coefficients)
//   lean1, lean2 (mode `lean`; PROBE_ONLY=101, 102): pose_lean, the path with a joint's three
//   channel records packed in one 16-byte word and no slerp code, one or two joints per lane
//   (mode `latency` also runs 15 and 19 at 48 resident warps per SM, and at 28 as 72 registers allow;
//   mode `smem` 15 and 18 (71 registers, as the Vulkan pipeline's 72) with 3,076 bytes of shared
//   memory per workgroup, as pose_fused.comp declares)
//
//   nvcc -O3 -arch=sm_90 -fmad=false -prec-div=false -prec-sqrt=false -Xptxas -v \
//        -o pose_fused_probe pose_fused_probe.cu
//   ./pose_fused_probe [units=1000000] [grid_cap=8192] [short|records|latency|smem|lean]
#include <cuda_runtime.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

typedef unsigned int uint;

#define CHECK(x)                                                                 \
  do {                                                                           \
    cudaError_t e_ = (x);                                                        \
    if (e_ != cudaSuccess) {                                                     \
      std::fprintf(stderr, "%s:%d %s: %s\n", __FILE__, __LINE__, #x, cudaGetErrorString(e_)); \
      std::exit(1);                                                              \
    }                                                                            \
  } while (0)

constexpr uint PC_NONE = 0xffffffffu;
constexpr uint CHANNEL_MODE_CONSTANT = 0u, CHANNEL_MODE_HERMITE = 1u;
constexpr uint CHANNEL_FLAG_ANIMATED = 1u, CHANNEL_FLAG_ROTATION = 2u;
constexpr uint CONTRIB_WRITE_DEFAULTS = 1u;
constexpr uint CHANNELS_PER_JOINT = 3u;

struct BakedJoint { uint parent, depth; float bind_t[3], bind_r[4], bind_s[3]; };
struct PoseTransform { float t[3], r[4], s[3]; };
struct BakedClip {
  uint first_channel, first_float_curve, float_curve_count, first_event, event_count, reference_pose;
  float start_time, duration, inv_duration, cycle_offset;
  uint flags, name_id, first_time_group, time_group_count;
};
struct BakedChannel { uint mode, time_group, first_coeff, flags; };
struct BakedLayer {
  uint root_machine, first_any_state, any_state_count;
  float default_weight;
  uint blending, mask, synced_layer, first_synced_motion, flags, max_contributors, name_id;
};
struct Contributor { uint clip; float time; float weight; uint flags; };
struct LayerPoseRequest { uint contributor_count; float frozen_weight; uint flags; float layer_weight; };

struct Buffers {
  const BakedJoint* __restrict__ joints;
  const BakedClip* __restrict__ clips;
  const BakedChannel* __restrict__ channels;
  const float4* __restrict__ coeffs4;
  const Contributor* __restrict__ contributors;
  const LayerPoseRequest* __restrict__ pose_requests;
  const BakedLayer* __restrict__ layers;
  const uint* __restrict__ matrix_units;
  const uint4* __restrict__ segments;
  const uint4* __restrict__ joint_records;  // lean kernels: per (clip, joint), see pose_lean
  PoseTransform* local_poses;
  uint unit_count, joint_count, contributors_per_unit, layer_count, segment_groups;
};

__device__ __forceinline__ float4 f4(float x, float y, float z, float w) { return make_float4(x, y, z, w); }
__device__ __forceinline__ float getc(const float4& v, int i) { return i == 0 ? v.x : i == 1 ? v.y : i == 2 ? v.z : v.w; }

__device__ __forceinline__ float hermite(float a, float b, float m0, float v0, float s) {
  return ((a * s + b) * s + m0) * s + v0;
}
__device__ float4 quat_normalize(float4 q) {
  float n2 = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
  if (n2 > 1e-24f) {
    float n = sqrtf(n2);
    return f4(q.x / n, q.y / n, q.z / n, q.w / n);
  }
  return f4(0.f, 0.f, 0.f, 1.f);
}
__device__ __forceinline__ float quat_dot(float4 a, float4 b) { return a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w; }

constexpr int kSlerpTerms = 16;
__constant__ float kSlerpU[kSlerpTerms], kSlerpV[kSlerpTerms];
// 4, 8 or 16 factors by angle, as pmath::slerp_term_count (slerp_series.h's bounds).
__device__ float slerp_factor(float u, float xm1) {
  const int n = xm1 >= -0.09f ? 4 : xm1 >= -0.37f ? 8 : kSlerpTerms;
  float acc = 1.0f;
  for (int i = n - 1; i >= 0; --i) acc = 1.0f + (kSlerpU[i] * (u * u) - kSlerpV[i]) * xm1 * acc;
  return u * acc;
}
__device__ float4 quat_slerp(float4 q0, float4 q1, float s) {
  float x = quat_dot(q0, q1), sign = 1.0f;
  if (x < 0.0f) { x = -x; sign = -1.0f; }
  if (x > 1.0f) x = 1.0f;
  float xm1 = x - 1.0f;
  float c0 = slerp_factor(1.0f - s, xm1), c1 = sign * slerp_factor(s, xm1);
  return f4(c0 * q0.x + c1 * q1.x, c0 * q0.y + c1 * q1.y, c0 * q0.z + c1 * q1.z, c0 * q0.w + c1 * q1.w);
}

struct Segment { uint k, k1; float s; uint stride; };

__host__ __device__ constexpr bool hoisted_segment(int V) { return V == 1 || V == 5 || V == 8 || (V >= 11 && V <= 13) || V >= 15; }
__host__ __device__ constexpr bool no_overwrite_check(int V) { return V == 2 || V == 5 || V == 8 || (V >= 11 && V <= 13) || V >= 15; }
__host__ __device__ constexpr bool property_major(int V) { return V == 12 || V == 16 || V == 17; }
__host__ __device__ constexpr bool channel_as_vector(int V) { return V == 15 || V == 17 || V >= 18; }
__host__ __device__ constexpr bool preloaded(int V) { return V >= 18; }           // 18, 19
__host__ __device__ constexpr bool preloaded_records(int V) { return V == 19; }

template <int V>
__device__ __forceinline__ BakedChannel load_channel(const Buffers& B, uint ci) {
  if (channel_as_vector(V)) {  // one 16-byte load (the record is 16 bytes at a 16-byte stride)
    uint4 w = reinterpret_cast<const uint4*>(B.channels)[ci];
    return BakedChannel{w.x, w.y, w.z, w.w};
  }
  return B.channels[ci];
}
struct ContribView { uint first_channel, reference_pose; float time, weight; uint flags, slot, first_time_group; };

template <int V>
__device__ float4 eval_segment(const Buffers& B, BakedChannel ch, Segment seg) {
  float4 y;
  if (ch.mode == CHANNEL_MODE_HERMITE) {
    uint base = (ch.first_coeff >> 2u) + (V == 3 ? 0u : 4u * seg.stride * seg.k);
    float4 a = B.coeffs4[base], b = B.coeffs4[base + seg.stride], m0 = B.coeffs4[base + 2u * seg.stride],
           v0 = B.coeffs4[base + 3u * seg.stride];
    y = f4(hermite(a.x, b.x, m0.x, v0.x, seg.s), hermite(a.y, b.y, m0.y, v0.y, seg.s),
           hermite(a.z, b.z, m0.z, v0.z, seg.s), hermite(a.w, b.w, m0.w, v0.w, seg.s));
  } else {
    y = quat_slerp(B.coeffs4[(ch.first_coeff >> 2u) + seg.k], B.coeffs4[(ch.first_coeff >> 2u) + seg.k1], seg.s);
  }
  if ((ch.flags & CHANNEL_FLAG_ROTATION) != 0u) y = quat_normalize(y);
  return y;
}

__device__ ContribView view_contributor(const Buffers& B, uint slot) {
  Contributor con = B.contributors[slot];
  BakedClip clip = B.clips[con.clip];
  ContribView v;
  v.first_channel = clip.first_channel;
  v.reference_pose = clip.reference_pose;
  v.time = con.time;
  v.weight = con.weight;
  v.flags = con.flags;
  v.slot = slot;
  v.first_time_group = clip.first_time_group;
  return v;
}

template <int V>
__device__ float4 eval_contributor_channel(const Buffers& B, uint ci, const ContribView& v, const Segment& hoisted) {
  BakedChannel ch = load_channel<V>(B, ci);
  if (ch.mode == CHANNEL_MODE_CONSTANT) return B.coeffs4[ch.first_coeff >> 2u];
  Segment seg;
  if (hoisted_segment(V)) {
    seg = hoisted;
  } else {
    uint4 w = B.segments[v.slot * B.segment_groups + (ch.time_group - v.first_time_group)];
    seg.k = w.x; seg.k1 = w.y; seg.s = __uint_as_float(w.z); seg.stride = w.w;
  }
  return eval_segment<V>(B, ch, seg);
}

// What a contributor's evaluation of one joint loads before its coefficients (variants 18, 19).
struct Fetched { ContribView con; Segment seg; BakedChannel rec[3]; };

template <int V>
__device__ __forceinline__ Fetched fetch_contributor(const Buffers& B, uint slot, uint j, bool records) {
  Fetched f;
  f.con = view_contributor(B, slot);
  uint4 w = B.segments[f.con.slot * B.segment_groups];
  f.seg.k = w.x; f.seg.k1 = w.y; f.seg.s = __uint_as_float(w.z); f.seg.stride = w.w;
  if (records) {
    const uint ch = f.con.first_channel + j * CHANNELS_PER_JOINT;
    for (uint k = 0; k < 3u; ++k) f.rec[k] = load_channel<V>(B, ch + k);
  }
  return f;
}

template <int V>
__device__ __forceinline__ float4 eval_record(const Buffers& B, const BakedChannel& rec, const Segment& seg) {
  if (rec.mode == CHANNEL_MODE_CONSTANT) return B.coeffs4[rec.first_coeff >> 2u];
  return eval_segment<V>(B, rec, seg);
}

__device__ bool layer0_overwrites_joint(const Buffers& B, uint unit, uint j) {
  BakedLayer layer = B.layers[0];
  if (layer.blending == 1u) return false;
  uint n = min(B.pose_requests[unit * B.layer_count].contributor_count, layer.max_contributors);
  if (n == 0u) return false;
  uint slot = unit * B.contributors_per_unit;
  for (uint c = 0u; c < n; ++c) {
    ContribView con = view_contributor(B, slot + c);
    if ((con.flags & CONTRIB_WRITE_DEFAULTS) != 0u) continue;
    uint ch = con.first_channel + j * CHANNELS_PER_JOINT;
    if ((B.channels[ch].flags & B.channels[ch + 1u].flags & B.channels[ch + 2u].flags & CHANNEL_FLAG_ANIMATED) == 0u)
      return false;
  }
  return true;
}

__device__ __forceinline__ float3 add_linear(float3 acc, float3 v, float w, bool first) {
  return first ? make_float3(w * v.x, w * v.y, w * v.z) : make_float3(acc.x + w * v.x, acc.y + w * v.y, acc.z + w * v.z);
}
__device__ __forceinline__ float4 add_rotation(float4 acc, float4 q, float w, bool first) {
  if (first) return f4(w * q.x, w * q.y, w * q.z, w * q.w);
  float sw = quat_dot(acc, q) < 0.0f ? -w : w;
  return f4(acc.x + sw * q.x, acc.y + sw * q.y, acc.z + sw * q.z, acc.w + sw * q.w);
}

template <int V>
__device__ PoseTransform sample_blend_joint(const Buffers& B, uint unit, uint j, uint idx) {
  float3 out_t, out_s;
  float4 out_r;
  if (no_overwrite_check(V) || layer0_overwrites_joint(B, unit, j)) {
    out_t = make_float3(0.f, 0.f, 0.f); out_r = f4(0.f, 0.f, 0.f, 1.f); out_s = make_float3(1.f, 1.f, 1.f);
  } else {
    PoseTransform lp = B.local_poses[idx];
    out_t = make_float3(lp.t[0], lp.t[1], lp.t[2]); out_r = f4(lp.r[0], lp.r[1], lp.r[2], lp.r[3]);
    out_s = make_float3(lp.s[0], lp.s[1], lp.s[2]);
  }
  uint slot = unit * B.contributors_per_unit;
  BakedLayer layer = B.layers[0];
  LayerPoseRequest req = B.pose_requests[unit * B.layer_count];
  uint n = min(req.contributor_count, layer.max_contributors);
  if (n == 0u) {
    PoseTransform p{{out_t.x, out_t.y, out_t.z}, {out_r.x, out_r.y, out_r.z, out_r.w}, {out_s.x, out_s.y, out_s.z}};
    return p;
  }
  float3 at = make_float3(0.f, 0.f, 0.f), as = at;
  float4 ar = f4(0.f, 0.f, 0.f, 0.f);
  float wsum = 0.0f;
  bool first = true, wr_t = false, wr_r = false, wr_s = false;
  if (preloaded(V)) {
    // Issue the dependent record loads of the first two contributors before any arithmetic, so
    // that their latency chains (contributor -> clip -> segment [-> channel records]) overlap.
    // The accumulation below repeats the loop after this block on purpose: factoring both into
    // one helper changes the PTX of the variants measured with the loop as it is (0-17).
    Fetched pre0 = fetch_contributor<V>(B, slot, j, preloaded_records(V)), pre1{};
    if (n > 1u) pre1 = fetch_contributor<V>(B, slot + 1u, j, preloaded_records(V));
    for (uint c = 0u; c < n; ++c) {
      Fetched f = c == 0u ? pre0 : c == 1u ? pre1 : fetch_contributor<V>(B, slot + c, j, preloaded_records(V));
      if (!preloaded_records(V)) {
        const uint ch = f.con.first_channel + j * CHANNELS_PER_JOINT;
        for (uint k = 0; k < 3u; ++k) f.rec[k] = load_channel<V>(B, ch + k);
      }
      const bool wd = (f.con.flags & CONTRIB_WRITE_DEFAULTS) != 0u;
      const float w = f.con.weight;
      if ((f.rec[0].flags & CHANNEL_FLAG_ANIMATED) != 0u || wd) {
        float4 v = eval_record<V>(B, f.rec[0], f.seg);
        wr_t = true;
        at = add_linear(at, make_float3(v.x, v.y, v.z), w, first);
      } else {
        at = add_linear(at, out_t, w, first);
      }
      if ((f.rec[1].flags & CHANNEL_FLAG_ANIMATED) != 0u || wd) {
        float4 v = eval_record<V>(B, f.rec[1], f.seg);
        wr_r = true;
        ar = add_rotation(ar, v, w, first);
      } else {
        ar = add_rotation(ar, out_r, w, first);
      }
      if ((f.rec[2].flags & CHANNEL_FLAG_ANIMATED) != 0u || wd) {
        float4 v = eval_record<V>(B, f.rec[2], f.seg);
        wr_s = true;
        as = add_linear(as, make_float3(v.x, v.y, v.z), w, first);
      } else {
        as = add_linear(as, out_s, w, first);
      }
      wsum = wsum + w;
      first = false;
    }
  }
  for (uint c = 0u; !preloaded(V) && c < n; ++c) {
    ContribView con = view_contributor(B, slot + c);
    Segment hoisted{};
    if (hoisted_segment(V)) {
      uint4 w = B.segments[con.slot * B.segment_groups];
      hoisted.k = w.x; hoisted.k1 = w.y; hoisted.s = __uint_as_float(w.z); hoisted.stride = w.w;
    }
    // V12: records property-major (the host lays them out so when PM is set): ch + k * J.
    const uint ch = property_major(V) ? con.first_channel + j : con.first_channel + j * CHANNELS_PER_JOINT;
    const uint step = property_major(V) ? B.joint_count : 1u;
    bool wd = (con.flags & CONTRIB_WRITE_DEFAULTS) != 0u;
    float w = con.weight;
    if ((load_channel<V>(B, ch).flags & CHANNEL_FLAG_ANIMATED) != 0u || wd) {
      float4 v = eval_contributor_channel<V>(B, ch, con, hoisted);
      wr_t = true;
      at = add_linear(at, make_float3(v.x, v.y, v.z), w, first);
    } else {
      at = add_linear(at, out_t, w, first);
    }
    if ((load_channel<V>(B, ch + step).flags & CHANNEL_FLAG_ANIMATED) != 0u || wd) {
      float4 v = eval_contributor_channel<V>(B, ch + step, con, hoisted);
      wr_r = true;
      ar = add_rotation(ar, v, w, first);
    } else {
      ar = add_rotation(ar, out_r, w, first);
    }
    if ((load_channel<V>(B, ch + 2u * step).flags & CHANNEL_FLAG_ANIMATED) != 0u || wd) {
      float4 v = eval_contributor_channel<V>(B, ch + 2u * step, con, hoisted);
      wr_s = true;
      as = add_linear(as, make_float3(v.x, v.y, v.z), w, first);
    } else {
      as = add_linear(as, out_s, w, first);
    }
    wsum = wsum + w;
    first = false;
  }
  if (wsum < 1.0f) {
    BakedJoint bj = B.joints[j];
    float missing = 1.0f - wsum;
    at = add_linear(at, make_float3(bj.bind_t[0], bj.bind_t[1], bj.bind_t[2]), missing, false);
    ar = add_rotation(ar, f4(bj.bind_r[0], bj.bind_r[1], bj.bind_r[2], bj.bind_r[3]), missing, false);
    as = add_linear(as, make_float3(bj.bind_s[0], bj.bind_s[1], bj.bind_s[2]), missing, false);
  }
  ar = quat_normalize(ar);
  if (wr_t) out_t = at;
  if (wr_r) out_r = ar;
  if (wr_s) out_s = as;
  PoseTransform p{{out_t.x, out_t.y, out_t.z}, {out_r.x, out_r.y, out_r.z, out_r.w}, {out_s.x, out_s.y, out_s.z}};
  return p;
}

template <int V>
__device__ __forceinline__ void pose_fused_body(const Buffers& B) {
  uint t = threadIdx.x, jc = B.joint_count;
  uint units_per_group = 64u / jc;
  uint lu = t / jc, j = t - lu * jc;
  uint group_count = (B.unit_count + units_per_group - 1u) / units_per_group;
  for (uint group = blockIdx.x; group < group_count; group += gridDim.x) {
    uint first_unit = group * units_per_group, unit = first_unit + lu;
    bool live = lu < units_per_group && unit < B.unit_count;
    uint idx = unit * jc + j;
    uint group_units = min(units_per_group, B.unit_count - first_unit);
    bool matrices = false;
    for (uint i = 0u; i < group_units; ++i) matrices = matrices || B.matrix_units[first_unit + i] != 0u;
    constexpr bool kStoreOnly = V == 4 || V == 9 || V == 10 || V == 14;
    constexpr bool kStaged = V == 7 || V == 10;
    constexpr bool kStore64 = V == 6 || V == 8 || V == 9 || V >= 15;
    PoseTransform p;
    if (kStoreOnly) {
      p = PoseTransform{{0.f, 0.f, 0.f}, {0.f, 0.f, 0.f, 1.f}, {1.f, 1.f, float(idx)}};
    } else if (live) {
      p = sample_blend_joint<V>(B, unit, j, idx);
    }
    if (V == 13 || V == 14) {
      if (live) {
        const float* f = reinterpret_cast<const float*>(&p);
        float* base = reinterpret_cast<float*>(B.local_poses) + (size_t)unit * jc * 10u + j;
        for (int c = 0; c < 10; ++c) base[c * jc] = f[c];
      }
      continue;
    }
    if (V == 11 || V == 12) {
      // Joints idx and idx^1 (jc even: partners are in the same warp, both live or both not) own
      // 80 bytes at a 16-byte boundary: 5 chunks, the even lane's 0-2, the odd lane's 3-4.
      const float* f = reinterpret_cast<const float*>(&p);
      const float o0 = __shfl_xor_sync(0xffffffffu, f[0], 1), o1 = __shfl_xor_sync(0xffffffffu, f[1], 1);
      if (live) {
        const bool even = (idx & 1u) == 0u;
        float4* pair = reinterpret_cast<float4*>(B.local_poses + (idx & ~1u));
        const float4 a = even ? make_float4(f[0], f[1], f[2], f[3]) : make_float4(f[2], f[3], f[4], f[5]);
        const float4 b = even ? make_float4(f[4], f[5], f[6], f[7]) : make_float4(f[6], f[7], f[8], f[9]);
        pair[even ? 0 : 3] = a;
        pair[even ? 1 : 4] = b;
        if (even) pair[2] = make_float4(f[8], f[9], o0, o1);
      }
      continue;
    }
    if (kStaged) {
      // Whole warps of live lanes write one contiguous range (jc = 64 here): stage and transpose.
      __shared__ float s_pose[64 * 10];
      const uint lane = t & 31u, wbase = t & ~31u;
      const float* f = reinterpret_cast<const float*>(&p);
      for (int i = 0; i < 10; ++i) s_pose[(wbase + lane) * 10 + i] = f[i];
      __syncwarp();
      float* dst = reinterpret_cast<float*>(B.local_poses + (idx - lane));
      for (int i = 0; i < 10; ++i) dst[lane + 32 * i] = s_pose[wbase * 10 + lane + 32 * i];
      __syncwarp();
      continue;
    }
    if (kStore64 || kStoreOnly) {
      if (live) {
        if (kStore64) {
          float2* dst = reinterpret_cast<float2*>(B.local_poses + idx);
          dst[0] = make_float2(p.t[0], p.t[1]);
          dst[1] = make_float2(p.t[2], p.r[0]);
          dst[2] = make_float2(p.r[1], p.r[2]);
          dst[3] = make_float2(p.r[3], p.s[0]);
          dst[4] = make_float2(p.s[1], p.s[2]);
        } else {
          B.local_poses[idx] = p;
        }
      }
      continue;
    }
    if (!matrices) {
      if (live) B.local_poses[idx] = p;
      continue;
    }
    // (The hierarchy and skinning of read-back units: none here.)
  }
}


// Lean kernels (mode `lean`): the one-override-layer, one-time-group, Hermite-or-constant path with
// each (clip, joint)'s three channels in one 16-byte record, x/y/z = t/r/s: coefficient index in
// vec4s | kLeanHermite | kLeanAnimated (built on the host from the channel records), the rotation
// known to be the second. JPT = 2: each warp one unit, each lane joints lane and lane + 32 (the
// contributor's loads and the loop shared by two joints). The same operations in the same order as
// variant 8, so the same bits.
constexpr uint kLeanHermite = 0x80000000u, kLeanAnimated = 0x40000000u, kLeanIndex = 0x3fffffffu;
__device__ __forceinline__ float4 lean_eval(const Buffers& B, uint x, uint kofs, uint stride, float s, bool rotation) {
  const uint i = x & kLeanIndex;
  if ((x & kLeanHermite) == 0u) return B.coeffs4[i];
  const uint base = i + kofs;
  float4 a = B.coeffs4[base], b = B.coeffs4[base + stride], m0 = B.coeffs4[base + 2u * stride],
         v0 = B.coeffs4[base + 3u * stride];
  float4 y = f4(hermite(a.x, b.x, m0.x, v0.x, s), hermite(a.y, b.y, m0.y, v0.y, s), hermite(a.z, b.z, m0.z, v0.z, s),
                hermite(a.w, b.w, m0.w, v0.w, s));
  return rotation ? quat_normalize(y) : y;
}
template <int JPT>
__global__ void __launch_bounds__(64) pose_lean(Buffers B) {
  const uint t = threadIdx.x;
  const uint units_per_block = JPT == 2 ? 2u : 1u;
  for (uint group = blockIdx.x; group * units_per_block < B.unit_count; group += gridDim.x) {
    const uint unit = group * units_per_block + (JPT == 2 ? t / 32u : 0u);
    if (unit >= B.unit_count) continue;
    const uint j0 = JPT == 2 ? (t & 31u) : t;
    const uint n = min(B.pose_requests[unit * B.layer_count].contributor_count, B.layers[0].max_contributors);
    float3 at[JPT], as[JPT];
    float4 ar[JPT];
    bool wr_t[JPT], wr_r[JPT], wr_s[JPT];
#pragma unroll
    for (int q = 0; q < JPT; ++q) {
      at[q] = as[q] = make_float3(0.f, 0.f, 0.f);
      ar[q] = f4(0.f, 0.f, 0.f, 0.f);
      wr_t[q] = wr_r[q] = wr_s[q] = false;
    }
    const float3 id_t = make_float3(0.f, 0.f, 0.f), id_s = make_float3(1.f, 1.f, 1.f);
    const float4 id_r = f4(0.f, 0.f, 0.f, 1.f);
    float wsum = 0.0f;
    bool first = true;
    for (uint c = 0u; c < n; ++c) {
      const uint slot = unit * B.contributors_per_unit + c;
      const Contributor con = B.contributors[slot];
      const uint4 sg = B.segments[slot];
      const uint rec0 = B.clips[con.clip].first_channel / CHANNELS_PER_JOINT;
      const float s = __uint_as_float(sg.z);
      const uint kofs = 4u * sg.w * sg.x;
      const bool wd = (con.flags & CONTRIB_WRITE_DEFAULTS) != 0u;
      const float w = con.weight;
#pragma unroll
      for (int q = 0; q < JPT; ++q) {
        const uint4 r = B.joint_records[rec0 + j0 + 32u * q];
        if ((r.x & kLeanAnimated) != 0u || wd) {
          float4 v = lean_eval(B, r.x, kofs, sg.w, s, false);
          wr_t[q] = true;
          at[q] = add_linear(at[q], make_float3(v.x, v.y, v.z), w, first);
        } else {
          at[q] = add_linear(at[q], id_t, w, first);
        }
        if ((r.y & kLeanAnimated) != 0u || wd) {
          float4 v = lean_eval(B, r.y, kofs, sg.w, s, true);
          wr_r[q] = true;
          ar[q] = add_rotation(ar[q], v, w, first);
        } else {
          ar[q] = add_rotation(ar[q], id_r, w, first);
        }
        if ((r.z & kLeanAnimated) != 0u || wd) {
          float4 v = lean_eval(B, r.z, kofs, sg.w, s, false);
          wr_s[q] = true;
          as[q] = add_linear(as[q], make_float3(v.x, v.y, v.z), w, first);
        } else {
          as[q] = add_linear(as[q], id_s, w, first);
        }
      }
      wsum = wsum + w;
      first = false;
    }
#pragma unroll
    for (int q = 0; q < JPT; ++q) {
      const uint j = j0 + 32u * q;
      if (wsum < 1.0f) {
        BakedJoint bj = B.joints[j];
        float missing = 1.0f - wsum;
        at[q] = add_linear(at[q], make_float3(bj.bind_t[0], bj.bind_t[1], bj.bind_t[2]), missing, false);
        ar[q] = add_rotation(ar[q], f4(bj.bind_r[0], bj.bind_r[1], bj.bind_r[2], bj.bind_r[3]), missing, false);
        as[q] = add_linear(as[q], make_float3(bj.bind_s[0], bj.bind_s[1], bj.bind_s[2]), missing, false);
      }
      ar[q] = quat_normalize(ar[q]);
      const float3 ot = wr_t[q] ? at[q] : id_t, os = wr_s[q] ? as[q] : id_s;
      const float4 orr = wr_r[q] ? ar[q] : id_r;
      float2* dst = reinterpret_cast<float2*>(B.local_poses + (size_t)unit * B.joint_count + j);
      dst[0] = make_float2(ot.x, ot.y);
      dst[1] = make_float2(ot.z, orr.x);
      dst[2] = make_float2(orr.y, orr.z);
      dst[3] = make_float2(orr.w, os.x);
      dst[4] = make_float2(os.y, os.z);
    }
  }
}

template <int V>
__global__ void __launch_bounds__(64) pose_fused(Buffers B) { pose_fused_body<V>(B); }
// The same at a register cap that lets 24 workgroups (48 warps) reside per SM.
template <int V>
__global__ void __launch_bounds__(64, 24) pose_fused_occ24(Buffers B) { pose_fused_body<V>(B); }

template <typename T>
T* upload(const std::vector<T>& v) {
  T* d = nullptr;
  CHECK(cudaMalloc(&d, v.size() * sizeof(T)));
  CHECK(cudaMemcpy(d, v.data(), v.size() * sizeof(T), cudaMemcpyHostToDevice));
  return d;
}

// Times any kernel of the probe's signature; `smem` bytes of dynamic shared memory per workgroup
// (unused by the kernel) limit how many workgroups reside per SM.
float time_kernel(const char* label, void (*kernel)(Buffers), const Buffers& B, uint grid, int launches, size_t smem) {
  cudaEvent_t e0, e1;
  CHECK(cudaEventCreate(&e0));
  CHECK(cudaEventCreate(&e1));
  auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < std::chrono::milliseconds(1000)) {
    kernel<<<grid, 64, smem>>>(B);
    CHECK(cudaDeviceSynchronize());
  }
  CHECK(cudaEventRecord(e0));
  for (int i = 0; i < launches; ++i) kernel<<<grid, 64, smem>>>(B);
  CHECK(cudaEventRecord(e1));
  CHECK(cudaEventSynchronize(e1));
  float ms = 0.f;
  CHECK(cudaEventElapsedTime(&ms, e0, e1));
  cudaFuncAttributes attr{};
  CHECK(cudaFuncGetAttributes(&attr, kernel));
  int blocks = 0;
  CHECK(cudaOccupancyMaxActiveBlocksPerMultiprocessor(&blocks, kernel, 64, smem));
  std::printf("%s: %.4f ms per pass (%d launches, grid %u, %zu B shared), %d registers, %d local B, %d blocks/SM\n",
              label, ms / launches, launches, grid, smem, attr.numRegs, (int)attr.localSizeBytes, blocks);
  return ms / launches;
}

template <int V>
float time_variant(const Buffers& B, uint grid, int launches) {
  cudaEvent_t e0, e1;
  CHECK(cudaEventCreate(&e0));
  CHECK(cudaEventCreate(&e1));
  // Warm-up for clocks (the GPU idles at 345 MHz): ~1 s of launches.
  auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < std::chrono::milliseconds(1000)) {
    pose_fused<V><<<grid, 64>>>(B);
    CHECK(cudaDeviceSynchronize());
  }
  CHECK(cudaEventRecord(e0));
  for (int i = 0; i < launches; ++i) pose_fused<V><<<grid, 64>>>(B);
  CHECK(cudaEventRecord(e1));
  CHECK(cudaEventSynchronize(e1));
  float ms = 0.f;
  CHECK(cudaEventElapsedTime(&ms, e0, e1));
  cudaFuncAttributes attr{};
  CHECK(cudaFuncGetAttributes(&attr, pose_fused<V>));
  int blocks = 0;
  CHECK(cudaOccupancyMaxActiveBlocksPerMultiprocessor(&blocks, pose_fused<V>, 64, 0));
  std::printf("variant %d: %.4f ms per pass (%d launches, grid %u), %d registers, %d local B, %d blocks/SM\n", V,
              ms / launches, launches, grid, attr.numRegs, (int)attr.localSizeBytes, blocks);
  return ms / launches;
}

// The device's local poses, copied to the host.
std::vector<PoseTransform> download_poses(const PoseTransform* device, size_t n) {
  std::vector<PoseTransform> host(n);
  CHECK(cudaMemcpy(host.data(), device, n * sizeof(PoseTransform), cudaMemcpyDeviceToHost));
  return host;
}

// Prints how many of the device's local poses differ, bit for bit, from `ref`.
void report_differing(const char* label, const PoseTransform* device, const std::vector<PoseTransform>& ref,
                      const char* against) {
  const std::vector<PoseTransform> got = download_poses(device, ref.size());
  size_t diff = 0;
  for (size_t i = 0; i < ref.size(); ++i) diff += std::memcmp(&ref[i], &got[i], sizeof(PoseTransform)) != 0;
  std::printf("  variant %s: %zu of %zu poses differ from variant %s\n", label, diff, ref.size(), against);
}

int main(int argc, char** argv) {
  const uint units = argc > 1 ? (uint)std::strtoul(argv[1], nullptr, 10) : 1000000u;
  const uint grid_cap = argc > 2 ? (uint)std::strtoul(argv[2], nullptr, 10) : 8192u;
  const char* only = std::getenv("PROBE_ONLY");  // ncu: run one variant, few launches
  const uint J = 64, clips_n = 4, cpu_slots = 4, stride = 65;
  const int keys[4] = {31, 41, 51, 61};
  const float dur[4] = {1.0f, 4.0f / 3.0f, 5.0f / 3.0f, 2.0f};
  // Slerp constants as pose_math.h: u_i = 1/(i(2i+1)), v_i = i/(2i+1), the last scaled by mu.
  float u[kSlerpTerms], v[kSlerpTerms];
  for (int i = 1; i <= kSlerpTerms; ++i) {
    u[i - 1] = 1.0f / (float(i) * (2.0f * i + 1.0f));
    v[i - 1] = float(i) / (2.0f * i + 1.0f);
  }
  const float mu = 1.85298109240830f;
  u[kSlerpTerms - 1] *= mu;
  v[kSlerpTerms - 1] *= mu;
  CHECK(cudaMemcpyToSymbol(kSlerpU, u, sizeof u));
  CHECK(cudaMemcpyToSymbol(kSlerpV, v, sizeof v));

  std::vector<BakedJoint> joints(J);
  for (uint j = 0; j < J; ++j) joints[j] = BakedJoint{j == 0 ? PC_NONE : j - 1, j, {0.f, 0.2f, 0.f}, {0.f, 0.05f, 0.f, 0.99875f}, {1.f, 1.f, 1.f}};
  std::vector<float> coeffs;
  std::vector<BakedChannel> channels;
  std::vector<BakedClip> clips(clips_n);
  std::srand(7);
  auto rnd = [] { return float(std::rand()) / float(RAND_MAX) - 0.5f; };
  // Constants first: a shared block of 4 floats per (clip, joint, property) that is constant.
  for (uint c = 0; c < clips_n; ++c) {
    BakedClip& clip = clips[c];
    std::memset(&clip, 0, sizeof clip);
    clip.first_channel = c * J * 3;
    clip.duration = dur[c];
    clip.inv_duration = 1.0f / dur[c];
    clip.first_time_group = c;
    clip.time_group_count = 1;
    const uint block = (uint)coeffs.size();
    coeffs.resize(block + (size_t)keys[c] * 4 * stride * 4);
    for (size_t i = block; i < coeffs.size(); ++i) coeffs[i] = 0.1f * rnd();
    // v0 plane of rotations near a unit quaternion's w so normalization is tame.
    for (int k = 0; k < keys[c]; ++k)
      for (uint s = 0; s < stride; ++s) coeffs[block + ((size_t)(4 * k + 3) * stride + s) * 4 + 3] = 1.0f;
    for (uint j = 0; j < J; ++j) {
      BakedChannel t{}, r{}, sc{};
      if (j == 0) {
        t = BakedChannel{CHANNEL_MODE_HERMITE, c, block + 64u * 4u, CHANNEL_FLAG_ANIMATED};
      } else {
        t = BakedChannel{CHANNEL_MODE_CONSTANT, PC_NONE, (uint)coeffs.size(), 0u};
        coeffs.insert(coeffs.end(), {0.f, 0.2f, 0.f, 0.f});
      }
      r = BakedChannel{CHANNEL_MODE_HERMITE, c, block + j * 4u, CHANNEL_FLAG_ANIMATED | CHANNEL_FLAG_ROTATION};
      sc = BakedChannel{CHANNEL_MODE_CONSTANT, PC_NONE, (uint)coeffs.size(), 0u};
      coeffs.insert(coeffs.end(), {1.f, 1.f, 1.f, 0.f});
      channels.push_back(t);
      channels.push_back(r);
      channels.push_back(sc);
    }
  }
  std::vector<Contributor> contributors((size_t)units * cpu_slots);
  std::vector<LayerPoseRequest> requests(units);
  std::vector<uint4> segments((size_t)units * cpu_slots);
  for (uint un = 0; un < units; ++un) {
    const uint pair = (un % 5u == 0u) ? 2u : 0u;  // some units in the other tree state
    const float w = 0.5f + 0.5f * rnd();
    for (uint s = 0; s < 2; ++s) {
      const uint c = pair + s;
      const float tm = (rnd() + 0.5f) * dur[c] * 0.999f;
      contributors[(size_t)un * cpu_slots + s] = Contributor{c, tm, s == 0 ? w : 1.0f - w, CONTRIB_WRITE_DEFAULTS};
      const float dt = dur[c] / float(keys[c] - 1);
      uint k = (uint)(tm / dt);
      if (k > (uint)keys[c] - 1) k = keys[c] - 1;
      const uint k1 = k + 1 < (uint)keys[c] ? k + 1 : k;
      float sp = (tm - float(k) * dt) / dt;
      sp = sp < 0.f ? 0.f : sp > 1.f ? 1.f : sp;
      uint sb;
      std::memcpy(&sb, &sp, 4);
      segments[(size_t)un * cpu_slots + s] = make_uint4(k, k1, sb, stride);
    }
    requests[un] = LayerPoseRequest{2u, 0.f, 0u, 1.f};
  }
  BakedLayer layer{};
  layer.blending = 0u;
  layer.mask = PC_NONE;
  layer.synced_layer = PC_NONE;
  layer.max_contributors = cpu_slots;
  layer.default_weight = 1.f;
  std::vector<BakedLayer> layers{layer};
  std::vector<uint> matrix_units(units, 0u);

  // Coefficients as vec4s (every first_coeff is a multiple of 4, as on the GPU).
  std::vector<float4> c4(coeffs.size() / 4);
  std::memcpy(c4.data(), coeffs.data(), c4.size() * sizeof(float4));

  // Property-major records for variant 12: clip c's record (slot k, joint j) at c*3J + k*J + j.
  std::vector<BakedChannel> channels_pm(channels.size());
  for (uint c = 0; c < clips_n; ++c)
    for (uint j = 0; j < J; ++j)
      for (uint k = 0; k < 3; ++k) channels_pm[c * 3 * J + k * J + j] = channels[c * 3 * J + j * 3 + k];
  Buffers B{};
  B.joints = upload(joints);
  B.clips = upload(clips);
  B.channels = upload(channels);
  B.coeffs4 = upload(c4);
  B.contributors = upload(contributors);
  B.pose_requests = upload(requests);
  B.layers = upload(layers);
  B.matrix_units = upload(matrix_units);
  B.segments = upload(segments);
  PoseTransform* out = nullptr;
  CHECK(cudaMalloc(&out, (size_t)units * J * sizeof(PoseTransform)));
  CHECK(cudaMemset(out, 0, (size_t)units * J * sizeof(PoseTransform)));
  B.local_poses = out;
  B.unit_count = units;
  B.joint_count = J;
  B.contributors_per_unit = cpu_slots;
  B.layer_count = 1;
  B.segment_groups = 1;
  const uint grid = units < grid_cap ? units : grid_cap;
  Buffers B12 = B;
  B12.channels = upload(channels_pm);
  // The lean kernels' joint records (pose_lean).
  std::vector<uint4> jrec((size_t)clips_n * J);
  for (size_t i = 0; i < jrec.size(); ++i) {
    uint w[3];
    for (uint k = 0; k < 3; ++k) {
      const BakedChannel& ch = channels[i * 3 + k];
      w[k] = (ch.first_coeff >> 2u) | (ch.mode == CHANNEL_MODE_HERMITE ? kLeanHermite : 0u) |
             ((ch.flags & CHANNEL_FLAG_ANIMATED) != 0u ? kLeanAnimated : 0u);
    }
    jrec[i] = make_uint4(w[0], w[1], w[2], 0u);
  }
  Buffers BL = B;
  BL.joint_records = upload(jrec);
  cudaDeviceProp prop{};
  CHECK(cudaGetDeviceProperties(&prop, 0));
  std::printf("%s, %d SMs, L2 %d MB; %u units x %u joints, %.2f GB of local poses per pass, coefficients %.0f KB\n",
              prop.name, prop.multiProcessorCount, prop.l2CacheSize >> 20, units, J,
              units * (double)J * sizeof(PoseTransform) * 1e-9, coeffs.size() * 4.0 / 1024.0);

  if (only != nullptr) {  // for ncu: a few launches of one variant
    const int vsel = std::atoi(only);
    for (int i = 0; i < 3; ++i) {
      switch (vsel) {
        case 1: pose_fused<1><<<grid, 64>>>(B); break;
        case 2: pose_fused<2><<<grid, 64>>>(B); break;
        case 4: pose_fused<4><<<grid, 64>>>(B); break;
        case 5: pose_fused<5><<<grid, 64>>>(B); break;
        case 6: pose_fused<6><<<grid, 64>>>(B); break;
        case 7: pose_fused<7><<<grid, 64>>>(B); break;
        case 8: pose_fused<8><<<grid, 64>>>(B); break;
        case 9: pose_fused<9><<<grid, 64>>>(B); break;
        case 10: pose_fused<10><<<grid, 64>>>(B); break;
        case 11: pose_fused<11><<<grid, 64>>>(B); break;
        case 12: pose_fused<12><<<grid, 64>>>(B12); break;
        case 13: pose_fused<13><<<grid, 64>>>(B); break;
        case 14: pose_fused<14><<<grid, 64>>>(B); break;
        case 15: pose_fused<15><<<grid, 64>>>(B); break;
        case 16: pose_fused<16><<<grid, 64>>>(B12); break;
        case 17: pose_fused<17><<<grid, 64>>>(B12); break;
        case 18: pose_fused<18><<<grid, 64>>>(B); break;
        case 19: pose_fused<19><<<grid, 64>>>(B); break;
        case 101: pose_lean<1><<<grid, 64>>>(BL); break;
        case 102: pose_lean<2><<<grid, 64>>>(BL); break;
        default: pose_fused<0><<<grid, 64>>>(B); break;
      }
    }
    CHECK(cudaDeviceSynchronize());
    return 0;
  }

  if (argc > 3 && std::strcmp(argv[3], "smem") == 0) {  // shared memory declared but unused
    // pose_fused.comp declares 3,076 bytes (its matrices path's s_model and s_max_depth) that the
    // local-only path never touches: what does their allocation cost (occupancy, L1 carve-out)?
    for (int round = 0; round < 2; ++round) {
      time_kernel("15", pose_fused<15>, B, grid, 50, 0);
      time_kernel("15 with 3076 B shared", pose_fused<15>, B, grid, 50, 3076);
      time_kernel("18", pose_fused<18>, B, grid, 50, 0);
      time_kernel("18 with 3076 B shared", pose_fused<18>, B, grid, 50, 3076);
    }
    return 0;
  }
  const size_t n = (size_t)units * J;
  if (argc > 3 && std::strcmp(argv[3], "latency") == 0) {  // preloading and occupancy
    pose_fused<8><<<grid, 64>>>(B);
    const std::vector<PoseTransform> ref = download_poses(out, n);
    auto check = [&](const char* label) { report_differing(label, out, ref, "8"); };
    pose_fused<18><<<grid, 64>>>(B);
    check("18");
    pose_fused<19><<<grid, 64>>>(B);
    check("19");
    pose_fused_occ24<15><<<grid, 64>>>(B);
    check("15 occ24");
    pose_fused_occ24<19><<<grid, 64>>>(B);
    check("19 occ24");
    // 14 workgroups per SM (28 warps): the occupancy that 72 registers allow, as in Vulkan.
    const size_t smem14 = 228 * 1024 / 14 - 1024;
    for (int round = 0; round < 2; ++round) {
      time_kernel("15", pose_fused<15>, B, grid, 50, 0);
      time_kernel("15 at 14 blocks", pose_fused<15>, B, grid, 50, smem14);
      time_kernel("18", pose_fused<18>, B, grid, 50, 0);
      time_kernel("19", pose_fused<19>, B, grid, 50, 0);
      time_kernel("15 occ24", pose_fused_occ24<15>, B, grid, 50, 0);
      time_kernel("19 occ24", pose_fused_occ24<19>, B, grid, 50, 0);
      time_kernel("19 at 14 blocks", pose_fused<19>, B, grid, 50, smem14);
    }
    return 0;
  }
  if (argc > 3 && std::strcmp(argv[3], "lean") == 0) {  // packed joint records, 1 or 2 joints per lane
    pose_fused<8><<<grid, 64>>>(B);
    const std::vector<PoseTransform> ref = download_poses(out, n);
    pose_lean<1><<<grid, 64>>>(BL);
    report_differing("lean1", out, ref, "8");
    pose_lean<2><<<grid, 64>>>(BL);
    report_differing("lean2", out, ref, "8");
    for (int round = 0; round < 2; ++round) {
      time_kernel("15", pose_fused<15>, B, grid, 50, 0);
      time_kernel("lean1", pose_lean<1>, BL, grid, 50, 0);
      time_kernel("lean2", pose_lean<2>, BL, grid, 50, 0);
      time_kernel("lean2 at half the grid", pose_lean<2>, BL, grid / 2, 50, 0);
      time_kernel("15 with 3076 B shared", pose_fused<15>, B, grid, 50, 3076);
      time_kernel("lean1 with 3076 B shared", pose_lean<1>, BL, grid, 50, 3076);
    }
    return 0;
  }
  if (argc > 3 && std::strcmp(argv[3], "records") == 0) {  // the channel-record variants
    pose_fused<8><<<grid, 64>>>(B);
    const std::vector<PoseTransform> ref = download_poses(out, n);
    auto check = [&](int vid) { report_differing(std::to_string(vid).c_str(), out, ref, "8"); };
    pose_fused<15><<<grid, 64>>>(B);
    check(15);
    pose_fused<16><<<grid, 64>>>(B12);
    check(16);
    pose_fused<17><<<grid, 64>>>(B12);
    check(17);
    for (int round = 0; round < 2; ++round) {
      time_variant<8>(B, grid, 50);
      time_variant<15>(B, grid, 50);
      time_variant<16>(B12, grid, 50);
      time_variant<17>(B12, grid, 50);
    }
    return 0;
  }
  if (argc > 3 && std::strcmp(argv[3], "short") == 0) {  // the layout variants only
    // 13's poses are 8's, transposed within each unit: check that before timing.
    pose_fused<8><<<grid, 64>>>(B);
    const std::vector<PoseTransform> aos = download_poses(out, n);
    pose_fused<13><<<grid, 64>>>(B);
    const std::vector<PoseTransform> soa = download_poses(out, n);
    size_t diff = 0;
    for (size_t un = 0; un < units; ++un)
      for (uint j = 0; j < J; ++j) {
        const float* a = reinterpret_cast<const float*>(&aos[un * J + j]);
        const float* b = reinterpret_cast<const float*>(&soa[un * J]);
        for (uint c = 0; c < 10; ++c) diff += std::memcmp(&a[c], &b[c * J + j], 4) != 0;
      }
    std::printf("  variant 13: %zu of %zu floats differ from variant 8 transposed\n", diff, n * 10);
    for (int round = 0; round < 2; ++round) {
      time_variant<8>(B, grid, 50);
      time_variant<13>(B, grid, 50);
      time_variant<10>(B, grid, 50);
      time_variant<14>(B, grid, 50);
      time_variant<8>(B, 65535, 50);
      time_variant<13>(B, 65535, 50);
    }
    return 0;
  }
  std::vector<PoseTransform> ref;
  auto check_same = [&](int vid) { report_differing(std::to_string(vid).c_str(), out, ref, "0"); };
  const int launches = 50;
  for (int round = 0; round < 2; ++round) {
    time_variant<0>(B, grid, launches);
    ref = download_poses(out, n);
    time_variant<1>(B, grid, launches);
    check_same(1);
    time_variant<2>(B, grid, launches);
    check_same(2);
    time_variant<5>(B, grid, launches);
    check_same(5);
    time_variant<6>(B, grid, launches);
    check_same(6);
    time_variant<7>(B, grid, launches);
    check_same(7);
    time_variant<8>(B, grid, launches);
    check_same(8);
    time_variant<11>(B, grid, launches);
    check_same(11);
    time_variant<12>(B12, grid, launches);
    check_same(12);
    time_variant<3>(B, grid, launches);
    time_variant<4>(B, grid, launches);
    time_variant<9>(B, grid, launches);
    time_variant<10>(B, grid, launches);
  }
  for (uint g : {16384u, 65536u}) time_variant<8>(B, g < units ? g : units, launches);
  for (uint g : {16384u, 65536u}) time_variant<11>(B, g < units ? g : units, launches);
  return 0;
}
