// posecast stream-stats <rig manifest> [--script file] [--json] [--units N] [--seconds S] ...
// Runs a crowd through the World, streams every unit in MODEL, LOCAL and MATRIX through the pose
// codec (encode, decode, client interpolation) and prints bits per joint per update (key frames
// and deltas apart) and the virtual-vertex error after interpolation (p99, max).
#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.h"
#include "core/bake/baked_rig.h"
#include "core/import/rig_loader.h"
#include "core/runtime/world.h"
#include "core/scenario/parameter_script.h"
#include "core/stream/codec_rig.h"
#include "posecast/codec/stream_stats.h"

namespace posecast::tool {

namespace {

struct StreamStatsOptions {
  std::string manifest;
  std::string script;
  bool json = false;
  std::uint32_t units = 50;
  float seconds = 20.0f;
  float tick_hz = 30.0f;
  std::uint32_t every = 1;            // stream every Nth tick (a subscriber rate below the tick rate)
  float metres_per_unit = 1.0f;       // the rig's unit scale (the Fox sample is in centimetres: 0.01)
  float max_error_mm = codec::LayoutOptions{}.max_error_mm;
  std::uint32_t key_interval = codec::LayoutOptions{}.key_interval;
  unsigned threads = 0;
};

int run_stream_stats(const StreamStatsOptions& o) {
  Diagnostics diag;
  Rig rig;
  if (!load_rig(o.manifest, rig, diag)) {
    std::cerr << diag.to_string();
    return 1;
  }
  auto baked = bake_rig(rig, diag);
  if (!baked) {
    std::cerr << diag.to_string();
    return 1;
  }
  ParameterScript script = ParameterScript::default_for(*baked);
  if (!o.script.empty() && !load_parameter_script(o.script, *baked, script, diag)) {
    std::cerr << diag.to_string();
    return 1;
  }

  const codec::CodecRig crig = make_codec_rig(*baked, o.metres_per_unit);
  codec::LayoutOptions lo;
  lo.max_error_mm = o.max_error_mm;
  lo.key_interval = o.key_interval;
  const codec::Format formats[3] = {codec::Format::kModel, codec::Format::kLocal, codec::Format::kMatrix};
  std::shared_ptr<const codec::StreamLayout> layouts[3];
  for (int f = 0; f < 3; ++f) {
    auto l = std::make_shared<codec::StreamLayout>();
    if (codec::Status s = codec::make_layout(crig, formats[f], lo, *l); !s.ok()) {
      std::cerr << o.manifest << ": " << s.message << "\n";
      return 1;
    }
    layouts[f] = l;
  }
  // Skinning matrices back to model space (MATRIX error): model = skin * inverse(inverse_bind).
  std::vector<codec::Mat34> bind_model(baked->joint_count());
  for (std::uint32_t j = 0; j < baked->joint_count(); ++j)
    bind_model[j] = codec::inverse(as_codec(std::span<const baked::Mat3x4>(baked->inverse_bind))[j]);

  World world(WorldOptions{o.threads});
  const RigId rig_id = world.add_rig(baked);
  std::vector<UnitId> units;
  world.reserve_units(rig_id, o.units);
  for (std::uint32_t i = 0; i < o.units; ++i) units.push_back(world.create_unit(rig_id));
  ScriptPlayer player(std::move(script), units);

  codec::InterpolationOptions io;
  io.tick_seconds = 1.0 / static_cast<double>(o.tick_hz);
  std::vector<std::unique_ptr<codec::UnitStreamMeter>> meters;
  for (int f = 0; f < 3; ++f)
    for (std::uint32_t i = 0; i < o.units; ++i) meters.push_back(std::make_unique<codec::UnitStreamMeter>(layouts[f], io));
  codec::StreamTotals totals[3];

  const float dt = 1.0f / o.tick_hz;
  const auto ticks = static_cast<std::uint64_t>(o.seconds * o.tick_hz + 0.5f);
  for (std::uint64_t t = 0; t < ticks; ++t) {
    player.apply(world, static_cast<float>(t) * dt);
    world.tick(dt);
    const std::uint64_t tick = world.tick_count();
    if (tick % o.every != 0) continue;
    for (std::uint32_t i = 0; i < o.units; ++i) {
      const auto local = as_codec(world.local_pose(units[i]));
      const auto model = as_codec(world.model_pose(units[i]));
      const auto skin = as_codec(world.skinning_matrices(units[i]));
      const codec::PoseInput in{local, model, skin};
      for (int f = 0; f < 3; ++f) {
        if (codec::Status s = meters[static_cast<std::size_t>(f) * o.units + i]->add(tick, in, model, bind_model, totals[f]); !s.ok()) {
          std::cerr << "unit " << units[i] << " tick " << tick << " " << codec::format_name(formats[f]) << ": " << s.message << "\n";
          return 1;
        }
      }
    }
  }

  // Every update averaged (key frames included); MATRIX has no deltas, so its delta field is null.
  auto update_bits = [](const codec::StreamTotals& s) {
    const std::uint64_t u = s.joint_updates_key + s.joint_updates_delta;
    return u ? static_cast<double>(s.key_bits + s.delta_bits) / static_cast<double>(u) : 0.0;
  };
  if (o.json) {
    std::printf("{");
    for (int f = 0; f < 3; ++f) {
      const codec::StreamTotals& s = totals[f];
      char delta[32] = "null";
      if (s.delta_frames > 0) std::snprintf(delta, sizeof delta, "%.3f", s.delta_bits_per_joint());
      std::printf("%s\"%s\": {\"key_bits_per_joint\": %.3f, \"delta_bits_per_joint\": %s, \"update_bits_per_joint\": %.3f, "
                  "\"p99_error_mm\": %.6f, \"max_error_mm\": %.6f, \"key_frames\": %llu, \"delta_frames\": %llu}",
                  f ? ", " : "", codec::format_name(formats[f]), s.key_bits_per_joint(), delta, update_bits(s),
                  s.error_percentile(0.99), s.error_percentile(1.0), static_cast<unsigned long long>(s.key_frames),
                  static_cast<unsigned long long>(s.delta_frames));
    }
    std::printf("}\n");
    return 0;
  }
  std::printf("stream-stats: rig '%s' (%u joints), %u units, %.1f s at %.0f Hz, every %u tick(s), budget %.3f mm (0: format defaults), key every %u frames\n",
              baked->name.c_str(), baked->joint_count(), o.units, static_cast<double>(o.seconds), static_cast<double>(o.tick_hz),
              o.every, static_cast<double>(o.max_error_mm), o.key_interval);
  std::printf("%-7s %14s %16s %17s %12s %12s %10s %10s\n", "format", "key bits/joint", "delta bits/joint", "all updates/joint",
              "p99 err mm", "max err mm", "keys", "deltas");
  for (int f = 0; f < 3; ++f) {
    const codec::StreamTotals& s = totals[f];
    char delta[32] = "-";
    if (s.delta_frames > 0) std::snprintf(delta, sizeof delta, "%.2f", s.delta_bits_per_joint());
    std::printf("%-7s %14.2f %16s %17.2f %12.5f %12.5f %10llu %10llu\n", codec::format_name(formats[f]), s.key_bits_per_joint(),
                delta, update_bits(s), s.error_percentile(0.99), s.error_percentile(1.0),
                static_cast<unsigned long long>(s.key_frames), static_cast<unsigned long long>(s.delta_frames));
  }
  return 0;
}

}  // namespace

void add_stream_stats_command(CLI::App& app, int& exit_code) {
  auto opts = std::make_shared<StreamStatsOptions>();
  CLI::App* cmd = app.add_subcommand("stream-stats", "Stream a crowd through the pose codec and print bits per joint and error per format");
  cmd->add_option("rig", opts->manifest, "rig manifest (rig.json)")->required();
  cmd->add_option("--script", opts->script, "parameter script (docs/simulate.md); default: the wandering demo scenario");
  cmd->add_flag("--json", opts->json, "print one JSON object keyed by format");
  cmd->add_option("--units", opts->units, "number of units")->check(CLI::Range(1u, 100000u));
  cmd->add_option("--seconds", opts->seconds, "simulated seconds")->check(CLI::Range(0.0f, 86400.0f));
  cmd->add_option("--tick-hz", opts->tick_hz, "ticks per second")->check(CLI::Range(1.0f, 1000.0f));
  cmd->add_option("--every", opts->every, "stream every Nth tick (subscriber rate = tick rate / N)")->check(CLI::Range(1u, 1000u));
  cmd->add_option("--metres-per-unit", opts->metres_per_unit, "rig units in metres (glTF: 1; the Fox sample: 0.01)")
      ->check(CLI::Range(1e-6f, 1e6f));
  cmd->add_option("--max-error-mm", opts->max_error_mm, "per-joint error budget the bit widths are chosen for (0: the format defaults)")
      ->check(CLI::Range(0.0f, 1e3f));
  cmd->add_option("--key-interval", opts->key_interval, "a key frame every N frames written (0: only the first)");
  cmd->add_option("--threads", opts->threads, "CPU worker threads (0 = all cores)");
  cmd->callback([opts, &exit_code] { exit_code = run_stream_stats(*opts); });
}

}  // namespace posecast::tool
