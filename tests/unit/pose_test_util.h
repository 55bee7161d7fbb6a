// Small hand-made rigs and clips for the sampling, baking, hierarchy and pose-stage tests.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <gtest/gtest.h>

#include "core/asset/rig.h"
#include "core/bake/baked_rig.h"
#include "core/bake/clip_baker.h"
#include "core/base/diagnostics.h"

namespace posecast::test {

// A chain j0 <- j1 <- ... with bind translation (0,1,0) per joint (j0 at (1,2,3)).
inline Rig chain_rig(int joints) {
  Rig rig;
  rig.name = "chain";
  rig.skeleton.name = "chain";
  for (int j = 0; j < joints; ++j) {
    rig.skeleton.joint_names.push_back("j" + std::to_string(j));
    rig.skeleton.parents.push_back(j - 1);
    Transform t;
    t.translation = j == 0 ? glm::vec3(1, 2, 3) : glm::vec3(0, 1, 0);
    rig.skeleton.bind_pose.push_back(t);
    rig.skeleton.inverse_bind.push_back(glm::mat4(1.0f));
  }
  return rig;
}

inline Key key(float t, glm::vec4 v, glm::vec4 in = glm::vec4(0), glm::vec4 out = glm::vec4(0)) {
  Key k;
  k.time = t;
  k.value = v;
  k.in_tangent = in;
  k.out_tangent = out;
  return k;
}

inline Channel channel(Interpolation i, std::vector<Key> keys) {
  Channel c;
  c.interpolation = i;
  c.keys = std::move(keys);
  return c;
}

inline glm::vec4 axis_angle(glm::vec3 axis, float angle) {
  axis = glm::normalize(axis);
  const float s = std::sin(angle * 0.5f);
  return {axis.x * s, axis.y * s, axis.z * s, std::cos(angle * 0.5f)};
}

// A clip with a constant rotation about `axis` by `angle` on every listed joint.
inline Clip pose_clip(const std::string& name, const std::vector<std::string>& joints, glm::vec4 q,
                      glm::vec3 translation = glm::vec3(0)) {
  Clip c;
  c.name = name;
  c.duration = 1.0f;
  for (const std::string& j : joints) {
    JointTrack tr;
    tr.joint_name = j;
    tr.rotation = channel(Interpolation::kLinear, {key(0, q), key(1, q)});
    tr.translation = channel(Interpolation::kLinear, {key(0, glm::vec4(translation, 0)), key(1, glm::vec4(translation, 0))});
    c.tracks.push_back(tr);
  }
  return c;
}

inline BakedRig bake_or_fail(const Rig& rig, Diagnostics* diag_out = nullptr) {
  BakedRig b;
  Diagnostics d;
  const bool ok = bake_skeleton_and_clips(rig, b, d);
  if (diag_out) *diag_out = d;
  if (!ok) ADD_FAILURE() << d.to_string();
  return b;
}

}  // namespace posecast::test

#include <memory>

#include "core/runtime/world_data.h"

namespace posecast::test {

inline baked::BakedLayer make_layer(std::uint32_t blending, std::uint32_t max_contributors,
                                    std::uint32_t mask = baked::PC_NONE) {
  baked::BakedLayer l{};
  l.blending = blending;
  l.max_contributors = max_contributors;
  l.mask = mask;
  l.default_weight = 1.0f;
  l.synced_layer = baked::PC_NONE;
  return l;
}

// RigInstances sized for `units` units, local poses at bind, frozen poses allocated.
inline RigInstances make_instances(std::shared_ptr<BakedRig> rig, std::uint32_t units) {
  for (const auto& l : rig->layers) rig->contributors_per_unit += l.max_contributors;
  RigInstances r;
  r.rig = rig;
  r.unit_count = units;
  const std::uint32_t j = rig->joint_count(), l = static_cast<std::uint32_t>(rig->layers.size());
  r.contributors.resize(std::size_t{units} * rig->contributors_per_unit);
  r.pose_requests.resize(std::size_t{units} * l);
  r.frozen_poses.resize(std::size_t{units} * l * j);
  r.local_poses.resize(std::size_t{units} * j);
  r.model_poses.resize(std::size_t{units} * j);
  r.skinning.resize(std::size_t{units} * j);
  r.float_curves.resize(std::size_t{units} * rig->float_curve_names.size());
  for (std::uint32_t u = 0; u < units; ++u)
    for (std::uint32_t k = 0; k < j; ++k) {
      baked::PoseTransform& p = r.local_poses[std::size_t{u} * j + k];
      const baked::BakedJoint& b = rig->joints[k];
      for (int i = 0; i < 3; ++i) {
        p.t[i] = b.bind_t[i];
        p.s[i] = b.bind_s[i];
      }
      for (int i = 0; i < 4; ++i) p.r[i] = b.bind_r[i];
    }
  return r;
}

}  // namespace posecast::test
