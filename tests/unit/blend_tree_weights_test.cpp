// Blend-tree weight functions against the spec's §13 test vectors.
#include <gtest/gtest.h>

#include <vector>

#include "core/bake/controller_baker.h"
#include "core/runtime/cpu/blend_tree_weights.h"
#include "core/runtime/math/scalar_math.h"

namespace posecast::cpu {
namespace {

using baked::BakedBlendChild;

// A 1D node's children as the baker leaves them (sorted thresholds, inv_gap baked).
std::vector<BakedBlendChild> thresholds(std::vector<float> t) {
  std::vector<BakedBlendChild> c(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    c[i] = {};
    c[i].threshold = t[i];
    c[i].time_scale = 1.0f;
  }
  bake_child_constants(c, true, {});
  return c;
}

std::vector<BakedBlendChild> positions(std::vector<std::pair<float, float>> p) {
  std::vector<BakedBlendChild> c(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    c[i] = {};
    c[i].position_x = p[i].first;
    c[i].position_y = p[i].second;
    c[i].time_scale = 1.0f;
  }
  return c;
}

void expect_weights(const std::vector<float>& got, const std::vector<float>& want, float tol, const char* what) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_NEAR(got[i], want[i], tol) << what << " child " << i;
}

std::vector<float> w1d(const std::vector<BakedBlendChild>& c, float x) {
  std::vector<float> w(c.size());
  blend_weights_1d(c.data(), static_cast<std::uint32_t>(c.size()), x, w.data());
  return w;
}

using Fn2D = void (*)(const BakedBlendChild*, std::uint32_t, float, float, float*);
std::vector<float> w2d(Fn2D fn, const std::vector<BakedBlendChild>& c, float x, float y) {
  std::vector<float> w(c.size());
  fn(c.data(), static_cast<std::uint32_t>(c.size()), x, y, w.data());
  return w;
}

TEST(BlendTree1D, B11_SpecVectors) {
  const auto c = thresholds({0.0f, 0.5f, 1.0f});
  expect_weights(w1d(c, -1.0f), {1, 0, 0}, 1e-6f, "x=-1");
  expect_weights(w1d(c, 0.25f), {0.5f, 0.5f, 0}, 1e-6f, "x=0.25");
  expect_weights(w1d(c, 0.5f), {0, 1, 0}, 0.0f, "x=0.5");
  expect_weights(w1d(c, 0.8f), {0, 0.4f, 0.6f}, 1e-6f, "x=0.8");
  expect_weights(w1d(c, 2.0f), {0, 0, 1}, 0.0f, "x=2");
  expect_weights(w1d(thresholds({-1.0f, 0.0f, 1.0f}), 0.3f), {0, 0.7f, 0.3f}, 1e-6f, "[-1,0,1] x=0.3");
}

TEST(BlendTree1D, B11_SingleChildGetsWeightOne) {
  expect_weights(w1d(thresholds({3.0f}), -7.0f), {1}, 0.0f, "n=1");
}

TEST(BlendTree1D, B12_DuplicateThresholdsShareTheWeight) {
  const auto c = thresholds({0.0f, 1.0f, 1.0f, 2.0f});
  expect_weights(w1d(c, 1.0f), {0, 0.5f, 0.5f, 0}, 0.0f, "on duplicate");
  expect_weights(w1d(c, 1.5f), {0, 0, 0.5f, 0.5f}, 1e-6f, "between");
  expect_weights(w1d(c, 0.5f), {0.5f, 0.5f, 0, 0}, 1e-6f, "below");
}

TEST(BlendTreeSimpleDirectional, B20_B23_B24_SpecVectorsWithCenter) {
  const auto c = positions({{0, 0}, {0, 1}, {1, 0}, {0, -1}, {-1, 0}});
  const Fn2D f = blend_weights_simple_directional;
  expect_weights(w2d(f, c, 0, 0), {1, 0, 0, 0, 0}, 1e-6f, "(0,0)");
  expect_weights(w2d(f, c, 0.5f, 0.5f), {0, .5f, .5f, 0, 0}, 1e-6f, "(.5,.5)");
  expect_weights(w2d(f, c, 1, 1), {0, .5f, .5f, 0, 0}, 1e-6f, "(1,1)");
  expect_weights(w2d(f, c, 0.25f, 0), {.75f, 0, .25f, 0, 0}, 1e-6f, "(.25,0)");
  expect_weights(w2d(f, c, -0.3f, 0.6f), {.1f, .6f, 0, 0, .3f}, 1e-6f, "(-.3,.6)");
  expect_weights(w2d(f, c, 0, 2), {0, 1, 0, 0, 0}, 1e-6f, "(0,2)");
  expect_weights(w2d(f, c, 0.2f, 0.1f), {.7f, .1f, .2f, 0, 0}, 1e-6f, "(.2,.1)");
}

TEST(BlendTreeSimpleDirectional, B24_SpecVectorsWithoutCenter) {
  const auto c = positions({{0, 1}, {1, 0}, {0, -1}, {-1, 0}});
  const Fn2D f = blend_weights_simple_directional;
  expect_weights(w2d(f, c, 0, 0), {.25f, .25f, .25f, .25f}, 1e-6f, "(0,0)");
  expect_weights(w2d(f, c, 0.5f, 0.5f), {.5f, .5f, 0, 0}, 1e-6f, "(.5,.5)");
  expect_weights(w2d(f, c, 0.25f, 0), {.1875f, .4375f, .1875f, .1875f}, 1e-6f, "(.25,0)");
}

TEST(BlendTreeSimpleDirectional, B23_SimpleDirectionalRadialProjection) {
  // Beyond the outer edge the centre weight is clamped to 0 and the pair rescaled.
  const auto c = positions({{0, 0}, {0, 1}, {1, 0}});
  expect_weights(w2d(blend_weights_simple_directional, c, 3.0f, 1.0f), {0, .25f, .75f}, 1e-6f, "(3,1)");
}

TEST(BlendTreeSimpleDirectional, B23_OppositeNeighboursGiveCenter) {
  // Only F and B exist: A and B opposite (det = 0) -> centre gets everything.
  const auto c = positions({{0, 0}, {0, 1}, {0, -1}});
  expect_weights(w2d(blend_weights_simple_directional, c, 0.5f, 0.0f), {1, 0, 0}, 0.0f, "det=0");
}

TEST(BlendTreeSimpleDirectional, B21_TwoOriginChildrenAreDegenerate) {
  const auto c = positions({{0, 0}, {0, 0}, {1, 0}});
  expect_weights(w2d(blend_weights_simple_directional, c, 0.5f, 0.0f), {0, 0, 0}, 0.0f, "degenerate");
}

TEST(BlendTreeSimpleDirectional, B20_SingleChild) {
  const auto c = positions({{1, 0}});
  expect_weights(w2d(blend_weights_simple_directional, c, -5.0f, 2.0f), {1}, 0.0f, "n=1");
}

TEST(BlendTreeFreeformCartesian, B30_SpecVectors) {
  const auto c = positions({{0, 0}, {1, 0}, {0, 1}, {1, 1}});
  const Fn2D f = blend_weights_freeform_cartesian;
  expect_weights(w2d(f, c, 0.25f, 0.5f), {.3333f, .1667f, .3333f, .1667f}, 1e-4f, "(.25,.5)");
  expect_weights(w2d(f, c, 0.5f, 0.5f), {.25f, .25f, .25f, .25f}, 1e-6f, "(.5,.5)");
  expect_weights(w2d(f, c, 1, 0), {0, 1, 0, 0}, 1e-6f, "(1,0)");
  expect_weights(w2d(f, c, 2, 2), {0, 0, 0, 1}, 1e-6f, "(2,2)");
  expect_weights(w2d(f, c, -0.5f, 0.2f), {.8f, 0, .2f, 0}, 1e-6f, "(-.5,.2)");
}

TEST(BlendTreeFreeformCartesian, B31_CoincidentPairsAreSkipped) {
  const auto c = positions({{0, 0}, {0, 0}, {1, 0}});
  const auto w = w2d(blend_weights_freeform_cartesian, c, 0.0f, 0.0f);
  EXPECT_NEAR(w[0], 0.5f, 1e-6f);
  EXPECT_NEAR(w[1], 0.5f, 1e-6f);
  EXPECT_EQ(w[2], 0.0f);
}

TEST(BlendTreeFreeformDirectional, B42_SpecVectorsSixChildren) {
  const auto c = positions({{0, 0}, {0, 1}, {0, 2}, {1, 0}, {-1, 0}, {0, -1}});
  const Fn2D f = blend_weights_freeform_directional;
  expect_weights(w2d(f, c, 0, 1.5f), {0, .5f, .5f, 0, 0, 0}, 1e-4f, "(0,1.5)");
  expect_weights(w2d(f, c, .5f, .5f), {.2792f, .3604f, 0, .3604f, 0, 0}, 1e-4f, "(.5,.5)");
  expect_weights(w2d(f, c, .7f, 1.4f), {0, .3357f, .4364f, .2279f, 0, 0}, 1e-4f, "(.7,1.4)");
  expect_weights(w2d(f, c, 0, .5f), {.5f, .5f, 0, 0, 0, 0}, 1e-4f, "(0,.5)");
  expect_weights(w2d(f, c, .3f, -.3f), {.4624f, 0, 0, .2688f, 0, .2688f}, 1e-4f, "(.3,-.3)");
  expect_weights(w2d(f, c, 0, 3), {0, 0, 1, 0, 0, 0}, 1e-4f, "(0,3)");
}

TEST(BlendTreeFreeformDirectional, B42_SpecVectorsEightChildrenUnityVariant) {
  const auto c = positions({{0, 0}, {0, 1}, {0, 2}, {1, 1}, {-1, 1}, {2, 0}, {-2, 0}, {0, -1}});
  const Fn2D f = blend_weights_freeform_directional;
  expect_weights(w2d(f, c, .5f, 1.5f), {0, .2952f, .3816f, .3232f, 0, 0, 0, 0}, 1e-4f, "(.5,1.5)");
  expect_weights(w2d(f, c, 1.0f, .5f), {.1260f, 0, 0, .6441f, 0, .2298f, 0, 0}, 1e-4f, "(1,.5)");
}

TEST(BlendTreeDirect, B50_UnclampedAndNormalized) {
  const float v[3] = {0.5f, -0.25f, 1.5f};
  float w[3];
  blend_weights_direct(v, 3, false, w);
  EXPECT_EQ(w[0], 0.5f);
  EXPECT_EQ(w[1], -0.25f);
  EXPECT_EQ(w[2], 1.5f);
  blend_weights_direct(v, 3, true, w);
  EXPECT_NEAR(w[0], 0.5f / 1.75f, 1e-7f);
  EXPECT_NEAR(w[1], -0.25f / 1.75f, 1e-7f);
  EXPECT_NEAR(w[2], 1.5f / 1.75f, 1e-7f);
  const float z[2] = {0.0f, 0.0f};
  blend_weights_direct(z, 2, true, w);  // sum 0: left as is
  EXPECT_EQ(w[0], 0.0f);
  EXPECT_EQ(w[1], 0.0f);
}

TEST(ScalarMath, D2_Atan2PolynomialAccuracy) {
  float max_err = 0.0f;
  for (int i = 0; i < 720; ++i) {
    const float a = static_cast<float>(i) * (2.0f * pcmath::kPi / 720.0f) - pcmath::kPi + 0.001f;
    const float y = std::sin(a) * 3.0f;
    const float x = std::cos(a) * 3.0f;
    const float err = std::fabs(pcmath::atan2_f(y, x) - std::atan2(y, x));
    max_err = std::max(max_err, err);
  }
  EXPECT_LT(max_err, 1e-6f);
  EXPECT_EQ(pcmath::atan2_f(0.0f, 0.0f), 0.0f);
  EXPECT_NEAR(pcmath::atan2_f(0.0f, -1.0f), pcmath::kPi, 1e-6f);
  EXPECT_NEAR(pcmath::atan2_f(1.0f, 0.0f), pcmath::kHalfPi, 1e-6f);
}

}  // namespace
}  // namespace posecast::cpu
