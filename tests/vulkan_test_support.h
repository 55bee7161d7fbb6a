// Shared fixture of the Vulkan tests: a context with the Khronos validation layer enabled when it
// is installed; any validation message is a test failure. Tests are skipped only when Vulkan
// reports no device at all (lavapipe counts as a device, so CI runs them).
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>
#include <optional>
#include <string>

#include "baked_rigs.h"
#include "vulkan/vulkan_context.h"

namespace posecast::test {

// Sets an environment variable for one scope (the backends read their POSECAST_GPU_* knobs when
// they create their pipelines) and restores what it was before, set or not (a knob exported for
// the whole test run survives); `active` false leaves the environment alone.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value, bool active = true) : name_(name), active_(active) {
    if (!active_) return;
    if (const char* prior = std::getenv(name_); prior != nullptr) prior_ = std::string(prior);
    setenv(name_, value, 1);
  }
  ~ScopedEnv() {
    if (!active_) return;
    if (prior_) {
      setenv(name_, prior_->c_str(), 1);
    } else {
      unsetenv(name_);
    }
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  bool active_;
  std::optional<std::string> prior_;
};

inline bool any_vulkan_device() {
  auto devices = vk::enumerate_devices();
  return devices.ok() && !devices.value().empty();
}

class VulkanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!any_vulkan_device()) GTEST_SKIP() << "no Vulkan device";
    vk::ContextOptions options;
    options.validation = true;
    auto created = vk::VulkanContext::create(options);
    ASSERT_TRUE(created.ok()) << created.status().message;
    ctx_ = created.take();
  }
  void TearDown() override {
    if (ctx_) expect_validation_clean();
  }
  void expect_validation_clean() {
    std::string all;
    for (const std::string& m : ctx_->validation_messages()) all += m + "\n";
    EXPECT_TRUE(all.empty()) << "validation messages:\n" << all;
    ctx_->clear_validation_messages();
  }
  std::unique_ptr<vk::VulkanContext> ctx_;
};

}  // namespace posecast::test
