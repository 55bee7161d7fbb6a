// VulkanContext: the one place that creates the Vulkan instance, picks the physical device, owns
// the logical device and its compute queue, and hands out small RAII wrappers for the resources
// the compute passes need. Plain Vulkan 1.2 C API. Errors are values (VkStatus); nothing throws.
// A status with device_lost() or out_of_memory() tells the caller to fall back to the CPU backend.
#pragma once

#include <vulkan/vulkan.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace posecast::vk {

// Result of a Vulkan operation: VK_SUCCESS or the failing code with what was being done.
struct VkStatus {
  VkResult result = VK_SUCCESS;
  std::string message;  // "vkCreateBuffer (pose contributors): VK_ERROR_OUT_OF_DEVICE_MEMORY"; "" on success

  bool ok() const { return result == VK_SUCCESS; }
  bool device_lost() const { return result == VK_ERROR_DEVICE_LOST; }
  bool out_of_memory() const {
    return result == VK_ERROR_OUT_OF_DEVICE_MEMORY || result == VK_ERROR_OUT_OF_HOST_MEMORY;
  }
  static VkStatus success() { return {}; }
  static VkStatus failure(VkResult r, std::string what);
};

const char* result_name(VkResult r);

// A value or the status that explains its absence.
template <class T>
class VkExpected {
 public:
  VkExpected(T value) : value_(std::move(value)) {}  // NOLINT: implicit on purpose
  VkExpected(VkStatus status) : status_(std::move(status)) {}  // NOLINT
  bool ok() const { return value_.has_value(); }
  const VkStatus& status() const { return status_; }
  T& value() { return *value_; }
  T&& take() { return std::move(*value_); }

 private:
  std::optional<T> value_;
  VkStatus status_;  // failure when value_ is empty
};

// One physical device as the instance reports it (for `posecast devices` and selection).
struct DeviceInfo {
  std::uint32_t index = 0;            // enumeration order
  std::string name;                   // VkPhysicalDeviceProperties::deviceName
  VkPhysicalDeviceType type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
  std::uint32_t api_version = 0;      // VK_MAKE_API_VERSION
  std::uint32_t driver_version = 0;   // vendor-encoded
  std::string driver_name;            // VkPhysicalDeviceDriverProperties (Vulkan 1.2)
  std::string driver_info;
  std::uint32_t vendor_id = 0;
  std::vector<std::pair<VkDeviceSize, bool>> heaps;  // (size, device-local) per memory heap
  std::uint32_t max_workgroup_size[3] = {0, 0, 0};
  std::uint32_t max_workgroup_invocations = 0;
  std::uint32_t max_workgroup_count[3] = {0, 0, 0};
  std::uint32_t subgroup_size = 0;    // VkPhysicalDeviceSubgroupProperties (0: not reported)
  bool has_compute_queue = false;
  bool timestamps = false;            // compute queue has timestampValidBits > 0
  std::uint32_t timestamp_valid_bits = 0;  // of the compute queue; timestamps wrap at 2^bits
  float timestamp_period_ns = 0.0f;   // ns per timestamp tick
  bool supports_vulkan_1_2 = false;
};

const char* device_type_name(VkPhysicalDeviceType t);
std::string version_string(std::uint32_t api_version);

struct ContextOptions {
  // "" = automatic (discrete > integrated > virtual > CPU); digits = device index; otherwise a
  // case-insensitive substring of the device name. Env POSECAST_VULKAN_DEVICE is used when empty.
  std::string device_selector;
  // Enable VK_LAYER_KHRONOS_validation (also when env POSECAST_VULKAN_VALIDATION=1). If the layer
  // is not installed the context is created without it; validation_enabled() says which.
  bool validation = false;
  // Capture the driver's statistics of every compute pipeline (VK_KHR_pipeline_executable_properties:
  // registers, local memory, ... as the driver names them) for benchmarks; ignored where the
  // extension is absent (lavapipe). VulkanContext::shader_statistics() returns them.
  bool shader_statistics = false;
  // How long, in microseconds, wait_and_reset polls a fence around the moment its work is
  // expected to end, instead of blocking on it: a host blocked in vkWaitForFences wakes 0.03-0.2
  // ms after the GPU signals (NVIDIA H100, driver 580), time by which every tick's wall time
  // grows and the GPU idles (docs/vulkan-backend.md, "Waiting for the GPU"). The wait first sleeps until this long before the expected end (that
  // fence's previous submission-to-signal time), then polls for up to twice as long, then
  // blocks. So the waiting thread's core is busy for about this long per wait. 0: always block.
  // -1 (kAutoFencePoll): POSECAST_VULKAN_FENCE_POLL_US where set, else kDefaultFencePollUs on
  // GPUs and 0 on CPU devices (lavapipe), whose own threads need the cores a poll would take.
  static constexpr std::int32_t kAutoFencePoll = -1;
  static constexpr std::int32_t kDefaultFencePollUs = 300;
  std::int32_t fence_poll_us = kAutoFencePoll;
};

