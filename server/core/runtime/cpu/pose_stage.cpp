// Pose stage, SIMD form of pose_stage_scalar.cpp (the reference that defines every operation's
// order; results are bit-identical). Units are evaluated in groups of 8 (AVX2) or 4 (SSE2):
//  * sampling, blending and compositing unit by unit. The common case -- one override layer
//    without mask, frozen pose or float curves, 1..4 clip contributors -- takes the fused path:
//    a per-rig plan (PosePlan, cached in the scratch) lists every clip's Hermite / constant /
//    slerp channels, so sampling runs branch-free lists into per-clip buffers (constants stay
//    in place), then 4 joints at a time are accumulated, filled, normalized and composited in
//    registers. Everything else takes the general path: one K2 lookup per time group, channels
//    as 4-wide vectors into the layer accumulators, then compositing;
//  * hierarchy and skinning of the whole group with one unit per vector lane (pose_wide.h;
//    the AVX2 kernel is pose_stage_avx2.cpp, chosen at run time).
// No allocation once the scratch is sized (PoseScratch::reserve, one plan per rig).
#include "core/runtime/cpu/pose_stage.h"

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#define POSECAST_POSE_WIDE_KERNEL
#include "core/runtime/cpu/pose_wide.h"

#include "core/runtime/cpu/hierarchy.h"
#include "core/runtime/cpu/pose_simd.h"
#include "core/runtime/cpu/sampling.h"
#include "core/runtime/math/pose_math.h"

namespace posecast::cpu {

using namespace baked;

namespace {
constexpr std::uint32_t kFusedMaxContributors = 4;  // the fused path's limit (more: the general path)
constexpr std::size_t kMaxClipSampleBytes = std::size_t{4} << 20;  // PosePlan::clip_samples of one plan
}  // namespace

void PoseScratch::reserve(std::uint32_t joint_count, std::uint32_t float_curve_count) {
  const std::size_t props = std::size_t{joint_count} * CHANNELS_PER_JOINT + float_curve_count;
  if (sample.size() < joint_count) sample.resize(joint_count);
  if (layer.size() < joint_count) layer.resize(joint_count);
  if (joint_accum.size() < joint_count) joint_accum.resize(joint_count);
  if (rot_accum.size() < (joint_count + 3) / 4) rot_accum.resize((joint_count + 3) / 4);
  if (accum.size() < float_curve_count) accum.resize(float_curve_count);
  if (float_ref.size() < float_curve_count) float_ref.resize(float_curve_count);
  if (written.size() < props) written.resize(props);
  // Time groups of a clip <= its channels; the fused path keeps kFusedMaxContributors clips' segments.
  if (segments.size() < kFusedMaxContributors * props) segments.resize(kFusedMaxContributors * props);
  const std::size_t soa = wide::soa_floats(joint_count, 8) + 8;  // + 8: 32-byte alignment
  if (model_soa.size() < soa) model_soa.resize(soa);
}

PoseIsa best_pose_isa() {
  // POSECAST_POSE_ISA=sse2 forces the SSE2 path (A/B measurements).
  static const PoseIsa isa = [] {
    const char* env = std::getenv("POSECAST_POSE_ISA");
    if (env && std::strcmp(env, "sse2") == 0) return PoseIsa::kSse2;
    return wide::cpu_has_avx2() ? PoseIsa::kAvx2 : PoseIsa::kSse2;
  }();
  return isa;
}

namespace wide {

bool cpu_has_avx2() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") != 0;
}

namespace {

struct Sse2 {
  using V = __m128;
  static V add(V a, V b) { return _mm_add_ps(a, b); }
  static V sub(V a, V b) { return _mm_sub_ps(a, b); }
  static V mul(V a, V b) { return _mm_mul_ps(a, b); }
  static V set1(float x) { return _mm_set1_ps(x); }
  static void load4(const float* p, std::size_t stride, std::size_t o, V r[4]) {
    r[0] = _mm_loadu_ps(p + o), r[1] = _mm_loadu_ps(p + stride + o), r[2] = _mm_loadu_ps(p + 2 * stride + o),
    r[3] = _mm_loadu_ps(p + 3 * stride + o);
    _MM_TRANSPOSE4_PS(r[0], r[1], r[2], r[3]);
  }
  // As Avx2::load_pose (pose_stage_avx2.cpp), 4 units.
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
      _MM_TRANSPOSE4_PS(r0, r1, r2, r3);
      _mm_storeu_ps(p + 4 * row, r0);
      _mm_storeu_ps(p + stride + 4 * row, r1);
      _mm_storeu_ps(p + 2 * stride + 4 * row, r2);
      _mm_storeu_ps(p + 3 * stride + 4 * row, r3);
    }
  }
};

}  // namespace

void hierarchy_skin_sse2_x4(const HierarchyArgs& a) { hierarchy_skin<Sse2>(a); }

}  // namespace wide

