// Client-side interpolation buffer: holds the last few decoded frames of one unit and samples
// them at a render time = latest server time - delay. Between frames rotations are nlerped
// (shortest arc) and translations / scales lerped; MATRIX frames are lerped per element. Past
// the newest frame it extrapolates from the last two frames for at most max_extrapolation_s,
// then holds. Before the oldest frame it holds the oldest. No allocation after construction.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "posecast/codec/codec.h"

namespace posecast::codec {

struct InterpolationOptions {
  double tick_seconds = 1.0 / 30.0;     // server tick period (frame time = tick * tick_seconds)
  double delay_s = 0.1;                 // render this far behind the newest frame
  double max_extrapolation_s = 0.1;     // extrapolate at most this far past the newest frame
  std::uint32_t capacity = 8;           // frames kept
};

class InterpolationBuffer {
 public:
  InterpolationBuffer(Format format, std::uint32_t joint_count, InterpolationOptions options = {});
  // Adds a decoded frame; frames must arrive in increasing tick order (older ones are ignored).
  void push(const DecodedPose& frame);
  bool empty() const { return size_ == 0; }
  // Forgets all frames (e.g. the unit left the view and comes back: do not blend across the gap).
  void clear() { size_ = 0; }
  // Newest frame's time in seconds, and the render time it implies.
  double latest_time() const;
  double render_time() const { return latest_time() - options_.delay_s; }
  // Model-space TRS per joint at `time` (MODEL / LOCAL). False if empty or the wrong format.
  bool sample_model(double time, std::span<Trs> out) const;
  // Matrices at `time`: MATRIX: the skinning matrices; MODEL / LOCAL: model * inverse_bind
  // (pass the rig's inverse bind matrices) or the model matrices when inverse_bind is empty.
  bool sample_matrices(double time, std::span<const Mat34> inverse_bind, std::span<Mat34> out) const;

 private:
  struct Slot { std::uint64_t tick = 0; std::vector<Trs> model; std::vector<Mat34> skinning; };
  // The two frames around `time` and the blend factor (may exceed 1 when extrapolating).
  bool bracket(double time, const Slot*& a, const Slot*& b, float& alpha) const;
  Format format_;
  std::uint32_t joints_;
  InterpolationOptions options_;
  std::vector<Slot> ring_;
  std::uint32_t head_ = 0;  // index of the newest
  std::uint32_t size_ = 0;
  mutable std::vector<Trs> scratch_;
};

// Interpolates two model-space TRS (alpha in [0, 1], or > 1 to extrapolate).
Trs interpolate(const Trs& a, const Trs& b, float alpha);

}  // namespace posecast::codec
