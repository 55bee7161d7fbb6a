// validate_skeleton and validate_clip: every rejected input names the file and the element.
#include <gtest/gtest.h>

#include <limits>

#include "core/asset/clip.h"
#include "core/asset/skeleton.h"
#include "core/base/diagnostics.h"
#include "core/base/transform.h"

namespace posecast {
namespace {

Skeleton chain() {
  Skeleton s;
  s.name = "rig";
  s.joint_names = {"a", "b", "c"};
  s.parents = {-1, 0, 1};
  s.bind_pose.resize(3);
  s.inverse_bind.assign(3, glm::mat4(1.0f));
  return s;
}

void expect_skeleton_error(const Skeleton& s, const std::string& where, const std::string& words) {
  Diagnostics d;
  EXPECT_FALSE(validate_skeleton(s, "rig.gltf", d));
  const std::string text = d.to_string();
  EXPECT_NE(text.find("rig.gltf"), std::string::npos) << text;
  EXPECT_NE(text.find(where), std::string::npos) << text;
  EXPECT_NE(text.find(words), std::string::npos) << text;
}

TEST(SkeletonValidation, ValidChain) {
  Diagnostics d;
  EXPECT_TRUE(validate_skeleton(chain(), "rig.gltf", d)) << d.to_string();
  EXPECT_EQ(chain().find_joint("b"), 1);
  EXPECT_EQ(chain().find_joint("z"), -1);
}
TEST(SkeletonValidation, Empty) {
  Skeleton s;
  expect_skeleton_error(s, "skeleton", "no joints");
}
TEST(SkeletonValidation, SizeMismatch) {
  Skeleton s = chain();
  s.inverse_bind.pop_back();
  expect_skeleton_error(s, "skeleton 'rig'", "2 inverse bind");
}
TEST(SkeletonValidation, ParentAfterChild) {
  Skeleton s = chain();
  s.parents = {-1, 2, 0};
  expect_skeleton_error(s, "skeleton 'rig'.joints[1]", "parents precede children");
}
TEST(SkeletonValidation, SelfParentIsACycle) {
  Skeleton s = chain();
  s.parents[2] = 2;
  expect_skeleton_error(s, "joints[2]", "parent index 2");
}
TEST(SkeletonValidation, ParentBelowMinusOne) {
  Skeleton s = chain();
  s.parents[1] = -3;
  expect_skeleton_error(s, "joints[1]", "parent index -3");
}
TEST(SkeletonValidation, DuplicateName) {
  Skeleton s = chain();
  s.joint_names[2] = "a";
  expect_skeleton_error(s, "joints[2]", "already used by joint 0");
}
TEST(SkeletonValidation, EmptyName) {
  Skeleton s = chain();
  s.joint_names[1] = "";
  expect_skeleton_error(s, "joints[1]", "empty name");
}
TEST(SkeletonValidation, NonFiniteBindPose) {
  Skeleton s = chain();
  s.bind_pose[1].translation.y = std::numeric_limits<float>::quiet_NaN();
  expect_skeleton_error(s, "joints[1]", "bind pose has a non-finite");
}
TEST(SkeletonValidation, ZeroRotation) {
  Skeleton s = chain();
  s.bind_pose[0].rotation = glm::quat(0.0f, 0.0f, 0.0f, 0.0f);
  expect_skeleton_error(s, "joints[0]", "zero quaternion");
}
// The one threshold every importer and the baker use (core/base/transform.h): squared length
// below 1e-12, in the caller's precision; a tiny but valid rotation passes.
TEST(SkeletonValidation, ZeroQuaternionThreshold) {
  EXPECT_TRUE(is_zero_quaternion(glm::vec4(0.0f)));
  EXPECT_TRUE(is_zero_quaternion(glm::vec4(4e-7f, 4e-7f, 4e-7f, 4e-7f)));  // squared length 6.4e-13
  EXPECT_FALSE(is_zero_quaternion(glm::vec4(0.0f, 0.0f, 0.0f, 2e-6f)));
  EXPECT_FALSE(is_zero_quaternion(glm::quat(1.0f, 0.0f, 0.0f, 0.0f)));
  EXPECT_TRUE(is_zero_quaternion(1e-7, -1e-7, 1e-7, 0.0));
  EXPECT_FALSE(is_zero_quaternion(0.0, 0.0, 1e-5, 0.0));
  EXPECT_FALSE(is_zero_quaternion(glm::vec4(std::numeric_limits<float>::quiet_NaN())));
  Skeleton s = chain();
  s.bind_pose[2].rotation = glm::quat(1e-5f, 0.0f, 0.0f, 0.0f);  // normalizable: accepted
  Diagnostics d;
  EXPECT_TRUE(validate_skeleton(s, "rig.gltf", d)) << d.to_string();
}
TEST(SkeletonValidation, NonFiniteInverseBind) {
  Skeleton s = chain();
  s.inverse_bind[2][3][0] = std::numeric_limits<float>::infinity();
  expect_skeleton_error(s, "joints[2]", "inverse bind");
}
TEST(SkeletonValidation, NonFiniteRootParent) {
  Skeleton s = chain();
  s.root_parent[0][0] = std::numeric_limits<float>::quiet_NaN();
  expect_skeleton_error(s, "skeleton 'rig'", "root_parent");
}

Clip simple_clip() {
  Clip c;
  c.name = "walk";
  c.duration = 1.0f;
  JointTrack t;
  t.joint_name = "a";
  t.rotation.keys.resize(2);
  t.rotation.keys[0].value = {0, 0, 0, 1};
  t.rotation.keys[1].time = 1.0f;
  t.rotation.keys[1].value = {0, 0, 0, 1};
  c.tracks.push_back(t);
  c.events.push_back({0.5f, "Step", std::nullopt, std::nullopt, std::nullopt});
  return c;
}

void expect_clip_error(const Clip& c, const std::string& where, const std::string& words) {
  Diagnostics d;
  EXPECT_FALSE(validate_clip(c, "walk.json", "clips[0]", d));
  const std::string text = d.to_string();
  EXPECT_NE(text.find("walk.json"), std::string::npos) << text;
  EXPECT_NE(text.find(where), std::string::npos) << text;
  EXPECT_NE(text.find(words), std::string::npos) << text;
}

TEST(ClipValidation, Valid) {
  Diagnostics d;
  EXPECT_TRUE(validate_clip(simple_clip(), "walk.json", "clips[0]", d)) << d.to_string();
}
TEST(ClipValidation, UnsortedKeys) {
  Clip c = simple_clip();
  c.tracks[0].rotation.keys[1].time = -0.5f;
  expect_clip_error(c, "clips[0].tracks[0].rotation.keys[1]", "sorted");
}
TEST(ClipValidation, EqualKeyTimesAreAJump) {  // K2
  Clip c = simple_clip();
  c.tracks[0].rotation.keys[1].time = 0.0f;
  Diagnostics d;
  EXPECT_TRUE(validate_clip(c, "walk.json", "clips[0]", d)) << d.to_string();
}
TEST(ClipValidation, NaNValue) {
  Clip c = simple_clip();
  c.tracks[0].rotation.keys[0].value.w = std::numeric_limits<float>::quiet_NaN();
  expect_clip_error(c, "tracks[0].rotation.keys[0]", "non-finite");
}
TEST(ClipValidation, NaNTime) {
  Clip c = simple_clip();
  c.tracks[0].rotation.keys[0].time = std::numeric_limits<float>::quiet_NaN();
  expect_clip_error(c, "tracks[0].rotation.keys[0]", "time is not finite");
}
TEST(ClipValidation, InfiniteTangentIsAStepButNaNIsNot) {  // K3
  Clip c = simple_clip();
  c.tracks[0].rotation.interpolation = Interpolation::kHermite;
  c.tracks[0].rotation.keys[0].out_tangent.x = std::numeric_limits<float>::infinity();
  Diagnostics d;
  EXPECT_TRUE(validate_clip(c, "walk.json", "clips[0]", d)) << d.to_string();
  c.tracks[0].rotation.keys[0].out_tangent.x = std::numeric_limits<float>::quiet_NaN();
  expect_clip_error(c, "tracks[0].rotation.keys[0]", "tangent is NaN");
}
TEST(ClipValidation, UnusedComponentsAreIgnored) {
  Clip c = simple_clip();
  JointTrack t;
  t.joint_name = "b";
  t.translation.keys.resize(1);
  t.translation.keys[0].value.w = std::numeric_limits<float>::quiet_NaN();  // 4th of 3 components
  c.tracks.push_back(t);
  Diagnostics d;
  EXPECT_TRUE(validate_clip(c, "walk.json", "clips[0]", d)) << d.to_string();
}
TEST(ClipValidation, DuplicateTrack) {
  Clip c = simple_clip();
  c.tracks.push_back(c.tracks[0]);
  expect_clip_error(c, "clips[0].tracks[1]", "second track for joint 'a'");
}
TEST(ClipValidation, EmptyTrackName) {
  Clip c = simple_clip();
  c.tracks[0].joint_name.clear();
  expect_clip_error(c, "clips[0].tracks[0]", "empty joint name");
}
TEST(ClipValidation, NegativeDuration) {
  Clip c = simple_clip();
  c.duration = -1.0f;
  expect_clip_error(c, "clips[0]", "duration");
}
TEST(ClipValidation, BadSampleRate) {
  Clip c = simple_clip();
  c.sample_rate = 0.0f;
  expect_clip_error(c, "clips[0]", "sample_rate");
}
TEST(ClipValidation, EventOutsideClip) {
  Clip c = simple_clip();
  c.events[0].time = 1.5f;
  expect_clip_error(c, "clips[0].events[0]", "outside the clip");
}
TEST(ClipValidation, EventsUnsorted) {
  Clip c = simple_clip();
  c.events.push_back({0.25f, "Land", std::nullopt, std::nullopt, std::nullopt});
  expect_clip_error(c, "clips[0].events[1]", "sorted");
}
TEST(ClipValidation, EventWithoutName) {
  Clip c = simple_clip();
  c.events[0].name.clear();
  expect_clip_error(c, "clips[0].events[0]", "empty function name");
}
TEST(ClipValidation, EventFloatPayloadNaN) {
  Clip c = simple_clip();
  c.events[0].float_value = std::numeric_limits<float>::quiet_NaN();
  expect_clip_error(c, "clips[0].events[0]", "float payload");
}
TEST(ClipValidation, DuplicateFloatCurve) {
  Clip c = simple_clip();
  c.float_curves.resize(2);
  c.float_curves[0].name = c.float_curves[1].name = "Body/blend";
  expect_clip_error(c, "clips[0].float_curves[1]", "second float curve");
}
TEST(ClipValidation, BadWeightedMode) {
  Clip c = simple_clip();
  c.tracks[0].rotation.interpolation = Interpolation::kHermite;
  c.tracks[0].rotation.keys[1].weighted_mode = 7;
  expect_clip_error(c, "tracks[0].rotation.keys[1]", "weighted_mode 7");
}

}  // namespace
}  // namespace posecast
