// Rig manifests loaded and baked for tests (the CPU and the Vulkan tests alike).
#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "core/bake/baked_rig.h"
#include "core/import/rig_loader.h"

namespace posecast::test {

// A rig manifest loaded and baked; a test failure (and null) if it does not load.
inline std::shared_ptr<const BakedRig> load_baked(const std::string& manifest) {
  Diagnostics diag;
  Rig rig;
  if (!load_rig(manifest, rig, diag)) {
    ADD_FAILURE() << diag.to_string();
    return nullptr;
  }
  auto baked = bake_rig(rig, diag);
  EXPECT_TRUE(baked) << diag.to_string();
  return baked;
}

}  // namespace posecast::test
