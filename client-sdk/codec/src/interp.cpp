#include "posecast/codec/interp.h"

#include <algorithm>
#include <cmath>

namespace posecast::codec {

Trs interpolate(const Trs& a, const Trs& b, float alpha) {
  Trs o;
  const float dot = a.r[0] * b.r[0] + a.r[1] * b.r[1] + a.r[2] * b.r[2] + a.r[3] * b.r[3];
  const float sign = dot < 0 ? -1.0f : 1.0f;
  float len2 = 0;
  for (int i = 0; i < 4; ++i) {
    o.r[i] = a.r[i] + (sign * b.r[i] - a.r[i]) * alpha;
    len2 += o.r[i] * o.r[i];
  }
  const float inv = len2 > 0 ? 1.0f / std::sqrt(len2) : 0.0f;
  for (int i = 0; i < 4; ++i) o.r[i] = len2 > 0 ? o.r[i] * inv : a.r[i];
  for (int i = 0; i < 3; ++i) {
    o.t[i] = a.t[i] + (b.t[i] - a.t[i]) * alpha;
    o.s[i] = a.s[i] + (b.s[i] - a.s[i]) * alpha;
  }
  return o;
}

InterpolationBuffer::InterpolationBuffer(Format format, std::uint32_t joint_count, InterpolationOptions options)
    : format_(format), joints_(joint_count), options_(options) {
  options_.capacity = std::max<std::uint32_t>(options_.capacity, 2);
  ring_.resize(options_.capacity);
  for (Slot& s : ring_) {
    if (format_ == Format::kMatrix) s.skinning.resize(joint_count);
    else s.model.resize(joint_count);
  }
  scratch_.resize(joint_count);
}

void InterpolationBuffer::push(const DecodedPose& f) {
  if (size_ > 0 && f.tick <= ring_[head_].tick) return;
  if (format_ == Format::kMatrix ? f.skinning.size() != joints_ : f.model.size() != joints_) return;
  head_ = (head_ + 1) % options_.capacity;
  Slot& s = ring_[head_];
  s.tick = f.tick;
  if (format_ == Format::kMatrix) std::copy(f.skinning.begin(), f.skinning.end(), s.skinning.begin());
  else std::copy(f.model.begin(), f.model.end(), s.model.begin());
  size_ = std::min(size_ + 1, options_.capacity);
}

double InterpolationBuffer::latest_time() const {
  return size_ == 0 ? 0.0 : static_cast<double>(ring_[head_].tick) * options_.tick_seconds;
}

bool InterpolationBuffer::bracket(double time, const Slot*& a, const Slot*& b, float& alpha) const {
  if (size_ == 0) return false;
  const std::uint32_t cap = options_.capacity;
  auto at = [&](std::uint32_t back) -> const Slot& { return ring_[(head_ + cap - back) % cap]; };
  auto t_of = [&](const Slot& s) { return static_cast<double>(s.tick) * options_.tick_seconds; };
  const Slot& newest = at(0);
  if (size_ == 1 || time <= t_of(at(size_ - 1))) {
    a = b = (size_ == 1 ? &newest : &at(size_ - 1));
    alpha = 0;
    return true;
  }
  if (time >= t_of(newest)) {  // extrapolate from the last two frames, bounded
    const Slot& prev = at(1);
    const double t = std::min(time, t_of(newest) + options_.max_extrapolation_s);
    a = &prev;
    b = &newest;
    alpha = static_cast<float>((t - t_of(prev)) / (t_of(newest) - t_of(prev)));
    return true;
  }
  for (std::uint32_t back = 1; back < size_; ++back) {
    const Slot& older = at(back);
    if (t_of(older) <= time) {
      const Slot& newer = at(back - 1);
      a = &older;
      b = &newer;
      alpha = static_cast<float>((time - t_of(older)) / (t_of(newer) - t_of(older)));
      return true;
    }
  }
  return false;
}

bool InterpolationBuffer::sample_model(double time, std::span<Trs> out) const {
  if (format_ == Format::kMatrix || out.size() != joints_) return false;
  const Slot *a, *b;
  float alpha;
  if (!bracket(time, a, b, alpha)) return false;
  for (std::uint32_t j = 0; j < joints_; ++j) out[j] = interpolate(a->model[j], b->model[j], alpha);
  return true;
}

bool InterpolationBuffer::sample_matrices(double time, std::span<const Mat34> inverse_bind, std::span<Mat34> out) const {
  if (out.size() != joints_ || (!inverse_bind.empty() && inverse_bind.size() != joints_)) return false;
  if (format_ == Format::kMatrix) {
    const Slot *a, *b;
    float alpha;
    if (!bracket(time, a, b, alpha)) return false;
    for (std::uint32_t j = 0; j < joints_; ++j)
      for (int k = 0; k < 12; ++k)
        out[j].m[k] = a->skinning[j].m[k] + (b->skinning[j].m[k] - a->skinning[j].m[k]) * alpha;
    return true;
  }
  if (!sample_model(time, scratch_)) return false;
  for (std::uint32_t j = 0; j < joints_; ++j) {
    const Mat34 m = to_mat34(scratch_[j]);
    out[j] = inverse_bind.empty() ? m : mul(m, inverse_bind[j]);
  }
  return true;
}

}  // namespace posecast::codec
