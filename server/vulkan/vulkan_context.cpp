#include "vulkan/vulkan_context.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdlib>
#include <cstring>

namespace posecast::vk {

namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

bool has_device_extension(VkPhysicalDevice pd, const char* name) {
  std::uint32_t n = 0;
  if (vkEnumerateDeviceExtensionProperties(pd, nullptr, &n, nullptr) != VK_SUCCESS) return false;
  std::vector<VkExtensionProperties> exts(n);
  if (vkEnumerateDeviceExtensionProperties(pd, nullptr, &n, exts.data()) != VK_SUCCESS) return false;
  for (const VkExtensionProperties& e : exts)
    if (std::strcmp(e.extensionName, name) == 0) return true;
  return false;
}

// The device offers VK_EXT_calibrated_timestamps with both its own and the host's monotonic clock.
bool calibrateable(VkInstance instance, VkPhysicalDevice pd) {
  if (!has_device_extension(pd, VK_EXT_CALIBRATED_TIMESTAMPS_EXTENSION_NAME)) return false;
  auto domains_of = reinterpret_cast<PFN_vkGetPhysicalDeviceCalibrateableTimeDomainsEXT>(
      vkGetInstanceProcAddr(instance, "vkGetPhysicalDeviceCalibrateableTimeDomainsEXT"));
  if (domains_of == nullptr) return false;
  std::uint32_t n = 0;
  if (domains_of(pd, &n, nullptr) != VK_SUCCESS) return false;
  std::vector<VkTimeDomainEXT> domains(n);
  if (domains_of(pd, &n, domains.data()) != VK_SUCCESS) return false;
  auto has = [&](VkTimeDomainEXT d) { return std::find(domains.begin(), domains.end(), d) != domains.end(); };
  return has(VK_TIME_DOMAIN_DEVICE_EXT) && has(VK_TIME_DOMAIN_CLOCK_MONOTONIC_EXT);
}

std::uint64_t steady_ns() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count());
}

bool env_flag(const char* name) {
  const char* v = std::getenv(name);
  return v != nullptr && v[0] != '\0' && std::strcmp(v, "0") != 0;
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

int type_rank(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
    default: return 4;
  }
}

VkStatus make_instance(bool validation, VkInstance* out) {
  VkApplicationInfo app{};
  app.sType = VK_STRUCTURE_TYPE_APPLICATION_INFO;
  app.pApplicationName = "posecast";
  app.pEngineName = "posecast";
  app.apiVersion = VK_API_VERSION_1_2;
  std::vector<const char*> layers;
  std::vector<const char*> extensions;
  if (validation) {
    layers.push_back(kValidationLayer);
    extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
  }
  VkInstanceCreateInfo ci{};
  ci.sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO;
  ci.pApplicationInfo = &app;
  ci.enabledLayerCount = static_cast<std::uint32_t>(layers.size());
  ci.ppEnabledLayerNames = layers.data();
  ci.enabledExtensionCount = static_cast<std::uint32_t>(extensions.size());
  ci.ppEnabledExtensionNames = extensions.data();
  VkResult r = vkCreateInstance(&ci, nullptr, out);
  if (r != VK_SUCCESS) return VkStatus::failure(r, "vkCreateInstance");
  return {};
}

std::optional<std::uint32_t> compute_family(VkPhysicalDevice pd, std::uint32_t* timestamp_bits) {
  std::uint32_t n = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(pd, &n, nullptr);
  std::vector<VkQueueFamilyProperties> fams(n);
  vkGetPhysicalDeviceQueueFamilyProperties(pd, &n, fams.data());
  // Prefer a compute queue without graphics (dedicated compute on discrete GPUs), else any.
  std::optional<std::uint32_t> best;
  for (std::uint32_t i = 0; i < n; ++i) {
    if ((fams[i].queueFlags & VK_QUEUE_COMPUTE_BIT) == 0) continue;
    const bool dedicated = (fams[i].queueFlags & VK_QUEUE_GRAPHICS_BIT) == 0;
    if (!best || (dedicated && (fams[*best].queueFlags & VK_QUEUE_GRAPHICS_BIT) != 0)) best = i;
  }
  if (best && timestamp_bits) *timestamp_bits = fams[*best].timestampValidBits;
  return best;
}

