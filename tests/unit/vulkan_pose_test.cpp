// GPU pose stage (sample_blend -> hierarchy -> skinning) on a synthetic baked rig with every
// channel mode (constant, Hermite with jumps, slerp), times before/after the keys, 1-4
// contributors per unit with weight sums below and equal to 1. The oracle is an independent
// double-precision host evaluation (Hermite basis form, binary-searched keys, acos/sin slerp,
// glm matrices), so the test checks the shaders against the format's meaning, not a copy of them.
// Parity with the CPU pose stage (branch `pose`) is tested separately once that stage exists.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

#include "core/bake/baked_rig.h"
#include "test_paths.h"
#include "vulkan/gpu_pose_evaluator.h"
#include "vulkan_test_support.h"

namespace posecast {
namespace {

using namespace posecast::baked;
using test::VulkanTest;

// Raw keys kept beside the baked rig, for the reference evaluation.
struct RawCurve {
  std::uint32_t mode = CHANNEL_MODE_CONSTANT;
  std::uint32_t group = 0;
  bool rotation = false;
  std::vector<glm::dvec4> values;           // per key (constant: one)
  std::vector<glm::dvec4> in_slope, out_slope;  // per key (Hermite)
};

struct Synthetic {
  std::shared_ptr<BakedRig> rig;
  std::vector<std::vector<float>> group_times;  // per time group
  std::vector<RawCurve> curves;                 // per channel
};

glm::dvec4 random_quat(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  glm::dvec4 q(n(rng), n(rng), n(rng), n(rng));
  return q / std::sqrt(glm::dot(q, q));
}

Mat3x4 to_rows(const glm::dmat4& m) {
  Mat3x4 o;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) o.m[r * 4 + c] = static_cast<float>(m[c][r]);
  return o;
}

glm::dmat4 from_rows(const Mat3x4& m) {
  glm::dmat4 o(1.0);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) o[c][r] = m.m[r * 4 + c];
  return o;
}

glm::dmat4 trs(const glm::dvec3& t, const glm::dvec4& r, const glm::dvec3& s) {
  const glm::dquat q(r.w, r.x, r.y, r.z);
  return glm::translate(glm::dmat4(1.0), t) * glm::mat4_cast(q) * glm::scale(glm::dmat4(1.0), s);
}

std::uint32_t bucket_of(float t, float t0, float scale, std::uint32_t count) {
  float x = (t - t0) * scale;
  x = x > 0.0f ? x : 0.0f;
  x = x < static_cast<float>(count - 1) ? x : static_cast<float>(count - 1);
  return static_cast<std::uint32_t>(x);
}

