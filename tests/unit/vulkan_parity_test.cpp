// Parity of the GPU pose stage with the CPU reference cpu::evaluate_poses on the same baked
// buffers: Fox (glTF import -> bake) and an authored random rig (Hermite, linear, step, jumps,
// unanimated properties, float curves), each with three layers (override, additive with mask, partial override
// with mask), write-defaults flags, frozen-pose capture/use (I6), weight sums below and above 1,
// over several ticks with persistent local poses (L6). Bound: 1e-4 for quaternion components and
// matrix entries (metres for translations).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/bake/clip_baker.h"
#include "core/import/gltf_importer.h"
#include "core/runtime/cpu/pose_stage.h"
#include "core/runtime/world_data.h"
#include "core/workloads/pose_workloads.h"
#include "test_paths.h"
#include "vulkan/gpu_pose_evaluator.h"
#include "vulkan_test_support.h"

namespace posecast {
namespace {

using namespace posecast::baked;
using test::VulkanTest;

// Issue 3's parity bounds: 1e-4 on rotation (quaternion / matrix basis) components and 1e-4 m
// on translations, converted to the rig's units (the Fox is modelled in centimetres).
constexpr float kTol = 1e-4f;
constexpr float kTolMetres = 1e-4f;

// A layer without a state machine (the tests give the pose stage its inputs directly).
BakedLayer layer(std::uint32_t blending, std::uint32_t mask_at, std::uint32_t slots) {
  BakedLayer l{};
  l.root_machine = PC_NONE;
  l.default_weight = 1.0f;
  l.blending = blending;
  l.mask = mask_at;
  l.synced_layer = PC_NONE;
  l.first_synced_motion = PC_NONE;
  l.max_contributors = slots;
  return l;
}

// Adds three layers to a rig baked without a controller: 0 override (3 slots), 1 additive with
// a mask (2 slots), 2 override with a mask (2 slots).
void add_layers(BakedRig& rig, std::mt19937& rng) {
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  const std::uint32_t n = rig.joint_count();
  auto mask = [&]() {
    const std::uint32_t at = static_cast<std::uint32_t>(rig.mask_weights.size());
    for (std::uint32_t j = 0; j < n; ++j) {
      const std::uint32_t pick = static_cast<std::uint32_t>(rng() % 3);
      rig.mask_weights.push_back(pick == 0 ? 0.0f : pick == 1 ? 1.0f : u01(rng));
    }
    return at;
  };
  rig.layers.push_back(layer(LAYER_OVERRIDE, PC_NONE, 3));
  rig.layers.push_back(layer(LAYER_ADDITIVE, mask(), 2));
  rig.layers.push_back(layer(LAYER_OVERRIDE, mask(), 2));
  rig.contributors_per_unit = 7;
  rig.needs_frozen_pose = true;
}

std::shared_ptr<BakedRig> fox_rig(std::mt19937& rng) {
  Diagnostics diag;
  GltfAsset asset;
  if (!import_gltf(test::shared_path("assets/gltf/Fox/Fox.gltf"), {}, asset, diag)) {
    ADD_FAILURE() << diag.to_string();
    return nullptr;
  }
  Rig rig;
  rig.name = "Fox";
  rig.skeleton = asset.skeleton;
  rig.clips = asset.clips;
  auto baked = std::make_shared<BakedRig>();
  if (!bake_skeleton_and_clips(rig, *baked, diag)) {
    ADD_FAILURE() << diag.to_string();
    return nullptr;
  }
  add_layers(*baked, rng);
  return baked;
}

// A branching skeleton with clips using every interpolation, jumps and partial tracks.
// weighted: K5 weights on about half of the Hermite keys, drawn from a generator of their own
// (the rig is otherwise the same); the bake resamples those segments into crowded Hermite keys.
std::shared_ptr<BakedRig> authored_rig(std::mt19937& rng, bool weighted = false) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::mt19937 weight_rng(77);  // not drawn from rng: the rig's other draws stay as they were
  std::uniform_real_distribution<float> weight(0.02f, 0.98f);
  auto quat = [&]() {
    glm::vec4 q(u(rng), u(rng), u(rng), u(rng));
    return q / std::sqrt(glm::dot(q, q));
  };
  Rig rig;
  rig.name = "authored";
  rig.skeleton.name = "authored";
  const int joints = 20;
  for (int j = 0; j < joints; ++j) {
    rig.skeleton.joint_names.push_back("j" + std::to_string(j));
    rig.skeleton.parents.push_back(j == 0 ? -1 : static_cast<int>(rng() % static_cast<unsigned>(j)));
    Transform t;
    t.translation = glm::vec3(0.3f * u(rng), 0.3f + 0.2f * u(rng), 0.3f * u(rng));
    const glm::vec4 q = quat();
    t.rotation = glm::quat(q.w, q.x, q.y, q.z);
    t.scale = glm::vec3(1.0f + 0.1f * u(rng));
    rig.skeleton.bind_pose.push_back(t);
    rig.skeleton.inverse_bind.push_back(glm::mat4(1.0f));
  }
  const Interpolation modes[] = {Interpolation::kStep, Interpolation::kLinear, Interpolation::kHermite};
  for (int c = 0; c < 4; ++c) {
    Clip clip;
    clip.name = "clip" + std::to_string(c);
    clip.duration = 2.0f;
    clip.loop = true;
    for (int j = 0; j < joints; ++j) {
      if (rng() % 4 == 0) continue;  // joint not animated by this clip (L6)
      JointTrack tr;
      tr.joint_name = rig.skeleton.joint_names[static_cast<std::size_t>(j)];
      auto make = [&](int comps, bool rotation) {
        Channel ch;
        ch.interpolation = modes[rng() % 3];
        float t = 0.0f;
        glm::vec4 v = rotation ? quat() : glm::vec4(u(rng), u(rng), u(rng), 0.0f);
        if (!rotation && comps == 3 && rng() % 2 == 0) v = glm::vec4(1.0f + 0.2f * u(rng));
        const int keys = 1 + static_cast<int>(rng() % 6);
        for (int k = 0; k < keys; ++k) {
          Key key;
          key.time = t;
          key.value = v;
          key.in_tangent = glm::vec4(u(rng), u(rng), u(rng), rotation ? u(rng) : 0.0f);
          key.out_tangent = glm::vec4(u(rng), u(rng), u(rng), rotation ? u(rng) : 0.0f);
          if (weighted && ch.interpolation == Interpolation::kHermite && weight_rng() % 2 == 0) {
            key.weighted_mode = static_cast<std::uint8_t>(1 + weight_rng() % 3);
            for (int i = 0; i < 4; ++i) {
              key.in_weight[i] = weight(weight_rng);
              key.out_weight[i] = weight(weight_rng);
            }
          }
          ch.keys.push_back(key);
          if (rng() % 5 != 0) t += 0.1f + 0.4f * (u(rng) + 1.0f);  // else: a jump (equal times)
          glm::vec4 next = v + 0.3f * glm::vec4(u(rng), u(rng), u(rng), rotation ? u(rng) : 0.0f);
          if (rotation) {
            next /= std::sqrt(glm::dot(next, next));
            if (glm::dot(next, v) < 0.0f) next = -next;  // K7: hemisphere-continuous keys
          }
          v = next;
        }
        return ch;
      };
      if (rng() % 3 != 0) tr.translation = make(3, false);
      if (rng() % 4 != 0) tr.rotation = make(4, true);
      if (rng() % 3 == 0) tr.scale = make(3, false);
      clip.tracks.push_back(tr);
    }
    for (const char* name : {"blink", "mouth", "ik_weight"}) {
      if (rng() % 3 == 0) continue;  // not animated by this clip: the value below passes through (L6)
      FloatCurve f;
      f.name = name;
      f.curve.interpolation = modes[rng() % 3];
      float t = 0.0f;
      const int keys = 1 + static_cast<int>(rng() % 6);
      for (int k = 0; k < keys; ++k) {
        Key key;
        key.time = t;
        key.value = glm::vec4(u(rng), 0.0f, 0.0f, 0.0f);
        key.in_tangent = glm::vec4(u(rng), 0.0f, 0.0f, 0.0f);
        key.out_tangent = glm::vec4(u(rng), 0.0f, 0.0f, 0.0f);
        f.curve.keys.push_back(key);
        if (rng() % 5 != 0) t += 0.1f + 0.4f * (u(rng) + 1.0f);  // else: a jump (equal times)
      }
      clip.float_curves.push_back(f);
    }
    rig.clips.push_back(clip);
  }
  Diagnostics diag;
  auto baked = std::make_shared<BakedRig>();
  if (!bake_skeleton_and_clips(rig, *baked, diag)) {
    ADD_FAILURE() << diag.to_string();
    return nullptr;
  }
  add_layers(*baked, rng);
  return baked;
}

// One tick's random pose inputs for every unit (as the state-machine stage would produce).
void random_inputs(RigInstances& r, std::mt19937& rng, float max_time) {
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  const BakedRig& rig = *r.rig;
  const std::uint32_t layers = r.layer_count();
  for (std::uint32_t unit = 0; unit < r.unit_count; ++unit) {
    std::size_t slot = std::size_t{unit} * rig.contributors_per_unit;
    for (std::uint32_t l = 0; l < layers; ++l) {
      const BakedLayer& layer = rig.layers[l];
      LayerPoseRequest& req = r.pose_requests[std::size_t{unit} * layers + l];
      req.contributor_count = static_cast<std::uint32_t>(rng() % (layer.max_contributors + 2));  // may exceed: clamped
      req.flags = 0;
      if (rng() % 4 == 0) req.flags |= LAYER_POSE_USE_FROZEN;
      if (rng() % 4 == 0) req.flags |= LAYER_POSE_CAPTURE_FROZEN;
      req.frozen_weight = u01(rng);
      req.layer_weight = rng() % 5 == 0 ? 0.0f : (rng() % 3 == 0 ? 1.0f : u01(rng));
      const float scale = rng() % 6 == 0 ? 1.3f : (rng() % 2 == 0 ? 1.0f : u01(rng));  // sum above / at / below 1
      std::vector<float> w(layer.max_contributors);
      float total = 0.0f;
      for (float& x : w) total += (x = 0.05f + u01(rng));
      for (std::uint32_t c = 0; c < layer.max_contributors; ++c) {
        Contributor& con = r.contributors[slot + c];
        con.clip = static_cast<std::uint32_t>(rng() % rig.clips.size());
        con.time = -0.1f + (max_time + 0.2f) * u01(rng);
        con.weight = w[c] / total * scale;
        con.flags = rng() % 3 == 0 ? CONTRIB_WRITE_DEFAULTS : 0u;
      }
      slot += layer.max_contributors;
    }
  }
}

RigInstances make_instances(std::shared_ptr<const BakedRig> rig, std::uint32_t units) {
  RigInstances r;
  r.rig = rig;
  r.unit_count = units;
  const std::size_t joints = rig->joint_count();
  r.contributors.resize(std::size_t{units} * rig->contributors_per_unit);
  r.pose_requests.resize(std::size_t{units} * rig->layers.size());
  r.local_poses.resize(units * joints);
  for (std::uint32_t u = 0; u < units; ++u) {
    for (std::size_t j = 0; j < joints; ++j) {
      PoseTransform& p = r.local_poses[u * joints + j];
      std::copy_n(rig->joints[j].bind_t, 3, p.t);
      std::copy_n(rig->joints[j].bind_r, 4, p.r);
      std::copy_n(rig->joints[j].bind_s, 3, p.s);
    }
  }
  if (rig->needs_frozen_pose) r.frozen_poses.assign(units * joints * rig->layers.size(), PoseTransform{});
  r.model_poses.resize(units * joints);
  r.skinning.resize(units * joints);
  r.float_curves.resize(units * rig->float_curve_names.size());
  return r;
}

void expect_near_pose(const PoseTransform& g, const PoseTransform& c, float tol_t, std::uint32_t tick, std::uint32_t unit,
                      std::uint32_t joint) {
  for (int i = 0; i < 3; ++i) ASSERT_NEAR(g.t[i], c.t[i], tol_t) << "t tick " << tick << " unit " << unit << " joint " << joint;
  for (int i = 0; i < 4; ++i) ASSERT_NEAR(g.r[i], c.r[i], kTol) << "r tick " << tick << " unit " << unit << " joint " << joint;
  for (int i = 0; i < 3; ++i) ASSERT_NEAR(g.s[i], c.s[i], kTol) << "s tick " << tick << " unit " << unit << " joint " << joint;
}

void expect_near_mat(const Mat3x4& g, const Mat3x4& c, float tol_t, const char* what, std::uint32_t tick,
                     std::uint32_t unit, std::uint32_t joint) {
  for (int i = 0; i < 12; ++i) {
    // The basis columns carry the joints' scale (the Fox's are ~100): bound them relatively.
    const float tol = i % 4 == 3 ? tol_t : kTol * std::max(1.0f, std::fabs(c.m[i]));
    ASSERT_NEAR(g.m[i], c.m[i], tol) << what << " tick " << tick << " unit " << unit << " joint " << joint << " m[" << i << "]";
  }
}

// skin = model x inverse_bind: the model's per-entry bounds propagate through the inverse bind
// matrix (whose entries are ~1/100 for the Fox, so skin entries are small differences of large
// products).
void expect_near_skin(const Mat3x4& g, const Mat3x4& c, const Mat3x4& model, const Mat3x4& inverse_bind, float tol_t,
                      std::uint32_t tick, std::uint32_t unit, std::uint32_t joint) {
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 4; ++col) {
      float tol = col == 3 ? tol_t : 0.0f;
      for (int k = 0; k < 3; ++k)
        tol += kTol * std::max(1.0f, std::fabs(model.m[r * 4 + k])) * std::fabs(inverse_bind.m[k * 4 + col]);
      tol = std::max(tol, kTol);
      ASSERT_NEAR(g.m[r * 4 + col], c.m[r * 4 + col], tol)
          << "skin tick " << tick << " unit " << unit << " joint " << joint << " m[" << r * 4 + col << "]";
    }
  }
}

