// posecast parity [--device D] [--rig manifest] --units N --ticks T [--seed S]
// Runs the same world on the CPU backend and the Vulkan backend, driven by a randomized
// parameter script, compares every tick (states, transitions, fired events bit for bit; poses
// within 1e-4) and prints the first divergence or "identical". Exit code 1 on divergence.
#include <cstdio>
#include <iostream>

#include "commands.h"

#ifdef POSECAST_WITH_VULKAN
#include "core/import/rig_loader.h"
#include "vulkan/parity.h"
#endif

namespace posecast::tool {

#ifndef POSECAST_WITH_VULKAN
void add_parity_command(CLI::App& app, int& exit_code) {
  app.add_subcommand("parity", "Compare the CPU and Vulkan backends (needs POSECAST_WITH_VULKAN)")->callback([&exit_code] {
    std::fprintf(stderr, "posecast parity: built without Vulkan (POSECAST_WITH_VULKAN=OFF)\n");
    exit_code = 2;
  });
}
#else
namespace {

struct ParityCli {
  std::string device;
  std::string rig = repo_file("assets/fox/rig.json");
  std::uint32_t units = 1000;
  std::uint64_t ticks = 1000;
  std::uint64_t seed = 1;
  float metres_per_unit = 0.01f;
  bool cpu_state_machines = false;
  bool tolerant = false;
  bool exact_poses = false;
  std::uint32_t sync_every = 0;
};

int run_parity_cli(const ParityCli& o) {
  Diagnostics diag;
  Rig rig;
  if (!load_rig(o.rig, rig, diag)) {
    std::cerr << diag.to_string();
    return 2;
  }
  auto baked = bake_rig(rig, diag);
  if (!baked) {
    std::cerr << diag.to_string();
    return 2;
  }
  parity::RunOptions ro;
  ro.units = o.units;
  ro.ticks = o.ticks;
  ro.seed = o.seed;
  ro.tol.metres_per_unit = o.metres_per_unit;
  ro.tol.bitwise = !o.tolerant;
  ro.tol.exact_poses = o.exact_poses;
  ro.backend.device_selector = o.device;
  ro.backend.state_machines = o.cpu_state_machines ? vk::StateMachineStage::kCpu : vk::StateMachineStage::kGpu;
  ro.sync_every = o.sync_every;
  const parity::RunResult r = parity::run(baked, ro);
  if (!r.error.empty()) {
    std::cerr << "posecast parity: " << r.error << "\n";
    return 2;
  }
  std::printf("parity: rig '%s', %u units, %llu ticks, device %s, state machines on the %s", baked->name.c_str(),
              o.units, static_cast<unsigned long long>(o.ticks), r.device.c_str(),
              o.cpu_state_machines ? "CPU" : "GPU");
  if (r.state_machine_local_size > 0) std::printf(" (workgroups of %u)", r.state_machine_local_size);
  if (o.sync_every > 0) std::printf(", whole world compared every %u ticks", o.sync_every);
  std::printf("\n");
  if (r.diverged) {
    std::printf("first divergence: tick %llu, unit %u: %s\n", static_cast<unsigned long long>(r.tick), r.unit,
                r.what.c_str());
    return 1;
  }
  std::printf("identical (%llu events: %llu state enters, %llu animation events; %llu interruptions)%s\n",
              static_cast<unsigned long long>(r.events), static_cast<unsigned long long>(r.state_enters),
              static_cast<unsigned long long>(r.animation_events), static_cast<unsigned long long>(r.interruptions),
              o.exact_poses ? "; poses bit for bit" : "; poses within 1e-4");
  return 0;
}

}  // namespace

void add_parity_command(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand("parity", "Compare the CPU and Vulkan backends tick by tick; first divergence or identical");
  auto o = std::make_shared<ParityCli>();
  cmd->add_option("--device", o->device, "Vulkan device: index or name substring (default: best)");
  cmd->add_option("--rig", o->rig, "rig manifest (default: assets/fox/rig.json)");
  cmd->add_option("--units", o->units, "units");
  cmd->add_option("--ticks", o->ticks, "ticks (1/30 s)");
  cmd->add_option("--seed", o->seed, "seed of the randomized parameter script");
  cmd->add_option("--metres-per-unit", o->metres_per_unit, "rig length unit in metres (Fox: 0.01)");
  cmd->add_flag("--cpu-state-machines", o->cpu_state_machines, "state machines on the CPU, poses on the GPU");
  cmd->add_flag("--tolerant", o->tolerant, "compare float state within 1e-5 instead of bit for bit");
  cmd->add_flag("--exact-poses", o->exact_poses,
                "compare poses as D4 asks: local poses bit for bit, model and skinning matrices equal in value "
                "(default: within 1e-4)");
  cmd->add_option("--sync-every", o->sync_every,
                  "read back only events and three units' poses per tick, as a server does, and compare the whole "
                  "world every N ticks after a sync (0: everything, every tick)");
  cmd->callback([o, &exit_code] { exit_code = run_parity_cli(*o); });
}
#endif

}  // namespace posecast::tool
