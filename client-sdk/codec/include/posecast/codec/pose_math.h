// Plain-float pose math shared by the encoder, the decoder, the interpolation buffer and the
// accuracy metric. Layouts match posecast::baked::PoseTransform and baked::Mat3x4 so that spans
// of those can be reinterpreted without copies (static_asserts in the server adapter).
#pragma once

#include <cstdint>
#include <span>

namespace posecast::codec {

inline constexpr std::uint32_t kNoParent = 0xFFFFFFFFu;

// A joint transform: translation, rotation quaternion (x, y, z, w), scale; applied as T * R * S.
struct Trs {
  float t[3];  // translation in rig units
  float r[4];  // unit quaternion x, y, z, w
  float s[3];  // per-axis scale
};

// Row-major 3x4 affine matrix: m[row * 4 + col]; the implicit fourth row is (0, 0, 0, 1).
struct Mat34 {
  float m[12];
};

Trs identity_trs();
Mat34 to_mat34(const Trs& x);
Mat34 mul(const Mat34& a, const Mat34& b);
Mat34 inverse(const Mat34& a);  // general affine inverse (the matrix must be invertible)
// Model-space TRS of a child: parent * local, with scale composed per axis (no shear), as the
// LOCAL decoder rebuilds it. q = qp * ql, t = tp + qp * (sp * tl), s = sp * sl.
Trs compose(const Trs& parent, const Trs& local);
// Rotation, translation and per-axis scale of an affine matrix (scale = column lengths, the
// rotation from the normalized columns). Shear is lost.
Trs decompose(const Mat34& m);
// Rotate v by unit quaternion q.
void rotate(const float q[4], const float v[3], float out[3]);

// The accuracy metric (ACL's): object-space distance, in millimetres, between the images of
// virtual vertices under two model-space transforms of one joint. The vertices are the joint's
// origin and the three points at `distance` (rig units) along its local axes; the result is
// the largest of the four distances times metres_per_unit * 1000.
double vertex_error_mm(const Mat34& reference, const Mat34& test, float distance, float metres_per_unit);

}  // namespace posecast::codec
