// AnimationClip (class 74) -> posecast::Clip. Internal to the Unity importer (tests use it too).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "core/asset/clip.h"
#include "core/base/diagnostics.h"
#include "core/import/unity/unity_import.h"
#include "core/import/unity/unity_yaml.h"

namespace posecast::unity {

struct ClipReadResult {
  Clip clip;
  std::vector<std::string> track_paths;  // per clip.tracks: the Unity transform path
  bool has_additive_reference = false;   // m_HasAdditiveReferencePose
  Ref additive_reference;                // m_AdditiveReferencePoseClip (null = the clip itself)
  std::vector<std::string> ignored;      // "what: why"
  double euler_max_error_rad = 0.0;      // worst angular error of the Euler resampling
};

bool read_clip(const Object& o, const std::string& file, const UnityImportOptions& options, ClipReadResult& out,
               Diagnostics& diag);

// One key of an m_EulerCurves curve (degrees), per component.
struct EulerKey {
  double time = 0.0;
  std::array<double, 3> value{}, in_slope{}, out_slope{};
  int weighted_mode = 0;  // 1 In, 2 Out
  std::array<double, 3> in_weight{1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0}, out_weight{1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0};
};

// Unity's Euler -> quaternion for m_RotationOrder `order` (0 XYZ .. 5 ZYX, 4 = Unity default
// Z, X, Y: q = qY * qX * qZ), degrees in, (x, y, z, w) out.
std::array<double, 4> euler_to_quaternion(const std::array<double, 3>& degrees, int order);

// Evaluates one component of an Euler curve at time t per K2-K5 (returns the value).
double evaluate_euler(const std::vector<EulerKey>& keys, int component, double t);

// Resamples an Euler curve into a quaternion Hermite channel whose component-wise Hermite +
// normalize evaluation (K4, K7) stays within `max_error_rad` of the exact rotation of the Euler
// curve (K8) everywhere; stepped segments (K3) stay stepped. `achieved` = worst error measured.
// False if `order` is unknown or the bound cannot be met with 1024 samples per key interval.
bool resample_euler(const std::vector<EulerKey>& keys, int order, double max_error_rad, Channel& out,
                    double& achieved);

}  // namespace posecast::unity
