// PoseStore: frames as the Stream service sends them — units start at key packets, leave with
// removed_unit_ids, fail alone; frame ticks must increase; layouts switch at key packets; roots
// interpolate; the palette for the instanced shader.
#include <gtest/gtest.h>

#include <cstring>

#include "posecast/client/pose_store.h"
#include "sdk_test_support.h"

namespace posecast::client {
namespace {

using testing::fox_like_rig;
using testing::layout_of;
using testing::rig_info_of;
using testing::ServerUnit;

constexpr std::uint32_t kRig = 4;

codec::InterpolationOptions interp() {
  codec::InterpolationOptions o;
  o.tick_seconds = 0.1;
  o.delay_s = 0.2;
  o.max_extrapolation_s = 0.05;
  return o;
}

// A server-side view of a few units streamed in one format.
class StoreTest : public ::testing::Test {
 protected:
  void start(Format format, std::size_t units) {
    layout_ = layout_of(rig_, format);
    ASSERT_TRUE(layout_);
    for (std::size_t i = 0; i < units; ++i) server_.push_back(std::make_unique<ServerUnit>(rig_, layout_, 100 + i));
    ASSERT_TRUE(store_.set_layout(kRig, codec::serialize_layout(*layout_)).ok());
    ASSERT_TRUE(store_.set_rig(kRig, rig_info_of(rig_)).ok());
  }
  // Steps every listed unit (ids are 10 + index) and applies their packets as one frame.
  FrameResult frame(std::uint64_t tick, std::vector<std::size_t> which = {}, std::vector<UnitId> removed = {},
                    const float* root = nullptr) {
    if (which.empty())
      for (std::size_t i = 0; i < server_.size(); ++i) which.push_back(i);
    std::vector<PacketView> views;
    for (std::size_t i : which) {
      EXPECT_TRUE(server_[i]->step(tick, 0.1f));
      PacketView v;
      v.unit = static_cast<UnitId>(10 + i);
      v.rig = kRig;
      v.packet = server_[i]->packet();
      v.key = server_[i]->key();
      if (root) v.root = std::span<const float>(root, 12);
      views.push_back(v);
    }
    return store_.apply(FrameView{tick, views, removed});
  }
  std::vector<Mat34> skinning(UnitId unit, double time) {
    std::vector<Mat34> out(rig_.joint_count());
    EXPECT_TRUE(store_.sample_skinning(unit, time, out));
    return out;
  }

