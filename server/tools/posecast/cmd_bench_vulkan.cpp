// posecast bench vulkan --workload dense64|fox --units N [--state-machines-only] [--json]
//
// A World on the Vulkan backend (state machines and poses on the GPU, Readback::kEvents: only
// the fired events come back, as for a server with no subscriber) ticked at 30 Hz for --seconds,
// driven by the randomized parameter script. Prints wall ms per tick, joints per second, the GPU
// time of each pass (timestamp queries) and the bytes each pass must read and write per tick with
// the time that takes at --bandwidth GB/s (the roofline; H100 HBM3 ~3350; bytes that cross the
// host link, the parameter writes and read-back poses, at --link-bandwidth). --compare-cpu also
// runs the same world on the CPU backend (all cores) and prints the ratio.
//   dense64: the 64-joint synthetic rig of `bench cpu` with a controller: a 1D blend tree of two
//            clips (the CPU benchmark's workload) and a second tree state reached by transitions.
//   fox:     assets/fox/rig.json (24 joints, 1D blend tree Walk/Run, Survey state).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "commands.h"

#ifdef POSECAST_WITH_VULKAN
#include "core/import/rig_loader.h"
#include "core/runtime/cpu/cpu_backend.h"
#include "core/runtime/world.h"
#include "core/workloads/pose_workloads.h"
#include "vulkan/gpu_state_machine.h"
#include "vulkan/parity.h"
#include "vulkan/vulkan_backend.h"
#endif

