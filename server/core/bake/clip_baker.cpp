// Skeleton and clip baking. Layout: see baked_layout.h ("Clips and curves").
#include "core/bake/clip_baker.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <map>
#include <numeric>
#include <sstream>

#include "core/bake/weighted_resample.h"
#include "core/base/transform.h"
#include "core/import/binding.h"
#include "core/runtime/cpu/sampling.h"
#include "core/runtime/math/pose_math.h"

namespace posecast {

using namespace baked;

namespace {

constexpr float kMinClipDuration = 1e-6f;     // seconds
constexpr float kMaxZeroLengthSampleRate = 1e6f;  // 1 / kMinClipDuration
// Keys that K5 resampling may add to one clip (a bound on bake time and memory for hostile input;
// 16 MB of coefficients for a translation channel).
constexpr std::size_t kMaxResampledKeysPerClip = std::size_t{1} << 18;
// The K2 time index (time_group): at most this many keys per bucket where a finer index can
// reach it with up to kMaxBucketsPerKey buckets per key or kBucketsAlwaysAllowed (4 bytes each).
constexpr std::uint32_t kMaxKeysPerBucket = 4;
constexpr std::uint64_t kMaxBucketsPerKey = 8;
constexpr std::uint64_t kBucketsAlwaysAllowed = 16384;

std::uint32_t u32(std::size_t v) { return static_cast<std::uint32_t>(v); }

std::uint32_t intern(std::vector<std::string>& strings, const std::string& s) {
  for (std::size_t i = 0; i < strings.size(); ++i)
    if (strings[i] == s) return u32(i);
  strings.push_back(s);
  return u32(strings.size() - 1);
}

bool finite_n(const glm::vec4& v, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}
bool no_nan_n(const glm::vec4& v, int n) {
  for (int i = 0; i < n; ++i)
    if (std::isnan(v[i])) return false;
  return true;
}

// Bakes the clips of one rig into `b` (a scratch BakedRig); reports through diag.
class ClipBaker {
 public:
  ClipBaker(const Rig& rig, BakedRig& b, Diagnostics& diag) : rig_(rig), b_(b), diag_(diag) {}

  bool bake_all();

 private:
  struct ChannelDesc {
    const Channel* channel;  // nullptr: not animated
    int components;          // 3, 4 (rotation) or 1 (float curve)
    bool rotation;
    float default_value[4];
    std::string what;        // "joint 'Hips' rotation" for messages
  };

  // A clip's Hermite channels per time group, in baking order, until lay_out_hermite.
  struct HermiteBlock {
    std::vector<std::uint32_t> members;      // channel indices
    std::vector<std::vector<float>> values;  // per member: 16 floats per key (a, b, m0, v0)
  };

  bool bake_clip(std::uint32_t ci);
  bool validate_channel(const Clip& clip, const ChannelDesc& d);
  // Baked as CHANNEL_MODE_CONSTANT (not animated, or a single key).
  static bool is_constant(const ChannelDesc& d);
  // channel_index: where the record will be in b_.channels (lay_out_hermite sets first_coeff
  // of Hermite channels there).
  BakedChannel bake_channel(const ChannelDesc& d, std::uint32_t channel_index,
                            std::map<std::vector<std::uint32_t>, std::uint32_t>& groups);
  // Writes the pending Hermite keys of the clip's time groups (BakedTimeGroup::coeff_stride):
  // channels[i] is the record of channel first_channel + i.
  void lay_out_hermite(std::vector<BakedChannel>& channels, std::uint32_t first_channel);
  std::uint32_t time_group(const std::vector<Key>& keys, std::map<std::vector<std::uint32_t>, std::uint32_t>& groups);
  void error(const Clip& clip, const std::string& msg) {
    diag_.error(rig_.manifest_path, clip.source.empty() ? "clips/" + clip.name : clip.source, "clip '" + clip.name + "': " + msg);
  }

