// evaluate_poses (SSE2 / AVX2) must produce the same bits as evaluate_poses_scalar (the
// reference order that the GLSL port follows), on the benchmark workloads and on layered rigs
// that use every path (additive, masks, write defaults, frozen poses, float curves, slerp,
// Σw < 1), on single-layer rigs that take the fused path (partial tracks, no write defaults,
// 1..4 contributors, a clip used twice, joint counts not a multiple of 4, unit counts that
// leave groups of 4 and single units), and the forced SSE2 path must match the AVX2 path.
#include <cmath>
#include <cstring>
#include <functional>
#include <random>

#include <gtest/gtest.h>

#include "core/runtime/cpu/pose_stage.h"
#include "core/workloads/pose_workloads.h"
#include "pose_test_util.h"
#include "test_paths.h"

namespace posecast {
namespace {

using namespace baked;

template <class T>
void expect_same_bits(const std::vector<T>& a, const std::vector<T>& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (std::size_t i = 0; i < a.size(); ++i)
    ASSERT_EQ(std::memcmp(&a[i], &b[i], sizeof(T)), 0) << what << " element " << i;
}

void run_both_and_compare(RigInstances& r, int ticks, const std::function<void(RigInstances&, int)>& drive,
                          cpu::PoseIsa isa = cpu::best_pose_isa()) {
  RigInstances s = r;
  cpu::PoseScratch fast, scalar;
  fast.isa = isa;
  for (int t = 0; t < ticks; ++t) {
    drive(r, t);
    drive(s, t);
    cpu::evaluate_poses(r, 0, r.unit_count, fast);
    cpu::evaluate_poses_scalar(s, 0, s.unit_count, scalar);
    expect_same_bits(r.local_poses, s.local_poses, "local");
    expect_same_bits(r.model_poses, s.model_poses, "model");
    expect_same_bits(r.skinning, s.skinning, "skinning");
    expect_same_bits(r.float_curves, s.float_curves, "float curves");
    expect_same_bits(r.frozen_poses, s.frozen_poses, "frozen");
  }
}

TEST(PoseSimd, Dense64BitIdenticalToScalar) {
  Diagnostics d;
  auto rig = workloads::bake_pose_rig(workloads::dense64_rig(), d);
  ASSERT_TRUE(rig) << d.to_string();
  RigInstances r = workloads::make_instances(rig, 37);
  run_both_and_compare(r, 20, [](RigInstances& x, int t) { workloads::fill_contributors(x, 0, x.unit_count, 0.071f * static_cast<float>(t)); });
}

TEST(PoseSimd, FoxBitIdenticalToScalar) {
  Diagnostics d;
  Rig fox;
  ASSERT_TRUE(workloads::fox_rig(test::shared_path("assets/gltf/Fox/Fox.gltf"), fox, d)) << d.to_string();
  auto rig = workloads::bake_pose_rig(fox, d);
  ASSERT_TRUE(rig) << d.to_string();
  RigInstances r = workloads::make_instances(rig, 9);
  run_both_and_compare(r, 20, [](RigInstances& x, int t) { workloads::fill_contributors(x, 0, x.unit_count, 0.13f * static_cast<float>(t)); });
}

TEST(PoseSimd, LayeredRigBitIdenticalToScalar) {
  // 7 joints (not a multiple of 4), 4 clips with partial tracks, float curves, slerp and Hermite.
  Rig rig = test::chain_rig(7);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int c = 0; c < 4; ++c) {
    Clip clip;
    clip.name = "c" + std::to_string(c);
    clip.duration = 1.0f;
    for (int j = c % 2; j < 7; j += 1 + c % 2) {
      JointTrack tr;
      tr.joint_name = "j" + std::to_string(j);
      tr.rotation.interpolation = c == 3 ? Interpolation::kLinear : Interpolation::kHermite;
      tr.translation.interpolation = Interpolation::kHermite;
      for (int k = 0; k < 5; ++k) {
        const float t = 0.25f * static_cast<float>(k);
        tr.rotation.keys.push_back(test::key(t, glm::normalize(glm::vec4(u(rng), u(rng), u(rng), 2.0f)),
                                             glm::vec4(u(rng)), glm::vec4(u(rng))));
        if (c != 1) tr.translation.keys.push_back(test::key(t, glm::vec4(u(rng), u(rng), u(rng), 0), glm::vec4(u(rng)), glm::vec4(u(rng))));
      }
      if (c == 2) tr.scale = test::channel(Interpolation::kLinear, {test::key(0, glm::vec4(1)), test::key(1, glm::vec4(2))});
      clip.tracks.push_back(tr);
    }
    if (c % 2 == 0) {
      FloatCurve f;
      f.name = c == 0 ? "a" : "b";
      f.curve = test::channel(Interpolation::kLinear, {test::key(0, glm::vec4(u(rng))), test::key(1, glm::vec4(u(rng)))});
      clip.float_curves.push_back(f);
    }
    rig.clips.push_back(clip);
  }
  rig.clips[3].additive_reference_clip = "c0";
  rig.clips[3].additive_reference_time = 0.4f;
  auto baked = std::make_shared<BakedRig>(test::bake_or_fail(rig));
  baked->layers = {test::make_layer(LAYER_OVERRIDE, 3), test::make_layer(LAYER_OVERRIDE, 2, 0),
                   test::make_layer(LAYER_ADDITIVE, 2, 7)};
  baked->mask_weights = {1, 0, 0.5f, 1, 0.25f, 1, 0, 0.3f, 1, 1, 0, 0.7f, 1, 1};
  RigInstances r = test::make_instances(baked, 5);
  run_both_and_compare(r, 12, [&](RigInstances& x, int t) {
    std::mt19937 g(static_cast<unsigned>(t));  // same drive for both copies
    std::uniform_real_distribution<float> w(0.0f, 0.8f), tm(-0.1f, 1.1f);
    for (std::uint32_t unit = 0; unit < x.unit_count; ++unit) {
      Contributor* cs = &x.contributors[unit * baked->contributors_per_unit];
      for (std::uint32_t i = 0; i < baked->contributors_per_unit; ++i)
        cs[i] = {static_cast<std::uint32_t>(g() % 4), tm(g), w(g), (g() % 2) ? CONTRIB_WRITE_DEFAULTS : 0u};
      LayerPoseRequest* req = &x.pose_requests[unit * 3];
      req[0] = {1u + static_cast<std::uint32_t>(g() % 3), w(g), t % 3 == 0 ? LAYER_POSE_CAPTURE_FROZEN : LAYER_POSE_USE_FROZEN, 1.0f};
      req[1] = {static_cast<std::uint32_t>(g() % 3), 0.0f, 0u, w(g) + 0.3f};
      req[2] = {1u + static_cast<std::uint32_t>(g() % 2), 0.5f, t % 4 == 1 ? LAYER_POSE_CAPTURE_FROZEN : 0u, w(g)};
    }
  });
}

// One override layer (the fused path): 5..13 joints, clips with partial tracks (some joints
// without rotation, translation or scale keys), Hermite and slerp rotations, no float curves.
std::shared_ptr<BakedRig> fused_test_rig(int joints, std::uint32_t max_contributors) {
  Rig rig = test::chain_rig(joints);
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int c = 0; c < 4; ++c) {
    Clip clip;
    clip.name = "c" + std::to_string(c);
    clip.duration = 1.0f;
    for (int j = c % 2; j < joints; j += 1 + c % 2) {
      JointTrack tr;
      tr.joint_name = "j" + std::to_string(j);
      tr.rotation.interpolation = c == 3 ? Interpolation::kLinear : Interpolation::kHermite;
      tr.translation.interpolation = Interpolation::kHermite;
      for (int k = 0; k < 5; ++k) {
        const float t = 0.25f * static_cast<float>(k);
        // Clip 3 (slerp) flips every other key to the other hemisphere (dot < 0 between keys).
        const float flip = c == 3 && k % 2 == 1 ? -1.0f : 1.0f;
        if (j % 3 != 1)
          tr.rotation.keys.push_back(test::key(t, flip * glm::normalize(glm::vec4(u(rng), u(rng), u(rng), 2.0f)),
                                               glm::vec4(u(rng)), glm::vec4(u(rng))));
        if (c != 1) tr.translation.keys.push_back(test::key(t, glm::vec4(u(rng), u(rng), u(rng), 0), glm::vec4(u(rng)), glm::vec4(u(rng))));
      }
      if (c == 2) tr.scale = test::channel(Interpolation::kLinear, {test::key(0, glm::vec4(1)), test::key(1, glm::vec4(2))});
      clip.tracks.push_back(tr);
    }
    rig.clips.push_back(clip);
  }
  auto baked = std::make_shared<BakedRig>(test::bake_or_fail(rig));
  baked->layers = {test::make_layer(LAYER_OVERRIDE, max_contributors)};
  return baked;
}