namespace {

inline __m128 load3(const float* p) { return _mm_setr_ps(p[0], p[1], p[2], 0.0f); }
inline void store3(float* p, __m128 v) {
  alignas(16) float tmp[4];
  _mm_store_ps(tmp, v);
  p[0] = tmp[0];
  p[1] = tmp[1];
  p[2] = tmp[2];
}
inline __m128 identity_q() { return _mm_setr_ps(0.0f, 0.0f, 0.0f, 1.0f); }

// eval_channel (sampling.cpp) as a vector, without the final K7 normalization.
__attribute__((always_inline)) inline __m128 eval_raw(const BakedRig& rig, const BakedChannel& ch,
                                                      const SegmentRef* segs, std::uint32_t first_group) {
  const float* c = rig.coeffs.data() + ch.first_coeff;
  if (ch.mode == CHANNEL_MODE_HERMITE) {
    const SegmentRef seg = segs[ch.time_group - first_group];
    return simd::hermite(c + seg.hermite_offset(), seg.hermite_plane(), _mm_set1_ps(seg.s));
  }
  if (ch.mode == CHANNEL_MODE_SLERP) {
    const SegmentRef seg = segs[ch.time_group - first_group];
    const std::uint32_t n = rig.time_groups[ch.time_group].key_count;
    const std::uint32_t k1 = seg.key + 1 < n ? seg.key + 1 : seg.key;
    return simd::quat_slerp(c + 4u * seg.key, c + 4u * k1, seg.s);
  }
  return _mm_loadu_ps(c);
}
// Whether eval_channel normalizes this channel's value: Hermite rotations (K7). Constants are
// baked normalized, and slerp keys too, which the slerp keeps unit (docs/pipeline.md).
inline bool normalizes(const BakedChannel& ch) {
  return ch.mode == CHANNEL_MODE_HERMITE && (ch.flags & CHANNEL_FLAG_ROTATION) != 0;
}
__attribute__((always_inline)) inline __m128 eval(const BakedRig& rig, const BakedChannel& ch, const SegmentRef* segs,
                                                  std::uint32_t first_group) {
  const __m128 y = eval_raw(rig, ch, segs, first_group);
  return normalizes(ch) ? simd::quat_normalize(y) : y;
}

inline __m128 select(__m128 mask, __m128 a, __m128 b) { return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b)); }

// quat_normalize on 4 quaternions in SoA form (lanes = joints): the same per-lane operations.
inline void normalize_soa(__m128& x, __m128& y, __m128& z, __m128& w) {
  const __m128 n2 = _mm_add_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(x, x), _mm_mul_ps(y, y)), _mm_mul_ps(z, z)), _mm_mul_ps(w, w));
  const __m128 ok = _mm_cmpgt_ps(n2, _mm_set1_ps(1e-24f));
  const __m128 inv = simd::inv_sqrt(n2);
  x = _mm_and_ps(ok, _mm_mul_ps(x, inv));
  y = _mm_and_ps(ok, _mm_mul_ps(y, inv));
  z = _mm_and_ps(ok, _mm_mul_ps(z, inv));
  w = select(ok, _mm_mul_ps(w, inv), _mm_set1_ps(1.0f));
}

// Q3 accumulation on SoA quaternions.
inline void add_rotation_soa(RotBlock& a, __m128 x, __m128 y, __m128 z, __m128 w, __m128 weight, bool first) {
  if (first) {
    _mm_store_ps(a.x, _mm_mul_ps(weight, x));
    _mm_store_ps(a.y, _mm_mul_ps(weight, y));
    _mm_store_ps(a.z, _mm_mul_ps(weight, z));
    _mm_store_ps(a.w, _mm_mul_ps(weight, w));
    return;
  }
  const __m128 ax = _mm_load_ps(a.x), ay = _mm_load_ps(a.y), az = _mm_load_ps(a.z), aw = _mm_load_ps(a.w);
  const __m128 d = _mm_add_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(ax, x), _mm_mul_ps(ay, y)), _mm_mul_ps(az, z)), _mm_mul_ps(aw, w));
  const __m128 neg = _mm_and_ps(_mm_cmplt_ps(d, _mm_setzero_ps()), _mm_set1_ps(-0.0f));
  const __m128 sw = _mm_xor_ps(weight, neg);
  _mm_store_ps(a.x, _mm_add_ps(ax, _mm_mul_ps(sw, x)));
  _mm_store_ps(a.y, _mm_add_ps(ay, _mm_mul_ps(sw, y)));
  _mm_store_ps(a.z, _mm_add_ps(az, _mm_mul_ps(sw, z)));
  _mm_store_ps(a.w, _mm_add_ps(aw, _mm_mul_ps(sw, w)));
}

// Q2: acc = w*v (first) or acc + w*v.
inline __m128 add_linear(__m128 acc, __m128 v, __m128 w, bool first) {
  return first ? _mm_mul_ps(w, v) : _mm_add_ps(acc, _mm_mul_ps(w, v));
}
// ref⁻¹ ⊗ v (pmath::quat_conjugate + quat_mul), scalar: additive layers only.
inline __m128 delta_rotation(__m128 v, const float* ref) {
  alignas(16) float vv[4], inv[4], out[4];
  _mm_store_ps(vv, v);
  pmath::quat_conjugate(ref, inv);
  pmath::quat_mul(inv, vv, out);
  return _mm_load_ps(out);
}

struct LayerJob {
  const BakedRig& rig;
  const BakedLayer& layer;
  bool additive;
  std::uint32_t joints;
  std::uint32_t floats;
  const PoseTransform* below;
  const float* below_floats;
  JointAccum* acc;   // translations and scales (rotations live in rot until finish_layer)
  RotBlock* rot;     // rotation accumulators, 4 joints per block (SoA)
  float* acc_floats;
  std::uint8_t* written;
};

