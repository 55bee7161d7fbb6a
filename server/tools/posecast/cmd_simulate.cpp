// posecast simulate <rig manifest> --units N --seconds S [--script file] [--tick-hz H] [--realtime]
// Drives parameters from a script (or a wandering default), ticks the world and prints state
// changes, a per-second summary of how many units are in each state, and tick timings.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <thread>

#include "commands.h"
#include "core/bake/baked_rig.h"
#include "core/import/rig_loader.h"
#include "core/runtime/world.h"
#include "core/scenario/parameter_script.h"

namespace posecast::tool {

namespace {

struct SimulateOptions {
  std::string manifest;
  std::uint32_t units = 100;
  float seconds = 10.0f;
  std::string script;
  float tick_hz = 30.0f;
  unsigned threads = 0;
  bool realtime = false;
  std::uint32_t trace_units = 4;  // units whose every state change is printed
  bool quiet = false;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

int run_simulate(const SimulateOptions& o) {
  Diagnostics diag;
  Rig rig;
  if (!load_rig_source(o.manifest, rig, diag)) {
    std::cerr << diag.to_string();
    return 1;
  }
  auto baked = bake_rig(rig, diag);
  if (!baked) {
    std::cerr << diag.to_string();
    return 1;
  }
  if (diag.warning_count() > 0 && !o.quiet) std::cerr << diag.to_string();

  ParameterScript script = ParameterScript::default_for(*baked);
  if (!o.script.empty() && !load_parameter_script(o.script, *baked, script, diag)) {
    std::cerr << diag.to_string();
    return 1;
  }

  World world(WorldOptions{o.threads});
  const RigId rig_id = world.add_rig(baked);
  std::vector<UnitId> units;
  units.reserve(o.units);
  world.reserve_units(rig_id, o.units);
  for (std::uint32_t i = 0; i < o.units; ++i) units.push_back(world.create_unit(rig_id));
  ScriptPlayer player(std::move(script), units);

  const float dt = 1.0f / o.tick_hz;
  const auto ticks = static_cast<std::uint64_t>(o.seconds * o.tick_hz + 0.5f);
  std::printf("simulate: rig '%s' (%u joints, %zu layers, %zu states), %u units, %.1f s at %.0f Hz, backend %s\n",
              baked->name.c_str(), baked->joint_count(), baked->layers.size(), baked->states.size(), o.units,
              static_cast<double>(o.seconds), static_cast<double>(o.tick_hz), std::string(world.backend_name()).c_str());

  std::vector<double> tick_ms, second_ms;
  tick_ms.reserve(ticks);
  std::uint64_t enters = 0, anim_events = 0;
  const auto wall_start = std::chrono::steady_clock::now();
  for (std::uint64_t t = 0; t < ticks; ++t) {
    const float time = static_cast<float>(t) * dt;
    player.apply(world, time);
    const auto t0 = std::chrono::steady_clock::now();
    world.tick(dt);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    tick_ms.push_back(ms);
    second_ms.push_back(ms);

    for (const WorldEvent& e : world.events()) {
      if (e.kind == WorldEvent::Kind::kAnimationEvent) ++anim_events;
      if (e.kind == WorldEvent::Kind::kStateEnter) ++enters;
      if (!o.quiet && e.kind == WorldEvent::Kind::kStateEnter && e.unit < o.trace_units)
        std::printf("  t=%7.3fs tick %-6llu unit %u layer %u enters %.*s\n", static_cast<double>(time + dt),
                    static_cast<unsigned long long>(world.tick_count()), e.unit, e.layer,
                    static_cast<int>(e.state.size()), e.state.data());
    }

    const bool second_boundary = (t + 1) % static_cast<std::uint64_t>(o.tick_hz + 0.5f) == 0 || t + 1 == ticks;
    if (second_boundary && !o.quiet) {
      std::map<std::string, std::uint32_t> per_state;
      for (UnitId u : units) {
        auto view = world.debug_view(u);
        if (!view || view->layers.empty()) continue;
        const LayerDebugView& l = view->layers[0];
        per_state[l.next_state.empty() ? l.current_state : l.current_state + " -> " + l.next_state]++;
      }
      std::printf("t=%6.2fs tick %-6llu tick ms p50 %.3f p99 %.3f max %.3f | ", static_cast<double>(time + dt),
                  static_cast<unsigned long long>(world.tick_count()), percentile(second_ms, 0.5),
                  percentile(second_ms, 0.99), percentile(second_ms, 1.0));
      for (const auto& [state, n] : per_state) std::printf("%s: %u  ", state.c_str(), n);
      std::printf("\n");
      std::fflush(stdout);
      second_ms.clear();
    }
    if (o.realtime) {
      const auto due = wall_start + std::chrono::duration<double>(static_cast<double>(t + 1) * dt);
      std::this_thread::sleep_until(due);
    }
  }
  const double sum = [&] { double s = 0; for (double v : tick_ms) s += v; return s; }();
  std::printf("done: %llu ticks, state enters %llu, animation events %llu, tick ms mean %.3f p50 %.3f p99 %.3f max %.3f\n",
              static_cast<unsigned long long>(ticks), static_cast<unsigned long long>(enters),
              static_cast<unsigned long long>(anim_events), tick_ms.empty() ? 0.0 : sum / static_cast<double>(tick_ms.size()),
              percentile(tick_ms, 0.5), percentile(tick_ms, 0.99), percentile(tick_ms, 1.0));
  return 0;
}

}  // namespace

void add_simulate_command(CLI::App& app, int& exit_code) {
  auto opts = std::make_shared<SimulateOptions>();
  CLI::App* cmd = app.add_subcommand("simulate", "Drive units of a rig from a parameter script and print states and tick times");
  cmd->add_option("rig", opts->manifest, "rig manifest (rig.json)")->required();
  cmd->add_option("--units", opts->units, "number of units")->check(CLI::Range(1u, 10000000u));
  cmd->add_option("--seconds", opts->seconds, "simulated seconds")->check(CLI::Range(0.0f, 86400.0f));
  cmd->add_option("--script", opts->script, "parameter script (docs/simulate.md); default: every float wanders, triggers fire at random");
  cmd->add_option("--tick-hz", opts->tick_hz, "ticks per second")->check(CLI::Range(1.0f, 1000.0f));
  cmd->add_option("--threads", opts->threads, "CPU worker threads (0 = all cores)");
  cmd->add_option("--trace-units", opts->trace_units, "print every state change of the first N units");
  cmd->add_flag("--realtime", opts->realtime, "pace ticks at the tick rate (a live view)");
  cmd->add_flag("--quiet", opts->quiet, "print only the final summary");
  cmd->callback([opts, &exit_code] { exit_code = run_simulate(*opts); });
}

}  // namespace posecast::tool
