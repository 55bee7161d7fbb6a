#include "posecast/codec/stream_stats.h"

#include <algorithm>

namespace posecast::codec {

void StreamTotals::merge(const StreamTotals& o) {
  key_frames += o.key_frames;
  delta_frames += o.delta_frames;
  key_bits += o.key_bits;
  delta_bits += o.delta_bits;
  joint_updates_key += o.joint_updates_key;
  joint_updates_delta += o.joint_updates_delta;
  errors_mm.insert(errors_mm.end(), o.errors_mm.begin(), o.errors_mm.end());
}

double StreamTotals::error_percentile(double p) const {
  if (errors_mm.empty()) return 0;
  std::vector<float> v = errors_mm;
  const auto i = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(i), v.end());
  return static_cast<double>(v[i]);
}

std::vector<Mat34> bind_model_matrices(const CodecRig& rig) {
  std::vector<Trs> model(rig.joint_count());
  std::vector<Mat34> out(rig.joint_count());
  for (std::uint32_t j = 0; j < rig.joint_count(); ++j) {
    const std::uint32_t p = rig.parents[j];
    out[j] = p == kNoParent ? to_mat34(rig.bind[j]) : mul(out[p], to_mat34(rig.bind[j]));
  }
  return out;
}

UnitStreamMeter::UnitStreamMeter(std::shared_ptr<const StreamLayout> layout, InterpolationOptions interp, std::uint32_t samples)
    : layout_(layout),
      encoder_(layout),
      decoder_(layout),
      exact_(layout->format, layout->joint_count(), interp),
      decoded_(layout->format, layout->joint_count(), interp),
      samples_(std::max<std::uint32_t>(samples, 1)),
      tick_seconds_(interp.tick_seconds) {
  const std::uint32_t n = layout->joint_count();
  ma_.resize(n);
  mb_.resize(n);
  ta_.resize(n);
  tb_.resize(n);
  distance_.resize(n);
  for (std::uint32_t j = 0; j < n; ++j)
    distance_[j] = (layout->parents[j] == kNoParent ? 1.0f : 0.03f) / layout->metres_per_unit;
}

Status UnitStreamMeter::add(std::uint64_t tick, const PoseInput& pose, std::span<const Mat34> model,
                            std::span<const Mat34> bind_model, StreamTotals& totals) {
  const StreamLayout& l = *layout_;
  const std::uint32_t n = l.joint_count();
  EncodeInfo info;
  if (Status s = encoder_.encode(tick, pose, bytes_, &info); !s.ok()) return s;
  encoder_.commit();
  if (Status s = decoder_.decode(tick, bytes_, frame_); !s.ok()) return s;
  const std::uint64_t bits = bytes_.size() * 8;
  if (info.key) {
    ++totals.key_frames;
    totals.key_bits += bits;
    totals.joint_updates_key += n;
  } else {
    ++totals.delta_frames;
    totals.delta_bits += bits;
    totals.joint_updates_delta += n;
  }
  exact_frame_.tick = tick;
  if (l.format == Format::kMatrix) {
    exact_frame_.skinning.assign(pose.skinning.begin(), pose.skinning.end());
  } else {
    exact_frame_.model.resize(n);
    for (std::uint32_t j = 0; j < n; ++j) exact_frame_.model[j] = decompose(model[j]);
  }
  exact_.push(exact_frame_);
  decoded_.push(frame_);
  if (have_prev_) {
    // Render times between the previous frame and this one (what a client with a delay of one
    // frame interval shows), compared joint by joint.
    const double t0 = static_cast<double>(prev_tick_), t1 = static_cast<double>(tick);
    for (std::uint32_t k = 0; k < samples_; ++k) {
      const double tt = (t0 + (t1 - t0) * (static_cast<double>(k) + 0.5) / static_cast<double>(samples_)) * tick_seconds_;
      if (l.format == Format::kMatrix) {
        exact_.sample_matrices(tt, {}, ma_);
        decoded_.sample_matrices(tt, {}, mb_);
        for (std::uint32_t j = 0; j < n; ++j)
          totals.errors_mm.push_back(static_cast<float>(
              vertex_error_mm(mul(ma_[j], bind_model[j]), mul(mb_[j], bind_model[j]), distance_[j], l.metres_per_unit)));
      } else {
        exact_.sample_model(tt, ta_);
        decoded_.sample_model(tt, tb_);
        for (std::uint32_t j = 0; j < n; ++j)
          totals.errors_mm.push_back(
              static_cast<float>(vertex_error_mm(to_mat34(ta_[j]), to_mat34(tb_[j]), distance_[j], l.metres_per_unit)));
      }
    }
  }
  have_prev_ = true;
  prev_tick_ = tick;
  return {};
}

}  // namespace posecast::codec
