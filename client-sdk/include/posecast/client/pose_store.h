// The client's poses of all subscribed units: per unit a UnitStream (decoder + interpolation
// buffer) and the interpolated root transform, fed with frames as the Stream service sends them
// and sampled by the render thread. Thread-safe: one thread applies frames (the subscription's
// receive thread), any thread samples. No gRPC: tests feed it from a codec::Encoder.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "posecast/client/rig_info.h"
#include "posecast/client/skinning.h"
#include "posecast/client/types.h"
#include "posecast/client/unit_stream.h"
#include "posecast/codec/interp.h"

namespace posecast::client {

// One unit's part of a frame (proto: posecast.v1.UnitPacket), viewing the caller's memory.
struct PacketView {
  UnitId unit = 0;
  std::uint32_t rig = 0;                  // the server's rig id
  std::span<const std::uint8_t> packet;   // one codec packet (docs/stream-format.md §5)
  bool key = false;                       // a key frame packet
  std::span<const float> root;            // 12 floats (row-major 3x4 model -> world) or empty: unchanged
};

// One frame (proto: posecast.v1.Frame).
struct FrameView {
  std::uint64_t tick = 0;
  std::span<const PacketView> units;
  std::span<const UnitId> removed;  // units that left the interest set or were destroyed
  bool full_key = false;            // every unit of the interest, as key packets: drop all others
};

// What applying a frame did. Errors are per unit: a unit whose packet fails to decode is dropped
// (its stream state is lost) and comes back with its next key packet.
struct FrameResult {
  std::uint32_t decoded = 0;   // packets decoded
  std::uint32_t failed = 0;    // packets that failed (their units were dropped)
  std::string first_error;     // the first failure, naming the unit
};

class PoseStore {
 public:
  explicit PoseStore(codec::InterpolationOptions interpolation = {});

  // The stream layout of a rig in the stream's current format (proto: StreamLayout). Units of
  // the rig switch to it at their next key packet. The rig's metadata is optional for MATRIX
  // and for model-space output; skinning matrices of MODEL / LOCAL need its inverse binds.
  Status set_layout(std::uint32_t rig, std::span<const std::uint8_t> layout_blob);
  Status set_rig(std::uint32_t rig, std::shared_ptr<const RigInfo> info);
  std::shared_ptr<const RigInfo> rig(std::uint32_t rig) const;
  bool has_layout(std::uint32_t rig) const;
  // Changes the tick period (from the subscription's ack); forgets all units.
  void set_tick_seconds(double tick_seconds);

  // Decodes a frame: units in `removed` (or, for a full key frame, all units not in it) are
  // dropped first, then each packet is decoded in order. A key packet of an unknown unit (or of a unit whose rig has a new layout) starts it;
  // a delta of an unknown unit is an error for that unit.
  FrameResult apply(const FrameView& frame);
  void clear();

  // Newest frame tick applied (0 before any) and its time in seconds.
  std::uint64_t latest_tick() const;
  double latest_time() const;
  // The units that have a pose, ascending.
  void units(std::vector<UnitId>& out) const;
  bool contains(UnitId unit) const;
  std::uint32_t joint_count(UnitId unit) const;  // 0 for an unknown unit

  // Interpolated poses at `time` (server seconds: render time). False for an unknown unit or a
  // span of the wrong size; see UnitStream.
  bool sample_model(UnitId unit, double time, std::span<Trs> out) const;
  bool sample_skinning(UnitId unit, double time, std::span<Mat34> out) const;
  bool sample_root(UnitId unit, double time, Mat34& out) const;
  // The last decoded frame of a unit copied into caller buffers (PoseOut), and its tick.
  Status latest(UnitId unit, const PoseOut& out, std::uint64_t* tick = nullptr) const;

  // For the instanced shader: the skinning matrices of `units` at `time`, back to back into
  // `palette` (e.g. a mapped GPU buffer), and per unit its SkinInstance (root at `time`, palette
  // offset, joint count). Checks everything first: on error nothing is written. `used` receives
  // the number of matrices written.
  Status sample_palette(double time, std::span<const UnitId> units, std::span<Mat34> palette,
                        std::span<SkinInstance> instances, std::size_t* used = nullptr) const;

 private:
  struct Unit {
    std::uint32_t rig = 0;
    std::unique_ptr<UnitStream> stream;
    codec::InterpolationBuffer root;   // one-joint MODEL buffer of the root transform
    Trs last_root;                     // the root as last sent (frames repeat it when unchanged)
  };
  struct Rig {
    std::shared_ptr<const codec::StreamLayout> layout;  // current layout, null until sent
    std::vector<std::uint8_t> blob;                     // its serialized form (resending it changes nothing)
    std::shared_ptr<const RigInfo> info;                // metadata, may be null
  };
  Status apply_packet(const PacketView& p, std::uint64_t tick);
  const Unit* find(UnitId unit) const;

  mutable std::mutex mutex_;
  codec::InterpolationOptions interpolation_;
  std::unordered_map<std::uint32_t, Rig> rigs_;
  std::unordered_map<UnitId, Unit> units_;
  std::uint64_t latest_tick_ = 0;
  codec::DecodedPose root_frame_;     // scratch: the root pushed per frame
};

}  // namespace posecast::client
