#include "posecast/codec/pose_math.h"

#include <algorithm>
#include <cmath>

namespace posecast::codec {

Trs identity_trs() { return Trs{{0, 0, 0}, {0, 0, 0, 1}, {1, 1, 1}}; }

Mat34 to_mat34(const Trs& x) {
  const float qx = x.r[0], qy = x.r[1], qz = x.r[2], qw = x.r[3];
  const float xx = qx * qx, yy = qy * qy, zz = qz * qz;
  const float xy = qx * qy, xz = qx * qz, yz = qy * qz;
  const float wx = qw * qx, wy = qw * qy, wz = qw * qz;
  Mat34 m;
  m.m[0] = (1 - 2 * (yy + zz)) * x.s[0];
  m.m[1] = (2 * (xy - wz)) * x.s[1];
  m.m[2] = (2 * (xz + wy)) * x.s[2];
  m.m[3] = x.t[0];
  m.m[4] = (2 * (xy + wz)) * x.s[0];
  m.m[5] = (1 - 2 * (xx + zz)) * x.s[1];
  m.m[6] = (2 * (yz - wx)) * x.s[2];
  m.m[7] = x.t[1];
  m.m[8] = (2 * (xz - wy)) * x.s[0];
  m.m[9] = (2 * (yz + wx)) * x.s[1];
  m.m[10] = (1 - 2 * (xx + yy)) * x.s[2];
  m.m[11] = x.t[2];
  return m;
}

Mat34 mul(const Mat34& a, const Mat34& b) {
  Mat34 r;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) {
      float v = a.m[i * 4 + 0] * b.m[0 + j] + a.m[i * 4 + 1] * b.m[4 + j] + a.m[i * 4 + 2] * b.m[8 + j];
      if (j == 3) v += a.m[i * 4 + 3];
      r.m[i * 4 + j] = v;
    }
  }
  return r;
}

Mat34 inverse(const Mat34& a) {
  const double m00 = a.m[0], m01 = a.m[1], m02 = a.m[2], m10 = a.m[4], m11 = a.m[5], m12 = a.m[6];
  const double m20 = a.m[8], m21 = a.m[9], m22 = a.m[10];
  const double c00 = m11 * m22 - m12 * m21, c01 = m02 * m21 - m01 * m22, c02 = m01 * m12 - m02 * m11;
  const double c10 = m12 * m20 - m10 * m22, c11 = m00 * m22 - m02 * m20, c12 = m02 * m10 - m00 * m12;
  const double c20 = m10 * m21 - m11 * m20, c21 = m01 * m20 - m00 * m21, c22 = m00 * m11 - m01 * m10;
  const double det = m00 * c00 + m01 * c10 + m02 * c20;
  const double inv = det != 0.0 ? 1.0 / det : 0.0;
  const double r[9] = {c00 * inv, c01 * inv, c02 * inv, c10 * inv, c11 * inv, c12 * inv, c20 * inv, c21 * inv, c22 * inv};
  Mat34 o;
  for (int i = 0; i < 3; ++i) {
    const double t = -(r[i * 3 + 0] * a.m[3] + r[i * 3 + 1] * a.m[7] + r[i * 3 + 2] * a.m[11]);
    for (int j = 0; j < 3; ++j) o.m[i * 4 + j] = static_cast<float>(r[i * 3 + j]);
    o.m[i * 4 + 3] = static_cast<float>(t);
  }
  return o;
}

void rotate(const float q[4], const float v[3], float out[3]) {
  // v' = v + 2w (u x v) + 2 u x (u x v), u = q.xyz
  const float ux = q[0], uy = q[1], uz = q[2], w = q[3];
  const float cx = uy * v[2] - uz * v[1], cy = uz * v[0] - ux * v[2], cz = ux * v[1] - uy * v[0];
  const float ccx = uy * cz - uz * cy, ccy = uz * cx - ux * cz, ccz = ux * cy - uy * cx;
  out[0] = v[0] + 2 * (w * cx + ccx);
  out[1] = v[1] + 2 * (w * cy + ccy);
  out[2] = v[2] + 2 * (w * cz + ccz);
}

