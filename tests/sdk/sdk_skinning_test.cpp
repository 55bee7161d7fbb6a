// The CPU skinning reference (the math of client-sdk/shaders/skinning.vert) on hand-computed
// cases and on a streamed palette, and matching a mesh's skin against the rig's metadata.
#include <gtest/gtest.h>

#include <cmath>

#include "posecast/client/pose_store.h"
#include "posecast/client/rig_info.h"
#include "posecast/client/skinning.h"
#include "sdk_test_support.h"

namespace posecast::client {
namespace {

Mat34 identity() { return codec::to_mat34(codec::identity_trs()); }

// 90 degrees about z, then a translation.
Mat34 turn_and_move(float tx, float ty, float tz) {
  Trs t = codec::identity_trs();
  t.r[2] = std::sqrt(0.5f);
  t.r[3] = std::sqrt(0.5f);
  t.t[0] = tx;
  t.t[1] = ty;
  t.t[2] = tz;
  return codec::to_mat34(t);
}

SkinInstance instance(std::uint32_t offset, std::uint32_t joints, float rx = 0, float ry = 0, float rz = 0) {
  SkinInstance in{};
  const Mat34 r = identity();
  for (int k = 0; k < 12; ++k) in.root[k] = r.m[k];
  in.root[3] = rx;
  in.root[7] = ry;
  in.root[11] = rz;
  in.palette_offset = offset;
  in.joint_count = joints;
  return in;
}

TEST(Skinning, BlendsFourWeightedMatricesThenAppliesTheRoot) {
  // Two units' palettes: unit A = {identity, turn}, unit B = {translate (0, 0, 5), identity}.
  Mat34 shift = identity();
  shift.m[11] = 5;
  const std::vector<Mat34> palette = {identity(), turn_and_move(0, 2, 0), shift, identity()};
  const std::vector<SkinVertex> v = {
      {{1, 0, 0}, {1, 0, 0}, {0, 1, 0, 0}, {0.5f, 0.5f, 0, 0}},  // halfway between joint 0 and 1
      {{1, 0, 0}, {0, 0, 1}, {1, 1, 1, 1}, {0.25f, 0.25f, 0.25f, 0.25f}},  // all on joint 1
  };
  std::vector<float> pos(6), nrm(6);
  SkinningJob job{palette, instance(0, 2, 10, 0, 0), v, pos, nrm};
  ASSERT_TRUE(job.run().ok());
  // Joint 1 maps (1, 0, 0) to (0, 1, 0) + (0, 2, 0); the blend is the average with (1, 0, 0),
  // then the root adds (10, 0, 0).
  EXPECT_NEAR(pos[0], 10.5f, 1e-6);
  EXPECT_NEAR(pos[1], 1.5f, 1e-6);
  EXPECT_NEAR(pos[2], 0.0f, 1e-6);
  EXPECT_NEAR(nrm[0], std::sqrt(0.5f), 1e-6);  // (0.5, 0.5, 0) normalized
  EXPECT_NEAR(nrm[1], std::sqrt(0.5f), 1e-6);
  EXPECT_NEAR(pos[3], 10.0f, 1e-6);
  EXPECT_NEAR(pos[4], 3.0f, 1e-6);
  EXPECT_NEAR(nrm[5], 1.0f, 1e-6);  // z is unaffected by a turn about z

  // The same vertices on unit B's palette (offset 2): joint 0 is the shift.
  job.instance = instance(2, 2);
  ASSERT_TRUE(job.run().ok());
  EXPECT_NEAR(pos[0], 1.0f, 1e-6);
  EXPECT_NEAR(pos[2], 2.5f, 1e-6);
  EXPECT_NEAR(pos[3], 1.0f, 1e-6);
  EXPECT_NEAR(pos[5], 0.0f, 1e-6);
}

TEST(Skinning, JointIndicesAreClampedToTheUnitsPalette) {
  Mat34 shift = identity();
  shift.m[3] = 1;
  const std::vector<Mat34> palette = {identity(), shift, turn_and_move(100, 100, 100)};
  const std::vector<SkinVertex> v = {{{0, 0, 0}, {0, 1, 0}, {7, 0, 0, 0}, {1, 0, 0, 0}}};
  std::vector<float> pos(3);
  SkinningJob job{palette, instance(0, 2), v, pos, {}};
  ASSERT_TRUE(job.run().ok());
  EXPECT_NEAR(pos[0], 1.0f, 1e-6) << "index 7 of a 2-joint palette reads joint 1, not the next unit";
  EXPECT_NEAR(pos[1], 0.0f, 1e-6);
}

TEST(Skinning, ValidateRefusesPalettesAndBuffersThatDoNotFit) {
  const std::vector<Mat34> palette(4, identity());
  const std::vector<SkinVertex> v(2);
  std::vector<float> pos(6), short_pos(5);
  EXPECT_TRUE((SkinningJob{palette, instance(2, 2), v, pos, {}}).validate().ok());
  EXPECT_FALSE((SkinningJob{palette, instance(3, 2), v, pos, {}}).validate().ok());
  EXPECT_FALSE((SkinningJob{palette, instance(0, 0), v, pos, {}}).validate().ok());
  EXPECT_FALSE((SkinningJob{palette, instance(0, 2), v, short_pos, {}}).validate().ok());
  EXPECT_FALSE((SkinningJob{palette, instance(0, 2), v, pos, short_pos}).run().ok());
}

TEST(Skinning, TheStreamedBindPoseLeavesTheMeshInPlace) {
  // At the bind pose, model * inverse bind is the identity: a skinned vertex stays where the
  // mesh has it (plus the root). Through the whole SDK path: encode, decode, palette, skin.
  const codec::CodecRig rig = testing::fox_like_rig();
  const auto layout = testing::layout_of(rig, Format::kModel);
  const auto info = testing::rig_info_of(rig);
  codec::Encoder enc(layout);
  std::vector<Mat34> model = testing::bind_model(rig), skin(model.size());
  std::vector<std::uint8_t> bytes;
  ASSERT_TRUE(enc.encode(1, codec::PoseInput{rig.bind, model, skin}, bytes).ok());
  PoseStore store;
  ASSERT_TRUE(store.set_layout(1, codec::serialize_layout(*layout)).ok());
  ASSERT_TRUE(store.set_rig(1, info).ok());
  const float root[12] = {1, 0, 0, 100, 0, 1, 0, 0, 0, 0, 1, 0};
  const PacketView p{3, 1, bytes, true, root};
  ASSERT_EQ(store.apply(FrameView{1, std::span<const PacketView>(&p, 1), {}}).failed, 0u);
  std::vector<Mat34> palette(rig.joint_count());
  SkinInstance inst;
  const UnitId unit = 3;
  ASSERT_TRUE(store.sample_palette(0.0, std::span<const UnitId>(&unit, 1), palette, std::span<SkinInstance>(&inst, 1)).ok());
  // A vertex at the fox's head (joint 5's bind position), weighted over head, neck and spine.
  const Mat34& head = model[5];
  const std::vector<SkinVertex> v = {{{head.m[3], head.m[7], head.m[11]}, {0, 0, 1}, {5, 4, 3, 0}, {0.5f, 0.3f, 0.2f, 0}}};
  std::vector<float> pos(3), nrm(3);
  ASSERT_TRUE((SkinningJob{palette, inst, v, pos, nrm}).run().ok());
  EXPECT_NEAR(pos[0], head.m[3] + 100, 0.05f);  // within the codec's budget, in centimetres
  EXPECT_NEAR(pos[1], head.m[7], 0.05f);
  EXPECT_NEAR(pos[2], head.m[11], 0.05f);
  EXPECT_NEAR(nrm[2], 1.0f, 1e-3f);
}

TEST(RigInfo, MeshMatchesByNameAndInverseBind) {
  const codec::CodecRig rig = testing::fox_like_rig();
  const auto info = testing::rig_info_of(rig);
  ASSERT_TRUE(validate_rig(*info).ok());
  // A mesh that lists three joints in its own order.
  const std::vector<std::string> names = {"joint5", "joint1", "joint4"};
  std::vector<Mat34> ib = {info->inverse_bind[5], info->inverse_bind[1], info->inverse_bind[4]};
  MeshMatch match;
  Status s = match_mesh(*info, names, ib, 1e-4f, match);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_EQ(match.rig_joint, (std::vector<std::uint32_t>{5, 1, 4}));
  std::vector<std::uint32_t> indices = {0, 2, 1, 0};
  ASSERT_TRUE(match.remap(indices));
  EXPECT_EQ(indices, (std::vector<std::uint32_t>{5, 4, 1, 5}));
  std::vector<std::uint32_t> bad_index = {3};
  EXPECT_FALSE(match.remap(bad_index));
  EXPECT_EQ(bad_index[0], 3u) << "unchanged on error";

  ib[2].m[3] += 0.5f;  // the mesh was bound in another pose
  s = match_mesh(*info, names, ib, 1e-4f, match);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message.find("mesh joint 2 \"joint4\""), std::string::npos) << s.message;
  EXPECT_EQ(match.rig_joint.size(), 3u) << "the earlier match is untouched";
  const std::vector<std::string> unknown = {"tail_tip"};
  s = match_mesh(*info, unknown, std::span<const Mat34>(ib).first(1), 1e-4f, match);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message.find("tail_tip"), std::string::npos) << s.message;
}

TEST(RigInfo, ValidationNamesTheJointAtFault) {
  auto info = testing::rig_info_of(testing::fox_like_rig());
  info->parents[3] = 7;
  Status s = validate_rig(*info);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message.find("joint 3 \"joint3\""), std::string::npos) << s.message;
  info = testing::rig_info_of(testing::fox_like_rig());
  info->inverse_bind[2].m[0] = std::numeric_limits<float>::infinity();
  EXPECT_FALSE(validate_rig(*info).ok());
  info = testing::rig_info_of(testing::fox_like_rig());
  info->joint_names.pop_back();
  EXPECT_FALSE(validate_rig(*info).ok());
}

}  // namespace
}  // namespace posecast::client
