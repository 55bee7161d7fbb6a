// Pose codec: round trips per format within the error budget, long delta chains without drift,
// latest-wins replacement, key frame cadence, bad input rejected (stream-format.md).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <random>

#include "codec_test_support.h"
#include "posecast/codec/bitstream.h"
#include "posecast/codec/codec.h"
#include "posecast/codec/interp.h"
#include "posecast/codec/stream_stats.h"

namespace posecast::codec {
namespace {

using testing::fox_like_rig;
using testing::model_matrices;
using testing::SyntheticGait;

std::shared_ptr<const StreamLayout> layout_for(const CodecRig& rig, Format f, LayoutOptions o = {}) {
  auto l = std::make_shared<StreamLayout>();
  const Status s = make_layout(rig, f, o, *l);
  EXPECT_TRUE(s.ok()) << s.message;
  return l;
}

PoseInput input_of(const std::vector<Trs>& local, const std::vector<Mat34>& model, const std::vector<Mat34>& skin) {
  return PoseInput{local, model, skin};
}

std::vector<Mat34> skinning_of(const std::vector<Mat34>& model, const std::vector<Mat34>& inverse_bind) {
  std::vector<Mat34> s(model.size());
  for (std::size_t j = 0; j < model.size(); ++j) s[j] = mul(model[j], inverse_bind[j]);
  return s;
}

// Largest virtual-vertex error (mm) between the decoded pose and the exact model matrices.
double pose_error(const StreamLayout& l, const DecodedPose& d, const std::vector<Mat34>& model,
                  const std::vector<Mat34>& bind_model) {
  double worst = 0;
  for (std::size_t j = 0; j < model.size(); ++j) {
    const float dist = (l.parents[j] == kNoParent ? 1.0f : 0.03f) / l.metres_per_unit;
    const Mat34 got = l.format == Format::kMatrix ? mul(d.skinning[j], bind_model[j]) : to_mat34(d.model[j]);
    worst = std::max(worst, vertex_error_mm(model[j], got, dist, l.metres_per_unit));
  }
  return worst;
}

struct Chain {
  CodecRig rig = fox_like_rig();
  std::vector<Mat34> bind_model = bind_model_matrices(rig);
  std::vector<Mat34> inverse_bind;
  Chain() {
    for (const Mat34& m : bind_model) inverse_bind.push_back(inverse(m));
  }
};

class CodecFormats : public ::testing::TestWithParam<Format> {};

TEST_P(CodecFormats, RoundTripWithinBudgetOverLongDeltaChain) {
  Chain c;
  auto layout = layout_for(c.rig, GetParam());
  Encoder enc(layout);
  Decoder dec(layout);
  SyntheticGait gait(c.rig, 3);
  std::vector<Trs> local;
  std::vector<Mat34> model;
  std::vector<std::uint8_t> bytes;
  DecodedPose out, expect;
  double worst = 0;
  std::size_t keys = 0;
  for (std::uint64_t tick = 1; tick <= 3000; ++tick) {
    gait.step(1.0f / 30.0f, local);
    model_matrices(c.rig, local, model);
    const auto skin = skinning_of(model, c.inverse_bind);
    EncodeInfo info;
    ASSERT_TRUE(enc.encode(tick, input_of(local, model, skin), bytes, &info).ok());
    enc.commit();
    keys += info.key;
    const Status s = dec.decode(tick, bytes, out);
    ASSERT_TRUE(s.ok()) << s.message << " at tick " << tick;
    worst = std::max(worst, pose_error(*layout, out, model, c.bind_model));
    // No drift: the decoder's integer state is the encoder's reference, exactly.
    ASSERT_EQ(dec.reference().value, enc.reference().value) << "tick " << tick;
    ASSERT_EQ(dec.reference().rot_index, enc.reference().rot_index);
    if (GetParam() != Format::kMatrix) {
      reconstruct(*layout, enc.reference(), expect);
      for (std::size_t j = 0; j < out.model.size(); ++j)
        ASSERT_EQ(0, std::memcmp(&out.model[j], &expect.model[j], sizeof(Trs)));
    }
  }
  // MODEL's budget is a bound; LOCAL's is split statistically along chains (issue 4 targets: p99
  // 0.1 mm, max 1 mm after interpolation; here the max of raw decoded frames).
  EXPECT_LE(worst, GetParam() == Format::kLocal ? 1.0 : kDefaultModelErrorMm + 1e-6) << format_name(GetParam());
  if (GetParam() == Format::kMatrix) {
    EXPECT_EQ(keys, 3000u);
    EXPECT_LT(worst, 1e-3);
  } else {
    EXPECT_EQ(keys, (3000u + 89u) / 90u);  // one every key_interval frames written
  }
}

TEST_P(CodecFormats, ExtremePosesDecodeWithinBudget) {
  // Near-180 degree rotations, sign flips between frames, large and tiny translations,
  // rotations jumping to unrelated ones (forces re-keyed joints).
  CodecRig rig = fox_like_rig();
  for (auto& f : rig.flags) f = kJointTranslationAnimated;  // every rotation streamed too
  auto layout = layout_for(rig, GetParam());
  const auto bind_model = bind_model_matrices(rig);
  std::vector<Mat34> inverse_bind;
  for (const Mat34& m : bind_model) inverse_bind.push_back(inverse(m));
  Encoder enc(layout);
  Decoder dec(layout);
  std::mt19937 rng(42);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<Trs> local(rig.joint_count());
  std::vector<Mat34> model;
  std::vector<std::uint8_t> bytes;
  DecodedPose out;
  for (std::uint64_t tick = 1; tick <= 2000; ++tick) {
    for (std::size_t j = 0; j < local.size(); ++j) {
      Trs& x = local[j];
      float q[4];
      const int mode = static_cast<int>(tick / 100) % 4;
      if (mode == 0) {  // near 180 degrees about a random axis
        const float e = 1e-4f * u(rng);
        q[0] = u(rng), q[1] = u(rng), q[2] = u(rng), q[3] = e;
      } else {
        for (float& v : q) v = u(rng);
      }
      float n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
      const float flip = (tick + j) % 2 ? -1.0f : 1.0f;
      for (int i = 0; i < 4; ++i) x.r[i] = flip * q[i] / n;
      const float mag = mode == 2 ? 1e4f : (mode == 3 ? 1e-3f : 30.0f);  // 100 m or 10 um
      for (float& t : x.t) t = mag * u(rng);
      for (float& s : x.s) s = 1;
    }
    model_matrices(rig, local, model);
    const auto skin = skinning_of(model, inverse_bind);
    ASSERT_TRUE(enc.encode(tick, input_of(local, model, skin), bytes).ok());
    enc.commit();
    const Status s = dec.decode(tick, bytes, out);
    ASSERT_TRUE(s.ok()) << s.message;
    ASSERT_EQ(dec.reference().value, enc.reference().value);
    if (GetParam() == Format::kLocal) {
      // Closed-loop quantization: every joint (all translations animated here) is placed
      // against its reconstructed parent, so errors stay at the joint's own share even for
      // bones of 100 m.
      ASSERT_LE(pose_error(*layout, out, model, bind_model), 1.0) << "tick " << tick;
    } else {
      // Translations of 100 m in model space chain to km; compare relative to the magnitude.
      const double err = pose_error(*layout, out, model, bind_model);
      ASSERT_LE(err, kDefaultModelErrorMm + 1e-6 * std::max(1.0, std::fabs(double(model[0].m[3])))) << "tick " << tick;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(All, CodecFormats, ::testing::Values(Format::kModel, Format::kLocal, Format::kMatrix),
                         [](const auto& p) { return std::string(format_name(p.param)); });

TEST(Codec, SkippedFramesRebaseOnWhatWasWritten) {
  // Latest wins: frames encoded but never written (no commit) must not affect the stream.
  Chain c;
  for (Format f : {Format::kModel, Format::kLocal}) {
    auto layout = layout_for(c.rig, f);
    Encoder enc(layout);
    Decoder dec(layout);
    SyntheticGait gait(c.rig, 9);
    std::vector<Trs> local;
    std::vector<Mat34> model;
    std::vector<std::uint8_t> bytes;
    DecodedPose out;
    std::mt19937 rng(5);
    for (std::uint64_t tick = 1; tick <= 1500; ++tick) {
      gait.step(1.0f / 30.0f, local);
      model_matrices(c.rig, local, model);
      ASSERT_TRUE(enc.encode(tick, input_of(local, model, {}), bytes).ok());
      if (rng() % 3 == 0) continue;  // replaced before it was written
      enc.commit();
      const Status s = dec.decode(tick, bytes, out);
      ASSERT_TRUE(s.ok()) << s.message;
      ASSERT_EQ(dec.reference().value, enc.reference().value);
      ASSERT_LE(pose_error(*layout, out, model, c.bind_model), 1.0);
    }
  }
}

TEST(Codec, KeyFrameCadenceAndForcedKey) {
  Chain c;
  LayoutOptions o;
  o.key_interval = 10;
  auto layout = layout_for(c.rig, Format::kLocal, o);
  Encoder enc(layout);
  SyntheticGait gait(c.rig, 1);
  std::vector<Trs> local;
  std::vector<std::uint8_t> bytes;
  std::vector<std::uint64_t> key_ticks;
  for (std::uint64_t tick = 1; tick <= 35; ++tick) {
    gait.step(1.0f / 30.0f, local);
    if (tick == 25) enc.force_key();
    EncodeInfo info;
    ASSERT_TRUE(enc.encode(tick, PoseInput{local, {}, {}}, bytes, &info).ok());
    enc.commit();
    if (info.key) key_ticks.push_back(tick);
  }
  EXPECT_EQ(key_ticks, (std::vector<std::uint64_t>{1, 11, 21, 25, 35}));
}

TEST(Codec, DeltasAreSmallerThanKeysAndMuchSmallerThanMatrices) {
  Chain c;
  StreamTotals totals[3];
  for (Format f : {Format::kModel, Format::kLocal, Format::kMatrix}) {
    UnitStreamMeter meter(layout_for(c.rig, f), InterpolationOptions{});
    SyntheticGait gait(c.rig, 11);
    std::vector<Trs> local;
    std::vector<Mat34> model;
    for (std::uint64_t tick = 1; tick <= 900; ++tick) {
      gait.step(1.0f / 30.0f, local);
      model_matrices(c.rig, local, model);
      const auto skin = skinning_of(model, c.inverse_bind);
      ASSERT_TRUE(meter.add(tick, input_of(local, model, skin), model, c.bind_model, totals[int(f)]).ok());
    }
  }
  const StreamTotals& m = totals[0];
  const StreamTotals& l = totals[1];
  const StreamTotals& x = totals[2];
  RecordProperty("local_delta_bits_per_joint", std::to_string(l.delta_bits_per_joint()));
  RecordProperty("local_key_bits_per_joint", std::to_string(l.key_bits_per_joint()));
  RecordProperty("model_delta_bits_per_joint", std::to_string(m.delta_bits_per_joint()));
  std::printf("synthetic gait: LOCAL key %.1f delta %.2f p99 %.4f max %.4f | MODEL key %.1f delta %.2f p99 %.4f max %.4f | MATRIX %.0f\n",
              l.key_bits_per_joint(), l.delta_bits_per_joint(), l.error_percentile(0.99), l.error_percentile(1.0),
              m.key_bits_per_joint(), m.delta_bits_per_joint(), m.error_percentile(0.99), m.error_percentile(1.0),
              x.key_bits_per_joint());
  EXPECT_LT(l.delta_bits_per_joint(), l.key_bits_per_joint());
  EXPECT_LT(m.delta_bits_per_joint(), m.key_bits_per_joint());
  EXPECT_LT(l.key_bits_per_joint(), m.key_bits_per_joint());
  EXPECT_NEAR(x.key_bits_per_joint(), 12 * 32 + 8.0 / 24, 1e-9);
  // After interpolation: the accuracy targets.
  EXPECT_LE(l.error_percentile(0.99), 0.1);
  EXPECT_LE(l.error_percentile(1.0), 1.0);
  EXPECT_LE(m.error_percentile(0.99), 0.1);
  EXPECT_LE(m.error_percentile(1.0), kDefaultModelErrorMm + 1e-6);
  EXPECT_LT(x.error_percentile(1.0), 1e-3);
}

TEST(Codec, EncoderRejectsNonFiniteAndBadInputWithoutChangingState) {
  Chain c;
  auto layout = layout_for(c.rig, Format::kLocal);
  Encoder enc(layout);
  SyntheticGait gait(c.rig, 2);
  std::vector<Trs> local;
  std::vector<std::uint8_t> bytes;
  gait.step(0.03f, local);
  ASSERT_TRUE(enc.encode(1, PoseInput{local, {}, {}}, bytes).ok());
  enc.commit();
  const StreamState before = enc.reference();
  auto bad = local;
  bad[5].r[2] = std::numeric_limits<float>::quiet_NaN();
  Status s = enc.encode(2, PoseInput{bad, {}, {}}, bytes);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message.find("joint 5"), std::string::npos) << s.message;
  bad = local;
  bad[1].t[0] = std::numeric_limits<float>::infinity();
  EXPECT_FALSE(enc.encode(2, PoseInput{bad, {}, {}}, bytes).ok());
  bad = local;
  for (float& v : bad[3].r) v = 0;
  EXPECT_FALSE(enc.encode(2, PoseInput{bad, {}, {}}, bytes).ok());
  bad = local;
  bad[4].t[0] += 1.0f;  // the rig says joint 4's translation is not animated
  EXPECT_FALSE(enc.encode(2, PoseInput{bad, {}, {}}, bytes).ok());
  bad = local;
  bad[23].r[0] = 0.3f, bad[23].r[3] = 0.95393920f;  // ... nor joint 23's rotation
  EXPECT_FALSE(enc.encode(2, PoseInput{bad, {}, {}}, bytes).ok());
  bad = local;
  bad[1].t[1] = 1e30f;  // beyond the fixed-point range
  EXPECT_FALSE(enc.encode(2, PoseInput{bad, {}, {}}, bytes).ok());
  EXPECT_FALSE(enc.encode(2, PoseInput{std::span<const Trs>(local).first(3), {}, {}}, bytes).ok());
  EXPECT_FALSE(enc.encode(1, PoseInput{local, {}, {}}, bytes).ok());  // tick not after the reference
  enc.commit();  // nothing pending: no change
  EXPECT_EQ(enc.reference().value, before.value);
  EXPECT_EQ(enc.reference().tick, before.tick);
}

TEST(Codec, MalformedAndTruncatedFramesAreRejected) {
  Chain c;
  for (Format f : {Format::kModel, Format::kLocal, Format::kMatrix}) {
    auto layout = layout_for(c.rig, f);
    Encoder enc(layout);
    SyntheticGait gait(c.rig, 4);
    std::vector<Trs> local;
    std::vector<Mat34> model;
    std::vector<std::vector<std::uint8_t>> frames;
    for (std::uint64_t tick = 1; tick <= 40; ++tick) {
      gait.step(1.0f / 30.0f, local);
      model_matrices(c.rig, local, model);
      const auto skin = skinning_of(model, c.inverse_bind);
      std::vector<std::uint8_t> bytes;
      ASSERT_TRUE(enc.encode(tick, input_of(local, model, skin), bytes).ok());
      enc.commit();
      frames.push_back(bytes);
    }
    Decoder dec(layout);
    DecodedPose out;
    if (f != Format::kMatrix) {
      EXPECT_FALSE(dec.decode(2, frames[1], out).ok()) << "a delta before any key frame";
    }
    std::mt19937 rng(7);
    std::size_t cuts = 0, cuts_rejected = 0, longer_rejected = 0;
    for (std::uint64_t tick = 1; tick <= frames.size(); ++tick) {
      const auto& good = frames[tick - 1];
      const StreamState before = dec.reference();
      // Truncations are rejected and leave the decoder untouched. MATRIX: every one. MODEL /
      // LOCAL packets are range coded: the length check (stream-format.md §2.2) catches a cut
      // unless the decoding that follows happens to land on a valid end (about 1 in 2^10 here).
      for (std::size_t len = 0; len < good.size(); ++len) {
        Decoder probe = dec;
        const Status s = probe.decode(tick, std::span<const std::uint8_t>(good).first(len), out);
        if (f == Format::kMatrix) {
          ASSERT_FALSE(s.ok()) << format_name(f) << " tick " << tick << " len " << len;
        }
        ++cuts;
        if (!s.ok()) {
          ++cuts_rejected;
          ASSERT_EQ(probe.reference().value, before.value);
          ASSERT_EQ(probe.reference().tick, before.tick);
        }
      }
      // Random bytes and bit flips never crash; when rejected the state is unchanged.
      for (int trial = 0; trial < 30; ++trial) {
        std::vector<std::uint8_t> junk = good;
        if (trial % 2) {
          junk[rng() % junk.size()] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
        } else {
          junk.resize(1 + rng() % (2 * good.size()));
          for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
        }
        Decoder probe = dec;
        DecodedPose junk_out;
        if (!probe.decode(tick, junk, junk_out).ok()) {
          EXPECT_EQ(probe.reference().value, before.value);
        }
      }
      std::vector<std::uint8_t> longer = good;
      longer.push_back(0xFF);
      Decoder probe = dec;
      if (!probe.decode(tick, longer, out).ok()) {
        ++longer_rejected;
        EXPECT_EQ(probe.reference().value, before.value);
      }
      if (f == Format::kMatrix) {
        EXPECT_FALSE(probe.decode(tick, longer, out).ok()) << "trailing bytes";
      }
      const Status s = dec.decode(tick, good, out);
      ASSERT_TRUE(s.ok()) << s.message;
      EXPECT_FALSE(dec.decode(tick, good, out).ok()) << "same tick twice";
    }
    EXPECT_GE(static_cast<double>(cuts_rejected), 0.99 * static_cast<double>(cuts)) << format_name(f);
    EXPECT_GE(longer_rejected, frames.size() - 2) << format_name(f);
  }
}

TEST(Codec, LayoutBlobRoundTripsAndRejectsGarbage) {
  Chain c;
  for (Format f : {Format::kModel, Format::kLocal, Format::kMatrix}) {
    auto layout = layout_for(c.rig, f);
    const auto blob = serialize_layout(*layout);
    StreamLayout back;
    ASSERT_TRUE(parse_layout(blob, back).ok());
    EXPECT_EQ(back.parents, layout->parents);
    EXPECT_EQ(back.format, layout->format);
    EXPECT_EQ(serialize_layout(back), blob);
    for (std::size_t len = 0; len < blob.size(); ++len)
      EXPECT_FALSE(parse_layout(std::span<const std::uint8_t>(blob).first(len), back).ok());
    auto bad = blob;
    bad[4] = 99;  // version
    EXPECT_FALSE(parse_layout(bad, back).ok());
  }
  // LOCAL omits rotations that no clip animates; MODEL streams every rotation.
  EXPECT_EQ(layout_for(c.rig, Format::kLocal)->joints[23].streams, 0);
  EXPECT_EQ(layout_for(c.rig, Format::kLocal)->joints[1].streams, kStreamRotation | kStreamTranslation);
  EXPECT_EQ(layout_for(c.rig, Format::kModel)->joints[23].streams, kStreamRotation | kStreamTranslation);
  CodecRig rig = fox_like_rig();
  rig.parents[3] = 7;
  StreamLayout l;
  EXPECT_FALSE(make_layout(rig, Format::kLocal, {}, l).ok());
}

TEST(Codec, BitstreamCodesRoundTrip) {
  std::vector<std::uint8_t> bytes;
  BitWriter w(bytes);
  std::mt19937_64 rng(1);
  std::vector<std::uint64_t> values;
  for (int i = 0; i < 2000; ++i) values.push_back(rng() >> (rng() % 64));
  for (std::size_t i = 0; i < values.size(); ++i) {
    const std::uint64_t v = values[i] >> 1;  // < 2^63
    w.write_rice(v, static_cast<unsigned>(i % 24));
    w.write_exp_golomb(v >> 2);
    w.write(v, static_cast<unsigned>(i % 65));
  }
  BitReader r(bytes);
  for (std::size_t i = 0; i < values.size(); ++i) {
    const std::uint64_t v = values[i] >> 1;
    ASSERT_EQ(r.read_rice(static_cast<unsigned>(i % 24)), v);
    ASSERT_EQ(r.read_exp_golomb(), v >> 2);
    const unsigned bits = static_cast<unsigned>(i % 65);
    ASSERT_EQ(r.read(bits), bits == 64 ? v : v & ((std::uint64_t{1} << bits) - 1));
  }
  EXPECT_TRUE(r.at_clean_end());
  EXPECT_FALSE(r.failed());
  r.read(8);
  EXPECT_TRUE(r.failed());
  for (std::int64_t v : {std::int64_t{0}, std::int64_t{-1}, std::int64_t{1}, std::int64_t{-(1ll << 42)}})
    EXPECT_EQ(unzigzag(zigzag(v)), v);
}

}  // namespace
}  // namespace posecast::codec