  codec::CodecRig rig_ = fox_like_rig();
  std::shared_ptr<const codec::StreamLayout> layout_;
  std::vector<std::unique_ptr<ServerUnit>> server_;
  PoseStore store_{interp()};
};

TEST_F(StoreTest, UnitsStartAtKeyPacketsAndLeaveWhenRemoved) {
  start(Format::kModel, 2);
  FrameResult r = frame(1);
  EXPECT_EQ(r.decoded, 2u);
  EXPECT_EQ(r.failed, 0u) << r.first_error;
  std::vector<UnitId> ids;
  store_.units(ids);
  EXPECT_EQ(ids, (std::vector<UnitId>{10, 11}));
  EXPECT_EQ(store_.joint_count(10), rig_.joint_count());
  EXPECT_EQ(store_.latest_tick(), 1u);
  EXPECT_DOUBLE_EQ(store_.latest_time(), 0.1);
  r = frame(2, {0}, {11});
  EXPECT_EQ(r.decoded, 1u);
  store_.units(ids);
  EXPECT_EQ(ids, (std::vector<UnitId>{10}));
  EXPECT_FALSE(store_.contains(11));
  std::vector<Mat34> out(rig_.joint_count());
  EXPECT_FALSE(store_.sample_skinning(11, 0.2, out));
}

TEST_F(StoreTest, AFullKeyFrameDropsTheUnitsItDoesNotList) {
  start(Format::kModel, 3);
  ASSERT_EQ(frame(1).failed, 0u);
  // The same layout sent again (the server does after a settings change): streams continue.
  ASSERT_TRUE(store_.set_layout(kRig, codec::serialize_layout(*layout_)).ok());
  ASSERT_EQ(frame(2).failed, 0u) << "deltas still decode";
  server_[0]->encoder().force_key();
  server_[2]->encoder().force_key();
  std::vector<PacketView> views;
  for (std::size_t i : {0u, 2u}) {
    ASSERT_TRUE(server_[i]->step(3, 0.1f));
    ASSERT_TRUE(server_[i]->key());
    views.push_back(PacketView{static_cast<UnitId>(10 + i), kRig, server_[i]->packet(), true, {}});
  }
  FrameView full{3, views, {}};
  full.full_key = true;
  const FrameResult r = store_.apply(full);
  EXPECT_EQ(r.decoded, 2u);
  EXPECT_EQ(r.failed, 0u) << r.first_error;
  std::vector<UnitId> ids;
  store_.units(ids);
  EXPECT_EQ(ids, (std::vector<UnitId>{10, 12}));
  // A key packet keeps the unit's interpolation history: tick 2 is still there to blend from.
  std::vector<Trs> at2(rig_.joint_count()), at3(rig_.joint_count());
  ASSERT_TRUE(store_.sample_model(10, 0.2, at2));
  ASSERT_TRUE(store_.sample_model(10, 0.3, at3));
  EXPECT_NE(std::memcmp(at2.data(), at3.data(), at2.size() * sizeof(Trs)), 0);
}

TEST_F(StoreTest, ADeltaWithoutAKeyFailsForThatUnitOnly) {
  start(Format::kLocal, 2);
  ASSERT_EQ(frame(1).failed, 0u);
  ASSERT_EQ(frame(2).failed, 0u);
  store_.apply(FrameView{3, {}, std::vector<UnitId>{11}});  // unit 11 leaves; its server encoder keeps going
  const FrameResult r = frame(4);
  EXPECT_EQ(r.decoded, 1u);
  EXPECT_EQ(r.failed, 1u);
  EXPECT_NE(r.first_error.find("unit 11"), std::string::npos) << r.first_error;
  EXPECT_NE(r.first_error.find("key"), std::string::npos) << r.first_error;
  EXPECT_TRUE(store_.contains(10));
  EXPECT_FALSE(store_.contains(11));
  // The server re-keys a unit that re-enters the interest set: it comes back.
  server_[1]->encoder().force_key();
  EXPECT_EQ(frame(5).failed, 0u);
  EXPECT_TRUE(store_.contains(11));
}

TEST_F(StoreTest, ACorruptPacketDropsItsUnitAndTheOthersDecode) {
  start(Format::kModel, 2);
  ASSERT_EQ(frame(1).failed, 0u);
  ASSERT_TRUE(server_[0]->step(2, 0.1f) && server_[1]->step(2, 0.1f));
  std::vector<std::uint8_t> bad = server_[0]->packet();
  bad.push_back(0xFF);  // trailing garbage
  const PacketView views[] = {{10, kRig, bad, false, {}}, {11, kRig, server_[1]->packet(), false, {}}};
  const FrameResult r = store_.apply(FrameView{2, views, {}});
  EXPECT_EQ(r.decoded, 1u);
  EXPECT_EQ(r.failed, 1u);
  EXPECT_NE(r.first_error.find("unit 10"), std::string::npos) << r.first_error;
  EXPECT_FALSE(store_.contains(10));
  EXPECT_TRUE(store_.contains(11));
}

TEST_F(StoreTest, FramesWithARepeatedOrOlderTickAreRejectedWhole) {
  start(Format::kMatrix, 1);
  ASSERT_EQ(frame(5).failed, 0u);
  const std::vector<Mat34> before = skinning(10, 0.5);
  ASSERT_TRUE(server_[0]->step(6, 0.1f));
  const std::vector<std::uint8_t> packet = server_[0]->packet();
  for (std::uint64_t tick : {5u, 4u}) {
    const PacketView v{10, kRig, packet, true, {}};
    const FrameResult r = store_.apply(FrameView{tick, std::span<const PacketView>(&v, 1), {}});
    EXPECT_EQ(r.decoded, 0u);
    EXPECT_EQ(r.failed, 1u);
    EXPECT_NE(r.first_error.find("not after"), std::string::npos) << r.first_error;
  }
  EXPECT_EQ(store_.latest_tick(), 5u);
  const std::vector<Mat34> after = skinning(10, 0.5);
  EXPECT_EQ(std::memcmp(before.data(), after.data(), before.size() * sizeof(Mat34)), 0);
}

TEST_F(StoreTest, ANewLayoutTakesEffectAtTheUnitsNextKeyPacket) {
  start(Format::kModel, 1);
  ASSERT_EQ(frame(1).failed, 0u);
  // The subscriber switched to MATRIX: the server sends the new layout, then key packets.
  const auto matrix = layout_of(rig_, Format::kMatrix);
  ASSERT_TRUE(store_.set_layout(kRig, codec::serialize_layout(*matrix)).ok());
  FrameResult r = frame(2);  // still a MODEL delta from the old encoder
  EXPECT_EQ(r.failed, 1u);
  server_[0] = std::make_unique<ServerUnit>(rig_, matrix, 100);
  r = frame(3);
  EXPECT_EQ(r.failed, 0u) << r.first_error;
  const std::vector<Mat34> got = skinning(10, 0.3);
  for (std::size_t j = 0; j < got.size(); ++j)
    EXPECT_EQ(std::memcmp(&got[j], &server_[0]->skinning()[j], sizeof(Mat34)), 0) << "MATRIX is exact; joint " << j;
  // Metadata of another joint count is refused.
  codec::CodecRig other = rig_;
  other.parents.pop_back();
  other.bind.pop_back();
  other.flags.pop_back();
  EXPECT_FALSE(store_.set_rig(kRig, rig_info_of(other)).ok());
  EXPECT_FALSE(store_.set_layout(kRig, std::vector<std::uint8_t>{1, 2, 3}).ok());
}

TEST_F(StoreTest, RootTransformsInterpolateAndPersistWhenNotResent) {
  start(Format::kModel, 1);
  float root[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  ASSERT_EQ(frame(1, {}, {}, root).failed, 0u);
  root[3] = 10;  // moved 10 units along x
  ASSERT_EQ(frame(2, {}, {}, root).failed, 0u);
  ASSERT_EQ(frame(3).failed, 0u);  // not resent: unchanged
  Mat34 m;
  ASSERT_TRUE(store_.sample_root(10, 0.15, m));
  EXPECT_NEAR(m.m[3], 5.0f, 1e-5);
  ASSERT_TRUE(store_.sample_root(10, 0.25, m));
  EXPECT_NEAR(m.m[3], 10.0f, 1e-5);
  ASSERT_TRUE(store_.sample_root(10, 0.0, m));
  EXPECT_NEAR(m.m[3], 0.0f, 1e-6) << "before the oldest frame: the oldest";
  EXPECT_FALSE(store_.sample_root(99, 0.2, m));
  float bad[12] = {1, 0, 0, std::numeric_limits<float>::quiet_NaN(), 0, 1, 0, 0, 0, 0, 1, 0};
  EXPECT_EQ(frame(4, {}, {}, bad).failed, 1u) << "a non-finite root is refused";
}

TEST_F(StoreTest, PaletteHoldsUnitsBackToBackWithTheirInstances) {
  start(Format::kLocal, 2);
  float root[12] = {1, 0, 0, 5, 0, 1, 0, 6, 0, 0, 1, 7};
  ASSERT_EQ(frame(1, {}, {}, root).failed, 0u);
  ASSERT_EQ(frame(2, {}, {}, root).failed, 0u);
  const std::size_t n = rig_.joint_count();
  std::vector<Mat34> palette(2 * n + 3);
  std::vector<SkinInstance> inst(2);
  const UnitId order[] = {11, 10};
  std::size_t used = 0;
  ASSERT_TRUE(store_.sample_palette(0.15, order, palette, inst, &used).ok());
  EXPECT_EQ(used, 2 * n);
  EXPECT_EQ(inst[0].palette_offset, 0u);
  EXPECT_EQ(inst[1].palette_offset, n);
  EXPECT_EQ(inst[1].joint_count, n);
  EXPECT_FLOAT_EQ(inst[0].root[3], 5.0f);
  EXPECT_FLOAT_EQ(inst[0].root[11], 7.0f);
  const std::vector<Mat34> a = skinning(11, 0.15), b = skinning(10, 0.15);
  EXPECT_EQ(std::memcmp(palette.data(), a.data(), n * sizeof(Mat34)), 0);
  EXPECT_EQ(std::memcmp(palette.data() + n, b.data(), n * sizeof(Mat34)), 0);

  // Too small a palette or an unknown unit: an error, and nothing written.
  std::vector<Mat34> small(2 * n - 1);
  for (Mat34& m : small) m.m[0] = 42;
  EXPECT_FALSE(store_.sample_palette(0.15, order, small, inst).ok());
  for (const Mat34& m : small) ASSERT_EQ(m.m[0], 42.0f);
  const UnitId unknown[] = {10, 77};
  EXPECT_FALSE(store_.sample_palette(0.15, unknown, palette, inst).ok());
}

}  // namespace
}  // namespace posecast::client
