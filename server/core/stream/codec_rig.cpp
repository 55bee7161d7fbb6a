#include "core/stream/codec_rig.h"

#include <cstddef>
#include <type_traits>

namespace posecast {

static_assert(sizeof(codec::Trs) == sizeof(baked::PoseTransform) && offsetof(codec::Trs, r) == offsetof(baked::PoseTransform, r) &&
              offsetof(codec::Trs, s) == offsetof(baked::PoseTransform, s));
static_assert(sizeof(codec::Mat34) == sizeof(baked::Mat3x4));
static_assert(std::is_standard_layout_v<codec::Trs> && std::is_standard_layout_v<codec::Mat34>);

codec::CodecRig make_codec_rig(const BakedRig& rig, float metres_per_unit) {
  codec::CodecRig out;
  const std::uint32_t n = rig.joint_count();
  out.metres_per_unit = metres_per_unit;
  out.parents.resize(n);
  out.flags.assign(n, 0);
  out.bind.resize(n);
  for (std::uint32_t j = 0; j < n; ++j) {
    const baked::BakedJoint& b = rig.joints[j];
    out.parents[j] = b.parent == baked::PC_NONE ? codec::kNoParent : b.parent;
    codec::Trs& t = out.bind[j];
    for (int i = 0; i < 3; ++i) t.t[i] = b.bind_t[i], t.s[i] = b.bind_s[i];
    for (int i = 0; i < 4; ++i) t.r[i] = b.bind_r[i];
  }
  // A property varies if some clip animates it with anything but its bind value held constant.
  auto varies = [&](const baked::BakedChannel& ch, const float* bind, int n_values) {
    if (!(ch.flags & baked::CHANNEL_FLAG_ANIMATED)) return false;
    if (ch.mode != baked::CHANNEL_MODE_CONSTANT || ch.first_coeff + static_cast<std::size_t>(n_values) > rig.coeffs.size()) return true;
    bool same = true, negated = true;
    for (int i = 0; i < n_values; ++i) {
      same = same && rig.coeffs[ch.first_coeff + static_cast<std::size_t>(i)] == bind[i];
      negated = negated && rig.coeffs[ch.first_coeff + static_cast<std::size_t>(i)] == -bind[i];
    }
    return !(same || (n_values == 4 && negated));
  };
  std::vector<std::uint8_t> rotation_varies(n, 0);
  for (const baked::BakedClip& clip : rig.clips) {
    for (std::uint32_t j = 0; j < n; ++j) {
      const std::size_t base = clip.first_channel + std::size_t{j} * baked::CHANNELS_PER_JOINT;
      if (base + baked::CHANNEL_SLOT_SCALE >= rig.channels.size()) break;
      const baked::BakedJoint& b = rig.joints[j];
      if (varies(rig.channels[base + baked::CHANNEL_SLOT_TRANSLATION], b.bind_t, 3)) out.flags[j] |= codec::kJointTranslationAnimated;
      if (varies(rig.channels[base + baked::CHANNEL_SLOT_SCALE], b.bind_s, 3)) out.flags[j] |= codec::kJointScaleAnimated;
      if (varies(rig.channels[base + baked::CHANNEL_SLOT_ROTATION], b.bind_r, 4)) rotation_varies[j] = 1;
    }
  }
  for (std::uint32_t j = 0; j < n; ++j)
    if (!rotation_varies[j]) out.flags[j] |= codec::kJointRotationStatic;
  return out;
}

}  // namespace posecast
