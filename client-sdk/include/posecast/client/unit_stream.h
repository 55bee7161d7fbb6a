// One unit's pose stream on the client: the codec decoder (whose integer state follows the
// server's encoder for this subscriber and unit) and an interpolation buffer of the last decoded
// frames. No gRPC: the subscription feeds it packets, tests feed it packets from an Encoder.
// Not thread-safe (PoseStore adds the lock); no allocation per frame after the first.
#pragma once

#include <cstdint>
#include <memory>
#include <span>

#include "posecast/client/rig_info.h"
#include "posecast/client/types.h"
#include "posecast/codec/codec.h"
#include "posecast/codec/interp.h"

namespace posecast::client {

// Caller-owned outputs of a decode, each either empty (not wanted) or exactly joint_count long.
struct PoseOut {
  std::span<Trs> model;       // MODEL / LOCAL: model-space TRS per joint (empty for MATRIX)
  std::span<Trs> local;       // LOCAL: local TRS per joint as streamed (empty otherwise)
  std::span<Mat34> skinning;  // skinning matrices per joint: MATRIX as streamed, else model x inverse bind
};

class UnitStream {
 public:
  // `layout` is the stream layout of the unit's rig in the subscription's format; `rig` gives
  // the inverse binds for skinning matrices (it may be null for MATRIX, or when only model-space
  // transforms are wanted). The rig's joint count must equal the layout's.
  UnitStream(std::shared_ptr<const codec::StreamLayout> layout, std::shared_ptr<const RigInfo> rig,
             codec::InterpolationOptions interpolation);

  // Decodes the packet of `tick` and adds the frame to the interpolation buffer. The packets of
  // a unit must be decoded in stream order (ticks increase). On error nothing changes.
  Status decode(std::uint64_t tick, std::span<const std::uint8_t> packet);
  // The same, also writing the decoded frame into the caller's buffers (e.g. a GPU upload
  // buffer). Spans of the wrong size are an error, checked before anything changes.
  Status decode(std::uint64_t tick, std::span<const std::uint8_t> packet, const PoseOut& out);

  // The last decoded frame into the caller's buffers (as decode would have written it).
  Status latest(const PoseOut& out) const;
  // Sets the rig metadata later (it must have the layout's joint count).
  void set_rig(std::shared_ptr<const RigInfo> rig) { rig_ = std::move(rig); }

  // Forgets the frames (not the decoder state): call when the unit re-enters the interest set,
  // so that the pose is not interpolated across the time it was away.
  void clear_frames();

  bool has_frame() const { return !interp_.empty(); }
  std::uint64_t latest_tick() const { return frame_.tick; }  // of the last decoded frame
  double latest_time() const { return interp_.latest_time(); }
  // Samples the interpolation buffer at `time` (seconds of server time, tick * tick_seconds):
  // nlerp / lerp between the frames around it, bounded extrapolation past the newest, the oldest
  // before it. False if no frame yet or a span has the wrong size (or model for MATRIX).
  bool sample_model(double time, std::span<Trs> out) const;
  bool sample_skinning(double time, std::span<Mat34> out) const;

  Format format() const { return layout_->format; }
  std::uint32_t joint_count() const { return layout_->joint_count(); }
  const codec::StreamLayout& layout() const { return *layout_; }
  const std::shared_ptr<const RigInfo>& rig() const { return rig_; }

 private:
  Status check(const PoseOut& out) const;
  std::shared_ptr<const codec::StreamLayout> layout_;
  std::shared_ptr<const RigInfo> rig_;
  codec::Decoder decoder_;
  codec::InterpolationBuffer interp_;
  codec::DecodedPose frame_;  // the last decoded frame
};

}  // namespace posecast::client
