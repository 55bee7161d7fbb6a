// UnitStream: decoding into caller buffers (the same values as the codec's decoder), errors
// before any change, and LOCAL's model-space rebuild down the hierarchy.
#include <gtest/gtest.h>

#include <cstring>

#include "posecast/client/unit_stream.h"
#include "sdk_test_support.h"

namespace posecast::client {
namespace {

using testing::fox_like_rig;
using testing::layout_of;
using testing::rig_info_of;
using testing::ServerUnit;

bool same_trs(const Trs& a, const Trs& b) { return std::memcmp(&a, &b, sizeof(Trs)) == 0; }
bool same_mat(const Mat34& a, const Mat34& b) { return std::memcmp(&a, &b, sizeof(Mat34)) == 0; }

class UnitStreamFormats : public ::testing::TestWithParam<Format> {};

TEST_P(UnitStreamFormats, DecodesIntoCallerBuffersExactlyAsTheCodecDecoder) {
  const codec::CodecRig rig = fox_like_rig();
  const auto layout = layout_of(rig, GetParam());
  ASSERT_TRUE(layout);
  const auto info = rig_info_of(rig);
  ServerUnit server(rig, layout, 7);
  UnitStream stream(layout, info, {});
  codec::Decoder reference(layout);
  codec::DecodedPose want;
  const std::size_t n = rig.joint_count();
  std::vector<Trs> model(n), local(n);
  std::vector<Mat34> skin(n);
  PoseOut out;
  if (GetParam() != Format::kMatrix) out.model = model;
  if (GetParam() == Format::kLocal) out.local = local;
  out.skinning = skin;
  for (std::uint64_t tick = 1; tick <= 60; ++tick) {
    ASSERT_TRUE(server.step(tick, 1.0f / 30));
    ASSERT_TRUE(reference.decode(tick, server.packet(), want).ok());
    const Status s = stream.decode(tick, server.packet(), out);
    ASSERT_TRUE(s.ok()) << s.message;
    EXPECT_EQ(stream.latest_tick(), tick);
    for (std::size_t j = 0; j < n; ++j) {
      if (GetParam() == Format::kMatrix) {
        ASSERT_TRUE(same_mat(skin[j], want.skinning[j])) << "tick " << tick << " joint " << j;
        continue;
      }
      ASSERT_TRUE(same_trs(model[j], want.model[j])) << "tick " << tick << " joint " << j;
      if (GetParam() == Format::kLocal) {
        ASSERT_TRUE(same_trs(local[j], want.local[j])) << j;
      }
      const Mat34 expect = codec::mul(codec::to_mat34(want.model[j]), info->inverse_bind[j]);
      ASSERT_TRUE(same_mat(skin[j], expect)) << "tick " << tick << " joint " << j;
    }
    // Against the server's exact pose: MATRIX is exact, the others within the codec's budget
    // (ACL's metric, 3 cm virtual vertices; max 1 mm).
    for (std::size_t j = 0; j < n; ++j) {
      if (GetParam() == Format::kMatrix) {
        EXPECT_TRUE(same_mat(skin[j], server.skinning()[j])) << j;
      } else {
        EXPECT_LT(codec::vertex_error_mm(server.model()[j], codec::to_mat34(model[j]), 3.0f, rig.metres_per_unit), 1.0) << j;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(All, UnitStreamFormats, ::testing::Values(Format::kModel, Format::kLocal, Format::kMatrix),
                         [](const auto& p) { return std::string(codec::format_name(p.param)); });

TEST(UnitStream, BadBuffersAreRejectedBeforeTheDecoderStateChanges) {
  const codec::CodecRig rig = fox_like_rig();
  const auto layout = layout_of(rig, Format::kModel);
  ServerUnit server(rig, layout, 3);
  UnitStream stream(layout, nullptr, {});
  const std::size_t n = rig.joint_count();
  std::vector<Trs> short_model(n - 1), model(n), local(n);
  std::vector<Mat34> skin(n);
  ASSERT_TRUE(server.step(1, 0.033f));
  EXPECT_FALSE(stream.decode(1, server.packet(), PoseOut{short_model, {}, {}}).ok());
  EXPECT_FALSE(stream.decode(1, server.packet(), PoseOut{model, local, {}}).ok()) << "MODEL has no local TRS";
  EXPECT_FALSE(stream.decode(1, server.packet(), PoseOut{{}, {}, skin}).ok()) << "no rig: no inverse binds";
  EXPECT_FALSE(stream.has_frame());
  EXPECT_FALSE(stream.latest(PoseOut{model, {}, {}}).ok()) << "nothing decoded yet";
  // The same packet still decodes: the failures consumed nothing.
  ASSERT_TRUE(stream.decode(1, server.packet(), PoseOut{model, {}, {}}).ok());
  EXPECT_TRUE(stream.has_frame());
  EXPECT_FALSE(stream.sample_skinning(0.0, skin)) << "no inverse binds";
  stream.set_rig(rig_info_of(rig));
  EXPECT_TRUE(stream.sample_skinning(0.0, skin));
}

TEST(UnitStream, CorruptOrRepeatedPacketsFailAndChangeNothing) {
  const codec::CodecRig rig = fox_like_rig();
  const auto layout = layout_of(rig, Format::kLocal);
  ServerUnit server(rig, layout, 5);
  UnitStream stream(layout, rig_info_of(rig), {});
  const std::size_t n = rig.joint_count();
  std::vector<Trs> before(n), after(n);
  for (std::uint64_t t = 1; t <= 3; ++t) {
    ASSERT_TRUE(server.step(t, 0.033f));
    ASSERT_TRUE(stream.decode(t, server.packet()).ok());
  }
  ASSERT_TRUE(stream.latest(PoseOut{before, {}, {}}).ok());
  const std::vector<std::uint8_t> third = server.packet();
  EXPECT_FALSE(stream.decode(3, third).ok()) << "a repeated tick";
  EXPECT_FALSE(stream.decode(2, third).ok()) << "an older tick";
  ASSERT_TRUE(server.step(4, 0.033f));
  std::vector<std::uint8_t> truncated = server.packet();
  truncated.resize(truncated.size() / 2);
  EXPECT_FALSE(stream.decode(4, truncated).ok());
  ASSERT_TRUE(stream.latest(PoseOut{after, {}, {}}).ok());
  for (std::size_t j = 0; j < n; ++j) EXPECT_TRUE(same_trs(before[j], after[j])) << j;
  EXPECT_EQ(stream.latest_tick(), 3u);
  EXPECT_TRUE(stream.decode(4, server.packet()).ok()) << "the intact packet still follows";
}

TEST(UnitStream, LocalRebuildsModelSpaceParentsFirst) {
  const codec::CodecRig rig = fox_like_rig();
  const auto layout = layout_of(rig, Format::kLocal);
  ServerUnit server(rig, layout, 11);
  UnitStream stream(layout, rig_info_of(rig), {});
  const std::size_t n = rig.joint_count();
  std::vector<Trs> model(n), local(n);
  double worst_mm = 0;
  for (std::uint64_t tick = 1; tick <= 90; ++tick) {
    ASSERT_TRUE(server.step(tick, 1.0f / 30));
    ASSERT_TRUE(stream.decode(tick, server.packet(), PoseOut{model, local, {}}).ok());
    for (std::size_t j = 0; j < n; ++j) {
      const std::uint32_t p = rig.parents[j];
      const Trs want = p == codec::kNoParent ? local[j] : codec::compose(model[p], local[j]);
      ASSERT_TRUE(same_trs(model[j], want)) << "tick " << tick << " joint " << j;
      worst_mm = std::max(worst_mm, codec::vertex_error_mm(server.model()[j], codec::to_mat34(model[j]), 3.0f, rig.metres_per_unit));
    }
  }
  // The rebuilt model space is within the codec's budget of the server's exact pose (ACL's
  // metric, 3 cm virtual vertices; the budget's max is 1 mm).
  EXPECT_LT(worst_mm, 1.0);
  EXPECT_GT(worst_mm, 0.0) << "a lossless result would mean the test compares the wrong thing";
}

}  // namespace
}  // namespace posecast::client
