#version 450
// Pass "segments" (its own timestamp interval): one invocation per (unit, contributor slot, time
// group of its clip): the K2 segment (key, next key, parameter) of that group at the contributor's
// clip time, located once here for the fused pass instead of once per joint and channel (the
// separate sample_blend pass still locates per joint). Before this pass the fused pass located
// them at the start of every workgroup while its other invocations waited at a barrier behind
// that chain of dependent loads (contributor -> clip -> time group -> bucket -> key times); here
// the chains of all units run side by side, in a small shader (16 registers on NVIDIA).
#extension GL_GOOGLE_include_directive : require
#define POSE_SEGMENTS_WRITER 1
#include "pose_common.glsl"

layout(local_size_x = 64) in;

const bool kOneOverrideLayer = false;  // see pose_fused.comp
const bool kOneSegmentGroup = false;
#include "pose_sample_blend.glsl"

void main() {
  uint i = invocation_index();
  uint groups = pc.segment_groups;
  uint per_unit = pc.contributors_per_unit * groups;
  if (groups == 0u || i >= pass_unit_count() * per_unit) return;
  uint n = i / per_unit;
  uint rest = i - n * per_unit;
  uint unit = pass_unit(n);  // with pc.read_units_only, only the units read back (pose_fused.comp)
  uint e = unit * per_unit + rest;
  uint c = rest / groups;
  uint g = rest - c * groups;
  if (!contributor_live(unit, c)) return;  // the sampling passes read only live slots
  Contributor con = contributor_at(unit, c);
  BakedClip clip = clips[con.clip];
  if (g >= clip.time_group_count) return;
  Segment seg = locate_segment(clip.first_time_group + g, con.time);
  segments[e] = uvec4(seg.k, seg.k1, floatBitsToUint(seg.s), seg.stride);
}