Synthetic make_synthetic(std::uint32_t joint_count, std::uint32_t clip_count, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Synthetic syn;
  syn.rig = std::make_shared<BakedRig>();
  BakedRig& rig = *syn.rig;
  rig.name = "synthetic";
  for (std::uint32_t j = 0; j < joint_count; ++j) {
    BakedJoint bj{};
    bj.parent = j == 0 ? PC_NONE : static_cast<std::uint32_t>(rng() % j);
    bj.depth = j == 0 ? 0 : rig.joints[bj.parent].depth + 1;
    const glm::dvec4 q = random_quat(rng);
    for (int i = 0; i < 3; ++i) bj.bind_t[i] = static_cast<float>(0.5 * u(rng));
    for (int i = 0; i < 4; ++i) bj.bind_r[i] = static_cast<float>(q[i]);
    for (int i = 0; i < 3; ++i) bj.bind_s[i] = static_cast<float>(1.0 + 0.2 * u(rng));
    rig.joints.push_back(bj);
    rig.joint_names.push_back("j" + std::to_string(j));
    const glm::dmat4 ib = trs({u(rng), u(rng), u(rng)}, random_quat(rng), glm::dvec3(1.0 + 0.2 * u(rng)));
    rig.inverse_bind.push_back(to_rows(ib));
  }

  // Time groups: a plain one, one with a jump (two keys at the same time), a single-key one.
  syn.group_times = {{0.0f, 0.3f, 0.55f, 1.1f, 1.6f, 2.0f},
                     {0.1f, 0.4f, 0.9f, 0.9f, 1.3f, 1.45f, 1.9f},
                     {0.5f}};
  for (const auto& times : syn.group_times) {
    BakedTimeGroup g{};
    g.first_time = static_cast<std::uint32_t>(rig.key_times.size());
    g.key_count = static_cast<std::uint32_t>(times.size());
    g.first_bucket = static_cast<std::uint32_t>(rig.buckets.size());
    g.bucket_count = 4 * g.key_count;
    g.t0 = times.front();
    const float span = times.back() - times.front();
    g.bucket_scale = span > 0.0f ? static_cast<float>(g.bucket_count) / span : 0.0f;
    g.coeff_stride = 1;  // each channel's keys contiguous (the baker interleaves a group's)
    for (std::size_t k = 0; k < times.size(); ++k) {
      rig.key_times.push_back(times[k]);
      const bool step = k + 1 < times.size() && times[k + 1] > times[k];
      rig.key_inv_dt.push_back(step ? 1.0f / (times[k + 1] - times[k]) : 0.0f);
    }
    // Bucket b starts at the last key whose bucket is < b: that key's time is <= any t in b.
    for (std::uint32_t b = 0; b < g.bucket_count; ++b) {
      std::uint32_t k0 = 0;
      for (std::uint32_t k = 0; k < g.key_count; ++k) {
        if (bucket_of(times[k], g.t0, g.bucket_scale, g.bucket_count) < b) k0 = k;
      }
      rig.buckets.push_back(k0);
    }
    rig.time_groups.push_back(g);
  }

  for (std::uint32_t c = 0; c < clip_count; ++c) {
    BakedClip clip{};
    clip.first_channel = static_cast<std::uint32_t>(rig.channels.size());
    clip.duration = 2.0f;
    clip.inv_duration = 0.5f;
    clip.flags = CLIP_FLAG_LOOP;
    clip.reference_pose = PC_NONE;
    clip.first_time_group = 0;  // every clip may use every group
    clip.time_group_count = static_cast<std::uint32_t>(rig.time_groups.size());
    for (std::uint32_t j = 0; j < joint_count; ++j) {
      for (std::uint32_t slot = 0; slot < CHANNELS_PER_JOINT; ++slot) {
        RawCurve raw;
        raw.rotation = slot == CHANNEL_SLOT_ROTATION;
        const std::uint32_t pick = static_cast<std::uint32_t>(rng() % 5);
        raw.mode = pick == 0 ? CHANNEL_MODE_CONSTANT
                             : (raw.rotation && pick >= 3 ? CHANNEL_MODE_SLERP : CHANNEL_MODE_HERMITE);
        raw.group = static_cast<std::uint32_t>(rng() % syn.group_times.size());
        const std::size_t keys = raw.mode == CHANNEL_MODE_CONSTANT ? 1 : syn.group_times[raw.group].size();
        glm::dvec4 base = raw.rotation ? random_quat(rng) : glm::dvec4(u(rng), u(rng), u(rng), 0.0);
        if (slot == CHANNEL_SLOT_SCALE) base = glm::dvec4(1.0 + 0.2 * u(rng), 1.0 + 0.2 * u(rng), 1.0 + 0.2 * u(rng), 0.0);
        for (std::size_t k = 0; k < keys; ++k) {
          glm::dvec4 v = base;
          if (k > 0) {
            const double amp = raw.rotation ? 0.4 : 0.3;
            v = raw.values.back() + amp * glm::dvec4(u(rng), u(rng), u(rng), raw.rotation ? u(rng) : 0.0);
            if (raw.rotation) {
              v /= std::sqrt(glm::dot(v, v));
              if (rng() % 4 == 0) v = -v;  // sign flips between keys: slerp takes the short arc
            }
          }
          raw.values.push_back(v);
          raw.in_slope.push_back(glm::dvec4(u(rng), u(rng), u(rng), raw.rotation ? u(rng) : 0.0));
          raw.out_slope.push_back(glm::dvec4(u(rng), u(rng), u(rng), raw.rotation ? u(rng) : 0.0));
        }
        if (raw.mode == CHANNEL_MODE_HERMITE && raw.rotation) {
          // Component-wise Hermite quaternions need hemisphere-continuous keys (K7).
          for (std::size_t k = 1; k < keys; ++k) {
            if (glm::dot(raw.values[k], raw.values[k - 1]) < 0.0) raw.values[k] = -raw.values[k];
          }
        }
        if (raw.mode == CHANNEL_MODE_CONSTANT && raw.rotation) raw.values[0] /= std::sqrt(glm::dot(raw.values[0], raw.values[0]));

        BakedChannel ch{};
        ch.mode = raw.mode;
        ch.time_group = raw.mode == CHANNEL_MODE_CONSTANT ? PC_NONE : raw.group;
        ch.first_coeff = static_cast<std::uint32_t>(rig.coeffs.size());
        // Every property written (the reference has no L6 pass-through; vulkan_parity_test
        // covers it against the CPU stage).
        ch.flags = CHANNEL_FLAG_ANIMATED | (raw.rotation ? CHANNEL_FLAG_ROTATION : 0u);
        auto push4 = [&](const glm::dvec4& v) {
          for (int i = 0; i < 4; ++i) rig.coeffs.push_back(static_cast<float>(v[i]));
        };
        if (raw.mode == CHANNEL_MODE_CONSTANT || raw.mode == CHANNEL_MODE_SLERP) {
          for (const auto& v : raw.values) push4(v);
        } else {
          const auto& times = syn.group_times[raw.group];
          for (std::size_t k = 0; k < keys; ++k) {
            const bool segment = k + 1 < keys && times[k + 1] > times[k];
            if (!segment) {  // last key or jump: constant segment
              push4(glm::dvec4(0.0));
              push4(glm::dvec4(0.0));
              push4(glm::dvec4(0.0));
              push4(raw.values[k]);
              continue;
            }
            const double dt = static_cast<double>(times[k + 1]) - static_cast<double>(times[k]);
            const glm::dvec4 v0 = raw.values[k], v1 = raw.values[k + 1];
            const glm::dvec4 m0 = raw.out_slope[k] * dt, m1 = raw.in_slope[k + 1] * dt;
            push4(2.0 * v0 + m0 - 2.0 * v1 + m1);         // a
            push4(-3.0 * v0 - 2.0 * m0 + 3.0 * v1 - m1);  // b
            push4(m0);
            push4(v0);
          }
        }
        rig.channels.push_back(ch);
        syn.curves.push_back(std::move(raw));
      }
    }
    rig.clips.push_back(clip);
  }
  BakedLayer layer{};
  layer.root_machine = PC_NONE;
  layer.default_weight = 1.0f;
  layer.blending = LAYER_OVERRIDE;
  layer.mask = PC_NONE;
  layer.synced_layer = PC_NONE;
  layer.max_contributors = 4;
  rig.layers.push_back(layer);
  rig.contributors_per_unit = 4;
  return syn;
}

// Reference: value of one channel at t (double precision, Hermite basis form, binary search).
glm::dvec4 reference_channel(const Synthetic& syn, std::uint32_t ci, float t) {
  const RawCurve& raw = syn.curves[ci];
  glm::dvec4 y;
  if (raw.mode == CHANNEL_MODE_CONSTANT) {
    y = raw.values[0];
  } else {
    const auto& times = syn.group_times[raw.group];
    // K2: last key with time <= t (0 before the first).
    const auto it = std::upper_bound(times.begin(), times.end(), t);
    const std::size_t k = it == times.begin() ? 0 : static_cast<std::size_t>(it - times.begin()) - 1;
    if (k + 1 >= times.size()) {
      y = raw.values[k];
    } else {
      const double dt = static_cast<double>(times[k + 1]) - static_cast<double>(times[k]);
      const double s = std::clamp((static_cast<double>(t) - times[k]) / dt, 0.0, 1.0);
      const glm::dvec4 v0 = raw.values[k];
      glm::dvec4 v1 = raw.values[k + 1];
      if (raw.mode == CHANNEL_MODE_HERMITE) {
        const glm::dvec4 m0 = raw.out_slope[k] * dt, m1 = raw.in_slope[k + 1] * dt;
        const double s2 = s * s, s3 = s2 * s;
        y = (2 * s3 - 3 * s2 + 1) * v0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * v1 + (s3 - s2) * m1;
      } else {
        double d = glm::dot(v0, v1);
        if (d < 0.0) {
          v1 = -v1;
          d = -d;
        }
        d = std::min(d, 1.0);
        const double theta = std::acos(d);
        if (theta < 1e-9) {
          y = v0;
        } else {
          y = (std::sin((1.0 - s) * theta) * v0 + std::sin(s * theta) * v1) / std::sin(theta);
        }
      }
    }
  }
  if (raw.rotation) y /= std::sqrt(glm::dot(y, y));
  return y;
}

