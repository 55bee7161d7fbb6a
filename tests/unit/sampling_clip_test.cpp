// Clip sampling: K2 segment lookup, K3 steps, K4 Hermite polynomial, K7 normalization, slerp.
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "core/runtime/cpu/sampling.h"
#include "core/runtime/math/pose_math.h"
#include "pose_test_util.h"

namespace posecast {
namespace {

using namespace test;

// A one-joint rig whose one clip, of `duration` seconds, animates that joint by `tr`.
BakedRig one_track_rig(JointTrack tr, float duration) {
  Rig rig = chain_rig(1);
  Clip c;
  c.name = "c";
  c.duration = duration;
  tr.joint_name = "j0";
  c.tracks.push_back(std::move(tr));
  rig.clips = {c};
  return bake_or_fail(rig);
}

// One joint whose translation x is the channel under test.
BakedRig one_channel_rig(Channel ch) {
  JointTrack tr;
  tr.translation = std::move(ch);
  return one_track_rig(std::move(tr), 4.0f);
}

float sample_x(const BakedRig& b, float t) {
  baked::PoseTransform p[1];
  cpu::sample_clip(b, 0, t, p);
  return p[0].t[0];
}

glm::vec4 vx(float x) { return {x, 0, 0, 0}; }

TEST(Sampling, K2_BeforeFirstAndAfterLastClamp) {
  const BakedRig b = one_channel_rig(channel(Interpolation::kLinear, {key(1, vx(10)), key(2, vx(20)), key(4, vx(40))}));
  EXPECT_EQ(sample_x(b, -5.0f), 10.0f);
  EXPECT_EQ(sample_x(b, 0.5f), 10.0f);
  EXPECT_EQ(sample_x(b, 1.0f), 10.0f);
  EXPECT_FLOAT_EQ(sample_x(b, 1.5f), 15.0f);
  EXPECT_FLOAT_EQ(sample_x(b, 3.0f), 30.0f);
  EXPECT_EQ(sample_x(b, 4.0f), 40.0f);
  EXPECT_EQ(sample_x(b, 100.0f), 40.0f);
}

TEST(Sampling, K2_JumpTakesLaterKeyAtAndAfter) {
  const BakedRig b =
      one_channel_rig(channel(Interpolation::kLinear, {key(0, vx(0)), key(1, vx(1)), key(1, vx(5)), key(2, vx(6))}));
  EXPECT_NEAR(sample_x(b, 0.999f), 0.999f, 1e-5f);  // left limit from the earlier key
  EXPECT_EQ(sample_x(b, 1.0f), 5.0f);
  EXPECT_FLOAT_EQ(sample_x(b, 1.5f), 5.5f);
}

TEST(Sampling, K3_InfiniteSlopeIsStepped) {
  const float inf = INFINITY;
  const BakedRig b = one_channel_rig(channel(
      Interpolation::kHermite, {key(0, vx(2), vx(0), vx(inf)), key(1, vx(7), vx(0), vx(0)), key(2, vx(3), vx(-inf), vx(0))}));
  EXPECT_EQ(sample_x(b, 0.0f), 2.0f);
  EXPECT_EQ(sample_x(b, 0.7f), 2.0f);
  EXPECT_EQ(sample_x(b, 1.0f), 7.0f);
  EXPECT_EQ(sample_x(b, 1.99f), 7.0f);
  EXPECT_EQ(sample_x(b, 2.0f), 3.0f);
}

TEST(Sampling, K3_StepInterpolation) {
  const BakedRig b = one_channel_rig(channel(Interpolation::kStep, {key(0, vx(2)), key(1, vx(7)), key(2, vx(3))}));
  EXPECT_EQ(sample_x(b, 0.5f), 2.0f);
  EXPECT_EQ(sample_x(b, 1.5f), 7.0f);
  EXPECT_EQ(sample_x(b, 2.5f), 3.0f);
}

TEST(Sampling, K4_HermiteMatchesPolynomial) {
  // Hand computation: Δ = 1, s = 0.3, m0 = 2, m1 = -1, a = 2+2-6-1 = -3, b = -3-4+9+1 = 3,
  // y = ((-3·0.3 + 3)·0.3 + 2)·0.3 + 1 = 1.789.
  const BakedRig b = one_channel_rig(channel(Interpolation::kHermite, {key(0.5f, vx(1), vx(0), vx(2)), key(1.5f, vx(3), vx(-1), vx(0))}));
  EXPECT_NEAR(sample_x(b, 0.8f), 1.789f, 1e-6f);
  EXPECT_EQ(sample_x(b, 0.5f), 1.0f);
  EXPECT_NEAR(sample_x(b, 1.5f), 3.0f, 1e-6f);
  // Δ = 2: slopes scale with Δ. s = 0.25, m0 = 2·2 = 4, m1 = 0, v0 = 0, v1 = 1:
  // a = 0+4-2+0 = 2, b = 0-8+3-0 = -5, y = ((2·.25 - 5)·.25 + 4)·.25 = 0.71875.
  const BakedRig b2 = one_channel_rig(channel(Interpolation::kHermite, {key(0, vx(0), vx(0), vx(2)), key(2, vx(1), vx(0), vx(0))}));
  EXPECT_FLOAT_EQ(sample_x(b2, 0.5f), 0.71875f);
}

TEST(Sampling, K7_RotationNormalizedAndIdentityWhenZero) {
  Rig rig = chain_rig(1);
  Clip c;
  c.name = "c";
  c.duration = 1.0f;
  JointTrack tr;
  tr.joint_name = "j0";
  // Component-wise Hermite between q and -q passes through zero at s = 0.5.
  tr.rotation = channel(Interpolation::kHermite, {key(0, glm::vec4(0, 0, 0, 1)), key(1, glm::vec4(0, 0, 0, -1))});
  c.tracks.push_back(tr);
  Clip c2 = c;
  c2.name = "c2";
  c2.tracks[0].rotation = channel(Interpolation::kHermite, {key(0, axis_angle({1, 0, 0}, 0.0f)), key(1, axis_angle({1, 0, 0}, 2.0f))});
  rig.clips = {c, c2};
  const BakedRig b = bake_or_fail(rig);
  baked::PoseTransform p[1];
  cpu::sample_clip(b, 0, 0.5f, p);
  EXPECT_EQ(p[0].r[0], 0.0f);
  EXPECT_EQ(p[0].r[3], 1.0f);
  for (float t : {0.1f, 0.3f, 0.5f, 0.77f}) {
    cpu::sample_clip(b, 1, t, p);
    const float n = std::sqrt(p[0].r[0] * p[0].r[0] + p[0].r[1] * p[0].r[1] + p[0].r[2] * p[0].r[2] + p[0].r[3] * p[0].r[3]);
    EXPECT_NEAR(n, 1.0f, 1e-6f);
    EXPECT_GT(p[0].r[0], 0.0f);
  }
}

void slerp_double(const double a[4], const double b[4], double s, double out[4]) {
  double d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
  double sign = 1;
  if (d < 0) {
    d = -d;
    sign = -1;
  }
  d = std::min(d, 1.0);
  const double th = std::acos(d);
  double c0 = 1 - s, c1 = s;
  if (th > 1e-9) {
    c0 = std::sin((1 - s) * th) / std::sin(th);
    c1 = std::sin(s * th) / std::sin(th);
  }
  for (int i = 0; i < 4; ++i) out[i] = c0 * a[i] + sign * c1 * b[i];
}

// Pair `it` of unit quaternions: random, every fourth nearly equal, every fourth nearly opposite
// (the slerp flips one: the shorter arc).
void random_unit_pair(std::mt19937& rng, int it, float a[4], float b[4]) {
  std::normal_distribution<float> n(0.0f, 1.0f);
  for (int i = 0; i < 4; ++i) {
    a[i] = n(rng);
    b[i] = n(rng);
  }
  if (it % 4 == 0)
    for (int i = 0; i < 4; ++i) b[i] = a[i] + 1e-3f * n(rng);
  if (it % 4 == 1)
    for (int i = 0; i < 4; ++i) b[i] = -a[i] + 1e-2f * n(rng);
  pmath::quat_normalize(a);
  pmath::quat_normalize(b);
}

// One joint whose rotation is a linear (slerp) channel from q0 at t = 0 to q1 at t = 1.
BakedRig one_slerp_rig(glm::vec4 q0, glm::vec4 q1) {
  JointTrack tr;
  tr.rotation = channel(Interpolation::kLinear, {key(0, q0), key(1, q1)});
  return one_track_rig(std::move(tr), 1.0f);
}

TEST(Sampling, SlerpPolynomialMatchesDoubleSlerp) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  double worst = 0;
  for (int it = 0; it < 200000; ++it) {
    float a[4], b[4];
    random_unit_pair(rng, it, a, b);
    const float s = it % 50 == 0 ? static_cast<float>(it % 3) * 0.5f : u(rng);
    float r[4];
    pmath::quat_slerp(a, b, s, r);
    pmath::quat_normalize(r);
    double da[4], db[4], dr[4];
    for (int i = 0; i < 4; ++i) {
      da[i] = a[i];
      db[i] = b[i];
    }
    slerp_double(da, db, s, dr);
    for (int i = 0; i < 4; ++i) worst = std::max(worst, std::fabs(dr[i] - r[i]));
  }
  EXPECT_LT(worst, 1e-6) << "max component error " << worst;
}

// Slerp channels are not normalized after evaluation (docs/pipeline.md; K7 is the rule for
// component-wise quaternion curves): their keys are baked normalized, and the slerp of two unit
// keys is unit within 3e-7 at any angle (normalizing in float itself leaves 1.7e-7 here), which
// the layer's Q3 normalization follows anyway. sample_clip returns the slerp's value as is.
TEST(Sampling, SlerpOfUnitKeysStaysUnitSoItIsNotNormalizedAgain) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  double worst = 0;
  for (int it = 0; it < 400000; ++it) {
    float a[4], b[4];
    random_unit_pair(rng, it, a, b);
    float r[4];
    pmath::quat_slerp(a, b, u(rng), r);
    double n2 = 0;
    for (float c : r) n2 += static_cast<double>(c) * c;
    worst = std::max(worst, std::fabs(std::sqrt(n2) - 1.0));
  }
  EXPECT_LT(worst, 3e-7) << "max | |slerp| - 1 | " << worst;