void add_clip(const LayerJob& job, PoseScratch& scratch, const Contributor& c, bool first) {
  const BakedRig& rig = job.rig;
  const BakedClip& clip = rig.clips[c.clip];
  locate_clip_segments(rig, clip, c.time, scratch.segments);
  const SegmentRef* segs = scratch.segments.data();
  const std::uint32_t g0 = clip.first_time_group;
  const bool wd = (c.flags & CONTRIB_WRITE_DEFAULTS) != 0;
  const PoseTransform* ref = job.additive ? &rig.reference_poses[clip.reference_pose] : nullptr;
  const BakedChannel* ch = &rig.channels[clip.first_channel];
  const __m128 w = _mm_set1_ps(c.weight);
  for (std::uint32_t jb = 0; jb < job.joints; jb += 4) {
    alignas(16) float q[4][4];
    alignas(16) std::uint32_t norm[4];
    for (std::uint32_t lane = 0; lane < 4; ++lane) {
      const std::uint32_t j = jb + lane;
      if (j >= job.joints) {  // padding lanes: identity, never stored
        _mm_store_ps(q[lane], identity_q());
        norm[lane] = 0;
        continue;
      }
      const BakedChannel* jc = ch + j * CHANNELS_PER_JOINT;
      std::uint8_t* wr = job.written + j * CHANNELS_PER_JOINT;
      JointAccum& a = job.acc[j];
      __m128 vt, vr, vs;
      if ((jc[0].flags & CHANNEL_FLAG_ANIMATED) || wd) {
        vt = eval(rig, jc[0], segs, g0);
        if (ref) vt = _mm_sub_ps(vt, load3(ref[j].t));
        wr[0] = 1;
      } else {
        vt = ref ? _mm_setzero_ps() : load3(job.below[j].t);
      }
      norm[lane] = 0;
      if ((jc[1].flags & CHANNEL_FLAG_ANIMATED) || wd) {
        if (ref) {
          vr = delta_rotation(eval(rig, jc[1], segs, g0), ref[j].r);
        } else {
          vr = eval_raw(rig, jc[1], segs, g0);  // normalized below, 4 joints at once
          norm[lane] = normalizes(jc[1]) ? 0xFFFFFFFFu : 0u;
        }
        wr[1] = 1;
      } else {
        vr = ref ? identity_q() : _mm_loadu_ps(job.below[j].r);
      }
      _mm_store_ps(q[lane], vr);
      if ((jc[2].flags & CHANNEL_FLAG_ANIMATED) || wd) {
        vs = eval(rig, jc[2], segs, g0);
        if (ref) vs = _mm_sub_ps(vs, load3(ref[j].s));
        wr[2] = 1;
      } else {
        vs = ref ? _mm_setzero_ps() : load3(job.below[j].s);
      }
      _mm_store_ps(a.t, add_linear(_mm_load_ps(a.t), vt, w, first));
      _mm_store_ps(a.s, add_linear(_mm_load_ps(a.s), vs, w, first));
    }
    __m128 x = _mm_load_ps(q[0]), y = _mm_load_ps(q[1]), z = _mm_load_ps(q[2]), qw = _mm_load_ps(q[3]);
    _MM_TRANSPOSE4_PS(x, y, z, qw);
    const __m128 m = _mm_castsi128_ps(_mm_load_si128(reinterpret_cast<const __m128i*>(norm)));
    __m128 nx = x, ny = y, nz = z, nw = qw;
    normalize_soa(nx, ny, nz, nw);
    add_rotation_soa(job.rot[jb / 4], select(m, nx, x), select(m, ny, y), select(m, nz, z), select(m, nw, qw), w, first);
  }
  if (job.floats == 0) return;
  if (ref) sample_float_curves(rig, clip.reference_clip, clip.reference_time, scratch.float_ref);
  const BakedChannel* fch = &rig.channels[clip.first_float_curve];
  std::uint8_t* wr = job.written + job.joints * CHANNELS_PER_JOINT;
  for (std::uint32_t i = 0; i < job.floats; ++i) {
    float v[4];
    float value;
    if ((fch[i].flags & CHANNEL_FLAG_ANIMATED) || wd) {
      eval_channel(rig, fch[i], clip, segs, v);
      wr[i] = 1;
      value = ref ? v[0] - scratch.float_ref[i] : v[0];
    } else {
      value = ref ? 0.0f : job.below_floats[i];
    }
    job.acc_floats[i] = first ? c.weight * value : job.acc_floats[i] + c.weight * value;
  }
}

void add_frozen(const LayerJob& job, const PoseTransform* frozen, float weight, bool first) {
  const __m128 w = _mm_set1_ps(weight);
  for (std::uint32_t j = 0; j < job.joints; ++j) {
    JointAccum& a = job.acc[j];
    _mm_store_ps(a.t, add_linear(_mm_load_ps(a.t), load3(frozen[j].t), w, first));
    _mm_store_ps(a.s, add_linear(_mm_load_ps(a.s), load3(frozen[j].s), w, first));
    std::uint8_t* wr = job.written + j * CHANNELS_PER_JOINT;
    wr[0] = wr[1] = wr[2] = 1;
  }
  for (std::uint32_t jb = 0; jb < job.joints; jb += 4) {
    __m128 v[4];
    for (std::uint32_t lane = 0; lane < 4; ++lane)
      v[lane] = jb + lane < job.joints ? _mm_loadu_ps(frozen[jb + lane].r) : identity_q();
    _MM_TRANSPOSE4_PS(v[0], v[1], v[2], v[3]);
    add_rotation_soa(job.rot[jb / 4], v[0], v[1], v[2], v[3], w, first);
  }
  for (std::uint32_t i = 0; i < job.floats; ++i) {
    const float value = job.additive ? 0.0f : job.below_floats[i];
    job.acc_floats[i] = first ? weight * value : job.acc_floats[i] + weight * value;
  }
}

void finish_layer(const LayerJob& job, float wsum) {
  const bool fill = wsum < 1.0f;
  const __m128 missing = _mm_set1_ps(1.0f - wsum);
  for (std::uint32_t j = 0; j < job.joints; ++j) {
    JointAccum& a = job.acc[j];
    if (fill) {
      const BakedJoint& bj = job.rig.joints[j];
      const __m128 dt = job.additive ? _mm_setzero_ps() : load3(bj.bind_t);
      const __m128 ds = job.additive ? _mm_setzero_ps() : load3(bj.bind_s);
      _mm_store_ps(a.t, add_linear(_mm_load_ps(a.t), dt, missing, false));
      _mm_store_ps(a.s, add_linear(_mm_load_ps(a.s), ds, missing, false));
    }
  }
  for (std::uint32_t jb = 0; jb < job.joints; jb += 4) {
    RotBlock& b = job.rot[jb / 4];
    if (fill) {
      __m128 v[4];
      for (std::uint32_t lane = 0; lane < 4; ++lane)
        v[lane] = job.additive || jb + lane >= job.joints ? identity_q() : _mm_loadu_ps(job.rig.joints[jb + lane].bind_r);
      _MM_TRANSPOSE4_PS(v[0], v[1], v[2], v[3]);
      add_rotation_soa(b, v[0], v[1], v[2], v[3], missing, false);
    }
    __m128 x = _mm_load_ps(b.x), y = _mm_load_ps(b.y), z = _mm_load_ps(b.z), w = _mm_load_ps(b.w);
    normalize_soa(x, y, z, w);
    _MM_TRANSPOSE4_PS(x, y, z, w);
    const __m128 rows[4] = {x, y, z, w};
    for (std::uint32_t lane = 0; lane < 4 && jb + lane < job.joints; ++lane) _mm_store_ps(job.acc[jb + lane].r, rows[lane]);
  }
}

