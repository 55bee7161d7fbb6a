#include "posecast/client/unit_stream.h"

#include <algorithm>

namespace posecast::client {

UnitStream::UnitStream(std::shared_ptr<const codec::StreamLayout> layout, std::shared_ptr<const RigInfo> rig,
                       codec::InterpolationOptions interpolation)
    : layout_(std::move(layout)),
      rig_(std::move(rig)),
      decoder_(layout_),
      interp_(layout_->format, layout_->joint_count(), interpolation) {}

Status UnitStream::check(const PoseOut& out) const {
  const std::size_t n = joint_count();
  auto bad = [n](std::size_t size) { return size != 0 && size != n; };
  if (bad(out.model.size()) || bad(out.local.size()) || bad(out.skinning.size()))
    return Status::error("output spans must be empty or hold " + std::to_string(n) + " joints");
  if (format() == Format::kMatrix && !out.model.empty()) return Status::error("MATRIX frames have no model-space TRS");
  if (format() != Format::kLocal && !out.local.empty()) return Status::error("only LOCAL frames have local TRS");
  if (format() != Format::kMatrix && !out.skinning.empty() && (!rig_ || rig_->inverse_bind.size() != n))
    return Status::error("skinning matrices of MODEL / LOCAL frames need the rig's " + std::to_string(n) +
                         " inverse binds");
  return {};
}

Status UnitStream::decode(std::uint64_t tick, std::span<const std::uint8_t> packet) { return decode(tick, packet, {}); }

Status UnitStream::decode(std::uint64_t tick, std::span<const std::uint8_t> packet, const PoseOut& out) {
  if (Status s = check(out); !s.ok()) return s;
  if (Status s = decoder_.decode(tick, packet, frame_); !s.ok()) return s;
  interp_.push(frame_);
  return latest(out);
}

Status UnitStream::latest(const PoseOut& out) const {
  if (Status s = check(out); !s.ok()) return s;
  if (interp_.empty()) return Status::error("no frame decoded yet");
  if (!out.model.empty()) std::copy(frame_.model.begin(), frame_.model.end(), out.model.begin());
  if (!out.local.empty()) std::copy(frame_.local.begin(), frame_.local.end(), out.local.begin());
  if (!out.skinning.empty()) {
    if (format() == Format::kMatrix) {
      std::copy(frame_.skinning.begin(), frame_.skinning.end(), out.skinning.begin());
    } else {
      for (std::size_t j = 0; j < frame_.model.size(); ++j)
        out.skinning[j] = codec::mul(codec::to_mat34(frame_.model[j]), rig_->inverse_bind[j]);
    }
  }
  return {};
}

void UnitStream::clear_frames() { interp_.clear(); }

bool UnitStream::sample_model(double time, std::span<Trs> out) const { return interp_.sample_model(time, out); }

bool UnitStream::sample_skinning(double time, std::span<Mat34> out) const {
  if (format() == Format::kMatrix) return interp_.sample_matrices(time, {}, out);
  if (!rig_) return false;
  return interp_.sample_matrices(time, rig_->inverse_bind, out);
}

}  // namespace posecast::client
