// D2 on the GPU: the correctly rounded division and square root of shaders/exact_math.glsl
// (used by the state-machine shader so that CPU and GPU floats agree bit for bit). On devices
// whose `/` and sqrt are already exact (lavapipe) the correction never changes anything, so the
// probe also starts the search from guesses up to 2 ulp off: the search must still end on the
// IEEE result, whatever the device's own rounding.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "vulkan/spirv_shaders.h"
#include "vulkan_test_support.h"

namespace posecast::test {
namespace {

float offset_ulps(float x, int k) {  // k ulp away from x (towards larger magnitude for k > 0)
  return std::bit_cast<float>(static_cast<std::uint32_t>(static_cast<std::int64_t>(std::bit_cast<std::uint32_t>(x)) + k));
}

struct Case {
  std::uint32_t x, y, guess, kind;
};

// Runs exact_math_probe.comp over the cases, returns the result bits.
std::vector<std::uint32_t> run_probe(vk::VulkanContext& ctx, const std::vector<Case>& cases) {
  std::vector<std::uint32_t> out(cases.size(), 0xFFFFFFFFu);
  const VkDeviceSize in_bytes = cases.size() * sizeof(Case), out_bytes = cases.size() * 4;
  constexpr VkBufferUsageFlags kUsage =
      VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT;
  auto in = ctx.create_buffer(in_bytes, kUsage, vk::MemoryKind::kDevice, "probe cases");
  auto res = ctx.create_buffer(out_bytes, kUsage, vk::MemoryKind::kDevice, "probe results");
  auto layout = ctx.create_storage_set_layout(2, "probe");
  EXPECT_TRUE(in.ok() && res.ok() && layout.ok());
  if (!in.ok() || !res.ok() || !layout.ok()) return out;
  auto pool = ctx.create_descriptor_pool(1, 2, "probe");
  auto pl = ctx.create_pipeline_layout(layout.value(), 4, "probe");
  EXPECT_TRUE(pool.ok() && pl.ok());
  if (!pool.ok() || !pl.ok()) return out;
  auto set = ctx.allocate_descriptor_set(pool.value(), layout.value(), "probe");
  auto pipeline = ctx.create_compute_pipeline(pl.value(), vk::spirv::exact_math_probe_code(), "exact_math_probe");
  auto slot = vk::CommandSlot::create(ctx, 0, "probe");
  EXPECT_TRUE(set.ok() && pipeline.ok() && slot.ok());
  if (!set.ok() || !pipeline.ok() || !slot.ok()) return out;
  const VkBuffer buffers[] = {in.value().get(), res.value().get()};
  ctx.write_storage_set(set.value(), buffers);
  EXPECT_TRUE(ctx.upload(in.value(), 0, cases.data(), in_bytes, "probe cases").ok());

  const VkCommandBuffer cb = slot.value().cmd.handle;
  EXPECT_TRUE(slot.value().begin("probe").ok());
  vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.value().get());
  const VkDescriptorSet s = set.value();
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pl.value().get(), 0, 1, &s, 0, nullptr);
  const std::uint32_t count = static_cast<std::uint32_t>(cases.size());
  vkCmdPushConstants(cb, pl.value().get(), VK_SHADER_STAGE_COMPUTE_BIT, 0, 4, &count);
  vkCmdDispatch(cb, (count + 63) / 64, 1, 1);
  vk::memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
                     VK_ACCESS_TRANSFER_READ_BIT);
  EXPECT_TRUE(slot.value().end("probe").ok());
  EXPECT_TRUE(ctx.submit(slot.value().cmd, slot.value().fence, "probe").ok());
  EXPECT_TRUE(ctx.wait_and_reset(slot.value().fence, UINT64_MAX, "probe").ok());
  EXPECT_TRUE(ctx.download(res.value(), 0, out.data(), out_bytes, "probe results").ok());
  return out;
}

// Operands in the range the search covers (|x| in [1e-30, 1e30]), with many near the values
// the state machines divide (times, durations, weights).
std::vector<float> operands(std::mt19937& rng, std::size_t n) {
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::uniform_int_distribution<int> exponent(-60, 60);
  std::vector<float> v;
  for (std::size_t i = 0; i < n; ++i) {
    float x = (1.0f + unit(rng)) * std::ldexp(1.0f, i % 2 ? exponent(rng) : exponent(rng) / 10);
    if (rng() % 3 == 0) x = -x;
    v.push_back(x);
  }
  for (float x : {1.0f, 3.0f, 0.1f, 1.0f / 30.0f, 0.25f, 7.0f, 1e-29f, 9e29f}) v.push_back(x);
  return v;
}

TEST_F(VulkanTest, D2_ExactDivisionAndSqrtEndOnTheIeeeResultFromGuessesTwoUlpOff) {
  std::mt19937 rng(5);
  const std::vector<float> xs = operands(rng, 3000), ys = operands(rng, 3000);
  std::vector<Case> cases;
  std::vector<std::uint32_t> expected;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    const float x = xs[i], y = ys[(i * 7 + 3) % ys.size()];
    const float q = x / y;  // IEEE binary32, round to nearest even (the CPU reference)
    if (!(std::fabs(q) > 1e-29f && std::fabs(q) < 1e29f)) continue;  // outside the search's range
    const float ax = std::fabs(x), r = std::sqrt(ax);
    for (int k = -2; k <= 2; ++k) {
      cases.push_back({std::bit_cast<std::uint32_t>(x), std::bit_cast<std::uint32_t>(y),
                       std::bit_cast<std::uint32_t>(offset_ulps(q, k)), 0u});
      expected.push_back(std::bit_cast<std::uint32_t>(q));
      cases.push_back({std::bit_cast<std::uint32_t>(ax), 0u, std::bit_cast<std::uint32_t>(offset_ulps(r, k)), 1u});
      expected.push_back(std::bit_cast<std::uint32_t>(r));
    }
    // From the device's own operations.
    cases.push_back({std::bit_cast<std::uint32_t>(x), std::bit_cast<std::uint32_t>(y), 0u, 2u});
    expected.push_back(std::bit_cast<std::uint32_t>(q));
    cases.push_back({std::bit_cast<std::uint32_t>(ax), 0u, 0u, 3u});
    expected.push_back(std::bit_cast<std::uint32_t>(r));
  }
  const std::vector<std::uint32_t> got = run_probe(*ctx_, cases);
  ASSERT_EQ(got.size(), expected.size());
  int failures = 0;
  for (std::size_t i = 0; i < got.size() && failures < 10; ++i) {
    if (got[i] == expected[i]) continue;
    ++failures;
    ADD_FAILURE() << "case " << i << " kind " << cases[i].kind << ": x=" << std::bit_cast<float>(cases[i].x)
                  << " y=" << std::bit_cast<float>(cases[i].y) << " guess=" << std::bit_cast<float>(cases[i].guess)
                  << " got " << std::bit_cast<float>(got[i]) << " expected " << std::bit_cast<float>(expected[i]);
  }
}

}  // namespace
}  // namespace posecast::test
