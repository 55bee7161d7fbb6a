// Exact evaluation of one component of an authored key segment (K3-K5), in double. The runtime
// (CPU and GPU) evaluates only K4 Hermite keys; this is the reference that weighted (K5) segments
// are resampled against, by the clip baker and by the Unity importer's Euler resampling.
#pragma once

namespace posecast {

inline constexpr double kDefaultTangentWeight = 1.0 / 3.0;

// One component of the segment from key k0 to key k1.
struct CurveSegment {
  double t0 = 0.0, t1 = 0.0;  // key times; t1 <= t0 is a jump (K2): the value is v0
  double v0 = 0.0, v1 = 0.0;
  double out_slope0 = 0.0;    // k0.outSlope, units per second; +-infinity: stepped (K3)
  double in_slope1 = 0.0;     // k1.inSlope
  // The active weights (K5): k0's out weight if k0 has Out, k1's in weight if k1 has In; 1/3
  // where inactive.
  double w0 = kDefaultTangentWeight, w1 = kDefaultTangentWeight;
};

struct CurveSample {
  double value = 0.0;
  double slope = 0.0;  // d value / dt; 0 where stepped; +-infinity at a vertical tangent
};

bool is_stepped(const CurveSegment& s);
// K5 applies (a weight other than 1/3, to the 1e-6 that a float 1/3 is off by).
bool is_weighted(const CurveSegment& s);
// The value and slope at t in [t0, t1] (K3; K4; K5: x(u) = s solved to double precision, which
// has one solution because x is monotone for weights in [0, 1]).
CurveSample evaluate(const CurveSegment& s, double t);

}  // namespace posecast
