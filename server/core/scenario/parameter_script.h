// ParameterScript: drives units' parameters over time, for `posecast simulate`, benchmarks,
// demos and randomized tests. A script is JSON (docs/simulate.md):
//   {
//     "actions": [                       // applied at the first tick whose time >= t
//       {"t": 0.0, "set": {"speed": 0.5}, "units": "all"},
//       {"t": 2.0, "trigger": "survey", "units": [0, 3]},
//       {"t": 4.0, "set": {"speed": 1.0}, "units": {"fraction": 0.25}}
//     ],
//     "wander": {"seed": 7, "interval": 1.5,           // optional random driving:
//                "floats": {"speed": [0.0, 1.0]},      // every ~interval s per unit a new target
//                "triggers": {"survey": 0.02}}         // chance per unit per second
//   }
// Randomness is a fixed-seed generator per unit, so a script gives the same writes every run.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/base/diagnostics.h"
#include "core/bake/baked_rig.h"
#include "core/runtime/world.h"

namespace posecast {

struct ScriptAction {
  float time = 0.0f;
  enum class Kind : std::uint8_t { kSet, kTrigger } kind = Kind::kSet;
  std::vector<std::pair<std::uint32_t, ParameterValue>> values;  // kSet: parameter index, value
  std::uint32_t trigger = 0;                                      // kTrigger: parameter index
  // Which units (by creation order in the script's unit list): all, a list, or a fraction.
  enum class Units : std::uint8_t { kAll, kList, kFraction } units = Units::kAll;
  std::vector<std::uint32_t> unit_list;
  float fraction = 1.0f;
};

struct WanderSpec {
  std::uint64_t seed = 1;
  float interval = 1.5f;  // mean seconds between new float targets per unit
  struct FloatRange { std::uint32_t parameter; float lo, hi; };
  std::vector<FloatRange> floats;
  struct TriggerRate { std::uint32_t parameter; float per_second; };
  std::vector<TriggerRate> triggers;
};

struct ParameterScript {
  std::vector<ScriptAction> actions;  // sorted by time
  std::optional<WanderSpec> wander;

  // A wandering script for any rig: every float parameter wanders in [0, 1], every trigger
  // fires at 0.05 per unit per second, bools flip rarely. Used when no script is given.
  static ParameterScript default_for(const BakedRig& rig, std::uint64_t seed = 1);
};

// Parses a script against a rig (parameter names are resolved; unknown ones are errors naming
// the JSON pointer). On error `out` is untouched.
bool parse_parameter_script(const std::string& text, const std::string& file, const BakedRig& rig,
                            ParameterScript& out, Diagnostics& diag);
bool load_parameter_script(const std::string& path, const BakedRig& rig, ParameterScript& out,
                           Diagnostics& diag);

// Plays a script on a set of units of one rig. Call before each World::tick with the time of
// that tick's start; it queues the parameter writes due.
class ScriptPlayer {
 public:
  ScriptPlayer(ParameterScript script, std::vector<UnitId> units);
  void apply(World& world, float time);

 private:
  struct UnitWander { std::uint64_t rng; float next_change; std::vector<float> current, target; };
  ParameterScript script_;
  std::vector<UnitId> units_;
  std::size_t next_action_ = 0;
  float last_time_ = 0.0f;
  std::vector<UnitWander> wander_;
};

}  // namespace posecast