// D4: where the GPU's results are not the CPU's bits (poses still within the tolerances above).
// Local poses are compared as bytes; model and skinning matrices as values (their zeros may
// differ in sign: the separate hierarchy pass and the CPU's wide kernel multiply a root's
// identity parent differently).
struct BitParity {
  std::uint64_t local = 0, matrices = 0, compared = 0;
};

// D4: the pose passes give the CPU's bits on every device.
void expect_same_bits(const BitParity& bits) {
  EXPECT_GT(bits.compared, 0u);
  EXPECT_EQ(bits.local, 0u) << "of " << bits.compared << " local poses differ from the CPU's bits (D4)";
  EXPECT_EQ(bits.matrices, 0u) << "of " << bits.compared << " model / skinning matrices differ from the CPU's (D4)";
}

bool same_values(const Mat3x4& a, const Mat3x4& b) {
  for (int k = 0; k < 12; ++k)
    if (!(a.m[k] == b.m[k])) return false;
  return true;
}

// dense64's skeleton and clips, baked (pose_workloads.cpp); null, with the baker's messages as a
// test failure, where baking fails.
std::shared_ptr<BakedRig> baked_dense64() {
  Rig source = workloads::dense64_rig();
  Diagnostics diag;
  auto rig = std::make_shared<BakedRig>();
  if (!bake_skeleton_and_clips(source, *rig, diag)) {
    ADD_FAILURE() << diag.to_string();
    return nullptr;
  }
  return rig;
}

