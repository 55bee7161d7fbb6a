// Blend-tree child weights (spec §13): one function per blend type, over a node's baked
// children. Pure float code without allocation; ported 1:1 to GLSL. Children are read in index
// order and ties go to the lowest index (D3).
#pragma once

#include <cstdint>

#include "core/bake/baked_layout.h"

namespace posecast::cpu {

// Arrays passed in hold at most baked::BLEND_MAX_CHILDREN entries (checked by the baker).

// B10-B12: children sorted by threshold. A value exactly on thresholds gives those children
// equal shares of 1 (B11, B12); otherwise the two neighbours are interpolated linearly.
void blend_weights_1d(const baked::BakedBlendChild* c, std::uint32_t n, float x, float* w);

// B20-B24: 2D simple directional.
void blend_weights_simple_directional(const baked::BakedBlendChild* c, std::uint32_t n, float bx, float by,
                                      float* w);

// B30-B31: 2D freeform cartesian (gradient bands, full min over all other children).
void blend_weights_freeform_cartesian(const baked::BakedBlendChild* c, std::uint32_t n, float bx, float by,
                                      float* w);

// B40-B42: 2D freeform directional (gradient bands in polar space, Unity's variant).
void blend_weights_freeform_directional(const baked::BakedBlendChild* c, std::uint32_t n, float bx, float by,
                                        float* w);

// B50: direct. `values[i]` is child i's parameter value (0 when it has none).
void blend_weights_direct(const float* values, std::uint32_t n, bool normalized, float* w);

}  // namespace posecast::cpu