void drive_fused(RigInstances& x, int t, std::uint32_t max_contributors) {
  std::mt19937 g(static_cast<unsigned>(t) + 100u);  // same drive for both copies
  std::uniform_real_distribution<float> w(0.0f, 0.7f), tm(-0.1f, 1.1f);
  for (std::uint32_t unit = 0; unit < x.unit_count; ++unit) {
    Contributor* cs = &x.contributors[unit * max_contributors];
    for (std::uint32_t i = 0; i < max_contributors; ++i)  // clips may repeat within a unit
      cs[i] = {static_cast<std::uint32_t>(g() % 4), tm(g), w(g), (g() % 2) ? CONTRIB_WRITE_DEFAULTS : 0u};
    x.pose_requests[unit] = {static_cast<std::uint32_t>(g() % (max_contributors + 1)), 0.0f, 0u, 1.0f};
  }
}

TEST(PoseSimd, FusedPathBitIdenticalToScalar) {
  for (int joints : {7, 10, 13}) {  // 13: clip 3 has 4 slerp rotations (4 channels per vector)
    auto baked = fused_test_rig(joints, 4);
    RigInstances r = test::make_instances(baked, 13);  // AVX2: a group of 8, one of 4, one unit
    run_both_and_compare(r, 16, [](RigInstances& x, int t) { drive_fused(x, t, 4); });
  }
}

