// Pose stage on the GPU vs cpu::evaluate_poses (one thread), Fox rig, one override layer
// blending 2 clips per unit. Prints one JSON object; never fails on timing.
//   posecast_bench_vulkan_pose [units] [ticks] [device selector] [auto|fused|separate]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "core/bake/clip_baker.h"
#include "core/import/gltf_importer.h"
#include "core/runtime/cpu/pose_stage.h"
#include "vulkan/gpu_pose_evaluator.h"

using namespace posecast;

int main(int argc, char** argv) {
  const std::uint32_t units = argc > 1 ? static_cast<std::uint32_t>(std::strtoul(argv[1], nullptr, 10)) : 10000;
  const int ticks = argc > 2 ? std::atoi(argv[2]) : 20;
  vk::ContextOptions options;
  if (argc > 3) options.device_selector = argv[3];
  const std::string passes_arg = argc > 4 ? argv[4] : "auto";
  const vk::PosePasses passes = passes_arg == "fused"      ? vk::PosePasses::kFused
                                : passes_arg == "separate" ? vk::PosePasses::kSeparate
                                                           : vk::PosePasses::kAuto;

  Diagnostics diag;
  GltfAsset asset;
  // POSECAST_SHARED_DIR in the environment overrides the build's (running on another machine).
  const char* shared_env = std::getenv("POSECAST_SHARED_DIR");
  const std::string fox = std::string(shared_env ? shared_env : POSECAST_SHARED_DIR) + "/assets/gltf/Fox/Fox.gltf";
  Rig rig;
  auto baked = std::make_shared<BakedRig>();
  if (!import_gltf(fox, {}, asset, diag)) {
    std::fprintf(stderr, "%s\n", diag.to_string().c_str());
    return 1;
  }
  rig.name = "Fox";
  rig.skeleton = asset.skeleton;
  rig.clips = asset.clips;
  if (!bake_skeleton_and_clips(rig, *baked, diag)) {
    std::fprintf(stderr, "%s\n", diag.to_string().c_str());
    return 1;
  }
  baked::BakedLayer layer{};
  layer.root_machine = layer.mask = layer.synced_layer = layer.first_synced_motion = baked::PC_NONE;
  layer.default_weight = 1.0f;
  layer.blending = baked::LAYER_OVERRIDE;
  layer.max_contributors = 2;
  baked->layers.push_back(layer);
  baked->contributors_per_unit = 2;

  auto ctx = vk::VulkanContext::create(options);
  if (!ctx.ok()) {
    std::fprintf(stderr, "%s\n", ctx.status().message.c_str());
    return 1;
  }
  auto gpu = vk::GpuPoseEvaluator::create(*ctx.value(), baked, units, passes);
  if (!gpu.ok()) {
    std::fprintf(stderr, "%s\n", gpu.status().message.c_str());
    return 1;
  }

  const std::uint32_t joints = baked->joint_count();
  RigInstances r;
  r.rig = baked;
  r.unit_count = units;
  r.contributors.resize(std::size_t{units} * 2);
  r.pose_requests.resize(units);
  r.local_poses.resize(std::size_t{units} * joints);
  r.model_poses.resize(std::size_t{units} * joints);
  r.skinning.resize(std::size_t{units} * joints);
  const std::uint32_t clips = static_cast<std::uint32_t>(baked->clips.size());
  const std::uint32_t readback[] = {0};
  double gpu_ms = 0.0, cpu_ms = 0.0;
  std::vector<double> pass_ms;
  cpu::PoseScratch scratch;
  for (int t = 0; t < ticks; ++t) {
    for (std::uint32_t u = 0; u < units; ++u) {
      const float time = 0.01f * static_cast<float>(t) + 0.001f * static_cast<float>(u % 997);
      const float w = static_cast<float>(u % 100) / 100.0f;
      r.contributors[2 * u] = {u % clips, time, 1.0f - w, 0u};
      r.contributors[2 * u + 1] = {(u + 1) % clips, time, w, 0u};
      r.pose_requests[u] = {2u, 0.0f, 0u, 1.0f};
    }
    auto t0 = std::chrono::steady_clock::now();
    const vk::VkStatus s = gpu.value()->evaluate(r.contributors, r.pose_requests, readback);
    auto t1 = std::chrono::steady_clock::now();
    if (!s.ok()) {
      std::fprintf(stderr, "%s\n", s.message.c_str());
      return 1;
    }
    cpu::evaluate_poses(r, 0, units, scratch);
    auto t2 = std::chrono::steady_clock::now();
    if (t == 0) continue;  // warm-up
    gpu_ms += std::chrono::duration<double, std::milli>(t1 - t0).count();
    cpu_ms += std::chrono::duration<double, std::milli>(t2 - t1).count();
    const auto& timings = gpu.value()->timings();
    pass_ms.resize(timings.size(), 0.0);
    for (std::size_t i = 0; i < timings.size(); ++i) pass_ms[i] += timings[i].ms;
  }
  const double n = std::max(1, ticks - 1);
  std::printf("{\"device\": \"%s\", \"passes_mode\": \"%s\", \"units\": %u, \"joints\": %u, \"gpu_ms_per_tick\": %.3f, "
              "\"gpu_joints_per_second\": %.0f, \"cpu_1thread_ms_per_tick\": %.3f, \"passes\": {",
              ctx.value()->info().name.c_str(), gpu.value()->fused() ? "fused" : "separate", units, joints, gpu_ms / n,
              static_cast<double>(units) * joints / (gpu_ms / n) * 1e3, cpu_ms / n);
  const auto& timings = gpu.value()->timings();
  for (std::size_t i = 0; i < timings.size(); ++i) {
    std::printf("%s\"%s\": %.3f", i ? ", " : "", timings[i].name, pass_ms[i] / n);
  }
  std::printf("}}\n");
  return 0;
}
