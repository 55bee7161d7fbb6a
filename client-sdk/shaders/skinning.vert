#version 450
#extension GL_GOOGLE_include_directive : require
// Instanced linear blend skinning from the posecast palette (docs/client-sdk.md, "The shader").
// One draw call per mesh; each instance is one unit. gl_InstanceIndex selects the instance's
// record, whose palette_offset is where the unit's skinning matrices start in the palette.
// The math is in skinning.glsl; the CPU reference with the same buffers and math is
// posecast::client::SkinningJob (skinning.h).

// All units' skinning matrices back to back, 3 rows (vec4) per matrix: row-major 3x4, the
// implicit fourth row (0, 0, 0, 1) — exactly codec::Mat34 as PoseStore::sample_palette writes it.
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

#include "skinning.glsl"

layout(location = 0) in vec3 in_position;  // bind pose, rig space
layout(location = 1) in vec3 in_normal;
layout(location = 2) in uvec4 in_joints;   // indices into the unit's palette
layout(location = 3) in vec4 in_weights;   // sum to 1

layout(location = 0) out vec3 out_world_position;
layout(location = 1) out vec3 out_world_normal;

void main() {
  Instance inst = instances[gl_InstanceIndex];
  vec3 world;
  vec3 world_normal;
  posecast_skin(inst.root, inst.palette_offset, inst.joint_count, in_position, in_normal, in_joints, in_weights,
                world, world_normal);
  out_world_position = world;
  out_world_normal = world_normal;
  gl_Position = view_projection * vec4(world, 1.0);
}