// The slerp series' 4-, 8- and 16-factor forms (pmath::slerp_term_count) side by side in each
// vector of 4 slerp channels: joint j's keys turn 20°, 70°, 175° or 40° apart (x - 1 of about
// -0.015, -0.18, -0.96, -0.06), by (j + c) % 4 for clip c's first three keys and shifted by one
// after them, so that the forms move between lanes over the clip. Every lane must still give the
// scalar bits (a lane of the 4-factor form that also took the next block's factors fails this).
std::shared_ptr<BakedRig> mixed_slerp_rig(int joints) {
  Rig rig = test::chain_rig(joints);
  const float step_deg[4] = {20.0f, 70.0f, 175.0f, 40.0f};
  for (int c = 0; c < 2; ++c) {
    Clip clip;
    clip.name = "c" + std::to_string(c);
    clip.duration = 1.0f;
    for (int j = 0; j < joints; ++j) {
      JointTrack tr;
      tr.joint_name = "j" + std::to_string(j);
      tr.rotation.interpolation = Interpolation::kLinear;
      const glm::vec3 axis = glm::normalize(glm::vec3(1.0f + static_cast<float>(j % 3), static_cast<float>(c), 0.5f));
      float angle = 0.0f;
      for (int k = 0; k < 6; ++k) {
        tr.rotation.keys.push_back(test::key(0.2f * static_cast<float>(k), test::axis_angle(axis, angle)));
        angle += glm::radians(step_deg[(j + k / 3 + c) % 4]);
      }
      clip.tracks.push_back(tr);
    }
    rig.clips.push_back(clip);
  }
  auto baked = std::make_shared<BakedRig>(test::bake_or_fail(rig));
  baked->layers = {test::make_layer(LAYER_OVERRIDE, 2)};
  return baked;
}

TEST(PoseSimd, SlerpSeriesFormsMixedAcrossLanesBitIdenticalToScalar) {
  for (int joints : {4, 9, 13}) {
    RigInstances r = test::make_instances(mixed_slerp_rig(joints), 11);
    run_both_and_compare(r, 12, [](RigInstances& x, int t) {
      for (std::uint32_t unit = 0; unit < x.unit_count; ++unit) {
        const float phase = 0.083f * static_cast<float>(t) + 0.037f * static_cast<float>(unit);
        // Write defaults: the fused path's slerp_x4, 4 channels per vector; without: one at a time.
        x.contributors[unit * 2] = {0u, phase - std::floor(phase), 0.6f, CONTRIB_WRITE_DEFAULTS};
        x.contributors[unit * 2 + 1] = {1u, 1.0f - (phase - std::floor(phase)), 0.4f, 0u};
        x.pose_requests[unit] = {2u, 0.0f, 0u, 1.0f};
      }
    });
  }
}

// 6 contributor slots: units with 1..4 contributors take the fused path, 5..6 the general path.
TEST(PoseSimd, FusedPathMoreContributorsThanItTakes) {
  auto baked = fused_test_rig(7, 6);
  RigInstances r = test::make_instances(baked, 6);
  run_both_and_compare(r, 8, [](RigInstances& x, int t) { drive_fused(x, t, 6); });
}

