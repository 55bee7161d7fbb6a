// Basic types of the client SDK. Poses use the codec's plain-float types (Trs, Mat34) so that the
// SDK adds no math library of its own; errors are values (Status), nothing throws.
#pragma once

#include <cstdint>

#include "posecast/codec/codec.h"
#include "posecast/codec/pose_math.h"

namespace posecast::client {

using codec::Format;  // kModel, kLocal, kMatrix (docs/stream-format.md)
using codec::Mat34;   // row-major 3x4 affine matrix, m[row * 4 + col]
using codec::Status;  // empty message = success
using codec::Trs;     // translation, rotation (x, y, z, w), scale; applied as T * R * S

using UnitId = std::uint32_t;  // the server's unit id, stable for the unit's life

}  // namespace posecast::client