struct FusedForm {
  bool one_override_layer = false;
  std::uint32_t segment_groups = 0;
  bool segment_per_contributor = false;
  std::uint32_t channel_modes = 0;  // the sampling pipelines' kChannelModes and kChannelLoop
  bool channel_loop = false;
  bool one_layer_pass = false;  // pose_one_layer.comp in the fused pass's place
  std::uint32_t local_size = 0;  // invocations per workgroup of the fused or one-layer pass
  bool list_matrices = false;    // the read units' matrices by pose_fused.comp over their list
  std::uint32_t property_modes = 0;  // the one-layer pass's modes per property (0 where not run)
};

// Runs `ticks` ticks on both backends from the same state and compares every unit each tick.
// `passes`: the GPU's pose pass form (kFused also on lavapipe, where kAuto picks kSeparate).
void run_parity(vk::VulkanContext& ctx, std::shared_ptr<const BakedRig> rig, std::uint32_t units, std::uint32_t ticks,
                std::uint32_t seed, float metres_per_unit, vk::PosePasses passes, FusedForm* form = nullptr,
                BitParity* bits = nullptr) {
  ASSERT_TRUE(rig);
  const float tol_t = kTolMetres / metres_per_unit;
  float max_time = 0.0f;
  for (const BakedClip& c : rig->clips) max_time = std::max(max_time, c.start_time + c.duration);
  RigInstances cpu = make_instances(rig, units);
  auto created = vk::GpuPoseEvaluator::create(ctx, rig, units, passes);
  ASSERT_TRUE(created.ok()) << created.status().message;
  vk::GpuPoseEvaluator& gpu = *created.value();
  if (form != nullptr)
    *form = {gpu.one_override_layer(), gpu.segment_groups(), gpu.segment_per_contributor(), gpu.channel_modes(),
             gpu.channel_loop(), gpu.one_layer_pass(), gpu.fused_local_size(), gpu.list_matrices_pass(),
             gpu.one_layer_property_modes()};
  ASSERT_TRUE(gpu.upload_state(cpu.local_poses, cpu.frozen_poses).ok());
  std::vector<std::uint32_t> all(units);
  for (std::uint32_t u = 0; u < units; ++u) all[u] = u;
  cpu::PoseScratch scratch;
  std::mt19937 rng(seed);
  const std::uint32_t joints = rig->joint_count();
  for (std::uint32_t tick = 0; tick < ticks; ++tick) {
    random_inputs(cpu, rng, max_time);
    const vk::VkStatus s = gpu.evaluate(cpu.contributors, cpu.pose_requests, all);
    ASSERT_TRUE(s.ok()) << s.message;
    cpu::evaluate_poses(cpu, 0, units, scratch);
    for (std::uint32_t u = 0; u < units; ++u) {
      for (std::uint32_t j = 0; j < joints; ++j) {
        const std::size_t at = std::size_t{u} * joints + j;
        expect_near_pose(gpu.local(u)[j], cpu.local_poses[at], tol_t, tick, u, j);
        if (bits != nullptr) {
          ++bits->compared;
          bits->local += std::memcmp(&gpu.local(u)[j], &cpu.local_poses[at], sizeof(PoseTransform)) != 0;
          bits->matrices += !same_values(gpu.model(u)[j], cpu.model_poses[at]) || !same_values(gpu.skin(u)[j], cpu.skinning[at]);
        }
        expect_near_mat(gpu.model(u)[j], cpu.model_poses[at], tol_t, "model", tick, u, j);
        expect_near_skin(gpu.skin(u)[j], cpu.skinning[at], cpu.model_poses[at], rig->inverse_bind[j], tol_t, tick, u, j);
      }
      const std::size_t floats = rig->float_curve_names.size();
      ASSERT_EQ(gpu.float_curves(u).size(), floats);
      for (std::size_t i = 0; i < floats; ++i) {
        const float c = cpu.float_curves[u * floats + i];
        ASSERT_NEAR(gpu.float_curves(u)[i], c, kTol * std::max(1.0f, std::fabs(c)))
            << "float curve " << rig->float_curve_names[i] << " tick " << tick << " unit " << u;
      }
    }
    // No re-sync: the GPU's own persistent local and frozen poses feed the next tick (L6, I6).
  }
}

