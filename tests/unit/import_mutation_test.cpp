// Importers under mutation: fixed-seed random edits of real rig files (the interruption rig's
// JSON, the layered Fox rig, the Fox glTF, a Unity project's YAML). Every mutant must be either
// rejected, with errors that each name a file and a rejected load's output untouched, or
// accepted (loaded and baked, as posecastd's LoadRig does) and then simulate with finite poses.
// Under ASan/UBSan (CI's second stage) this keeps out the classes of crash that fuzzing found:
// non-string JSON where a string was read, counts that allocated before they were checked.
//
// The default number of cases per test is small enough for CI; POSECAST_MUTATION_CASES=N and
// POSECAST_MUTATION_SEED=S run N cases from seed S (docs/testing.md, "Mutation tests"). The
// edits are tests/mutation.h's; vulkan_mutation_parity_test.cpp runs accepted mutants on both
// backends.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "core/bake/baked_rig.h"
#include "core/import/rig_loader.h"
#include "core/import/unity/unity_import.h"
#include "core/runtime/world.h"
#include "mutation.h"
#include "test_paths.h"

namespace posecast {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace test::mutation;

// A rejected import: at least one error, every error names a file.
void expect_named_errors(const Diagnostics& diag, const std::string& mutant) {
  EXPECT_GT(diag.error_count(), 0u) << mutant << ": rejected without an error";
  for (const auto& d : diag.all()) {
    if (d.severity == Diagnostic::Severity::kError) {
      EXPECT_FALSE(d.file.empty()) << mutant << ": error without a file: " << d.to_string();
    }
  }
}

bool finite(std::span<const float> v) {
  for (float x : v) {
    if (!std::isfinite(x)) return false;
  }
  return true;
}

// An accepted rig must play: a few units, random parameter writes, finite poses.
void expect_plays(const std::shared_ptr<const BakedRig>& baked, const Rig& rig, Rng& rng, const std::string& mutant) {
  World world(WorldOptions{.threads = 1});
  const RigId id = world.add_rig(baked);
  std::vector<UnitId> units;
  for (int i = 0; i < 3; ++i) units.push_back(world.create_unit(id));
  for (int tick = 0; tick < 45; ++tick) {
    if (tick % 5 == 0) {
      for (UnitId u : units) {
        for (const Parameter& p : rig.controller.parameters) {
          switch (p.type) {
            case ParameterType::kFloat:
              world.set_parameter(u, p.name, ParameterValue::from_float(static_cast<float>(uniform(rng) * 4.0 - 1.0)));
              break;
            case ParameterType::kInt:
              world.set_parameter(u, p.name, ParameterValue::from_int(static_cast<std::int32_t>(pick(rng, 4))));
              break;
            case ParameterType::kBool:
              world.set_parameter(u, p.name, ParameterValue::from_bool(uniform(rng) < 0.5));
              break;
            case ParameterType::kTrigger:
              if (uniform(rng) < 0.5) world.set_trigger(u, p.name);
              break;
          }
        }
      }
    }
    world.tick(1.0f / 30.0f);
    for (UnitId u : units) {
      const auto local = world.local_pose(u);
      const auto model = world.model_pose(u);
      const auto skin = world.skinning_matrices(u);
      const bool ok = finite({reinterpret_cast<const float*>(local.data()), local.size_bytes() / sizeof(float)}) &&
                      finite({reinterpret_cast<const float*>(model.data()), model.size_bytes() / sizeof(float)}) &&
                      finite({reinterpret_cast<const float*>(skin.data()), skin.size_bytes() / sizeof(float)}) &&
                      finite(world.float_curves(u));
      ASSERT_TRUE(ok) << mutant << ": accepted rig gives a non-finite pose at tick " << tick << ", unit " << u;
    }
  }
}

// A scratch copy of some rig files; each case rewrites one of them.
class MutationCase : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = scratch_folder(std::string("mutation_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Loads and bakes `manifest` as posecastd's LoadRig and `posecast validate` do; a mutant is
  // either rejected with named errors (a rejected load leaving `out` untouched), or it plays.
  void check_rig(const fs::path& manifest, Rng& rng, const std::string& mutant) {
    Rig out;
    out.name = "sentinel";
    Diagnostics diag;
    bool loaded = false;
    std::shared_ptr<const BakedRig> baked;
    try {
      loaded = load_rig(manifest.string(), out, diag);
      if (loaded) baked = bake_rig(out, diag);
    } catch (const std::exception& e) {
      FAIL() << mutant << ": load_rig or bake_rig threw " << e.what();
    }
    if (!loaded) {
      EXPECT_EQ(out.name, "sentinel") << mutant << ": rejected load changed its output";
      EXPECT_TRUE(out.clips.empty()) << mutant << ": rejected load changed its output";
    }
    if (baked) {
      ++accepted_;
      EXPECT_EQ(diag.error_count(), 0u) << mutant;
      expect_plays(baked, out, rng, mutant);
    } else {
      ++rejected_;
      expect_named_errors(diag, mutant);
    }
  }

  // Runs `cases` JSON mutants: each case copies `originals` into the scratch folder, mutates
  // one of them and loads `manifest`.
  void run_json_cases(const std::vector<std::pair<std::string, json>>& originals, const std::string& manifest,
                      std::uint64_t cases) {
    for (std::uint64_t seed = first_seed(); seed < first_seed() + cases; ++seed) {
      Rng rng(seed);
      const std::string mutant = write_json_mutant(dir_, originals, seed, rng);
      SCOPED_TRACE(mutant);
      check_rig(dir_ / manifest, rng, mutant);
      if (HasFatalFailure() || HasFailure()) return;  // the first failing seed is the report
    }
  }

  // Both outcomes must occur, or the mutants do not reach what they are meant to test.
  void expect_both_outcomes() const {
    EXPECT_GT(accepted_, 0u) << "no mutant was accepted";
    EXPECT_GT(rejected_, 0u) << "no mutant was rejected";
    std::printf("  %llu mutants accepted, %llu rejected\n", static_cast<unsigned long long>(accepted_),
                static_cast<unsigned long long>(rejected_));
  }

  fs::path dir_;
  std::uint64_t accepted_ = 0;
  std::uint64_t rejected_ = 0;
};

TEST_F(MutationCase, InterruptionRigJson) {
  const std::string fox = test::source_path("assets/fox/Fox.gltf");
  json manifest = read_json(test::data_path("controllers/interrupts/rig.json"));
  manifest["skeleton"]["gltf"] = fox;
  manifest["clips"][0]["gltf"] = fox;
  run_json_cases({{"rig.json", manifest},
                  {"interrupts.controller.json", read_json(test::data_path("controllers/interrupts/interrupts.controller.json"))},
                  {"event-clips.json", read_json(test::data_path("controllers/interrupts/event-clips.json"))}},
                 "rig.json", case_count(300));
  expect_both_outcomes();
}

// 1D, 2D (simple and freeform directional, freeform Cartesian) and direct trees, sub-machines.
TEST_F(MutationCase, CompleteExampleJson) {
  const std::string fox = test::source_path("assets/fox/Fox.gltf");
  json manifest = read_json(test::data_path("controllers/complete/rig.json"));
  manifest["skeleton"]["gltf"] = fox;
  manifest["clips"][0]["gltf"] = fox;
  manifest["controller"] = "complete.controller.json";
  run_json_cases({{"rig.json", manifest},
                  {"complete.controller.json", read_json(test::source_path("docs/examples/complete.controller.json"))}},
                 "rig.json", case_count(200));
  expect_both_outcomes();
}

TEST_F(MutationCase, LayeredFoxRigJson) {
  for (const char* f : {"Fox.gltf", "Fox.bin"}) fs::copy_file(test::source_path(std::string("assets/fox/") + f), dir_ / f);
  run_json_cases({{"rig-layers.json", read_json(test::source_path("assets/fox/rig-layers.json"))},
                  {"fox-layers.controller.json", read_json(test::source_path("assets/fox/fox-layers.controller.json"))}},
                 "rig-layers.json", case_count(150));
  expect_both_outcomes();
}

// The glTF's skins, nodes, accessors, buffer views and animations: what the skeleton and clip
// importers read.
TEST_F(MutationCase, FoxGltf) {
  for (const char* f : {"Fox.bin", "rig.json", "fox.controller.json"}) {
    fs::copy_file(test::source_path(std::string("assets/fox/") + f), dir_ / f);
  }
  const json original = read_json(test::source_path("assets/fox/Fox.gltf"));
  const char* sections[] = {"skins", "nodes", "accessors", "bufferViews", "animations", "buffers", "scenes", "meshes"};
  for (std::uint64_t seed = first_seed(); seed < first_seed() + case_count(200); ++seed) {
    Rng rng(seed);
    json doc = original;
    const std::string section = sections[pick(rng, std::size(sections))];
    const std::string mutant = "seed " + std::to_string(seed) + ", Fox.gltf /" + section + mutate_json(doc[section], rng);
    write_text(dir_ / "Fox.gltf", doc.dump());
    SCOPED_TRACE(mutant);
    check_rig(dir_ / "rig.json", rng, mutant);
    if (HasFailure()) return;
  }
  expect_both_outcomes();
}

// A rig for a Unity import, as a model would give it: a skeleton of the joint paths the
// unmutated project's clips animate ("" is the Animator's own GameObject, the root), a stand-in
// clip per clip that lives in an FBX, and the imported clips.
Rig unity_rig(const UnityImport& u, const std::vector<std::string>& joint_paths, const std::string& manifest) {
  Rig rig;
  rig.name = "hero";
  rig.skeleton.name = "hero";
  std::map<std::string, int> index;
  for (const std::string& p : joint_paths) {
    const auto slash = p.rfind('/');
    index[p] = static_cast<int>(rig.skeleton.joint_names.size());
    rig.skeleton.joint_names.push_back(p.empty() ? UnityImportOptions{}.root_joint_name
                                                 : slash == std::string::npos ? p : p.substr(slash + 1));
    rig.skeleton.parents.push_back(p.empty() ? -1 : index.at(slash == std::string::npos ? "" : p.substr(0, slash)));
    rig.skeleton.bind_pose.emplace_back();
    rig.skeleton.inverse_bind.emplace_back(1.0f);
  }
  for (const auto& c : u.unresolved) {
    Clip stand_in;
    stand_in.name = c.name;
    stand_in.duration = 1.0f;
    rig.clips.push_back(stand_in);
  }
  // The project's Idle clip has K5 weighted tangents: the bake resamples them.
  for (const Clip& c : u.clips) rig.clips.push_back(c);
  rig.controller = u.controller;
  rig.manifest_path = manifest;
  return rig;
}

// The Unity importer on a copy of tests/data/unity/basic with one file edited (controller,
// clips, blend tree, mask or a .meta): errors that name files, or a controller that, with the
// project's skeleton, validates, bakes and plays as above.
TEST_F(MutationCase, UnityProjectYaml) {
  const fs::path project = dir_ / "basic";
  fs::copy(test::data_path("unity/basic"), project, fs::copy_options::recursive);
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(project / "Assets")) {
    if (e.is_regular_file()) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 8u);
  std::vector<std::string> originals;
  for (const auto& f : files) originals.push_back(read_text(f));
  const std::string controller = (project / "Assets/Hero.controller").string();
  std::vector<std::string> joint_paths;  // parents before children
  {
    UnityImport u;
    Diagnostics diag;
    ASSERT_TRUE(import_unity_controller(controller, "", UnityImportOptions{}, u, diag)) << diag.to_string();
    std::set<std::string> paths = {""};
    for (const auto& [clip, tracks] : u.track_paths) {
      for (std::string p : tracks) {
        for (; !p.empty(); p = p.find('/') == std::string::npos ? "" : p.substr(0, p.rfind('/'))) paths.insert(p);
      }
    }
    // Joints the masks name but no clip animates (the mask's "Chest") hang off the root.
    std::set<std::string> leaves;
    for (const auto& p : paths) leaves.insert(p.substr(p.rfind('/') == std::string::npos ? 0 : p.rfind('/') + 1));
    for (const auto& layer : u.controller.layers) {
      if (!layer.mask) continue;
      for (const auto& e : layer.mask->joints)
        if (!leaves.count(e.joint)) paths.insert(e.joint);
    }
    joint_paths.assign(paths.begin(), paths.end());  // sorted: a path after its prefixes
    ASSERT_GE(joint_paths.size(), 4u);
  }
  for (std::uint64_t seed = first_seed(); seed < first_seed() + case_count(300); ++seed) {
    Rng rng(seed);
    const std::size_t target = pick(rng, files.size());
    std::string text = originals[target];
    const std::string mutant = "seed " + std::to_string(seed) + ", " + files[target].filename().string() + ": " +
                               mutate_yaml(text, rng);
    write_text(files[target], text);
    SCOPED_TRACE(mutant);
    UnityImport out;
    out.controller.name = "sentinel";
    Diagnostics diag;
    bool imported = false;
    try {
      imported = import_unity_controller((project / "Assets/Hero.controller").string(), "", UnityImportOptions{}, out, diag);
    } catch (const std::exception& e) {
      FAIL() << mutant << ": import_unity_controller threw " << e.what();
    }
    std::shared_ptr<const BakedRig> baked;
    Rig rig;
    if (imported) {
      EXPECT_EQ(diag.error_count(), 0u) << mutant;
      rig = unity_rig(out, joint_paths, controller);
      try {
        if (validate_controller(rig.controller, rig, controller, diag)) baked = bake_rig(rig, diag);
      } catch (const std::exception& e) {
        FAIL() << mutant << ": validate_controller or bake_rig threw " << e.what();
      }
    } else {
      EXPECT_EQ(out.controller.name, "sentinel") << mutant << ": rejected import changed its output";
      EXPECT_TRUE(out.clips.empty()) << mutant;
    }
    if (baked) {
      ++accepted_;
      expect_plays(baked, rig, rng, mutant);
    } else {
      ++rejected_;
      expect_named_errors(diag, mutant);
    }
    write_text(files[target], originals[target]);
    if (HasFailure()) return;
  }
  expect_both_outcomes();
}

}  // namespace
}  // namespace posecast
