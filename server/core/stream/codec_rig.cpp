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
  for (const baked::BakedClip& clip : rig.clips) {
    for (std::uint32_t j = 0; j < n; ++j) {
      const std::size_t base = clip.first_channel + std::size_t{j} * baked::CHANNELS_PER_JOINT;
      if (base + baked::CHANNEL_SLOT_SCALE >= rig.channels.size()) break;
      if (rig.channels[base + baked::CHANNEL_SLOT_TRANSLATION].flags & baked::CHANNEL_FLAG_ANIMATED)
        out.flags[j] |= codec::kJointTranslationAnimated;
      if (rig.channels[base + baked::CHANNEL_SLOT_SCALE].flags & baked::CHANNEL_FLAG_ANIMATED)
        out.flags[j] |= codec::kJointScaleAnimated;
    }
  }
  return out;
}

}  // namespace posecast
