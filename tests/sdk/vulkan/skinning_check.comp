#version 450
#extension GL_GOOGLE_include_directive : require
// Runs skinning.vert's math (skinning.glsl) in a compute shader so that a test can read the
// results back and compare them with the CPU reference (posecast::client::SkinningJob).
// One invocation per (vertex, instance): x = vertex, y = instance.
layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer Palette {
  vec4 rows[];
} palette;

struct Instance {
  vec4 root[3];
  uint palette_offset;
  uint joint_count;
  uint pad0;
  uint pad1;
};
layout(std430, set = 0, binding = 1) readonly buffer Instances {
  Instance instances[];
};

// The vertex attributes, one record per vertex (test layout: vec4-aligned).
struct Vertex {
  vec4 position;  // xyz
  vec4 normal;    // xyz
  uvec4 joints;
  vec4 weights;
};
layout(std430, set = 0, binding = 2) readonly buffer Vertices {
  Vertex vertices[];
};

// Per (instance, vertex): world position and normal (xyz of each vec4).
layout(std430, set = 0, binding = 3) writeonly buffer Outputs {
  vec4 outputs[];
};

layout(push_constant) uniform Push {
  uint vertex_count;
};

#include "skinning.glsl"

void main() {
  uint v = gl_GlobalInvocationID.x;
  uint i = gl_GlobalInvocationID.y;
  if (v >= vertex_count) return;
  Instance inst = instances[i];
  Vertex x = vertices[v];
  vec3 world;
  vec3 world_normal;
  posecast_skin(inst.root, inst.palette_offset, inst.joint_count, x.position.xyz, x.normal.xyz, x.joints, x.weights,
                world, world_normal);
  uint o = (i * vertex_count + v) * 2u;
  outputs[o] = vec4(world, 1.0);
  outputs[o + 1u] = vec4(world_normal, 0.0);
}
