// Adapter from a BakedRig to the pose codec's CodecRig (client-sdk/codec, which knows nothing of
// posecast_core). Also checks at compile time that the codec's plain-float types alias the
// baked layouts, so that World's pose spans can be handed to the encoder without copies.
#pragma once

#include <span>

#include "core/bake/baked_rig.h"
#include "posecast/codec/codec.h"

namespace posecast {

// parents, bind TRS and which joints' translation / scale / rotation some clip changes
// (CHANNEL_FLAG_ANIMATED, unless the channel holds the bind value constant). metres_per_unit:
// the rig's unit scale (glTF: 1).
codec::CodecRig make_codec_rig(const BakedRig& rig, float metres_per_unit = 1.0f);

inline std::span<const codec::Trs> as_codec(std::span<const baked::PoseTransform> s) {
  return {reinterpret_cast<const codec::Trs*>(s.data()), s.size()};
}
inline std::span<const codec::Mat34> as_codec(std::span<const baked::Mat3x4> s) {
  return {reinterpret_cast<const codec::Mat34*>(s.data()), s.size()};
}

}  // namespace posecast
