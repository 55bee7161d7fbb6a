// Scalar math shared by the CPU stages and (line by line) the GLSL shaders (spec D1, D2).
// Only +, -, *, /, comparisons, floor and sqrt are used; transcendental functions are small
// polynomials in pure float arithmetic so that CPU and GPU agree bit for bit.
#pragma once

#include <cmath>

namespace posecast::pcmath {

inline constexpr float kPi = 3.14159265358979f;
inline constexpr float kHalfPi = 1.57079632679490f;
inline constexpr float kQuarterPi = 0.785398163397448f;

// floor and sqrt are correctly rounded in IEEE fp32 on both targets; kept behind one name so a
// shader port maps them 1:1.
inline float floor_f(float x) { return std::floor(x); }
inline float sqrt_f(float x) { return std::sqrt(x); }
inline float abs_f(float x) { return x < 0.0f ? -x : x; }
inline float min_f(float a, float b) { return b < a ? b : a; }
inline float max_f(float a, float b) { return a < b ? b : a; }
inline float clamp_f(float x, float lo, float hi) { return x < lo ? lo : (x > hi ? hi : x); }
// frac(x) = x - floor(x), also for negative x (spec §0.1).
inline float frac_f(float x) { return x - floor_f(x); }

// atan(t) for t in [0, 1]: Cephes atanf range reduction (tan(pi/8)) and its degree-9 odd
// polynomial; max error ~1e-7 rad.
inline float atan_unit(float t) {
  float base = 0.0f;
  if (t > 0.414213562373095f) {  // tan(pi/8)
    base = kQuarterPi;
    t = (t - 1.0f) / (t + 1.0f);
  }
  const float z = t * t;
  const float p = (((8.05374449538e-2f * z - 1.38776856032e-1f) * z + 1.99777106478e-1f) * z -
                   3.33329491539e-1f) * z * t + t;
  return base + p;
}

// atan2(y, x) in (-pi, pi]; 0 for (0, 0).
inline float atan2_f(float y, float x) {
  const float ax = abs_f(x);
  const float ay = abs_f(y);
  const float hi = max_f(ax, ay);
  if (hi == 0.0f) return 0.0f;
  const float lo = min_f(ax, ay);
  float r = atan_unit(lo / hi);
  if (ay > ax) r = kHalfPi - r;
  if (x < 0.0f) r = kPi - r;
  if (y < 0.0f) r = -r;
  return r;
}

}  // namespace posecast::pcmath