// One statistic of one compiled pipeline, as the driver reports it.
struct ShaderStatistic {
  std::string name;
  std::string value;
};
struct PipelineStatistics {
  std::string pipeline;  // the `what` given to create_compute_pipeline
  std::vector<ShaderStatistic> values;
};

// True when the Khronos validation layer is installed.
bool validation_layer_available();

// Lists the devices the loader sees (creates and destroys a temporary instance).
VkExpected<std::vector<DeviceInfo>> enumerate_devices();

// Picks a device index from infos for the selector (see ContextOptions); nullopt + reason if
// nothing matches or no device has a compute queue and Vulkan 1.2.
std::optional<std::uint32_t> select_device(const std::vector<DeviceInfo>& infos, const std::string& selector,
                                           std::string* why_not);

class VulkanContext;

// Move-only owner of one Vulkan handle destroyed with vkDestroy*(device, handle, nullptr).
template <class H, void (*Destroy)(VkDevice, H, const VkAllocationCallbacks*)>
class DeviceHandle {
 public:
  DeviceHandle() = default;
  DeviceHandle(VkDevice device, H handle) : device_(device), handle_(handle) {}
  DeviceHandle(DeviceHandle&& o) noexcept : device_(o.device_), handle_(std::exchange(o.handle_, VK_NULL_HANDLE)) {}
  DeviceHandle& operator=(DeviceHandle&& o) noexcept {
    if (this != &o) {
      reset();
      device_ = o.device_;
      handle_ = std::exchange(o.handle_, VK_NULL_HANDLE);
    }
    return *this;
  }
  DeviceHandle(const DeviceHandle&) = delete;
  DeviceHandle& operator=(const DeviceHandle&) = delete;
  ~DeviceHandle() { reset(); }
  void reset() {
    if (handle_ != VK_NULL_HANDLE) Destroy(device_, handle_, nullptr);
    handle_ = VK_NULL_HANDLE;
  }
  H get() const { return handle_; }
  explicit operator bool() const { return handle_ != VK_NULL_HANDLE; }

 private:
  VkDevice device_ = VK_NULL_HANDLE;
  H handle_ = VK_NULL_HANDLE;
};

using ShaderModule = DeviceHandle<VkShaderModule, vkDestroyShaderModule>;
using DescriptorSetLayout = DeviceHandle<VkDescriptorSetLayout, vkDestroyDescriptorSetLayout>;
using DescriptorPool = DeviceHandle<VkDescriptorPool, vkDestroyDescriptorPool>;  // frees its sets
using PipelineLayout = DeviceHandle<VkPipelineLayout, vkDestroyPipelineLayout>;
using Pipeline = DeviceHandle<VkPipeline, vkDestroyPipeline>;
using CommandPool = DeviceHandle<VkCommandPool, vkDestroyCommandPool>;            // frees its buffers
using Fence = DeviceHandle<VkFence, vkDestroyFence>;
using QueryPool = DeviceHandle<VkQueryPool, vkDestroyQueryPool>;

// Where a buffer lives and how the host reaches it.
enum class MemoryKind {
  kDevice,    // device-local, not mapped; reached through copies
  kUpload,    // host-visible + coherent, mapped; host writes, GPU reads (staging or direct)
  kReadback,  // host-visible (+cached when offered), mapped; GPU writes, host reads
  // host-visible + coherent (+cached when offered), mapped: the GPU writes and the host reads and
  // writes in place, with no flush or invalidate (every device offers coherent host memory)
  kShared,
};

