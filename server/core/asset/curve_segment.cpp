#include "core/asset/curve_segment.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace posecast {

namespace {

// Derivatives of the cubic Bezier with control points p[0..3] at u.
double bezier_d1(const double p[4], double u) {
  return 3.0 * ((1 - u) * (1 - u) * (p[1] - p[0]) + 2 * (1 - u) * u * (p[2] - p[1]) + u * u * (p[3] - p[2]));
}
double bezier_d2(const double p[4], double u) {
  return 6.0 * ((1 - u) * (p[2] - 2 * p[1] + p[0]) + u * (p[3] - 2 * p[2] + p[1]));
}
double bezier_d3(const double p[4]) { return 6.0 * (p[3] - 3 * p[2] + 3 * p[1] - p[0]); }

}  // namespace

bool is_stepped(const CurveSegment& s) { return std::isinf(s.out_slope0) || std::isinf(s.in_slope1); }

bool is_weighted(const CurveSegment& s) {
  return std::abs(s.w0 - kDefaultTangentWeight) > 1e-6 || std::abs(s.w1 - kDefaultTangentWeight) > 1e-6;
}

CurveSample evaluate(const CurveSegment& g, double t) {
  const double dt = g.t1 - g.t0;
  if (dt <= 0.0 || is_stepped(g)) return {g.v0, 0.0};
  const double s = std::clamp((t - g.t0) / dt, 0.0, 1.0);
  const double m0 = g.out_slope0 * dt, m1 = g.in_slope1 * dt;
  if (!is_weighted(g)) {  // K4
    const double a = 2 * g.v0 + m0 - 2 * g.v1 + m1;
    const double b = -3 * g.v0 - 2 * m0 + 3 * g.v1 - m1;
    return {((a * s + b) * s + m0) * s + g.v0, ((3 * a * s + 2 * b) * s + m0) / dt};
  }
  // K5: the Bezier (x(u), y(u)) with x's control points 0, w0, 1 - w1, 1.
  const double x[4] = {0.0, g.w0, 1.0 - g.w1, 1.0};
  const double y[4] = {g.v0, g.v0 + g.w0 * m0, g.v1 - g.w1 * m1, g.v1};
  auto x_of = [&](double u) {
    return 3 * (1 - u) * (1 - u) * u * g.w0 + 3 * (1 - u) * u * u * (1 - g.w1) + u * u * u;
  };
  // Newton's method kept inside a bisection bracket: x is monotone, so the bracket always
  // holds the root, and a step that leaves it (x' near 0) bisects instead.
  double u = s;
  if (s > 0.0 && s < 1.0) {
    double lo = 0.0, hi = 1.0;
    for (int it = 0; it < 100 && hi - lo > 1e-15; ++it) {
      const double f = x_of(u) - s;
      if (f == 0.0) break;
      (f < 0.0 ? lo : hi) = u;
      const double d = bezier_d1(x, u);
      double next = d > 0.0 ? u - f / d : lo - 1.0;
      if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
      const bool converged = std::abs(next - u) <= 1e-16;
      u = next;
      if (converged) break;
    }
  }
  const double value = (1 - u) * (1 - u) * (1 - u) * y[0] + 3 * (1 - u) * (1 - u) * u * y[1] +
                       3 * (1 - u) * u * u * y[2] + u * u * u * y[3];
  // dy/dx; where x stands still (a weight of 0 at an end, or a vertical tangent inside), the
  // limit of the ratio of the first non-vanishing derivatives (L'Hopital).
  const double scale = std::max({1.0, std::abs(y[0]), std::abs(y[1]), std::abs(y[2]), std::abs(y[3])});
  constexpr double kEps = 1e-12;
  const double dx1 = bezier_d1(x, u), dy1 = bezier_d1(y, u);
  double slope;
  if (std::abs(dx1) > kEps) {
    slope = dy1 / dx1;
  } else if (std::abs(dy1) > 1e-9 * scale) {
    slope = std::copysign(std::numeric_limits<double>::infinity(), dy1);
  } else if (const double dx2 = bezier_d2(x, u); std::abs(dx2) > kEps) {
    slope = bezier_d2(y, u) / dx2;
  } else if (const double dx3 = bezier_d3(x); std::abs(dx3) > kEps) {
    slope = bezier_d3(y) / dx3;
  } else {
    slope = 0.0;
  }
  return {value, slope / dt};
}

}  // namespace posecast