struct ReferencePose {
  std::vector<PoseTransform> local;
  std::vector<glm::dmat4> model, skin;
};

ReferencePose reference_pose(const Synthetic& syn, std::span<const Contributor> contribs) {
  const BakedRig& rig = *syn.rig;
  const std::uint32_t n = rig.joint_count();
  ReferencePose out;
  out.local.resize(n);
  out.model.resize(n);
  out.skin.resize(n);
  for (std::uint32_t j = 0; j < n; ++j) {
    const BakedJoint& bj = rig.joints[j];
    glm::dvec3 t(0.0), s(0.0);
    glm::dvec4 r(0.0);
    double sum = 0.0;
    auto add_rot = [&r](glm::dvec4 q, double w) { r += (glm::dot(r, q) < 0.0 ? -q : q) * w; };  // Q3
    for (const Contributor& c : contribs) {
      const std::uint32_t ch = rig.clips[c.clip].first_channel + j * CHANNELS_PER_JOINT;
      t += glm::dvec3(reference_channel(syn, ch + CHANNEL_SLOT_TRANSLATION, c.time)) * double(c.weight);
      s += glm::dvec3(reference_channel(syn, ch + CHANNEL_SLOT_SCALE, c.time)) * double(c.weight);
      add_rot(reference_channel(syn, ch + CHANNEL_SLOT_ROTATION, c.time), c.weight);
      sum += c.weight;
    }
    if (sum < 1.0) {  // Q2: default fill
      const double m = 1.0 - sum;
      t += glm::dvec3(bj.bind_t[0], bj.bind_t[1], bj.bind_t[2]) * m;
      s += glm::dvec3(bj.bind_s[0], bj.bind_s[1], bj.bind_s[2]) * m;
      add_rot(glm::dvec4(bj.bind_r[0], bj.bind_r[1], bj.bind_r[2], bj.bind_r[3]), m);
    }
    r /= std::sqrt(glm::dot(r, r));
    PoseTransform& p = out.local[j];
    for (int i = 0; i < 3; ++i) p.t[i] = static_cast<float>(t[i]);
    for (int i = 0; i < 4; ++i) p.r[i] = static_cast<float>(r[i]);
    for (int i = 0; i < 3; ++i) p.s[i] = static_cast<float>(s[i]);
    const glm::dmat4 local = trs(t, r, s);
    out.model[j] = bj.parent == PC_NONE ? local : out.model[bj.parent] * local;
    out.skin[j] = out.model[j] * from_rows(rig.inverse_bind[j]);
  }
  return out;
}

constexpr double kTol = 1e-4;  // quaternion components and metres (issue 3 parity bound)

void expect_matrix_near(const Mat3x4& gpu, const glm::dmat4& ref, const char* what, std::uint32_t unit,
                        std::uint32_t joint) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) {
      ASSERT_NEAR(gpu.m[r * 4 + c], ref[c][r], kTol) << what << " unit " << unit << " joint " << joint << " [" << r
                                                     << "][" << c << "]";
    }
  }
}

struct Workload {
  std::vector<Contributor> contributors;
  std::vector<LayerPoseRequest> requests;
};

Workload random_workload(const BakedRig& rig, std::uint32_t units, std::uint32_t slots, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> time(-0.2f, 2.3f);  // before and after the keys too
  std::uniform_real_distribution<float> unit01(0.0f, 1.0f);
  Workload w;
  w.contributors.resize(std::size_t{units} * slots);
  w.requests.resize(units);
  for (std::uint32_t u = 0; u < units; ++u) {
    const std::uint32_t count = 1 + static_cast<std::uint32_t>(rng() % slots);  // 1..slots
    const bool full = rng() % 2 == 0;  // weights sum to 1, else to less (default fill)
    std::vector<float> weights(count);
    float total = 0.0f;
    for (float& x : weights) total += (x = 0.05f + unit01(rng));
    const float target = full ? 1.0f : 0.2f + 0.7f * unit01(rng);
    for (std::uint32_t c = 0; c < count; ++c) {
      Contributor& con = w.contributors[std::size_t{u} * slots + c];
      con.clip = static_cast<std::uint32_t>(rng() % rig.clips.size());
      con.time = time(rng);
      if (rng() % 8 == 0) con.time = 0.9f;  // exactly on the jump
      con.weight = weights[c] / total * target;
      con.flags = 0;
    }
    w.requests[u] = {count, 0.0f, 0u, 1.0f};
  }
  return w;
}

void check_units(const Synthetic& syn, const vk::GpuPoseEvaluator& gpu, const Workload& w, std::uint32_t slots,
                 std::span<const std::uint32_t> readback) {
  const std::uint32_t n = syn.rig->joint_count();
  for (std::uint32_t i = 0; i < readback.size(); ++i) {
    const std::uint32_t u = readback[i];
    const std::span<const Contributor> contribs(w.contributors.data() + std::size_t{u} * slots,
                                                w.requests[u].contributor_count);
    const ReferencePose ref = reference_pose(syn, contribs);
    ASSERT_EQ(gpu.local(i).size(), n);
    for (std::uint32_t j = 0; j < n; ++j) {
      const PoseTransform& g = gpu.local(i)[j];
      const PoseTransform& r = ref.local[j];
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(g.t[c], r.t[c], kTol) << "t unit " << u << " joint " << j;
      for (int c = 0; c < 4; ++c) ASSERT_NEAR(g.r[c], r.r[c], kTol) << "r unit " << u << " joint " << j;
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(g.s[c], r.s[c], kTol) << "s unit " << u << " joint " << j;
      expect_matrix_near(gpu.model(i)[j], ref.model[j], "model", u, j);
      expect_matrix_near(gpu.skin(i)[j], ref.skin[j], "skin", u, j);
    }
  }
}

