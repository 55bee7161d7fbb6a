#include "vulkan/unit_edits.h"

#include <algorithm>
#include <cstring>
#include <iterator>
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

// Words per unit (1: the unit's bytes as one word where they lie side by side).
std::uint32_t unit_words(const UnitArray& a) {
  return a.plane_units > 0 ? static_cast<std::uint32_t>(a.unit_bytes / kPlaneWordBytes) : 1u;
}

// Where unit u's word w lies in the buffer.
VkDeviceSize unit_word_offset(const UnitArray& a, std::uint32_t u, std::uint32_t w) {
  if (a.plane_units == 0) return VkDeviceSize{u} * a.unit_bytes;
  return (VkDeviceSize{w} * a.plane_units + u) * kPlaneWordBytes;
}

// Units the buffer holds (plane_units, or as many rows as fit).
VkDeviceSize units_in(const UnitArray& a) {
  if (a.unit_bytes == 0) return 0;
  const VkDeviceSize rows = a.buffer->size() / a.unit_bytes;
  return a.plane_units > 0 ? std::min<VkDeviceSize>(a.plane_units, rows) : rows;
}

VkDeviceSize word_bytes(const UnitArray& a) { return a.plane_units > 0 ? kPlaneWordBytes : a.unit_bytes; }

// Planes need whole words per unit.
bool planes_valid(const UnitArray& a) { return a.plane_units == 0 || a.unit_bytes % kPlaneWordBytes == 0; }

// Rows (a unit's words side by side) to or from the compact planes of `units` units.
void transpose_units(const UnitArray& a, const void* from, std::uint32_t units, void* to, bool to_planes) {
  const auto* in = static_cast<const unsigned char*>(from);
  auto* out = static_cast<unsigned char*>(to);
  if (a.plane_units == 0) {
    std::memcpy(out, in, VkDeviceSize{units} * a.unit_bytes);
    return;
  }
  const std::uint32_t words = unit_words(a);
  for (std::uint32_t w = 0; w < words; ++w) {
    for (std::uint32_t u = 0; u < units; ++u) {
      const VkDeviceSize plane = (VkDeviceSize{w} * units + u) * kPlaneWordBytes;
      const VkDeviceSize row = VkDeviceSize{u} * a.unit_bytes + VkDeviceSize{w} * kPlaneWordBytes;
      if (to_planes)
        std::memcpy(out + plane, in + row, kPlaneWordBytes);
      else
        std::memcpy(out + row, in + plane, kPlaneWordBytes);
    }
  }
}

// One region per plane between the buffer and a compact copy, recorded in batches on the stack
// (these run every tick where the host supplies contributors or reads the state back).
void record_compact_copies(VkCommandBuffer cb, const UnitArray& a, std::uint32_t units, const Buffer& other,
                           VkDeviceSize other_offset, bool to_buffer) {
  if (units == 0 || a.unit_bytes == 0) return;
  const std::uint32_t words = unit_words(a);
  const VkDeviceSize part = word_bytes(a) * units;
  VkBufferCopy batch[32];
  std::uint32_t n = 0;
  for (std::uint32_t w = 0; w < words; ++w) {
    const VkDeviceSize compact = other_offset + w * part, planar = unit_word_offset(a, 0, w);
    batch[n++] = to_buffer ? VkBufferCopy{compact, planar, part} : VkBufferCopy{planar, compact, part};
    if (n == std::size(batch) || w + 1 == words) {
      if (to_buffer)
        vkCmdCopyBuffer(cb, other.get(), a.buffer->get(), n, batch);
      else
        vkCmdCopyBuffer(cb, a.buffer->get(), other.get(), n, batch);
      n = 0;
    }
  }
}

}  // namespace

void compact_from_rows(const UnitArray& a, const void* rows, std::uint32_t units, void* compact) {
  transpose_units(a, rows, units, compact, true);
}

void rows_from_compact(const UnitArray& a, const void* compact, std::uint32_t units, void* rows) {
  transpose_units(a, compact, units, rows, false);
}


void record_copy_from_compact(VkCommandBuffer cb, const Buffer& src, VkDeviceSize src_offset, const UnitArray& a,
                              std::uint32_t units) {
  record_compact_copies(cb, a, units, src, src_offset, true);
}

void record_copy_to_compact(VkCommandBuffer cb, const UnitArray& a, std::uint32_t units, const Buffer& dst,
                            VkDeviceSize dst_offset) {
  record_compact_copies(cb, a, units, dst, dst_offset, false);
}

VkStatus upload_units(VulkanContext& ctx, const UnitArray& a, std::uint32_t units, const char* what) {
  const VkDeviceSize bytes = VkDeviceSize{units} * a.unit_bytes;
  if (bytes == 0) return {};
  if (!planes_valid(a) || units > units_in(a) || bytes > a.host_bytes)
    return bad(what, std::to_string(units) + " units do not fit the buffer or the host's array");
  VkExpected<Buffer> staging = ctx.create_buffer(bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryKind::kUpload, what);
  if (!staging.ok()) return staging.status();
  compact_from_rows(a, a.host, units, staging.value().mapped());
  VkExpected<CommandSlot> slot = CommandSlot::create(ctx, 0, what);
  if (!slot.ok()) return slot.status();
  VkStatus s = slot.value().begin(what);
  if (!s.ok()) return s;
  record_copy_from_compact(slot.value().cmd.handle, staging.value(), 0, a, units);
  after_copies(slot.value().cmd.handle);
  return submit_and_wait(ctx, slot.value(), what);
}