  const BakedRig b = one_slerp_rig(axis_angle({0, 0, 1}, 0.3f), axis_angle({1, 0, 0}, 2.0f));
  const baked::BakedChannel& ch = b.channels[b.clips[0].first_channel + baked::CHANNEL_SLOT_ROTATION];
  ASSERT_EQ(ch.mode, baked::CHANNEL_MODE_SLERP);
  const float* keys = b.coeffs.data() + ch.first_coeff;
  for (float t : {0.1f, 0.37f, 0.5f, 0.9f}) {
    baked::PoseTransform p[1];
    cpu::sample_clip(b, 0, t, p);
    float r[4];
    pmath::quat_slerp(keys, keys + 4, t, r);  // one segment over [0, 1]: s = t
    for (int i = 0; i < 4; ++i) EXPECT_EQ(p[0].r[i], r[i]) << "t " << t << ", component " << i;
  }
}

// The 16-factor series in float, as pmath::slerp_factor computed it for every angle before the
// shorter forms.
float slerp_factor_16(float u, float xm1) {
  float acc = 1.0f;
  for (int i = pmath::kSlerpTerms - 1; i >= 0; --i) acc = 1.0f + (pmath::kSlerp.u[i] * (u * u) - pmath::kSlerp.v[i]) * xm1 * acc;
  return u * acc;
}