TEST_F(VulkanTest, GpuPoseMatchesReferenceOnSyntheticRig) {
  const Synthetic syn = make_synthetic(24, 5, 7);
  constexpr std::uint32_t kUnits = 3000, kSlots = 4;
  // The fused pass (24 joints: two units per workgroup) and the three separate passes.
  auto fused_made = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kFused);
  auto separate_made = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kSeparate);
  ASSERT_TRUE(fused_made.ok()) << fused_made.status().message;
  ASSERT_TRUE(separate_made.ok()) << separate_made.status().message;
  auto& fused = *fused_made.value();
  auto& separate = *separate_made.value();
  EXPECT_TRUE(fused.fused());
  EXPECT_FALSE(separate.fused());

  std::vector<std::uint32_t> readback = {0, 1, kUnits - 1};
  std::mt19937 rng(3);
  while (readback.size() < 300) readback.push_back(static_cast<std::uint32_t>(rng() % kUnits));

  for (std::uint32_t round = 0; round < 3; ++round) {  // buffers are reused between evaluations
    SCOPED_TRACE(round);
    const Workload w = random_workload(*syn.rig, kUnits, kSlots, 100 + round);
    for (vk::GpuPoseEvaluator* gpu : {&fused, &separate}) {
      const vk::VkStatus s = gpu->evaluate(w.contributors, w.requests, readback);
      ASSERT_TRUE(s.ok()) << s.message;
      check_units(syn, *gpu, w, kSlots, readback);
      if (ctx_->info().timestamps) {
        // One interval per pass, in order (the fused form's segments pass has its own).
        const std::vector<std::string> want =
            gpu->fused() ? std::vector<std::string>{"upload", "segments", "pose", "readback"}
                         : std::vector<std::string>{"upload", "sample_blend", "hierarchy", "skinning", "readback"};
        std::vector<std::string> got;
        for (const vk::PassTiming& t : gpu->timings()) {
          EXPECT_GE(t.ms, 0.0) << t.name;
          got.emplace_back(t.name);
        }
        EXPECT_EQ(got, want);
      }
    }
    // Same operations per joint in both forms: the same bits.
    for (std::uint32_t i = 0; i < readback.size(); ++i) {
      ASSERT_EQ(std::memcmp(fused.local(i).data(), separate.local(i).data(), fused.local(i).size_bytes()), 0) << i;
      ASSERT_EQ(std::memcmp(fused.model(i).data(), separate.model(i).data(), fused.model(i).size_bytes()), 0) << i;
      ASSERT_EQ(std::memcmp(fused.skin(i).data(), separate.skin(i).data(), fused.skin(i).size_bytes()), 0) << i;
    }
  }
}

// K2: the segments pass locates each (unit, contributor, time group) segment once for the fused
// pass; with it off (POSECAST_GPU_POSE_SEGMENTS=0), and in the separate sample_blend pass, every
// joint locates its own per channel. The same function on the same inputs: the same bits.
TEST_F(VulkanTest, K2_SegmentsPassGivesTheBitsOfLocatingPerJoint) {
  const Synthetic syn = make_synthetic(24, 5, 9);
  constexpr std::uint32_t kUnits = 700, kSlots = 4;
  auto with = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kFused);
  ASSERT_TRUE(with.ok()) << with.status().message;
  EXPECT_EQ(with.value()->segment_groups(), 3u);
  std::vector<std::unique_ptr<vk::GpuPoseEvaluator>> others;
  {
    test::ScopedEnv off("POSECAST_GPU_POSE_SEGMENTS", "0");
    auto per_joint = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kFused);
    ASSERT_TRUE(per_joint.ok()) << per_joint.status().message;
    EXPECT_EQ(per_joint.value()->segment_groups(), 0u);
    others.push_back(per_joint.take());
  }
  auto separate = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kSeparate);
  ASSERT_TRUE(separate.ok()) << separate.status().message;
  EXPECT_EQ(separate.value()->segment_groups(), 0u);
  others.push_back(separate.take());
  std::vector<std::uint32_t> all(kUnits);
  for (std::uint32_t u = 0; u < kUnits; ++u) all[u] = u;
  for (std::uint32_t round = 0; round < 2; ++round) {
    SCOPED_TRACE(round);
    const Workload w = random_workload(*syn.rig, kUnits, kSlots, 60 + round);
    ASSERT_TRUE(with.value()->evaluate(w.contributors, w.requests, all).ok());
    if (round == 0) check_units(syn, *with.value(), w, kSlots, all);
    for (std::size_t f = 0; f < others.size(); ++f) {
      ASSERT_TRUE(others[f]->evaluate(w.contributors, w.requests, all).ok());
      for (std::uint32_t u = 0; u < kUnits; ++u) {
        const auto& a = *with.value();
        ASSERT_EQ(std::memcmp(a.local(u).data(), others[f]->local(u).data(), a.local(u).size_bytes()), 0)
            << (f == 0 ? "fused, segments off" : "separate") << " unit " << u;
        ASSERT_EQ(std::memcmp(a.skin(u).data(), others[f]->skin(u).data(), a.skin(u).size_bytes()), 0)
            << (f == 0 ? "fused, segments off" : "separate") << " unit " << u;
      }
    }
  }
}

// The tests' knob setter restores what the environment held: a knob exported for the whole run
// (POSECAST_GPU_SM_ALL_FEATURES=1 ctest ...) is still set after a test that sets it for a scope.
TEST(ScopedEnvTest, RestoresThePriorValueOrItsAbsence) {
  const char* name = "POSECAST_TEST_SCOPED_ENV_KNOB";
  unsetenv(name);
  {
    test::ScopedEnv e(name, "7");
    ASSERT_NE(std::getenv(name), nullptr);
    EXPECT_STREQ(std::getenv(name), "7");
  }
  EXPECT_EQ(std::getenv(name), nullptr);
  setenv(name, "outer", 1);
  {
    test::ScopedEnv e(name, "inner");
    EXPECT_STREQ(std::getenv(name), "inner");
    test::ScopedEnv off(name, "ignored", false);
    EXPECT_STREQ(std::getenv(name), "inner");
  }
  ASSERT_NE(std::getenv(name), nullptr);
  EXPECT_STREQ(std::getenv(name), "outer");
  unsetenv(name);
}

