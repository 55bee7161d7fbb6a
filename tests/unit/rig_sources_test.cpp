// Rigs folders as posecastd --rigs reads them: rig manifests, manifests whose controller is a
// Unity .controller, and folders that hold a .controller directly (issue 5; spec §16.1).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <unistd.h>
#include <algorithm>

#include "core/import/rig_loader.h"
#include "core/import/unity/unity_import.h"
#include "test_paths.h"

namespace posecast {
namespace {

namespace fs = std::filesystem;

std::string unity_asset(const std::string& name) { return test::shared_path("assets/unity/open-project-1/" + name); }

// A fresh temporary folder per test, removed at the end.
class RigSources : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("posecast-rigsrc-" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "-" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  void copy_in(const std::string& from, const fs::path& to_dir) {
    fs::create_directories(to_dir);
    fs::copy_file(from, to_dir / fs::path(from).filename(), fs::copy_options::overwrite_existing);
  }
  void add_fox(const fs::path& to_dir) {
    copy_in(test::source_path("assets/fox/Fox.gltf"), to_dir);
    copy_in(test::source_path("assets/fox/Fox.bin"), to_dir);
  }
  void add_slime(const fs::path& to_dir) {
    copy_in(unity_asset("SlimeCritter.controller"), to_dir);
    copy_in(unity_asset("SlimeCritter.controller.meta"), to_dir);
  }
  static void write(const fs::path& p, const std::string& text) {
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
  }
  static const State* find_state(const StateMachine& sm, const std::string& name) {
    for (const State& s : sm.states)
      if (s.name == name) return &s;
    for (const StateMachine& m : sm.machines)
      if (const State* s = find_state(m, name)) return s;
    return nullptr;
  }

  fs::path dir_;
};

// §16.1: "Missing targets (guid not found) = no motion". Clips inside an FBX whose .meta is in the
// folder stay unresolved (their data exists; a stand-in must be bound).
TEST(UnityNoMotion, MissingGuidMotionsBecomeNoMotionAfterBinding) {
  UnityImport u;
  Diagnostics d;
  ASSERT_TRUE(import_unity_controller(test::data_path("unity/basic/Assets/Hero.controller"), "", {}, u, d))
      << d.to_string();
  const auto missing = std::count_if(u.unresolved.begin(), u.unresolved.end(),
                                     [](const UnityUnresolvedClip& c) { return c.missing_asset; });
  ASSERT_GT(missing, 0);
  // Bind Kick to a stand-in first: a bound clip is never cleared.
  bind_unresolved_clips(u.controller, u.unresolved, {{"Kick", "kick_gltf"}}, {"kick_gltf"});
  const auto cleared = clear_missing_motions(u.controller, u.unresolved);
  std::vector<std::string> names;
  for (const auto& c : cleared) names.push_back(c.name);
  EXPECT_NE(std::find(names.begin(), names.end(), "Slash"), names.end());
  EXPECT_EQ(std::find(names.begin(), names.end(), "Punch"), names.end());
  const StateMachine& root = u.controller.layers[0].state_machine;
  EXPECT_EQ(root.machines[0].states[0].motion.clip, "");  // Combat/Slash: no motion
  EXPECT_EQ(root.states[1].motion.tree->children[2].motion.tree->children[0].motion.clip, "kick_gltf");
  ASSERT_EQ(u.unresolved.size(), 1u);  // Punch: inside Models/Hero.fbx, whose .meta exists
  EXPECT_EQ(u.unresolved[0].name, "Punch");
  EXPECT_FALSE(u.unresolved[0].missing_asset);
}

TEST_F(RigSources, FolderHoldingAControllerLoadsWithTheGltfBesideIt) {
  add_slime(dir_);
  add_fox(dir_);
  Rig rig;
  Diagnostics d;
  ASSERT_TRUE(load_unity_folder_rig((dir_ / "SlimeCritter.controller").string(), rig, d)) << d.to_string();
  EXPECT_EQ(rig.name, "SlimeCritter");
  EXPECT_EQ(rig.skeleton.joint_count(), 24u);  // the Fox's skin
  EXPECT_EQ(rig.clips.size(), 3u);             // Survey, Walk, Run: nothing of SlimeCritter's is readable
  EXPECT_FALSE(rig.controller.parameters.empty());
  // Its FBX (not in the folder) is a missing guid: every such state has no motion, with a warning each.
  const State* idle = find_state(rig.controller.layers[0].state_machine, "MovingCritter_Idle");
  ASSERT_NE(idle, nullptr);
  EXPECT_EQ(idle->motion.clip, "");
  EXPECT_NE(d.to_string().find("no motion"), std::string::npos);
}

TEST_F(RigSources, ManifestWithAUnityControllerBindsClipsThroughClipMap) {
  add_slime(dir_);
  add_fox(dir_);
  write(dir_ / "rig.json", R"({
    "name": "slime-on-fox",
    "skeleton": {"gltf": "Fox.gltf"},
    "clips": [{"gltf": "Fox.gltf"}],
    "controller": "SlimeCritter.controller",
    "clipMap": {"MovingCritter_Idle": "Survey", "MovingCritter_Attack": "Run"}
  })");
  Rig rig;
  Diagnostics d;
  ASSERT_TRUE(load_rig((dir_ / "rig.json").string(), rig, d)) << d.to_string();
  const StateMachine& root = rig.controller.layers[0].state_machine;
  ASSERT_NE(find_state(root, "MovingCritter_Idle"), nullptr);
  EXPECT_EQ(find_state(root, "MovingCritter_Idle")->motion.clip, "Survey");
  EXPECT_EQ(find_state(root, "MovingCritter_Attack")->motion.clip, "Run");
}

TEST_F(RigSources, ClipMapToAnUnknownClipIsAnErrorNamingIt) {
  add_slime(dir_);
  add_fox(dir_);
  write(dir_ / "rig.json", R"({
    "name": "x", "skeleton": {"gltf": "Fox.gltf"}, "clips": [{"gltf": "Fox.gltf"}],
    "controller": "SlimeCritter.controller", "clipMap": {"MovingCritter_Idle": 3}
  })");
  Rig rig;
  rig.name = "untouched";
  Diagnostics d;
  EXPECT_FALSE(load_rig((dir_ / "rig.json").string(), rig, d));
  EXPECT_NE(d.to_string().find("/clipMap/MovingCritter_Idle"), std::string::npos) << d.to_string();
  EXPECT_EQ(rig.name, "untouched");
}

