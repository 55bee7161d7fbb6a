#include "vulkan/unit_edits.h"

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

namespace posecast::vk {

namespace {

VkStatus bad(const char* what, const std::string& why) {
  return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, std::string(what) + ": " + why);
}

// Reads and writes of the copies made visible to whatever the next submissions do with the buffers.
void after_copies(VkCommandBuffer cb) {
  memory_barrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                 VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_HOST_BIT,
                 VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                     VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_HOST_READ_BIT);
}

VkStatus submit_and_wait(VulkanContext& ctx, const CommandSlot& slot, const char* what) {
  VkStatus s = slot.end(what);
  if (s.ok()) s = ctx.submit(slot.cmd, slot.fence, what);
  if (s.ok()) s = ctx.wait_and_reset(slot.fence, UINT64_MAX, what);
  return s;
}

}  // namespace

VkStatus apply_unit_edits(VulkanContext& ctx, const CommandSlot& slot, Buffer& staging,
                          std::span<const UnitArray> arrays, const UnitEdits& edits, const char* what) {
  if (edits.moves.empty() && edits.host_slots.empty()) return {};
  // Every slot inside every buffer, and every host row inside its array, before anything is recorded.
  VkDeviceSize row_bytes = 0;
  for (const UnitArray& a : arrays) {
    if (a.unit_bytes == 0) continue;
    const VkDeviceSize units = a.buffer->size() / a.unit_bytes;
    for (const UnitMove& m : edits.moves)
      if (m.from >= units || m.to >= units || m.from == m.to)
        return bad(what, "move " + std::to_string(m.from) + " -> " + std::to_string(m.to) + " outside " +
                             std::to_string(units) + " units");
    for (std::uint32_t s : edits.host_slots)
      if (s >= units || (VkDeviceSize{s} + 1) * a.unit_bytes > a.host_bytes)
        return bad(what, "unit " + std::to_string(s) + " outside the buffers or the host's arrays");
    row_bytes += a.unit_bytes;
  }
  if (!std::is_sorted(edits.host_slots.begin(), edits.host_slots.end()))
    return bad(what, "host slots not ascending");

  // The host rows, array after array, so that consecutive slots copy as one region.
  const VkDeviceSize host_units = edits.host_slots.size();
  if (host_units > 0 && row_bytes > 0) {
    const VkDeviceSize need = row_bytes * host_units;
    if (staging.size() < need) {
      VkExpected<Buffer> b = ctx.create_buffer(std::max(need, 2 * staging.size()), VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
                                               MemoryKind::kUpload, what);
      if (!b.ok()) return b.status();
      staging = b.take();
    }
    auto* out = static_cast<unsigned char*>(staging.mapped());
    for (const UnitArray& a : arrays) {
      if (a.unit_bytes == 0) continue;
      const auto* host = static_cast<const unsigned char*>(a.host);
      for (std::uint32_t s : edits.host_slots) {
        std::memcpy(out, host + VkDeviceSize{s} * a.unit_bytes, a.unit_bytes);
        out += a.unit_bytes;
      }
    }
  }

  VkStatus s = slot.begin(what);
  if (!s.ok()) return s;
  VkCommandBuffer cb = slot.cmd.handle;
  for (const UnitMove& m : edits.moves) {
    for (const UnitArray& a : arrays) {
      if (a.unit_bytes == 0) continue;
      const VkBufferCopy c{VkDeviceSize{m.from} * a.unit_bytes, VkDeviceSize{m.to} * a.unit_bytes, a.unit_bytes};
      vkCmdCopyBuffer(cb, a.buffer->get(), a.buffer->get(), 1, &c);
    }
    // The next move may read the slot this one wrote (a unit moved twice).
    memory_barrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
                   VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT);
  }
  std::vector<VkBufferCopy> regions;
  VkDeviceSize at = 0;
  for (const UnitArray& a : arrays) {
    if (a.unit_bytes == 0 || host_units == 0) continue;
    regions.clear();
    for (std::uint32_t u : edits.host_slots) {
      const VkDeviceSize dst = VkDeviceSize{u} * a.unit_bytes;
      if (!regions.empty() && regions.back().dstOffset + regions.back().size == dst) {
        regions.back().size += a.unit_bytes;  // staging rows are consecutive too
      } else {
        regions.push_back({at, dst, a.unit_bytes});
      }
      at += a.unit_bytes;
    }
    vkCmdCopyBuffer(cb, staging.get(), a.buffer->get(), static_cast<std::uint32_t>(regions.size()), regions.data());
  }
  after_copies(cb);
  return submit_and_wait(ctx, slot, what);
}

VkStatus copy_unit_rows(VulkanContext& ctx, const CommandSlot& slot, std::span<const UnitArray> from,
                        std::span<const UnitArray> to, std::uint32_t units, const char* what) {
  if (from.size() != to.size()) return bad(what, "different buffer lists");
  for (std::size_t i = 0; i < from.size(); ++i) {
    const VkDeviceSize bytes = VkDeviceSize{units} * from[i].unit_bytes;
    if (from[i].unit_bytes != to[i].unit_bytes || bytes > from[i].buffer->size() || bytes > to[i].buffer->size())
      return bad(what, "buffer " + std::to_string(i) + " cannot hold " + std::to_string(units) + " units");
  }
  VkStatus s = slot.begin(what);
  if (!s.ok()) return s;
  VkCommandBuffer cb = slot.cmd.handle;
  for (std::size_t i = 0; i < from.size(); ++i) {
    const VkBufferCopy c{0, 0, VkDeviceSize{units} * from[i].unit_bytes};
    if (c.size > 0) vkCmdCopyBuffer(cb, from[i].buffer->get(), to[i].buffer->get(), 1, &c);
  }
  after_copies(cb);
  return submit_and_wait(ctx, slot, what);
}

}  // namespace posecast::vk