TEST_F(VulkanTest, PoseParityWithCpuOnFox) {
  for (vk::PosePasses passes : {vk::PosePasses::kSeparate, vk::PosePasses::kFused}) {
    SCOPED_TRACE(passes == vk::PosePasses::kFused ? "fused" : "separate");
    std::mt19937 rng(11);
    FusedForm form;
    run_parity(*ctx_, fox_rig(rng), 500, 5, 21, /*metres_per_unit=*/0.01f, passes, &form);
    if (passes == vk::PosePasses::kFused) {  // three layers, the general form, with the segments pass
      EXPECT_FALSE(form.one_override_layer);
      EXPECT_GT(form.segment_groups, 0u);
    }
  }
}

TEST_F(VulkanTest, PoseParityWithCpuOnAuthoredRig) {
  std::mt19937 rng(12);
  auto rig = authored_rig(rng);
  ASSERT_TRUE(rig);
  ASSERT_EQ(rig->float_curve_names.size(), 3u) << "the float curves are part of the comparison";
  for (vk::PosePasses passes : {vk::PosePasses::kSeparate, vk::PosePasses::kFused}) {
    SCOPED_TRACE(passes == vk::PosePasses::kFused ? "fused" : "separate");
    FusedForm form;
    run_parity(*ctx_, rig, 800, 5, 22, /*metres_per_unit=*/1.0f, passes, &form);
    if (passes == vk::PosePasses::kFused) {
      EXPECT_FALSE(form.one_override_layer);
    }
  }
}