Trs compose(const Trs& p, const Trs& l) {
  Trs o;
  const float ax = p.r[0], ay = p.r[1], az = p.r[2], aw = p.r[3];
  const float bx = l.r[0], by = l.r[1], bz = l.r[2], bw = l.r[3];
  o.r[0] = aw * bx + ax * bw + ay * bz - az * by;
  o.r[1] = aw * by - ax * bz + ay * bw + az * bx;
  o.r[2] = aw * bz + ax * by - ay * bx + az * bw;
  o.r[3] = aw * bw - ax * bx - ay * by - az * bz;
  const float st[3] = {p.s[0] * l.t[0], p.s[1] * l.t[1], p.s[2] * l.t[2]};
  float rt[3];
  rotate(p.r, st, rt);
  for (int i = 0; i < 3; ++i) {
    o.t[i] = p.t[i] + rt[i];
    o.s[i] = p.s[i] * l.s[i];
  }
  return o;
}

Trs decompose(const Mat34& m) {
  Trs o;
  double c[3][3];  // c[col][row], normalized columns
  for (int col = 0; col < 3; ++col) {
    const double x = m.m[col], y = m.m[4 + col], z = m.m[8 + col];
    const double len = std::sqrt(x * x + y * y + z * z);
    o.s[col] = static_cast<float>(len);
    const double inv = len > 0 ? 1.0 / len : 0.0;
    c[col][0] = x * inv;
    c[col][1] = y * inv;
    c[col][2] = z * inv;
  }
  // A reflection (negative determinant) is folded into the x scale.
  const double det = c[0][0] * (c[1][1] * c[2][2] - c[2][1] * c[1][2]) - c[1][0] * (c[0][1] * c[2][2] - c[2][1] * c[0][2]) +
                     c[2][0] * (c[0][1] * c[1][2] - c[1][1] * c[0][2]);
  if (det < 0) {
    o.s[0] = -o.s[0];
    for (int r = 0; r < 3; ++r) c[0][r] = -c[0][r];
  }
  // Rotation matrix R[row][col] = c[col][row]; Shepperd's method.
  const double r00 = c[0][0], r11 = c[1][1], r22 = c[2][2];
  const double tr = r00 + r11 + r22;
  double q[4];
  if (tr > 0) {
    const double s = std::sqrt(tr + 1.0) * 2;
    q[3] = 0.25 * s;
    q[0] = (c[1][2] - c[2][1]) / s;
    q[1] = (c[2][0] - c[0][2]) / s;
    q[2] = (c[0][1] - c[1][0]) / s;
  } else if (r00 > r11 && r00 > r22) {
    const double s = std::sqrt(1.0 + r00 - r11 - r22) * 2;
    q[3] = (c[1][2] - c[2][1]) / s;
    q[0] = 0.25 * s;
    q[1] = (c[1][0] + c[0][1]) / s;
    q[2] = (c[2][0] + c[0][2]) / s;
  } else if (r11 > r22) {
    const double s = std::sqrt(1.0 + r11 - r00 - r22) * 2;
    q[3] = (c[2][0] - c[0][2]) / s;
    q[0] = (c[1][0] + c[0][1]) / s;
    q[1] = 0.25 * s;
    q[2] = (c[2][1] + c[1][2]) / s;
  } else {
    const double s = std::sqrt(1.0 + r22 - r00 - r11) * 2;
    q[3] = (c[0][1] - c[1][0]) / s;
    q[0] = (c[2][0] + c[0][2]) / s;
    q[1] = (c[2][1] + c[1][2]) / s;
    q[2] = 0.25 * s;
  }
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int i = 0; i < 4; ++i) o.r[i] = static_cast<float>(n > 0 ? q[i] / n : (i == 3 ? 1.0 : 0.0));
  o.t[0] = m.m[3];
  o.t[1] = m.m[7];
  o.t[2] = m.m[11];
  return o;
}

double vertex_error_mm(const Mat34& a, const Mat34& b, float distance, float metres_per_unit) {
  double worst = 0;
  for (int v = 0; v < 4; ++v) {
    double p[3] = {0, 0, 0};
    if (v > 0) p[v - 1] = distance;
    double d2 = 0;
    for (int r = 0; r < 3; ++r) {
      const double pa = a.m[r * 4] * p[0] + a.m[r * 4 + 1] * p[1] + a.m[r * 4 + 2] * p[2] + a.m[r * 4 + 3];
      const double pb = b.m[r * 4] * p[0] + b.m[r * 4 + 1] * p[1] + b.m[r * 4 + 2] * p[2] + b.m[r * 4 + 3];
      d2 += (pa - pb) * (pa - pb);
    }
    worst = std::max(worst, std::sqrt(d2));
  }
  return worst * static_cast<double>(metres_per_unit) * 1000.0;
}

}  // namespace posecast::codec