TEST(Sampling, SlerpSeriesTakesFourEightOrSixteenFactorsByAngle) {
  EXPECT_EQ(pmath::slerp_term_count(0.0f), 4);
  EXPECT_EQ(pmath::slerp_term_count(pmath::kSlerpMinXm1For4Terms), 4);
  EXPECT_EQ(pmath::slerp_term_count(std::nextafter(pmath::kSlerpMinXm1For4Terms, -1.0f)), 8);
  EXPECT_EQ(pmath::slerp_term_count(pmath::kSlerpMinXm1For8Terms), 8);
  EXPECT_EQ(pmath::slerp_term_count(std::nextafter(pmath::kSlerpMinXm1For8Terms, -1.0f)), 16);
  EXPECT_EQ(pmath::slerp_term_count(-1.0f), 16);
  EXPECT_EQ(pmath::slerp_term_count(std::nanf("")), 16);
}

// The shorter forms cost no accuracy. Over each form's range of x - 1 (densest on both sides of
// the bounds) and every u in [0, 1], sin(u·θ)/sin θ stays as close to the double value as the
// full series does, give or take the 3e-8 that the dropped factors may add, and within 2 float
// ulps of the full series. (A 4-factor form down to x - 1 = -0.2 errs by 1.4e-6.)
TEST(Sampling, SlerpSeriesShortFormsAsAccurateAsTheFullSeries) {
  std::vector<float> xs;
  for (int i = 0; i <= 4000; ++i) xs.push_back(-static_cast<float>(i) / 4000.0f);
  for (float bound : {pmath::kSlerpMinXm1For4Terms, pmath::kSlerpMinXm1For8Terms}) {
    float x = bound;
    for (int i = 0; i < 64; ++i) x = std::nextafter(x, 0.0f);
    for (int i = 0; i < 128; ++i, x = std::nextafter(x, -1.0f)) xs.push_back(x);
  }
  double worst_short[3] = {}, worst_full[3] = {}, worst_vs_full = 0.0;  // by form: 4, 8, 16 factors
  for (float xm1 : xs) {
    const int form = pmath::slerp_term_count(xm1) == 4 ? 0 : pmath::slerp_term_count(xm1) == 8 ? 1 : 2;
    const double th = std::acos(1.0 + static_cast<double>(xm1));
    for (int k = 0; k <= 64; ++k) {
      const float u = static_cast<float>(k) / 64.0f;
      const double exact = th > 1e-12 ? std::sin(u * th) / std::sin(th) : u;
      const float f = pmath::slerp_factor(u, xm1), f16 = slerp_factor_16(u, xm1);
      worst_short[form] = std::max(worst_short[form], std::fabs(f - exact));
      worst_full[form] = std::max(worst_full[form], std::fabs(f16 - exact));
      worst_vs_full = std::max(worst_vs_full, static_cast<double>(std::fabs(f - f16)));
    }
  }
  for (int form = 0; form < 3; ++form)
    EXPECT_LE(worst_short[form], worst_full[form] + 3e-8)
        << "form " << form << ": " << worst_short[form] << " against the full series' " << worst_full[form];
  EXPECT_EQ(worst_short[2], worst_full[2]);  // the 16-factor form is the full series
  EXPECT_LT(worst_vs_full, 2.0 * std::numeric_limits<float>::epsilon()) << worst_vs_full;
}

