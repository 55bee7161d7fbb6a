// Clip: the authoring description of an animation clip (what importers produce).
// Tracks are addressed by joint *name*; binding to a skeleton happens in bind_clip (binding.h).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <glm/glm.hpp>

namespace posecast {

// How the segment that starts at a key is interpolated.
enum class Interpolation : std::uint8_t {
  kStep,     // value of the left key until the next key (glTF STEP; Unity infinite slopes, K3)
  kLinear,   // translation/scale/float: lerp; rotation: slerp (glTF LINEAR)
  kHermite,  // cubic Hermite from in/out tangents, K4 (glTF CUBICSPLINE; Unity curves)
};

// One key of a channel. `value`, `in_tangent`, `out_tangent` use the first 3 (translation, scale,
// Euler) or 4 (quaternion x,y,z,w) components, or 1 (float curve). Tangents are slopes in units
// per second (Unity inSlope/outSlope; glTF CUBICSPLINE tangents, which are per second too).
struct Key {
  float time = 0.0f;  // seconds, clip-local
  glm::vec4 value{0.0f};
  glm::vec4 in_tangent{0.0f};
  glm::vec4 out_tangent{0.0f};
  // K5 weighted tangents (Unity keyframe serializedVersion 3): bit 1 = In, bit 2 = Out.
  std::uint8_t weighted_mode = 0;
  glm::vec4 in_weight{1.0f / 3.0f};
  glm::vec4 out_weight{1.0f / 3.0f};
};

struct Channel {
  Interpolation interpolation = Interpolation::kLinear;
  std::vector<Key> keys;  // sorted by time (validate_clip); equal times form a jump (K2)
  bool empty() const { return keys.empty(); }
};

// Animated channels of one joint. An empty channel means "not animated by this clip".
struct JointTrack {
  std::string joint_name;
  Channel translation;  // 3 components
  Channel rotation;     // quaternion x,y,z,w; evaluated component-wise then normalized (K7)
  Channel scale;        // 3 components
};

// A named float curve (Unity m_FloatCurves; blend shapes, material properties, custom curves).
struct FloatCurve {
  std::string name;  // "path/attribute"
  Channel curve;     // 1 component
};

// E1: an animation event. The payload fields are optional, as in Unity.
struct AnimationEvent {
  float time = 0.0f;  // seconds, clip-local
  std::string name;   // functionName
  std::optional<std::int32_t> int_value;
  std::optional<float> float_value;
  std::optional<std::string> string_value;
};

struct Clip {
  std::string name;
  float start_time = 0.0f;  // K9: sampling starts here
  float duration = 0.0f;    // K9: length in seconds (stop - start); 0 is treated as 1/sample_rate (S2)
  float sample_rate = 30.0f;
  bool loop = false;        // m_LoopTime (S7)
  float cycle_offset = 0.0f;  // clip-level cycle offset, added to the state's (16.7, our choice)
  // Additive reference pose (L5): the clip named here sampled at reference_time; default: this
  // clip at its start time.
  std::optional<std::string> additive_reference_clip;
  float additive_reference_time = 0.0f;

  std::vector<JointTrack> tracks;
  std::vector<FloatCurve> float_curves;
  std::vector<AnimationEvent> events;  // sorted by time
  std::string source;  // where it came from (file#animations[2]), for messages
};

class Diagnostics;
// Checks finite values, sorted key times, component counts and events inside the clip.
bool validate_clip(const Clip& c, const std::string& file, const std::string& location, Diagnostics& diag);

}  // namespace posecast
