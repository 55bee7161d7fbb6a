// bake_skeleton_and_clips: layout, sharing, defaults, reference poses and every rejected input.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "core/runtime/cpu/sampling.h"
#include "core/runtime/math/pose_math.h"
#include "pose_test_util.h"

namespace posecast {
namespace {

using namespace test;
using namespace baked;

Clip simple_clip(const std::string& name) {
  Clip c;
  c.name = name;
  c.duration = 1.0f;
  JointTrack tr;
  tr.joint_name = "j1";
  tr.rotation = channel(Interpolation::kHermite, {key(0, axis_angle({1, 0, 0}, 0)), key(1, axis_angle({1, 0, 0}, 1))});
  tr.translation = channel(Interpolation::kLinear, {key(0, glm::vec4(0)), key(1, glm::vec4(1, 0, 0, 0))});
  c.tracks.push_back(tr);
  return c;
}

TEST(ClipBaker, SkeletonJointsDepthBindAndInverseBind) {
  Rig rig = chain_rig(3);
  rig.skeleton.inverse_bind[2] = glm::mat4(1.0f);
  rig.skeleton.inverse_bind[2][3] = glm::vec4(4, 5, 6, 1);  // column 3 = translation
  const BakedRig b = bake_or_fail(rig);
  ASSERT_EQ(b.joint_count(), 3u);
  EXPECT_EQ(b.joints[0].parent, PC_NONE);
  EXPECT_EQ(b.joints[2].parent, 1u);
  EXPECT_EQ(b.joints[2].depth, 2u);
  EXPECT_EQ(b.joints[0].bind_t[2], 3.0f);
  EXPECT_EQ(b.joints[1].bind_r[3], 1.0f);
  EXPECT_EQ(b.inverse_bind[2].m[3], 4.0f);
  EXPECT_EQ(b.inverse_bind[2].m[7], 5.0f);
  EXPECT_EQ(b.inverse_bind[2].m[11], 6.0f);
  EXPECT_EQ(b.joint_names[1], "j1");
}

TEST(ClipBaker, UnanimatedChannelsAreConstantBindWithoutAnimatedFlag) {
  Rig rig = chain_rig(2);
  rig.clips = {simple_clip("a")};
  const BakedRig b = bake_or_fail(rig);
  const BakedChannel& t0 = b.channels[b.clips[0].first_channel + CHANNEL_SLOT_TRANSLATION];
  EXPECT_EQ(t0.mode, CHANNEL_MODE_CONSTANT);
  EXPECT_EQ(t0.flags & CHANNEL_FLAG_ANIMATED, 0u);
  EXPECT_EQ(b.coeffs[t0.first_coeff + 0], 1.0f);
  EXPECT_EQ(b.coeffs[t0.first_coeff + 2], 3.0f);
  const BakedChannel& r1 = b.channels[b.clips[0].first_channel + 3 + CHANNEL_SLOT_ROTATION];
  EXPECT_EQ(r1.mode, CHANNEL_MODE_HERMITE);
  EXPECT_EQ(r1.flags, CHANNEL_FLAG_ANIMATED | CHANNEL_FLAG_ROTATION);
  const BakedChannel& s1 = b.channels[b.clips[0].first_channel + 3 + CHANNEL_SLOT_SCALE];
  EXPECT_EQ(s1.mode, CHANNEL_MODE_CONSTANT);
  EXPECT_EQ(b.coeffs[s1.first_coeff], 1.0f);
}

TEST(ClipBaker, ChannelsWithSameKeyTimesShareOneTimeGroup) {
  Rig rig = chain_rig(2);
  Clip c = simple_clip("a");
  c.tracks[0].scale = channel(Interpolation::kLinear, {key(0, glm::vec4(1)), key(0.5f, glm::vec4(2)), key(1, glm::vec4(1))});
  rig.clips = {c};
  const BakedRig b = bake_or_fail(rig);
  const BakedChannel* ch = &b.channels[b.clips[0].first_channel + 3];
  EXPECT_EQ(ch[0].time_group, ch[1].time_group);
  EXPECT_NE(ch[0].time_group, ch[2].time_group);
  EXPECT_EQ(b.clips[0].time_group_count, 2u);
  EXPECT_EQ(b.time_groups.size(), 2u);
}

// K2: keys that crowd (here 20 over 10 s, then 20 within 10 ms) get a finer time index, so no
// bucket holds more than 4 keys (the lookup's forward walk), and the lookup still finds the
// last key with time <= t; even keys keep one bucket per key.
TEST(ClipBaker, K2_CrowdedKeysGetAFinerTimeIndex) {
  Rig rig = chain_rig(2);
  Clip c = simple_clip("a");
  std::vector<Key> keys;
  for (int k = 0; k < 20; ++k) keys.push_back(key(0.5f * static_cast<float>(k), glm::vec4(static_cast<float>(k))));
  for (int k = 0; k < 20; ++k) keys.push_back(key(10.0f + 0.0005f * static_cast<float>(k), glm::vec4(1.0f)));
  c.duration = keys.back().time;
  c.tracks[0].translation = channel(Interpolation::kLinear, keys);
  rig.clips = {c};
  const BakedRig b = bake_or_fail(rig);
  const BakedChannel& t1 = b.channels[b.clips[0].first_channel + 3];
  const BakedTimeGroup& g = b.time_groups[t1.time_group];
  ASSERT_EQ(g.key_count, 40u);
  EXPECT_GT(g.bucket_count, g.key_count);
  EXPECT_LE(g.bucket_count, 16384u);
  std::vector<std::uint32_t> per_bucket(g.bucket_count, 0);
  for (const Key& k : keys) ++per_bucket[pmath::bucket_index(k.time, g.t0, g.bucket_scale, g.bucket_count)];
  EXPECT_LE(*std::max_element(per_bucket.begin(), per_bucket.end()), 4u);
  std::vector<float> times;
  for (int i = 0; i <= 4000; ++i) times.push_back(-0.5f + 11.0f * static_cast<float>(i) / 4000.0f);
  for (const Key& k : keys) times.push_back(k.time);
  for (float t : times) {
    std::uint32_t expect = 0;
    for (std::uint32_t k = 0; k < keys.size(); ++k)
      if (keys[k].time <= t) expect = k;
    EXPECT_EQ(cpu::locate_segment(b, g, t).key, expect) << t;
  }
  // The rotation's two even keys: one bucket each.
  const BakedTimeGroup& even = b.time_groups[b.channels[b.clips[0].first_channel + 4].time_group];
  EXPECT_EQ(even.bucket_count, even.key_count);
  // Keys at one time (a jump) share a bucket at any size: they ask for no finer index.
  std::vector<Key> jumps(8, key(0.5f, glm::vec4(1)));
  jumps.push_back(key(0.0f, glm::vec4(0)));
  std::rotate(jumps.rbegin(), jumps.rbegin() + 1, jumps.rend());  // 0, then eight at 0.5
  jumps.push_back(key(1.0f, glm::vec4(2)));
  c.tracks[0].scale = channel(Interpolation::kStep, jumps);
  rig.clips = {c};
  const BakedRig j = bake_or_fail(rig);
  const BakedTimeGroup& jg = j.time_groups[j.channels[j.clips[0].first_channel + 5].time_group];
  ASSERT_EQ(jg.key_count, 10u);
  EXPECT_EQ(jg.bucket_count, 10u);
  EXPECT_EQ(cpu::locate_segment(j, jg, 0.5f).key, 8u);  // K2: the later key of the jump
  EXPECT_EQ(cpu::locate_segment(j, jg, 0.49f).key, 0u);
}

TEST(ClipBaker, LinearAndStepBakeIntoPolynomialForm) {
  Rig rig = chain_rig(2);
  rig.clips = {simple_clip("a")};
  const BakedRig b = bake_or_fail(rig);
  const BakedChannel& t1 = b.channels[b.clips[0].first_channel + 3];
  EXPECT_EQ(t1.mode, CHANNEL_MODE_HERMITE);
  const std::uint32_t plane = 4 * b.time_groups[t1.time_group].coeff_stride;
  const float* k0 = &b.coeffs[t1.first_coeff];
  EXPECT_EQ(k0[0], 0.0f);          // a
  EXPECT_EQ(k0[plane], 0.0f);      // b
  EXPECT_EQ(k0[2 * plane], 1.0f);  // m0 = v1 - v0
  EXPECT_EQ(k0[3 * plane], 0.0f);  // v0
  const float* k1 = k0 + 4 * plane;  // last key: constant
  EXPECT_EQ(k1[2 * plane], 0.0f);
  EXPECT_EQ(k1[3 * plane], 1.0f);
}

// The Hermite channels of one time group are interleaved: per key, plane by plane (a, b, m0, v0),
// the group's channels side by side in property-major joint order, so that neighbouring joints'
// rotations are neighbouring 16-byte words; constants come first, also property-major.
TEST(ClipBaker, HermiteChannelsOfATimeGroupLieSideBySide) {
  Rig rig = chain_rig(3);
  Clip c = simple_clip("a");
  c.tracks.clear();
  const std::vector<Key> keys = {key(0, glm::vec4(0, 0, 0, 1)), key(0.5f, glm::vec4(0, 0.6f, 0, 0.8f)), key(1, glm::vec4(0, 0, 0, 1))};
  for (std::uint32_t j = 0; j < 3; ++j) {
    JointTrack tr;
    tr.joint_name = "j" + std::to_string(j);
    tr.rotation = channel(Interpolation::kHermite, keys);
    if (j == 1) tr.translation = channel(Interpolation::kLinear, {key(0, glm::vec4(0)), key(0.5f, glm::vec4(1)), key(1, glm::vec4(2))});
    c.tracks.push_back(tr);
  }
  rig.clips = {c};
  const BakedRig b = bake_or_fail(rig);
  const BakedChannel* ch = &b.channels[b.clips[0].first_channel];
  const BakedChannel& t1 = ch[1 * 3 + CHANNEL_SLOT_TRANSLATION];
  ASSERT_EQ(t1.mode, CHANNEL_MODE_HERMITE);
  const std::uint32_t group = t1.time_group;
  EXPECT_EQ(b.time_groups[group].coeff_stride, 4u);  // joint 1's translation + 3 rotations
  for (std::uint32_t j = 0; j < 3; ++j) {
    const BakedChannel& r = ch[j * 3 + CHANNEL_SLOT_ROTATION];
    ASSERT_EQ(r.mode, CHANNEL_MODE_HERMITE);
    EXPECT_EQ(r.time_group, group);
    EXPECT_EQ(r.first_coeff, t1.first_coeff + 4 * (j + 1)) << "rotations after the translation, in joint order";
    // v0 of key 1 (plane 3) is the authored value.
    const float* v0 = &b.coeffs[r.first_coeff + (4 * 1 + 3) * 4 * 4];
    EXPECT_FLOAT_EQ(v0[1], 0.6f);
    EXPECT_FLOAT_EQ(v0[3], 0.8f);
  }
  // Constants: the untouched translations and the scales, property-major, before the keys.
  EXPECT_EQ(ch[0 * 3 + CHANNEL_SLOT_TRANSLATION].first_coeff + 4, ch[2 * 3 + CHANNEL_SLOT_TRANSLATION].first_coeff);
  EXPECT_EQ(ch[2 * 3 + CHANNEL_SLOT_TRANSLATION].first_coeff + 4, ch[0 * 3 + CHANNEL_SLOT_SCALE].first_coeff);
  EXPECT_LT(ch[2 * 3 + CHANNEL_SLOT_SCALE].first_coeff, t1.first_coeff);
}

TEST(ClipBaker, S2_ZeroLengthClipLastsOneSample) {
  Rig rig = chain_rig(1);
  Clip c;
  c.name = "z";
  c.duration = 0.0f;
  c.sample_rate = 60.0f;
  rig.clips = {c};
  const BakedRig b = bake_or_fail(rig);
  EXPECT_FLOAT_EQ(b.clips[0].duration, 1.0f / 60.0f);
  EXPECT_FLOAT_EQ(b.clips[0].inv_duration, 60.0f);
}

TEST(ClipBaker, L5_ReferencePoseIsClipStartOrReferenceClip) {
  Rig rig = chain_rig(2);
  Clip a = simple_clip("a");
  a.start_time = 0.25f;
  Clip r = simple_clip("ref");
  Clip add = simple_clip("add");
  add.additive_reference_clip = "ref";
  add.additive_reference_time = 0.5f;
  rig.clips = {a, r, add};
  const BakedRig b = bake_or_fail(rig);
  PoseTransform p[2];
  cpu::sample_clip(b, 0, 0.25f, p);
  const PoseTransform* ra = &b.reference_poses[b.clips[0].reference_pose];
  EXPECT_EQ(ra[1].t[0], p[1].t[0]);
  EXPECT_EQ(ra[1].r[0], p[1].r[0]);
  EXPECT_FLOAT_EQ(ra[1].t[0], 0.25f);
  const PoseTransform* radd = &b.reference_poses[b.clips[2].reference_pose];
  EXPECT_FLOAT_EQ(radd[1].t[0], 0.5f);
  EXPECT_EQ(b.clips[2].reference_clip, 1u);
  EXPECT_EQ(b.clips[0].reference_clip, 0u);
}

TEST(ClipBaker, EventsSortedWithPayloadsAndNames) {
  Rig rig = chain_rig(1);
  Clip c = simple_clip("a");
  c.tracks.clear();
  AnimationEvent e1;
  e1.time = 0.8f;
  e1.name = "late";
  e1.string_value = "x";
  AnimationEvent e0;
  e0.time = 0.2f;
  e0.name = "early";
  e0.int_value = 7;
  c.events = {e1, e0};
  rig.clips = {c};
  const BakedRig b = bake_or_fail(rig);
  ASSERT_EQ(b.clips[0].event_count, 2u);
  EXPECT_EQ(b.string(b.events[0].name_id), "early");
  EXPECT_EQ(b.events[0].flags, EVENT_HAS_INT);
  EXPECT_EQ(b.events[0].int_value, 7);
  EXPECT_EQ(b.string(b.events[1].string_id), "x");
  EXPECT_EQ(b.string(b.clips[0].name_id), "a");
}

TEST(ClipBaker, FloatCurvesHaveRigWideSlots) {
  Rig rig = chain_rig(1);
  Clip a = simple_clip("a");
  a.tracks.clear();
  FloatCurve f;
  f.name = "blend/smile";
  f.curve = channel(Interpolation::kLinear, {key(0, glm::vec4(0)), key(1, glm::vec4(1))});
  a.float_curves = {f};
  Clip b2 = a;
  b2.name = "b";
  b2.float_curves[0].name = "other";
  rig.clips = {a, b2};
  const BakedRig b = bake_or_fail(rig);
  ASSERT_EQ(b.float_curve_names.size(), 2u);
  EXPECT_EQ(b.clips[0].float_curve_count, 2u);
  EXPECT_NE(b.channels[b.clips[0].first_float_curve].flags & CHANNEL_FLAG_ANIMATED, 0u);
  EXPECT_EQ(b.channels[b.clips[0].first_float_curve + 1].flags & CHANNEL_FLAG_ANIMATED, 0u);
  float v[2];
  cpu::sample_float_curves(b, 1, 0.5f, v);
  EXPECT_EQ(v[0], 0.0f);
  EXPECT_FLOAT_EQ(v[1], 0.5f);
}

TEST(ClipBaker, UnmatchedTrackIsAWarning) {
  Rig rig = chain_rig(2);
  Clip c = simple_clip("a");
  JointTrack extra = c.tracks[0];
  extra.joint_name = "nope";
  c.tracks.push_back(extra);
  rig.clips = {c};
  Diagnostics d;
  bake_or_fail(rig, &d);
  ASSERT_EQ(d.warning_count(), 1u);
  EXPECT_NE(d.to_string().find("nope"), std::string::npos);
}

TEST(ClipBaker, NameMapStripsPrefix) {
  Rig rig = chain_rig(2);
  Clip c = simple_clip("a");
  c.tracks[0].joint_name = "mixamorig:j1";
  rig.clips = {c};
  rig.name_map.strip_prefixes = {"mixamorig:"};
  Diagnostics d;
  const BakedRig b = bake_or_fail(rig, &d);
  EXPECT_EQ(d.warning_count(), 0u);
  EXPECT_NE(b.channels[b.clips[0].first_channel + 4].flags & CHANNEL_FLAG_ANIMATED, 0u);
}

// Each bad input: an error naming the clip / joint / key, and `out` untouched.
void expect_rejected(const Rig& rig, const std::string& needle) {
  BakedRig out;
  out.strings = {"keep"};
  Diagnostics d;
  EXPECT_FALSE(bake_skeleton_and_clips(rig, out, d));
  EXPECT_GE(d.error_count(), 1u);
  EXPECT_NE(d.to_string().find(needle), std::string::npos) << d.to_string();
  EXPECT_TRUE(out.joints.empty());
  EXPECT_TRUE(out.clips.empty());
  EXPECT_TRUE(out.coeffs.empty());
  EXPECT_EQ(out.strings.size(), 1u);
}

TEST(ClipBaker, RejectsUnsortedKeys) {
  Rig rig = chain_rig(2);
  Clip c = simple_clip("walk");
  c.tracks[0].rotation.keys[1].time = -1.0f;
  rig.clips = {c};
  expect_rejected(rig, "clip 'walk': joint 'j1' rotation key 1");
}

TEST(ClipBaker, RejectsNaNValueAndTangent) {
  Rig rig = chain_rig(2);
  Clip c = simple_clip("walk");
  c.tracks[0].translation.keys[0].value.x = NAN;
  rig.clips = {c};
  expect_rejected(rig, "joint 'j1' translation key 0: value is not finite");
  Clip c2 = simple_clip("walk");
  c2.tracks[0].rotation.keys[1].in_tangent.y = NAN;
  rig.clips = {c2};
  expect_rejected(rig, "tangent is NaN");
}

TEST(ClipBaker, K5_RejectsActiveWeightsOutsideZeroToOne) {
  Rig rig = chain_rig(2);
  Clip c = simple_clip("walk");
  c.tracks[0].rotation.keys[0].weighted_mode = 2;
  c.tracks[0].rotation.keys[0].out_weight = glm::vec4(0.5f, 1.5f, 0.5f, 0.5f);
  rig.clips = {c};
  expect_rejected(rig, "clip 'walk': joint 'j1' rotation key 0: out weight 1.5 is outside [0, 1] (K5)");
  c.tracks[0].rotation.keys[1].weighted_mode = 1;
  c.tracks[0].rotation.keys[1].in_weight = glm::vec4(-0.25f);
  c.tracks[0].rotation.keys[0].out_weight = glm::vec4(0.5f);
  rig.clips = {c};
  expect_rejected(rig, "joint 'j1' rotation key 1: in weight -0.25 is outside [0, 1] (K5)");
  // A weight whose bit is not set (In on key 1 only), or that faces no segment (Out on the last
  // key), is not used: it may hold anything finite.
  c.tracks[0].rotation.keys[1].weighted_mode = 2;
  c.tracks[0].rotation.keys[1].out_weight = glm::vec4(7.0f);
  rig.clips = {c};
  bake_or_fail(rig);
}

TEST(ClipBaker, RejectsBadClipFields) {
  Rig rig = chain_rig(2);
  Clip c = simple_clip("walk");
  c.duration = NAN;
  rig.clips = {c};
  expect_rejected(rig, "duration");
  c = simple_clip("walk");
  c.duration = 0.0f;
  c.sample_rate = 0.0f;
  rig.clips = {c};
  expect_rejected(rig, "sample_rate");
  // 1/duration would overflow: a 1e-45 s clip gave NaN poses (found by
  // MutationCase.InterruptionRigJson), as would a zero-length clip's 1/sample_rate.
  c = simple_clip("walk");
  c.duration = 1e-45f;
  rig.clips = {c};
  expect_rejected(rig, "below 1e-6 s");
  c = simple_clip("walk");
  c.duration = 1e-6f;
  rig.clips = {c};
  EXPECT_TRUE(std::isfinite(bake_or_fail(rig).clips[0].inv_duration));
  c = simple_clip("walk");
  c.duration = 0.0f;
  c.sample_rate = 3e38f;
  rig.clips = {c};
  expect_rejected(rig, "sample_rate in (0, 1e6]");
  c = simple_clip("walk");
  c.additive_reference_clip = "missing";
  rig.clips = {c};
  expect_rejected(rig, "'missing'");
  c = simple_clip("walk");
  AnimationEvent e;
  e.time = INFINITY;
  e.name = "step";
  c.events = {e};
  rig.clips = {c};
  expect_rejected(rig, "event 0 ('step')");
  rig.clips = {simple_clip("walk"), simple_clip("walk")};
  expect_rejected(rig, "duplicate clip name");
}

TEST(ClipBaker, RejectsBadSkeleton) {
  Rig rig = chain_rig(3);
  rig.skeleton.parents[1] = 2;
  expect_rejected(rig, "joint 'j1': parent 2");
  rig = chain_rig(3);
  rig.skeleton.joint_names[2] = "j0";
  expect_rejected(rig, "duplicate joint name");
  rig = chain_rig(3);
  rig.skeleton.bind_pose[1].translation.y = INFINITY;
  expect_rejected(rig, "bind pose is not finite");
  rig = chain_rig(3);
  rig.skeleton.inverse_bind[0][0][3] = 2.0f;
  expect_rejected(rig, "not affine");
  rig = chain_rig(0);
  expect_rejected(rig, "no joints");
}

}  // namespace
}  // namespace posecast