// K5: the same authored rig with weighted tangents, which the bake turns into more, crowded
// Hermite keys (and finer K2 time buckets): the GPU reads the same buffers, so they agree.
TEST_F(VulkanTest, K5_PoseParityWithCpuOnWeightedAuthoredRig) {
  std::mt19937 rng_plain(12), rng_weighted(12);
  auto plain = authored_rig(rng_plain);
  auto rig = authored_rig(rng_weighted, /*weighted=*/true);
  ASSERT_TRUE(plain && rig);
  EXPECT_GT(rig->key_times.size(), plain->key_times.size() + 100) << "the weighted segments were resampled";
  EXPECT_LE(plain->buckets.size(), plain->key_times.size()) << "its keys and jumps: at most one bucket per key";
  EXPECT_GT(rig->buckets.size(), rig->key_times.size()) << "some time group got finer buckets";
  run_parity(*ctx_, rig, 400, 5, 23, /*metres_per_unit=*/1.0f, vk::PosePasses::kFused, nullptr);
}

// Replaces a rig's layers with one override layer of 3 slots, without mask or frozen pose: the
// form pose_fused.comp specializes (kOneOverrideLayer in pose_sample_blend.glsl).
void use_one_override_layer(BakedRig& rig) {
  rig.layers = {layer(LAYER_OVERRIDE, PC_NONE, 3)};
  rig.mask_weights.clear();
  rig.contributors_per_unit = 3;
  rig.needs_frozen_pose = false;
}

// The fused pass's one-override-layer form against the CPU, with the segments pass and with each
// joint locating its own segments. random_inputs gives 0 to 4 contributors (clamped to 3: odd
// counts, none), write defaults, and weights summing above, at and below 1 (default fill); the
// authored rig's clips leave joints and properties unanimated (L6: last tick's pose passes
// through) and use every interpolation (step, linear, Hermite, slerp).
// With the segments pass the Fox's clips (one time group each) get pose_one_layer.comp, and
// pose_fused.comp with POSECAST_GPU_POSE_ONE_LAYER=0. The one-layer pass runs in workgroups of
// the device's fitted size (96: 4 Fox units), of 24 (one unit, the fit to lavapipe's 8-wide
// subgroups), of 64 (2 units and 16 idle lanes, which the pass's unit mapping skips) and of 40 (one
// unit and 16 idle lanes, which wrote the next unit's first joints while one unit a workgroup
// meant every lane's; the authored rig's 20 joints at 24 do so in pose_fused.comp),
// the read units' matrices from the hierarchy and skinning passes and from pose_fused.comp over
// their list (every unit is read here), and with each property's channel modes compiled in (the
// Fox: Hermite translations, slerp rotations, constant scales) or the rig's modes for all three
// (POSECAST_GPU_POSE_PROPERTY_MODES=0).
TEST_F(VulkanTest, FusedPoseOfOneOverrideLayerMatchesTheCpu) {
  struct Form {
    const char* what;
    bool one_layer;
    const char* local_size;  // POSECAST_GPU_POSE_LOCAL_SIZE, nullptr: the fitted size
    bool list_matrices;
    bool property_modes = true;  // false: POSECAST_GPU_POSE_PROPERTY_MODES=0
  };
  for (bool segments : {true, false}) {
    SCOPED_TRACE(segments ? "segments pass" : "joints locate");
    test::ScopedEnv env("POSECAST_GPU_POSE_SEGMENTS", "0", !segments);
    for (const Form f : {Form{"one-layer pass where it applies", true, nullptr, false},
                         Form{"one-layer pass of 24 invocations, matrices over the list", true, "24", true},
                         Form{"one-layer pass of 64 invocations: 2 units, 16 lanes idle", true, "64", false},
                         Form{"one-layer pass of 40 invocations: 1 unit, 16 lanes idle", true, "40", false},
                         Form{"one-layer pass, the rig's modes for every property", true, nullptr, false, false},
                         Form{"fused pass", false, nullptr, false}}) {
      SCOPED_TRACE(f.what);
      const bool one_layer = f.one_layer;
      test::ScopedEnv pass("POSECAST_GPU_POSE_ONE_LAYER", "0", !one_layer);
      test::ScopedEnv size("POSECAST_GPU_POSE_LOCAL_SIZE", f.local_size != nullptr ? f.local_size : "", f.local_size != nullptr);
      test::ScopedEnv list("POSECAST_GPU_POSE_LIST_MATRICES", f.list_matrices ? "1" : "0");
      test::ScopedEnv modes("POSECAST_GPU_POSE_PROPERTY_MODES", "0", !f.property_modes);
      std::mt19937 rng(31);
      for (bool fox : {true, false}) {
        SCOPED_TRACE(fox ? "Fox" : "authored");
        std::shared_ptr<BakedRig> rig = fox ? fox_rig(rng) : authored_rig(rng);
        ASSERT_TRUE(rig);
        use_one_override_layer(*rig);
        FusedForm form;
        BitParity bits;
        run_parity(*ctx_, rig, 400, 6, fox ? 41u : 42u, fox ? 0.01f : 1.0f, vk::PosePasses::kFused, &form, &bits);
        expect_same_bits(bits);
        EXPECT_TRUE(form.one_override_layer);
        EXPECT_EQ(form.segment_groups > 0, segments);
        // The Fox's clips have one time group each; the authored rig's several.
        EXPECT_EQ(form.segment_per_contributor, segments && fox);
        EXPECT_EQ(form.one_layer_pass, segments && fox && one_layer);
        EXPECT_EQ(form.list_matrices, form.one_layer_pass && f.list_matrices);
        if (fox && f.local_size != nullptr) {
          EXPECT_EQ(form.local_size, std::strtoul(f.local_size, nullptr, 10));
        }
        if (form.one_layer_pass) {
          // The Fox's clips: Hermite translations (bits 0-1: 1), slerp rotations (bits 2-3: 2),
          // no animated scale (bits 4-5: 0); with the form off, the rig's modes (3) for each.
          EXPECT_EQ(form.property_modes, f.property_modes ? 0x09u : 0x3Fu);
        } else {
          EXPECT_EQ(form.property_modes, 0u);
        }
      }
    }
  }
}

