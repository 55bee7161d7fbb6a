#version 450
// Pass "pose": sample_blend -> hierarchy -> skinning in one pass, for rigs of at most 64 joints.
// A workgroup holds whole units, one invocation per joint (the host picks units per group so
// that few lanes idle: GpuPoseEvaluator::fused_local_size), so that every buffer access of a
// workgroup is one contiguous range, and the model matrices never leave shared memory between
// the hierarchy and the skinning multiply. The hierarchy runs level by level
// (BakedJoint::depth = number of ancestors): level d reads only level d-1's matrices, with a
// barrier between levels. Each joint does exactly the operations of the separate passes
// (to_mat3x4, mul by the parent's model matrix, mul by the inverse bind), so results are the
// same bits as sample_blend + hierarchy + skinning. Model and skinning matrices are computed and
// written only in workgroups with a unit flagged in matrix_units (those read back: a server
// streams a few thousand of a million); GpuPoseEvaluator::complete_matrices runs the separate
// hierarchy + skinning passes when every unit's are wanted.
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

layout(local_size_x = 64, local_size_x_id = 1) in;
#define WG gl_WorkGroupSize.x

// Set by the host for rigs of one override layer without mask or frozen poses (dense64, the Fox,
// most crowds): the compiler then drops the layer loop's other cases. Same operations either way.
layout(constant_id = 0) const bool kOneOverrideLayer = false;
// Set by the host where every clip has one time group (dense64, ...): each contributor's segment
// is then loaded once, not once per channel (pose_sample_blend.glsl, eval_contributor_channel).
layout(constant_id = 2) const bool kOneSegmentGroup = false;

// The local pose is stored as 5 uvec2 (64-bit stores; POSECAST_GPU_POSE_STORE64=0: as the struct,
// 10 32-bit stores), the same bytes. A 40-byte PoseTransform stored field by field makes every
// 32-bit store of a subgroup touch 40 sectors: measured on an H100 (the CUDA transcription of this
// pass, bench/probes/cuda-pose), storing 1M dense64 units' poses alone took 7.5 ms field by field,
// 3.8 ms in pairs and 0.8 ms coalesced; the whole pass 0.82x with pairs, and pairs of joints in
// 16-byte chunks (shuffles) or staged through shared memory did worse than pairs in the pass.
layout(constant_id = 3) const bool kStorePairs = false;
// The rig's joint count where the host specializes it (0: pc.joint_count). Known at compile time,
// the unit of an invocation is a constant division, and where one unit fills the workgroup
// (dense64: 64 joints, 64 invocations) it is the same for every invocation, so its contributors',
// clips' and segments' addresses are workgroup-uniform. POSECAST_GPU_POSE_JOINTS_SPEC=0: off.
layout(constant_id = 4) const uint kJointCount = 0u;
// Set for the read units' matrices after pose_one_layer.comp (GpuPoseEvaluator::record): each
// joint's local pose is loaded from local_poses, where that pass stored it, rather than sampled,
// and not stored again; the hierarchy and skinning as below, over the list (pc.read_units_only).
// One dispatch of a workgroup per group of units in place of the hierarchy pass's one invocation
// walking a unit's joints and the skinning pass after it: the same operations, so the same bits.
layout(constant_id = 7) const bool kFromLocalPoses = false;

#include "pose_sample_blend.glsl"

void store_local(bool live, uint idx, PoseTransform p) {
  if (!live) return;
  if (kStorePairs) {
    uint b = idx * 5u;
    local_pairs[b] = uvec2(floatBitsToUint(p.t[0]), floatBitsToUint(p.t[1]));
    local_pairs[b + 1u] = uvec2(floatBitsToUint(p.t[2]), floatBitsToUint(p.r[0]));
    local_pairs[b + 2u] = uvec2(floatBitsToUint(p.r[1]), floatBitsToUint(p.r[2]));
    local_pairs[b + 3u] = uvec2(floatBitsToUint(p.r[3]), floatBitsToUint(p.s[0]));
    local_pairs[b + 4u] = uvec2(floatBitsToUint(p.s[1]), floatBitsToUint(p.s[2]));
  } else {
    local_poses[idx] = p;
  }
}

shared Mat3x4 s_model[WG];
shared uint s_max_depth;

void main() {
  uint t = gl_LocalInvocationID.x;
  uint jc = kJointCount != 0u ? kJointCount : pc.joint_count;  // 1..64 (above: the separate passes)
  uint units_per_group = WG / jc;
  // Where one unit fills the workgroup exactly (both sizes compiled in) every invocation's unit
  // is its first, uniformly; otherwise lanes past the last whole unit get lu = units_per_group
  // and idle (a workgroup size of one unit and some lanes, POSECAST_GPU_POSE_LOCAL_SIZE).
  uint lu = kJointCount != 0u && WG == kJointCount ? 0u : t / jc;
  uint j = t - lu * jc;
  // With pc.read_units_only the groups are of the read units' list (pass_unit), every one read.
  bool listed = pc.read_units_only != 0u;
  uint units = pass_unit_count();
  uint group_count = (units + units_per_group - 1u) / units_per_group;
  // The host dispatches at most GpuPoseEvaluator::fused_workgroup_cap() workgroups (a persistent
  // grid, 65535 by default): each walks the groups of units dispatch-size apart. With one
  // workgroup per group the loop runs once.
  uint dispatched = gl_NumWorkGroups.x * gl_NumWorkGroups.y;
  for (uint group = gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x; group < group_count;
       group += dispatched) {
    uint first = group * units_per_group;
    bool live = lu < units_per_group && first + lu < units;
    uint unit = live ? pass_unit(first + lu) : 0u;
    uint idx = unit * jc + j;

    // Whether any unit of the workgroup is read back: the same loads in every invocation, so the
    // answer (and the barriers below it) are uniform across the workgroup. Where no later tick
    // reads the local poses (pc.read_units_only), the pass covers only the units read back
    // (pose_segments.comp located only theirs): GpuPoseEvaluator evaluates the others when the
    // host asks for every unit.
    bool matrices = listed;
    uint group_units = min(units_per_group, units - first);
    for (uint i = 0u; !listed && i < group_units; ++i) matrices = matrices || matrix_units[first + i] != 0u;

    PoseTransform p;
    if (live && kFromLocalPoses) {
      p = local_poses[idx];
    } else if (live) {
      p = sample_blend_joint(unit, j, idx);
    }

    if (!matrices) {
      // Only the units the host reads this tick need their matrices (96 of the 176 bytes per joint
      // leaving the chip); the others keep just their local pose (L6), and no barrier.
      store_local(live, idx, p);
      continue;
    }

    uint depth = 0u;
    uint parent = PC_NONE;
    barrier();  // the previous group's readers of s_max_depth and s_model are done
    if (t == 0u) s_max_depth = 0u;
    barrier();
    if (!kFromLocalPoses) store_local(live, idx, p);
    if (live) {
      parent = joints[j].parent;
      depth = joints[j].depth;  // baked: parent's depth + 1, parents first
      atomicMax(s_max_depth, depth);
      s_model[t] = to_mat3x4(p);
    }
    barrier();
    uint levels = s_max_depth;
    for (uint d = 1u; d <= levels && d < jc; ++d) {
      if (live && depth == d) s_model[t] = mul(s_model[t - j + parent], s_model[t]);
      barrier();
    }
    if (live && (listed || matrix_units[unit] != 0u)) {
      Mat3x4 m = s_model[t];
      model_poses[idx] = m;
      skinning[idx] = mul(m, inverse_bind[j]);
    }
  }
}