TEST(PoseSimd, ForcedSse2BitIdenticalToScalar) {
  Diagnostics d;
  auto rig = workloads::bake_pose_rig(workloads::dense64_rig(), d);
  ASSERT_TRUE(rig) << d.to_string();
  RigInstances r = workloads::make_instances(rig, 21);
  run_both_and_compare(
      r, 6, [](RigInstances& x, int t) { workloads::fill_contributors(x, 0, x.unit_count, 0.05f * static_cast<float>(t)); },
      cpu::PoseIsa::kSse2);
  auto baked = fused_test_rig(7, 4);
  RigInstances f = test::make_instances(baked, 11);
  run_both_and_compare(f, 8, [](RigInstances& x, int t) { drive_fused(x, t, 4); }, cpu::PoseIsa::kSse2);
}

TEST(PoseSimd, Sse2PathBitIdenticalToAvx2) {
  if (cpu::best_pose_isa() != cpu::PoseIsa::kAvx2) GTEST_SKIP() << "no AVX2 on this CPU";
  Diagnostics d;
  Rig fox;
  ASSERT_TRUE(workloads::fox_rig(test::shared_path("assets/gltf/Fox/Fox.gltf"), fox, d)) << d.to_string();
  for (auto rig : {workloads::bake_pose_rig(workloads::dense64_rig(), d), workloads::bake_pose_rig(fox, d)}) {
    ASSERT_TRUE(rig) << d.to_string();
    RigInstances a = workloads::make_instances(rig, 29), b = a;
    cpu::PoseScratch sa, sb;
    sa.isa = cpu::PoseIsa::kAvx2;
    sb.isa = cpu::PoseIsa::kSse2;
    for (int t = 0; t < 8; ++t) {
      workloads::fill_contributors(a, 0, a.unit_count, 0.09f * static_cast<float>(t));
      workloads::fill_contributors(b, 0, b.unit_count, 0.09f * static_cast<float>(t));
      cpu::evaluate_poses(a, 0, a.unit_count, sa);
      cpu::evaluate_poses(b, 0, b.unit_count, sb);
      expect_same_bits(a.local_poses, b.local_poses, "local");
      expect_same_bits(a.model_poses, b.model_poses, "model");
      expect_same_bits(a.skinning, b.skinning, "skinning");
    }
  }
}

// One scratch for 6 rigs in turn (more than the 4 cached fused-path plans): every plan follows
// its rig, rebuilt or cached.
TEST(PoseSimd, OneScratchAcrossRigs) {
  Diagnostics d;
  Rig fox;
  ASSERT_TRUE(workloads::fox_rig(test::shared_path("assets/gltf/Fox/Fox.gltf"), fox, d)) << d.to_string();
  auto dense = workloads::bake_pose_rig(workloads::dense64_rig(), d);
  auto fx = workloads::bake_pose_rig(fox, d);
  ASSERT_TRUE(dense && fx) << d.to_string();
  std::vector<RigInstances> fast, ref;
  std::vector<std::function<void(RigInstances&, int)>> drive;
  for (auto rig : {dense, fx}) {
    fast.push_back(workloads::make_instances(rig, 9));
    drive.push_back([](RigInstances& x, int t) { workloads::fill_contributors(x, 0, x.unit_count, 0.1f * static_cast<float>(t)); });
  }
  for (int joints : {5, 7, 10, 13}) {
    fast.push_back(test::make_instances(fused_test_rig(joints, 3), 9));
    drive.push_back([](RigInstances& x, int t) { drive_fused(x, t, 3); });
  }
  ref = fast;
  cpu::PoseScratch fs, ss;
  for (int t = 0; t < 6; ++t)
    for (std::size_t i = 0; i < fast.size(); ++i) {
      drive[i](fast[i], t);
      drive[i](ref[i], t);
      cpu::evaluate_poses(fast[i], 0, fast[i].unit_count, fs);
      cpu::evaluate_poses_scalar(ref[i], 0, ref[i].unit_count, ss);
      expect_same_bits(fast[i].local_poses, ref[i].local_poses, "local");
      expect_same_bits(fast[i].model_poses, ref[i].model_poses, "model");
      expect_same_bits(fast[i].skinning, ref[i].skinning, "skinning");
    }
}

}  // namespace
}  // namespace posecast
