// Unity clip curves: Euler -> quaternion (K8) resampled within a bound, stepped (K3) and
// weighted (K5) keys, and the real Camera.anim sampled end to end.
#include <gtest/gtest.h>

#include <cmath>

#include "core/import/unity/unity_clip.h"
#include "core/import/unity/unity_import.h"
#include "test_paths.h"

namespace posecast {
namespace {

using unity::EulerKey;

// Reference sampler of a Clip channel per K2-K4 and K7 (what the runtime is specified to do),
// in double precision.
std::array<double, 4> sample(const Channel& ch, double t, int n) {
  std::array<double, 4> r{};
  const auto& k = ch.keys;
  auto value = [&](const Key& key) {
    for (int c = 0; c < n; ++c) r[static_cast<std::size_t>(c)] = key.value[c];
  };
  if (t < k.front().time) value(k.front());
  else if (t >= k.back().time) value(k.back());
  else {
    std::size_t i = 0;
    while (i + 1 < k.size() && k[i + 1].time <= t) ++i;
    const Key& a = k[i];
    const Key& b = k[i + 1];
    const double dt = double(b.time) - double(a.time);
    const double s = (t - a.time) / dt;
    for (int c = 0; c < n; ++c) {
      const auto ci = static_cast<std::size_t>(c);
      if (std::isinf(a.out_tangent[c]) || std::isinf(b.in_tangent[c])) {
        r[ci] = a.value[c];
        continue;
      }
      const double v0 = a.value[c], v1 = b.value[c], m0 = a.out_tangent[c] * dt, m1 = b.in_tangent[c] * dt;
      const double ca = 2 * v0 + m0 - 2 * v1 + m1, cb = -3 * v0 - 2 * m0 + 3 * v1 - m1;
      r[ci] = ((ca * s + cb) * s + m0) * s + v0;
    }
  }
  if (n == 4) {
    const double len = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
    for (auto& x : r) x /= len;
  }
  return r;
}

double angle(const std::array<double, 4>& a, const std::array<double, 4>& b) {
  double d = 0;
  for (std::size_t i = 0; i < 4; ++i) d += a[i] * b[i];
  return 2.0 * std::acos(std::min(1.0, std::abs(d)));
}

std::array<double, 4> exact(const std::vector<EulerKey>& keys, double t, int order = 4) {
  return unity::euler_to_quaternion(
      {unity::evaluate_euler(keys, 0, t), unity::evaluate_euler(keys, 1, t), unity::evaluate_euler(keys, 2, t)}, order);
}

TEST(UnityClip, K8_EulerOrderZXYIsQyQxQz) {
  const auto qy = unity::euler_to_quaternion({0, 90, 0}, 4);
  EXPECT_NEAR(qy[1], std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(qy[3], std::sqrt(0.5), 1e-12);
  // (90, 90, 0) in Z-X-Y order: first X (90) then Y (90): q = qY * qX.
  const auto q = unity::euler_to_quaternion({90, 90, 0}, 4);
  const double h = 0.5;
  EXPECT_NEAR(q[0], h, 1e-12);
  EXPECT_NEAR(q[1], h, 1e-12);
  EXPECT_NEAR(q[2], -h, 1e-12);
  EXPECT_NEAR(q[3], h, 1e-12);
  // Order 0 (XYZ: X first, then Y, then Z) of the same angles: q = qY * qX as well since Z = 0,
  // but (0, 90, 90) differs between orders 4 (qY qX qZ) and 0 (qZ qY qX).
  const auto a = unity::euler_to_quaternion({0, 90, 90}, 4);
  const auto b = unity::euler_to_quaternion({0, 90, 90}, 0);
  EXPECT_GT(angle(a, b), 0.1);
}

std::vector<EulerKey> lean_keys() {
  // A full turn on y (0 -> 360: not the shortest path), a weighted key, a stepped segment.
  std::vector<EulerKey> k(4);
  k[0].time = 0; k[0].value = {0, 0, 0}; k[0].out_slope = {0, 360, 30};
  k[1].time = 1; k[1].value = {90, 360, 30}; k[1].in_slope = {0, 360, 30};
  k[1].weighted_mode = 2; k[1].out_weight = {0.6, 0.1, 1.0 / 3.0};
  k[2].time = 1.5; k[2].value = {45, 180, -30};
  k[2].out_slope = {INFINITY, INFINITY, INFINITY};
  k[3].time = 2; k[3].value = {0, 0, 0};
  return k;
}

TEST(UnityClip, K8_EulerResampledWithinBoundEverywhere) {
  const auto keys = lean_keys();
  Channel ch;
  double achieved = 0;
  ASSERT_TRUE(unity::resample_euler(keys, 4, 1e-5, ch, achieved));
  EXPECT_LE(achieved, 1e-5);
  EXPECT_EQ(ch.interpolation, Interpolation::kHermite);
  double worst = 0;
  for (int i = 0; i <= 4000; ++i) {
    const double t = 2.0 * i / 4000.0;
    worst = std::max(worst, angle(sample(ch, t, 4), exact(keys, t)));
  }
  EXPECT_LT(worst, 5e-5) << "float32 keys add ~1e-7; the bound is 1e-5";
  // Not the shortest path: 0 -> 360 on y turns a full circle (half way: about 180 degrees away
  // from both ends, which are the same rotation up to sign).
  EXPECT_GT(angle(sample(ch, 0.5, 4), unity::euler_to_quaternion({0, 0, 0}, 4)), 2.0);
  // K3: the stepped segment holds the key value, then jumps at t = 2.
  const auto held = unity::euler_to_quaternion({45, 180, -30}, 4);
  EXPECT_LT(angle(sample(ch, 1.75, 4), held), 1e-6);
  EXPECT_LT(angle(sample(ch, 1.999, 4), held), 1e-6);
  EXPECT_LT(angle(sample(ch, 2.0, 4), unity::euler_to_quaternion({0, 0, 0}, 4)), 1e-6);
}

TEST(UnityClip, K8_TighterBoundNeedsMoreKeys) {
  const auto keys = lean_keys();
  Channel coarse, fine;
  double a = 0, b = 0;
  ASSERT_TRUE(unity::resample_euler(keys, 4, 1e-2, coarse, a));
  ASSERT_TRUE(unity::resample_euler(keys, 4, 1e-6, fine, b));
  EXPECT_LT(coarse.keys.size(), fine.keys.size());
  EXPECT_LE(b, 1e-6);
  Channel bad;
  EXPECT_FALSE(unity::resample_euler(keys, 9, 1e-5, bad, a));  // unknown rotation order
}

TEST(UnityClip, K5_WeightedEulerSegmentFollowsTheBezier) {
  // One weighted segment: y(u) Bezier with x(u) time warp; check end points and monotone x.
  std::vector<EulerKey> k(2);
  k[0].time = 0; k[0].value = {0, 0, 0}; k[0].out_slope = {90, 0, 0};
  k[0].weighted_mode = 2; k[0].out_weight = {0.8, 1.0 / 3.0, 1.0 / 3.0};
  k[1].time = 2; k[1].value = {90, 0, 0};
  EXPECT_NEAR(unity::evaluate_euler(k, 0, 0.0), 0.0, 1e-9);
  EXPECT_NEAR(unity::evaluate_euler(k, 0, 2.0), 90.0, 1e-9);
  // Unweighted Hermite with the same slopes gives a different mid value.
  std::vector<EulerKey> h = k;
  h[0].weighted_mode = 0;
  EXPECT_GT(std::abs(unity::evaluate_euler(k, 0, 1.0) - unity::evaluate_euler(h, 0, 1.0)), 1e-3);
  // With weights 1/3 the weighted form equals the Hermite form (K5: "use K4").
  std::vector<EulerKey> w = h;
  w[0].weighted_mode = 3;
  w[0].out_weight = {1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0};
  for (double t : {0.3, 1.0, 1.7}) EXPECT_NEAR(unity::evaluate_euler(w, 0, t), unity::evaluate_euler(h, 0, t), 1e-9);
}

TEST(UnityClip, LeanAnimEulerImportedAsQuaternionTrack) {
  Clip clip;
  std::vector<std::string> paths;
  Diagnostics d;
  ASSERT_TRUE(import_unity_clip(test::data_path("unity/basic/Assets/Anim/Lean.anim"), {}, clip, paths, d)) << d.to_string();
  ASSERT_EQ(clip.tracks.size(), 1u);
  EXPECT_EQ(clip.tracks[0].joint_name, "Spine");
  EXPECT_EQ(paths[0], "Root/Hips/Spine");
  const auto keys = lean_keys();
  for (double t : {0.0, 0.25, 0.5, 0.9, 1.2, 1.6, 2.0})
    EXPECT_LT(angle(sample(clip.tracks[0].rotation, t, 4), exact(keys, t)), 5e-5) << t;
  EXPECT_FALSE(clip.loop);
  EXPECT_FLOAT_EQ(clip.duration, 2.0f);
}

TEST(UnityClip, CameraAnimSampledEndToEnd) {
  Clip clip;
  std::vector<std::string> paths;
  Diagnostics d;
  ASSERT_TRUE(import_unity_clip(test::shared_path("assets/unity/open-project-1/Camera.anim"), {}, clip, paths, d))
      << d.to_string();
  EXPECT_EQ(clip.name, "Camera");
  EXPECT_TRUE(clip.loop);
  EXPECT_FLOAT_EQ(clip.start_time, 0.0f);
  EXPECT_FLOAT_EQ(clip.duration, 6.25f);
  ASSERT_EQ(clip.tracks.size(), 1u);
  const JointTrack& t = clip.tracks[0];
  EXPECT_EQ(paths[0], "");
  // Keys of Camera.anim (Euler degrees, zero slopes, times 0, 2.6166666, 3.2333333, 5.266667, 6.25).
  std::vector<EulerKey> keys(5);
  const double times[5] = {0, 2.6166666, 3.2333333, 5.266667, 6.25};
  const double ys[5] = {-153.674, -178.90901, -178.90901, -153.674, -153.674};
  for (int i = 0; i < 5; ++i) {
    keys[static_cast<std::size_t>(i)].time = static_cast<float>(times[i]);
    keys[static_cast<std::size_t>(i)].value = {28.329, ys[i], 5.983};
  }
  for (int i = 0; i <= 250; ++i) {
    const double time = 6.25 * i / 250.0;
    EXPECT_LT(angle(sample(t.rotation, time, 4), exact(keys, time)), 5e-5) << time;
  }
  // Position: Hermite with zero slopes through the keys.
  const auto p0 = sample(t.translation, 0.0, 3);
  EXPECT_NEAR(p0[0], 3.283, 1e-6);
  EXPECT_NEAR(p0[1], 2.099, 1e-6);
  EXPECT_NEAR(p0[2], 6.634, 1e-6);
  const auto p1 = sample(t.translation, 2.6166666, 3);
  EXPECT_NEAR(p1[0], 0.59, 1e-6);
  const auto mid = sample(t.translation, 2.6166666 / 2, 3);  // smoothstep half way
  EXPECT_NEAR(mid[0], (3.283 + 0.59) / 2, 1e-5);
  const auto end = sample(t.translation, 6.25, 3);
  EXPECT_NEAR(end[2], 6.634, 1e-6);
  // Loop: the last pose equals the first.
  EXPECT_LT(angle(sample(t.rotation, 0.0, 4), sample(t.rotation, 6.25, 4)), 1e-6);
}

}  // namespace
}  // namespace posecast
