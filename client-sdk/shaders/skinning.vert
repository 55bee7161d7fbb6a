#version 450
// Instanced linear blend skinning from the posecast palette (docs/client-sdk.md, "The shader").
// One draw call per mesh; each instance is one unit. gl_InstanceIndex selects the instance's
// record, whose palette_offset is where the unit's skinning matrices start in the palette.
// The CPU reference with the same buffers and math: posecast::client::SkinningJob (skinning.h).

// All units' skinning matrices back to back, 3 rows (vec4) per matrix: row-major 3x4, the
// implicit fourth row (0, 0, 0, 1) — exactly codec::Mat34 as the SDK writes it.
layout(std430, set = 0, binding = 0) readonly buffer Palette {
  vec4 rows[];
} palette;

// Per instance; C++: posecast::client::SkinInstance (64 bytes).
struct Instance {
  vec4 root[3];         // row-major 3x4 model -> world transform of the unit
  uint palette_offset;  // the unit's first matrix in the palette
  uint joint_count;     // joint indices are clamped to joint_count - 1
  uint pad0;
  uint pad1;
};
layout(std430, set = 0, binding = 1) readonly buffer Instances {
  Instance instances[];
};

layout(set = 0, binding = 2) uniform Camera {
  mat4 view_projection;  // world -> clip space
};

layout(location = 0) in vec3 in_position;  // bind pose, rig space
layout(location = 1) in vec3 in_normal;
layout(location = 2) in uvec4 in_joints;   // indices into the unit's palette
layout(location = 3) in vec4 in_weights;   // sum to 1

layout(location = 0) out vec3 out_world_position;
layout(location = 1) out vec3 out_world_normal;

// w * row of matrix j of this instance's palette, added to acc (the same order as the CPU: joint
// slot 0..3, element by element).
void accumulate(inout vec4 acc[3], uint base, uint j, float w) {
  uint first = (base + j) * 3u;
  acc[0] = acc[0] + w * palette.rows[first + 0u];
  acc[1] = acc[1] + w * palette.rows[first + 1u];
  acc[2] = acc[2] + w * palette.rows[first + 2u];
}

void main() {
  Instance inst = instances[gl_InstanceIndex];
  uint last = inst.joint_count - 1u;
  vec4 s[3] = vec4[3](vec4(0.0), vec4(0.0), vec4(0.0));
  for (int i = 0; i < 4; ++i) {
    accumulate(s, inst.palette_offset, min(in_joints[i], last), in_weights[i]);
  }
  vec4 p = vec4(in_position, 1.0);
  vec4 model = vec4(dot(s[0], p), dot(s[1], p), dot(s[2], p), 1.0);
  vec3 world = vec3(dot(inst.root[0], model), dot(inst.root[1], model), dot(inst.root[2], model));
  vec3 n_model = vec3(dot(s[0].xyz, in_normal), dot(s[1].xyz, in_normal), dot(s[2].xyz, in_normal));
  vec3 n_world = vec3(dot(inst.root[0].xyz, n_model), dot(inst.root[1].xyz, n_model), dot(inst.root[2].xyz, n_model));
  out_world_position = world;
  out_world_normal = normalize(n_world);
  gl_Position = view_projection * vec4(world, 1.0);
}