// Whole units per workgroup with the fewest idle subgroup lanes, for the widths devices report.
TEST(GpuPoseEvaluatorLocalSize, FollowsTheSubgroupSize) {
  using vk::GpuPoseEvaluator;
  EXPECT_EQ(GpuPoseEvaluator::fused_local_size_for(24, 32), 96u);  // 4 units, no idle lane
  EXPECT_EQ(GpuPoseEvaluator::fused_local_size_for(24, 0), 96u);   // not reported: 32
  EXPECT_EQ(GpuPoseEvaluator::fused_local_size_for(24, 8), 24u);   // lavapipe: one unit fills 3 subgroups
  EXPECT_EQ(GpuPoseEvaluator::fused_local_size_for(24, 64), 120u); // 5 units: 8 of 128 lanes idle
  EXPECT_EQ(GpuPoseEvaluator::fused_local_size_for(1, 8), 8u);
  EXPECT_EQ(GpuPoseEvaluator::fused_local_size_for(33, 8), 99u);
  EXPECT_EQ(GpuPoseEvaluator::fused_local_size_for(64, 64), 64u);
  EXPECT_EQ(GpuPoseEvaluator::fused_local_size_for(5, 64), 125u);
}

TEST_F(VulkanTest, FusedPoseCoversEveryJointCountUpTo64) {
  // Workgroups of whole units with the fewest idle lanes of 32: 64 joints: 1 unit (64
  // invocations); 33: 3 (99); 21: 3 (63); 24: 4 (96); 5: 19 (95); 1: 32 (32).
  const std::pair<std::uint32_t, std::uint32_t> kLocalSizes[] = {{64, 64}, {33, 99}, {21, 63}, {24, 96}, {5, 95}, {1, 32}};
  for (auto [joints, local_size] : kLocalSizes) {
    SCOPED_TRACE(joints);
    const Synthetic syn = make_synthetic(joints, 3, joints + 1);
    constexpr std::uint32_t kUnits = 131, kSlots = 4;
    auto fused_made = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kFused);
    auto separate_made = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kSeparate);
    ASSERT_TRUE(fused_made.ok()) << fused_made.status().message;
    ASSERT_TRUE(separate_made.ok()) << separate_made.status().message;
    EXPECT_EQ(vk::GpuPoseEvaluator::fused_local_size_for(joints, 32), local_size);
    // Fitted to the device's subgroups; on CPU devices (lavapipe, 8 wide) to 32 lanes.
    const bool cpu_device = ctx_->info().type == VK_PHYSICAL_DEVICE_TYPE_CPU;
    EXPECT_EQ(vk::GpuPoseEvaluator::fitting_width(ctx_->info()), cpu_device ? 32u : ctx_->info().subgroup_size);
    EXPECT_EQ(fused_made.value()->fused_local_size(),
              vk::GpuPoseEvaluator::fused_local_size_for(joints, vk::GpuPoseEvaluator::fitting_width(ctx_->info())));
    // The segments pass locates each unit's 4 slots x 3 time groups for the fused form.
    EXPECT_EQ(fused_made.value()->segment_groups(), 3u);
    EXPECT_EQ(separate_made.value()->segment_groups(), 0u);
    EXPECT_TRUE(fused_made.value()->one_override_layer());  // one plain layer: the specialized form
    std::vector<std::uint32_t> all(kUnits);
    for (std::uint32_t u = 0; u < kUnits; ++u) all[u] = u;
    const Workload w = random_workload(*syn.rig, kUnits, kSlots, joints);
    ASSERT_TRUE(fused_made.value()->evaluate(w.contributors, w.requests, all).ok());
    ASSERT_TRUE(separate_made.value()->evaluate(w.contributors, w.requests, all).ok());
    check_units(syn, *fused_made.value(), w, kSlots, all);
    for (std::uint32_t u = 0; u < kUnits; ++u)
      ASSERT_EQ(std::memcmp(fused_made.value()->skin(u).data(), separate_made.value()->skin(u).data(),
                            fused_made.value()->skin(u).size_bytes()),
                0)
          << "unit " << u;
  }
  // More than 64 joints: the fused pass is refused, kAuto picks the separate passes.
  const Synthetic big = make_synthetic(65, 2, 2);
  EXPECT_FALSE(vk::GpuPoseEvaluator::create(*ctx_, big.rig, 4, vk::PosePasses::kFused).ok());
  auto automatic = vk::GpuPoseEvaluator::create(*ctx_, big.rig, 4);
  ASSERT_TRUE(automatic.ok());
  EXPECT_FALSE(automatic.value()->fused());
}

// The fused pass writes model and skinning matrices only for the units read back; those are the
// separate passes' bits, a unit read back for the first time gets the current tick's, and a full
// download (a sync) completes every unit's matrices with the same bits.
TEST_F(VulkanTest, FusedPoseWritesMatricesOfReadUnitsAndCompletesTheRestOnDownload) {
  const Synthetic syn = make_synthetic(24, 5, 11);
  constexpr std::uint32_t kUnits = 200, kSlots = 4;
  auto fused_made = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kFused);
  auto separate_made = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kSeparate);
  ASSERT_TRUE(fused_made.ok() && separate_made.ok());
  auto& fused = *fused_made.value();
  auto& separate = *separate_made.value();
  std::vector<std::uint32_t> all(kUnits);
  for (std::uint32_t u = 0; u < kUnits; ++u) all[u] = u;
  const std::vector<std::vector<std::uint32_t>> rounds = {{3, 77}, {5, 3}, {}, {199}};
  for (std::uint32_t round = 0; round < rounds.size(); ++round) {
    SCOPED_TRACE(round);
    const Workload w = random_workload(*syn.rig, kUnits, kSlots, 40 + round);
    ASSERT_TRUE(fused.evaluate(w.contributors, w.requests, rounds[round]).ok());
    ASSERT_TRUE(separate.evaluate(w.contributors, w.requests, all).ok());
    for (std::uint32_t i = 0; i < rounds[round].size(); ++i) {
      const std::uint32_t u = rounds[round][i];
      ASSERT_EQ(std::memcmp(fused.model(i).data(), separate.model(u).data(), fused.model(i).size_bytes()), 0) << u;
      ASSERT_EQ(std::memcmp(fused.skin(i).data(), separate.skin(u).data(), fused.skin(i).size_bytes()), 0) << u;
    }
  }
  const std::size_t n = std::size_t{kUnits} * syn.rig->joint_count();
  std::vector<baked::PoseTransform> fl(n), sl(n);
  std::vector<baked::Mat3x4> fm(n), sm(n), fs(n), ss(n);
  ASSERT_TRUE(fused.download_state(fl, fm, fs, {}).ok());
  ASSERT_TRUE(separate.download_state(sl, sm, ss, {}).ok());
  EXPECT_EQ(std::memcmp(fl.data(), sl.data(), n * sizeof(baked::PoseTransform)), 0);
  EXPECT_EQ(std::memcmp(fm.data(), sm.data(), n * sizeof(baked::Mat3x4)), 0) << "model matrices not completed";
  EXPECT_EQ(std::memcmp(fs.data(), ss.data(), n * sizeof(baked::Mat3x4)), 0) << "skinning matrices not completed";
}

