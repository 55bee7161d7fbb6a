// Pose codec property tests (issue 4): long delta chains over random and extreme poses with
// latest-wins gaps stay bit-exact between encoder and decoder and within the error budget;
// corrupt packets never change the decoder's state (stream-format.md §5).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <random>

#include "codec_test_support.h"
#include "posecast/codec/bitstream.h"
#include "posecast/codec/codec.h"

namespace posecast::codec {
namespace {

using testing::fox_like_rig;
using testing::model_matrices;
using testing::quat_mul;
using testing::SyntheticGait;

std::shared_ptr<const StreamLayout> make(const CodecRig& rig, Format f, LayoutOptions o = {}) {
  auto l = std::make_shared<StreamLayout>();
  const Status s = make_layout(rig, f, o, *l);
  EXPECT_TRUE(s.ok()) << s.message;
  return l;
}

void expect_same_state(const StreamState& a, const StreamState& b, const char* what) {
  EXPECT_EQ(a.valid, b.valid) << what;
  EXPECT_EQ(a.tick, b.tick) << what;
  EXPECT_EQ(a.prev_tick, b.prev_tick) << what;
  EXPECT_EQ(a.has_prev, b.has_prev) << what;
  EXPECT_EQ(a.frames_since_key, b.frames_since_key) << what;
  EXPECT_EQ(a.rot_index, b.rot_index) << what;
  EXPECT_EQ(a.value, b.value) << what;
  EXPECT_EQ(a.prev, b.prev) << what;
  EXPECT_EQ(a.prev_ok, b.prev_ok) << what;
  EXPECT_EQ(a.sum, b.sum) << what;
  EXPECT_EQ(a.count, b.count) << what;
  EXPECT_EQ(a.probs, b.probs) << what;
  EXPECT_EQ(a.last_sign, b.last_sign) << what;
}

void normalize(float q[4]) {
  const float n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int i = 0; i < 4; ++i) q[i] /= n;
}

// Largest virtual-vertex error (mm) of a decoded pose against the exact model matrices.
double pose_error(const StreamLayout& l, const DecodedPose& d, const std::vector<Mat34>& model) {
  double worst = 0;
  for (std::size_t j = 0; j < model.size(); ++j) {
    const float dist = (l.parents[j] == kNoParent ? 1.0f : 0.03f) / l.metres_per_unit;
    worst = std::max(worst, vertex_error_mm(model[j], to_mat34(d.model[j]), dist, l.metres_per_unit));
  }
  return worst;
}

// Poses that move through regimes every 500 frames: a gait; rotations that hover where two
// quaternion components are equally large (the smallest-three switch) with sign flips; random
// rotations; huge (100 m) and tiny (10 um) root translations; animated scales.
class ExtremeMotion {
 public:
  ExtremeMotion(const CodecRig& rig, std::uint64_t seed) : rig_(rig), gait_(rig, seed), rng_(static_cast<unsigned>(seed)) {}
  int regime(std::uint64_t frame) const { return static_cast<int>(frame / 500) % 5; }
  void step(std::uint64_t frame, std::uint64_t gap, std::vector<Trs>& local) {
    for (std::uint64_t i = 0; i < gap; ++i) gait_.step(1.0f / 30.0f, local);
    const int mode = regime(frame);
    std::uniform_real_distribution<float> u(-1, 1);
    for (std::size_t j = 0; j < local.size(); ++j) {
      Trs& x = local[j];
      if (rig_.flags[j] & kJointRotationStatic) {
        // the rig says no clip moves this rotation (LOCAL omits it)
      } else if (mode == 1) {  // |q_a| ~ |q_b| the largest, drifting slowly across the switch
        const float t = 0.02f * static_cast<float>(frame) + static_cast<float>(j);
        const float e = 0.05f * std::sin(t);
        float q[4] = {0.7f + e, 0.7f - e, 0.05f * u(rng_), 0.05f * u(rng_)};
        const int a = static_cast<int>(j % 4), b = (a + 1 + static_cast<int>(j % 3)) % 4;
        float r[4] = {q[2], q[3], q[2], q[3]};
        r[a] = q[0], r[b] = q[1];
        for (int c = 0, k = 2; c < 4; ++c)
          if (c != a && c != b) r[c] = q[k++];
        normalize(r);
        const float flip = (frame + j) % 3 == 0 ? -1.0f : 1.0f;
        for (int c = 0; c < 4; ++c) x.r[c] = flip * r[c];
      } else if (mode == 2) {  // random rotations every frame
        float r[4] = {u(rng_), u(rng_), u(rng_), u(rng_)};
        normalize(r);
        for (int c = 0; c < 4; ++c) x.r[c] = r[c];
      }
      if (rig_.flags[j] & kJointTranslationAnimated) {
        if (mode == 3) {
          const float mag = (frame / 50) % 2 ? 1e4f : 1e-3f;  // rig units: 100 m or 10 um
          for (float& t : x.t) t = mag * u(rng_);
        }
      }
      if (rig_.flags[j] & kJointScaleAnimated) {
        // Uniform scales: a non-uniform parent scale under a rotated child is a shear, which no
        // TRS format holds (the formats are documented without shear).
        const float sc = mode == 4 ? std::exp2(0.5f * std::sin(0.05f * static_cast<float>(frame) + static_cast<float>(j))) : 1.0f;
        for (int c = 0; c < 3; ++c) x.s[c] = sc;
      }
    }
  }

