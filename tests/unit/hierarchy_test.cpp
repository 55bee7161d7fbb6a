// Hierarchy and skinning against glm matrix products.
#include <random>

#include <glm/gtc/quaternion.hpp>
#include <gtest/gtest.h>

#include "core/runtime/cpu/hierarchy.h"
#include "pose_test_util.h"

namespace posecast {
namespace {

using namespace baked;

glm::mat4 to_glm(const Mat3x4& m) {
  glm::mat4 g(1.0f);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) g[c][r] = m.m[r * 4 + c];
  return g;
}

void expect_near(const glm::mat4& a, const glm::mat4& b, float tol) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) EXPECT_NEAR(a[c][r], b[c][r], tol) << "col " << c << " row " << r;
}

PoseTransform random_pose(std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  glm::quat q = glm::normalize(glm::quat(u(rng), u(rng), u(rng), u(rng)));
  PoseTransform p{};
  for (int i = 0; i < 3; ++i) {
    p.t[i] = u(rng) * 3.0f;
    p.s[i] = 0.5f + (u(rng) + 1.0f);
  }
  p.r[0] = q.x;
  p.r[1] = q.y;
  p.r[2] = q.z;
  p.r[3] = q.w;
  return p;
}

Transform to_transform(const PoseTransform& p) {
  Transform t;
  t.translation = {p.t[0], p.t[1], p.t[2]};
  t.rotation = glm::quat(p.r[3], p.r[0], p.r[1], p.r[2]);
  t.scale = {p.s[0], p.s[1], p.s[2]};
  return t;
}

TEST(Hierarchy, ToMat3x4MatchesGlmTrs) {
  std::mt19937 rng(1);
  for (int i = 0; i < 100; ++i) {
    const PoseTransform p = random_pose(rng);
    expect_near(to_glm(cpu::to_mat3x4(p)), to_matrix(to_transform(p)), 1e-5f);
  }
}

TEST(Hierarchy, MulMatchesGlmProduct) {
  std::mt19937 rng(2);
  for (int i = 0; i < 100; ++i) {
    const Mat3x4 a = cpu::to_mat3x4(random_pose(rng)), b = cpu::to_mat3x4(random_pose(rng));
    expect_near(to_glm(cpu::mul(a, b)), to_glm(a) * to_glm(b), 1e-4f);
  }
}

TEST(Hierarchy, LocalToModelAndSkinningMatchGlm) {
  Rig rig = test::chain_rig(5);
  rig.skeleton.parents = {-1, 0, 1, 0, 3};  // two branches
  std::mt19937 rng(3);
  for (int j = 0; j < 5; ++j) rig.skeleton.inverse_bind[j] = to_matrix(to_transform(random_pose(rng)));
  const BakedRig b = test::bake_or_fail(rig);
  std::vector<PoseTransform> local(5);
  for (auto& p : local) p = random_pose(rng);
  std::vector<Mat3x4> model(5), skin(5);
  cpu::local_to_model(b, local, model);
  cpu::skinning_matrices(b, model, skin);
  std::vector<glm::mat4> g(5);
  for (int j = 0; j < 5; ++j) {
    const int p = rig.skeleton.parents[j];
    g[j] = (p < 0 ? glm::mat4(1.0f) : g[p]) * to_matrix(to_transform(local[j]));
    expect_near(to_glm(model[j]), g[j], 1e-3f);
    expect_near(to_glm(skin[j]), g[j] * rig.skeleton.inverse_bind[j], 1e-3f);
  }
}

}  // namespace
}  // namespace posecast