// dense64's clips have one time group each (every joint's keys at the same times), so the fused
// pass loads each contributor's segment once instead of once per channel (kOneSegmentGroup), and
// pose_one_layer.comp takes its place (a joint's channel records from one joint_channels word),
// with each property's channel modes compiled in (POSECAST_GPU_POSE_PROPERTY_MODES=1) and the
// rig's for all three (=0); against the CPU in those forms, in pose_fused.comp's with 64-bit
// stores of the local pose (POSECAST_GPU_POSE_ONE_LAYER=0), and without either
// (POSECAST_GPU_POSE_HOIST=0, POSECAST_GPU_POSE_STORE64=0).
TEST_F(VulkanTest, FusedPoseWithOneSegmentPerContributorMatchesTheCpu) {
  std::shared_ptr<BakedRig> rig = baked_dense64();
  ASSERT_TRUE(rig);
  use_one_override_layer(*rig);
  const bool cpu_device = ctx_->info().type == VK_PHYSICAL_DEVICE_TYPE_CPU;
  struct Form {
    const char* what;
    bool hoist, one_layer;
    const char* property_modes;  // POSECAST_GPU_POSE_PROPERTY_MODES, nullptr: the device's default
  };
  for (const Form f : {Form{"pose_one_layer.comp", true, true, nullptr},
                       Form{"pose_one_layer.comp, each property's modes", true, true, "1"},
                       Form{"pose_one_layer.comp, the rig's modes for every property", true, true, "0"},
                       Form{"pose_fused.comp, segment per contributor", true, false, nullptr},
                       Form{"pose_fused.comp, segment per channel", false, false, nullptr}}) {
    SCOPED_TRACE(f.what);
    // The read units' matrices after the one-layer pass by pose_fused.comp over their list.
    test::ScopedEnv list("POSECAST_GPU_POSE_LIST_MATRICES", "1");
    test::ScopedEnv env("POSECAST_GPU_POSE_HOIST", "0", !f.hoist);
    test::ScopedEnv stores("POSECAST_GPU_POSE_STORE64", "0", !f.hoist);
    test::ScopedEnv pass("POSECAST_GPU_POSE_ONE_LAYER", "0", !f.one_layer);
    test::ScopedEnv modes("POSECAST_GPU_POSE_PROPERTY_MODES", f.property_modes != nullptr ? f.property_modes : "",
                          f.property_modes != nullptr);
    FusedForm form;
    BitParity bits;
    run_parity(*ctx_, rig, 300, 6, 43u, 1.0f, vk::PosePasses::kFused, &form, &bits);
    expect_same_bits(bits);
    EXPECT_TRUE(form.one_override_layer);
    EXPECT_EQ(form.segment_groups, 1u);
    EXPECT_EQ(form.segment_per_contributor, f.hoist);
    EXPECT_EQ(form.one_layer_pass, f.one_layer);
    EXPECT_EQ(form.list_matrices, f.one_layer);
    // dense64's own modes: Hermite translations and rotations, constant scales (0x05). By
    // default on CPU devices; on GPUs a rig of one mode keeps it for every property (0x15),
    // measured faster on an H100.
    const bool own = f.property_modes != nullptr ? f.property_modes[0] == '1' : cpu_device;
    EXPECT_EQ(form.property_modes, !f.one_layer ? 0u : own ? 0x05u : 0x15u);
  }
}