void store_pose(const JointAccum& a, PoseTransform& p) {
  std::memcpy(p.t, a.t, sizeof p.t);
  std::memcpy(p.r, a.r, sizeof p.r);
  std::memcpy(p.s, a.s, sizeof p.s);
}

void composite(const LayerJob& job, PoseTransform* out, float* out_floats, float w_layer) {
  const float* mask = job.layer.mask == PC_NONE ? nullptr : &job.rig.mask_weights[job.layer.mask];
  for (std::uint32_t j = 0; j < job.joints; ++j) {
    const std::uint8_t* wr = job.written + j * CHANNELS_PER_JOINT;
    const float a = mask ? w_layer * mask[j] : w_layer;
    const JointAccum& l = job.acc[j];
    PoseTransform& o = out[j];
    if (job.additive) {
      if (wr[0])
        for (int i = 0; i < 3; ++i) o.t[i] = o.t[i] + a * l.t[i];
      if (wr[1]) {
        float p[4], q[4];
        pmath::quat_pow_nlerp(l.r, a, p);
        pmath::quat_mul(o.r, p, q);
        pmath::quat_normalize(q);
        std::copy_n(q, 4, o.r);
      }
      if (wr[2])
        for (int i = 0; i < 3; ++i) o.s[i] = o.s[i] + a * l.s[i];
    } else if (a >= 1.0f) {  // element copies: std::copy_n would become a memmove call here
      if (wr[0]) o.t[0] = l.t[0], o.t[1] = l.t[1], o.t[2] = l.t[2];
      if (wr[1]) _mm_storeu_ps(o.r, _mm_load_ps(l.r));
      if (wr[2]) o.s[0] = l.s[0], o.s[1] = l.s[1], o.s[2] = l.s[2];
    } else {
      if (wr[0])
        for (int i = 0; i < 3; ++i) o.t[i] = pmath::lerp(o.t[i], l.t[i], a);
      if (wr[1]) {
        float q[4];
        pmath::quat_nlerp(o.r, l.r, a, q);
        std::copy_n(q, 4, o.r);
      }
      if (wr[2])
        for (int i = 0; i < 3; ++i) o.s[i] = pmath::lerp(o.s[i], l.s[i], a);
    }
  }
  const std::uint8_t* wr = job.written + job.joints * CHANNELS_PER_JOINT;
  for (std::uint32_t i = 0; i < job.floats; ++i) {
    if (!wr[i]) continue;
    if (job.additive)
      out_floats[i] = out_floats[i] + w_layer * job.acc_floats[i];
    else if (w_layer >= 1.0f)
      out_floats[i] = job.acc_floats[i];
    else
      out_floats[i] = pmath::lerp(out_floats[i], job.acc_floats[i], w_layer);
  }
}

// local_to_model + skinning_matrices (hierarchy.cpp) with 4-wide rows.
void hierarchy_and_skin(const BakedRig& rig, const PoseTransform* local, Mat3x4* model, Mat3x4* skin) {
  const std::uint32_t n = rig.joint_count();
  const BakedJoint* joints = rig.joints.data();
  const Mat3x4* inv_bind = rig.inverse_bind.data();
  for (std::uint32_t j = 0; j < n; ++j) {
    const Mat3x4 l = to_mat3x4(local[j]);
    const std::uint32_t p = joints[j].parent;
    if (p == PC_NONE)
      model[j] = l;
    else
      simd::mul3x4(model[p].m, l.m, model[j].m);
    simd::mul3x4(model[j].m, inv_bind[j].m, skin[j].m);
  }
}

// Q3 accumulation on SoA quaternions held in registers (add_rotation_soa without the stores).
__attribute__((always_inline)) inline void add_rotation_reg(__m128& ax, __m128& ay, __m128& az, __m128& aw, __m128 x,
                                                            __m128 y, __m128 z, __m128 w, __m128 weight, bool first) {
  if (first) {
    ax = _mm_mul_ps(weight, x), ay = _mm_mul_ps(weight, y), az = _mm_mul_ps(weight, z), aw = _mm_mul_ps(weight, w);
    return;
  }
  const __m128 d = _mm_add_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(ax, x), _mm_mul_ps(ay, y)), _mm_mul_ps(az, z)), _mm_mul_ps(aw, w));
  const __m128 neg = _mm_and_ps(_mm_cmplt_ps(d, _mm_setzero_ps()), _mm_set1_ps(-0.0f));
  const __m128 sw = _mm_xor_ps(weight, neg);
  ax = _mm_add_ps(ax, _mm_mul_ps(sw, x));
  ay = _mm_add_ps(ay, _mm_mul_ps(sw, y));
  az = _mm_add_ps(az, _mm_mul_ps(sw, z));
  aw = _mm_add_ps(aw, _mm_mul_ps(sw, w));
}

inline void store3_fast(float* p, __m128 v) {
  _mm_storel_pi(reinterpret_cast<__m64*>(p), v);
  _mm_store_ss(p + 2, _mm_movehl_ps(v, v));
}