// The Fox's local poses are memoryless (local_poses_memoryless: one override layer, every state
// writing defaults with a clip or a 1D tree): the pose passes evaluate only the units a run
// reads back, and the others' when download_state asks, from the inputs of the last run: the
// same bits as an evaluator that evaluates every unit every run, before and after unit edits
// (moves, and a created unit with no contributors, whose uploaded pose passes through, L6).
void run_memoryless_rig(vk::VulkanContext& ctx, vk::PosePasses passes, bool list_matrices = false) {
  vk::VulkanContext* ctx_ = &ctx;
  auto rig = test::load_baked(test::source_path("assets/fox/rig.json"));
  ASSERT_TRUE(rig);
  ASSERT_TRUE(local_poses_memoryless(*rig));
  constexpr std::uint32_t kUnits = 150, kRoom = 160;
  const std::uint32_t slots = rig->contributors_per_unit, joints = rig->joint_count();
  auto lazy_made = vk::GpuPoseEvaluator::create(*ctx_, rig, kUnits, passes, vk::PoseStorage::kPoses, kRoom);
  auto every_made = vk::GpuPoseEvaluator::create(*ctx_, rig, kUnits, passes, vk::PoseStorage::kPoses, kRoom);
  ASSERT_TRUE(lazy_made.ok() && every_made.ok());
  auto& lazy = *lazy_made.value();
  auto& every = *every_made.value();
  every.set_evaluate_every_unit(true);
  ASSERT_EQ(lazy.one_layer_pass(), passes == vk::PosePasses::kFused);
  ASSERT_EQ(lazy.list_matrices_pass(), list_matrices);
  ASSERT_TRUE(lazy.evaluates_read_units_only());
  ASSERT_FALSE(every.evaluates_read_units_only());
  // Contributors as the state machines write them for this rig: at least one, writing defaults.
  auto workload = [&](std::uint32_t units, std::uint32_t seed) {
    Workload w = random_workload(*rig, units, slots, seed);
    for (Contributor& c : w.contributors) c.flags = baked::CONTRIB_WRITE_DEFAULTS;
    return w;
  };
  // A recognizable pose in every unit's device memory: what a unit the pass skipped still holds.
  const std::size_t n = std::size_t{kUnits} * joints;
  std::vector<PoseTransform> marked(n);
  for (PoseTransform& p : marked) p = {{123.0f, 0.0f, 0.0f}, {0.0f, 0.0f, 0.0f, 1.0f}, {1.0f, 1.0f, 1.0f}};
  ASSERT_TRUE(lazy.upload_state(marked, {}).ok());
  std::vector<std::uint32_t> all(kUnits);
  for (std::uint32_t u = 0; u < kUnits; ++u) all[u] = u;
  auto same = [](std::span<const PoseTransform> a, std::span<const PoseTransform> b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
  };
  const std::vector<std::vector<std::uint32_t>> rounds = {{3, 77}, {}, {149, 0, 5}};
  for (std::uint32_t round = 0; round < rounds.size(); ++round) {
    SCOPED_TRACE(round);
    const Workload w = workload(kUnits, 60 + round);
    ASSERT_TRUE(lazy.evaluate(w.contributors, w.requests, rounds[round]).ok());
    ASSERT_TRUE(every.evaluate(w.contributors, w.requests, all).ok());
    for (std::uint32_t i = 0; i < rounds[round].size(); ++i) {
      const std::uint32_t u = rounds[round][i];
      ASSERT_TRUE(same(lazy.local(i), every.local(u))) << u;
      ASSERT_EQ(std::memcmp(lazy.skin(i).data(), every.skin(u).data(), lazy.skin(i).size_bytes()), 0) << u;
    }
  }
  // Before download_state: unit 77 was last read in round 0, unit 10 never; unit 5 this run.
  std::vector<PoseTransform> device(n);
  ASSERT_TRUE(ctx_->download(lazy.local_buffer(), 0, device.data(), n * sizeof(PoseTransform), "test").ok());
  auto unit_of = [&](const std::vector<PoseTransform>& v, std::uint32_t u) {
    return std::span<const PoseTransform>(v.data() + std::size_t{u} * joints, joints);
  };
  EXPECT_TRUE(same(unit_of(device, 10), unit_of(marked, 10))) << "a unit no run read was evaluated";
  EXPECT_FALSE(same(unit_of(device, 5), unit_of(marked, 5))) << "a read unit's pose was not stored";
  std::vector<PoseTransform> lazy_all(n), every_all(n);
  std::vector<baked::Mat3x4> lazy_model(n), every_model(n), lazy_skin(n), every_skin(n);
  ASSERT_TRUE(lazy.download_state(lazy_all, lazy_model, lazy_skin, {}).ok());
  ASSERT_TRUE(every.download_state(every_all, every_model, every_skin, {}).ok());
  EXPECT_TRUE(same(lazy_all, every_all)) << "download_state did not evaluate the units the runs skipped";
  EXPECT_EQ(std::memcmp(lazy_model.data(), every_model.data(), n * sizeof(baked::Mat3x4)), 0) << "model matrices";
  EXPECT_EQ(std::memcmp(lazy_skin.data(), every_skin.data(), n * sizeof(baked::Mat3x4)), 0) << "skinning matrices";

  // Units edited after a run that read one: moves of skipped units, one destroyed, one created
  // (no contributors, the bind pose uploaded), then every unit downloaded at once.
  const Workload w = workload(kUnits, 70);
  ASSERT_TRUE(lazy.evaluate(w.contributors, w.requests, std::vector<std::uint32_t>{8}).ok());
  ASSERT_TRUE(every.evaluate(w.contributors, w.requests, all).ok());
  const std::vector<vk::UnitMove> moves = {{kUnits - 1, 20}, {kUnits - 2, 40}};
  const std::vector<std::uint32_t> created = {kUnits - 2};
  std::vector<Contributor> rows_c(std::size_t{kUnits - 1} * slots);
  std::vector<LayerPoseRequest> rows_r(kUnits - 1);
  std::vector<PoseTransform> rows_l(std::size_t{kUnits - 1} * joints);
  for (std::uint32_t j = 0; j < joints; ++j) {
    PoseTransform& p = rows_l[std::size_t{created[0]} * joints + j];
    std::copy_n(rig->joints[j].bind_t, 3, p.t);
    std::copy_n(rig->joints[j].bind_r, 4, p.r);
    std::copy_n(rig->joints[j].bind_s, 3, p.s);
  }
  std::vector<baked::Mat3x4> rows_m(std::size_t{kUnits - 1} * joints);
  vk::PoseUnitRows rows;
  rows.contributors = rows_c;
  rows.requests = rows_r;
  rows.local = rows_l;
  rows.model = rows_m;
  rows.skin = rows_m;
  vk::UnitEdits e;
  e.moves = moves;
  e.host_slots = created;
  e.unit_count = kUnits - 1;
  const vk::VkStatus edited = lazy.edit_units(e, rows);
  ASSERT_TRUE(edited.ok()) << edited.message;
  ASSERT_TRUE(every.edit_units(e, rows).ok());
  const std::size_t m = std::size_t{kUnits - 1} * joints;
  std::vector<PoseTransform> lazy_edited(m), every_edited(m);
  ASSERT_TRUE(lazy.download_state(lazy_edited, {}, {}, {}).ok());
  ASSERT_TRUE(every.download_state(every_edited, {}, {}, {}).ok());
  EXPECT_TRUE(same(lazy_edited, every_edited)) << "after unit edits";
  EXPECT_TRUE(same(unit_of(lazy_edited, created[0]), unit_of(rows_l, created[0]))) << "the created unit";
}

