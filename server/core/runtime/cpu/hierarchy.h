// Hierarchy and skinning (pipeline step 5).
#pragma once

#include <span>

#include "core/bake/baked_rig.h"

namespace posecast::cpu {

// Local TRS -> 3x4 affine matrix.
baked::Mat3x4 to_mat3x4(const baked::PoseTransform& t);
// a * b for affine 3x4 matrices.
baked::Mat3x4 mul(const baked::Mat3x4& a, const baked::Mat3x4& b);

// model[j] = model[parent(j)] * local[j] (roots: local[j]), one forward loop.
void local_to_model(const BakedRig& rig, std::span<const baked::PoseTransform> local,
                    std::span<baked::Mat3x4> model);
// skin[j] = model[j] * inverse_bind[j].
void skinning_matrices(const BakedRig& rig, std::span<const baked::Mat3x4> model,
                       std::span<baked::Mat3x4> skin);

}  // namespace posecast::cpu