// PosePasses::kAuto: the fused passes on GPUs; on CPU devices (lavapipe), where pose_fused.comp's
// barriers cost more than they save, only where the one-layer pass (no barriers) takes its place,
// else the separate passes.
TEST_F(VulkanTest, AutoPassesTakeTheOneLayerPassOnCpuDevicesWhereItApplies) {
  const bool cpu_device = ctx_->info().type == VK_PHYSICAL_DEVICE_TYPE_CPU;
  std::shared_ptr<BakedRig> dense = baked_dense64();
  ASSERT_TRUE(dense);
  use_one_override_layer(*dense);
  std::mt19937 rng(71);
  std::shared_ptr<BakedRig> authored = authored_rig(rng);  // clips of several time groups
  ASSERT_TRUE(authored);
  use_one_override_layer(*authored);
  auto one = vk::GpuPoseEvaluator::create(*ctx_, dense, 8);
  ASSERT_TRUE(one.ok()) << one.status().message;
  EXPECT_TRUE(one.value()->fused());
  EXPECT_TRUE(one.value()->one_layer_pass());
  // Its read units' matrices: pose_fused.comp over their list on GPUs, the hierarchy and skinning
  // passes on CPU devices (barriers).
  EXPECT_EQ(one.value()->list_matrices_pass(), !cpu_device);
  {
    test::ScopedEnv off("POSECAST_GPU_POSE_ONE_LAYER", "0");
    auto fused = vk::GpuPoseEvaluator::create(*ctx_, dense, 8);
    ASSERT_TRUE(fused.ok()) << fused.status().message;
    EXPECT_EQ(fused.value()->fused(), !cpu_device);
    EXPECT_FALSE(fused.value()->one_layer_pass());
  }
  auto other = vk::GpuPoseEvaluator::create(*ctx_, authored, 8);
  ASSERT_TRUE(other.ok()) << other.status().message;
  EXPECT_EQ(other.value()->fused(), !cpu_device);
  EXPECT_FALSE(other.value()->one_layer_pass());
  EXPECT_EQ(other.value()->segment_groups() > 0, !cpu_device);  // the separate passes locate per joint
}

// A rig whose channel records do not fit joint_channels' word keeps pose_fused.comp: here the
// root's translation of the first clip carries the rotation flag (normalized, as the CPU does:
// K7), which the word derives from the slot. It must then match the CPU through `channels`.
TEST_F(VulkanTest, OneLayerPassNeedsChannelRecordsThatPack) {
  std::shared_ptr<BakedRig> rig = baked_dense64();
  ASSERT_TRUE(rig);
  use_one_override_layer(*rig);
  BakedChannel& root_t = rig->channels[rig->clips[0].first_channel + CHANNEL_SLOT_TRANSLATION];
  ASSERT_EQ(root_t.mode, CHANNEL_MODE_HERMITE);
  root_t.flags |= CHANNEL_FLAG_ROTATION;
  FusedForm form;
  BitParity bits;
  run_parity(*ctx_, rig, 200, 6, 44u, 1.0f, vk::PosePasses::kFused, &form, &bits);
  expect_same_bits(bits);
  EXPECT_TRUE(form.one_override_layer);
  EXPECT_TRUE(form.segment_per_contributor);
  EXPECT_FALSE(form.one_layer_pass);
}

// D4 (bit-identical poses between CPU and GPU): the pose shaders make the CPU's operations in the
// CPU's order (pose_math.glsl transcribes pose_math.h), and only operations that every device
// rounds alike (+, -, * and integer operations: D2's inv_sqrt, no `/` or sqrt), so on every device
// every local pose is the CPU's bit for bit and every model and skinning matrix the CPU's value,
// in every pass form. Until 2026-12-25 the normalization took the built-in `/` and sqrt, which
// NVIDIA does not round correctly (this test ran on lavapipe only); until 2026-12-23 it divided
// four times where the CPU multiplies by one reciprocal (42,927 of 60,000 of the Fox's local
// poses here then differed in their last bits, within the tolerances above).
TEST_F(VulkanTest, D4_PosesAreTheCpusBitForBit) {
  auto check = [&](const char* what, std::shared_ptr<const BakedRig> rig, float metres_per_unit, vk::PosePasses passes) {
    SCOPED_TRACE(what);
    BitParity bits;
    run_parity(*ctx_, std::move(rig), 200, 5, 51, metres_per_unit, passes, nullptr, &bits);
    EXPECT_GT(bits.compared, 0u);
    EXPECT_EQ(bits.local, 0u) << "of " << bits.compared << " local poses";
    EXPECT_EQ(bits.matrices, 0u) << "of " << bits.compared << " model / skinning matrices";
  };
  std::mt19937 rng(52);
  for (vk::PosePasses passes : {vk::PosePasses::kSeparate, vk::PosePasses::kFused}) {
    const bool fused = passes == vk::PosePasses::kFused;
    check(fused ? "Fox, fused" : "Fox, separate", fox_rig(rng), 0.01f, passes);
    check(fused ? "authored, fused" : "authored, separate", authored_rig(rng), 1.0f, passes);
  }
  check("weighted authored", authored_rig(rng, /*weighted=*/true), 1.0f, vk::PosePasses::kFused);
  std::shared_ptr<BakedRig> one = authored_rig(rng);
  ASSERT_TRUE(one);
  use_one_override_layer(*one);
  check("authored, one override layer", one, 1.0f, vk::PosePasses::kFused);
  std::shared_ptr<BakedRig> dense = baked_dense64();
  ASSERT_TRUE(dense);
  use_one_override_layer(*dense);
  check("dense64, one override layer", dense, 1.0f, vk::PosePasses::kFused);
}