// simd::quat_slerp of 4 slerp channels at once, one channel per lane (SoA): per lane the
// same operations as pmath::quat_slerp, so the same bits.
void slerp_x4(const float* coeffs, const PlanChannel* e, const SegmentRef* segs, Vec4* out) {
  __m128 a[4], b[4];
  alignas(16) float s[4];
  for (int i = 0; i < 4; ++i) {
    const SegmentRef seg = segs[e[i].group];
    const std::uint32_t keys = e[i].extra >> 1;
    const std::uint32_t k1 = seg.key + 1 < keys ? seg.key + 1 : seg.key;
    a[i] = _mm_loadu_ps(coeffs + e[i].coeff + 4u * seg.key);
    b[i] = _mm_loadu_ps(coeffs + e[i].coeff + 4u * k1);
    s[i] = seg.s;
  }
  _MM_TRANSPOSE4_PS(a[0], a[1], a[2], a[3]);
  _MM_TRANSPOSE4_PS(b[0], b[1], b[2], b[3]);
  const __m128 one = _mm_set1_ps(1.0f);
  __m128 x = _mm_add_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(a[0], b[0]), _mm_mul_ps(a[1], b[1])), _mm_mul_ps(a[2], b[2])),
                        _mm_mul_ps(a[3], b[3]));
  const __m128 neg = _mm_cmplt_ps(x, _mm_setzero_ps());
  const __m128 sign_bit = _mm_and_ps(neg, _mm_set1_ps(-0.0f));
  x = _mm_xor_ps(x, sign_bit);                        // x = -x where x < 0
  x = select(_mm_cmpgt_ps(x, one), one, x);           // x = 1 where x > 1
  const __m128 sign = _mm_xor_ps(one, sign_bit);      // -1 where x was < 0
  const __m128 xm1 = _mm_sub_ps(x, one);
  const __m128 u1 = _mm_load_ps(s), u0 = _mm_sub_ps(one, u1);
  const __m128 uu0 = _mm_mul_ps(u0, u0), uu1 = _mm_mul_ps(u1, u1);
  // pmath::slerp_term_count per lane: a lane starts its series at 1 where its form begins, so each
  // block of factors runs where any lane needs it and the others keep 1 (NaN lanes take all 16).
  const __m128 past8 = _mm_cmpnge_ps(xm1, _mm_set1_ps(pmath::kSlerpMinXm1For8Terms));
  const __m128 past4 = _mm_cmpnge_ps(xm1, _mm_set1_ps(pmath::kSlerpMinXm1For4Terms));
  __m128 acc0 = one, acc1 = one;
  const auto factors = [&](int from, int to) {
    for (int i = from - 1; i >= to; --i) {
      const __m128 ku = _mm_set1_ps(pmath::kSlerp.u[i]), kv = _mm_set1_ps(pmath::kSlerp.v[i]);
      acc0 = _mm_add_ps(one, _mm_mul_ps(_mm_mul_ps(_mm_sub_ps(_mm_mul_ps(ku, uu0), kv), xm1), acc0));
      acc1 = _mm_add_ps(one, _mm_mul_ps(_mm_mul_ps(_mm_sub_ps(_mm_mul_ps(ku, uu1), kv), xm1), acc1));
    }
  };
  static_assert(pmath::kSlerpTerms == 16);
  if (_mm_movemask_ps(past8) != 0) {
    factors(16, 8);
    acc0 = select(past8, acc0, one);
    acc1 = select(past8, acc1, one);
  }
  if (_mm_movemask_ps(past4) != 0) {
    const __m128 a0 = acc0, a1 = acc1;
    factors(8, 4);
    acc0 = select(past4, acc0, a0);
    acc1 = select(past4, acc1, a1);
  }
  factors(4, 0);
  const __m128 c0 = _mm_mul_ps(u0, acc0);
  const __m128 c1 = _mm_mul_ps(sign, _mm_mul_ps(u1, acc1));
  __m128 r[4];
  for (int k = 0; k < 4; ++k) r[k] = _mm_add_ps(_mm_mul_ps(c0, a[k]), _mm_mul_ps(c1, b[k]));
  _MM_TRANSPOSE4_PS(r[0], r[1], r[2], r[3]);
  for (int i = 0; i < 4; ++i) _mm_store_ps(out[e[i].slot].v, r[i]);
}

