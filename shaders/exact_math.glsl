// exact_math.glsl — correctly rounded division and square root (D2) for GPUs whose built-ins are
// not: included by state_machine.comp and by exact_math_probe.comp (the test of the search).
// D2 on GPUs whose `/` and sqrt are not correctly rounded (Vulkan allows 2.5 and 3 ulp, and
// NVIDIA's are not exact): the built-in result is replaced by the candidate within 2 ulp with
// the smallest residual, i.e. the IEEE result the CPU computes. The residual a - q*b is formed
// exactly with Dekker's product (fma is not exact everywhere: llvmpipe may split it); where the
// built-ins are exact this returns them unchanged. |residual| is unimodal along the candidates
// (a - c*b is monotonic in c), so the search walks from the built-in result towards the sign of
// its residual and stops when |residual| no longer shrinks: 2 residuals in the common case
// instead of 5 (the same result as trying all 5: the minimum lies on that side).
vec2 split_f(float x) {
  precise float c = 4097.0 * x;
  precise float hi = c - (c - x);
  precise float lo = x - hi;
  return vec2(hi, lo);
}
// a - q*b; exact up to the final rounding for q close to a/b.
float residual_f(float a, float q, float b) {
  precise float p = q * b;
  vec2 qs = split_f(q);
  vec2 bs = split_f(b);
  precise float err = ((qs.x * bs.x - p) + qs.x * bs.y + qs.y * bs.x) + qs.y * bs.y;
  precise float r = (a - p) - err;
  return r;
}
// The search from a given first guess q (the probe test starts it off by up to 2 ulp).
float div_rn_from(float a, float b, float q) {
  if (isinf(q) || isnan(q) || q == 0.0 || isinf(b) || b == 0.0 || isinf(a) || abs(q) > 1e30 || abs(q) < 1e-30 ||
      abs(b) > 1e30 || abs(b) < 1e-30)
    return q;
  uint bits = floatBitsToUint(q);
  float r0 = residual_f(a, q, b);
  if (r0 == 0.0) return q;
  // The exact quotient is above q (in value) when r0 and b have the same sign; in bits, value
  // grows with the bit pattern for q > 0 and shrinks for q < 0.
  bool up = (r0 > 0.0) == (b > 0.0);
  int step = up == (q > 0.0) ? 1 : -1;
  float best = q;
  float best_r = abs(r0);
  uint cb = bits;
  for (int k = 1; k <= 2; ++k) {
    cb = uint(int(cb) + step);
    float c = uintBitsToFloat(cb);
    if (isinf(c) || isnan(c) || (cb >> 31) != (bits >> 31)) break;
    float r = abs(residual_f(a, c, b));
    if (!(r < best_r || (r == best_r && (cb & 1u) == 0u))) break;
    best = c;
    best_r = r;
  }
  return best;
}
float div_rn(float a, float b) {
  precise float q = a / b;
  return div_rn_from(a, b, q);
}

float sqrt_rn_from(float x, float s) {
  if (!(x > 1e-30) || x > 1e30) return s;
  uint bits = floatBitsToUint(s);
  float r0 = residual_f(x, s, s);
  if (r0 == 0.0) return s;
  int step = r0 > 0.0 ? 1 : -1;  // s > 0: the exact root is above s when x - s*s > 0
  float best = s;
  float best_r = abs(r0);
  uint cb = bits;
  for (int k = 1; k <= 2; ++k) {
    cb = uint(int(cb) + step);
    float c = uintBitsToFloat(cb);
    if (!(c > 0.0)) break;
    float r = abs(residual_f(x, c, c));
    if (!(r < best_r)) break;
    best = c;
    best_r = r;
  }
  return best;
}
float sqrt_f(float x) {
  precise float s = sqrt(x);
  return sqrt_rn_from(x, s);
}