DeviceInfo describe(VkPhysicalDevice pd, std::uint32_t index) {
  DeviceInfo d;
  d.index = index;
  VkPhysicalDeviceDriverProperties driver{};
  driver.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES;
  VkPhysicalDeviceSubgroupProperties subgroup{};
  subgroup.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES;
  driver.pNext = &subgroup;
  VkPhysicalDeviceProperties2 props{};
  props.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2;
  VkPhysicalDeviceProperties basic{};
  vkGetPhysicalDeviceProperties(pd, &basic);
  const bool v12 = basic.apiVersion >= VK_API_VERSION_1_2;
  if (v12) {
    props.pNext = &driver;
    vkGetPhysicalDeviceProperties2(pd, &props);
    d.driver_name = driver.driverName;
    d.driver_info = driver.driverInfo;
    d.subgroup_size = subgroup.subgroupSize;
  } else {
    props.properties = basic;
  }
  const VkPhysicalDeviceProperties& p = props.properties;
  d.name = p.deviceName;
  d.type = p.deviceType;
  d.api_version = p.apiVersion;
  d.driver_version = p.driverVersion;
  d.vendor_id = p.vendorID;
  d.supports_vulkan_1_2 = v12;
  for (int i = 0; i < 3; ++i) {
    d.max_workgroup_size[i] = p.limits.maxComputeWorkGroupSize[i];
    d.max_workgroup_count[i] = p.limits.maxComputeWorkGroupCount[i];
  }
  d.max_workgroup_invocations = p.limits.maxComputeWorkGroupInvocations;
  d.timestamp_period_ns = p.limits.timestampPeriod;
  VkPhysicalDeviceMemoryProperties mem{};
  vkGetPhysicalDeviceMemoryProperties(pd, &mem);
  for (std::uint32_t h = 0; h < mem.memoryHeapCount; ++h) {
    d.heaps.emplace_back(mem.memoryHeaps[h].size, (mem.memoryHeaps[h].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT) != 0);
  }
  std::uint32_t bits = 0;
  d.has_compute_queue = compute_family(pd, &bits).has_value();
  d.timestamps = bits > 0;  // the compute queue's timestampValidBits is what the passes rely on
  d.timestamp_valid_bits = bits;
  return d;
}

}  // namespace

const char* result_name(VkResult r) {
  switch (r) {
#define PC_CASE(x) \
  case x: return #x;
    PC_CASE(VK_SUCCESS)
    PC_CASE(VK_NOT_READY)
    PC_CASE(VK_TIMEOUT)
    PC_CASE(VK_INCOMPLETE)
    PC_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
    PC_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
    PC_CASE(VK_ERROR_INITIALIZATION_FAILED)
    PC_CASE(VK_ERROR_DEVICE_LOST)
    PC_CASE(VK_ERROR_MEMORY_MAP_FAILED)
    PC_CASE(VK_ERROR_LAYER_NOT_PRESENT)
    PC_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
    PC_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
    PC_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
    PC_CASE(VK_ERROR_TOO_MANY_OBJECTS)
    PC_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
    PC_CASE(VK_ERROR_FRAGMENTED_POOL)
    PC_CASE(VK_ERROR_UNKNOWN)
    PC_CASE(VK_ERROR_OUT_OF_POOL_MEMORY)
#undef PC_CASE
    default: return "VkResult(other)";
  }
}

VkStatus VkStatus::failure(VkResult r, std::string what) {
  VkStatus s;
  s.result = r == VK_SUCCESS ? VK_ERROR_UNKNOWN : r;
  s.message = std::move(what) + ": " + result_name(r);
  return s;
}

const char* device_type_name(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "cpu";
    default: return "other";
  }
}

std::string version_string(std::uint32_t v) {
  return std::to_string(VK_API_VERSION_MAJOR(v)) + "." + std::to_string(VK_API_VERSION_MINOR(v)) + "." +
         std::to_string(VK_API_VERSION_PATCH(v));
}

bool validation_layer_available() {
  std::uint32_t n = 0;
  if (vkEnumerateInstanceLayerProperties(&n, nullptr) != VK_SUCCESS) return false;
  std::vector<VkLayerProperties> layers(n);
  if (vkEnumerateInstanceLayerProperties(&n, layers.data()) != VK_SUCCESS) return false;
  return std::any_of(layers.begin(), layers.end(),
                     [](const VkLayerProperties& l) { return std::strcmp(l.layerName, kValidationLayer) == 0; });
}

static VkStatus physical_devices(VkInstance instance, std::vector<VkPhysicalDevice>* out) {
  std::uint32_t n = 0;
  VkResult r = vkEnumeratePhysicalDevices(instance, &n, nullptr);
  if (r != VK_SUCCESS) return VkStatus::failure(r, "vkEnumeratePhysicalDevices");
  out->resize(n);
  r = vkEnumeratePhysicalDevices(instance, &n, out->data());
  if (r != VK_SUCCESS && r != VK_INCOMPLETE) return VkStatus::failure(r, "vkEnumeratePhysicalDevices");
  out->resize(n);
  return {};
}

VkExpected<std::vector<DeviceInfo>> enumerate_devices() {
  VkInstance instance = VK_NULL_HANDLE;
  VkStatus s = make_instance(false, &instance);
  if (!s.ok()) return s;
  std::vector<VkPhysicalDevice> pds;
  s = physical_devices(instance, &pds);
  std::vector<DeviceInfo> infos;
  if (s.ok()) {
    for (std::uint32_t i = 0; i < pds.size(); ++i) infos.push_back(describe(pds[i], i));
  }
  vkDestroyInstance(instance, nullptr);
  if (!s.ok()) return s;
  return infos;
}