// The Fox takes the one-layer pass; the read units' matrices after it come from pose_fused.comp
// over their list (kFromLocalPoses) or from the hierarchy and skinning passes: both on any device.
TEST_F(VulkanTest, FusedPoseOfAMemorylessRigEvaluatesReadUnitsOnlyAndTheRestOnDownload) {
  for (bool list_matrices : {true, false}) {
    SCOPED_TRACE(list_matrices ? "matrices by pose_fused.comp over the list" : "hierarchy and skinning passes");
    test::ScopedEnv env("POSECAST_GPU_POSE_LIST_MATRICES", list_matrices ? "1" : "0");
    run_memoryless_rig(*ctx_, vk::PosePasses::kFused, list_matrices);
  }
}

TEST_F(VulkanTest, SeparatePosePassesOfAMemorylessRigEvaluateReadUnitsOnlyAndTheRestOnDownload) {
  run_memoryless_rig(*ctx_, vk::PosePasses::kSeparate);
}

// Fewer than 4 units: the per-unit flags (4 bytes each) are smaller than the 16 bytes of their
// device buffer, and the flags' upload copies the host's bytes only (AddressSanitizer saw the
// copy read past them in a 2-unit world). Both forms, the read unit's pose as every-unit's.
TEST_F(VulkanTest, PosePassesOfTwoUnitsReadOneBackAsAnEvaluatorOfEveryUnit) {
  auto rig = test::load_baked(test::source_path("assets/fox/rig.json"));
  ASSERT_TRUE(rig);
  for (vk::PosePasses passes : {vk::PosePasses::kFused, vk::PosePasses::kSeparate}) {
    auto lazy = vk::GpuPoseEvaluator::create(*ctx_, rig, 2, passes);
    auto every = vk::GpuPoseEvaluator::create(*ctx_, rig, 2, passes);
    ASSERT_TRUE(lazy.ok() && every.ok());
    every.value()->set_evaluate_every_unit(true);
    Workload w = random_workload(*rig, 2, rig->contributors_per_unit, 5);
    for (Contributor& c : w.contributors) c.flags = baked::CONTRIB_WRITE_DEFAULTS;
    const std::vector<std::uint32_t> one = {1};
    ASSERT_TRUE(lazy.value()->evaluate(w.contributors, w.requests, one).ok());
    ASSERT_TRUE(every.value()->evaluate(w.contributors, w.requests, one).ok());
    EXPECT_EQ(std::memcmp(lazy.value()->local(0).data(), every.value()->local(0).data(),
                          lazy.value()->local(0).size_bytes()),
              0);
  }
}