// Builds the plan of rig (no allocation once the vectors are large enough).
void build_plan(const std::shared_ptr<const BakedRig>& rig_ptr, PosePlan& plan) {
  const BakedRig& rig = *rig_ptr;
  const std::uint32_t joints = rig.joint_count();
  const std::uint32_t padded = (joints + 3u) & ~3u;
  const std::size_t clips = rig.clips.size();
  plan.rig = rig_ptr;
  plan.joints = joints;
  plan.padded = padded;
  plan.clips.resize(clips);
  plan.channels.clear();
  plan.norm_wd.assign(clips * padded, 0u);
  plan.norm_anim.assign(clips * padded, 0u);
  plan.animated.assign(clips * (padded / 4u), std::uint16_t{0});
  for (std::size_t ci = 0; ci < clips; ++ci) {
    const BakedClip& clip = rig.clips[ci];
    PlanClip& pc = plan.clips[ci];
    pc = PlanClip{static_cast<std::uint32_t>(plan.channels.size()), 0, 0, 0, true};
    const BakedChannel* ch = &rig.channels[clip.first_channel];
    for (std::uint32_t pass = 0; pass < 3; ++pass) {  // CHANNEL_MODE_HERMITE, _CONSTANT, _SLERP lists
      const std::uint32_t mode = pass == 0 ? CHANNEL_MODE_HERMITE : pass == 1 ? CHANNEL_MODE_CONSTANT : CHANNEL_MODE_SLERP;
      for (std::uint32_t p = 0; p < joints * CHANNELS_PER_JOINT; ++p) {
        const BakedChannel& c = ch[p];
        if (c.mode != mode) continue;
        const bool anim = (c.flags & CHANNEL_FLAG_ANIMATED) != 0;
        std::uint32_t extra = anim ? 1u : 0u;
        const std::uint32_t group = mode == CHANNEL_MODE_CONSTANT ? 0u : c.time_group - clip.first_time_group;
        if (mode == CHANNEL_MODE_SLERP) extra |= rig.time_groups[c.time_group].key_count << 1;
        plan.channels.push_back({p, c.first_coeff, group, extra});
        (pass == 0 ? pc.hermite : pass == 1 ? pc.constant : pc.slerp) += 1;
      }
    }
    for (std::uint32_t p = 0; p < joints * CHANNELS_PER_JOINT; ++p) {
      const BakedChannel& c = ch[p];
      const std::uint32_t j = p / CHANNELS_PER_JOINT, slot = p % CHANNELS_PER_JOINT;
      const bool anim = (c.flags & CHANNEL_FLAG_ANIMATED) != 0;
      if (c.mode != CHANNEL_MODE_CONSTANT && c.mode != CHANNEL_MODE_HERMITE && c.mode != CHANNEL_MODE_SLERP) pc.fused = false;
      // eval() normalizes any Hermite channel flagged ROTATION; the fused path does that
      // for the rotation slot only (4 joints at once), so other slots must not carry the flag.
      if (slot != CHANNEL_SLOT_ROTATION && (c.flags & CHANNEL_FLAG_ROTATION)) pc.fused = false;
      if (slot == CHANNEL_SLOT_ROTATION && normalizes(c)) {
        plan.norm_wd[ci * padded + j] = 0xFFFFFFFFu;
        if (anim) plan.norm_anim[ci * padded + j] = 0xFFFFFFFFu;
      }
      if (anim) plan.animated[ci * (padded / 4u) + j / 4u] |= static_cast<std::uint16_t>(1u << ((j % 4u) * 3u + slot));
    }
  }
  const std::size_t per_clip = std::size_t{padded} * CHANNELS_PER_JOINT;
  if (clips * per_clip * sizeof(Vec4) > kMaxClipSampleBytes) {
    plan.clip_samples.clear();
    return;
  }
  plan.clip_samples.resize(clips * per_clip);
  for (std::size_t ci = 0; ci < clips; ++ci) {
    const PlanClip& pc = plan.clips[ci];
    Vec4* out = plan.clip_samples.data() + ci * per_clip;
    for (std::uint32_t j = joints; j < padded; ++j) {  // padding joints: identity, never stored
      _mm_store_ps(out[3 * j].v, _mm_setzero_ps());
      _mm_store_ps(out[3 * j + 1].v, identity_q());
      _mm_store_ps(out[3 * j + 2].v, _mm_setzero_ps());
    }
    const PlanChannel* e = plan.channels.data() + pc.first + pc.hermite;
    for (const PlanChannel* end = e + pc.constant; e != end; ++e)
      _mm_store_ps(out[e->slot].v, _mm_loadu_ps(rig.coeffs.data() + e->coeff));
  }
}