std::optional<std::uint32_t> select_device(const std::vector<DeviceInfo>& infos, const std::string& selector,
                                           std::string* why_not) {
  auto usable = [](const DeviceInfo& d) { return d.has_compute_queue && d.supports_vulkan_1_2; };
  auto fail = [&](std::string why) -> std::optional<std::uint32_t> {
    if (why_not) *why_not = std::move(why);
    return std::nullopt;
  };
  if (infos.empty()) return fail("no Vulkan device found");
  if (!selector.empty()) {
    const bool digits = std::all_of(selector.begin(), selector.end(),
                                    [](char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; });
    std::optional<std::uint32_t> hit;
    if (digits) {
      const unsigned long idx = std::strtoul(selector.c_str(), nullptr, 10);
      if (idx >= infos.size()) {
        return fail("device index " + selector + " out of range (" + std::to_string(infos.size()) + " devices)");
      }
      hit = static_cast<std::uint32_t>(idx);
    } else {
      const std::string needle = lower(selector);
      for (const DeviceInfo& d : infos) {
        if (lower(d.name).find(needle) != std::string::npos) {
          hit = d.index;
          break;  // D3 style: lowest index wins
        }
      }
      if (!hit) return fail("no device name contains '" + selector + "'");
    }
    if (!usable(infos[*hit])) {
      return fail("device " + std::to_string(*hit) + " (" + infos[*hit].name +
                  ") lacks Vulkan 1.2 or a compute queue");
    }
    return hit;
  }
  std::optional<std::uint32_t> best;
  for (const DeviceInfo& d : infos) {
    if (!usable(d)) continue;
    if (!best || type_rank(d.type) < type_rank(infos[*best].type)) best = d.index;
  }
  if (!best) return fail("no device with Vulkan 1.2 and a compute queue");
  return best;
}

// ---------------------------------------------------------------------------------------------
// Buffer

Buffer::Buffer(Buffer&& o) noexcept { *this = std::move(o); }

Buffer& Buffer::operator=(Buffer&& o) noexcept {
  if (this != &o) {
    release();
    device_ = o.device_;
    buffer_ = std::exchange(o.buffer_, VK_NULL_HANDLE);
    memory_ = std::exchange(o.memory_, VK_NULL_HANDLE);
    size_ = std::exchange(o.size_, 0);
    mapped_ = std::exchange(o.mapped_, nullptr);
    coherent_ = o.coherent_;
  }
  return *this;
}

Buffer::~Buffer() { release(); }

void Buffer::release() {
  if (buffer_ != VK_NULL_HANDLE) vkDestroyBuffer(device_, buffer_, nullptr);
  if (memory_ != VK_NULL_HANDLE) vkFreeMemory(device_, memory_, nullptr);  // unmaps implicitly
  buffer_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
  mapped_ = nullptr;
}

VkStatus Buffer::invalidate() const {
  if (coherent_ || memory_ == VK_NULL_HANDLE) return {};
  VkMappedMemoryRange range{};
  range.sType = VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE;
  range.memory = memory_;
  range.offset = 0;
  range.size = VK_WHOLE_SIZE;
  VkResult r = vkInvalidateMappedMemoryRanges(device_, 1, &range);
  if (r != VK_SUCCESS) return VkStatus::failure(r, "vkInvalidateMappedMemoryRanges");
  return {};
}

// ---------------------------------------------------------------------------------------------
// VulkanContext

VkExpected<std::unique_ptr<VulkanContext>> VulkanContext::create(const ContextOptions& options) {
  std::unique_ptr<VulkanContext> ctx(new VulkanContext());
  VkStatus s = ctx->init(options);
  if (!s.ok()) return s;
  return ctx;
}

VkBool32 VulkanContext::on_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                   VkDebugUtilsMessageTypeFlagsEXT /*types*/,
                                   const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  auto* m = static_cast<Messages*>(user);
  const char* level = (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) ? "error" : "warning";
  std::lock_guard<std::mutex> lock(m->mutex);
  m->list.push_back(std::string(level) + ": " + (data && data->pMessage ? data->pMessage : "(no message)"));
  return VK_FALSE;
}