  const Rig& rig_;
  BakedRig& b_;
  Diagnostics& diag_;
  std::map<std::uint32_t, HermiteBlock> hermite_;  // by time group
};

bool ClipBaker::validate_channel(const Clip& clip, const ChannelDesc& d) {
  if (!d.channel) return true;
  const std::vector<Key>& keys = d.channel->keys;
  bool ok = true;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const Key& key = keys[k];
    const std::string where = d.what + " key " + std::to_string(k);
    if (!std::isfinite(key.time)) {
      error(clip, where + ": time is not finite");
      ok = false;
    } else if (k > 0 && key.time < keys[k - 1].time) {
      error(clip, where + ": time " + std::to_string(key.time) + " is before the previous key's " +
                      std::to_string(keys[k - 1].time) + " (keys must be sorted)");
      ok = false;
    }
    if (!finite_n(key.value, d.components)) {
      error(clip, where + ": value is not finite");
      ok = false;
    }
    if (d.channel->interpolation == Interpolation::kHermite) {
      // Infinite slopes are stepped segments (K3); NaN is an error.
      if (!no_nan_n(key.in_tangent, d.components) || !no_nan_n(key.out_tangent, d.components)) {
        error(clip, where + ": tangent is NaN");
        ok = false;
      }
      if (key.weighted_mode != 0) {
        if (!finite_n(key.in_weight, d.components) || !finite_n(key.out_weight, d.components)) {
          error(clip, where + ": weight is not finite");
          ok = false;
          continue;
        }
        // K5 weights outside [0, 1] make x(u) non-monotone: the segment has no single value at
        // some times (resample_weighted handles [0, 1]).
        const auto in_range = [](float w) { return w >= 0.0f && w <= 1.0f; };
        for (int c = 0; c < d.components; ++c) {
          const bool in_active = (key.weighted_mode & 1u) && k > 0;
          const bool out_active = (key.weighted_mode & 2u) && k + 1 < keys.size();
          const char* side = in_active && !in_range(key.in_weight[c])     ? "in"
                             : out_active && !in_range(key.out_weight[c]) ? "out"
                                                                          : nullptr;
          if (side) {
            std::ostringstream w;
            w << (side[0] == 'i' ? key.in_weight[c] : key.out_weight[c]);
            error(clip, where + ": " + side + " weight " + w.str() + " is outside [0, 1] (K5)");
            ok = false;
            break;
          }
        }
      }
    }
  }
  if (d.rotation && d.channel->interpolation != Interpolation::kLinear) {
    // Component-wise evaluation needs non-degenerate keys to normalize (K7).
    for (std::size_t k = 0; k < keys.size(); ++k) {
      const glm::vec4& q = keys[k].value;
      if (finite_n(q, 4) && is_zero_quaternion(q)) {
        error(clip, d.what + " key " + std::to_string(k) + ": zero quaternion");
        ok = false;
      }
    }
  }
  return ok;
}

std::uint32_t ClipBaker::time_group(const std::vector<Key>& keys, std::map<std::vector<std::uint32_t>, std::uint32_t>& groups) {
  std::vector<std::uint32_t> bits(keys.size());
  for (std::size_t k = 0; k < keys.size(); ++k) std::memcpy(&bits[k], &keys[k].time, 4);
  auto it = groups.find(bits);
  if (it != groups.end()) return it->second;

  BakedTimeGroup g{};
  const std::uint32_t n = u32(keys.size());
  g.first_time = u32(b_.key_times.size());
  g.key_count = n;
  g.t0 = keys.front().time;
  const float span = keys.back().time - g.t0;
  g.coeff_stride = 1;  // lay_out_hermite sets it for groups with Hermite channels
  g.first_bucket = u32(b_.buckets.size());
  for (std::uint32_t k = 0; k < n; ++k) {
    b_.key_times.push_back(keys[k].time);
    const float dt = k + 1 < n ? keys[k + 1].time - keys[k].time : 0.0f;
    b_.key_inv_dt.push_back(dt > 0.0f ? 1.0f / dt : 0.0f);
  }
  // One bucket per key while the keys are about even; where they crowd (K5 resampling, a clip
  // that holds still and then moves fast) twice, four times ... as many, the fewest that keep
  // every bucket to kMaxKeysPerBucket distinct key times (the lookup's forward walk is about that
  // long at most), up to kMaxBucketsPerKey per key or kBucketsAlwaysAllowed.
  std::vector<std::uint32_t> key_bucket(n);
  const std::uint64_t most_buckets = std::max<std::uint64_t>(std::uint64_t{n} * kMaxBucketsPerKey, kBucketsAlwaysAllowed);
  for (std::uint64_t count = n;; count *= 2) {
    g.bucket_count = span > 0.0f ? static_cast<std::uint32_t>(count) : 1u;
    g.bucket_scale = span > 0.0f ? static_cast<float>(g.bucket_count) / span : 0.0f;
    std::uint32_t crowd = 0, run = 0;
    for (std::uint32_t k = 0; k < n; ++k) {
      key_bucket[k] = pmath::bucket_index(keys[k].time, g.t0, g.bucket_scale, g.bucket_count);
      // Keys at one time (a jump, K2) share a bucket at any size: only distinct times count.
      const bool same_bucket = k > 0 && key_bucket[k] == key_bucket[k - 1];
      run = same_bucket ? run + (keys[k].time != keys[k - 1].time ? 1u : 0u) : 1u;
      crowd = std::max(crowd, run);
    }
    if (crowd <= kMaxKeysPerBucket || 2 * count > most_buckets || span <= 0.0f) break;
  }
  // buckets[b] = the last key whose own bucket is < b (0 if none): since bucket_index is
  // monotonic in t, that key's time is <= every t of bucket b, so the forward walk ends right.
  std::uint32_t k = 0;
  for (std::uint32_t bk = 0; bk < g.bucket_count; ++bk) {
    while (k + 1 < n && key_bucket[k + 1] < bk) ++k;
    b_.buckets.push_back(k);
  }
  const std::uint32_t index = u32(b_.time_groups.size());
  b_.time_groups.push_back(g);
  groups.emplace(std::move(bits), index);
  return index;
}

bool ClipBaker::is_constant(const ChannelDesc& d) { return !d.channel || d.channel->keys.size() <= 1; }

BakedChannel ClipBaker::bake_channel(const ChannelDesc& d, std::uint32_t channel_index,
                                     std::map<std::vector<std::uint32_t>, std::uint32_t>& groups) {
  BakedChannel ch{};
  ch.flags = d.rotation ? CHANNEL_FLAG_ROTATION : 0u;
  ch.time_group = PC_NONE;
  ch.first_coeff = u32(b_.coeffs.size());
  auto push_value = [&](const glm::vec4& v) {
    float q[4] = {0, 0, 0, 0};
    for (int c = 0; c < d.components; ++c) q[c] = v[c];
    if (d.rotation) pmath::quat_normalize(q);
    b_.coeffs.insert(b_.coeffs.end(), q, q + 4);
  };
  if (!d.channel || d.channel->keys.empty()) {
    ch.mode = CHANNEL_MODE_CONSTANT;
    b_.coeffs.insert(b_.coeffs.end(), d.default_value, d.default_value + 4);
    return ch;
  }
  ch.flags |= CHANNEL_FLAG_ANIMATED;
  const std::vector<Key>& keys = d.channel->keys;
  if (keys.size() == 1) {
    ch.mode = CHANNEL_MODE_CONSTANT;
    push_value(keys[0].value);
    return ch;
  }
  ch.time_group = time_group(keys, groups);
  if (d.rotation && d.channel->interpolation == Interpolation::kLinear) {
    ch.mode = CHANNEL_MODE_SLERP;
    for (const Key& k : keys) push_value(k.value);
    return ch;
  }
  ch.mode = CHANNEL_MODE_HERMITE;
  const Interpolation interp = d.channel->interpolation;
  HermiteBlock& block = hermite_[ch.time_group];
  block.members.push_back(channel_index);
  std::vector<float>& out = block.values.emplace_back();
  out.reserve(keys.size() * 16);
  for (std::size_t k = 0; k < keys.size(); ++k) {
    float a[4] = {0, 0, 0, 0}, bb[4] = {0, 0, 0, 0}, m0[4] = {0, 0, 0, 0}, v0[4] = {0, 0, 0, 0};
    for (int c = 0; c < d.components; ++c) v0[c] = keys[k].value[c];
    if (k + 1 < keys.size()) {
      const Key& k0 = keys[k];
      const Key& k1 = keys[k + 1];
      const float delta = k1.time - k0.time;
      for (int c = 0; c < d.components; ++c) {
        const float p0 = k0.value[c], p1 = k1.value[c];
        if (delta <= 0.0f || interp == Interpolation::kStep) continue;  // jump or step: v0
        if (interp == Interpolation::kLinear) {
          m0[c] = p1 - p0;
          continue;
        }
        const float out_slope = k0.out_tangent[c], in_slope = k1.in_tangent[c];
        if (std::isinf(out_slope) || std::isinf(in_slope)) continue;  // K3
        const float mm0 = out_slope * delta;
        const float mm1 = in_slope * delta;
        a[c] = 2.0f * p0 + mm0 - 2.0f * p1 + mm1;           // K4, in this exact order
        bb[c] = -3.0f * p0 - 2.0f * mm0 + 3.0f * p1 - mm1;
        m0[c] = mm0;
      }
    }
    out.insert(out.end(), a, a + 4);
    out.insert(out.end(), bb, bb + 4);
    out.insert(out.end(), m0, m0 + 4);
    out.insert(out.end(), v0, v0 + 4);
  }
  return ch;
}

void ClipBaker::lay_out_hermite(std::vector<BakedChannel>& channels, std::uint32_t first_channel) {
  for (auto& [group, block] : hermite_) {
    BakedTimeGroup& g = b_.time_groups[group];
    const std::uint32_t stride = u32(block.members.size());
    const std::size_t base = b_.coeffs.size();
    g.coeff_stride = stride;
    b_.coeffs.resize(base + std::size_t{g.key_count} * 16u * stride);
    for (std::uint32_t i = 0; i < stride; ++i) {
      channels[block.members[i] - first_channel].first_coeff = u32(base + 4u * i);
      const std::vector<float>& v = block.values[i];
      for (std::uint32_t k = 0; k < g.key_count; ++k)
        for (std::uint32_t plane = 0; plane < 4; ++plane)
          std::copy_n(v.data() + 16u * k + 4u * plane, 4,
                      b_.coeffs.data() + base + (std::size_t{4u * k + plane} * stride + i) * 4u);
    }
  }
  hermite_.clear();
}

bool ClipBaker::bake_clip(std::uint32_t ci) {
  const Clip& clip = rig_.clips[ci];
  const Skeleton& sk = rig_.skeleton;
  bool ok = true;
  if (!std::isfinite(clip.start_time) || !std::isfinite(clip.duration) || clip.duration < 0.0f) {
    error(clip, "start_time and duration must be finite, duration >= 0");
    ok = false;
  }
  // Phases divide by the length (S3): below a microsecond 1/length overflows to infinity (a
  // duration of 1e-45 gave NaN poses), so a clip is 0 or at least kMinClipDuration long, and a
  // zero-length clip's 1/sample_rate (S2) is too.
  if (clip.duration > 0.0f && clip.duration < kMinClipDuration) {
    std::ostringstream duration;
    duration << clip.duration;
    error(clip, "duration " + duration.str() + " s is below 1e-6 s (0 makes a zero-length clip, S2)");
    ok = false;
  }
  if (clip.duration == 0.0f &&
      !(std::isfinite(clip.sample_rate) && clip.sample_rate > 0.0f && clip.sample_rate <= kMaxZeroLengthSampleRate)) {
    error(clip, "zero-length clip needs a sample_rate in (0, 1e6] (S2)");
    ok = false;
  }
  if (!std::isfinite(clip.cycle_offset) || !std::isfinite(clip.additive_reference_time)) {
    error(clip, "cycle_offset and additive_reference_time must be finite");
    ok = false;
  }
  for (std::size_t i = 0; i < clip.events.size(); ++i) {
    const AnimationEvent& e = clip.events[i];
    const bool payload_ok = !e.float_value || std::isfinite(*e.float_value);
    if (!std::isfinite(e.time) || !payload_ok) {
      error(clip, "event " + std::to_string(i) + " ('" + e.name + "'): time or float payload is not finite");
      ok = false;
    } else if (ok && (e.time < clip.start_time - 1e-4f || e.time > clip.start_time + clip.duration + 1e-4f)) {
      diag_.warning(rig_.manifest_path, clip.source, "clip '" + clip.name + "': event " + std::to_string(i) + " ('" +
                                                         e.name + "') lies outside the clip's time range");
    }
  }

  const ClipBinding binding = bind_clip(clip, sk, rig_.name_map);
  for (const std::string& name : binding.unmatched)
    diag_.warning(rig_.manifest_path, clip.source,
                  "clip '" + clip.name + "': track '" + name + "' matches no joint of skeleton '" + sk.name +
                      "' (or duplicates another track); it is not played");

  const std::uint32_t n = u32(sk.joint_count());
  std::vector<ChannelDesc> descs;
  descs.reserve(n * 3 + b_.float_curve_names.size());
  for (std::uint32_t j = 0; j < n; ++j) {
    const int ti = binding.joint_track[j];
    const JointTrack* tr = ti >= 0 ? &clip.tracks[static_cast<std::size_t>(ti)] : nullptr;
    const BakedJoint& bj = b_.joints[j];
    const std::string jn = "joint '" + sk.joint_names[j] + "'";
    ChannelDesc t{tr && !tr->translation.empty() ? &tr->translation : nullptr, 3, false,
                  {bj.bind_t[0], bj.bind_t[1], bj.bind_t[2], 0.0f}, jn + " translation"};
    ChannelDesc r{tr && !tr->rotation.empty() ? &tr->rotation : nullptr, 4, true,
                  {bj.bind_r[0], bj.bind_r[1], bj.bind_r[2], bj.bind_r[3]}, jn + " rotation"};
    ChannelDesc s{tr && !tr->scale.empty() ? &tr->scale : nullptr, 3, false,
                  {bj.bind_s[0], bj.bind_s[1], bj.bind_s[2], 0.0f}, jn + " scale"};
    descs.push_back(std::move(t));
    descs.push_back(std::move(r));
    descs.push_back(std::move(s));
  }
  std::vector<const Channel*> curves(b_.float_curve_names.size(), nullptr);
  for (const FloatCurve& fc : clip.float_curves) {
    const std::size_t slot = u32(std::find(b_.float_curve_names.begin(), b_.float_curve_names.end(), fc.name) -
                                 b_.float_curve_names.begin());
    if (curves[slot]) {
      error(clip, "float curve '" + fc.name + "' appears twice");
      ok = false;
    }
    curves[slot] = fc.curve.empty() ? nullptr : &fc.curve;
  }
  for (std::size_t i = 0; i < curves.size(); ++i)
    descs.push_back(ChannelDesc{curves[i], 1, false, {0, 0, 0, 0}, "float curve '" + b_.float_curve_names[i] + "'"});

  for (const ChannelDesc& d : descs) ok = validate_channel(clip, d) && ok;
  if (!ok) return false;

  // K5 segments become K4 pieces here (weighted_resample.h); the descs point at the copies.
  std::deque<Channel> resampled;
  std::size_t resampled_keys = 0;
  for (ChannelDesc& d : descs) {
    if (!d.channel || !has_weighted_segments(*d.channel, d.components)) continue;
    WeightedResampleOptions options;
    options.max_added_keys = kMaxResampledKeysPerClip - resampled_keys;
    WeightedResampleResult r = resample_weighted(*d.channel, d.components, options);
    if (r.over_budget) {
      error(clip, d.what + ": resampling the K5 weighted segments needs more than " +
                      std::to_string(kMaxResampledKeysPerClip) + " keys in this clip");
      return false;
    }
    if (!r.unmet_segments.empty()) {  // one warning per channel
      const std::size_t k = r.unmet_segments.front();
      std::ostringstream e;
      e << "clip '" << clip.name << "': " << d.what << " key " << k << ": the K5 weighted segment to key " << k + 1;
      if (r.unmet_segments.size() > 1) e << " (and " << r.unmet_segments.size() - 1 << " more in this channel)";
      e << " is resampled to within " << r.max_error << " of its curve (relative), not " << options.tolerance
        << " (a vertical tangent: weights near 1 at both ends?)";
      diag_.warning(rig_.manifest_path, clip.source, e.str());
    }
    for (std::size_t k = 0; k < r.channel.keys.size(); ++k)
      if (!finite_n(r.channel.keys[k].value, d.components)) {
        error(clip, d.what + ": a K5 weighted segment's curve leaves the float range (slopes too large)");
        return false;
      }
    resampled_keys += r.added_keys;
    d.channel = &resampled.emplace_back(std::move(r.channel));
  }

  BakedClip bc{};
  bc.first_time_group = u32(b_.time_groups.size());
  std::map<std::vector<std::uint32_t>, std::uint32_t> groups;
  bc.first_channel = u32(b_.channels.size());
  // Where the coefficients lie (channel records keep their order, joint * 3 + property, then
  // the float curves): constant values first, then slerp keys, then each time group's Hermite
  // keys interleaved (BakedTimeGroup::coeff_stride), everything in property-major joint order
  // (all translations, then rotations, then scales). The GPU evaluates one joint per invocation,
  // so neighbouring joints' values are then neighbouring 16-byte words: one contiguous run per
  // warp-wide load instead of one cache line per joint.
  const std::uint32_t channel_count = u32(descs.size());
  std::vector<BakedChannel> baked(channel_count);
  auto desc_index = [&](std::uint32_t order) {  // property-major joints, then float curves
    if (order >= n * 3) return order;
    return (order % n) * 3 + order / n;
  };
  for (const bool constants : {true, false})
    for (std::uint32_t o = 0; o < channel_count; ++o) {
      const std::uint32_t i = desc_index(o);
      if (is_constant(descs[i]) == constants) baked[i] = bake_channel(descs[i], bc.first_channel + i, groups);
    }
  lay_out_hermite(baked, bc.first_channel);
  b_.channels.insert(b_.channels.end(), baked.begin(), baked.end());
  bc.first_float_curve = bc.first_channel + n * 3;
  bc.float_curve_count = u32(curves.size());
  bc.time_group_count = u32(b_.time_groups.size()) - bc.first_time_group;

  std::vector<std::size_t> order(clip.events.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return clip.events[x].time < clip.events[y].time; });
  bc.first_event = u32(b_.events.size());
  bc.event_count = u32(order.size());
  for (std::size_t i : order) {
    const AnimationEvent& e = clip.events[i];
    BakedEvent be{};
    be.time = e.time;
    be.name_id = intern(b_.strings, e.name);
    be.string_id = PC_NONE;
    if (e.int_value) {
      be.int_value = *e.int_value;
      be.flags |= EVENT_HAS_INT;
    }
    if (e.float_value) {
      be.float_value = *e.float_value;
      be.flags |= EVENT_HAS_FLOAT;
    }
    if (e.string_value) {
      be.string_id = intern(b_.strings, *e.string_value);
      be.flags |= EVENT_HAS_STRING;
    }
    b_.events.push_back(be);
  }
  bc.start_time = clip.start_time;
  bc.duration = clip.duration > 0.0f ? clip.duration : 1.0f / clip.sample_rate;  // S2
  bc.inv_duration = 1.0f / bc.duration;
  bc.cycle_offset = clip.cycle_offset;
  bc.flags = clip.loop ? CLIP_FLAG_LOOP : 0u;
  bc.name_id = intern(b_.strings, clip.name);
  bc.reference_clip = ci;
  bc.reference_time = clip.start_time;
  bc.reference_pose = PC_NONE;  // filled once every clip is baked
  if (clip.additive_reference_clip) {
    const int ref = rig_.find_clip(*clip.additive_reference_clip);
    if (ref < 0) {
      error(clip, "additive reference clip '" + *clip.additive_reference_clip + "' is not in the rig");
      return false;
    }
    bc.reference_clip = u32(static_cast<std::size_t>(ref));
    bc.reference_time = clip.additive_reference_time;
  }
  b_.clips.push_back(bc);
  return true;
}

