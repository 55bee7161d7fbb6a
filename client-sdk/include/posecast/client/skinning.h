// Linear blend skinning from the streamed palette: the CPU reference of
// client-sdk/shaders/skinning.vert, with the same buffer layouts and the same math in the same
// order, so that a renderer can check its GPU path against it.
//
// Buffers (std430, shared with the shader):
//   palette   : 3 vec4 rows per matrix (codec::Mat34, 48 bytes); all units' skinning matrices
//               back to back, each unit's palette starting at its instance's palette_offset.
//   instances : one SkinInstance (64 bytes) per drawn instance, indexed by gl_InstanceIndex.
//   vertices  : position, normal, 4 joint indices (into the unit's palette) and 4 weights.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "posecast/client/types.h"

namespace posecast::client {

// Per instance (one unit drawn with one mesh): std430 struct Instance of skinning.vert.
struct SkinInstance {
  float root[12];               // row-major 3x4 model -> world transform of the unit
  std::uint32_t palette_offset; // index of the unit's first matrix in the palette
  std::uint32_t joint_count;    // matrices in the unit's palette (the shader clamps indices to it)
  std::uint32_t pad[2];         // std430 struct size is a multiple of 16
};
static_assert(sizeof(SkinInstance) == 64);
static_assert(offsetof(SkinInstance, palette_offset) == 48);

// One skinned vertex as the vertex shader's inputs hold it (the application's vertex buffer).
struct SkinVertex {
  float position[3];         // bind-pose position in rig space
  float normal[3];           // bind-pose normal in rig space
  std::uint32_t joints[4];   // joint indices into the unit's palette
  float weights[4];          // blend weights, summing to 1 (used as given, not renormalized)
};

// Skins one instance's vertices on the CPU, as the shader does:
//   S = w0 * P[o + j0] + w1 * P[o + j1] + w2 * P[o + j2] + w3 * P[o + j3]   (per element, in order)
//   p_model = S * (p, 1);  n_model = S3x3 * n
//   p_world = root * (p_model, 1);  n_world = normalize(root3x3 * n_model)
// Joint indices at or beyond joint_count are clamped to joint_count - 1 (as the shader does), so
// bad meshes cannot read another unit's palette. Normals assume no non-uniform scale.
struct SkinningJob {
  std::span<const Mat34> palette;         // all units' skinning matrices
  SkinInstance instance{};                // which palette, where in the world
  std::span<const SkinVertex> vertices;   // input
  std::span<float> positions;             // output: 3 floats per vertex, world space
  std::span<float> normals;               // output: 3 floats per vertex, world space (may be empty)

  // The instance's palette lies inside `palette`, joint_count >= 1, output spans fit.
  Status validate() const;
  // validate(), then skins every vertex. No allocation.
  Status run() const;
};

}  // namespace posecast::client