TEST(Sampling, SlerpChannelForGltfLinearRotation) {
  const BakedRig b = one_slerp_rig(axis_angle({0, 0, 1}, 0.0f), axis_angle({0, 0, 1}, 2.5f));
  EXPECT_EQ(b.channels[b.clips[0].first_channel + baked::CHANNEL_SLOT_ROTATION].mode, baked::CHANNEL_MODE_SLERP);
  baked::PoseTransform p[1];
  for (float t : {0.0f, 0.25f, 0.5f, 0.9f, 1.0f}) {
    cpu::sample_clip(b, 0, t, p);
    const glm::vec4 e = axis_angle({0, 0, 1}, 2.5f * t);
    EXPECT_NEAR(p[0].r[2], e.z, 1e-6f) << t;
    EXPECT_NEAR(p[0].r[3], e.w, 1e-6f) << t;
  }
}

TEST(Sampling, K2_BucketLookupEqualsBinarySearch) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> gap(0.0f, 0.2f);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<Key> keys;
    float t = gap(rng) * 10.0f - 1.0f;
    const int count = 2 + trial * 7;
    for (int k = 0; k < count; ++k) {
      keys.push_back(key(t, vx(static_cast<float>(k))));
      // irregular gaps, some clustered, some jumps (equal times)
      const float g = (k % 5 == 3) ? 0.0f : (k % 7 == 0 ? gap(rng) * 20.0f : gap(rng) * gap(rng));
      t += g;
    }
    const BakedRig b = one_channel_rig(channel(Interpolation::kLinear, keys));
    const baked::BakedChannel& ch = b.channels[b.clips[0].first_channel];
    const baked::BakedTimeGroup& g = b.time_groups[ch.time_group];
    const float* times = b.key_times.data() + g.first_time;
    std::uniform_real_distribution<float> probe(keys.front().time - 1.0f, keys.back().time + 1.0f);
    for (int i = 0; i < 3000; ++i) {
      const float x = i < count ? keys[static_cast<std::size_t>(i)].time : probe(rng);
      const cpu::SegmentRef seg = cpu::locate_segment(b, g, x);
      const auto it = std::upper_bound(times, times + g.key_count, x);
      const std::uint32_t expect = it == times ? 0u : static_cast<std::uint32_t>(it - times - 1);
      ASSERT_EQ(seg.key, expect) << "trial " << trial << " t " << x;
    }
  }
}

TEST(Sampling, FastPathIsBitIdenticalToSampleClip) {
  Rig rig = chain_rig(3);
  Clip c;
  c.name = "c";
  c.duration = 2.0f;
  for (int j = 0; j < 3; ++j) {
    JointTrack tr;
    tr.joint_name = "j" + std::to_string(j);
    tr.rotation = channel(Interpolation::kHermite, {key(0, axis_angle({1, 0, 0}, 0.1f * static_cast<float>(j)), glm::vec4(0), glm::vec4(0.3f)),
                                                   key(0.7f, axis_angle({0, 1, 0}, 1.0f)), key(2, axis_angle({0, 0, 1}, 0.5f))});
    if (j == 1) tr.translation = channel(Interpolation::kHermite, {key(0, vx(1), vx(0), vx(1)), key(1.3f, vx(2))});
    c.tracks.push_back(tr);
  }
  rig.clips = {c};
  const BakedRig b = bake_or_fail(rig);
  EXPECT_EQ(b.clips[0].time_group_count, 2u);
  std::vector<cpu::SegmentRef> segs(b.clips[0].time_group_count);
  for (float t = -0.1f; t < 2.2f; t += 0.013f) {
    baked::PoseTransform p[3];
    cpu::sample_clip(b, 0, t, p);
    cpu::locate_clip_segments(b, b.clips[0], t, segs);
    for (std::uint32_t j = 0; j < 3; ++j) {
      float v[4];
      cpu::eval_channel(b, b.channels[b.clips[0].first_channel + j * 3 + 1], b.clips[0], segs.data(), v);
      for (int i = 0; i < 4; ++i) ASSERT_EQ(v[i], p[j].r[i]);
    }
  }
}

}  // namespace
}  // namespace posecast