// The fused path of the common case: one override layer without mask, no frozen pose, no float
// curves, 1..kFusedMaxContributors clip contributors. Each contributor's channels are sampled
// from the plan's lists (no per-channel branching) into scratch.samples; then, per block of 4
// joints, the contributors are accumulated in registers, followed by the default fill, K7
// normalization and the (full-weight) compositing of the written properties: the same
// operations per joint and property as add_clip + finish_layer + composite, in the same order,
// so the same bits (PoseSimd tests).
void fused_unit(const BakedRig& rig, PosePlan& plan, const Contributor* cs, std::uint32_t n, PoseTransform* local,
                PoseScratch& scratch) {
  const std::uint32_t joints = plan.joints, padded = plan.padded, blocks = padded / 4u;
  const std::size_t seg_stride = scratch.segments.size() / kFusedMaxContributors;
  const float* coeffs = rig.coeffs.data();
  struct Source {
    const Vec4* v;              // sampled values, padded * 3
    const std::uint32_t* norm;  // per joint
    const std::uint16_t* anim;  // per block
    bool wd;
    __m128 w;
  };
  Source src[kFusedMaxContributors];
  float wsum = 0.0f;
  for (std::uint32_t c = 0; c < n; ++c) {
    const std::uint32_t ci = cs[c].clip;
    const BakedClip& clip = rig.clips[ci];
    const PlanClip& pc = plan.clips[ci];
    SegmentRef* segs = scratch.segments.data() + c * seg_stride;
    locate_clip_segments(rig, clip, cs[c].time, std::span<SegmentRef>(segs, seg_stride));
    const bool wd = (cs[c].flags & CONTRIB_WRITE_DEFAULTS) != 0;
    bool reuse = wd && !plan.clip_samples.empty();  // the clip's own buffer, constants already in place
    for (std::uint32_t k = 0; k < c; ++k) reuse = reuse && cs[k].clip != ci;  // (not twice in one unit)
    const PlanChannel* e = plan.channels.data() + pc.first;
    Vec4* out;
    if (reuse) {
      out = plan.clip_samples.data() + std::size_t{ci} * padded * CHANNELS_PER_JOINT;
      for (const PlanChannel* end = e + pc.hermite; e != end; ++e) {
        const SegmentRef seg = segs[e->group];
        _mm_store_ps(out[e->slot].v, simd::hermite(coeffs + e->coeff + seg.hermite_offset(), seg.hermite_plane(), _mm_set1_ps(seg.s)));
      }
      e += pc.constant;
      const PlanChannel* send = e + pc.slerp;
      for (; send - e >= 4; e += 4) slerp_x4(coeffs, e, segs, out);
      for (; e != send; ++e) {
        const SegmentRef seg = segs[e->group];
        const std::uint32_t keys = e->extra >> 1;
        const std::uint32_t k1 = seg.key + 1 < keys ? seg.key + 1 : seg.key;
        _mm_store_ps(out[e->slot].v, simd::quat_slerp(coeffs + e->coeff + 4u * seg.key, coeffs + e->coeff + 4u * k1, seg.s));
      }
    } else {
      out = scratch.samples.data() + std::size_t{c} * padded * CHANNELS_PER_JOINT;
      if (!wd) {  // properties the clip does not write pass the unit's pose through (L6)
        for (std::uint32_t j = 0; j < joints; ++j) {
          _mm_store_ps(out[3 * j].v, load3(local[j].t));
          _mm_store_ps(out[3 * j + 1].v, _mm_loadu_ps(local[j].r));
          _mm_store_ps(out[3 * j + 2].v, load3(local[j].s));
        }
      }
      for (std::uint32_t j = joints; j < padded; ++j) {  // padding joints: identity, never stored
        _mm_store_ps(out[3 * j].v, _mm_setzero_ps());
        _mm_store_ps(out[3 * j + 1].v, identity_q());
        _mm_store_ps(out[3 * j + 2].v, _mm_setzero_ps());
      }
      const std::uint32_t need = wd ? 0u : 1u;  // extra bit 0 (animated) must be >= need
      for (const PlanChannel* end = e + pc.hermite; e != end; ++e) {
        if ((e->extra & 1u) < need) continue;
        const SegmentRef seg = segs[e->group];
        _mm_store_ps(out[e->slot].v, simd::hermite(coeffs + e->coeff + seg.hermite_offset(), seg.hermite_plane(), _mm_set1_ps(seg.s)));
      }
      for (const PlanChannel* end = e + pc.constant; e != end; ++e) {
        if ((e->extra & 1u) < need) continue;
        _mm_store_ps(out[e->slot].v, _mm_loadu_ps(coeffs + e->coeff));
      }
      for (const PlanChannel* end = e + pc.slerp; e != end; ++e) {
        if ((e->extra & 1u) < need) continue;
        const SegmentRef seg = segs[e->group];
        const std::uint32_t keys = e->extra >> 1;
        const std::uint32_t k1 = seg.key + 1 < keys ? seg.key + 1 : seg.key;
        _mm_store_ps(out[e->slot].v, simd::quat_slerp(coeffs + e->coeff + 4u * seg.key, coeffs + e->coeff + 4u * k1, seg.s));
      }
    }
    src[c] = {out, (wd ? plan.norm_wd.data() : plan.norm_anim.data()) + std::size_t{ci} * padded,
              plan.animated.data() + std::size_t{ci} * blocks, wd, _mm_set1_ps(cs[c].weight)};
    wsum = wsum + cs[c].weight;
  }
  const bool fill = wsum < 1.0f;
  const __m128 missing = _mm_set1_ps(1.0f - wsum);
  for (std::uint32_t b = 0; b < blocks; ++b) {
    const std::uint32_t jb = 4u * b;
    __m128 at[4], as[4];
    __m128 rx = _mm_setzero_ps(), ry = rx, rz = rx, rw = rx;
    unsigned written = 0;  // bit lane*3 + slot (L6)
    for (std::uint32_t c = 0; c < n; ++c) {
      const Source& sc = src[c];
      const bool first = c == 0;
      const Vec4* v = sc.v + 3u * jb;
      written |= sc.wd ? 0xFFFu : sc.anim[b];
#pragma GCC unroll 4
      for (std::uint32_t lane = 0; lane < 4; ++lane) {
        at[lane] = add_linear(at[lane], _mm_load_ps(v[3 * lane].v), sc.w, first);
        as[lane] = add_linear(as[lane], _mm_load_ps(v[3 * lane + 2].v), sc.w, first);
      }
      __m128 x = _mm_load_ps(v[1].v), y = _mm_load_ps(v[4].v), z = _mm_load_ps(v[7].v), qw = _mm_load_ps(v[10].v);
      _MM_TRANSPOSE4_PS(x, y, z, qw);
      const __m128 m = _mm_castsi128_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(sc.norm + jb)));
      __m128 nx = x, ny = y, nz = z, nw = qw;
      normalize_soa(nx, ny, nz, nw);
      add_rotation_reg(rx, ry, rz, rw, select(m, nx, x), select(m, ny, y), select(m, nz, z), select(m, nw, qw), sc.w, first);
    }
    const std::uint32_t lanes = joints - jb < 4 ? joints - jb : 4;
    if (fill) {  // finish_layer's default fill with the missing weight
      __m128 q[4];
      for (std::uint32_t lane = 0; lane < 4; ++lane) {
        if (lane >= lanes) {
          q[lane] = identity_q();
          continue;
        }
        const BakedJoint& bj = rig.joints[jb + lane];
        at[lane] = add_linear(at[lane], load3(bj.bind_t), missing, false);
        as[lane] = add_linear(as[lane], load3(bj.bind_s), missing, false);
        q[lane] = _mm_loadu_ps(bj.bind_r);
      }
      _MM_TRANSPOSE4_PS(q[0], q[1], q[2], q[3]);
      add_rotation_reg(rx, ry, rz, rw, q[0], q[1], q[2], q[3], missing, false);
    }
    normalize_soa(rx, ry, rz, rw);
    _MM_TRANSPOSE4_PS(rx, ry, rz, rw);
    const __m128 rows[4] = {rx, ry, rz, rw};
    for (std::uint32_t lane = 0; lane < lanes; ++lane) {  // composite, weight 1: copy what was written
      PoseTransform& o = local[jb + lane];
      const unsigned w3 = written >> (3u * lane);
      if (w3 & 1u) store3_fast(o.t, at[lane]);
      if (w3 & 2u) _mm_storeu_ps(o.r, rows[lane]);
      if (w3 & 4u) store3_fast(o.s, as[lane]);
    }
  }
}

}  // namespace

