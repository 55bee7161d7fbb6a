// posecast bench cpu: pose-stage throughput on the dense64 / fox workloads.
//
// Each tick every unit samples 2 clips, blends them, runs the hierarchy and the skinning
// multiply (cpu::evaluate_poses over chunks of units on a ThreadPool, one PoseScratch per
// worker). The contributors come from workloads::fill_contributors, standing in for the
// state-machine stage (a 1D blend tree of 2 clips); switching to a full World tick only needs
// a rig with a controller and World::tick in run_ticks.
#include <chrono>
#include <ctime>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "core/runtime/cpu/pose_stage.h"
#include "core/runtime/cpu/thread_pool.h"
#include "core/workloads/pose_workloads.h"

namespace posecast::tool {

namespace {

// CPU time of all threads: on a shared machine, joints per CPU-second is the per-core figure
// that other processes' load does not dilute (wall time is reported too).
double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct BenchOptions {
  std::string workload = "dense64";
  std::uint32_t units = 1000;
  unsigned threads = 1;
  double seconds = 2.0;  // measuring time (after warm-up)
  bool json = false;
  std::string fox_path = std::string(POSECAST_SHARED_DIR) + "/assets/gltf/Fox/Fox.gltf";
};

int run_bench(const BenchOptions& o) {
  Diagnostics diag;
  Rig rig;
  if (o.workload == "dense64") {
    rig = workloads::dense64_rig();
  } else if (o.workload == "fox") {
    if (!workloads::fox_rig(o.fox_path, rig, diag)) {
      std::cerr << diag.to_string() << "\n";
      return 1;
    }
  } else {
    std::cerr << "unknown workload '" << o.workload << "' (dense64 or fox)\n";
    return 2;
  }
  const std::shared_ptr<BakedRig> baked = workloads::bake_pose_rig(rig, diag);
  if (!baked) {
    std::cerr << diag.to_string() << "\n";
    return 1;
  }
  if (o.units == 0 || o.threads == 0) {
    std::cerr << "--units and --threads must be >= 1\n";
    return 2;
  }
  RigInstances r = workloads::make_instances(baked, o.units);
  ThreadPool pool(o.threads);
  std::vector<cpu::PoseScratch> scratch(pool.size());
  const std::uint32_t joints = baked->joint_count();
  for (auto& s : scratch) s.reserve(joints, static_cast<std::uint32_t>(baked->float_curve_names.size()));

  constexpr float kDt = 1.0f / 30.0f;
  constexpr std::uint32_t kChunk = 64;
  float clock = 0.0f;
  auto tick = [&] {
    pool.parallel_for(o.units, kChunk, [&](std::uint32_t b, std::uint32_t e, unsigned worker) {
      workloads::fill_contributors(r, b, e, clock);
      cpu::evaluate_poses(r, b, e, scratch[worker]);
    });
    clock += kDt;
  };
  using clk = std::chrono::steady_clock;
  const auto warm_end = clk::now() + std::chrono::milliseconds(300);
  while (clk::now() < warm_end) tick();
  std::uint64_t ticks = 0;
  const double cpu0 = process_cpu_seconds();
  const auto t0 = clk::now();
  double elapsed = 0.0;
  while (elapsed < o.seconds || ticks < 3) {
    tick();
    ++ticks;
    elapsed = std::chrono::duration<double>(clk::now() - t0).count();
  }
  const double cpu_seconds = process_cpu_seconds() - cpu0;
  // Keep the result observable so nothing is optimised away.
  float checksum = 0.0f;
  for (std::uint32_t u = 0; u < o.units; u += 97) checksum += r.skinning[std::size_t{u} * joints + joints - 1].m[3];

  const double ms_per_tick = elapsed * 1000.0 / static_cast<double>(ticks);
  const double joints_per_second = static_cast<double>(o.units) * joints * static_cast<double>(ticks) / elapsed;
  const double joints_per_cpu_second = static_cast<double>(o.units) * joints * static_cast<double>(ticks) / cpu_seconds;
  const double units_per_tick = static_cast<double>(o.units) * (1000.0 / 30.0) / ms_per_tick;
  if (o.json) {
    std::printf(
        "{\"workload\": \"%s\", \"units\": %u, \"threads\": %u, \"joints\": %u, \"ticks\": %llu, "
        "\"ms_per_tick\": %.4f, \"joints_per_second\": %.0f, \"units_per_30hz_tick\": %.0f, "
        "\"cpu_seconds\": %.3f, \"wall_seconds\": %.3f, \"joints_per_cpu_second\": %.0f, \"checksum\": %.6g}\n",
        o.workload.c_str(), o.units, o.threads, joints, static_cast<unsigned long long>(ticks), ms_per_tick,
        joints_per_second, units_per_tick, cpu_seconds, elapsed, joints_per_cpu_second, static_cast<double>(checksum));
  } else {
    std::printf("%s: %u units x %u joints, %u threads: %.3f ms/tick, %.2f M joints/s (%.2f M per CPU-second), "
                "%.0f units per 30 Hz tick\n",
                o.workload.c_str(), o.units, joints, o.threads, ms_per_tick, joints_per_second / 1e6,
                joints_per_cpu_second / 1e6, units_per_tick);
  }
  return 0;
}

}  // namespace

void add_bench_command(CLI::App& app, int& exit_code) {
  auto* bench = app.add_subcommand("bench", "Benchmark a backend");
  bench->require_subcommand(1);
  auto* cpu = bench->add_subcommand("cpu", "CPU pose pipeline: sample 2 clips, blend, hierarchy, skinning");
  auto opts = std::make_shared<BenchOptions>();
  cpu->add_option("--workload", opts->workload, "dense64 | fox")->check(CLI::IsMember({"dense64", "fox"}));
  cpu->add_option("--units", opts->units, "number of units");
  cpu->add_option("--threads", opts->threads, "worker threads (including the caller)");
  cpu->add_option("--seconds", opts->seconds, "measuring time in seconds");
  cpu->add_option("--fox", opts->fox_path, "path of Fox.gltf");
  cpu->add_flag("--json", opts->json, "print one JSON object");
  cpu->callback([opts, &exit_code] { exit_code = run_bench(*opts); });
  add_bench_vulkan_command(bench, exit_code);
}

}  // namespace posecast::tool
