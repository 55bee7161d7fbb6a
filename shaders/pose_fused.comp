#version 450
// Pass "pose": sample_blend -> hierarchy -> skinning in one pass, for rigs of at most 64 joints.
// A workgroup holds floor(64 / joint_count) whole units, one invocation per joint, so that every
// buffer access of a workgroup is one contiguous range (coalesced), and the model matrices never
// leave shared memory between the hierarchy and the skinning multiply. The hierarchy runs level
// by level (BakedJoint::depth = number of ancestors): level d reads only level d-1's matrices, with
// a barrier between levels. Each joint does exactly the operations of the separate passes
// (to_mat3x4, mul by the parent's model matrix, mul by the inverse bind), so results are the same
// bits as sample_blend + hierarchy + skinning. Model and skinning matrices are computed and written
// only for the units flagged in matrix_units (those read back: a server streams a few thousand of
// a million) and the others of their workgroup; GpuPoseEvaluator::complete_matrices runs the
// separate hierarchy + skinning passes when every unit's are wanted.
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

layout(local_size_x = 64) in;

// The workgroup's contributors (entry = local unit * contributors_per_unit + slot) and the K2
// segments of their clips' time groups (entry * segment_groups + group): located once per unit
// by one invocation each, instead of by every joint for each of its channels. The host sets
// pc.segment_groups only where units per group x contributors x groups fits in 64 entries.
#define POSE_SEGMENT_CACHE 1
// Set by the host for rigs of one override layer without mask or frozen poses (dense64, the Fox,
// most crowds): the compiler then drops the layer loop's other cases. Same operations either way.
layout(constant_id = 0) const bool kOneOverrideLayer = false;
shared uint s_con_channel[64];
shared uint s_con_ref[64];
shared uint s_con_tg[64];
shared uint s_con_flags[64];
shared float s_con_time[64];
shared float s_con_weight[64];
shared uint s_seg_k[64];
shared uint s_seg_k1[64];
shared float s_seg_s[64];

#include "pose_sample_blend.glsl"

shared Mat3x4 s_model[64];
shared uint s_max_depth;
shared uint s_matrices;  // nonzero: a unit of this workgroup is read back (matrix_units)

// Whether contributor slot c of unit holds one of its layer's contributors this tick.
bool contributor_live(uint unit, uint c) {
  uint first = 0u;
  for (uint l = 0u; l < pc.layer_count; ++l) {
    uint m = layers[l].max_contributors;
    if (c < first + m) return c - first < min(pose_requests[unit * pc.layer_count + l].contributor_count, m);
    first += m;
  }
  return false;
}

void fill_segment_cache(uint t, uint group, uint units_per_group) {
  uint cpu = pc.contributors_per_unit;
  uint groups = pc.segment_groups;
  uint per_unit = cpu * groups;
  if (t >= units_per_group * per_unit) return;
  uint lu = t / per_unit;
  uint rest = t - lu * per_unit;
  uint c = rest / groups;
  uint g = rest - c * groups;
  uint unit = group * units_per_group + lu;
  if (unit >= pc.unit_count || !contributor_live(unit, c)) return;
  Contributor con = contributors[unit * cpu + c];
  BakedClip clip = clips[con.clip];
  uint entry = lu * cpu + c;
  if (g == 0u) {
    s_con_channel[entry] = clip.first_channel;
    s_con_ref[entry] = clip.reference_pose;
    s_con_tg[entry] = clip.first_time_group;
    s_con_flags[entry] = con.flags;
    s_con_time[entry] = con.time;
    s_con_weight[entry] = con.weight;
  }
  if (g < clip.time_group_count) {
    Segment seg = locate_segment(clip.first_time_group + g, con.time);
    s_seg_k[entry * groups + g] = seg.k;
    s_seg_k1[entry * groups + g] = seg.k1;
    s_seg_s[entry * groups + g] = seg.s;
  }
}

void main() {
  uint t = gl_LocalInvocationID.x;
  uint jc = pc.joint_count;  // 1..64 (the host uses the separate passes above that)
  uint units_per_group = 64u / jc;
  uint group = gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x;
  uint lu = t / jc;
  uint j = t - lu * jc;
  uint unit = group * units_per_group + lu;
  bool live = lu < units_per_group && unit < pc.unit_count;
  uint idx = unit * jc + j;

  if (t == 0u) {
    s_max_depth = 0u;
    s_matrices = 0u;
  }
  if (pc.segment_groups != 0u) fill_segment_cache(t, group, units_per_group);
  barrier();
  uint depth = 0u;
  uint parent = PC_NONE;
  bool wanted = false;
  PoseTransform p;
  if (live) {
    p = sample_blend_joint(unit, j, idx, lu * pc.contributors_per_unit);
    local_poses[idx] = p;
    parent = joints[j].parent;
    depth = joints[j].depth;  // baked: parent's depth + 1, parents first
    atomicMax(s_max_depth, depth);
    wanted = matrix_units[unit] != 0u;
    if (wanted && j == 0u) atomicOr(s_matrices, 1u);
  }
  barrier();
  // Only the units the host reads this tick need their matrices (and leave the chip with them:
  // 96 of the 176 bytes per joint); the others keep just their local pose (L6). A workgroup
  // without such a unit skips the hierarchy (s_matrices is uniform across it, so are its barriers).
  if (s_matrices == 0u) return;
  if (live) s_model[t] = to_mat3x4(p);
  barrier();
  uint levels = s_max_depth;
  for (uint d = 1u; d <= levels && d < jc; ++d) {
    if (live && depth == d) s_model[t] = mul(s_model[t - j + parent], s_model[t]);
    barrier();
  }
  if (wanted) {
    Mat3x4 m = s_model[t];
    model_poses[idx] = m;
    skinning[idx] = mul(m, inverse_bind[j]);
  }
}
