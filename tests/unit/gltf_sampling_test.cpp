// glTF sampling through posecast's real pipeline (import -> bake -> cpu::sample_clip ->
// cpu::local_to_model, then Skeleton::root_parent) against an independent evaluation of the raw
// accessors per the glTF 2.0 spec (gltf_reference.h), on the shipped models and on small files with
// CUBICSPLINE, STEP and normalized-integer samplers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "core/bake/clip_baker.h"
#include "core/import/gltf_importer.h"
#include "core/runtime/cpu/hierarchy.h"
#include "core/runtime/cpu/sampling.h"
#include "gltf_reference.h"
#include "test_paths.h"

namespace posecast {
namespace {

struct Posecast {
  GltfAsset asset;
  BakedRig baked;
  std::vector<int> baked_joint;  // skin joint j -> baked joint index

  explicit Posecast(const std::string& path) {
    Diagnostics diag;
    if (!import_gltf(path, {}, asset, diag)) throw std::runtime_error(diag.to_string());
    Rig rig;
    rig.name = path;
    rig.skeleton = asset.skeleton;
    rig.clips = asset.clips;
    if (!bake_skeleton_and_clips(rig, baked, diag)) throw std::runtime_error(diag.to_string());
    for (const std::string& name : asset.skeleton.joint_names) {
      auto it = std::find(baked.joint_names.begin(), baked.joint_names.end(), name);
      baked_joint.push_back(it == baked.joint_names.end() ? -1 : static_cast<int>(it - baked.joint_names.begin()));
    }
  }

  std::vector<baked::PoseTransform> local(std::uint32_t clip, float t) const {
    std::vector<baked::PoseTransform> out(baked.joint_count());
    cpu::sample_clip(baked, clip, t, out);
    return out;
  }

