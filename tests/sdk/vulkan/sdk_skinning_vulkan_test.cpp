// The skinning shader's math (client-sdk/shaders/skinning.glsl, run by skinning_check.comp) on
// a Vulkan device against the CPU reference (SkinningJob), on a palette the SDK produced from a
// decoded stream: two units, random vertices, joint indices out of range included.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>

#include "posecast/client/pose_store.h"
#include "posecast/client/skinning.h"
#include "sdk/sdk_test_support.h"
#include "vulkan_test_support.h"

namespace posecast::vk::spirv {
extern const std::uint32_t skinning_check[];
extern const std::size_t skinning_check_words;
}  // namespace posecast::vk::spirv

namespace posecast::client {
namespace {

// skinning_check.comp's vertex record (std430, vec4-aligned).
struct GpuVertex {
  float position[4];
  float normal[4];
  std::uint32_t joints[4];
  float weights[4];
};

class SdkSkinningVulkan : public test::VulkanTest {};

TEST_F(SdkSkinningVulkan, ShaderMatchesTheCpuReferenceOnAStreamedPalette) {
  // A palette as a client has it: two Fox-shaped units streamed in LOCAL, decoded, interpolated.
  const codec::CodecRig rig = testing::fox_like_rig();
  const auto layout = testing::layout_of(rig, Format::kLocal);
  PoseStore store;
  ASSERT_TRUE(store.set_layout(0, codec::serialize_layout(*layout)).ok());
  ASSERT_TRUE(store.set_rig(0, testing::rig_info_of(rig)).ok());
  testing::ServerUnit a(rig, layout, 1), b(rig, layout, 2);
  const float root_a[12] = {1, 0, 0, 50, 0, 1, 0, 0, 0, 0, 1, -20};
  const float root_b[12] = {0, -1, 0, -30, 1, 0, 0, 5, 0, 0, 1, 0};  // turned 90 degrees about z
  for (std::uint64_t t = 1; t <= 5; ++t) {
    ASSERT_TRUE(a.step(t, 1.0f / 30) && b.step(t, 1.0f / 30));
    const PacketView p[] = {{1, 0, a.packet(), a.key(), root_a}, {2, 0, b.packet(), b.key(), root_b}};
    ASSERT_EQ(store.apply(FrameView{t, p, {}}).failed, 0u);
  }
  const std::uint32_t n = rig.joint_count();
  std::vector<Mat34> palette(2 * n);
  SkinInstance inst[2];
  const UnitId units[] = {1, 2};
  ASSERT_TRUE(store.sample_palette(3.5 / 30, units, palette, inst).ok());

  // Random vertices near the rig, weights summing to 1, some joint indices past the palette.
  std::vector<SkinVertex> verts(300);
  std::uint64_t rng = 12345;
  auto uniform = [&rng] {
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return static_cast<float>(rng >> 40) / static_cast<float>(1u << 24);
  };
  for (SkinVertex& v : verts) {
    for (float& x : v.position) x = 100.0f * (uniform() - 0.5f);
    float len = 0;
    for (float& x : v.normal) {
      x = uniform() - 0.5f;
      len += x * x;
    }
    for (float& x : v.normal) x /= std::sqrt(len);
    float sum = 0;
    for (int i = 0; i < 4; ++i) {
      v.joints[i] = static_cast<std::uint32_t>(uniform() * static_cast<float>(n + 3));  // up to n + 2
      v.weights[i] = uniform();
      sum += v.weights[i];
    }
    for (float& w : v.weights) w /= sum;
  }

  // CPU reference.
  std::vector<float> cpu_pos[2], cpu_nrm[2];
  for (int i = 0; i < 2; ++i) {
    cpu_pos[i].resize(verts.size() * 3);
    cpu_nrm[i].resize(verts.size() * 3);
    ASSERT_TRUE((SkinningJob{palette, inst[i], verts, cpu_pos[i], cpu_nrm[i]}).run().ok());
  }

  // GPU: the same buffers (the palette and instances byte for byte as the shader reads them).
  std::vector<GpuVertex> gv(verts.size());
  for (std::size_t i = 0; i < verts.size(); ++i) {
    std::memcpy(gv[i].position, verts[i].position, sizeof verts[i].position);
    std::memcpy(gv[i].normal, verts[i].normal, sizeof verts[i].normal);
    std::memcpy(gv[i].joints, verts[i].joints, sizeof verts[i].joints);
    std::memcpy(gv[i].weights, verts[i].weights, sizeof verts[i].weights);
  }
  const VkBufferUsageFlags storage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
  auto make = [&](VkDeviceSize size, vk::MemoryKind kind, const void* data, const char* what) {
    auto buf = ctx_->create_buffer(size, storage, kind, what);
    EXPECT_TRUE(buf.ok()) << buf.status().message;
    if (data) std::memcpy(buf.value().mapped(), data, size);
    return buf.take();
  };
  const std::size_t out_floats = 2 * verts.size() * 8;
  vk::Buffer b_palette = make(palette.size() * sizeof(Mat34), vk::MemoryKind::kUpload, palette.data(), "palette");
  vk::Buffer b_inst = make(sizeof inst, vk::MemoryKind::kUpload, inst, "instances");
  vk::Buffer b_verts = make(gv.size() * sizeof(GpuVertex), vk::MemoryKind::kUpload, gv.data(), "vertices");
  vk::Buffer b_out = make(out_floats * sizeof(float), vk::MemoryKind::kReadback, nullptr, "outputs");

  auto set_layout = ctx_->create_storage_set_layout(4, "skinning set layout");
  ASSERT_TRUE(set_layout.ok());
  auto pool = ctx_->create_descriptor_pool(1, 4, "skinning pool");
  ASSERT_TRUE(pool.ok());
  auto set = ctx_->allocate_descriptor_set(pool.value(), set_layout.value(), "skinning set");
  ASSERT_TRUE(set.ok());
  const VkBuffer handles[] = {b_palette.get(), b_inst.get(), b_verts.get(), b_out.get()};
  ctx_->write_storage_set(set.value(), handles);
  auto pipeline_layout = ctx_->create_pipeline_layout(set_layout.value(), sizeof(std::uint32_t), "skinning layout");
  ASSERT_TRUE(pipeline_layout.ok());
  auto pipeline = ctx_->create_compute_pipeline(
      pipeline_layout.value(), std::span<const std::uint32_t>(vk::spirv::skinning_check, vk::spirv::skinning_check_words),
      "skinning_check");
  ASSERT_TRUE(pipeline.ok()) << pipeline.status().message;
  auto cmd_pool = ctx_->create_command_pool("skinning commands");
  ASSERT_TRUE(cmd_pool.ok());
  auto cmd = ctx_->allocate_command_buffer(cmd_pool.value(), "skinning commands");
  ASSERT_TRUE(cmd.ok());
  auto fence = ctx_->create_fence("skinning fence");
  ASSERT_TRUE(fence.ok());

  VkCommandBuffer cb = cmd.value().handle;
  VkCommandBufferBeginInfo bi{};
  bi.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  ASSERT_EQ(vkBeginCommandBuffer(cb, &bi), VK_SUCCESS);
  vk::memory_barrier(cb, VK_PIPELINE_STAGE_HOST_BIT, VK_ACCESS_HOST_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                     VK_ACCESS_SHADER_READ_BIT);
  VkDescriptorSet ds = set.value();
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_layout.value().get(), 0, 1, &ds, 0, nullptr);
  vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.value().get());
  const std::uint32_t count = static_cast<std::uint32_t>(verts.size());
  vkCmdPushConstants(cb, pipeline_layout.value().get(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof count, &count);
  vkCmdDispatch(cb, (count + 63) / 64, 2, 1);
  vk::memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_HOST_BIT,
                     VK_ACCESS_HOST_READ_BIT);
  ASSERT_EQ(vkEndCommandBuffer(cb), VK_SUCCESS);
  ASSERT_TRUE(ctx_->submit(cmd.value(), fence.value(), "skinning").ok());
  ASSERT_TRUE(ctx_->wait_and_reset(fence.value(), 10'000'000'000ull, "skinning").ok());
  ASSERT_TRUE(b_out.invalidate().ok());
  const float* gpu = static_cast<const float*>(b_out.mapped());

  // The GPU may contract a * b + c into one rounding (GLSL allows it; the CPU reference is built
  // with -ffp-contract=off): agreement to a few float ulps of the magnitudes involved.
  double worst_pos = 0, worst_nrm = 0;
  for (int i = 0; i < 2; ++i)
    for (std::size_t v = 0; v < verts.size(); ++v) {
      const float* g = gpu + (static_cast<std::size_t>(i) * verts.size() + v) * 8;
      for (int k = 0; k < 3; ++k) {
        const double scale = std::max(1.0, static_cast<double>(std::fabs(cpu_pos[i][v * 3 + static_cast<std::size_t>(k)])));
        worst_pos = std::max(worst_pos, std::fabs(g[k] - cpu_pos[i][v * 3 + static_cast<std::size_t>(k)]) / scale);
        worst_nrm = std::max(worst_nrm, static_cast<double>(std::fabs(g[4 + k] - cpu_nrm[i][v * 3 + static_cast<std::size_t>(k)])));
      }
    }
  EXPECT_LT(worst_pos, 1e-4) << "relative position difference";
  EXPECT_LT(worst_nrm, 1e-4);
  // And the two instances really differ (different roots and palettes).
  EXPECT_GT(std::fabs(cpu_pos[0][0] - cpu_pos[1][0]), 1.0f);
  char note[96];
  std::snprintf(note, sizeof note, "%.3g relative (positions), %.3g (normals)", worst_pos, worst_nrm);
  RecordProperty("worst_difference", note);
}

}  // namespace
}  // namespace posecast::client
