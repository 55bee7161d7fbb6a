// Units created or destroyed on a live world, applied to a rig's GPU copies in place: the
// World's swap-removes replayed as device-side copies, then the new units' rows copied from the
// host. VulkanBackend uses this instead of downloading every unit and rebuilding the rig's GPU
// state: on an H100 with 250,000 units a tick with edits took 1.5 s that way (docs/performance.md).
#pragma once

#include <cstdint>
#include <span>

#include "vulkan/vulkan_context.h"

namespace posecast::vk {

// World::destroy_unit moves the rig's last unit into the destroyed unit's slot: unit `from`'s
// rows are copied over unit `to`'s.
struct UnitMove {
  std::uint32_t from = 0;
  std::uint32_t to = 0;
};

// One rig's edits since its GPU copies were last brought up to date, in the order to apply them:
// the moves of units whose state is on the GPU, then the rows of `host_slots` (ascending: units
// created since, whose state is the host's) copied from the host arrays.
struct UnitEdits {
  std::span<const UnitMove> moves;
  std::span<const std::uint32_t> host_slots;
  std::uint32_t unit_count = 0;  // after the edits
};

// One per-unit device buffer: `unit_bytes` per unit, slot-indexed; `host` (slot-indexed as
// well, as RigInstances' arrays) is where host_slots' rows come from. With plane_units > 0 the
// buffer holds record planes (docs/vulkan-backend.md): a unit's bytes are unit_bytes / 16 words
// of 16 bytes, word w of unit u at (w * plane_units + u) * 16, so that the state-machine and pose
// shaders load and store one word of a subgroup's units as one contiguous range. The host's
// arrays always keep a unit's bytes side by side.
struct UnitArray {
  const Buffer* buffer = nullptr;
  VkDeviceSize unit_bytes = 0;
  const void* host = nullptr;
  VkDeviceSize host_bytes = 0;  // the host array's size, checked against host_slots
  std::uint32_t plane_units = 0;  // units per plane (the buffer's capacity); 0: units side by side
};

inline constexpr VkDeviceSize kPlaneWordBytes = 16;

// Host rows to and from a buffer: the first `units` units of a.host (side by side) to the
// buffer, or of the buffer into `rows` (units * unit_bytes), each submitted and waited for.
VkStatus upload_units(VulkanContext& ctx, const UnitArray& a, std::uint32_t units, const char* what);
VkStatus download_units(VulkanContext& ctx, const UnitArray& a, std::uint32_t units, void* rows, const char* what);

// The same in steps, for copies inside a caller's command buffer, through a compact form of
// units * unit_bytes: planes of `units` units where the buffer has planes, else rows.
void compact_from_rows(const UnitArray& a, const void* rows, std::uint32_t units, void* compact);
void rows_from_compact(const UnitArray& a, const void* compact, std::uint32_t units, void* rows);
void record_copy_from_compact(VkCommandBuffer cb, const Buffer& src, VkDeviceSize src_offset, const UnitArray& a,
                              std::uint32_t units);
void record_copy_to_compact(VkCommandBuffer cb, const UnitArray& a, std::uint32_t units, const Buffer& dst,
                            VkDeviceSize dst_offset);

// Records the edits into `slot`'s command buffer (each move is ordered after the previous one:
// a later move may read what an earlier one wrote), submits and waits. The host rows go through
// `staging`, the caller's, kept and grown (at least twofold) as needed: allocating host-visible
// memory for every tick's few edits cost milliseconds on an H100. Fails without touching the
// buffers when a slot lies outside a buffer or a host array.
VkStatus apply_unit_edits(VulkanContext& ctx, const CommandSlot& slot, Buffer& staging,
                          std::span<const UnitArray> arrays, const UnitEdits& edits, const char* what);

// Copies the first `units` units' rows of every buffer of `from` into the buffer of `to` at the
// same position (a rig's GPU state moved into larger buffers), then submits and waits.
VkStatus copy_unit_rows(VulkanContext& ctx, const CommandSlot& slot, std::span<const UnitArray> from,
                        std::span<const UnitArray> to, std::uint32_t units, const char* what);

}  // namespace posecast::vk
