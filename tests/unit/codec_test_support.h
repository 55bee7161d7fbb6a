// Synthetic poses for the codec tests: a rig shaped like the Fox sample (24 joints, centimetre
// units, animated hip translation) and a gait generator whose speed wanders, so that tests do
// not depend on the importer.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "posecast/codec/codec.h"

namespace posecast::codec::testing {

inline Trs trs(float tx, float ty, float tz, float qx, float qy, float qz, float qw) {
  return Trs{{tx, ty, tz}, {qx, qy, qz, qw}, {1, 1, 1}};
}

inline CodecRig fox_like_rig() {
  CodecRig r;
  r.metres_per_unit = 0.01f;
  const std::uint32_t N = kNoParent;
  r.parents = {N, 0, 1, 2, 3, 4, 4, 6, 7, 4, 9, 10, 2, 12, 13, 1, 15, 16, 17, 1, 19, 20, 21, N};
  r.bind = {
      trs(0, 0, 0, -0.70710808f, 0, 0, 0.70710547f),                      // 0 b_Root_00
      trs(0, 26.748f, 42.938f, 0.12769094f, -0.69548202f, -0.12769023f, 0.69548184f),  // 1 hip
      trs(12.851f, 0, 0, 0, 0, -0.59041576f, 0.80709923f),                // 2 spine01
      trs(21.656f, 0, 0, 0, 0, 0.01741195f, 0.99984840f),                 // 3 spine02
      trs(25.649f, 0, 0, 0, 0, 0.30337914f, 0.95286993f),                 // 4 neck
      trs(13.377f, 0, 0, 0, 0, -0.40028542f, 0.91639052f),                // 5 head
      trs(18.678f, -4.297f, 6.968f, 0, 0, -0.71217929f, 0.70199732f),     // 6 right upper arm
      trs(23.045f, 0, 0, 0, 0, 0.03712590f, 0.99931060f),                 // 7
      trs(19.35f, -0.146f, 0, -0.01203741f, -0.00782221f, 0.46056233f, 0.88751127f),  // 8
      trs(18.678f, -4.297f, -6.968f, 0, 0, -0.71208749f, 0.70209001f),    // 9 left upper arm
      trs(23.045f, 0, 0, 0, 0, 0.03712590f, 0.99931060f),                 // 10
      trs(19.35f, -0.146f, 0, 0.01651791f, 0.01401374f, 0.46007558f, 0.88761548f),  // 11
      trs(4.26f, 15.959f, 0, 0, 0, 0.98189289f, 0.18943691f),             // 12 tail
      trs(12.412f, 0, 0, 0, 0, -0.06961717f, 0.99757378f),                // 13
      trs(24.24f, 0, 0, 0, 0, -0.05383274f, 0.99854997f),                 // 14
      trs(4.814f, 5.154f, -6.968f, 0, 0, 0.97001588f, -0.24304147f),      // 15 left leg
      trs(18.944f, 0, 0, 0, 0, -0.36804379f, 0.92980846f),                // 16
      trs(17.943f, 0, 0, 0, 0, 0.45848411f, 0.88870257f),                 // 17
      trs(15.78f, 0, 0, 0, 0, 0.54728829f, 0.83694416f),                  // 18
      trs(4.814f, 5.154f, 6.968f, 0, 0, 0.96995859f, -0.24327007f),       // 19 right leg
      trs(18.944f, 0, 0, 0, 0, -0.36804381f, 0.92980845f),                // 20
      trs(17.943f, 0, 0, 0, 0, 0.45790937f, 0.88899886f),                 // 21
      trs(15.78f, 0, 0, 0, 0, 0.54728829f, 0.83694416f),                  // 22
      trs(0, 0, 0, 0, 0, 0, 1),                                           // 23 a second root (static)
  };
  r.flags.assign(r.parents.size(), 0);
  r.flags[1] = kJointTranslationAnimated;
  r.flags[0] = r.flags[23] = kJointRotationStatic;  // the roots do not move (SyntheticGait keeps them at bind)
  return r;
}

inline void quat_mul(const float a[4], const float b[4], float o[4]) {
  o[0] = a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1];
  o[1] = a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0];
  o[2] = a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3];
  o[3] = a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2];
}

// A gait: each joint swings about a fixed axis with an amplitude and phase of its own, at a
// cadence that follows a wandering speed (walk 1.1 Hz .. run 2.6 Hz).
class SyntheticGait {
 public:
  SyntheticGait(const CodecRig& rig, std::uint64_t seed) : rig_(rig), rng_(seed * 2654435761u + 1) {
    const std::size_t n = rig.joint_count();
    axis_.resize(n * 3);
    amp_.resize(n);
    phase_.resize(n);
    for (std::size_t j = 0; j < n; ++j) {
      float a[3] = {uniform() - 0.5f, uniform() - 0.5f, uniform() - 0.5f};
      const float len = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) + 1e-6f;
      for (int i = 0; i < 3; ++i) axis_[j * 3 + static_cast<std::size_t>(i)] = a[i] / len;
      amp_[j] = rig.parents[j] == kNoParent ? 0.0f : 0.15f + 0.45f * uniform();
      phase_[j] = 6.2831853f * uniform();
    }
    speed_ = uniform();
    target_ = uniform();
  }

  // Advances by dt seconds and writes the local pose.
  void step(float dt, std::vector<Trs>& local) {
    if (uniform() < dt / 1.5f) target_ = uniform();
    speed_ += (target_ - speed_) * std::min(1.0f, dt * 1.5f);
    cycle_ += dt * (1.1f + 1.5f * speed_);
    const std::size_t n = rig_.joint_count();
    local.resize(n);
    for (std::size_t j = 0; j < n; ++j) {
      const float gain = 0.6f + 0.8f * speed_;
      const float angle = amp_[j] * gain * (std::sin(6.2831853f * cycle_ + phase_[j]) + 0.3f * std::sin(12.566371f * cycle_ + 2 * phase_[j]));
      const float h = 0.5f * angle, s = std::sin(h);
      const float d[4] = {axis_[j * 3] * s, axis_[j * 3 + 1] * s, axis_[j * 3 + 2] * s, std::cos(h)};
      Trs x = rig_.bind[j];
      quat_mul(rig_.bind[j].r, d, x.r);
      if (rig_.flags[j] & kJointTranslationAnimated) {
        x.t[1] += 2.0f * gain * std::sin(12.566371f * cycle_);
        x.t[2] += 1.0f * gain * std::sin(6.2831853f * cycle_ + 1.0f);
      }
      local[j] = x;
    }
  }

  float uniform() {
    rng_ ^= rng_ << 13;
    rng_ ^= rng_ >> 7;
    rng_ ^= rng_ << 17;
    return static_cast<float>(rng_ >> 40) / static_cast<float>(1u << 24);
  }

 private:
  const CodecRig& rig_;
  std::uint64_t rng_;
  std::vector<float> axis_, amp_, phase_;
  float speed_ = 0, target_ = 0, cycle_ = 0;
};

// Model-space matrices of a local pose (the server's reference, as World computes them).
inline void model_matrices(const CodecRig& rig, const std::vector<Trs>& local, std::vector<Mat34>& model) {
  model.resize(local.size());
  for (std::size_t j = 0; j < local.size(); ++j) {
    const std::uint32_t p = rig.parents[j];
    model[j] = p == kNoParent ? to_mat34(local[j]) : mul(model[p], to_mat34(local[j]));
  }
}

}  // namespace posecast::codec::testing
