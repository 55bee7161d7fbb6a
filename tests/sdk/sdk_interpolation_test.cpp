// Interpolation as the SDK applies it to decoded streams: render time = latest server time -
// delay, lerp (MATRIX, translations) and nlerp (rotations) between the frames around it, bounded
// extrapolation past the newest, duplicate and out-of-order ticks ignored; and the ServerClock
// that makes render time advance between frames.
#include <gtest/gtest.h>

#include <cmath>

#include "posecast/client/server_clock.h"
#include "posecast/client/unit_stream.h"
#include "sdk_test_support.h"

namespace posecast::client {
namespace {

using testing::fox_like_rig;
using testing::layout_of;
using testing::rig_info_of;
using testing::ServerUnit;

codec::InterpolationOptions interp() {
  codec::InterpolationOptions o;
  o.tick_seconds = 1.0 / 30;
  o.delay_s = 0.1;
  o.max_extrapolation_s = 0.05;
  o.capacity = 8;
  return o;
}

// Streams `ticks` frames of one unit (every `step`-th tick, as a subscriber at a lower rate
// gets them) and keeps the exact skinning matrices of each.
struct Streamed {
  Streamed(Format format, std::uint64_t ticks, std::uint64_t step = 1)
      : rig(fox_like_rig()), layout(layout_of(rig, format)), stream(layout, rig_info_of(rig), interp()) {
    ServerUnit server(rig, layout, 21);
    for (std::uint64_t t = step; t <= ticks; t += step) {
      EXPECT_TRUE(server.step(t, static_cast<float>(step) / 30));
      EXPECT_TRUE(stream.decode(t, server.packet()).ok());
      exact.push_back(server.skinning());
      model.push_back(server.model());
    }
  }
  codec::CodecRig rig;
  std::shared_ptr<const codec::StreamLayout> layout;
  UnitStream stream;
  std::vector<std::vector<Mat34>> exact, model;  // per streamed frame
};

TEST(SdkInterpolation, RenderTimeIsTheNewestFrameMinusTheDelay) {
  Streamed s(Format::kMatrix, 12);
  EXPECT_NEAR(s.stream.latest_time(), 12.0 / 30, 1e-12);
  const double render = s.stream.latest_time() - interp().delay_s;  // = tick 9
  std::vector<Mat34> out(s.rig.joint_count());
  ASSERT_TRUE(s.stream.sample_skinning(render, out));
  for (std::size_t j = 0; j < out.size(); ++j)
    for (int k = 0; k < 12; ++k) ASSERT_NEAR(out[j].m[k], s.exact[8][j].m[k], 1e-5) << j;
}

TEST(SdkInterpolation, MatrixFramesLerpPerElementBetweenTheFramesAroundTheRenderTime) {
  Streamed s(Format::kMatrix, 12, 2);  // frames at ticks 2, 4, ..., 12 (a 15 Hz subscriber)
  std::vector<Mat34> out(s.rig.joint_count());
  const double t = 7.5 / 30;  // between ticks 6 and 8, a quarter of the way
  ASSERT_TRUE(s.stream.sample_skinning(t, out));
  const auto& a = s.exact[2];
  const auto& b = s.exact[3];
  for (std::size_t j = 0; j < out.size(); ++j)
    for (int k = 0; k < 12; ++k) ASSERT_NEAR(out[j].m[k], a[j].m[k] + (b[j].m[k] - a[j].m[k]) * 0.75f, 1e-4) << j;
}

TEST(SdkInterpolation, ModelFramesNlerpRotationsAndLerpTranslations) {
  Streamed s(Format::kModel, 6);
  const std::size_t n = s.rig.joint_count();
  std::vector<Trs> a(n), b(n), mid(n);
  ASSERT_TRUE(s.stream.sample_model(3.0 / 30, a));
  ASSERT_TRUE(s.stream.sample_model(4.0 / 30, b));
  ASSERT_TRUE(s.stream.sample_model(3.5 / 30, mid));
  for (std::size_t j = 0; j < n; ++j) {
    float len2 = 0, dot_a = 0, dot_b = 0;
    for (int i = 0; i < 4; ++i) {
      len2 += mid[j].r[i] * mid[j].r[i];
      dot_a += mid[j].r[i] * a[j].r[i];
      dot_b += mid[j].r[i] * b[j].r[i];
    }
    EXPECT_NEAR(len2, 1.0f, 1e-5) << "normalized; joint " << j;
    // The midpoint of an nlerp is equally far from both ends (and on the short arc).
    EXPECT_NEAR(std::fabs(dot_a), std::fabs(dot_b), 1e-5) << j;
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(mid[j].t[i], 0.5f * (a[j].t[i] + b[j].t[i]), 1e-4) << j;
  }
  // Interpolated, the stream stays within the budget of the exact poses at the frames and close
  // to the exact motion in between.
  std::vector<Trs> at(n);
  ASSERT_TRUE(s.stream.sample_model(5.0 / 30, at));
  for (std::size_t j = 0; j < n; ++j)
    EXPECT_LT(codec::vertex_error_mm(s.model[4][j], codec::to_mat34(at[j]), 3.0f, s.rig.metres_per_unit), 1.0) << j;
}

TEST(SdkInterpolation, ExtrapolationIsBoundedThenHolds) {
  Streamed s(Format::kMatrix, 10);
  const std::size_t n = s.rig.joint_count();
  std::vector<Mat34> bounded(n), far(n), newest(n);
  const double latest = s.stream.latest_time();
  ASSERT_TRUE(s.stream.sample_skinning(latest, newest));
  ASSERT_TRUE(s.stream.sample_skinning(latest + interp().max_extrapolation_s, bounded));
  ASSERT_TRUE(s.stream.sample_skinning(latest + 10.0, far));
  // Linear extrapolation from the last two frames (ticks 9, 10) by 0.05 s = 1.5 ticks.
  const auto& p = s.exact[8];
  const auto& q = s.exact[9];
  bool moved = false;
  for (std::size_t j = 0; j < n; ++j)
    for (int k = 0; k < 12; ++k) {
      ASSERT_NEAR(bounded[j].m[k], p[j].m[k] + (q[j].m[k] - p[j].m[k]) * 2.5f, 1e-4) << j;
      ASSERT_EQ(far[j].m[k], bounded[j].m[k]) << "held at the bound; joint " << j;
      moved = moved || std::fabs(bounded[j].m[k] - newest[j].m[k]) > 1e-4f;
    }
  EXPECT_TRUE(moved) << "extrapolation must move past the newest frame";
}

TEST(SdkInterpolation, DuplicateAndOutOfOrderTicksChangeNothing) {
  const codec::CodecRig rig = fox_like_rig();
  const auto layout = layout_of(rig, Format::kMatrix);
  UnitStream stream(layout, nullptr, interp());
  ServerUnit server(rig, layout, 2);
  std::vector<std::vector<std::uint8_t>> packets;
  for (std::uint64_t t = 1; t <= 3; ++t) {
    ASSERT_TRUE(server.step(t, 0.033f));
    packets.push_back(server.packet());
  }
  ASSERT_TRUE(stream.decode(1, packets[0]).ok());
  ASSERT_TRUE(stream.decode(3, packets[2]).ok());  // tick 2 lost or replaced on the server
  EXPECT_FALSE(stream.decode(2, packets[1]).ok()) << "late";
  EXPECT_FALSE(stream.decode(3, packets[2]).ok()) << "duplicate";
  EXPECT_EQ(stream.latest_tick(), 3u);
  std::vector<Mat34> out(rig.joint_count());
  ASSERT_TRUE(stream.sample_skinning(2.0 / 30, out));  // halfway between 1 and 3, no frame 2
  ASSERT_TRUE(server.step(4, 0.033f));
  codec::Decoder d(layout);
  codec::DecodedPose f1, f3;
  ASSERT_TRUE(d.decode(1, packets[0], f1).ok());
  ASSERT_TRUE(d.decode(3, packets[2], f3).ok());
  for (std::size_t j = 0; j < out.size(); ++j)
    for (int k = 0; k < 12; ++k)
      ASSERT_NEAR(out[j].m[k], 0.5f * (f1.skinning[j].m[k] + f3.skinning[j].m[k]), 1e-4) << j;
}

TEST(SdkInterpolation, ClearedFramesAreNotBlendedAcrossTheGap) {
  Streamed s(Format::kMatrix, 4);
  s.stream.clear_frames();
  EXPECT_FALSE(s.stream.has_frame());
  std::vector<Mat34> out(s.rig.joint_count());
  EXPECT_FALSE(s.stream.sample_skinning(0.1, out));
}

TEST(ServerClock, AdvancesBetweenFramesAndFollowsTheLeastDelayedFrame) {
  ServerClock c(0.0);
  EXPECT_FALSE(c.valid());
  EXPECT_EQ(c.now(5.0), 0.0);
  c.observe(10.0, 100.0);  // server 10 s arrives at local 100 s
  EXPECT_NEAR(c.now(100.05), 10.05, 1e-12);
  c.observe(10.1, 100.15);  // 50 ms late: the estimate keeps the better offset
  EXPECT_NEAR(c.now(100.2), 10.2, 1e-12);
  c.observe(10.3, 100.25);  // 50 ms earlier than predicted: the estimate moves up
  EXPECT_NEAR(c.now(100.25), 10.3, 1e-12);
}

TEST(ServerClock, IsMonotonicAndDecays) {
  ServerClock c(0.01);  // 10 ms per second
  c.observe(0.0, 0.0);
  const double a = c.now(10.0);
  EXPECT_NEAR(a, 10.0 - 0.1, 1e-9) << "no newer frame for 10 s: the offset relaxed by 0.1 s";
  EXPECT_GE(c.now(9.0), a) << "never goes back";
  c.observe(10.0, 10.0);
  EXPECT_NEAR(c.now(10.0), 10.0, 1e-9);
}

}  // namespace
}  // namespace posecast::client