VkStatus VulkanContext::init(const ContextOptions& options) {
  const bool want_validation = options.validation || env_flag("POSECAST_VULKAN_VALIDATION");
  validation_enabled_ = want_validation && validation_layer_available();
  VkStatus s = make_instance(validation_enabled_, &instance_);
  if (!s.ok()) return s;

  if (validation_enabled_) {
    auto create_messenger = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkCreateDebugUtilsMessengerEXT"));
    if (create_messenger == nullptr) {
      return VkStatus::failure(VK_ERROR_EXTENSION_NOT_PRESENT, "vkCreateDebugUtilsMessengerEXT");
    }
    VkDebugUtilsMessengerCreateInfoEXT mi{};
    mi.sType = VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT;
    mi.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    mi.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                     VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    mi.pfnUserCallback = &VulkanContext::on_message;
    mi.pUserData = messages_.get();
    VkResult r = create_messenger(instance_, &mi, nullptr, &messenger_);
    if (r != VK_SUCCESS) return VkStatus::failure(r, "vkCreateDebugUtilsMessengerEXT");
  }

  std::vector<VkPhysicalDevice> pds;
  s = physical_devices(instance_, &pds);
  if (!s.ok()) return s;
  std::vector<DeviceInfo> infos;
  for (std::uint32_t i = 0; i < pds.size(); ++i) infos.push_back(describe(pds[i], i));
  std::string selector = options.device_selector;
  if (selector.empty()) {
    const char* env = std::getenv("POSECAST_VULKAN_DEVICE");
    if (env != nullptr) selector = env;
  }
  std::string why;
  const std::optional<std::uint32_t> pick = select_device(infos, selector, &why);
  if (!pick) return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "device selection: " + why);
  physical_ = pds[*pick];
  info_ = infos[*pick];
  std::int32_t poll_us = options.fence_poll_us;
  if (poll_us < 0) {
    const char* env = std::getenv("POSECAST_VULKAN_FENCE_POLL_US");
    if (env != nullptr && *env != '\0') {
      poll_us = static_cast<std::int32_t>(std::clamp(std::strtol(env, nullptr, 10), 0L, 100000L));
    } else {
      poll_us = info_.type == VK_PHYSICAL_DEVICE_TYPE_CPU ? 0 : ContextOptions::kDefaultFencePollUs;
    }
  }
  fence_poll_ns_ = static_cast<std::uint32_t>(std::min(poll_us, 100000)) * 1000u;
  VkPhysicalDeviceProperties props{};
  vkGetPhysicalDeviceProperties(physical_, &props);
  limits_ = props.limits;
  vkGetPhysicalDeviceMemoryProperties(physical_, &memory_);
  queue_family_ = *compute_family(physical_, nullptr);

  const float priority = 1.0f;
  VkDeviceQueueCreateInfo qi{};
  qi.sType = VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO;
  qi.queueFamilyIndex = queue_family_;
  qi.queueCount = 1;
  qi.pQueuePriorities = &priority;
  VkDeviceCreateInfo di{};
  di.sType = VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO;
  di.queueCreateInfoCount = 1;
  di.pQueueCreateInfos = &qi;
  std::vector<const char*> device_extensions;
  VkPhysicalDevicePipelineExecutablePropertiesFeaturesKHR exec_features{};
  exec_features.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PIPELINE_EXECUTABLE_PROPERTIES_FEATURES_KHR;
  if (options.shader_statistics && has_device_extension(physical_, VK_KHR_PIPELINE_EXECUTABLE_PROPERTIES_EXTENSION_NAME)) {
    device_extensions.push_back(VK_KHR_PIPELINE_EXECUTABLE_PROPERTIES_EXTENSION_NAME);
    exec_features.pipelineExecutableInfo = VK_TRUE;
    di.pNext = &exec_features;
    statistics_enabled_ = true;
  }
  const bool calibrated = calibrateable(instance_, physical_);
  if (calibrated) device_extensions.push_back(VK_EXT_CALIBRATED_TIMESTAMPS_EXTENSION_NAME);
  di.enabledExtensionCount = static_cast<std::uint32_t>(device_extensions.size());
  di.ppEnabledExtensionNames = device_extensions.data();
  VkResult r = vkCreateDevice(physical_, &di, nullptr, &device_);
  if (r != VK_SUCCESS) return VkStatus::failure(r, "vkCreateDevice (" + info_.name + ")");
  vkGetDeviceQueue(device_, queue_family_, 0, &queue_);
  if (calibrated) {
    get_calibrated_timestamps_ = reinterpret_cast<PFN_vkGetCalibratedTimestampsEXT>(
        vkGetDeviceProcAddr(device_, "vkGetCalibratedTimestampsEXT"));
  }
  return {};
}

std::optional<VulkanContext::ClockPair> VulkanContext::calibrate() const {
  if (get_calibrated_timestamps_ == nullptr) return std::nullopt;
  VkCalibratedTimestampInfoEXT infos[2]{};
  infos[0].sType = infos[1].sType = VK_STRUCTURE_TYPE_CALIBRATED_TIMESTAMP_INFO_EXT;
  infos[0].timeDomain = VK_TIME_DOMAIN_DEVICE_EXT;
  infos[1].timeDomain = VK_TIME_DOMAIN_CLOCK_MONOTONIC_EXT;
  std::uint64_t values[2] = {};
  std::uint64_t deviation = 0;
  if (get_calibrated_timestamps_(device_, 2, infos, values, &deviation) != VK_SUCCESS) return std::nullopt;
  return ClockPair{values[0], values[1]};
}

VulkanContext::~VulkanContext() {
  if (device_ != VK_NULL_HANDLE) {
    vkDeviceWaitIdle(device_);
    vkDestroyDevice(device_, nullptr);
  }
  if (messenger_ != VK_NULL_HANDLE) {
    auto destroy = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
    if (destroy != nullptr) destroy(instance_, messenger_, nullptr);
  }
  if (instance_ != VK_NULL_HANDLE) vkDestroyInstance(instance_, nullptr);
}

std::vector<std::string> VulkanContext::validation_messages() const {
  std::lock_guard<std::mutex> lock(messages_->mutex);
  return messages_->list;
}

void VulkanContext::clear_validation_messages() {
  std::lock_guard<std::mutex> lock(messages_->mutex);
  messages_->list.clear();
}

std::optional<std::uint32_t> VulkanContext::find_memory_type(std::uint32_t type_bits, VkMemoryPropertyFlags required,
                                                             VkMemoryPropertyFlags preferred) const {
  std::optional<std::uint32_t> fallback;
  for (std::uint32_t i = 0; i < memory_.memoryTypeCount; ++i) {
    if ((type_bits & (1u << i)) == 0) continue;
    const VkMemoryPropertyFlags f = memory_.memoryTypes[i].propertyFlags;
    if ((f & required) != required) continue;
    if ((f & preferred) == preferred) return i;
    if (!fallback) fallback = i;
  }
  return fallback;
}

