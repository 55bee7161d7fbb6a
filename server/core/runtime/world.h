// World: the host-facing API of the animation runtime. It hosts units of baked rigs, queues
// parameter writes, ticks through a Backend and exposes poses, events and debug views.
// Not thread-safe: one thread drives a world (the backend may use worker threads inside tick).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/bake/baked_rig.h"
#include "core/runtime/backend.h"
#include "core/runtime/world_data.h"

namespace posecast {

using UnitId = std::uint32_t;  // stable for the unit's life; never reused within a world
using RigId = std::uint32_t;   // index of the rig in the world
inline constexpr UnitId kInvalidUnit = 0xFFFFFFFFu;

// A parameter value as the host writes it.
struct ParameterValue {
  enum class Kind : std::uint8_t { kFloat, kInt, kBool } kind = Kind::kFloat;
  float f = 0.0f;
  std::int32_t i = 0;
  bool b = false;
  static ParameterValue from_float(float v) { return {Kind::kFloat, v, 0, false}; }
  static ParameterValue from_int(std::int32_t v) { return {Kind::kInt, 0.0f, v, false}; }
  static ParameterValue from_bool(bool v) { return {Kind::kBool, 0.0f, 0, v}; }
};

// A debug view of one layer of one unit (what the Unity Animator window shows).
struct LayerDebugView {
  std::string layer;
  float weight = 1.0f;
  std::string current_state;       // full path; "" while blending from a frozen pose (I9)
  float normalized_time = 0.0f;    // tau of the current state
  std::string transition;          // "" if none; else "Src -> Dst" or the transition's name
  std::string next_state;
  float transition_progress = 0.0f;
  float next_normalized_time = 0.0f;
  struct ClipWeight { std::string clip; float time = 0.0f; float weight = 0.0f; };
  std::vector<ClipWeight> clips;   // the contributors of the last tick
};

struct UnitDebugView {
  UnitId unit = kInvalidUnit;
  std::string rig;
  std::uint64_t tick = 0;
  std::vector<LayerDebugView> layers;
};

// An event of the last tick, resolved to names.
struct WorldEvent {
  UnitId unit = kInvalidUnit;
  enum class Kind : std::uint8_t { kAnimationEvent, kStateEnter, kStateExit } kind = Kind::kAnimationEvent;
  std::uint32_t layer = 0;
  std::string_view state;   // full path
  std::string_view clip;    // animation events only
  std::string_view name;    // event function name (animation events only)
  const baked::BakedEvent* payload = nullptr;  // animation events only
  float weight = 0.0f;
  float layer_weight = 0.0f;
};

struct WorldOptions {
  unsigned threads = 0;  // worker threads of the CPU backend the world starts with; 0 = all cores
};

class World {
 public:
  explicit World(WorldOptions options = {});
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  RigId add_rig(std::shared_ptr<const BakedRig> rig);
  std::size_t rig_count() const { return data_.rigs.size(); }
  const BakedRig& rig(RigId id) const { return *data_.rigs.at(id).rig; }

  UnitId create_unit(RigId rig);
  // Room for at least `units` units of `rig` in all (the live ones included), so that creating up
  // to that many allocates nothing more: each create_unit otherwise grows every per-unit array by one
  // unit, and at a million units the host spent most of the setup reallocating (docs/performance.md).
  // The Vulkan backend sizes the rig's GPU buffers for as many, too.
  void reserve_units(RigId rig, std::uint32_t units);
  bool destroy_unit(UnitId unit);
  bool alive(UnitId unit) const;
  // Where a live unit's state lives in WorldData (rig, slot); slots change when units go.
  struct Slot { RigId rig = 0; std::uint32_t slot = 0; };
  std::optional<Slot> slot_of(UnitId unit) const;
  std::size_t unit_count() const;

  // Parameter writes are queued and applied at the start of the next tick (P8: last write wins).
  // Return false (and change nothing) for an unknown unit, parameter or a non-finite value.
  bool set_parameter(UnitId unit, std::uint32_t parameter, ParameterValue value);
  bool set_parameter(UnitId unit, std::string_view parameter, ParameterValue value);
  bool set_trigger(UnitId unit, std::string_view parameter);
  bool reset_trigger(UnitId unit, std::string_view parameter);
  bool set_layer_weight(UnitId unit, std::uint32_t layer, float weight);
  bool set_root_transform(UnitId unit, const baked::Mat3x4& root);
  // Current (already applied) value word of a parameter.
  std::optional<std::uint32_t> parameter_bits(UnitId unit, std::uint32_t parameter) const;

  void tick(float dt);  // begin_tick(dt) then finish_tick()
  // Double buffering: begin_tick() starts the tick (on the Vulkan backend the GPU runs it) and
  // returns; parameter writes made before finish_tick() are queued for the next tick, and every
  // getter still shows the last completed tick. finish_tick() completes it; so does anything
  // that changes units, rigs or the backend. The CPU backend runs the whole tick in begin_tick().
  void begin_tick(float dt);
  void finish_tick();
  std::uint64_t tick_count() const { return data_.tick; }  // completed ticks

  // The units whose poses the host reads after each tick from now on (those a client streams):
  // the backend may then bring only their poses into the World each tick (Backend::subscribe:
  // the Vulkan backend with Readback::kEvents; either backend, with poses evaluated only there,
  // where a rig's poses are memoryless and CpuBackendOptions::poses_of_read_units_only is set), so
  // that the others' are exact only after sync(). Unknown or destroyed ids are ignored; the set
  // follows its units when slots move and carries over to a new backend. Until the first call,
  // backends are told nothing.
  void read_poses_of(std::span<const UnitId> units);

  // Poses of the last tick (spans stay valid until the next tick or unit change).
  std::span<const baked::PoseTransform> local_pose(UnitId unit) const;
  std::span<const baked::Mat3x4> model_pose(UnitId unit) const;
  std::span<const baked::Mat3x4> skinning_matrices(UnitId unit) const;
  std::span<const float> float_curves(UnitId unit) const;

  std::optional<UnitDebugView> debug_view(UnitId unit) const;
  std::vector<WorldEvent> events() const;  // what fired in the last tick, in spec order (E6)

  // The world starts on the CPU backend. Switching keeps all unit state: the simulation
  // continues as if it had never switched.
  std::string_view backend_name() const;
  // Brings every unit's state into WorldData now (a backend that reads back only part of the
  // world each tick downloads the rest), so every getter is exact until the next tick.
  void sync();
  void set_backend(std::unique_ptr<Backend> backend);

  const WorldData& data() const { return data_; }

 private:
  struct UnitLocation { RigId rig = 0; std::uint32_t slot = 0; bool alive = false; };
  const UnitLocation* locate(UnitId unit) const;

  WorldOptions options_;
  WorldData data_;
  std::unique_ptr<Backend> backend_;
  std::vector<UnitLocation> units_;                 // by UnitId
  std::vector<std::vector<UnitId>> slot_to_unit_;   // per rig, by slot
  // read_poses_of: the units, and whether the backend's subscriptions are behind them.
  std::vector<UnitId> read_units_;
  bool read_units_set_ = false;
  bool read_units_dirty_ = false;
  std::vector<std::vector<std::uint32_t>> read_slots_;  // per rig: begin_tick's scratch
};

}  // namespace posecast
