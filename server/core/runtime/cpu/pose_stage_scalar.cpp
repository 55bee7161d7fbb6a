// The scalar reference of the pose stage: contributors -> layer poses (Q1–Q3, L6, I6 frozen
// poses) -> layer compositing (L1, L4, L5, L7) -> hierarchy -> skinning. It defines the order of
// every floating-point operation; evaluate_poses (pose_stage.cpp, SSE2) and the GLSL port must
// produce the same bits (tests/unit/pose_simd_test.cpp). See docs/pipeline.md.
#include "core/runtime/cpu/pose_stage.h"

#include <algorithm>

#include "core/runtime/cpu/hierarchy.h"
#include "core/runtime/cpu/sampling.h"
#include "core/runtime/math/pose_math.h"

namespace posecast::cpu {

using namespace baked;

namespace {

constexpr float kIdentityQ[4] = {0.0f, 0.0f, 0.0f, 1.0f};
constexpr float kZero3[3] = {0.0f, 0.0f, 0.0f};

// Q2 accumulation of n components: acc = w*v for the first contributor, then acc += w*v.
inline void add_linear(float* acc, const float* v, float w, bool first, int n) {
  if (first)
    for (int i = 0; i < n; ++i) acc[i] = w * v[i];
  else
    for (int i = 0; i < n; ++i) acc[i] = acc[i] + w * v[i];
}

// Q3: acc += w * (dot(acc, q) < 0 ? -q : q); the first contributor sets acc = w*q.
inline void add_rotation(float* acc, const float* q, float w, bool first) {
  if (first) {
    for (int i = 0; i < 4; ++i) acc[i] = w * q[i];
    return;
  }
  const float sw = pmath::quat_dot(acc, q) < 0.0f ? -w : w;
  for (int i = 0; i < 4; ++i) acc[i] = acc[i] + sw * q[i];
}

// Additive deltas (L5): translation/scale value - ref, rotation ref^-1 ⊗ value.
inline void delta3(const float* v, const float* ref, float* out) {
  for (int i = 0; i < 3; ++i) out[i] = v[i] - ref[i];
}
inline void delta_rotation(const float* v, const float* ref, float* out) {
  float inv[4];
  pmath::quat_conjugate(ref, inv);
  pmath::quat_mul(inv, v, out);
}

struct LayerJob {
  const BakedRig& rig;
  const BakedLayer& layer;
  bool additive;
  std::uint32_t joints;
  std::uint32_t floats;
  const PoseTransform* below;  // the unit's pose so far (composited lower layers / last output)
  const float* below_floats;
  PoseTransform* acc;          // layer pose being accumulated
  float* acc_floats;
  std::uint8_t* written;
};

// Adds one clip contributor to the layer accumulators.
void add_clip(const LayerJob& job, PoseScratch& scratch, const Contributor& c, bool first) {
  const BakedRig& rig = job.rig;
  const BakedClip& clip = rig.clips[c.clip];
  locate_clip_segments(rig, clip, c.time, scratch.segments);
  const SegmentRef* segs = scratch.segments.data();
  const bool write_defaults = (c.flags & CONTRIB_WRITE_DEFAULTS) != 0;
  const PoseTransform* ref = job.additive ? &rig.reference_poses[clip.reference_pose] : nullptr;
  const BakedChannel* ch = &rig.channels[clip.first_channel];
  for (std::uint32_t j = 0; j < job.joints; ++j, ch += CHANNELS_PER_JOINT) {
    std::uint8_t* wr = job.written + j * CHANNELS_PER_JOINT;
    PoseTransform& a = job.acc[j];
    float v[4], d[4];
    // Translation
    if ((ch[0].flags & CHANNEL_FLAG_ANIMATED) || write_defaults) {
      eval_channel(rig, ch[0], clip, segs, v);
      wr[0] = 1;
      if (ref) {
        delta3(v, ref[j].t, d);
        add_linear(a.t, d, c.weight, first, 3);
      } else {
        add_linear(a.t, v, c.weight, first, 3);
      }
    } else {
      add_linear(a.t, ref ? kZero3 : job.below[j].t, c.weight, first, 3);  // L6 pass-through
    }
    // Rotation
    if ((ch[1].flags & CHANNEL_FLAG_ANIMATED) || write_defaults) {
      eval_channel(rig, ch[1], clip, segs, v);
      wr[1] = 1;
      if (ref) {
        delta_rotation(v, ref[j].r, d);
        add_rotation(a.r, d, c.weight, first);
      } else {
        add_rotation(a.r, v, c.weight, first);
      }
    } else {
      add_rotation(a.r, ref ? kIdentityQ : job.below[j].r, c.weight, first);
    }
    // Scale
    if ((ch[2].flags & CHANNEL_FLAG_ANIMATED) || write_defaults) {
      eval_channel(rig, ch[2], clip, segs, v);
      wr[2] = 1;
      if (ref) {
        delta3(v, ref[j].s, d);
        add_linear(a.s, d, c.weight, first, 3);
      } else {
        add_linear(a.s, v, c.weight, first, 3);
      }
    } else {
      add_linear(a.s, ref ? kZero3 : job.below[j].s, c.weight, first, 3);
    }
  }
  if (job.floats == 0) return;
  if (ref) sample_float_curves(rig, clip.reference_clip, clip.reference_time, scratch.float_ref);
  const BakedChannel* fch = &rig.channels[clip.first_float_curve];
  std::uint8_t* wr = job.written + job.joints * CHANNELS_PER_JOINT;
  for (std::uint32_t i = 0; i < job.floats; ++i) {
    float v[4];
    float value;
    if ((fch[i].flags & CHANNEL_FLAG_ANIMATED) || write_defaults) {
      eval_channel(rig, fch[i], clip, segs, v);
      wr[i] = 1;
      value = ref ? v[0] - scratch.float_ref[i] : v[0];
    } else {
      value = ref ? 0.0f : job.below_floats[i];
    }
    add_linear(job.acc_floats + i, &value, c.weight, first, 1);
  }
}

// Adds the frozen pose X (I6): it writes every joint property; float curves are not frozen and
// pass through.
void add_frozen(const LayerJob& job, const PoseTransform* frozen, float w, bool first) {
  for (std::uint32_t j = 0; j < job.joints; ++j) {
    add_linear(job.acc[j].t, frozen[j].t, w, first, 3);
    add_rotation(job.acc[j].r, frozen[j].r, w, first);
    add_linear(job.acc[j].s, frozen[j].s, w, first, 3);
    std::uint8_t* wr = job.written + j * CHANNELS_PER_JOINT;
    wr[0] = wr[1] = wr[2] = 1;
  }
  for (std::uint32_t i = 0; i < job.floats; ++i) {
    const float value = job.additive ? 0.0f : job.below_floats[i];
    add_linear(job.acc_floats + i, &value, w, first, 1);
  }
}

// Q2/Q3 default fill with the missing weight, then normalize rotations (K7 rule for |acc| ~ 0).
void finish_layer(const LayerJob& job, float wsum) {
  const bool fill = wsum < 1.0f;
  const float missing = 1.0f - wsum;
  for (std::uint32_t j = 0; j < job.joints; ++j) {
    PoseTransform& a = job.acc[j];
    if (fill) {
      const BakedJoint& bj = job.rig.joints[j];
      add_linear(a.t, job.additive ? kZero3 : bj.bind_t, missing, false, 3);
      add_rotation(a.r, job.additive ? kIdentityQ : bj.bind_r, missing, false);
      add_linear(a.s, job.additive ? kZero3 : bj.bind_s, missing, false, 3);
    }
    pmath::quat_normalize(a.r);
  }
  // Float curves default to 0, so their fill adds nothing.
}

// L4 / L5 compositing of the layer pose onto the unit's pose (in place), written properties only.
void composite(const LayerJob& job, PoseTransform* out, float* out_floats, float w_layer) {
  const float* mask = job.layer.mask == PC_NONE ? nullptr : &job.rig.mask_weights[job.layer.mask];
  for (std::uint32_t j = 0; j < job.joints; ++j) {
    const std::uint8_t* wr = job.written + j * CHANNELS_PER_JOINT;
    const float a = mask ? w_layer * mask[j] : w_layer;
    const PoseTransform& l = job.acc[j];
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
    } else if (a >= 1.0f) {  // full override: the layer value exactly
      if (wr[0]) std::copy_n(l.t, 3, o.t);
      if (wr[1]) std::copy_n(l.r, 4, o.r);
      if (wr[2]) std::copy_n(l.s, 3, o.s);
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
  // L7: float curves are not masked.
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

}  // namespace

void evaluate_poses_scalar(RigInstances& r, std::uint32_t begin, std::uint32_t end, PoseScratch& scratch) {
  const BakedRig& rig = *r.rig;
  const std::uint32_t joints = rig.joint_count();
  const std::uint32_t floats = static_cast<std::uint32_t>(rig.float_curve_names.size());
  const std::uint32_t layers = r.layer_count();
  scratch.reserve(joints, floats);  // no-op after the first call for this rig size
  const std::size_t props = std::size_t{joints} * CHANNELS_PER_JOINT + floats;
  const bool have_frozen = r.frozen_poses.size() >= std::size_t{r.unit_count} * layers * joints && joints > 0;

  for (std::uint32_t u = begin; u < end; ++u) {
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
      LayerJob job{rig,   layer,        layer.blending == LAYER_ADDITIVE, joints, floats, local, out_floats,
                   scratch.layer.data(), scratch.accum.data(),            scratch.written.data()};
      std::fill_n(job.written, props, std::uint8_t{0});
      if (n == 0 && !use_frozen) {
        // Nothing written: the layer leaves every property untouched (L6). A capture stores the
        // pass-through pose.
        if (frozen && (req.flags & LAYER_POSE_CAPTURE_FROZEN))
          for (std::uint32_t j = 0; j < joints; ++j) {
            if (job.additive) {
              frozen[j] = PoseTransform{{0, 0, 0}, {0, 0, 0, 1}, {0, 0, 0}};
            } else {
              frozen[j] = local[j];
            }
          }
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
      if (frozen && (req.flags & LAYER_POSE_CAPTURE_FROZEN)) std::copy_n(job.acc, joints, frozen);
      const float w_layer = l == 0 ? 1.0f : req.layer_weight;  // L2
      if (w_layer > 0.0f) composite(job, local, out_floats, w_layer);
    }
    std::span<const PoseTransform> local_span(local, joints);
    std::span<Mat3x4> model(&r.model_poses[std::size_t{u} * joints], joints);
    local_to_model(rig, local_span, model);
    skinning_matrices(rig, model, std::span<Mat3x4>(&r.skinning[std::size_t{u} * joints], joints));
  }
}

}  // namespace posecast::cpu