VkExpected<Buffer> VulkanContext::create_buffer(VkDeviceSize size, VkBufferUsageFlags usage, MemoryKind kind,
                                                const char* what) {
  Buffer b;
  b.device_ = device_;
  b.size_ = size;
  VkBufferCreateInfo bi{};
  bi.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
  bi.size = size;
  bi.usage = usage;
  bi.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  VkResult r = vkCreateBuffer(device_, &bi, nullptr, &b.buffer_);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkCreateBuffer (") + what + ")");
  VkMemoryRequirements req{};
  vkGetBufferMemoryRequirements(device_, b.buffer_, &req);
  VkMemoryPropertyFlags required = 0;
  VkMemoryPropertyFlags preferred = 0;
  switch (kind) {
    case MemoryKind::kDevice: preferred = VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT; break;
    case MemoryKind::kUpload:
      required = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
      break;
    case MemoryKind::kReadback:
      required = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT;
      preferred = VK_MEMORY_PROPERTY_HOST_CACHED_BIT;
      break;
    case MemoryKind::kShared:
      required = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
      preferred = VK_MEMORY_PROPERTY_HOST_CACHED_BIT;
      break;
  }
  const std::optional<std::uint32_t> type = find_memory_type(req.memoryTypeBits, required, preferred);
  if (!type) {
    return VkStatus::failure(VK_ERROR_OUT_OF_DEVICE_MEMORY, std::string("no memory type for ") + what);
  }
  VkMemoryAllocateInfo ai{};
  ai.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
  ai.allocationSize = req.size;
  ai.memoryTypeIndex = *type;
  r = vkAllocateMemory(device_, &ai, nullptr, &b.memory_);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkAllocateMemory (") + what + ")");
  r = vkBindBufferMemory(device_, b.buffer_, b.memory_, 0);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkBindBufferMemory (") + what + ")");
  b.coherent_ = (memory_.memoryTypes[*type].propertyFlags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT) != 0;
  if (kind != MemoryKind::kDevice) {
    r = vkMapMemory(device_, b.memory_, 0, VK_WHOLE_SIZE, 0, &b.mapped_);
    if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkMapMemory (") + what + ")");
  }
  return b;
}

VkExpected<ShaderModule> VulkanContext::create_shader_module(std::span<const std::uint32_t> spirv, const char* what) {
  VkShaderModuleCreateInfo ci{};
  ci.sType = VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO;
  ci.codeSize = spirv.size_bytes();
  ci.pCode = spirv.data();
  VkShaderModule m = VK_NULL_HANDLE;
  VkResult r = vkCreateShaderModule(device_, &ci, nullptr, &m);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkCreateShaderModule (") + what + ")");
  return ShaderModule(device_, m);
}

