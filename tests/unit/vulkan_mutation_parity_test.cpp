// CPU vs Vulkan on mutated rigs: the parity rigs' controllers and clips edited at random
// (tests/mutation.h, the edits of the MutationCase tests); every mutant that loads and bakes runs
// on both backends under the randomized parity script and must agree as the shipped rigs do
// (vulkan_state_machine_parity_test.cpp). Odd but valid data — a negative speed, equal
// thresholds, a transition of zero duration, an exit time past 1, a clip without keys — is where
// two implementations of the same rules drift apart.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "core/runtime/world.h"
#include "mutation.h"
#include "support_rigs.h"
#include "test_paths.h"
#include "vulkan/parity.h"
#include "vulkan_test_support.h"

namespace posecast {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace test::mutation;

using test::VulkanTest;

// Writes `manifest` (its paths absolute) into a scratch folder; each case writes `originals`
// beside it with one of them edited, and every mutant that loads and bakes runs on both backends.
void expect_parity_on_mutants(vk::VulkanContext& ctx, const std::string& name, const json& manifest,
                              const std::vector<std::pair<std::string, json>>& originals, std::uint64_t cases) {
  const fs::path dir = scratch_folder("mutation_parity_" + name);
  write_text(dir / "rig.json", manifest.dump(1));
  std::uint64_t compared = 0, extrapolating = 0;
  for (std::uint64_t seed = first_seed(); seed < first_seed() + cases; ++seed) {
    Rng rng(seed);
    const std::string mutant = write_json_mutant(dir, originals, seed, rng);
    Rig rig;
    Diagnostics diag;
    if (!load_rig((dir / "rig.json").string(), rig, diag)) continue;
    auto baked = bake_rig(rig, diag);
    if (!baked) continue;
    // A layer or mask weight beyond [0, 1] (a warning) extrapolates the blend and multiplies the
    // backends' last-bit differences by the weight: the layered Fox's additive layer at 600
    // passes the 1e-4 bound, at 100 it stays within it. The bound assumes weights in [0, 1].
    if (diag.to_string().find("outside [0, 1]") != std::string::npos) {
      ++extrapolating;
      continue;
    }
    parity::RunOptions o;
    o.units = 24;
    o.ticks = 90;
    o.seed = seed;
    o.tol.metres_per_unit = 0.01f;  // Fox skeleton: centimetres
    o.context = &ctx;
    const parity::RunResult r = parity::run(baked, o);
    ASSERT_TRUE(r.error.empty()) << mutant << ": " << r.error;
    ASSERT_FALSE(r.fell_back) << mutant << ": the Vulkan world fell back to the CPU";
    ASSERT_FALSE(r.diverged) << mutant << ": tick " << r.tick << ", unit " << r.unit << ": " << r.what;
    ++compared;
  }
  fs::remove_all(dir);
  std::printf("[ parity   ] %s: %llu mutated rigs identical on both backends (%llu with weights beyond [0, 1] left out)\n",
              name.c_str(), static_cast<unsigned long long>(compared), static_cast<unsigned long long>(extrapolating));
  EXPECT_GT(compared, 0u) << name << ": no mutant loaded: the comparison covered nothing";
}

// Interruption sources, triggers, exit times, events; and the clips (Hermite, linear, events).
TEST_F(VulkanTest, ParityOnMutatedInterruptionRigs) {
  const std::string fox = test::source_path("assets/fox/Fox.gltf");
  json manifest = read_json(test::data_path("controllers/interrupts/rig.json"));
  manifest["skeleton"]["gltf"] = fox;
  manifest["clips"][0]["gltf"] = fox;
  manifest["clips"][1]["clipsJson"] = "event-clips.json";
  expect_parity_on_mutants(*ctx_, "interrupts", manifest,
                           {{"interrupts.controller.json", read_json(test::data_path("controllers/interrupts/interrupts.controller.json"))},
                            {"event-clips.json", read_json(test::data_path("controllers/interrupts/event-clips.json"))}},
                           case_count(160));
}

// 1D, simple and freeform directional 2D and direct blend trees, sub-machines, additive and
// synced layers (docs/examples/complete.controller.json).
TEST_F(VulkanTest, ParityOnMutatedCompleteExample) {
  const std::string fox = test::source_path("assets/fox/Fox.gltf");
  json manifest = read_json(test::data_path("controllers/complete/rig.json"));
  manifest["skeleton"]["gltf"] = fox;
  manifest["clips"][0]["gltf"] = fox;
  manifest["controller"] = "complete.controller.json";
  expect_parity_on_mutants(*ctx_, "complete", manifest,
                           {{"complete.controller.json", read_json(test::source_path("docs/examples/complete.controller.json"))}},
                           case_count(120));
}

// Masks, an additive layer, a synced layer on the layered Fox.
TEST_F(VulkanTest, ParityOnMutatedLayeredFox) {
  json manifest = read_json(test::source_path("assets/fox/rig-layers.json"));
  manifest["skeleton"]["gltf"] = test::source_path("assets/fox/Fox.gltf");
  manifest["clips"][0]["gltf"] = test::source_path("assets/fox/Fox.gltf");
  expect_parity_on_mutants(*ctx_, "fox_layers", manifest,
                           {{"fox-layers.controller.json", read_json(test::source_path("assets/fox/fox-layers.controller.json"))}},
                           case_count(120));
}

// One unit of the chain rig after a tick: state and poses for the comparisons below to edit.
RigInstances ticked_chain_unit() {
  World world(WorldOptions{.threads = 1});
  Diagnostics diag;
  const RigId id = world.add_rig(bake_rig(test::make_chain_rig(), diag));
  world.create_unit(id);
  world.tick(0.1f);
  return world.data().rigs.at(id);
}

// The translation bound that seed 65 of the test above called for: 1e-4 m near the origin,
// 8 ulp of the value far from it (one ulp is 0.03125 at 3e5).
TEST(ParityCompare, TranslationBoundIsTheToleranceOrEightUlp) {
  const RigInstances a = ticked_chain_unit();
  parity::Tolerance tol;  // 1e-4 m, rig units = metres
  const auto diverges = [&](float value, float other) {
    RigInstances x = a, y = a;
    x.local_poses[1].t[0] = value;
    y.local_poses[1].t[0] = other;
    return parity::compare(x, y, tol).found;
  };
  EXPECT_FALSE(diverges(1.0f, 1.0f + 5e-5f));
  EXPECT_TRUE(diverges(1.0f, 1.0f + 2e-4f));
  EXPECT_FALSE(diverges(3e5f, 3e5f + 0.03125f));      // 1 ulp
  EXPECT_FALSE(diverges(3e5f, 3e5f + 8 * 0.03125f));  // 8 ulp
  EXPECT_TRUE(diverges(3e5f, 3e5f + 9 * 0.03125f));
  tol.metres_per_unit = 0.01f;  // centimetres: 1e-4 m is 0.01 units
  EXPECT_FALSE(diverges(1.0f, 1.0f + 0.009f));
  EXPECT_TRUE(diverges(1.0f, 1.0f + 0.011f));
}

// Tolerance::exact_poses (posecast parity --exact-poses, D4): one ulp of a local pose diverges
// and names the component; a matrix zero of the other sign does not (value equality).
TEST(ParityCompare, D4_ExactPosesTakeLocalPosesBitForBitAndMatricesByValue) {
  const RigInstances a = ticked_chain_unit();
  parity::Tolerance exact;
  exact.exact_poses = true;
  RigInstances x = a, y = a;
  EXPECT_FALSE(parity::compare(x, y, exact).found);
  y.local_poses[1].r[2] = std::nextafter(x.local_poses[1].r[2], 2.0f);
  EXPECT_FALSE(parity::compare(x, y, parity::Tolerance{}).found) << "one ulp is within 1e-4";
  const parity::Divergence d = parity::compare(x, y, exact);
  ASSERT_TRUE(d.found);
  EXPECT_NE(d.what.find("local r[2]"), std::string::npos) << d.what;
  y = a;
  y.model_poses[1].m[0] = std::nextafter(x.model_poses[1].m[0], 2.0f);
  EXPECT_TRUE(parity::compare(x, y, exact).found);
  y = a;
  x.skinning[1].m[1] = 0.0f;
  y.skinning[1].m[1] = -0.0f;
  EXPECT_FALSE(parity::compare(x, y, exact).found) << "matrices by value: -0 == 0";
}

}  // namespace
}  // namespace posecast
