#include "core/workloads/pose_workloads.h"

#include <cmath>

#include "core/bake/clip_baker.h"
#include "core/import/gltf_importer.h"

namespace posecast::workloads {

namespace {

glm::vec4 axis_angle(glm::vec3 axis, float angle) {
  axis = glm::normalize(axis);
  const float s = std::sin(angle * 0.5f);
  return {axis.x * s, axis.y * s, axis.z * s, std::cos(angle * 0.5f)};
}

}  // namespace

Rig dense64_rig() {
  Rig rig;
  rig.name = "dense64";
  Skeleton& sk = rig.skeleton;
  sk.name = "dense64";
  constexpr int kChains = 7, kChainLength = 9;
  sk.joint_names.push_back("root");
  sk.parents.push_back(-1);
  for (int c = 0; c < kChains; ++c)
    for (int k = 0; k < kChainLength; ++k) {
      sk.joint_names.push_back("c" + std::to_string(c) + "_" + std::to_string(k));
      sk.parents.push_back(k == 0 ? 0 : static_cast<int>(sk.joint_names.size()) - 2);
    }
  const std::size_t n = sk.joint_names.size();  // 64
  for (std::size_t j = 0; j < n; ++j) {
    Transform t;
    const float fj = static_cast<float>(j);
    t.translation = j == 0 ? glm::vec3(0, 1, 0) : glm::vec3(0.1f * std::sin(fj), 0.2f, 0.1f * std::cos(fj));
    t.rotation = glm::quat(std::cos(0.05f * fj), 0.0f, std::sin(0.05f * fj), 0.0f);
    sk.bind_pose.push_back(t);
    glm::mat4 ib(1.0f);
    ib[3] = glm::vec4(-t.translation, 1.0f);
    sk.inverse_bind.push_back(ib);
  }
  for (int ci = 0; ci < 4; ++ci) {
    Clip clip;
    clip.name = "clip" + std::to_string(ci);
    clip.duration = 1.0f + static_cast<float>(ci) / 3.0f;  // 1, 1.33, 1.67, 2 s
    clip.loop = true;
    const int keys = static_cast<int>(std::lround(clip.duration * 30.0f)) + 1;
    const float w = 6.2831853f / clip.duration;  // one cycle per clip: loops seamlessly
    for (std::size_t j = 0; j < n; ++j) {
      JointTrack tr;
      tr.joint_name = sk.joint_names[j];
      tr.rotation.interpolation = Interpolation::kHermite;
      const float fj = static_cast<float>(j), fc = static_cast<float>(ci);
      const glm::vec3 axis(std::sin(fj + fc), std::cos(0.7f * fj), 0.5f + 0.3f * std::sin(fc));
      const float amp = 0.3f + 0.02f * fj, phase = 0.1f * fj + fc;
      for (int k = 0; k < keys; ++k) {
        const float t = clip.duration * static_cast<float>(k) / static_cast<float>(keys - 1);
        // Hermite keys sampled from a smooth rotation; tangents by central differences.
        auto q_at = [&](float x) { return axis_angle(axis, amp * std::sin(w * x + phase)); };
        const float h = 1e-3f;
        Key key;
        key.time = t;
        key.value = q_at(t);
        key.in_tangent = key.out_tangent = (q_at(t + h) - q_at(t - h)) / (2.0f * h);
        tr.rotation.keys.push_back(key);
        if (j == 0) {
          Key tk;
          tk.time = t;
          tk.value = glm::vec4(0.2f * std::sin(w * t), 1.0f + 0.05f * std::cos(2.0f * w * t), 0.3f * t, 0.0f);
          tk.in_tangent = tk.out_tangent =
              glm::vec4(0.2f * w * std::cos(w * t), -0.1f * w * std::sin(2.0f * w * t), 0.3f, 0.0f);
          tr.translation.interpolation = Interpolation::kHermite;
          tr.translation.keys.push_back(tk);
        }
      }
      clip.tracks.push_back(std::move(tr));
    }
    rig.clips.push_back(std::move(clip));
  }
  return rig;
}

bool fox_rig(const std::string& gltf_path, Rig& out, Diagnostics& diag) {
  GltfAsset asset;
  if (!import_gltf(gltf_path, GltfImportOptions{}, asset, diag)) return false;
  out = Rig{};
  out.name = "fox";
  out.skeleton = std::move(asset.skeleton);
  out.clips = std::move(asset.clips);
  for (Clip& c : out.clips) c.loop = true;
  out.manifest_path = gltf_path;
  return true;
}

std::shared_ptr<BakedRig> bake_pose_rig(const Rig& rig, Diagnostics& diag) {
  auto b = std::make_shared<BakedRig>();
  b->name = rig.name;
  if (!bake_skeleton_and_clips(rig, *b, diag)) return nullptr;
  if (b->clips.empty()) {
    diag.error(rig.manifest_path, "clips", "the workload needs at least one clip");
    return nullptr;
  }
  baked::BakedLayer layer{};
  layer.blending = baked::LAYER_OVERRIDE;
  layer.mask = baked::PC_NONE;
  layer.synced_layer = baked::PC_NONE;
  layer.root_machine = baked::PC_NONE;
  layer.default_weight = 1.0f;
  layer.max_contributors = 2;
  layer.name_id = static_cast<std::uint32_t>(b->strings.size());
  b->strings.push_back("Base Layer");
  b->layers.push_back(layer);
  b->contributors_per_unit = 2;
  return b;
}

RigInstances make_instances(std::shared_ptr<const BakedRig> rig, std::uint32_t units) {
  RigInstances r;
  r.rig = rig;
  r.unit_count = units;
  const std::size_t j = rig->joint_count(), l = rig->layers.size();
  r.contributors.resize(units * std::size_t{rig->contributors_per_unit});
  r.pose_requests.resize(units * l);
  r.layer_states.resize(units * l);
  r.local_poses.resize(units * j);
  r.model_poses.resize(units * j);
  r.skinning.resize(units * j);
  r.float_curves.resize(units * rig->float_curve_names.size());
  r.root_transforms.resize(units);
  for (std::size_t u = 0; u < units; ++u)
    for (std::size_t k = 0; k < j; ++k) {
      baked::PoseTransform& p = r.local_poses[u * j + k];
      const baked::BakedJoint& b = rig->joints[k];
      for (int i = 0; i < 3; ++i) {
        p.t[i] = b.bind_t[i];
        p.s[i] = b.bind_s[i];
      }
      for (int i = 0; i < 4; ++i) p.r[i] = b.bind_r[i];
    }
  return r;
}

void fill_contributors(RigInstances& r, std::uint32_t begin, std::uint32_t end, float seconds) {
  const BakedRig& rig = *r.rig;
  const std::uint32_t clips = static_cast<std::uint32_t>(rig.clips.size());
  const std::uint32_t per_unit = rig.contributors_per_unit;
  for (std::uint32_t u = begin; u < end; ++u) {
    const float phase = 0.37f * static_cast<float>(u);
    const float w = 0.5f + 0.5f * std::sin(0.5f * seconds + phase);
    const std::uint32_t c0 = u % clips, c1 = (u + 1) % clips;
    auto local_time = [&](std::uint32_t c) {
      const baked::BakedClip& bc = rig.clips[c];
      const float x = (seconds + phase) * bc.inv_duration;
      return bc.start_time + (x - std::floor(x)) * bc.duration;  // looped (S7)
    };
    baked::Contributor* out = &r.contributors[std::size_t{u} * per_unit];
    out[0] = {c0, local_time(c0), 1.0f - w, baked::CONTRIB_WRITE_DEFAULTS};
    out[1] = {c1, local_time(c1), w, baked::CONTRIB_WRITE_DEFAULTS};
    r.pose_requests[std::size_t{u} * rig.layers.size()] = {2u, 0.0f, 0u, 1.0f};
  }
}

}  // namespace posecast::workloads