VkExpected<DescriptorSetLayout> VulkanContext::create_storage_set_layout(std::uint32_t binding_count,
                                                                         const char* what) {
  std::vector<VkDescriptorSetLayoutBinding> bindings(binding_count);
  for (std::uint32_t i = 0; i < binding_count; ++i) {
    bindings[i] = {};
    bindings[i].binding = i;
    bindings[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    bindings[i].descriptorCount = 1;
    bindings[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
  }
  VkDescriptorSetLayoutCreateInfo ci{};
  ci.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO;
  ci.bindingCount = binding_count;
  ci.pBindings = bindings.data();
  VkDescriptorSetLayout l = VK_NULL_HANDLE;
  VkResult r = vkCreateDescriptorSetLayout(device_, &ci, nullptr, &l);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkCreateDescriptorSetLayout (") + what + ")");
  return DescriptorSetLayout(device_, l);
}

VkExpected<DescriptorPool> VulkanContext::create_descriptor_pool(std::uint32_t max_sets, std::uint32_t storage_buffers,
                                                                 const char* what) {
  VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, storage_buffers};
  VkDescriptorPoolCreateInfo ci{};
  ci.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
  ci.maxSets = max_sets;
  ci.poolSizeCount = 1;
  ci.pPoolSizes = &size;
  VkDescriptorPool p = VK_NULL_HANDLE;
  VkResult r = vkCreateDescriptorPool(device_, &ci, nullptr, &p);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkCreateDescriptorPool (") + what + ")");
  return DescriptorPool(device_, p);
}

VkExpected<VkDescriptorSet> VulkanContext::allocate_descriptor_set(const DescriptorPool& pool,
                                                                   const DescriptorSetLayout& layout,
                                                                   const char* what) {
  VkDescriptorSetLayout l = layout.get();
  VkDescriptorSetAllocateInfo ai{};
  ai.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
  ai.descriptorPool = pool.get();
  ai.descriptorSetCount = 1;
  ai.pSetLayouts = &l;
  VkDescriptorSet set = VK_NULL_HANDLE;
  VkResult r = vkAllocateDescriptorSets(device_, &ai, &set);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkAllocateDescriptorSets (") + what + ")");
  return set;
}

void VulkanContext::write_storage_set(VkDescriptorSet set, std::span<const VkBuffer> buffers) {
  std::vector<VkDescriptorBufferInfo> infos(buffers.size());
  std::vector<VkWriteDescriptorSet> writes(buffers.size());
  for (std::size_t i = 0; i < buffers.size(); ++i) {
    infos[i] = {buffers[i], 0, VK_WHOLE_SIZE};
    writes[i] = {};
    writes[i].sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
    writes[i].dstSet = set;
    writes[i].dstBinding = static_cast<std::uint32_t>(i);
    writes[i].descriptorCount = 1;
    writes[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    writes[i].pBufferInfo = &infos[i];
  }
  vkUpdateDescriptorSets(device_, static_cast<std::uint32_t>(writes.size()), writes.data(), 0, nullptr);
}

VkExpected<PipelineLayout> VulkanContext::create_pipeline_layout(const DescriptorSetLayout& set_layout,
                                                                 std::uint32_t push_constant_bytes, const char* what) {
  VkDescriptorSetLayout l = set_layout.get();
  VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_constant_bytes};
  VkPipelineLayoutCreateInfo ci{};
  ci.sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO;
  ci.setLayoutCount = 1;
  ci.pSetLayouts = &l;
  ci.pushConstantRangeCount = push_constant_bytes > 0 ? 1u : 0u;
  ci.pPushConstantRanges = &range;
  VkPipelineLayout pl = VK_NULL_HANDLE;
  VkResult r = vkCreatePipelineLayout(device_, &ci, nullptr, &pl);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkCreatePipelineLayout (") + what + ")");
  return PipelineLayout(device_, pl);
}

VkExpected<Pipeline> VulkanContext::create_compute_pipeline(const PipelineLayout& layout,
                                                            std::span<const std::uint32_t> spirv, const char* what,
                                                            std::span<const std::uint32_t> specialization) {
  VkExpected<ShaderModule> module = create_shader_module(spirv, what);
  if (!module.ok()) return module.status();
  std::vector<VkSpecializationMapEntry> entries(specialization.size());
  for (std::uint32_t i = 0; i < entries.size(); ++i) entries[i] = {i, i * 4u, 4u};
  VkSpecializationInfo spec{};
  spec.mapEntryCount = static_cast<std::uint32_t>(entries.size());
  spec.pMapEntries = entries.data();
  spec.dataSize = specialization.size_bytes();
  spec.pData = specialization.data();
  VkComputePipelineCreateInfo ci{};
  if (statistics_enabled_) ci.flags |= VK_PIPELINE_CREATE_CAPTURE_STATISTICS_BIT_KHR;
  if (!specialization.empty()) ci.stage.pSpecializationInfo = &spec;
  ci.sType = VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO;
  ci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
  ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  ci.stage.module = module.value().get();
  ci.stage.pName = "main";
  ci.layout = layout.get();
  VkPipeline p = VK_NULL_HANDLE;
  VkResult r = vkCreateComputePipelines(device_, VK_NULL_HANDLE, 1, &ci, nullptr, &p);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkCreateComputePipelines (") + what + ")");
  if (statistics_enabled_) record_statistics(p, what);
  return Pipeline(device_, p);
}

void VulkanContext::record_statistics(VkPipeline pipeline, const char* what) {
  auto get_props = reinterpret_cast<PFN_vkGetPipelineExecutablePropertiesKHR>(
      vkGetDeviceProcAddr(device_, "vkGetPipelineExecutablePropertiesKHR"));
  auto get_stats = reinterpret_cast<PFN_vkGetPipelineExecutableStatisticsKHR>(
      vkGetDeviceProcAddr(device_, "vkGetPipelineExecutableStatisticsKHR"));
  if (get_props == nullptr || get_stats == nullptr) return;
  VkPipelineInfoKHR pi{};
  pi.sType = VK_STRUCTURE_TYPE_PIPELINE_INFO_KHR;
  pi.pipeline = pipeline;
  std::uint32_t n = 0;
  if (get_props(device_, &pi, &n, nullptr) != VK_SUCCESS) return;
  PipelineStatistics out;
  out.pipeline = what;
  for (std::uint32_t e = 0; e < n; ++e) {
    VkPipelineExecutableInfoKHR ei{};
    ei.sType = VK_STRUCTURE_TYPE_PIPELINE_EXECUTABLE_INFO_KHR;
    ei.pipeline = pipeline;
    ei.executableIndex = e;
    std::uint32_t m = 0;
    if (get_stats(device_, &ei, &m, nullptr) != VK_SUCCESS) continue;
    std::vector<VkPipelineExecutableStatisticKHR> stats(m);
    for (auto& st : stats) st.sType = VK_STRUCTURE_TYPE_PIPELINE_EXECUTABLE_STATISTIC_KHR;
    if (get_stats(device_, &ei, &m, stats.data()) != VK_SUCCESS) continue;
    for (std::uint32_t i = 0; i < m; ++i) {
      std::string v;
      switch (stats[i].format) {
        case VK_PIPELINE_EXECUTABLE_STATISTIC_FORMAT_BOOL32_KHR: v = stats[i].value.b32 ? "true" : "false"; break;
        case VK_PIPELINE_EXECUTABLE_STATISTIC_FORMAT_INT64_KHR: v = std::to_string(stats[i].value.i64); break;
        case VK_PIPELINE_EXECUTABLE_STATISTIC_FORMAT_UINT64_KHR: v = std::to_string(stats[i].value.u64); break;
        case VK_PIPELINE_EXECUTABLE_STATISTIC_FORMAT_FLOAT64_KHR: v = std::to_string(stats[i].value.f64); break;
        default: continue;
      }
      out.values.push_back({(n > 1 ? std::to_string(e) + ": " : std::string()) + stats[i].name, v});
    }
  }
  statistics_.push_back(std::move(out));
}

std::vector<PipelineStatistics> VulkanContext::shader_statistics() const { return statistics_; }

VkExpected<CommandPool> VulkanContext::create_command_pool(const char* what) {
  VkCommandPoolCreateInfo ci{};
  ci.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
  ci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  ci.queueFamilyIndex = queue_family_;
  VkCommandPool p = VK_NULL_HANDLE;
  VkResult r = vkCreateCommandPool(device_, &ci, nullptr, &p);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkCreateCommandPool (") + what + ")");
  return CommandPool(device_, p);
}

VkExpected<CommandBuffer> VulkanContext::allocate_command_buffer(const CommandPool& pool, const char* what) {
  VkCommandBufferAllocateInfo ai{};
  ai.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
  ai.commandPool = pool.get();
  ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ai.commandBufferCount = 1;
  CommandBuffer cb;
  VkResult r = vkAllocateCommandBuffers(device_, &ai, &cb.handle);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkAllocateCommandBuffers (") + what + ")");
  return cb;
}

VkExpected<Fence> VulkanContext::create_fence(const char* what) {
  VkFenceCreateInfo ci{};
  ci.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
  VkFence f = VK_NULL_HANDLE;
  VkResult r = vkCreateFence(device_, &ci, nullptr, &f);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkCreateFence (") + what + ")");
  return Fence(device_, f);
}

VkExpected<QueryPool> VulkanContext::create_timestamp_pool(std::uint32_t count, const char* what) {
  VkQueryPoolCreateInfo ci{};
  ci.sType = VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO;
  ci.queryType = VK_QUERY_TYPE_TIMESTAMP;
  ci.queryCount = count;
  VkQueryPool q = VK_NULL_HANDLE;
  VkResult r = vkCreateQueryPool(device_, &ci, nullptr, &q);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkCreateQueryPool (") + what + ")");
  return QueryPool(device_, q);
}

VkStatus VulkanContext::submit(CommandBuffer cmd, const Fence& fence, const char* what) {
  VkSubmitInfo si{};
  si.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
  si.commandBufferCount = 1;
  si.pCommandBuffers = &cmd.handle;
  VkResult r = vkQueueSubmit(queue_, 1, &si, fence.get());
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkQueueSubmit (") + what + ")");
  if (fence_poll_ns_ > 0) {
    const std::uint64_t now = steady_ns();
    std::lock_guard<std::mutex> lock(fence_timing_mutex_);
    auto it = std::find_if(fence_timing_.begin(), fence_timing_.end(), [&](const auto& e) { return e.first == fence.get(); });
    if (it == fence_timing_.end()) {
      // One-off copies submit fences of their own: keep the most recent few, the stages' among them.
      constexpr std::size_t kKeep = 32;
      if (fence_timing_.size() >= kKeep) {
        fence_timing_.erase(std::min_element(fence_timing_.begin(), fence_timing_.end(), [](const auto& a, const auto& b) {
          return a.second.submitted_ns < b.second.submitted_ns;
        }));
      }
      it = fence_timing_.insert(fence_timing_.end(), {fence.get(), FenceTiming{}});
    }
    it->second.submitted_ns = now;
  }
  return {};
}

VkStatus VulkanContext::wait_and_reset(const Fence& fence, std::uint64_t timeout_ns, const char* what) {
  VkFence f = fence.get();
  VkResult r = VK_NOT_READY;
  if (fence_poll_ns_ > 0) {
    FenceTiming timing;
    {
      std::lock_guard<std::mutex> lock(fence_timing_mutex_);
      for (const auto& e : fence_timing_)
        if (e.first == f) timing = e.second;
    }
    const std::uint64_t start = steady_ns();
    if (timing.last_ns >= 0 && timing.submitted_ns != 0) {
      // Sleep until the window before the expected end; a fence signaled sooner wakes it.
      const std::int64_t sleep = static_cast<std::int64_t>(timing.submitted_ns) + timing.last_ns -
                                 static_cast<std::int64_t>(fence_poll_ns_) - static_cast<std::int64_t>(start);
      if (sleep > 0) {
        r = vkWaitForFences(device_, 1, &f, VK_TRUE, std::min<std::uint64_t>(static_cast<std::uint64_t>(sleep), timeout_ns));
        if (r != VK_SUCCESS && r != VK_TIMEOUT)
          return VkStatus::failure(r, std::string("vkWaitForFences (") + what + ")");
      }
    }
    if (r != VK_SUCCESS) {
      const std::uint64_t until = steady_ns() + 2ull * fence_poll_ns_;
      do {
        r = vkGetFenceStatus(device_, f);
      } while (r == VK_NOT_READY && steady_ns() < until);
      if (r != VK_SUCCESS && r != VK_NOT_READY)
        return VkStatus::failure(r, std::string("vkGetFenceStatus (") + what + ")");
    }
    if (r != VK_SUCCESS) r = vkWaitForFences(device_, 1, &f, VK_TRUE, timeout_ns);
    if (r == VK_SUCCESS && timing.submitted_ns != 0) {
      const std::int64_t took = static_cast<std::int64_t>(steady_ns() - timing.submitted_ns);
      std::lock_guard<std::mutex> lock(fence_timing_mutex_);
      for (auto& e : fence_timing_)
        if (e.first == f) e.second.last_ns = took;
    }
  } else {
    r = vkWaitForFences(device_, 1, &f, VK_TRUE, timeout_ns);
  }
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkWaitForFences (") + what + ")");
  r = vkResetFences(device_, 1, &f);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkResetFences (") + what + ")");
  return {};
}

// One buffer-to-buffer copy in its own command buffer, submitted and waited for; `to_host`
// makes the copy visible to host reads.
VkStatus VulkanContext::copy_and_wait(const Buffer& src, const Buffer& dst, const VkBufferCopy& region, bool to_host,
                                      const char* what) {
  VkExpected<CommandSlot> slot = CommandSlot::create(*this, 0, what);
  if (!slot.ok()) return slot.status();
  const CommandSlot& c = slot.value();
  VkStatus s = c.begin(what);
  if (!s.ok()) return s;
  vkCmdCopyBuffer(c.cmd.handle, src.get(), dst.get(), 1, &region);
  if (to_host)
    memory_barrier(c.cmd.handle, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_HOST_BIT,
                   VK_ACCESS_HOST_READ_BIT);
  s = c.end(what);
  if (s.ok()) s = submit(c.cmd, c.fence, what);
  if (s.ok()) s = wait_and_reset(c.fence, UINT64_MAX, what);
  return s;
}

VkStatus VulkanContext::upload(const Buffer& dst, VkDeviceSize dst_offset, const void* data, VkDeviceSize bytes,
                               const char* what) {
  if (bytes == 0) return {};
  VkExpected<Buffer> staging = create_buffer(bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryKind::kUpload, what);
  if (!staging.ok()) return staging.status();
  std::memcpy(staging.value().mapped(), data, bytes);
  return copy_and_wait(staging.value(), dst, VkBufferCopy{0, dst_offset, bytes}, false, what);
}

VkStatus VulkanContext::download(const Buffer& src, VkDeviceSize src_offset, void* data, VkDeviceSize bytes,
                                 const char* what) {
  if (bytes == 0) return {};
  VkExpected<Buffer> readback = create_buffer(bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryKind::kReadback, what);
  if (!readback.ok()) return readback.status();
  VkStatus s = copy_and_wait(src, readback.value(), VkBufferCopy{src_offset, 0, bytes}, true, what);
  if (s.ok()) s = readback.value().invalidate();
  if (!s.ok()) return s;
  std::memcpy(data, readback.value().mapped(), bytes);
  return {};
}

VkExpected<CommandSlot> CommandSlot::create(VulkanContext& ctx, std::uint32_t timestamp_count, const char* what) {
  CommandSlot slot;
  auto pool = ctx.create_command_pool(what);
  if (!pool.ok()) return pool.status();
  slot.pool = pool.take();
  auto cb = ctx.allocate_command_buffer(slot.pool, what);
  if (!cb.ok()) return cb.status();
  slot.cmd = cb.value();
  auto fence = ctx.create_fence(what);
  if (!fence.ok()) return fence.status();
  slot.fence = fence.take();
  if (timestamp_count > 0 && ctx.info().timestamps) {
    auto q = ctx.create_timestamp_pool(timestamp_count, what);
    if (!q.ok()) return q.status();
    slot.timestamps = q.take();
  }
  return slot;
}

VkStatus CommandSlot::begin(const char* what) const {
  VkResult r = vkResetCommandBuffer(cmd.handle, 0);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkResetCommandBuffer (") + what + ")");
  VkCommandBufferBeginInfo bi{};
  bi.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  r = vkBeginCommandBuffer(cmd.handle, &bi);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkBeginCommandBuffer (") + what + ")");
  return {};
}

VkStatus CommandSlot::end(const char* what) const {
  const VkResult r = vkEndCommandBuffer(cmd.handle);
  if (r != VK_SUCCESS) return VkStatus::failure(r, std::string("vkEndCommandBuffer (") + what + ")");
  return {};
}

void memory_barrier(VkCommandBuffer cb, VkPipelineStageFlags src, VkAccessFlags src_access, VkPipelineStageFlags dst,
                    VkAccessFlags dst_access) {
  VkMemoryBarrier b{};
  b.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
  b.srcAccessMask = src_access;
  b.dstAccessMask = dst_access;
  vkCmdPipelineBarrier(cb, src, dst, 0, 1, &b, 0, nullptr, 0, nullptr);
}

}  // namespace posecast::vk
