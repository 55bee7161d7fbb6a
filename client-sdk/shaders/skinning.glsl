// posecast instanced skinning math, shared by skinning.vert and the GPU parity test. The CPU
// reference is posecast::client::SkinningJob (client-sdk/include/posecast/client/skinning.h):
// the same operations in the same order.
//
// Before including, declare the palette as
//   layout(std430, ...) readonly buffer Palette { vec4 rows[]; } palette;
// (3 vec4 rows per row-major 3x4 matrix, all units back to back).

// w * matrix j of the unit's palette, added to acc row by row (joint slot order 0..3).
void posecast_accumulate(inout vec4 acc[3], uint base, uint j, float w) {
  uint first = (base + j) * 3u;
  acc[0] = acc[0] + w * palette.rows[first + 0u];
  acc[1] = acc[1] + w * palette.rows[first + 1u];
  acc[2] = acc[2] + w * palette.rows[first + 2u];
}

// Skins one vertex of an instance: blend the four matrices (indices clamped to the unit's
// palette), then apply the root (model -> world). Normals assume no non-uniform scale.
void posecast_skin(vec4 root[3], uint palette_offset, uint joint_count, vec3 position, vec3 normal,
                   uvec4 joints, vec4 weights, out vec3 world, out vec3 world_normal) {
  uint last = joint_count - 1u;
  vec4 s[3] = vec4[3](vec4(0.0), vec4(0.0), vec4(0.0));
  for (int i = 0; i < 4; ++i) {
    posecast_accumulate(s, palette_offset, min(joints[i], last), weights[i]);
  }
  vec4 p = vec4(position, 1.0);
  vec4 model = vec4(dot(s[0], p), dot(s[1], p), dot(s[2], p), 1.0);
  world = vec3(dot(root[0], model), dot(root[1], model), dot(root[2], model));
  vec3 n_model = vec3(dot(s[0].xyz, normal), dot(s[1].xyz, normal), dot(s[2].xyz, normal));
  vec3 n_world = vec3(dot(root[0].xyz, n_model), dot(root[1].xyz, n_model), dot(root[2].xyz, n_model));
  float len2 = dot(n_world, n_world);
  world_normal = len2 > 0.0 ? n_world * inversesqrt(len2) : vec3(0.0);
}