// A VkBuffer with its own VkDeviceMemory (persistently mapped for every kind but kDevice).
class Buffer {
 public:
  Buffer() = default;
  Buffer(Buffer&& o) noexcept;
  Buffer& operator=(Buffer&& o) noexcept;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  ~Buffer();

  VkBuffer get() const { return buffer_; }
  VkDeviceSize size() const { return size_; }
  void* mapped() const { return mapped_; }  // nullptr for kDevice
  bool coherent() const { return coherent_; }
  // For non-coherent readback memory: make GPU writes visible to the host before reading.
  VkStatus invalidate() const;

 private:
  friend class VulkanContext;
  VkDevice device_ = VK_NULL_HANDLE;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  VkDeviceSize size_ = 0;
  void* mapped_ = nullptr;
  bool coherent_ = true;
  void release();
};

// A command buffer allocated from a CommandPool (freed with the pool).
struct CommandBuffer {
  VkCommandBuffer handle = VK_NULL_HANDLE;
};

class VulkanContext;

// What a GPU stage records into and waits on: one command buffer with its pool and fence, and a
// timestamp pool when the queue has timestamps (GpuPoseEvaluator, GpuStateMachine).
struct CommandSlot {
  CommandPool pool;
  CommandBuffer cmd;
  Fence fence;
  QueryPool timestamps;  // empty without timestamps (DeviceInfo::timestamps)

  static VkExpected<CommandSlot> create(VulkanContext& ctx, std::uint32_t timestamp_count, const char* what);
  bool has_timestamps() const { return static_cast<bool>(timestamps); }
  // Resets the command buffer and begins it for one submission; `what` names the step in errors.
  VkStatus begin(const char* what) const;
  VkStatus end(const char* what) const;
};

// A global memory barrier (Vulkan 1.0 style, valid in 1.2): src writes visible to dst accesses.
void memory_barrier(VkCommandBuffer cb, VkPipelineStageFlags src, VkAccessFlags src_access, VkPipelineStageFlags dst,
                    VkAccessFlags dst_access);

class VulkanContext {
 public:
  // Creates instance, device and compute queue. Failure: the status says why (no device, no
  // match for the selector, driver error).
  static VkExpected<std::unique_ptr<VulkanContext>> create(const ContextOptions& options);
  ~VulkanContext();
  VulkanContext(const VulkanContext&) = delete;
  VulkanContext& operator=(const VulkanContext&) = delete;

  VkDevice device() const { return device_; }
  VkPhysicalDevice physical_device() const { return physical_; }
  VkQueue queue() const { return queue_; }
  std::uint32_t queue_family() const { return queue_family_; }
  const DeviceInfo& info() const { return info_; }
  const VkPhysicalDeviceLimits& limits() const { return limits_; }
  bool validation_enabled() const { return validation_enabled_; }

  // Validation messages (warnings and errors) received since creation or the last clear.
  std::vector<std::string> validation_messages() const;
  void clear_validation_messages();

  VkExpected<Buffer> create_buffer(VkDeviceSize size, VkBufferUsageFlags usage, MemoryKind kind,
                                   const char* what);
  VkExpected<ShaderModule> create_shader_module(std::span<const std::uint32_t> spirv, const char* what);
  VkExpected<DescriptorSetLayout> create_storage_set_layout(std::uint32_t binding_count, const char* what);
  VkExpected<DescriptorPool> create_descriptor_pool(std::uint32_t max_sets, std::uint32_t storage_buffers,
                                                    const char* what);
  VkExpected<VkDescriptorSet> allocate_descriptor_set(const DescriptorPool& pool,
                                                      const DescriptorSetLayout& layout, const char* what);
  // Binds buffers[i] to binding i of the set (whole range).
  void write_storage_set(VkDescriptorSet set, std::span<const VkBuffer> buffers);
  VkExpected<PipelineLayout> create_pipeline_layout(const DescriptorSetLayout& set_layout,
                                                    std::uint32_t push_constant_bytes, const char* what);
  // specialization: values of the shader's specialization constants 0, 1, ... (4-byte each).
  VkExpected<Pipeline> create_compute_pipeline(const PipelineLayout& layout, std::span<const std::uint32_t> spirv,
                                               const char* what, std::span<const std::uint32_t> specialization = {});
  // Driver statistics of the pipelines created so far (empty unless ContextOptions::shader_statistics
  // and the device supports them).
  std::vector<PipelineStatistics> shader_statistics() const;
  VkExpected<CommandPool> create_command_pool(const char* what);
  VkExpected<CommandBuffer> allocate_command_buffer(const CommandPool& pool, const char* what);
  VkExpected<Fence> create_fence(const char* what);
  VkExpected<QueryPool> create_timestamp_pool(std::uint32_t count, const char* what);