// A persistent grid (fewer fused workgroups than groups of units, each walking several groups,
// matrix and plain groups mixed in one workgroup's walk) gives the bits of one workgroup per group.
TEST_F(VulkanTest, FusedPoseOnAPersistentGridGivesTheSameBits) {
  const Synthetic syn = make_synthetic(24, 5, 13);
  constexpr std::uint32_t kUnits = 301, kSlots = 4;
  const std::uint32_t units_per_group =
      vk::GpuPoseEvaluator::fused_local_size_for(syn.rig->joint_count(), vk::GpuPoseEvaluator::fitting_width(ctx_->info())) /
      syn.rig->joint_count();
  const std::uint32_t groups = (kUnits + units_per_group - 1) / units_per_group;
  const std::vector<std::uint32_t> readback = {0, 7, 150, kUnits - 1};
  for (std::uint32_t cap : {1u, 3u, groups - 1, groups + 5}) {
    SCOPED_TRACE(cap);
    // Both start at the bind pose: L6 pass-through reads the previous tick's pose.
    auto one_each = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kFused);
    ASSERT_TRUE(one_each.ok()) << one_each.status().message;
    EXPECT_EQ(one_each.value()->fused_workgroup_cap(), vk::GpuPoseEvaluator::kDefaultFusedWorkgroupCap);
    one_each.value()->set_fused_workgroup_cap(0);  // one workgroup per group of units
    ASSERT_EQ(one_each.value()->fused_local_size() / syn.rig->joint_count(), units_per_group);
    auto capped = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, kUnits, vk::PosePasses::kFused);
    ASSERT_TRUE(capped.ok()) << capped.status().message;
    capped.value()->set_fused_workgroup_cap(cap);
    EXPECT_EQ(capped.value()->fused_workgroup_cap(), cap);
    for (std::uint32_t round = 0; round < 2; ++round) {  // the second reads back the first's poses (L6)
      const Workload w = random_workload(*syn.rig, kUnits, kSlots, 90 + round);
      ASSERT_TRUE(one_each.value()->evaluate(w.contributors, w.requests, readback).ok());
      ASSERT_TRUE(capped.value()->evaluate(w.contributors, w.requests, readback).ok());
      for (std::uint32_t i = 0; i < readback.size(); ++i) {
        const auto& a = *one_each.value();
        const auto& b = *capped.value();
        ASSERT_EQ(std::memcmp(a.local(i).data(), b.local(i).data(), a.local(i).size_bytes()), 0) << readback[i];
        ASSERT_EQ(std::memcmp(a.model(i).data(), b.model(i).data(), a.model(i).size_bytes()), 0) << readback[i];
        ASSERT_EQ(std::memcmp(a.skin(i).data(), b.skin(i).data(), a.skin(i).size_bytes()), 0) << readback[i];
      }
    }
    const std::size_t n = std::size_t{kUnits} * syn.rig->joint_count();
    std::vector<baked::PoseTransform> la(n), lb(n);
    ASSERT_TRUE(one_each.value()->download_state(la, {}, {}, {}).ok());
    ASSERT_TRUE(capped.value()->download_state(lb, {}, {}, {}).ok());
    EXPECT_EQ(std::memcmp(la.data(), lb.data(), n * sizeof(baked::PoseTransform)), 0) << "every unit's local pose";
  }
}

TEST_F(VulkanTest, GpuPoseRejectsBadInputWithoutRunning) {
  const Synthetic syn = make_synthetic(4, 2, 1);
  auto created = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, 8);
  ASSERT_TRUE(created.ok()) << created.status().message;
  auto& gpu = *created.value();
  Workload w = random_workload(*syn.rig, 8, 4, 5);
  const std::uint32_t units[] = {1};
  ASSERT_TRUE(gpu.evaluate(w.contributors, w.requests, units).ok());
  ASSERT_EQ(gpu.model(0).size(), 4u);

  Workload bad = w;
  bad.requests[3].contributor_count = 1;
  bad.contributors[3 * 4].clip = 99;
  vk::VkStatus s = gpu.evaluate(bad.contributors, bad.requests, units);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message.find("unit 3"), std::string::npos) << s.message;
  EXPECT_TRUE(gpu.model(0).empty());  // nothing half-read after a failure
  const std::uint32_t out_of_range[] = {8};
  EXPECT_FALSE(gpu.evaluate(w.contributors, w.requests, out_of_range).ok());
  EXPECT_FALSE(gpu.evaluate(std::span(w.contributors).first(3), w.requests, units).ok());
}

TEST_F(VulkanTest, GpuPoseTooLargeForOneBufferIsAnErrorValue) {
  const Synthetic syn = make_synthetic(4, 1, 2);
  const VkDeviceSize range = ctx_->limits().maxStorageBufferRange;
  const VkDeviceSize units = range / (4 * sizeof(Mat3x4)) + 1;  // model poses exceed the range
  if (units > 0xFFFFFFFFull) GTEST_SKIP() << "maxStorageBufferRange too large to exceed";
  auto created = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, static_cast<std::uint32_t>(units));
  ASSERT_FALSE(created.ok());
  EXPECT_TRUE(created.status().out_of_memory()) << created.status().message;
  EXPECT_NE(created.status().message.find("maxStorageBufferRange"), std::string::npos) << created.status().message;
}

// PoseStorage::kInputsOnly (the state machines alone): the per-unit pose buffers are not
// allocated, so a unit count whose model poses exceed one buffer still fits; the evaluator then
// refuses everything that would touch poses instead of reading or writing out of bounds.
TEST_F(VulkanTest, GpuPoseInputsOnlyFitsWherePosesDoNotAndRefusesPoseWork) {
  const Synthetic syn = make_synthetic(4, 1, 2);
  const VkDeviceSize range = ctx_->limits().maxStorageBufferRange;
  const VkDeviceSize units = range / (4 * sizeof(Mat3x4)) + 1;  // model poses would exceed the range
  if (units > 0xFFFFFFFFull) GTEST_SKIP() << "maxStorageBufferRange too large to exceed";
  if (units * syn.rig->contributors_per_unit * sizeof(baked::Contributor) > range)
    GTEST_SKIP() << "the contributors would not fit either";
  const auto n = static_cast<std::uint32_t>(units);
  auto created = vk::GpuPoseEvaluator::create(*ctx_, syn.rig, n, vk::PosePasses::kAuto, vk::PoseStorage::kInputsOnly);
  ASSERT_TRUE(created.ok()) << created.status().message;
  auto& gpu = *created.value();
  EXPECT_EQ(gpu.contributor_buffer().size(), units * syn.rig->contributors_per_unit * sizeof(baked::Contributor));

  std::vector<baked::Contributor> contributors(std::size_t{n} * syn.rig->contributors_per_unit);
  std::vector<baked::LayerPoseRequest> requests(std::size_t{n} * syn.rig->layers.size());
  vk::PoseRunOptions inputs;
  inputs.contributors = contributors;
  inputs.requests = requests;
  inputs.pose_passes = false;
  EXPECT_TRUE(gpu.run(inputs).ok());  // upload alone (what the state machines' tick records around)

  vk::PoseRunOptions poses = inputs;
  poses.pose_passes = true;
  vk::VkStatus s = gpu.run(poses);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message.find("without pose buffers"), std::string::npos) << s.message;
  const std::uint32_t one[] = {0};
  vk::PoseRunOptions readback = inputs;
  readback.readback_units = one;
  EXPECT_FALSE(gpu.run(readback).ok());
  const std::vector<baked::PoseTransform> local(std::size_t{n} * 4);
  EXPECT_FALSE(gpu.upload_state(local, {}).ok());
  std::vector<baked::PoseTransform> out(std::size_t{n} * 4);
  EXPECT_FALSE(gpu.download_state(out, {}, {}, {}).ok());
}

}  // namespace
}  // namespace posecast
