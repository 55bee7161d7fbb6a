// Small rigs built in code for tests: a 3-joint chain with two 1-second clips and a
// controller A <-> B on a bool "go", plus a float "speed" speed multiplier.
#pragma once

#include <cmath>

#include "core/asset/rig.h"

namespace posecast::test {

inline Clip make_swing_clip(const std::string& name, float angle, float duration = 1.0f) {
  Clip c;
  c.name = name;
  c.duration = duration;
  c.loop = true;
  for (const char* joint : {"root", "mid", "tip"}) {
    JointTrack t;
    t.joint_name = joint;
    t.rotation.interpolation = Interpolation::kLinear;
    for (int k = 0; k <= 4; ++k) {
      const float time = duration * static_cast<float>(k) / 4.0f;
      const float a = angle * std::sin(6.2831853f * static_cast<float>(k) / 4.0f) * 0.5f;
      Key key;
      key.time = time;
      key.value = {0.0f, std::sin(a), 0.0f, std::cos(a)};  // x,y,z,w about Y
      t.rotation.keys.push_back(key);
    }
    if (std::string(joint) == "root") {
      t.translation.interpolation = Interpolation::kLinear;
      for (int k = 0; k <= 1; ++k) {
        Key key;
        key.time = duration * static_cast<float>(k);
        key.value = {0.0f, 0.0f, static_cast<float>(k), 0.0f};
        t.translation.keys.push_back(key);
      }
    }
    c.tracks.push_back(t);
  }
  return c;
}

inline Rig make_chain_rig() {
  Rig rig;
  rig.name = "chain";
  rig.skeleton.name = "chain";
  rig.skeleton.joint_names = {"root", "mid", "tip"};
  rig.skeleton.parents = {-1, 0, 1};
  rig.skeleton.bind_pose.resize(3);
  rig.skeleton.bind_pose[1].translation = {0.0f, 1.0f, 0.0f};
  rig.skeleton.bind_pose[2].translation = {0.0f, 1.0f, 0.0f};
  rig.skeleton.inverse_bind.assign(3, glm::mat4(1.0f));
  rig.clips.push_back(make_swing_clip("swingA", 0.6f));
  rig.clips.push_back(make_swing_clip("swingB", -0.9f, 0.5f));

  Controller& c = rig.controller;
  c.name = "chain";
  c.parameters.push_back({"go", ParameterType::kBool});
  Parameter speed{"speed", ParameterType::kFloat};
  speed.default_float = 1.0f;
  c.parameters.push_back(speed);
  c.parameters.push_back({"hit", ParameterType::kTrigger});
  Layer base;
  base.name = "Base Layer";
  State a;
  a.name = "A";
  a.motion.clip = "swingA";
  a.speed_parameter = "speed";
  State b;
  b.name = "B";
  b.motion.clip = "swingB";
  StateTransition ab;
  ab.target = {TransitionTarget::Kind::kState, "B"};
  ab.conditions.push_back({ConditionMode::kIf, "go", 0.0f});
  ab.duration = 0.2f;
  a.transitions.push_back(ab);
  StateTransition ba;
  ba.target = {TransitionTarget::Kind::kState, "A"};
  ba.conditions.push_back({ConditionMode::kIfNot, "go", 0.0f});
  ba.duration = 0.3f;
  b.transitions.push_back(ba);
  base.state_machine.name = "Base Layer";
  base.state_machine.states = {a, b};
  base.state_machine.default_state = "A";
  StateTransition any_hit;
  any_hit.target = {TransitionTarget::Kind::kState, "B"};
  any_hit.conditions.push_back({ConditionMode::kIf, "hit", 0.0f});
  any_hit.duration = 0.1f;
  any_hit.can_transition_to_self = false;
  base.state_machine.any_state_transitions.push_back(any_hit);
  c.layers.push_back(base);
  return rig;
}

}  // namespace posecast::test
