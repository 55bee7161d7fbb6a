// K5 weighted tangents: the exact segment (curve_segment.h) and its bake into K4 pieces
// (weighted_resample.h), sampled through the CPU reference as the runtime does.
#include <algorithm>
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "core/asset/curve_segment.h"
#include "core/bake/weighted_resample.h"
#include "core/import/unity/unity_import.h"
#include "core/runtime/cpu/sampling.h"
#include "pose_test_util.h"
#include "test_paths.h"

namespace posecast {
namespace {

using namespace test;

// The Bezier of K5 at parameter u, written out from the spec: (x(u), y(u)).
void bezier(const CurveSegment& g, double u, double& x, double& y) {
  const double m0 = g.out_slope0 * (g.t1 - g.t0), m1 = g.in_slope1 * (g.t1 - g.t0);
  x = 3 * (1 - u) * (1 - u) * u * g.w0 + 3 * (1 - u) * u * u * (1 - g.w1) + u * u * u;
  y = (1 - u) * (1 - u) * (1 - u) * g.v0 + 3 * (1 - u) * (1 - u) * u * (g.v0 + g.w0 * m0) +
      3 * (1 - u) * u * u * (g.v1 - g.w1 * m1) + u * u * u * g.v1;
}

TEST(CurveSegment, K5_ValueLiesOnTheBezierAndSlopeIsItsDerivative) {
  const CurveSegment g{0.5, 2.5, 1.0, -2.0, 3.0, -1.5, 0.1, 0.8};
  ASSERT_TRUE(is_weighted(g));
  for (double u = 0.05; u < 1.0; u += 0.1) {
    double x, y;
    bezier(g, u, x, y);
    EXPECT_NEAR(evaluate(g, g.t0 + x * 2.0).value, y, 1e-12) << "u " << u;
  }
  for (double t = 0.6; t < 2.45; t += 0.25) {
    const double h = 1e-6;
    const double fd = (evaluate(g, t + h).value - evaluate(g, t - h).value) / (2 * h);
    EXPECT_NEAR(evaluate(g, t).slope, fd, 1e-5 * std::max(1.0, std::abs(fd))) << "t " << t;
  }
  // The ends keep the authored slopes (x'(0) = 3 w0 > 0).
  EXPECT_NEAR(evaluate(g, g.t0).slope, 3.0, 1e-12);
  EXPECT_NEAR(evaluate(g, g.t1).slope, -1.5, 1e-12);
}

TEST(CurveSegment, K5_WeightsOfOneThirdAreK4AndStepsAreK3) {
  const CurveSegment k4{0.0, 1.0, 0.0, 1.0, 2.0, -1.0};
  const CurveSegment third{0.0, 1.0, 0.0, 1.0, 2.0, -1.0, 1.0f / 3.0f, 1.0f / 3.0f};  // a float 1/3 too
  EXPECT_FALSE(is_weighted(third));
  for (double t = 0.0; t <= 1.0; t += 0.125) {
    const double s = t;
    const double a = 0 + 2 - 2 + (-1), b = 0 - 4 + 3 + 1;  // K4's a and b for these keys
    EXPECT_DOUBLE_EQ(evaluate(k4, t).value, ((a * s + b) * s + 2.0) * s);
    EXPECT_DOUBLE_EQ(evaluate(third, t).value, evaluate(k4, t).value);
  }
  const CurveSegment stepped{0.0, 1.0, 4.0, 9.0, std::numeric_limits<double>::infinity(), 0.0, 0.9, 0.9};
  EXPECT_TRUE(is_stepped(stepped));
  EXPECT_EQ(evaluate(stepped, 0.99).value, 4.0);
}

TEST(CurveSegment, K5_ZeroWeightAtAnEndHasTheLimitSlope) {
  // w0 = 0: x'(0) = y'(0) = 0; the slope at t0 is the limit y''/x'' (L'Hopital), not 0.
  const CurveSegment g{0.0, 1.0, 0.0, 1.0, 5.0, 0.0, 0.0, 0.5};
  const double h = 1e-7;
  const double fd = (evaluate(g, h).value - evaluate(g, 0.0).value) / h;
  EXPECT_NEAR(evaluate(g, 0.0).slope, fd, 1e-3);
  EXPECT_TRUE(std::isfinite(evaluate(g, 0.0).slope));
  // Both weights 1: x stands still at u = 1/2 (s = 1/2) while y moves: a vertical tangent.
  const CurveSegment v{0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0};
  EXPECT_TRUE(std::isinf(evaluate(v, 0.5).slope));
}

// Exact value of component c of a channel at t (K2 lookup over the source keys, K3-K5).
double exact(const Channel& ch, int c, double t) {
  const std::vector<Key>& k = ch.keys;
  if (t <= k.front().time) return k.front().value[c];
  if (t >= k.back().time) return k.back().value[c];
  std::size_t i = 0;
  while (i + 1 < k.size() && k[i + 1].time <= t) ++i;
  const Key& a = k[i];
  const Key& b = k[i + 1];
  return evaluate({a.time, b.time, a.value[c], b.value[c], a.out_tangent[c], b.in_tangent[c],
                   (a.weighted_mode & 2) ? a.out_weight[c] : kDefaultTangentWeight,
                   (b.weighted_mode & 1) ? b.in_weight[c] : kDefaultTangentWeight},
                  t)
      .value;
}

// Translation: x weighted (w0 0.1, w1 0.9) on segment 1 -> 2 only, y K4 there, z stepped (K3).
Channel weighted_translation() {
  const float inf = std::numeric_limits<float>::infinity();
  Channel ch = channel(Interpolation::kHermite,
                       {key(0.0f, {0, 0, 2, 0}, {0, 0, 0, 0}, {1, 1, 0, 0}),
                        key(0.5f, {1, 2, 3, 0}, {1, 1, 0, 0}, {4, -2, inf, 0}),
                        key(1.25f, {-1, 0.5f, 7, 0}, {-3, 1, 0, 0}, {0, 0, 0, 0})});
  ch.keys[1].weighted_mode = 2;
  ch.keys[1].out_weight = {0.1f, 1.0f / 3.0f, 0.9f, 0.0f};  // z's weight faces a stepped segment
  ch.keys[2].weighted_mode = 1;
  ch.keys[2].in_weight = {0.9f, 1.0f / 3.0f, 0.2f, 0.0f};
  return ch;
}

TEST(WeightedResample, K5_PiecesStayWithinTheToleranceAndKeepTheRest) {
  const Channel ch = weighted_translation();
  ASSERT_TRUE(has_weighted_segments(ch, 3));
  const WeightedResampleResult r = resample_weighted(ch, 3);
  EXPECT_TRUE(r.unmet_segments.empty());
  EXPECT_LE(r.max_error, 1e-5);
  EXPECT_GT(r.added_keys, 0u);
  EXPECT_EQ(r.channel.keys.size(), ch.keys.size() + r.added_keys);
  // Keys 0 and 1 and the unweighted segment 0 -> 1 are untouched; the last key keeps its value.
  EXPECT_EQ(r.channel.keys[0].out_tangent, ch.keys[0].out_tangent);
  EXPECT_EQ(r.channel.keys[1].in_tangent, ch.keys[1].in_tangent);
  EXPECT_EQ(r.channel.keys[1].value, ch.keys[1].value);
  EXPECT_EQ(r.channel.keys.back().value, ch.keys.back().value);
  EXPECT_EQ(r.channel.keys.back().time, 1.25f);
  for (const Key& k : r.channel.keys) EXPECT_EQ(k.weighted_mode, 0);
  EXPECT_FALSE(has_weighted_segments(r.channel, 3));
}

TEST(ClipBaker, K5_WeightedSegmentsSampleOnTheirCurve) {
  Rig rig = chain_rig(2);
  Clip c;
  c.name = "lean";
  c.duration = 1.25f;
  JointTrack tr;
  tr.joint_name = "j1";
  tr.translation = weighted_translation();
  // Rotation: every component weighted, both ends (K7: component-wise, then normalized).
  tr.rotation = channel(Interpolation::kHermite,
                        {key(0.0f, axis_angle({0, 1, 0}, 0.0f), glm::vec4(0), {0.2f, 0.9f, 0.0f, -0.1f}),
                         key(1.25f, axis_angle({0, 1, 0}, 1.2f), {0.1f, 0.4f, -0.2f, -0.3f}, glm::vec4(0))});
  tr.rotation.keys[0].weighted_mode = 2;
  tr.rotation.keys[0].out_weight = {0.05f, 0.6f, 0.3f, 0.7f};
  tr.rotation.keys[1].weighted_mode = 1;
  tr.rotation.keys[1].in_weight = {0.5f, 0.15f, 0.95f, 0.25f};
  c.tracks.push_back(tr);
  Clip plain = c;  // the same keys without weights: K4 everywhere
  plain.name = "plain";
  for (Channel* p : {&plain.tracks[0].translation, &plain.tracks[0].rotation})
    for (Key& k : p->keys) k.weighted_mode = 0;
  rig.clips = {c, plain};
  Diagnostics diag;
  const BakedRig b = bake_or_fail(rig, &diag);
  EXPECT_EQ(diag.warning_count(), 0u) << diag.to_string();

  std::vector<baked::PoseTransform> pose(2), flat(2);
  double worst_t = 0.0, worst_r = 0.0;
  for (int i = 0; i <= 1000; ++i) {
    const float t = 1.25f * static_cast<float>(i) / 1000.0f;
    cpu::sample_clip(b, 0, t, pose);
    cpu::sample_clip(b, 1, t, flat);
    const baked::PoseTransform& p = pose[1];
    for (int k = 0; k < 3; ++k) worst_t = std::max(worst_t, std::abs(p.t[k] - exact(tr.translation, k, t)));
    if (t < 0.5f) {
      EXPECT_EQ(p.t[0], flat[1].t[0]) << t;  // before the weighted segment: bit-identical
    } else {
      if (t < 1.25f) {
        EXPECT_EQ(p.t[2], 3.0f) << t;  // K3: z holds key 1's value
      }
      EXPECT_NEAR(p.t[1], flat[1].t[1], 1e-6) << t;  // y is K4 in both
    }
    double q[4], n = 0;
    for (int k = 0; k < 4; ++k) {
      q[k] = exact(tr.rotation, k, t);
      n += q[k] * q[k];
    }
    for (int k = 0; k < 4; ++k) worst_r = std::max(worst_r, std::abs(p.r[k] - q[k] / std::sqrt(n)));
  }
  // 1e-5 relative to max(1, |v|) of each segment (|v| <= 7), plus fp32 evaluation.
  EXPECT_LT(worst_t, 7e-5 + 1e-5);
  EXPECT_LT(worst_r, 2e-5);
  // And the weights matter: the K4 bake of the same keys is far from the K5 curve.
  cpu::sample_clip(b, 1, 0.8f, flat);
  EXPECT_GT(std::abs(flat[1].t[0] - exact(tr.translation, 0, 0.8f)), 0.05);
}

TEST(ClipBaker, K5_UnityIdleClipBakesOnItsWeightedCurves) {
  // tests/data/unity/basic's Idle.anim: the Hips rotation's segment 0.5 -> 1.1 s has Out weights
  // (0.5, 0.75, 1/3, 0.2), and the Smile blend shape's 0 -> 1 s an In weight of 0.6.
  Clip clip;
  std::vector<std::string> paths;
  Diagnostics d;
  ASSERT_TRUE(import_unity_clip(data_path("unity/basic/Assets/Anim/Idle.anim"), {}, clip, paths, d)) << d.to_string();
  Rig rig = chain_rig(3);
  rig.skeleton.joint_names = {"Root", "Hips", "Spine"};
  clip.additive_reference_clip.reset();  // Lean is another file
  rig.clips = {clip};
  Diagnostics bd;
  const BakedRig b = bake_or_fail(rig, &bd);
  EXPECT_EQ(bd.warning_count(), 0u) << bd.to_string();
  const Channel& hips = clip.tracks[0].rotation;
  ASSERT_EQ(clip.tracks[0].joint_name, "Hips");
  ASSERT_EQ(hips.keys[1].weighted_mode, 3);
  const Channel& smile = clip.float_curves[0].curve;
  ASSERT_EQ(smile.keys[1].weighted_mode, 1);
  const auto slot = static_cast<std::size_t>(
      std::find(b.float_curve_names.begin(), b.float_curve_names.end(), clip.float_curves[0].name) - b.float_curve_names.begin());
  ASSERT_LT(slot, b.float_curve_names.size());
  std::vector<baked::PoseTransform> pose(3);
  std::vector<float> curves(b.float_curve_names.size());
  double worst_r = 0.0, worst_f = 0.0, k4_gap = 0.0;
  for (int i = 0; i <= 440; ++i) {
    const float t = 1.1f * static_cast<float>(i) / 440.0f;
    cpu::sample_clip(b, 0, t, pose);
    double q[4], n = 0;
    for (int k = 0; k < 4; ++k) {
      q[k] = exact(hips, k, t);
      n += q[k] * q[k];
    }
    for (int k = 0; k < 4; ++k) worst_r = std::max(worst_r, std::abs(pose[1].r[k] - q[k] / std::sqrt(n)));
    cpu::sample_float_curves(b, 0, t, curves);
    worst_f = std::max(worst_f, std::abs(curves[slot] - exact(smile, 0, t)));
    // What K4 would have given (the weights ignored): the curves differ visibly.
    Channel plain = smile;
    for (Key& k : plain.keys) k.weighted_mode = 0;
    k4_gap = std::max(k4_gap, std::abs(exact(plain, 0, t) - exact(smile, 0, t)));
  }
  EXPECT_LT(worst_r, 2e-5);
  EXPECT_LT(worst_f, 100 * 1e-5 + 1e-4);  // relative to the keys' 100
  EXPECT_GT(k4_gap, 1.0);
}

TEST(ClipBaker, K5_VerticalTangentBakesWithAWarningNamingTheKey) {
  Rig rig = chain_rig(2);
  Clip c;
  c.name = "snap";
  c.duration = 1.0f;
  JointTrack tr;
  tr.joint_name = "j1";
  tr.translation = channel(Interpolation::kHermite, {key(0.0f, glm::vec4(0)), key(1.0f, glm::vec4(1, 0, 0, 0))});
  tr.translation.keys[0].weighted_mode = 2;
  tr.translation.keys[0].out_weight = glm::vec4(1.0f);
  tr.translation.keys[1].weighted_mode = 1;
  tr.translation.keys[1].in_weight = glm::vec4(1.0f);
  c.tracks.push_back(tr);
  rig.clips = {c};
  Diagnostics diag;
  const BakedRig b = bake_or_fail(rig, &diag);
  ASSERT_EQ(diag.warning_count(), 1u) << diag.to_string();
  EXPECT_NE(diag.to_string().find("clip 'snap': joint 'j1' translation key 0: the K5 weighted segment to key 1 is "
                                  "resampled to within"),
            std::string::npos)
      << diag.to_string();
  // Away from the vertical tangent at t = 1/2 the curve is still followed.
  std::vector<baked::PoseTransform> pose(2);
  for (float t : {0.1f, 0.25f, 0.75f, 0.9f}) {
    cpu::sample_clip(b, 0, t, pose);
    EXPECT_NEAR(pose[1].t[0], exact(tr.translation, 0, t), 1e-3) << t;
  }
}

TEST(WeightedResample, K5_AVerticalTangentIsRefinedWhereItStandsUp) {
  Channel ch = channel(Interpolation::kHermite, {key(0.0f, glm::vec4(0)), key(1.0f, glm::vec4(1, 0, 0, 0))});
  ch.keys[0].weighted_mode = 2;
  ch.keys[0].out_weight = {1.0f, 1.0f / 3.0f, 1.0f / 3.0f, 0.0f};
  ch.keys[1].weighted_mode = 1;
  ch.keys[1].in_weight = {1.0f, 1.0f / 3.0f, 1.0f / 3.0f, 0.0f};
  const WeightedResampleResult r = resample_weighted(ch, 3);
  // x(u) stands still at s = 1/2 while y climbs: y ~ (t - 1/2)^(1/3) there, which no piece of
  // 1/1024 of the segment (max_depth) follows to 1e-5.
  EXPECT_EQ(r.unmet_segments, std::vector<std::size_t>{0});
  EXPECT_GT(r.max_error, 1e-5);
  EXPECT_LT(r.max_error, 0.05) << r.max_error;
  // The keys crowd around t = 1/2, more than half of them within 1/16 s of it, and none closer
  // than 1/1024 s to the next.
  std::size_t near = 0;
  for (std::size_t k = 0; k < r.channel.keys.size(); ++k) {
    const float t = r.channel.keys[k].time;
    near += std::abs(t - 0.5f) < 1.0f / 16.0f ? 1u : 0u;
    if (k > 0) {
      EXPECT_GE(t - r.channel.keys[k - 1].time, 1.0f / 1024.0f) << k;
    }
  }
  EXPECT_GT(near, r.channel.keys.size() / 2) << r.channel.keys.size();
  WeightedResampleOptions few;
  few.max_added_keys = 3;
  EXPECT_TRUE(resample_weighted(ch, 3, few).over_budget);
}

TEST(ClipBaker, K5_ACurveBeyondTheFloatRangeIsAnError) {
  // A finite float slope of 3e38 over a 10 s segment puts the Bezier's control point at 1.5e39.
  Rig rig = chain_rig(2);
  Clip c;
  c.name = "steep";
  c.duration = 10.0f;
  JointTrack tr;
  tr.joint_name = "j1";
  tr.translation = channel(Interpolation::kHermite,
                           {key(0.0f, glm::vec4(0), glm::vec4(0), glm::vec4(3e38f, 0, 0, 0)), key(10.0f, glm::vec4(0))});
  tr.translation.keys[0].weighted_mode = 2;
  tr.translation.keys[0].out_weight = glm::vec4(0.5f);
  c.tracks.push_back(tr);
  rig.clips = {c};
  BakedRig out;
  Diagnostics d;
  EXPECT_FALSE(bake_skeleton_and_clips(rig, out, d));
  EXPECT_NE(d.to_string().find("clip 'steep': joint 'j1' translation: a K5 weighted segment's curve leaves the float range"),
            std::string::npos)
      << d.to_string();
  EXPECT_TRUE(out.clips.empty());
}

TEST(ClipBaker, K5_ResamplingHasAKeyBudgetPerClip) {
  // 100 joints x 60 segments with a vertical tangent each, ~50 keys apiece: over the 2^18 budget.
  Rig rig = chain_rig(100);
  Clip c;
  c.name = "hostile";
  c.duration = 60.0f;
  for (int j = 0; j < 100; ++j) {
    JointTrack tr;
    tr.joint_name = "j" + std::to_string(j);
    tr.translation.interpolation = Interpolation::kHermite;
    for (int k = 0; k <= 60; ++k) {
      Key key_k = key(static_cast<float>(k), glm::vec4(static_cast<float>(k % 2), 0, 0, 0));
      key_k.weighted_mode = 3;
      key_k.in_weight = key_k.out_weight = {1.0f, 1.0f / 3.0f, 1.0f / 3.0f, 0.0f};
      tr.translation.keys.push_back(key_k);
    }
    c.tracks.push_back(tr);
  }
  rig.clips = {c};
  BakedRig out;
  Diagnostics d;
  EXPECT_FALSE(bake_skeleton_and_clips(rig, out, d));
  EXPECT_NE(d.to_string().find("translation: resampling the K5 weighted segments needs more than 262144 keys in this "
                               "clip"),
            std::string::npos)
      << d.to_string().substr(0, 2000);
  EXPECT_TRUE(out.clips.empty());
  // One joint's worth is well within it, with one warning for its channel.
  c.tracks.resize(1);
  rig.clips = {c};
  Diagnostics one;
  bake_or_fail(rig, &one);
  EXPECT_EQ(one.warning_count(), 1u);
  EXPECT_NE(one.to_string().find("joint 'j0' translation key 0: the K5 weighted segment to key 1 (and 59 more in this "
                                 "channel) is resampled to within"),
            std::string::npos)
      << one.to_string();
}

}  // namespace
}  // namespace posecast