// The sampling pipelines' forms (pose_sample_blend.glsl): the animated channel modes compiled in
// (kChannelModes) and a contributor's three properties through one channel evaluation in a loop
// (kChannelLoop), both by default on CPU devices only, POSECAST_GPU_POSE_CHANNEL_MODES and
// POSECAST_GPU_POSE_CHANNEL_LOOP either way on any. Every form gives the CPU's bits (D4, as
// above), fused and separate, on rigs of Hermite keys only (dense64), of slerp keys only (the Fox,
// its three Hermite channels made constant) and of both (the authored rig).
TEST_F(VulkanTest, D4_EverySamplingFormGivesTheCpusBits) {
  std::mt19937 rng(61);
  std::shared_ptr<BakedRig> dense = baked_dense64();
  ASSERT_TRUE(dense);
  std::shared_ptr<BakedRig> slerp = fox_rig(rng);
  ASSERT_TRUE(slerp);
  for (BakedChannel& ch : slerp->channels)
    if (ch.mode == CHANNEL_MODE_HERMITE) ch.mode = CHANNEL_MODE_CONSTANT;  // its first key's a: a constant
  struct Case {
    const char* what;
    std::shared_ptr<BakedRig> rig;
    float metres_per_unit;
    std::uint32_t modes;  // the rig's animated channel modes
  };
  const Case cases[] = {{"dense64", dense, 1.0f, 1u}, {"Fox, slerp only", slerp, 0.01f, 2u},
                        {"authored", authored_rig(rng), 1.0f, 3u}};
  for (const Case& c : cases) {
    ASSERT_TRUE(c.rig);
    for (bool modes : {true, false}) {
      for (bool loop : {true, false}) {
        test::ScopedEnv m("POSECAST_GPU_POSE_CHANNEL_MODES", modes ? "1" : "0");
        test::ScopedEnv l("POSECAST_GPU_POSE_CHANNEL_LOOP", loop ? "1" : "0");
        for (int form_index = 0; form_index < 3; ++form_index) {
          // Separate passes; fused by default (pose_one_layer.comp where the rig allows it);
          // pose_fused.comp (POSECAST_GPU_POSE_ONE_LAYER=0).
          const char* form_names[] = {", separate", ", fused (default)", ", pose_fused.comp"};
          const vk::PosePasses passes = form_index == 0 ? vk::PosePasses::kSeparate : vk::PosePasses::kFused;
          test::ScopedEnv o("POSECAST_GPU_POSE_ONE_LAYER", "0", form_index == 2);
          SCOPED_TRACE(std::string(c.what) + (modes ? ", modes compiled in" : ", every mode") +
                       (loop ? ", channel loop" : ", unrolled") + form_names[form_index]);
          FusedForm form;
          BitParity bits;
          run_parity(*ctx_, c.rig, 64, 3, 62, c.metres_per_unit, passes, &form, &bits);
          EXPECT_EQ(form.channel_modes, modes ? c.modes : 3u);
          EXPECT_EQ(form.channel_loop, loop);
          EXPECT_EQ(form.one_layer_pass, form_index == 1 && form.one_override_layer && form.segment_per_contributor);
          // Each property's modes are among the rig's.
          if (form.one_layer_pass) {
            EXPECT_EQ(form.property_modes & ~(c.modes * 0x15u), 0u);
          }
          EXPECT_GT(bits.compared, 0u);
          EXPECT_EQ(bits.local, 0u) << "of " << bits.compared << " local poses";
          EXPECT_EQ(bits.matrices, 0u) << "of " << bits.compared << " model / skinning matrices";
        }
      }
    }
  }
}

// The defaults: the specialized forms on CPU devices (measured faster on lavapipe), the general
// unrolled form on GPUs (the loop measured slower on an H200, the modes no faster).
TEST_F(VulkanTest, SamplingFormsAreSpecializedByDefaultOnCpuDevicesOnly) {
  std::shared_ptr<BakedRig> dense = baked_dense64();
  ASSERT_TRUE(dense);
  auto gpu = vk::GpuPoseEvaluator::create(*ctx_, dense, 4);
  ASSERT_TRUE(gpu.ok()) << gpu.status().message;
  const bool cpu_device = ctx_->info().type == VK_PHYSICAL_DEVICE_TYPE_CPU;
  EXPECT_EQ(gpu.value()->channel_modes(), cpu_device ? 1u : 3u);
  EXPECT_EQ(gpu.value()->channel_loop(), cpu_device);
}

}  // namespace
}  // namespace posecast
