// Device enumeration and selection, context creation with validation, RAII resources, and a
// copy round trip under the validation layer.
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "vulkan/spirv_shaders.h"
#include "vulkan/vulkan_context.h"
#include "vulkan_test_support.h"

namespace posecast {
namespace {

using test::VulkanTest;

vk::DeviceInfo fake(std::uint32_t index, const char* name, VkPhysicalDeviceType type) {
  vk::DeviceInfo d;
  d.index = index;
  d.name = name;
  d.type = type;
  d.has_compute_queue = true;
  d.supports_vulkan_1_2 = true;
  return d;
}

TEST(VulkanSelect, PrefersDiscreteThenIntegratedThenCpu) {
  std::vector<vk::DeviceInfo> infos = {fake(0, "llvmpipe (LLVM 15.0.6, 256 bits)", VK_PHYSICAL_DEVICE_TYPE_CPU),
                                       fake(1, "Intel UHD 630", VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU),
                                       fake(2, "NVIDIA H100 PCIe", VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU)};
  EXPECT_EQ(vk::select_device(infos, "", nullptr), 2u);
  infos.pop_back();
  EXPECT_EQ(vk::select_device(infos, "", nullptr), 1u);
  infos.pop_back();
  EXPECT_EQ(vk::select_device(infos, "", nullptr), 0u);  // lavapipe when nothing else exists
}

TEST(VulkanSelect, SelectorByIndexOrNameSubstring) {
  std::vector<vk::DeviceInfo> infos = {fake(0, "llvmpipe (LLVM 15.0.6, 256 bits)", VK_PHYSICAL_DEVICE_TYPE_CPU),
                                       fake(1, "NVIDIA H100 PCIe", VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU)};
  EXPECT_EQ(vk::select_device(infos, "0", nullptr), 0u);
  EXPECT_EQ(vk::select_device(infos, "LLVMpipe", nullptr), 0u);
  EXPECT_EQ(vk::select_device(infos, "h100", nullptr), 1u);
  std::string why;
  EXPECT_FALSE(vk::select_device(infos, "7", &why).has_value());
  EXPECT_NE(why.find("out of range"), std::string::npos) << why;
  EXPECT_FALSE(vk::select_device(infos, "radeon", &why).has_value());
  EXPECT_NE(why.find("radeon"), std::string::npos) << why;
  infos[1].supports_vulkan_1_2 = false;
  EXPECT_FALSE(vk::select_device(infos, "h100", &why).has_value());
  EXPECT_EQ(vk::select_device(infos, "", nullptr), 0u);
  EXPECT_FALSE(vk::select_device({}, "", &why).has_value());
}

TEST_F(VulkanTest, CreatesDeviceWithComputeQueue) {
  EXPECT_NE(ctx_->device(), VK_NULL_HANDLE);
  EXPECT_NE(ctx_->queue(), VK_NULL_HANDLE);
  EXPECT_TRUE(ctx_->info().has_compute_queue);
  EXPECT_GE(ctx_->info().api_version, static_cast<std::uint32_t>(VK_API_VERSION_1_2));
  // When the Khronos layer is installed (CI and this machine) it must be on, so that "validation
  // clean" in the other tests means something.
  EXPECT_EQ(ctx_->validation_enabled(), vk::validation_layer_available());
}

TEST_F(VulkanTest, UnknownSelectorIsAnErrorValue) {
  vk::ContextOptions options;
  options.device_selector = "no-such-device-name";
  auto created = vk::VulkanContext::create(options);
  ASSERT_FALSE(created.ok());
  EXPECT_NE(created.status().message.find("no-such-device-name"), std::string::npos) << created.status().message;
}

// Uploads `seed`-derived data, copies it on the GPU into host-visible memory through a command
// buffer of its own and checks what the host reads after the fence's wait.
void copy_round_trip(vk::VulkanContext& ctx, std::uint32_t seed) {
  std::vector<std::uint32_t> data(1000);
  const VkDeviceSize bytes = data.size() * sizeof(std::uint32_t);
  auto device = ctx.create_buffer(bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
                                  vk::MemoryKind::kDevice, "test device");
  ASSERT_TRUE(device.ok()) << device.status().message;
  auto readback = ctx.create_buffer(bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, vk::MemoryKind::kReadback, "test rb");
  ASSERT_TRUE(readback.ok()) << readback.status().message;

  auto pool = ctx.create_command_pool("test");
  ASSERT_TRUE(pool.ok());
  auto cmd = ctx.allocate_command_buffer(pool.value(), "test");
  ASSERT_TRUE(cmd.ok());
  auto fence = ctx.create_fence("test");
  ASSERT_TRUE(fence.ok());
  // Twice through the same fence, with new data (a wait that returned early would read the
  // last round's): the second wait has the first's time to predict its end from.
  for (std::uint32_t round = 0; round < 2; ++round) {
    for (std::uint32_t i = 0; i < data.size(); ++i) data[i] = (i + seed + round * 1000u) * 2654435761u;
    ASSERT_TRUE(ctx.upload(device.value(), 0, data.data(), bytes, "test upload").ok());
    ASSERT_EQ(vkResetCommandBuffer(cmd.value().handle, 0), VK_SUCCESS);
    VkCommandBufferBeginInfo bi{};
    bi.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
    ASSERT_EQ(vkBeginCommandBuffer(cmd.value().handle, &bi), VK_SUCCESS);
    VkBufferCopy region{0, 0, bytes};
    vkCmdCopyBuffer(cmd.value().handle, device.value().get(), readback.value().get(), 1, &region);
    VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, VK_ACCESS_TRANSFER_WRITE_BIT, VK_ACCESS_HOST_READ_BIT};
    vkCmdPipelineBarrier(cmd.value().handle, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &b, 0,
                         nullptr, 0, nullptr);
    ASSERT_EQ(vkEndCommandBuffer(cmd.value().handle), VK_SUCCESS);
    ASSERT_TRUE(ctx.submit(cmd.value(), fence.value(), "test").ok());
    ASSERT_TRUE(ctx.wait_and_reset(fence.value(), UINT64_MAX, "test").ok());
    ASSERT_EQ(vkGetFenceStatus(ctx.device(), fence.value().get()), VK_NOT_READY) << "the wait resets the fence";
    ASSERT_TRUE(readback.value().invalidate().ok());
    EXPECT_EQ(std::memcmp(readback.value().mapped(), data.data(), bytes), 0) << "seed " << seed << " round " << round;
  }
}

TEST_F(VulkanTest, UploadAndCopyRoundTrip) { copy_round_trip(*ctx_, 0); }

// ContextOptions::fence_poll_us: -1 takes POSECAST_VULKAN_FENCE_POLL_US, else polls on GPUs only
// (a poll on a CPU device takes a core from its own threads); an explicit value wins.
TEST_F(VulkanTest, FencePollWindowByDeviceTypeOptionAndEnvironment) {
  const bool cpu_device = ctx_->info().type == VK_PHYSICAL_DEVICE_TYPE_CPU;
  auto window = [](std::int32_t option) -> std::uint32_t {
    vk::ContextOptions o;
    o.fence_poll_us = option;
    auto c = vk::VulkanContext::create(o);
    EXPECT_TRUE(c.ok()) << c.status().message;
    return c.ok() ? c.value()->fence_poll_us() : 12345u;
  };
  {
    test::ScopedEnv unset("POSECAST_VULKAN_FENCE_POLL_US", "");
    EXPECT_EQ(window(vk::ContextOptions::kAutoFencePoll),
              cpu_device ? 0u : static_cast<std::uint32_t>(vk::ContextOptions::kDefaultFencePollUs));
    EXPECT_EQ(window(250), 250u);
    EXPECT_EQ(window(0), 0u);
    EXPECT_EQ(window(1000000), 100000u) << "at most 0.1 s";
  }
  test::ScopedEnv env("POSECAST_VULKAN_FENCE_POLL_US", "120");
  EXPECT_EQ(window(vk::ContextOptions::kAutoFencePoll), 120u);
  EXPECT_EQ(window(0), 0u) << "an explicit option wins over the environment";
}

// With polling on, each wait still returns only once the GPU's work is done and the fence reset:
// windows from 1 us (the poll runs out and the wait blocks) to 50 ms (the copy ends within it).
TEST_F(VulkanTest, PolledFenceWaitsSeeTheWorkDone) {
  for (std::int32_t us : {1, 200, 50000}) {
    vk::ContextOptions o;
    o.validation = true;
    o.fence_poll_us = us;
    auto c = vk::VulkanContext::create(o);
    ASSERT_TRUE(c.ok()) << c.status().message;
    ASSERT_EQ(c.value()->fence_poll_us(), static_cast<std::uint32_t>(us));
    for (std::uint32_t seed = 1; seed <= 3; ++seed) copy_round_trip(*c.value(), seed * 7u + static_cast<std::uint32_t>(us));
    EXPECT_TRUE(c.value()->validation_messages().empty());
  }
}

TEST_F(VulkanTest, EmbeddedShadersBuildPipelines) {
  auto layout = ctx_->create_storage_set_layout(22, "test");  // pose_common.glsl: bindings 0..21
  ASSERT_TRUE(layout.ok());
  auto pl = ctx_->create_pipeline_layout(layout.value(), 44, "test");  // its push constants
  ASSERT_TRUE(pl.ok());
  for (auto code : {vk::spirv::pose_segments_code(), vk::spirv::pose_sample_blend_code(),
                    vk::spirv::pose_hierarchy_code(), vk::spirv::pose_skinning_code(),
                    vk::spirv::pose_one_layer_code()}) {
    ASSERT_GT(code.size(), 5u);
    EXPECT_EQ(code[0], 0x07230203u);  // SPIR-V magic
    auto p = ctx_->create_compute_pipeline(pl.value(), code, "test");
    EXPECT_TRUE(p.ok()) << p.status().message;
  }
  auto q = ctx_->create_timestamp_pool(4, "test");
  EXPECT_TRUE(q.ok());
}

// The validation layer must actually report misuse, otherwise "no messages" proves nothing.
TEST_F(VulkanTest, ValidationCatchesMisuse) {
  if (!ctx_->validation_enabled()) GTEST_SKIP() << "validation layer not installed";
  auto buffer = ctx_->create_buffer(64, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, vk::MemoryKind::kDevice, "misuse");
  ASSERT_TRUE(buffer.ok());
  auto pool = ctx_->create_command_pool("misuse");
  ASSERT_TRUE(pool.ok());
  auto cmd = ctx_->allocate_command_buffer(pool.value(), "misuse");
  ASSERT_TRUE(cmd.ok());
  VkCommandBufferBeginInfo bi{};
  bi.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
  ASSERT_EQ(vkBeginCommandBuffer(cmd.value().handle, &bi), VK_SUCCESS);
  // Fill needs TRANSFER_DST usage: a validation error (recorded, never submitted).
  vkCmdFillBuffer(cmd.value().handle, buffer.value().get(), 0, 64, 0u);
  ASSERT_EQ(vkEndCommandBuffer(cmd.value().handle), VK_SUCCESS);
  EXPECT_FALSE(ctx_->validation_messages().empty());
  ctx_->clear_validation_messages();
}

}  // namespace
}  // namespace posecast