namespace {

// Sampling, blending and compositing of one unit into r.local_poses (steps 3-4).
bool fused_clips(const PosePlan& plan, const Contributor* cs, std::uint32_t n) {
  for (std::uint32_t c = 0; c < n; ++c)
    if (cs[c].clip >= plan.clips.size() || !plan.clips[cs[c].clip].fused) return false;
  return true;
}

// plan: the rig's fused-path plan, nullptr where the rig never takes the fused path.
void pose_unit(RigInstances& r, std::uint32_t u, PoseScratch& scratch, bool have_frozen, PosePlan* plan) {
  const BakedRig& rig = *r.rig;
  const std::uint32_t joints = rig.joint_count();
  const std::uint32_t floats = static_cast<std::uint32_t>(rig.float_curve_names.size());
  const std::uint32_t layers = r.layer_count();
  const std::size_t props = std::size_t{joints} * CHANNELS_PER_JOINT + floats;
  PoseTransform* local = &r.local_poses[std::size_t{u} * joints];
  float* out_floats = floats ? &r.float_curves[std::size_t{u} * floats] : nullptr;
  std::size_t slot = std::size_t{u} * rig.contributors_per_unit;
  for (std::uint32_t l = 0; l < layers; ++l) {
    const BakedLayer& layer = rig.layers[l];
    const LayerPoseRequest& req = r.pose_requests[std::size_t{u} * layers + l];
    const Contributor* contribs = &r.contributors[slot];
    slot += layer.max_contributors;
    const std::uint32_t n = std::min(req.contributor_count, layer.max_contributors);
    PoseTransform* frozen =
        have_frozen && (req.flags & (LAYER_POSE_USE_FROZEN | LAYER_POSE_CAPTURE_FROZEN))
            ? &r.frozen_poses[(std::size_t{u} * layers + l) * joints]
            : nullptr;
    const bool use_frozen = frozen && (req.flags & LAYER_POSE_USE_FROZEN);
    if (plan && layer.blending == LAYER_OVERRIDE && layer.mask == PC_NONE && !frozen && n > 0 &&
        n <= kFusedMaxContributors && fused_clips(*plan, contribs, n)) {
      fused_unit(rig, *plan, contribs, n, local, scratch);
      continue;
    }
    LayerJob job{rig,   layer,        layer.blending == LAYER_ADDITIVE, joints, floats, local, out_floats,
                 scratch.joint_accum.data(), scratch.rot_accum.data(), scratch.accum.data(), scratch.written.data()};
    std::fill_n(job.written, props, std::uint8_t{0});
    if (n == 0 && !use_frozen) {
      if (frozen && (req.flags & LAYER_POSE_CAPTURE_FROZEN))
        for (std::uint32_t j = 0; j < joints; ++j)
          frozen[j] = job.additive ? PoseTransform{{0, 0, 0}, {0, 0, 0, 1}, {0, 0, 0}} : local[j];
      continue;
    }
    float wsum = 0.0f;
    bool first = true;
    if (use_frozen) {
      add_frozen(job, frozen, req.frozen_weight, first);
      wsum = wsum + req.frozen_weight;
      first = false;
    }
    for (std::uint32_t c = 0; c < n; ++c) {
      add_clip(job, scratch, contribs[c], first);
      wsum = wsum + contribs[c].weight;
      first = false;
    }
    finish_layer(job, wsum);
    if (frozen && (req.flags & LAYER_POSE_CAPTURE_FROZEN))
      for (std::uint32_t j = 0; j < joints; ++j) store_pose(job.acc[j], frozen[j]);
    const float w_layer = l == 0 ? 1.0f : req.layer_weight;  // L2
    if (w_layer > 0.0f) composite(job, local, out_floats, w_layer);
  }
}

}  // namespace

void evaluate_poses(RigInstances& r, std::uint32_t begin, std::uint32_t end, PoseScratch& scratch) {
  const BakedRig& rig = *r.rig;
  const std::uint32_t joints = rig.joint_count();
  const std::uint32_t floats = static_cast<std::uint32_t>(rig.float_curve_names.size());
  const std::uint32_t layers = r.layer_count();
  scratch.reserve(joints, floats);  // no-op after the first call for this rig size
  const bool have_frozen = r.frozen_poses.size() >= std::size_t{r.unit_count} * layers * joints && joints > 0;
  // The fused path serves rigs of one layer without float curves. Its plans are cached per
  // scratch for the last 4 rigs (PosePlan::rig compares control blocks, which a weak_ptr keeps
  // alive, so a new rig can never be mistaken for a destroyed one); rigs are immutable once
  // baked, so a plan stays valid for its rig's lifetime.
  PosePlan* plan = nullptr;
  if (layers == 1 && floats == 0 && joints > 0) {
    PosePlan* hit = nullptr;
    PosePlan* victim = &scratch.plans[0];
    for (PosePlan& p : scratch.plans) {
      if (!p.rig.owner_before(r.rig) && !r.rig.owner_before(p.rig) && !p.rig.expired()) hit = &p;
      if (p.last_use < victim->last_use) victim = &p;
    }
    if (!hit) {
      hit = victim;
      build_plan(r.rig, *hit);
    }
    hit->last_use = ++scratch.plan_clock;
    plan = hit;
    const std::size_t samples = std::size_t{kFusedMaxContributors} * plan->padded * CHANNELS_PER_JOINT;
    if (scratch.samples.size() < samples) scratch.samples.resize(samples);
  }
  const std::uint32_t widest = scratch.isa == PoseIsa::kAvx2 ? 8u : 4u;
  float* soa = scratch.model_soa.data();
  soa += (32u - reinterpret_cast<std::uintptr_t>(soa) % 32u) % 32u / sizeof(float);

  // Groups of 8 (AVX2) or 4 units: poses unit by unit, then the group's hierarchy and skinning
  // with one unit per vector lane; the last units of the range one at a time.
  for (std::uint32_t u = begin; u < end;) {
    const std::uint32_t left = end - u;
    const std::uint32_t group = left >= widest ? widest : left >= 4u ? 4u : 1u;
    for (std::uint32_t v = u; v < u + group; ++v) pose_unit(r, v, scratch, have_frozen, plan);
    const std::size_t first = std::size_t{u} * joints;
    if (group == 1 || joints == 0) {
      hierarchy_and_skin(rig, &r.local_poses[first], &r.model_poses[first], &r.skinning[first]);
    } else {
      const wide::HierarchyArgs a{rig.joints.data(), rig.inverse_bind.data(), joints, &r.local_poses[first],
                                  &r.model_poses[first], &r.skinning[first], soa};
      if (group == 8)
        wide::hierarchy_skin_avx2_x8(a);
      else
        wide::hierarchy_skin_sse2_x4(a);
    }
    u += group;
  }
}

}  // namespace posecast::cpu
