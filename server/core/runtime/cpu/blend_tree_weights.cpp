#include "core/runtime/cpu/blend_tree_weights.h"

#include "core/runtime/math/scalar_math.h"

namespace posecast::cpu {

using namespace pcmath;
using baked::BakedBlendChild;

void blend_weights_1d(const BakedBlendChild* c, std::uint32_t n, float x, float* w) {
  for (std::uint32_t i = 0; i < n; ++i) w[i] = 0.0f;
  if (n == 0) return;
  if (n == 1) {
    w[0] = 1.0f;
    return;
  }
  x = clamp_f(x, c[0].threshold, c[n - 1].threshold);
  // Exactly on one or more thresholds: those children share the weight (B11, B12).
  float on = 0.0f;
  for (std::uint32_t i = 0; i < n; ++i)
    if (c[i].threshold == x) on += 1.0f;
  if (on > 0.0f) {
    const float share = 1.0f / on;
    for (std::uint32_t i = 0; i < n; ++i)
      if (c[i].threshold == x) w[i] = share;
    return;
  }
  for (std::uint32_t i = 0; i + 1 < n; ++i) {
    const float t0 = c[i].threshold;
    const float t1 = c[i + 1].threshold;
    if (t0 < x && x < t1) {
      const float inv = c[i].inv_gap;  // 1 / (t1 - t0), baked
      w[i] = (t1 - x) * inv;
      w[i + 1] = (x - t0) * inv;
      return;
    }
  }
}

namespace {
bool at_origin(const BakedBlendChild& c) { return c.position_x == 0.0f && c.position_y == 0.0f; }
}  // namespace

void blend_weights_simple_directional(const BakedBlendChild* c, std::uint32_t n, float bx, float by, float* w) {
  for (std::uint32_t i = 0; i < n; ++i) w[i] = 0.0f;
  if (n == 0) return;
  if (n == 1) {  // B20
    w[0] = 1.0f;
    return;
  }
  std::uint32_t origin = baked::PC_NONE;
  std::uint32_t origin_count = 0;
  for (std::uint32_t i = 0; i < n; ++i) {
    if (at_origin(c[i])) {
      if (origin == baked::PC_NONE) origin = i;
      ++origin_count;
    }
  }
  if (bx == 0.0f && by == 0.0f) {  // B20
    if (origin != baked::PC_NONE) {
      w[origin] = 1.0f;
    } else {
      const float share = 1.0f / static_cast<float>(n);
      for (std::uint32_t i = 0; i < n; ++i) w[i] = share;
    }
    return;
  }
  if (origin_count > 1) return;  // B21: degenerate, all 0

  // B22: the best-aligned child on each side of b.
  std::uint32_t a = baked::PC_NONE;
  std::uint32_t b = baked::PC_NONE;
  float best_a = 0.0f;
  float best_b = 0.0f;
  for (std::uint32_t i = 0; i < n; ++i) {
    if (at_origin(c[i])) continue;
    const float px = c[i].position_x;
    const float py = c[i].position_y;
    const float inv_len = 1.0f / sqrt_f(px * px + py * py);
    const float ux = px * inv_len;
    const float uy = py * inv_len;
    const float d = ux * bx + uy * by;
    const float cr = ux * by - uy * bx;
    if (cr > 0.0f) {
      if (a == baked::PC_NONE || d > best_a) { a = i; best_a = d; }
    } else {
      if (b == baked::PC_NONE || d > best_b) { b = i; best_b = d; }
    }
  }
  // B23
  float center = 1.0f;
  float wa = 0.0f;
  float wb = 0.0f;
  if (a != baked::PC_NONE && b != baked::PC_NONE) {
    const float ax = c[a].position_x, ay = c[a].position_y;
    const float qx = c[b].position_x, qy = c[b].position_y;
    const float det = qy * ax - qx * ay;
    if (det != 0.0f) {
      wa = (qy * bx - qx * by) / det;
      wb = (ax * by - ay * bx) / det;
      center = 1.0f - wa - wb;
      if (center < 0.0f) {
        center = 0.0f;
        const float s = wa + wb;
        wa = wa / s;
        wb = wb / s;
      } else if (center > 1.0f) {
        center = 1.0f;
        wa = 0.0f;
        wb = 0.0f;
      }
    }
  }
  if (a != baked::PC_NONE) w[a] += wa;
  if (b != baked::PC_NONE) w[b] += wb;
  // B24
  if (origin != baked::PC_NONE) {
    w[origin] += center;
  } else {
    const float share = center / static_cast<float>(n);
    for (std::uint32_t i = 0; i < n; ++i) w[i] += share;
  }
}

namespace {
// B30 guard: weight 1 to the nearest child (lowest index on ties).
void nearest_child(const BakedBlendChild* c, std::uint32_t n, float bx, float by, float* w) {
  std::uint32_t best = 0;
  float best_d = 0.0f;
  for (std::uint32_t i = 0; i < n; ++i) {
    const float dx = bx - c[i].position_x;
    const float dy = by - c[i].position_y;
    const float d = dx * dx + dy * dy;
    if (i == 0 || d < best_d) { best = i; best_d = d; }
  }
  for (std::uint32_t i = 0; i < n; ++i) w[i] = 0.0f;
  w[best] = 1.0f;
}

void normalize_or_nearest(const BakedBlendChild* c, std::uint32_t n, float bx, float by, float* w) {
  float sum = 0.0f;
  for (std::uint32_t i = 0; i < n; ++i) sum += w[i];
  if (sum > 0.0f) {
    for (std::uint32_t i = 0; i < n; ++i) w[i] = w[i] / sum;
  } else {
    nearest_child(c, n, bx, by, w);
  }
}
}  // namespace

void blend_weights_freeform_cartesian(const BakedBlendChild* c, std::uint32_t n, float bx, float by, float* w) {
  if (n == 0) return;
  for (std::uint32_t i = 0; i < n; ++i) {
    const float ox = bx - c[i].position_x;
    const float oy = by - c[i].position_y;
    float h = 1.0f;
    for (std::uint32_t j = 0; j < n; ++j) {
      if (j == i) continue;
      const float vx = c[j].position_x - c[i].position_x;
      const float vy = c[j].position_y - c[i].position_y;
      const float len2 = vx * vx + vy * vy;
      if (len2 == 0.0f) continue;  // B31: coincident pair skipped
      const float term = 1.0f - (ox * vx + oy * vy) / len2;
      h = min_f(h, term);
    }
    w[i] = h > 0.0f ? h : 0.0f;
  }
  normalize_or_nearest(c, n, bx, by, w);
}

namespace {
// B40: signed angle from a to b; 0 if either is the zero vector.
float signed_angle(float ax, float ay, float cx, float cy) {
  if ((ax == 0.0f && ay == 0.0f) || (cx == 0.0f && cy == 0.0f)) return 0.0f;
  return atan2_f(ax * cy - ay * cx, ax * cx + ay * cy);
}
}  // namespace

void blend_weights_freeform_directional(const BakedBlendChild* c, std::uint32_t n, float bx, float by,
                                        float* w) {
  if (n == 0) return;
  const float r = sqrt_f(bx * bx + by * by);
  const bool b_zero = bx == 0.0f && by == 0.0f;
  for (std::uint32_t i = 0; i < n; ++i) {
    const float pix = c[i].position_x;
    const float piy = c[i].position_y;
    const float ri = sqrt_f(pix * pix + piy * piy);
    const bool i_zero = pix == 0.0f && piy == 0.0f;
    const float theta_ib = signed_angle(pix, piy, bx, by);
    float h = 1.0f - abs_f(theta_ib) / kPi;
    for (std::uint32_t j = 0; j < n; ++j) {
      if (j == i) continue;
      const float pjx = c[j].position_x;
      const float pjy = c[j].position_y;
      const float rj = sqrt_f(pjx * pjx + pjy * pjy);
      const bool j_zero = pjx == 0.0f && pjy == 0.0f;
      if (ri + rj == 0.0f) continue;  // both at the origin: coincident (B31)
      const float s = 2.0f / (ri + rj);
      float vij_x = signed_angle(pix, piy, pjx, pjy);
      const float vij_y = (rj - ri) * s;
      float vio_x = theta_ib;
      const float vio_y = (r - ri) * s;
      if (i_zero) {
        vij_x = signed_angle(pjx, pjy, bx, by);
        vio_x = 0.0f;
      } else if (j_zero) {
        vij_x = theta_ib;
        vio_x = theta_ib;
      } else if (vij_x == 0.0f || b_zero) {
        vio_x = vij_x;
      }
      const float len2 = vij_x * vij_x + vij_y * vij_y;
      if (len2 == 0.0f) continue;  // coincident
      const float term = 1.0f - (vio_x * vij_x + vio_y * vij_y) / len2;
      h = min_f(h, term);
    }
    w[i] = h > 0.0f ? h : 0.0f;
  }
  normalize_or_nearest(c, n, bx, by, w);
}

void blend_weights_direct(const float* values, std::uint32_t n, bool normalized, float* w) {
  float sum = 0.0f;
  for (std::uint32_t i = 0; i < n; ++i) {
    w[i] = values[i];
    sum += values[i];
  }
  if (normalized && sum != 0.0f)
    for (std::uint32_t i = 0; i < n; ++i) w[i] = values[i] / sum;
}

}  // namespace posecast::cpu
