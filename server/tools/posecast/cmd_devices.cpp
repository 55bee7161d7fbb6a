// `posecast devices`: what Vulkan sees, and which device the automatic choice picks.
#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"

#ifdef POSECAST_WITH_VULKAN
#include "vulkan/vulkan_context.h"
#endif

namespace posecast::tool {

void add_devices_command(CLI::App& app, int& exit_code) {
  CLI::App* cmd = app.add_subcommand("devices", "List the Vulkan devices (index, type, API, driver, memory, limits)");
  auto selector = std::make_shared<std::string>();
  cmd->add_option("--device", *selector, "Show which device this selector picks: <index|name substring>");
  cmd->callback([&exit_code, selector]() {
#ifndef POSECAST_WITH_VULKAN
    std::fprintf(stderr, "posecast devices: built without Vulkan (POSECAST_WITH_VULKAN=OFF)\n");
    exit_code = 1;
#else
    auto listed = vk::enumerate_devices();
    if (!listed.ok()) {
      std::fprintf(stderr, "posecast devices: %s\n", listed.status().message.c_str());
      exit_code = 1;
      return;
    }
    const auto& infos = listed.value();
    if (infos.empty()) {
      std::printf("no Vulkan devices\n");
      exit_code = 1;
      return;
    }
    std::string why;
    const auto pick = vk::select_device(infos, *selector, &why);
    for (const vk::DeviceInfo& d : infos) {
      const char* mark = !pick || *pick != d.index ? "" : selector->empty() ? "  (default)" : "  (selected)";
      std::printf("[%u] %s%s\n", d.index, d.name.c_str(), mark);
      std::printf("    type: %s, Vulkan %s, vendor 0x%04x\n", vk::device_type_name(d.type),
                  vk::version_string(d.api_version).c_str(), d.vendor_id);
      std::printf("    driver: %s %s (version 0x%08x)\n", d.driver_name.empty() ? "?" : d.driver_name.c_str(),
                  d.driver_info.c_str(), d.driver_version);
      for (std::size_t h = 0; h < d.heaps.size(); ++h) {
        std::printf("    heap %zu: %.1f MiB%s\n", h, static_cast<double>(d.heaps[h].first) / (1024.0 * 1024.0),
                    d.heaps[h].second ? " device-local" : "");
      }
      std::printf("    max compute workgroup: size %u x %u x %u, %u invocations, count %u x %u x %u\n",
                  d.max_workgroup_size[0], d.max_workgroup_size[1], d.max_workgroup_size[2],
                  d.max_workgroup_invocations, d.max_workgroup_count[0], d.max_workgroup_count[1],
                  d.max_workgroup_count[2]);
      if (d.subgroup_size != 0) std::printf("    subgroup size: %u\n", d.subgroup_size);
      std::printf("    compute queue: %s, timestamps: %s (%.3f ns/tick)\n", d.has_compute_queue ? "yes" : "no",
                  d.timestamps ? "yes" : "no", static_cast<double>(d.timestamp_period_ns));
      if (!d.supports_vulkan_1_2) std::printf("    (unusable: posecast needs Vulkan 1.2)\n");
    }
    if (!pick) {
      std::printf("no usable device: %s\n", why.c_str());
      exit_code = 1;
    }
    std::printf("validation layer: %s\n", vk::validation_layer_available() ? "installed" : "not installed");
#endif
  });
}

}  // namespace posecast::tool