  // Submits one command buffer and signals fence.
  VkStatus submit(CommandBuffer cmd, const Fence& fence, const char* what);
  // Waits for fence (timeout in ns) and resets it; sleeps, then polls, around the expected end
  // (ContextOptions::fence_poll_us).
  VkStatus wait_and_reset(const Fence& fence, std::uint64_t timeout_ns, const char* what);
  // The poll window in microseconds after ContextOptions::fence_poll_us was resolved (0: blocks).
  std::uint32_t fence_poll_us() const { return fence_poll_ns_ / 1000u; }

  // One reading of the device's timestamp clock and the host's CLOCK_MONOTONIC taken together
  // (VK_EXT_calibrated_timestamps), to place GPU timestamps on the host's time line; nullopt where
  // the device lacks the extension or either time domain.
  struct ClockPair {
    std::uint64_t device_ticks = 0;
    std::uint64_t host_ns = 0;  // CLOCK_MONOTONIC
  };
  std::optional<ClockPair> calibrate() const;

  // Records + submits + waits for a one-off copy host data -> device buffer (through staging).
  VkStatus upload(const Buffer& dst, VkDeviceSize dst_offset, const void* data, VkDeviceSize bytes,
                  const char* what);
  // Records + submits + waits for a one-off copy device buffer -> host memory (through readback).
  VkStatus download(const Buffer& src, VkDeviceSize src_offset, void* data, VkDeviceSize bytes, const char* what);

 private:
  VulkanContext() = default;
  VkStatus init(const ContextOptions& options);
  VkStatus copy_and_wait(const Buffer& src, const Buffer& dst, const VkBufferCopy& region, bool to_host,
                         const char* what);
  void record_statistics(VkPipeline pipeline, const char* what);
  std::optional<std::uint32_t> find_memory_type(std::uint32_t type_bits, VkMemoryPropertyFlags required,
                                                VkMemoryPropertyFlags preferred) const;

  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  std::uint32_t queue_family_ = 0;
  DeviceInfo info_;
  VkPhysicalDeviceLimits limits_{};
  VkPhysicalDeviceMemoryProperties memory_{};
  bool validation_enabled_ = false;
  std::uint32_t fence_poll_ns_ = 0;
  // Per fence: when it was last submitted and how long that submission took to signal (as the
  // host saw it; negative before the first), for the poll around the expected end.
  struct FenceTiming {
    std::uint64_t submitted_ns = 0;
    std::int64_t last_ns = -1;
  };
  std::mutex fence_timing_mutex_;
  std::vector<std::pair<VkFence, FenceTiming>> fence_timing_;
  bool statistics_enabled_ = false;
  std::vector<PipelineStatistics> statistics_;
  PFN_vkGetCalibratedTimestampsEXT get_calibrated_timestamps_ = nullptr;  // null: no calibration

  struct Messages {
    mutable std::mutex mutex;
    std::vector<std::string> list;
  };
  std::unique_ptr<Messages> messages_ = std::make_unique<Messages>();  // stable address for the callback
  static VKAPI_ATTR VkBool32 VKAPI_CALL on_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                   VkDebugUtilsMessageTypeFlagsEXT types,
                                                   const VkDebugUtilsMessengerCallbackDataEXT* data, void* user);
};

}  // namespace posecast::vk
