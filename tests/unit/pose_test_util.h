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