  // Scene-space matrices in skin joint order.
  std::vector<glm::dmat4> world(std::uint32_t clip, float t) const {
    const std::vector<baked::PoseTransform> l = local(clip, t);
    std::vector<baked::Mat3x4> model(baked.joint_count());
    cpu::local_to_model(baked, l, model);
    std::vector<glm::dmat4> out;
    const glm::dmat4 rp(asset.skeleton.root_parent);
    for (int b : baked_joint) {
      glm::dmat4 m(1.0);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) m[c][r] = model[static_cast<std::size_t>(b)].m[r * 4 + c];
      out.push_back(rp * m);
    }
    return out;
  }
};

// Times to test an animation at: every key of every sampler, points between keys, before 0 and
// after the end.
std::vector<double> test_times(const test::GltfReference& ref, int anim) {
  std::set<double> keys;
  for (const auto& s : ref.model().animations[static_cast<std::size_t>(anim)].samplers)
    for (double t : ref.accessor(s.input)) keys.insert(t);
  std::vector<double> k(keys.begin(), keys.end());
  std::vector<double> times = {-0.5, -0.01, 0.0};
  for (std::size_t i = 0; i < k.size(); ++i) {
    times.push_back(k[i]);
    if (i + 1 < k.size())
      for (double u : {0.1, 0.37, 0.5, 0.81}) times.push_back(k[i] + (k[i + 1] - k[i]) * u);
  }
  times.push_back(k.back() + 0.01);
  times.push_back(k.back() + 1.0);
  return times;
}

void compare_world(const std::string& rel_path, bool shared) {
  const std::string path = shared ? test::shared_path(rel_path) : test::data_path(rel_path);
  const test::GltfReference ref(path);
  const Posecast pc(path);
  const auto& skin = ref.model().skins[0];
  ASSERT_EQ(pc.asset.skeleton.joint_count(), skin.joints.size());
  for (int b : pc.baked_joint) ASSERT_GE(b, 0);
  // Model size: extent of the joints in the static scene.
  const std::vector<glm::dmat4> rest = ref.world_matrices(-1, 0.0);
  double size = 0.0;
  for (int n : skin.joints) size = std::max(size, glm::length(glm::dvec3(rest[static_cast<std::size_t>(n)][3])));
  const double tol_t = 1e-4 * std::max(size, 1.0);
  ASSERT_EQ(pc.asset.clips.size(), ref.model().animations.size());
  std::size_t compared = 0;
  for (int a = 0; a < static_cast<int>(ref.model().animations.size()); ++a) {
    for (double t : test_times(ref, a)) {
      const std::vector<glm::dmat4> want = ref.world_matrices(a, t);
      const std::vector<glm::dmat4> got = pc.world(static_cast<std::uint32_t>(a), static_cast<float>(t));
      for (std::size_t j = 0; j < skin.joints.size(); ++j) {
        const glm::dmat4& w = want[static_cast<std::size_t>(skin.joints[j])];
        for (int c = 0; c < 4; ++c) {
          const double tol = c == 3 ? tol_t : 1e-4 * std::max(1.0, glm::length(glm::dvec3(w[c])));
          for (int r = 0; r < 3; ++r)
            ASSERT_NEAR(got[j][c][r], w[c][r], tol)
                << rel_path << " animation " << a << " t=" << t << " joint " << j << " ("
                << pc.asset.skeleton.joint_names[j] << ") column " << c << " row " << r;
        }
        ++compared;
      }
    }
  }
  EXPECT_GT(compared, 100u);
}

TEST(GltfSampling, FoxWorldMatchesSpecEvaluation) { compare_world("assets/gltf/Fox/Fox.gltf", true); }
TEST(GltfSampling, CesiumManWorldMatchesSpecEvaluation) { compare_world("assets/gltf/CesiumMan/CesiumMan.gltf", true); }
TEST(GltfSampling, RiggedFigureWorldMatchesSpecEvaluation) {
  compare_world("assets/gltf/RiggedFigure/RiggedFigure.gltf", true);
}
// CUBICSPLINE (translation, rotation, scale), STEP (first key after 0), normalized SHORT / BYTE
// rotations, a matrix parent above the root joint.
TEST(GltfSampling, CubicStepAndNormalizedSamplersMatchSpec) { compare_world("gltf/samplers.gltf", false); }
TEST(GltfSampling, GlbMatchesSpec) { compare_world("gltf/samplers.glb", false); }

// glTF LINEAR rotation is slerp: posecast's sampled local rotations stay within 1e-5 of a true
// (double precision) slerp of the raw keys, at many points inside every segment.
void compare_slerp(const std::string& rel_path) {
  const std::string path = test::shared_path(rel_path);
  const test::GltfReference ref(path);
  const Posecast pc(path);
  const auto& skin = ref.model().skins[0];
  double worst = 0.0;
  std::size_t checked = 0;
  for (int a = 0; a < static_cast<int>(ref.model().animations.size()); ++a) {
    const auto& anim = ref.model().animations[static_cast<std::size_t>(a)];
    for (const auto& ch : anim.channels) {
      if (ch.target_path != "rotation") continue;
      const auto& s = anim.samplers[static_cast<std::size_t>(ch.sampler)];
      ASSERT_TRUE(s.interpolation == "LINEAR" || s.interpolation.empty());
      const auto jt = std::find(skin.joints.begin(), skin.joints.end(), ch.target_node);
      ASSERT_NE(jt, skin.joints.end());
      const int baked_j = pc.baked_joint[static_cast<std::size_t>(jt - skin.joints.begin())];
      const std::vector<double> in = ref.accessor(s.input);
      for (std::size_t k = 0; k + 1 < in.size(); ++k) {
        for (double u : {0.05, 0.13, 0.21, 0.33, 0.5, 0.67, 0.79, 0.87, 0.95}) {
          const double t = in[k] + (in[k + 1] - in[k]) * u;
          const glm::dvec4 want = ref.sample(a, ch.sampler, 4, true, t);
          const baked::PoseTransform p =
              pc.local(static_cast<std::uint32_t>(a), static_cast<float>(t))[static_cast<std::size_t>(baked_j)];
          const glm::dvec4 got(p.r[0], p.r[1], p.r[2], p.r[3]);
          const double err = std::min(glm::length(got - want), glm::length(got + want));  // q ~ -q
          worst = std::max(worst, err);
          ASSERT_LT(err, 1e-5) << rel_path << " animation " << a << " node " << ch.target_node << " t=" << t;
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 100u);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", worst);
  ::testing::Test::RecordProperty("worst_slerp_error", buf);
}

TEST(GltfSampling, FoxLinearRotationIsSlerp) { compare_slerp("assets/gltf/Fox/Fox.gltf"); }
TEST(GltfSampling, CesiumManLinearRotationIsSlerp) { compare_slerp("assets/gltf/CesiumMan/CesiumMan.gltf"); }
TEST(GltfSampling, RiggedFigureLinearRotationIsSlerp) { compare_slerp("assets/gltf/RiggedFigure/RiggedFigure.gltf"); }

// The reference itself: spec formulas on hand-computed values, so that a wrong reference cannot
// make the comparisons above pass vacuously.
TEST(GltfReference, SpecFormulasOnKnownValues) {
  const test::GltfReference ref(test::data_path("gltf/samplers.gltf"));
  // Cubic translation (animation 0, sampler 0) at t = 0.25: u = 0.5, td = 0.5, between key 0
  // (v=0, b=(2,1,0)) and key 1 (a=(3,-1,0), v=(1,0.5,0)).
  // p = 0.5 v0 + 0.5*0.125 b0 + 0.5 v1 + 0.5*(-0.125) a1.
  const glm::dvec4 c = ref.sample(0, 0, 3, false, 0.25);
  EXPECT_NEAR(c.x, 0.5 * 1 + 0.0625 * 2 - 0.0625 * 3, 1e-6);
  EXPECT_NEAR(c.y, 0.5 * 0.5 + 0.0625 * 1 + 0.0625 * 1, 1e-6);
  // Step translation (animation 1): key times 0.25, 0.75, 1.5.
  EXPECT_NEAR(ref.sample(1, 0, 3, false, 0.0).y, 0.0, 1e-7);    // before the first key
  EXPECT_NEAR(ref.sample(1, 0, 3, false, 0.74).x, 0.0, 1e-7);   // holds the left key
  EXPECT_NEAR(ref.sample(1, 0, 3, false, 0.75).x, 1.0, 1e-7);   // exactly on a key
  EXPECT_NEAR(ref.sample(1, 0, 3, false, 9.0).z, 2.0, 1e-7);    // after the end
  // Slerp halfway between 0 and 80 degrees about z is 40 degrees (normalized SHORT keys).
  const glm::dvec4 q = ref.sample(2, 0, 4, true, 0.2);
  EXPECT_NEAR(q.z, std::sin(20.0 * M_PI / 180.0), 1e-4);
  EXPECT_NEAR(q.w, std::cos(20.0 * M_PI / 180.0), 1e-4);
}

// posecast's baked STEP and CUBICSPLINE segments, checked on the local pose directly.
TEST(GltfSampling, StepHoldsLeftKeyAndJumpsOnTheKey) {
  const Posecast pc(test::data_path("gltf/samplers.gltf"));
  const int j0 = pc.baked_joint[0];
  auto tx = [&](float t) { return pc.local(1, t)[static_cast<std::size_t>(j0)].t[0]; };
  EXPECT_FLOAT_EQ(tx(0.0f), 0.0f);
  EXPECT_FLOAT_EQ(tx(0.7499f), 0.0f);
  EXPECT_FLOAT_EQ(tx(0.75f), 1.0f);
  EXPECT_FLOAT_EQ(tx(1.4999f), 1.0f);
  EXPECT_FLOAT_EQ(tx(1.5f), -1.0f);
  EXPECT_FLOAT_EQ(tx(5.0f), -1.0f);
}

}  // namespace
}  // namespace posecast