 private:
  const CodecRig& rig_;
  SyntheticGait gait_;
  std::mt19937 rng_;
};

class CodecProperty : public ::testing::TestWithParam<Format> {};

TEST_P(CodecProperty, TenThousandFrameChainsWithRandomGapsStayExactAndWithinBudget) {
  CodecRig rig = fox_like_rig();
  rig.flags[16] |= kJointScaleAnimated;  // a leg with animated scale (and its children in MODEL)
  rig.flags[6] |= kJointTranslationAnimated | kJointScaleAnimated;
  auto layout = make(rig, GetParam());
  Encoder enc(layout);
  Decoder dec(layout);
  ExtremeMotion motion(rig, 17);
  std::mt19937 rng(99);
  std::vector<Trs> local(rig.joint_count());
  std::vector<Mat34> model;
  std::vector<std::uint8_t> bytes;
  DecodedPose out, expect;
  std::uint64_t tick = 0, written = 0, keys = 0;
  double worst[5] = {0, 0, 0, 0, 0};
  for (std::uint64_t frame = 0; frame < 10000; ++frame) {
    // Latest wins: the tick advances by 1..4 (frames replaced before they were written).
    const std::uint64_t gap = 1 + (rng() % 8 == 0 ? rng() % 4 : 0);
    tick += gap;
    motion.step(frame, gap, local);
    model_matrices(rig, local, model);
    EncodeInfo info;
    const Status es = enc.encode(tick, PoseInput{local, model, {}}, bytes, &info);
    ASSERT_TRUE(es.ok()) << es.message << " frame " << frame << " " << format_name(GetParam());
    if (rng() % 5 == 0) continue;  // replaced before it was written: never reaches the client
    enc.commit();
    ++written;
    keys += info.key;
    const Status ds = dec.decode(tick, bytes, out);
    ASSERT_TRUE(ds.ok()) << ds.message << " frame " << frame;
    ASSERT_EQ(dec.reference().value, enc.reference().value) << "frame " << frame;
    ASSERT_EQ(dec.reference().rot_index, enc.reference().rot_index) << "frame " << frame;
    ASSERT_EQ(dec.reference().sum, enc.reference().sum) << "frame " << frame;
    reconstruct(*layout, enc.reference(), expect);
    for (std::size_t j = 0; j < out.model.size(); ++j)
      ASSERT_EQ(0, std::memcmp(&out.model[j], &expect.model[j], sizeof(Trs))) << "frame " << frame << " joint " << j;
    const int mode = motion.regime(frame);
    worst[mode] = std::max(worst[mode], pose_error(*layout, out, model));
  }
  EXPECT_EQ(keys, (written + layout->key_interval - 1) / layout->key_interval);
  // The budget holds for any rotation and translation (MODEL: a bound per joint; LOCAL: the
  // statistical split, under the 1 mm maximum). Scales move the levers the widths were
  // chosen for (a bone twice as long doubles the rotation error), so regime 4 gets that factor.
  const double bound = GetParam() == Format::kModel ? kDefaultModelErrorMm + 1e-6 : 1.0;
  for (int m = 0; m < 4; ++m) EXPECT_LE(worst[m], bound) << format_name(GetParam()) << " regime " << m;
  EXPECT_LE(worst[4], 2.0 * bound * (GetParam() == Format::kModel ? 1.5 : 1.0)) << format_name(GetParam()) << " scales";
  RecordProperty("worst_error_mm", std::to_string(std::max({worst[0], worst[1], worst[2], worst[3]})));
}

TEST_P(CodecProperty, CorruptPacketsNeverChangeTheDecoderState) {
  CodecRig rig = fox_like_rig();
  rig.flags[16] |= kJointScaleAnimated;
  auto layout = make(rig, GetParam(), LayoutOptions{0.0f, 0.03f, 1.0f, 40});
  Encoder enc(layout);
  Decoder dec(layout);
  ExtremeMotion motion(rig, 5);
  std::mt19937 rng(3);
  std::vector<Trs> local(rig.joint_count());
  std::vector<Mat34> model;
  std::vector<std::uint8_t> bytes;
  DecodedPose out, probe_out;
  std::uint64_t rejected = 0, tick = 0;
  for (std::uint64_t frame = 0; frame < 2500; ++frame) {
    tick += 1 + rng() % 2;
    motion.step(frame, 1, local);
    model_matrices(rig, local, model);
    const Status es = enc.encode(tick, PoseInput{local, model, {}}, bytes);
    ASSERT_TRUE(es.ok()) << es.message << " frame " << frame;
    enc.commit();
    for (int trial = 0; trial < 6; ++trial) {
      std::vector<std::uint8_t> junk = bytes;
      switch (trial % 3) {
        case 0:  // flipped bits
          for (int k = 0; k < 1 + trial; ++k) junk[rng() % junk.size()] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
          break;
        case 1:  // cut or extended
          junk.resize(rng() % 2 ? rng() % junk.size() : junk.size() + 1 + rng() % 4, static_cast<std::uint8_t>(rng()));
          break;
        default:  // random bytes
          for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
      }
      if (junk == bytes) continue;
      Decoder probe = dec;
      if (!probe.decode(tick, junk, probe_out).ok()) {
        ++rejected;
        expect_same_state(probe.reference(), dec.reference(), "rejected packet changed the state");
      }
    }
    const Status s = dec.decode(tick, bytes, out);
    ASSERT_TRUE(s.ok()) << s.message << " frame " << frame;
    ASSERT_EQ(dec.reference().value, enc.reference().value) << "frame " << frame;
  }
  EXPECT_GT(rejected, 2500u * 3u);  // most corruptions are detected (padding, ranges, lengths)
}

TEST(RangeCoder, RandomMixesOfAdaptiveAndDirectBitsRoundTripAndPinTheirLength) {
  std::mt19937_64 rng(11);
  for (int round = 0; round < 300; ++round) {
    // A random program of fields: adaptive bits with skewed sources (the probabilities must
    // learn them), direct fields of 0..64 bits, Rice and Exp-Golomb codes.
    const int fields = static_cast<int>(rng() % 400);
    std::vector<int> kind(static_cast<std::size_t>(fields));
    std::vector<std::uint64_t> value(kind.size()), width(kind.size());
    for (std::size_t i = 0; i < kind.size(); ++i) {
      kind[i] = static_cast<int>(rng() % 4);
      width[i] = rng() % 65;
      const std::uint64_t r = rng();
      value[i] = kind[i] == 0 ? (r % 100 < 3 + 90 * (i % 2) ? 1u : 0u) : kind[i] == 1 ? r : (r >> (1 + rng() % 63));
    }
    std::vector<std::uint16_t> pe(8, kProbInit), pd(8, kProbInit);
    std::vector<std::uint8_t> bytes;
    RangeEncoder w(bytes);
    for (std::size_t i = 0; i < kind.size(); ++i) {
      switch (kind[i]) {
        case 0: w.encode_bit(pe[i % 8], static_cast<unsigned>(value[i])); break;
        case 1: w.write(value[i], static_cast<unsigned>(width[i])); break;
        case 2: w.write_rice(value[i], static_cast<unsigned>(width[i] % 24)); break;
        default: w.write_exp_golomb(value[i] >> 2); break;
      }
    }
    w.finish();
    ASSERT_FALSE(bytes.empty());
    RangeDecoder r(bytes);
    for (std::size_t i = 0; i < kind.size(); ++i) {
      switch (kind[i]) {
        case 0: ASSERT_EQ(r.decode_bit(pd[i % 8]), value[i]) << "round " << round << " field " << i; break;
        case 1: {
          const std::uint64_t mask = width[i] == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << width[i]) - 1;
          ASSERT_EQ(r.read(static_cast<unsigned>(width[i])), value[i] & mask) << "round " << round << " field " << i;
          break;
        }
        case 2: ASSERT_EQ(r.read_rice(static_cast<unsigned>(width[i] % 24)), value[i]) << "round " << round; break;
        default: ASSERT_EQ(r.read_exp_golomb(), value[i] >> 2) << "round " << round; break;
      }
    }
    EXPECT_TRUE(r.at_clean_end()) << "round " << round;
    EXPECT_EQ(pd, pe);  // both sides' probabilities moved alike
    // The same reads over a packet one byte longer or shorter do not end cleanly.
    for (int delta : {-1, 1}) {
      std::vector<std::uint8_t> other = bytes;
      if (delta < 0) other.pop_back(); else other.push_back(static_cast<std::uint8_t>(1 + rng() % 255));
      RangeDecoder o(other);
      std::vector<std::uint16_t> po(8, kProbInit);
      for (std::size_t i = 0; i < kind.size(); ++i) {
        if (kind[i] == 0) o.decode_bit(po[i % 8]);
        else if (kind[i] == 1) o.read(static_cast<unsigned>(width[i]));
        else if (kind[i] == 2) o.read_rice(static_cast<unsigned>(width[i] % 24));
        else o.read_exp_golomb();
      }
      EXPECT_FALSE(o.at_clean_end()) << "round " << round << " length change " << delta;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(All, CodecProperty, ::testing::Values(Format::kModel, Format::kLocal),
                         [](const auto& p) { return std::string(format_name(p.param)); });

}  // namespace
}  // namespace posecast::codec
