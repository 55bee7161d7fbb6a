#include "vulkan/gpu_state_machine.h"

namespace posecast::vk {

// Milestone placeholder: the shader port lands in the next commit; until then creating the GPU
// stage fails, and the backend falls back (StateMachineStage::kCpu is the default).
VkExpected<std::unique_ptr<GpuStateMachine>> GpuStateMachine::create(VulkanContext&, std::shared_ptr<const BakedRig>,
                                                                     std::uint32_t, const Buffer&, const Buffer&) {
  return VkStatus::failure(VK_ERROR_FEATURE_NOT_PRESENT, "GPU state-machine stage not built yet");
}
GpuStateMachine::~GpuStateMachine() = default;
VkStatus GpuStateMachine::upload_state(std::span<const std::uint32_t>, std::span<const baked::LayerState>) { return {}; }
VkStatus GpuStateMachine::download_state(std::span<std::uint32_t>, std::span<baked::LayerState>,
                                         std::span<baked::Contributor>, std::span<baked::LayerPoseRequest>) {
  return {};
}
VkStatus GpuStateMachine::prepare(std::span<const ParameterWrite>, std::span<const LayerWeightWrite>, float, bool) {
  return {};
}
void GpuStateMachine::record(VkCommandBuffer) {}
VkStatus GpuStateMachine::finish(std::vector<baked::FiredEvent>&) { return {}; }
void GpuStateMachine::copy_state(std::span<std::uint32_t>, std::span<baked::LayerState>, std::span<baked::Contributor>,
                                 std::span<baked::LayerPoseRequest>) const {}

}  // namespace posecast::vk
