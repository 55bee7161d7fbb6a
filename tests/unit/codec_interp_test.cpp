// Client interpolation buffer (client-sdk/codec/interp.h): render time between frames, bounded
// extrapolation, clamping before the oldest frame, MATRIX lerp, skinning with inverse binds.
#include <gtest/gtest.h>

#include <cmath>

#include "posecast/codec/interp.h"

namespace posecast::codec {
namespace {

DecodedPose frame(std::uint64_t tick, float x, float angle) {
  DecodedPose p;
  p.tick = tick;
  Trs t = identity_trs();
  t.t[0] = x;
  t.r[2] = std::sin(angle / 2);
  t.r[3] = std::cos(angle / 2);
  p.model = {t, t};
  return p;
}

InterpolationOptions opts() {
  InterpolationOptions o;
  o.tick_seconds = 0.1;
  o.delay_s = 0.1;
  o.max_extrapolation_s = 0.05;
  o.capacity = 4;
  return o;
}

TEST(Interpolation, LerpsTranslationAndNlerpsRotationBetweenFrames) {
  InterpolationBuffer b(Format::kLocal, 2, opts());
  std::vector<Trs> out(2);
  EXPECT_FALSE(b.sample_model(0.0, out));
  b.push(frame(10, 0.0f, 0.0f));
  b.push(frame(11, 1.0f, 1.0f));
  EXPECT_DOUBLE_EQ(b.latest_time(), 1.1);
  EXPECT_NEAR(b.render_time(), 1.0, 1e-12);
  ASSERT_TRUE(b.sample_model(1.025, out));
  EXPECT_NEAR(out[0].t[0], 0.25f, 1e-5);
  // nlerp of identity and 1 rad about z at 1/4: the angle lies near (not exactly at) 0.25 rad.
  const float angle = 2 * std::atan2(out[0].r[2], out[0].r[3]);
  EXPECT_NEAR(angle, 0.25f, 0.01f);
  EXPECT_NEAR(out[1].r[0] * out[1].r[0] + out[1].r[1] * out[1].r[1] + out[1].r[2] * out[1].r[2] + out[1].r[3] * out[1].r[3], 1.0f, 1e-6);
}

TEST(Interpolation, TakesTheShortArcWhenSignsDiffer) {
  InterpolationBuffer b(Format::kModel, 2, opts());
  DecodedPose a = frame(1, 0, 0.2f), c = frame(2, 0, 0.4f);
  for (float& v : c.model[0].r) v = -v;  // the same rotation, other sign
  b.push(a);
  b.push(c);
  std::vector<Trs> out(2);
  ASSERT_TRUE(b.sample_model(0.15, out));
  EXPECT_NEAR(std::fabs(2 * std::atan2(out[0].r[2], out[0].r[3])), 0.3f, 0.01f);
}

TEST(Interpolation, ExtrapolatesAtMostTheBoundAndClampsBeforeTheOldest) {
  InterpolationBuffer b(Format::kLocal, 2, opts());
  std::vector<Trs> out(2);
  for (std::uint64_t t = 1; t <= 6; ++t) b.push(frame(t, static_cast<float>(t), 0));  // capacity 4: ticks 3..6 kept
  ASSERT_TRUE(b.sample_model(0.63, out));
  EXPECT_NEAR(out[0].t[0], 6.3f, 1e-4);  // 30 ms past the newest frame
  ASSERT_TRUE(b.sample_model(5.0, out));
  EXPECT_NEAR(out[0].t[0], 6.5f, 1e-4);  // extrapolation stops at 50 ms
  ASSERT_TRUE(b.sample_model(0.0, out));
  EXPECT_NEAR(out[0].t[0], 3.0f, 1e-6);  // the oldest kept frame
  ASSERT_TRUE(b.sample_model(0.45, out));
  EXPECT_NEAR(out[0].t[0], 4.5f, 1e-5);
  b.push(frame(5, 100, 0));  // older than the newest: ignored
  ASSERT_TRUE(b.sample_model(0.6, out));
  EXPECT_NEAR(out[0].t[0], 6.0f, 1e-5);
}

TEST(Interpolation, MatrixFramesLerpAndModelFramesSkinWithInverseBind) {
  InterpolationBuffer m(Format::kMatrix, 1, opts());
  DecodedPose a, c;
  a.tick = 1;
  c.tick = 2;
  a.skinning = {to_mat34(identity_trs())};
  Trs moved = identity_trs();
  moved.t[1] = 2;
  c.skinning = {to_mat34(moved)};
  m.push(a);
  m.push(c);
  std::vector<Mat34> out(1);
  ASSERT_TRUE(m.sample_matrices(0.15, {}, out));
  EXPECT_NEAR(out[0].m[7], 1.0f, 1e-6);
  std::vector<Trs> trs(1);
  EXPECT_FALSE(m.sample_model(0.15, trs)) << "MATRIX frames have no TRS";

  InterpolationBuffer l(Format::kLocal, 2, opts());
  l.push(frame(1, 1, 0));
  Trs bind = identity_trs();
  bind.t[0] = 1;
  const std::vector<Mat34> inverse_bind = {inverse(to_mat34(bind)), inverse(to_mat34(bind))};
  std::vector<Mat34> skin(2);
  ASSERT_TRUE(l.sample_matrices(0.1, inverse_bind, skin));
  for (int k = 0; k < 12; ++k) EXPECT_NEAR(skin[0].m[k], to_mat34(identity_trs()).m[k], 1e-6) << k;
}

TEST(ErrorMetric, VirtualVerticesSeeRotationAtTheirDistance) {
  Trs a = identity_trs(), b = identity_trs();
  b.r[2] = std::sin(0.001f / 2);
  b.r[3] = std::cos(0.001f / 2);
  // 1 mrad at 3 cm (rig in metres) moves a vertex by 0.03 mm; at 100 cm by 1 mm.
  EXPECT_NEAR(vertex_error_mm(to_mat34(a), to_mat34(b), 0.03f, 1.0f), 0.03, 1e-4);
  EXPECT_NEAR(vertex_error_mm(to_mat34(a), to_mat34(b), 100.0f, 0.01f), 1.0, 1e-3);
  b = identity_trs();
  b.t[2] = 0.5f;  // half a unit of a centimetre rig: 5 mm
  EXPECT_NEAR(vertex_error_mm(to_mat34(a), to_mat34(b), 3.0f, 0.01f), 5.0, 1e-6);
}

TEST(PoseMath, DecomposeInvertsToMat34AndComposeMatchesMatrixProduct) {
  Trs p{{1, 2, 3}, {0.1f, 0.7f, -0.2f, 0.6782330f}, {1, 1, 1}};
  Trs c{{-4, 0.5f, 2}, {-0.3f, 0.1f, 0.4f, 0.8602325f}, {1, 1, 1}};
  const Trs d = decompose(to_mat34(p));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(d.t[i], p.t[i], 1e-6);
  const float dot = d.r[0] * p.r[0] + d.r[1] * p.r[1] + d.r[2] * p.r[2] + d.r[3] * p.r[3];
  EXPECT_NEAR(std::fabs(dot), 1.0f, 1e-5);
  const Mat34 want = mul(to_mat34(p), to_mat34(c));
  const Mat34 got = to_mat34(compose(p, c));
  for (int k = 0; k < 12; ++k) EXPECT_NEAR(got.m[k], want.m[k], 1e-5) << k;
  const Mat34 id = mul(to_mat34(p), inverse(to_mat34(p)));
  for (int k = 0; k < 12; ++k) EXPECT_NEAR(id.m[k], to_mat34(identity_trs()).m[k], 1e-5) << k;
}

}  // namespace
}  // namespace posecast::codec