TEST_F(RigSources, FolderRigNeedsExactlyOneGltf) {
  add_slime(dir_);
  Rig rig;
  Diagnostics none;
  EXPECT_FALSE(load_unity_folder_rig((dir_ / "SlimeCritter.controller").string(), rig, none));
  EXPECT_NE(none.to_string().find("SlimeCritter.controller"), std::string::npos);
  EXPECT_NE(none.to_string().find("no .gltf"), std::string::npos);
  add_fox(dir_);
  fs::copy_file(dir_ / "Fox.gltf", dir_ / "Fox2.gltf");
  Diagnostics two;
  EXPECT_FALSE(load_unity_folder_rig((dir_ / "SlimeCritter.controller").string(), rig, two));
  EXPECT_NE(two.to_string().find("several"), std::string::npos);
}

TEST_F(RigSources, FindRigSourcesPrefersManifestsPerFolder) {
  const std::string manifest = R"({"name": "x", "skeleton": {"gltf": "a.gltf"}, "controller": "c.json"})";
  write(dir_ / "rig.json", manifest);
  write(dir_ / "a" / "fox-layers.json", manifest);
  write(dir_ / "a" / "fox.controller.json", R"({"parameters": [], "layers": []})");  // not a manifest
  write(dir_ / "a" / "broken.json", "{ not json");                                 // not a manifest
  write(dir_ / "b" / "Hero.controller", "");
  write(dir_ / "c" / "rig.json", manifest);
  write(dir_ / "c" / "Hero.controller", "");  // the manifest decides what c holds
  write(dir_ / "d" / "deeper" / "rig.json", manifest);  // only one level down is scanned
  const auto found = find_rig_sources(dir_.string());
  std::vector<std::string> rel;
  for (const auto& f : found) rel.push_back(fs::relative(f, dir_).string());
  EXPECT_EQ(rel, (std::vector<std::string>{"rig.json", "a/fox-layers.json", "b/Hero.controller", "c/rig.json"}));
  // The demo folder: both Fox manifests.
  std::vector<std::string> fox;
  for (const auto& f : find_rig_sources(test::source_path("assets/fox"))) fox.push_back(fs::path(f).filename().string());
  EXPECT_EQ(fox, (std::vector<std::string>{"rig-layers.json", "rig.json"}));
}

TEST_F(RigSources, LoadRigSourceDispatchesOnTheFileKind) {
  add_slime(dir_ / "slime");
  add_fox(dir_ / "slime");
  Rig fox, slime;
  Diagnostics d;
  EXPECT_TRUE(load_rig_source(test::source_path("assets/fox/rig.json"), fox, d)) << d.to_string();
  EXPECT_EQ(fox.name, "fox");
  EXPECT_TRUE(load_rig_source((dir_ / "slime" / "SlimeCritter.controller").string(), slime, d)) << d.to_string();
  EXPECT_EQ(slime.name, "SlimeCritter");
}

}  // namespace
}  // namespace posecast
