// Measures a pose stream end to end as a client sees it: encode each frame, decode it, push it
// into an interpolation buffer, sample between frames and compare with the same interpolation
// of the exact poses, joint by joint, with the virtual-vertex metric (vertex_error_mm). Used by
// `posecast stream-stats`, benchmarks and tests.
#pragma once

#include <memory>
#include <vector>

#include "posecast/codec/codec.h"
#include "posecast/codec/interp.h"

namespace posecast::codec {

struct StreamTotals {
  std::uint64_t key_frames = 0, delta_frames = 0;
  std::uint64_t key_bits = 0, delta_bits = 0;    // whole bytes on the wire, times 8
  std::uint64_t joint_updates_key = 0, joint_updates_delta = 0;
  std::vector<float> errors_mm;                   // one per (sample, joint)
  double key_bits_per_joint() const { return joint_updates_key ? double(key_bits) / double(joint_updates_key) : 0; }
  double delta_bits_per_joint() const { return joint_updates_delta ? double(delta_bits) / double(joint_updates_delta) : 0; }
  void merge(const StreamTotals& o);
  // Percentile p in [0, 1] of errors_mm (sorts a copy); 0 if none.
  double error_percentile(double p) const;
};

class UnitStreamMeter {
 public:
  // samples: render times sampled per interval between consecutive frames.
  UnitStreamMeter(std::shared_ptr<const StreamLayout> layout, InterpolationOptions interp, std::uint32_t samples = 2);
  // One frame as the server produced it. `model` (exact model-space matrices) is the reference
  // for MODEL / LOCAL; for MATRIX the reference is `pose.skinning` against bind_model (the bind
  // model-space matrices, to turn skinning matrices back into model space).
  Status add(std::uint64_t tick, const PoseInput& pose, std::span<const Mat34> model, std::span<const Mat34> bind_model,
             StreamTotals& totals);

 private:
  std::shared_ptr<const StreamLayout> layout_;
  Encoder encoder_;
  Decoder decoder_;
  InterpolationBuffer exact_, decoded_;
  std::uint32_t samples_;
  double tick_seconds_;
  DecodedPose frame_, exact_frame_;
  std::vector<std::uint8_t> bytes_;
  std::vector<Mat34> bind_model_;
  std::vector<Mat34> ma_, mb_;
  std::vector<Trs> ta_, tb_;
  std::vector<float> distance_;  // virtual vertex distance per joint (rig units)
  bool have_prev_ = false;
  std::uint64_t prev_tick_ = 0;
};

// Bind model-space matrices of a rig (for UnitStreamMeter with MATRIX).
std::vector<Mat34> bind_model_matrices(const CodecRig& rig);

}  // namespace posecast::codec