namespace posecast::tool {

#ifndef POSECAST_WITH_VULKAN
void add_bench_vulkan_command(CLI::App* bench, int& exit_code) {
  bench->add_subcommand("vulkan", "Vulkan backend (needs POSECAST_WITH_VULKAN)")->callback([&exit_code] {
    std::fprintf(stderr, "posecast bench vulkan: built without Vulkan (POSECAST_WITH_VULKAN=OFF)\n");
    exit_code = 2;
  });
}
#else
namespace {

struct VulkanBenchOptions {
  std::string workload = "dense64";
  std::uint32_t units = 10000;
  double seconds = 3.0;
  // Ticks before measuring: allocation, first upload, pipeline caches, and the GPU's clocks, which
  // idle during the host's set-up (an H100 at 345 MHz) and need ~0.5 s under load to reach boost.
  double warmup_seconds = 1.0;
  bool state_machines_only = false;
  bool json = false;
  bool compare_cpu = false;
  bool serial = false;  // no host/GPU overlap: the host writes, then the tick runs
  bool no_writes = false;  // measured ticks write no parameters (the GPU's own time per tick)
  std::uint32_t subscribed = 0;  // units 0..subscribed-1 have their poses read back every tick
  // "every": every unit's pose evaluated every tick (the pose pass's own measure); "read": as a
  // server, where a rig's poses are memoryless, only the subscribed units' (evaluates_read_units_only).
  std::string poses = "every";
  std::string pose_passes = "auto";  // VulkanBackendOptions::pose_passes: auto | fused | separate
  unsigned readback_threads = 0;  // VulkanBackendOptions::readback_threads
  std::int32_t fence_poll_us = -1;  // VulkanBackendOptions::fence_poll_us (-1: auto)
  bool shader_stats = false;  // print the driver's statistics of each pipeline (registers, spills, ...)
  std::uint32_t churn = 0;  // after the measurement: ticks that each create and destroy this many units
  std::string device;
  double bandwidth_gbs = 3350.0;
  double link_gbs = 64.0;  // PCIe 5.0 x16, one direction
  std::string fox_manifest = repo_file("assets/fox/rig.json");
};

// dense64 with a controller: Move = 1D tree (clip0, clip1) on "blend"; Other = 1D tree (clip2,
// clip3); Move -> Other when blend > 1.6, back when blend < 0.
std::shared_ptr<const BakedRig> dense64_with_controller(Diagnostics& diag) {
  Rig rig = workloads::dense64_rig();
  Controller& c = rig.controller;
  c.name = "dense64";
  Parameter blend;
  blend.name = "blend";
  blend.type = ParameterType::kFloat;
  blend.default_float = 0.5f;
  c.parameters.push_back(blend);
  auto tree = [](const std::string& a, const std::string& b) {
    auto t = std::make_shared<BlendTree>();
    t->type = BlendTreeType::kSimple1D;
    t->parameter = "blend";
    ChildMotion ca, cb;
    ca.motion.clip = a;
    ca.threshold = 0.0f;
    cb.motion.clip = b;
    cb.threshold = 1.0f;
    t->children = {ca, cb};
    return t;
  };
  State move;
  move.name = "Move";
  move.motion.tree = tree("clip0", "clip1");
  State other;
  other.name = "Other";
  other.motion.tree = tree("clip2", "clip3");
  StateTransition to_other;
  to_other.target = {TransitionTarget::Kind::kState, "Other"};
  to_other.conditions.push_back({ConditionMode::kGreater, "blend", 1.6f});
  to_other.duration = 0.25f;
  move.transitions.push_back(to_other);
  StateTransition to_move;
  to_move.target = {TransitionTarget::Kind::kState, "Move"};
  to_move.conditions.push_back({ConditionMode::kLess, "blend", 0.0f});
  to_move.duration = 0.25f;
  other.transitions.push_back(to_move);
  Layer base;
  base.name = "Base";
  base.state_machine.name = "Base";
  base.state_machine.states = {move, other};
  base.state_machine.default_state = "Move";
  c.layers.push_back(base);
  return bake_rig(rig, diag);
}

struct PassTotals {
  double ms = 0.0;
  std::uint64_t samples = 0;
};

// Bytes a pass must move per tick (what the data layout forces, not what caches save): per-unit
// state and poses; the rig's baked clips and controller are shared by all units and cache-resident.
struct PassBytes {
  double read = 0.0, written = 0.0;
  double link = 0.0;  // of those, bytes that cross the host link (PCIe): its own, lower ceiling
};
// Whether the pose passes skip reading last tick's local pose (sample_blend_joint): layer 0 is an
// override layer without mask whose states all write defaults (L6), so it overwrites every property.
// Otherwise the bench counts the read for every joint (an upper bound).
bool layer0_overwrites_every_joint(const BakedRig& rig) {
  if (rig.layers.empty()) return false;
  const baked::BakedLayer& l0 = rig.layers[0];
  if (l0.blending == baked::LAYER_ADDITIVE || l0.mask != baked::PC_NONE) return false;
  for (const baked::BakedState& s : rig.states)
    if (s.layer == 0 && (s.flags & baked::STATE_WRITE_DEFAULTS) == 0u) return false;
  return true;
}

// read_units_only: the pose passes (segments and fused, or the separate ones) evaluate only the
// subscribed units (VulkanBackend::poses_of_read_units_only), reading every unit's flag in
// matrix_units (counted for the fused pass, which reads them in either mode).
std::map<std::string, PassBytes> pass_bytes(const BakedRig& rig, const vk::StateMachineShape& sm_shape,
                                            std::uint32_t units, std::uint32_t subscribed, double writes_per_tick,
                                            double events_per_tick, bool segments_pass, bool read_units_only) {
  const double all = units, j = rig.joint_count(), l = static_cast<double>(rig.layers.size());
  const double sub = subscribed;
  const double p = static_cast<double>(rig.parameters.size());
  const double slots = rig.contributors_per_unit, children = static_cast<double>(rig.blend_children.size());
  const double pose = sizeof(baked::PoseTransform), mat = sizeof(baked::Mat3x4);
  std::map<std::string, PassBytes> m;
  // upload: apply_writes reads the (index, bits) pairs from host-visible memory, over the link.
  m["upload"] = {writes_per_tick * 8.0, writes_per_tick * 4.0, writes_per_tick * 8.0};
  // state_machine: parameters in/out, layer states in/out, consumed triggers and blend weights
  // (scratch, where the shader keeps them in device memory: StateMachineShape), contributors (all
  // slots, upper bound) and pose requests, plus the compact event list, which it writes across the
  // link into host-visible memory (the tick's events and their ranks).
  const double scratch = (sm_shape.private_consumed_words > 0 ? 0.0 : p * 4) +
                         (sm_shape.private_weights > 0 ? 0.0 : children * 4);
  const double event_bytes = events_per_tick * (sizeof(baked::FiredEvent) + 4);
  m["state_machine"] = {all * (p * 4 + l * sizeof(baked::LayerState) + scratch),
                        all * (p * 4 + l * sizeof(baked::LayerState) + scratch + slots * sizeof(baked::Contributor) +
                               l * sizeof(baked::LayerPoseRequest)) +
                            event_bytes,
                        event_bytes};
  const double u = read_units_only ? sub : all;  // units whose poses the pose passes evaluate
  const double flags = all * 4.0;  // matrix_units: one uint per unit, read by the fused pass's groups
  const double previous_pose = layer0_overwrites_every_joint(rig) ? 0.0 : u * j * pose;  // L6 pass-through
  m["sample_blend"] = {u * (slots * sizeof(baked::Contributor) + l * sizeof(baked::LayerPoseRequest)) + previous_pose,
                       u * j * pose};
  m["hierarchy"] = {u * j * pose, u * j * mat};
  m["skinning"] = {u * j * mat, u * j * mat};
  // segments: one 16-byte entry per (unit, contributor slot, time group), written, then read by pose.
  double groups = 1.0;
  for (const baked::BakedClip& c : rig.clips) groups = std::max(groups, static_cast<double>(c.time_group_count));
  const double segments = segments_pass ? u * slots * groups * 16.0 : 0.0;
  m["segments"] = {u * (slots * sizeof(baked::Contributor) + l * sizeof(baked::LayerPoseRequest)) +
                        (read_units_only ? flags : 0.0),
                    segments};
  // The fused pass: last tick's local pose in where needed, the segments; local pose out, and the
  // model and skinning matrices of the units read back (the others' stay on the chip).
  m["pose"] = {u * (slots * sizeof(baked::Contributor) + l * sizeof(baked::LayerPoseRequest)) + previous_pose + segments +
                   flags,
               u * j * pose + sub * j * 2 * mat};
  // The subscribed units' local, model and skinning poses, device -> host-visible memory.
  m["readback"] = {sub * j * (pose + 2 * mat), sub * j * (pose + 2 * mat), sub * j * (pose + 2 * mat)};
  return m;
}

// The time the pass's bytes take at the device's memory bandwidth, or over the host link where
// that is longer.
double roofline_ms(const PassBytes& b, const VulkanBenchOptions& o) {
  return std::max((b.read + b.written) / (o.bandwidth_gbs * 1e9), b.link / (o.link_gbs * 1e9)) * 1e3;
}

int run_vulkan_bench(const VulkanBenchOptions& o) {
  Diagnostics diag;
  std::shared_ptr<const BakedRig> rig;
  if (o.workload == "dense64") {
    rig = dense64_with_controller(diag);
  } else {
    Rig r;
    if (load_rig(o.fox_manifest, r, diag)) rig = bake_rig(r, diag);
  }
  if (!rig) {
    std::cerr << diag.to_string();
    return 1;
  }
  if (o.units == 0) {
    std::cerr << "--units must be >= 1\n";
    return 2;
  }
  vk::VulkanBackendOptions bo;
  bo.device_selector = o.device;
  bo.readback = vk::Readback::kEvents;
  bo.evaluate_poses = !o.state_machines_only;
  bo.shader_statistics = o.shader_stats;
  bo.fence_poll_us = o.fence_poll_us;
  bo.readback_threads = o.readback_threads;
  bo.evaluate_every_pose = o.poses == "every";
  bo.pose_passes = o.pose_passes == "fused"      ? vk::PosePasses::kFused
                   : o.pose_passes == "separate" ? vk::PosePasses::kSeparate
                                                 : vk::PosePasses::kAuto;
  std::string fallback_log;
  bo.log = [&fallback_log](const std::string& line) { fallback_log += line + "\n"; };
  auto created = vk::VulkanBackend::create(bo);
  if (!created.ok()) {
    std::cerr << "posecast bench vulkan: " << created.status().message << "\n";
    return 1;
  }
  std::unique_ptr<vk::VulkanBackend> backend = created.take();
  vk::VulkanBackend* vb = backend.get();
  const vk::DeviceInfo device = vb->context().info();
  const std::uint32_t fence_poll_us = vb->context().fence_poll_us();
  const auto limits = vb->context().limits();

  constexpr float kDt = 1.0f / 30.0f;
  World world(WorldOptions{1});
  const RigId id = world.add_rig(rig);
  std::vector<UnitId> units;
  units.reserve(o.units);
  world.reserve_units(id, o.units + o.churn);  // --churn creates before it destroys
  for (std::uint32_t i = 0; i < o.units; ++i) units.push_back(world.create_unit(id));
  const float script_seconds = static_cast<float>(o.seconds) * 4.0f + 600.0f;  // covers warm-up and slow devices
  ScriptPlayer player(parity::randomized_script(*rig, o.units, script_seconds, 7), units);
  const std::uint32_t subscribed = o.state_machines_only ? 0 : std::min(o.subscribed, o.units);  // no poses to read
  {
    std::vector<std::uint32_t> slots(subscribed);  // units were created in slot order
    for (std::uint32_t i = 0; i < subscribed; ++i) slots[i] = i;
    vb->subscribe(0, slots);
  }
  world.set_backend(std::move(backend));

  using clk = std::chrono::steady_clock;
  double clock = 0.0;
  std::uint64_t writes = 0, events = 0;
  // Double buffered, as a game server drives it: while the GPU runs tick N the host produces the
  // parameter writes of tick N+1 (World::begin_tick / finish_tick). --serial: writes, then tick.
  bool script_on = true;
  auto script = [&](World& w, ScriptPlayer& pl) {
    if (!script_on) return;
    const std::size_t queued = w.data().rigs[0].pending_writes.size();
    pl.apply(w, static_cast<float>(clock));
    writes += w.data().rigs[0].pending_writes.size() - queued;
  };
  // Host time per tick by step (finish_tick includes waiting for the GPU): where wall time goes
  // once the GPU is faster than the host.
  struct HostTimes {
    double script = 0.0, begin = 0.0, finish = 0.0;
  } host;
  auto since = [](clk::time_point t) { return std::chrono::duration<double, std::milli>(clk::now() - t).count(); };
  auto timed_script = [&](World& w, ScriptPlayer& pl) {
    const auto t = clk::now();
    script(w, pl);
    host.script += since(t);
  };
  auto tick = [&](World& w, ScriptPlayer& pl) {
    if (o.serial) timed_script(w, pl);
    auto t = clk::now();
    w.begin_tick(kDt);
    host.begin += since(t);
    clock += kDt;
    if (!o.serial) timed_script(w, pl);
    t = clk::now();
    w.finish_tick();
    host.finish += since(t);
    events += w.data().rigs[0].fired.size();
  };
  script(world, player);  // the writes of the first tick
  const auto warm_end = clk::now() + std::chrono::duration_cast<clk::duration>(std::chrono::duration<double>(o.warmup_seconds));
  std::uint64_t warm = 0;
  while (clk::now() < warm_end || warm < 3) {
    tick(world, player);
    ++warm;
  }
  if (vb->fell_back()) {
    std::cerr << "posecast bench vulkan: the backend fell back to the CPU: " << vb->fallback_reason() << "\n"
              << "(device " << device.name << ", maxStorageBufferRange " << limits.maxStorageBufferRange << " bytes)\n";
    return 1;
  }
  writes = events = 0;
  host = HostTimes{};
  // --no-writes: parameters stay as the warm-up left them; every unit's state machine, sampling
  // and blending still run each tick, so the tick is as long as the GPU takes.
  if (o.no_writes) script_on = false;
  std::map<std::string, PassTotals> passes;
  std::vector<std::string> order;
  std::uint64_t ticks = 0;
  // Submission to GPU start, the GPU's span, GPU end to the host's return (calibrated clocks).
  vk::SubmissionLatency latency_sum;
  std::uint64_t latency_samples = 0;
  const auto t0 = clk::now();
  double elapsed = 0.0;
  while (elapsed < o.seconds || ticks < 3) {
    tick(world, player);
    ++ticks;
    for (const vk::PassTiming& t : vb->timings(0)) {
      if (!passes.count(t.name)) order.push_back(t.name);
      passes[t.name].ms += t.ms;
      ++passes[t.name].samples;
    }
    if (const std::optional<vk::SubmissionLatency> l = vb->submission_latency(0)) {
      latency_sum.to_gpu_start += l->to_gpu_start;
      latency_sum.gpu_span += l->gpu_span;
      latency_sum.after_gpu_end += l->after_gpu_end;
      ++latency_samples;
    }
    elapsed = std::chrono::duration<double>(clk::now() - t0).count();
  }
  if (vb->fell_back()) {
    std::cerr << "posecast bench vulkan: the backend fell back to the CPU: " << vb->fallback_reason() << "\n";
    return 1;
  }
  const double ms_per_tick = elapsed * 1000.0 / static_cast<double>(ticks);
  const double joints = rig->joint_count();
  const double joints_per_second = o.state_machines_only ? 0.0 : o.units * joints * static_cast<double>(ticks) / elapsed;
  double gpu_ms = 0.0;
  for (const auto& [name, p] : passes) gpu_ms += p.ms / static_cast<double>(std::max<std::uint64_t>(p.samples, 1));
  const double writes_per_tick = static_cast<double>(writes) / static_cast<double>(ticks);
  const double events_per_tick = static_cast<double>(events) / static_cast<double>(ticks);
  // The state-machine shader's specialization (the backend's own call: features, scratch).
  const vk::StateMachineShape sm_shape = vk::state_machine_shape(*rig);
  const bool read_units_only = vb->poses_of_read_units_only(0);
  const auto bytes = pass_bytes(*rig, sm_shape, o.units, subscribed, writes_per_tick, events_per_tick,
                                passes.count("segments") > 0, read_units_only);
  // One entry per pipeline name (a rig's pipelines may be created more than once).
  std::vector<vk::PipelineStatistics> stats;
  for (const vk::PipelineStatistics& ps : vb->context().shader_statistics()) {
    auto same = [&](const vk::PipelineStatistics& x) { return x.pipeline == ps.pipeline; };
    if (std::find_if(stats.begin(), stats.end(), same) == stats.end()) stats.push_back(ps);
  }

  const HostTimes measured_host = host;  // before --churn and --compare-cpu tick more

  // --churn K: a server spawning and despawning: before each tick the host creates K units and
  // destroys K others at random (World::create_unit / destroy_unit), for --seconds.
  struct Churn {
    std::uint64_t ticks = 0;
    double edit_ms = 0.0, tick_ms = 0.0;
    vk::VulkanBackend::Stats before, after;
  } churn;
  if (o.churn > 0) {
    std::mt19937_64 rng(11);
    std::vector<UnitId> alive = units;
    churn.before = vb->stats();
    const auto c0 = clk::now();
    double ce = 0.0;
    while (ce < o.seconds || churn.ticks < 3) {
      auto t = clk::now();
      for (std::uint32_t k = 0; k < o.churn; ++k) alive.push_back(world.create_unit(id));
      for (std::uint32_t k = 0; k < o.churn; ++k) {
        const std::size_t i = rng() % alive.size();
        world.destroy_unit(alive[i]);
        alive[i] = alive.back();
        alive.pop_back();
      }
      churn.edit_ms += since(t);
      t = clk::now();
      tick(world, player);
      churn.tick_ms += since(t);
      ++churn.ticks;
      ce = std::chrono::duration<double>(clk::now() - c0).count();
    }
    churn.after = vb->stats();
    if (vb->fell_back()) {
      std::cerr << "posecast bench vulkan: the backend fell back to the CPU during --churn: " << vb->fallback_reason()
                << "\n";
      return 1;
    }
  }
  const std::uint32_t fused_workgroups = vb->fused_workgroup_cap(0);  // 0: separate passes or one per group
  const vk::VulkanBackend::PosePassForm pose_form = vb->pose_pass_form(0);
  const std::uint32_t sm_local_size = vb->state_machine_local_size();  // 0: state machines on the CPU
  double cpu_ms = 0.0;
  unsigned cpu_threads = 0;
  bool cpu_read_units_only = false;  // CpuBackend::poses_of_read_units_only of the CPU world's rig
  if (o.compare_cpu) {
    World cw(WorldOptions{0});
    // --poses read: the CPU backend too evaluates only the subscribed units' poses where the rig's
    // are memoryless (CpuBackendOptions::poses_of_read_units_only), as posecastd --cpu-poses streamed.
    auto cpu_backend = std::make_unique<CpuBackend>(CpuBackendOptions{0, o.poses == "read"});
    const CpuBackend* cb = cpu_backend.get();
    cw.set_backend(std::move(cpu_backend));
    const RigId cid = cw.add_rig(rig);
    cpu_read_units_only = cb->poses_of_read_units_only(cw.data().rigs[cid]);
    std::vector<UnitId> cu;
    cw.reserve_units(cid, o.units);
    for (std::uint32_t i = 0; i < o.units; ++i) cu.push_back(cw.create_unit(cid));
    cw.read_poses_of(std::span<const UnitId>(cu.data(), subscribed));
    ScriptPlayer cp(parity::randomized_script(*rig, o.units, script_seconds, 7), cu);
    cpu_threads = std::thread::hardware_concurrency();
    clock = 0.0;
    script_on = true;
    script(cw, cp);
    for (int i = 0; i < 3; ++i) tick(cw, cp);
    script_on = !o.no_writes;
    std::uint64_t cticks = 0;
    const auto c0 = clk::now();
    double ce = 0.0;
    while (ce < o.seconds || cticks < 3) {
      tick(cw, cp);
      ++cticks;
      ce = std::chrono::duration<double>(clk::now() - c0).count();
    }
    cpu_ms = ce * 1000.0 / static_cast<double>(cticks);
  }

  if (o.json) {
    std::printf("{\"workload\": \"%s\", \"units\": %u, \"joints\": %u, \"state_machines_only\": %s, \"device\": \"%s\", "
                "\"driver\": \"%s %s\", \"double_buffered\": %s, \"subscribed\": %u, \"warmup_seconds\": %.2f, \"ticks\": %llu, \"ms_per_tick\": %.4f, \"gpu_ms_per_tick\": %.4f, "
                "\"joints_per_second\": %.0f, \"events_per_tick\": %.1f, \"writes_per_tick\": %.1f, \"passes\": {",
                o.workload.c_str(), o.units, rig->joint_count(), o.state_machines_only ? "true" : "false",
                device.name.c_str(), device.driver_name.c_str(), device.driver_info.c_str(), o.serial ? "false" : "true",
                subscribed, o.warmup_seconds, static_cast<unsigned long long>(ticks), ms_per_tick, gpu_ms, joints_per_second, events_per_tick,
                writes_per_tick);
    for (std::size_t i = 0; i < order.size(); ++i) {
      const PassTotals& p = passes[order[i]];
      std::printf("%s\"%s\": %.4f", i ? ", " : "", order[i].c_str(), p.ms / static_cast<double>(p.samples));
    }
    const double n = static_cast<double>(ticks);
    std::printf("}, \"host_ms\": {\"script\": %.4f, \"begin_tick\": %.4f, \"finish_tick\": %.4f}", measured_host.script / n,
                measured_host.begin / n, measured_host.finish / n);
    if (latency_samples > 0) {
      const double ln = static_cast<double>(latency_samples);
      std::printf(", \"latency_ms\": {\"to_gpu_start\": %.4f, \"gpu_span\": %.4f, \"after_gpu_end\": %.4f}",
                  latency_sum.to_gpu_start / ln, latency_sum.gpu_span / ln, latency_sum.after_gpu_end / ln);
    }
    std::printf(", \"fused_workgroups\": %u, \"state_machine_local_size\": %u, \"fence_poll_us\": %u", fused_workgroups,
                sm_local_size, fence_poll_us);
    std::printf(", \"pose_pass\": {\"shader\": \"%s\", \"local_size\": %u, \"read_units_matrices\": \"%s\", "
                "\"property_modes\": %u}",
                pose_form.shader, pose_form.local_size,
                pose_form.list_matrices ? "pose_fused" : "hierarchy+skinning", pose_form.property_modes);
    std::printf(", \"poses_of_read_units_only\": %s", read_units_only ? "true" : "false");
    if (sm_local_size > 0)
      std::printf(", \"state_machine_features\": %u, \"state_machine_builtin_division\": %s, "
                  "\"state_machine_private_scratch\": {\"weights\": %u, \"consumed_words\": %u}, "
                  "\"state_machine_select_max\": %u, \"state_machine_lazy_weights\": %s",
                  sm_shape.features, vb->state_machine_builtin_division() ? "true" : "false", sm_shape.private_weights,
                  sm_shape.private_consumed_words, sm_shape.select_max, sm_shape.lazy_weights != 0 ? "true" : "false");
    std::printf(", \"roofline\": {\"bandwidth_gbs\": %.0f, \"link_gbs\": %.0f", o.bandwidth_gbs, o.link_gbs);
    for (const std::string& name : order) {
      const auto it = bytes.find(name);
      if (it == bytes.end()) continue;
      const double roof_ms = roofline_ms(it->second, o);
      const PassTotals& p = passes[name];
      const double ms = p.ms / static_cast<double>(p.samples);
      std::printf(", \"%s\": {\"bytes_read\": %.0f, \"bytes_written\": %.0f, \"link_bytes\": %.0f, \"roofline_ms\": %.5f, \"fraction\": %.3f}",
                  name.c_str(), it->second.read, it->second.written, it->second.link, roof_ms, ms > 0 ? roof_ms / ms : 0.0);
    }
    std::printf("}");
    if (o.shader_stats) {
      std::printf(", \"shader_statistics\": {");
      bool first = true;
      for (const vk::PipelineStatistics& ps : stats) {
        std::printf("%s\"%s\": {", first ? "" : ", ", ps.pipeline.c_str());
        for (std::size_t i = 0; i < ps.values.size(); ++i)
          std::printf("%s\"%s\": \"%s\"", i ? ", " : "", ps.values[i].name.c_str(), ps.values[i].value.c_str());
        std::printf("}");
        first = false;
      }
      std::printf("}");
    }
    if (o.compare_cpu)
      std::printf(", \"cpu_ms_per_tick\": %.4f, \"cpu_threads\": %u, \"cpu_poses_of_read_units_only\": %s, "
                  "\"vulkan_vs_cpu_speedup\": %.3f",
                  cpu_ms, cpu_threads, cpu_read_units_only ? "true" : "false", cpu_ms / ms_per_tick);
    if (o.churn > 0) {
      const double cn = static_cast<double>(churn.ticks);
      std::printf(", \"churn\": {\"units_per_tick\": %u, \"in_place\": %s, \"ticks\": %llu, \"edit_ms\": %.4f, "
                  "\"tick_ms\": %.4f, \"ms_per_tick\": %.4f, \"rebuilds\": %llu, \"regrows\": %llu, \"downloads\": %llu}",
                  o.churn, vb->units_in_place() ? "true" : "false", static_cast<unsigned long long>(churn.ticks),
                  churn.edit_ms / cn, churn.tick_ms / cn, (churn.edit_ms + churn.tick_ms) / cn,
                  static_cast<unsigned long long>(churn.after.rebuilds - churn.before.rebuilds),
                  static_cast<unsigned long long>(churn.after.regrows - churn.before.regrows),
                  static_cast<unsigned long long>(churn.after.downloads - churn.before.downloads));
    }
    std::printf("}\n");
  } else {
    std::printf("bench vulkan: %s, %u units x %u joints%s on %s (%s %s)\n", o.workload.c_str(), o.units,
                rig->joint_count(), o.state_machines_only ? ", state machines only" : "", device.name.c_str(),
                device.driver_name.c_str(), device.driver_info.c_str());
    std::printf("  %.3f ms/tick wall (%.3f ms GPU), %.2f M joints/s, %.1f events/tick, %.1f writes/tick\n", ms_per_tick,
                gpu_ms, joints_per_second / 1e6, events_per_tick, writes_per_tick);
    const double n = static_cast<double>(ticks);
    std::printf("  host per tick: script %.3f ms, begin_tick %.3f ms, finish_tick (incl. waiting) %.3f ms\n",
                measured_host.script / n, measured_host.begin / n, measured_host.finish / n);
    if (latency_samples > 0) {
      const double ln = static_cast<double>(latency_samples);
      std::printf("  submission: %.3f ms to the GPU's first timestamp, %.3f ms timestamped, %.3f ms from the last to the host\n",
                  latency_sum.to_gpu_start / ln, latency_sum.gpu_span / ln, latency_sum.after_gpu_end / ln);
    }
    if (fence_poll_us > 0) std::printf("  fence: polled for %u us around each tick's expected end\n", fence_poll_us);
    if (fused_workgroups > 0) std::printf("  fused pose pass: at most %u workgroups per dispatch\n", fused_workgroups);
    if (pose_form.local_size > 0)
      std::printf("  pose shader: %s, workgroups of %u invocations%s\n", pose_form.shader, pose_form.local_size,
                  pose_form.list_matrices ? "; read units' matrices by pose_fused.comp over their list" : "");
    if (sm_local_size > 0) std::printf("  state machines: workgroups of %u invocations\n", sm_local_size);
    for (const std::string& name : order) {
      const PassTotals& p = passes[name];
      const double ms = p.ms / static_cast<double>(p.samples);
      const auto it = bytes.find(name);
      const double total = it != bytes.end() ? it->second.read + it->second.written : 0.0;
      const double roof_ms = it != bytes.end() ? roofline_ms(it->second, o) : 0.0;
      std::printf("  %-14s %9.4f ms  %12.0f B  roofline@%.0fGB/s %9.5f ms (%5.1f%%)\n", name.c_str(), ms, total,
                  o.bandwidth_gbs, roof_ms, ms > 0 ? 100.0 * roof_ms / ms : 0.0);
    }
    for (const vk::PipelineStatistics& ps : stats) {
      std::printf("  shader %s:", ps.pipeline.c_str());
      for (const vk::ShaderStatistic& v : ps.values) std::printf(" %s=%s;", v.name.c_str(), v.value.c_str());
      std::printf("\n");
    }
    if (o.compare_cpu)
      std::printf("  CPU backend (%u threads%s): %.3f ms/tick; Vulkan / CPU speed-up %.2fx\n", cpu_threads,
                  cpu_read_units_only ? ", read units' poses only" : "", cpu_ms, cpu_ms / ms_per_tick);
    if (o.churn > 0) {
      const double cn = static_cast<double>(churn.ticks);
      std::printf("  churn: %u units created and %u destroyed per tick (%s): %.3f ms of edits + %.3f ms tick = %.3f ms "
                  "per tick over %llu ticks; %llu rebuilds, %llu regrows, %llu full syncs\n",
                  o.churn, o.churn, vb->units_in_place() ? "in place" : "sync and rebuild", churn.edit_ms / cn,
                  churn.tick_ms / cn, (churn.edit_ms + churn.tick_ms) / cn, static_cast<unsigned long long>(churn.ticks),
                  static_cast<unsigned long long>(churn.after.rebuilds - churn.before.rebuilds),
                  static_cast<unsigned long long>(churn.after.regrows - churn.before.regrows),
                  static_cast<unsigned long long>(churn.after.downloads - churn.before.downloads));
    }
  }
  return 0;
}

}  // namespace

void add_bench_vulkan_command(CLI::App* bench, int& exit_code) {
  auto* cmd = bench->add_subcommand("vulkan", "Vulkan backend: state machines + poses of a World on the GPU");
  auto o = std::make_shared<VulkanBenchOptions>();
  cmd->add_option("--workload", o->workload, "dense64 | fox")->check(CLI::IsMember({"dense64", "fox"}));
  cmd->add_option("--units", o->units, "number of units (up to 1,000,000 where memory allows)");
  cmd->add_option("--seconds", o->seconds, "measuring time in seconds");
  cmd->add_option("--warmup-seconds", o->warmup_seconds,
                  "ticks before measuring, in seconds (the GPU's clocks ramp up under load)")
      ->check(CLI::Range(0.0, 3600.0));
  cmd->add_option("--device", o->device, "Vulkan device: index or name substring");
  cmd->add_option("--bandwidth", o->bandwidth_gbs, "memory bandwidth for the roofline, GB/s (H100: 3350)");
  cmd->add_option("--link-bandwidth", o->link_gbs,
                  "host link bandwidth for the upload/readback rooflines, GB/s (PCIe 5.0 x16: 64)");
  cmd->add_option("--fox", o->fox_manifest, "rig manifest of the fox workload (default: assets/fox/rig.json)");
  cmd->add_flag("--state-machines-only", o->state_machines_only, "run only the upload and state-machine passes");
  cmd->add_flag("--compare-cpu", o->compare_cpu, "also time the same world on the CPU backend (all cores)");
  cmd->add_option("--readback-threads", o->readback_threads,
                  "threads copying the subscribed units' poses into the World (0: up to 16, as the host has cores)")
      ->check(CLI::Range(0u, 256u));
  cmd->add_option("--subscribed", o->subscribed,
                  "units whose poses (local, model, skinning) are read back every tick, as a server streams them");
  cmd->add_option("--poses", o->poses,
                  "every: every unit's pose each tick (default); read: only the subscribed units', where the rig's "
                  "poses are memoryless (as a server evaluates them)")
      ->check(CLI::IsMember({"every", "read"}));
  cmd->add_option("--pose-passes", o->pose_passes,
                  "auto (fused on GPUs, separate on CPU devices), fused or separate")
      ->check(CLI::IsMember({"auto", "fused", "separate"}));
  cmd->add_flag("--serial", o->serial, "no double buffering: the host writes the parameters, then the tick runs");
  cmd->add_flag("--no-writes", o->no_writes,
                "measured ticks write no parameters: wall time is the GPU's (state machines and poses still run for every unit)");
  cmd->add_option("--fence-poll-us", o->fence_poll_us,
                  "poll each tick's fence for this long around its expected end instead of blocking (0: block; -1: "
                  "auto, 300 on GPUs and 0 on CPU devices)")
      ->check(CLI::Range(-1, 100000));
  cmd->add_flag("--shader-stats", o->shader_stats,
               "print the driver's statistics of each compute pipeline (VK_KHR_pipeline_executable_properties)");
  cmd->add_option("--churn", o->churn,
                  "after the measurement, tick for --seconds more creating and destroying this many units before "
                  "each tick (a live world's spawns; POSECAST_GPU_UNIT_EDITS=0: the sync-and-rebuild form)");
  cmd->add_flag("--json", o->json, "print one JSON object");
  cmd->callback([o, &exit_code] { exit_code = run_vulkan_bench(*o); });
}
#endif

}  // namespace posecast::tool