bool ClipBaker::bake_all() {
  bool ok = true;
  for (std::size_t i = 0; i < rig_.clips.size(); ++i)
    for (std::size_t k = 0; k < i; ++k)
      if (rig_.clips[i].name == rig_.clips[k].name) {
        error(rig_.clips[i], "duplicate clip name");
        ok = false;
      }
  for (const Clip& c : rig_.clips)
    for (const FloatCurve& fc : c.float_curves)
      if (std::find(b_.float_curve_names.begin(), b_.float_curve_names.end(), fc.name) == b_.float_curve_names.end())
        b_.float_curve_names.push_back(fc.name);
  for (std::uint32_t ci = 0; ci < rig_.clips.size(); ++ci) ok = bake_clip(ci) && ok;
  if (!ok) return false;
  // L5 reference poses, sampled from the baked clips themselves (same evaluation as the runtime).
  const std::uint32_t n = b_.joint_count();
  for (BakedClip& c : b_.clips) {
    c.reference_pose = u32(b_.reference_poses.size());
    b_.reference_poses.resize(b_.reference_poses.size() + n);
    cpu::sample_clip(b_, c.reference_clip, c.reference_time, std::span(b_.reference_poses).subspan(c.reference_pose, n));
  }
  return true;
}

bool bake_skeleton(const Rig& rig, BakedRig& b, Diagnostics& diag) {
  const Skeleton& sk = rig.skeleton;
  const std::string& file = rig.manifest_path;
  const std::size_t n = sk.joint_count();
  if (n == 0) {
    diag.error(file, "skeleton", "skeleton '" + sk.name + "' has no joints");
    return false;
  }
  if (sk.parents.size() != n || sk.bind_pose.size() != n || (!sk.inverse_bind.empty() && sk.inverse_bind.size() != n)) {
    diag.error(file, "skeleton", "skeleton '" + sk.name + "': joint_names, parents, bind_pose and inverse_bind sizes differ");
    return false;
  }
  bool ok = true;
  for (std::size_t j = 0; j < n; ++j) {
    const std::string where = "skeleton/joints[" + std::to_string(j) + "]";
    const std::string jn = "joint '" + sk.joint_names[j] + "'";
    for (std::size_t k = 0; k < j; ++k)
      if (sk.joint_names[k] == sk.joint_names[j]) {
        diag.error(file, where, jn + ": duplicate joint name");
        ok = false;
      }
    const int p = sk.parents[j];
    if (p >= static_cast<int>(j) || p < -1) {
      diag.error(file, where, jn + ": parent " + std::to_string(p) + " must be -1 or a lower joint index");
      ok = false;
    }
    const Transform& t = sk.bind_pose[j];
    const glm::vec4 tr(t.translation, 0.0f), sc(t.scale, 0.0f), q(t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w);
    if (!finite_n(tr, 3) || !finite_n(sc, 3) || !finite_n(q, 4)) {
      diag.error(file, where, jn + ": bind pose is not finite");
      ok = false;
    } else if (is_zero_quaternion(q)) {
      diag.error(file, where, jn + ": bind rotation is a zero quaternion");
      ok = false;
    }
    if (!sk.inverse_bind.empty()) {
      const glm::mat4& m = sk.inverse_bind[j];
      bool fin = true;
      for (int c = 0; c < 4; ++c) fin = fin && finite_n(m[c], 4);
      if (!fin) {
        diag.error(file, where, jn + ": inverse bind matrix is not finite");
        ok = false;
      } else if (std::fabs(m[0][3]) > 1e-5f || std::fabs(m[1][3]) > 1e-5f || std::fabs(m[2][3]) > 1e-5f ||
                 std::fabs(m[3][3] - 1.0f) > 1e-5f) {
        diag.error(file, where, jn + ": inverse bind matrix is not affine (last row must be 0,0,0,1)");
        ok = false;
      }
    }
  }
  if (!ok) return false;
  for (std::size_t j = 0; j < n; ++j) {
    BakedJoint bj{};
    const int p = sk.parents[j];
    bj.parent = p < 0 ? PC_NONE : u32(static_cast<std::size_t>(p));
    bj.depth = p < 0 ? 0u : b.joints[static_cast<std::size_t>(p)].depth + 1u;
    const Transform& t = sk.bind_pose[j];
    for (int c = 0; c < 3; ++c) {
      bj.bind_t[c] = t.translation[c];
      bj.bind_s[c] = t.scale[c];
    }
    float q[4] = {t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w};
    pmath::quat_normalize(q);
    for (int c = 0; c < 4; ++c) bj.bind_r[c] = q[c];
    b.joints.push_back(bj);
    Mat3x4 ib{};
    const glm::mat4 m = sk.inverse_bind.empty() ? glm::mat4(1.0f) : sk.inverse_bind[j];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) ib.m[r * 4 + c] = m[c][r];
    b.inverse_bind.push_back(ib);
  }
  b.joint_names = sk.joint_names;
  return true;
}

}  // namespace

bool bake_skeleton_and_clips(const Rig& rig, BakedRig& out, Diagnostics& diag) {
  BakedRig b;
  b.strings = out.strings;
  Diagnostics local;
  if (!bake_skeleton(rig, b, local) || !ClipBaker(rig, b, local).bake_all()) {
    diag.append(local);
    return false;
  }
  diag.append(local);
  out.joints = std::move(b.joints);
  out.inverse_bind = std::move(b.inverse_bind);
  out.joint_names = std::move(b.joint_names);
  out.clips = std::move(b.clips);
  out.channels = std::move(b.channels);
  out.time_groups = std::move(b.time_groups);
  out.key_times = std::move(b.key_times);
  out.key_inv_dt = std::move(b.key_inv_dt);
  out.buckets = std::move(b.buckets);
  out.coeffs = std::move(b.coeffs);
  out.events = std::move(b.events);
  out.reference_poses = std::move(b.reference_poses);
  out.float_curve_names = std::move(b.float_curve_names);
  out.strings = std::move(b.strings);
  return true;
}

}  // namespace posecast
