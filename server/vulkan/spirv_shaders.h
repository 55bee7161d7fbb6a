// The compute shaders of shaders/*.comp, compiled at build time (glslangValidator, Vulkan 1.2)
// and embedded as SPIR-V words by cmake/EmbedSpirv.cmake.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace posecast::vk::spirv {

#define POSECAST_SPIRV(name)                 \
  extern const std::uint32_t name[];         \
  extern const std::size_t name##_words;     \
  inline std::span<const std::uint32_t> name##_code() { return {name, name##_words}; }

POSECAST_SPIRV(layout_probe)
POSECAST_SPIRV(exact_math_probe)
POSECAST_SPIRV(pose_sample_blend)
POSECAST_SPIRV(pose_hierarchy)
POSECAST_SPIRV(pose_skinning)
POSECAST_SPIRV(pose_segments)
POSECAST_SPIRV(pose_fused)
POSECAST_SPIRV(pose_one_layer)
POSECAST_SPIRV(pose_float_curves)
POSECAST_SPIRV(sm_apply_writes)
POSECAST_SPIRV(state_machine)

#undef POSECAST_SPIRV

}  // namespace posecast::vk::spirv