VkStatus download_units(VulkanContext& ctx, const UnitArray& a, std::uint32_t units, void* rows, const char* what) {
  const VkDeviceSize bytes = VkDeviceSize{units} * a.unit_bytes;
  if (bytes == 0) return {};
  if (!planes_valid(a) || units > units_in(a)) return bad(what, std::to_string(units) + " units do not fit the buffer");
  VkExpected<Buffer> readback = ctx.create_buffer(bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryKind::kReadback, what);
  if (!readback.ok()) return readback.status();
  VkExpected<CommandSlot> slot = CommandSlot::create(ctx, 0, what);
  if (!slot.ok()) return slot.status();
  VkStatus s = slot.value().begin(what);
  if (!s.ok()) return s;
  record_copy_to_compact(slot.value().cmd.handle, a, units, readback.value(), 0);
  after_copies(slot.value().cmd.handle);
  s = submit_and_wait(ctx, slot.value(), what);
  if (s.ok()) s = readback.value().invalidate();
  if (!s.ok()) return s;
  rows_from_compact(a, readback.value().mapped(), units, rows);
  return {};
}

VkStatus apply_unit_edits(VulkanContext& ctx, const CommandSlot& slot, Buffer& staging,
                          std::span<const UnitArray> arrays, const UnitEdits& edits, const char* what) {
  if (edits.moves.empty() && edits.host_slots.empty()) return {};
  // Every slot inside every buffer, and every host row inside its array, before anything is recorded.
  VkDeviceSize row_bytes = 0;
  for (const UnitArray& a : arrays) {
    if (a.unit_bytes == 0) continue;
    if (!planes_valid(a)) return bad(what, "a plane's unit is not whole 16-byte words");
    const VkDeviceSize units = units_in(a);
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

  // The host rows, array after array and word after word, so that consecutive slots copy as one
  // region (in planes as in rows).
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
      const VkDeviceSize part = word_bytes(a);
      for (std::uint32_t w = 0; w < unit_words(a); ++w) {
        for (std::uint32_t s : edits.host_slots) {
          std::memcpy(out, host + VkDeviceSize{s} * a.unit_bytes + w * part, part);
          out += part;
        }
      }
    }
  }

  VkStatus s = slot.begin(what);
  if (!s.ok()) return s;
  VkCommandBuffer cb = slot.cmd.handle;
  std::vector<VkBufferCopy> regions;
  for (const UnitMove& m : edits.moves) {
    for (const UnitArray& a : arrays) {
      if (a.unit_bytes == 0) continue;
      regions.clear();
      for (std::uint32_t w = 0; w < unit_words(a); ++w)
        regions.push_back({unit_word_offset(a, m.from, w), unit_word_offset(a, m.to, w), word_bytes(a)});
      vkCmdCopyBuffer(cb, a.buffer->get(), a.buffer->get(), static_cast<std::uint32_t>(regions.size()), regions.data());
    }
    // The next move may read the slot this one wrote (a unit moved twice).
    memory_barrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
                   VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT);
  }
  VkDeviceSize at = 0;
  for (const UnitArray& a : arrays) {
    if (a.unit_bytes == 0 || host_units == 0) continue;
    regions.clear();
    const VkDeviceSize part = word_bytes(a);
    for (std::uint32_t w = 0; w < unit_words(a); ++w) {
      bool first = true;
      for (std::uint32_t u : edits.host_slots) {
        const VkDeviceSize dst = unit_word_offset(a, u, w);
        if (!first && regions.back().dstOffset + regions.back().size == dst) {
          regions.back().size += part;  // staging words are consecutive too
        } else {
          regions.push_back({at, dst, part});
        }
        first = false;
        at += part;
      }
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
    if (from[i].unit_bytes != to[i].unit_bytes || (from[i].plane_units == 0) != (to[i].plane_units == 0) ||
        !planes_valid(from[i]) || (from[i].unit_bytes > 0 && (units > units_in(from[i]) || units > units_in(to[i]))))
      return bad(what, "buffer " + std::to_string(i) + " cannot hold " + std::to_string(units) + " units");
  }
  VkStatus s = slot.begin(what);
  if (!s.ok()) return s;
  VkCommandBuffer cb = slot.cmd.handle;
  std::vector<VkBufferCopy> regions;
  for (std::size_t i = 0; i < from.size(); ++i) {
    if (units == 0 || from[i].unit_bytes == 0) continue;
    // Planes of different capacities: each word's plane moves as one region.
    regions.clear();
    for (std::uint32_t w = 0; w < unit_words(from[i]); ++w)
      regions.push_back({unit_word_offset(from[i], 0, w), unit_word_offset(to[i], 0, w), units * word_bytes(from[i])});
    vkCmdCopyBuffer(cb, from[i].buffer->get(), to[i].buffer->get(), static_cast<std::uint32_t>(regions.size()),
                    regions.data());
  }
  after_copies(cb);
  return submit_and_wait(ctx, slot, what);
}

}  // namespace posecast::vk
