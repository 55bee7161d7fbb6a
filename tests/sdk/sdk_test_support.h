// Streams for the SDK tests without a server: the Fox-shaped synthetic rig of the codec tests,
// its RigInfo as GetRig would describe it, and a per-unit Encoder that produces the packets the
// server would send.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "posecast/client/rig_info.h"
#include "posecast/codec/codec.h"
#include "unit/codec_test_support.h"

namespace posecast::client::testing {

using codec::testing::fox_like_rig;
using codec::testing::model_matrices;
using codec::testing::SyntheticGait;

inline std::vector<Mat34> bind_model(const codec::CodecRig& rig) {
  std::vector<Mat34> model;
  model_matrices(rig, rig.bind, model);
  return model;
}

inline std::shared_ptr<RigInfo> rig_info_of(const codec::CodecRig& rig, std::string name = "fox") {
  auto info = std::make_shared<RigInfo>();
  info->name = std::move(name);
  info->parents = rig.parents;
  info->metres_per_unit = rig.metres_per_unit;
  for (std::uint32_t j = 0; j < rig.joint_count(); ++j) info->joint_names.push_back("joint" + std::to_string(j));
  for (const Mat34& m : bind_model(rig)) info->inverse_bind.push_back(codec::inverse(m));
  return info;
}

inline std::shared_ptr<const codec::StreamLayout> layout_of(const codec::CodecRig& rig, Format format) {
  auto layout = std::make_shared<codec::StreamLayout>();
  codec::LayoutOptions options;
  if (!codec::make_layout(rig, format, options, *layout).ok()) return nullptr;
  return layout;
}

// One unit as the server streams it: the gait, the exact poses of the last step, and the
// encoder for one subscriber (every frame is written: commit after each encode).
class ServerUnit {
 public:
  ServerUnit(const codec::CodecRig& rig, std::shared_ptr<const codec::StreamLayout> layout, std::uint64_t seed)
      : rig_(rig), gait_(rig, seed), encoder_(layout), inverse_bind_(rig_info_of(rig)->inverse_bind) {}

  // Steps the gait by dt and encodes the pose of `tick` into packet().
  bool step(std::uint64_t tick, float dt) {
    gait_.step(dt, local_);
    model_matrices(rig_, local_, model_);
    skinning_.resize(model_.size());
    for (std::size_t j = 0; j < model_.size(); ++j) skinning_[j] = codec::mul(model_[j], inverse_bind_[j]);
    codec::EncodeInfo info;
    if (!encoder_.encode(tick, codec::PoseInput{local_, model_, skinning_}, packet_, &info).ok()) return false;
    encoder_.commit();
    key_ = info.key;
    return true;
  }
  const std::vector<std::uint8_t>& packet() const { return packet_; }
  bool key() const { return key_; }
  const std::vector<Mat34>& model() const { return model_; }        // exact model-space pose
  const std::vector<Mat34>& skinning() const { return skinning_; }  // exact skinning matrices
  codec::Encoder& encoder() { return encoder_; }

 private:
  const codec::CodecRig& rig_;
  SyntheticGait gait_;
  codec::Encoder encoder_;
  std::vector<Mat34> inverse_bind_;
  std::vector<Trs> local_;
  std::vector<Mat34> model_, skinning_;
  std::vector<std::uint8_t> packet_;
  bool key_ = false;
};

inline double max_abs_diff(const Mat34& a, const Mat34& b) {
  double d = 0;
  for (int k = 0; k < 12; ++k) d = std::max(d, static_cast<double>(std::fabs(a.m[k] - b.m[k])));
  return d;
}

}  // namespace posecast::client::testing
