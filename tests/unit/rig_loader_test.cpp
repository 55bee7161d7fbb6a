// Rig packages: the demo rigs load; a test for every kind of bad manifest load_rig rejects (each
// names the file and the JSON pointer, and leaves the output untouched).
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "core/import/clip_json.h"
#include "core/import/rig_loader.h"
#include "test_paths.h"

namespace posecast {
namespace {

namespace fs = std::filesystem;

Rig sentinel() {
  Rig r;
  r.name = "sentinel";
  r.controller.name = "untouched";
  return r;
}

class RigLoader : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("posecast_rig_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    for (const char* f : {"Fox.gltf", "Fox.bin", "fox.controller.json"}) {
      fs::copy_file(test::source_path(std::string("assets/fox/") + f), dir_ / f);
    }
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return (dir_ / name).string();
  }

  // Writes `manifest` as rig.json, loads it, expects an error in `file` (default: the manifest)
  // at `pointer` whose message contains `words`, and the output untouched.
  void expect_error(const std::string& manifest, const std::string& pointer, const std::string& words,
                    const std::string& file = "") {
    const std::string path = write("rig.json", manifest);
    const std::string at_file = file.empty() ? path : (dir_ / file).string();
    Rig out = sentinel();
    Diagnostics diag;
    EXPECT_FALSE(load_rig(path, out, diag));
    bool found = false;
    for (const auto& d : diag.all()) {
      if (d.severity == Diagnostic::Severity::kError && d.file == at_file && d.location == pointer &&
          d.message.find(words) != std::string::npos) {
        found = true;
      }
    }
    EXPECT_TRUE(found) << "wanted an error in " << at_file << " at '" << pointer << "' containing '" << words
                       << "', got:\n" << diag.to_string();
    EXPECT_EQ(out.name, "sentinel");
    EXPECT_EQ(out.controller.name, "untouched");
    EXPECT_TRUE(out.clips.empty());
  }

  fs::path dir_;
};

const char* kGood = R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf"}],"controller":"fox.controller.json"})";

TEST(RigDemo, FoxRigLoads) {
  Rig rig;
  Diagnostics diag;
  ASSERT_TRUE(load_rig(test::source_path("assets/fox/rig.json"), rig, diag)) << diag.to_string();
  EXPECT_EQ(diag.error_count(), 0u);
  EXPECT_EQ(rig.name, "fox");
  EXPECT_EQ(rig.skeleton.joint_count(), 24u);
  ASSERT_EQ(rig.clips.size(), 3u);
  EXPECT_EQ(rig.clips[0].name, "Survey");
  EXPECT_EQ(rig.clips[1].name, "Walk");
  EXPECT_EQ(rig.clips[2].name, "Run");
  EXPECT_EQ(rig.controller.parameters.size(), 2u);
  ASSERT_EQ(rig.controller.layers.size(), 1u);
  const StateMachine& m = rig.controller.layers[0].state_machine;
  EXPECT_EQ(m.default_state, "Locomotion");
  ASSERT_TRUE(m.states[0].motion.tree);
  EXPECT_EQ(m.states[0].motion.tree->parameter, "speed");
  EXPECT_EQ(rig.manifest_path, test::source_path("assets/fox/rig.json"));
  // No diagnostics about the rig itself (the glTF importer may note the missing texture image).
  for (const auto& d : diag.all()) EXPECT_EQ(d.file.find("rig.json"), std::string::npos) << d.to_string();
}

TEST(RigDemo, FoxLayersRigLoads) {
  Rig rig;
  Diagnostics diag;
  ASSERT_TRUE(load_rig(test::source_path("assets/fox/rig-layers.json"), rig, diag)) << diag.to_string();
  EXPECT_EQ(rig.clips.size(), 3u);
  EXPECT_EQ(rig.controller.layers.size(), 3u);
  EXPECT_EQ(rig.controller.layers[2].synced_layer_index, 0);
  for (const auto& d : diag.all()) EXPECT_EQ(d.file.find(".json"), std::string::npos) << d.to_string();
}

TEST_F(RigLoader, GoodManifestLoads) {
  Rig rig;
  Diagnostics diag;
  ASSERT_TRUE(load_rig(write("rig.json", kGood), rig, diag)) << diag.to_string();
  EXPECT_EQ(rig.clips.size(), 3u);
}

TEST_F(RigLoader, SelectionAndRenames) {
  Rig rig;
  Diagnostics diag;
  write("c.controller.json", R"({"parameters":[],"layers":[{"name":"L","stateMachine":{"states":[{"name":"S","clip":"Trot"}]}}]})");
  ASSERT_TRUE(load_rig(write("rig.json", R"({"name":"r","skeleton":{"gltf":"Fox.gltf","skin":0},
      "clips":[{"gltf":"Fox.gltf","animations":["Walk",{"name":"Run","as":"Trot"},{"index":0,"as":"Look"}]}],
      "controller":"c.controller.json"})"), rig, diag)) << diag.to_string();
  ASSERT_EQ(rig.clips.size(), 3u);
  EXPECT_EQ(rig.clips[0].name, "Walk");
  EXPECT_EQ(rig.clips[1].name, "Trot");
  EXPECT_EQ(rig.clips[2].name, "Look");
}

TEST_F(RigLoader, UnmatchedTracksAreReported) {
  Rig rig;
  Diagnostics diag;
  ASSERT_TRUE(load_rig(write("rig.json", R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf"}],
      "nameMap":{"rename":[{"from":"b_Tail03_014","to":"tail_tip"}]},"controller":"fox.controller.json"})"), rig, diag))
      << diag.to_string();
  int hits = 0;
  for (const auto& d : diag.all()) {
    if (d.severity == Diagnostic::Severity::kWarning && d.location == "/clips/0" && d.message.find("tail_tip") != std::string::npos) ++hits;
  }
  EXPECT_EQ(hits, 3) << diag.to_string();  // one per clip
}

TEST_F(RigLoader, ClipsJsonSourceWithSelectionAndRename) {
  Rig fox;
  Diagnostics diag;
  ASSERT_TRUE(load_rig(test::source_path("assets/fox/rig.json"), fox, diag)) << diag.to_string();
  write("fox.clips.json", clips_to_json(fox.clips));
  write("c.controller.json", R"({"layers":[{"name":"L","stateMachine":{"states":[{"name":"S","clip":"Stroll"},{"name":"T","clip":"Run"}]}}]})");
  Rig rig;
  ASSERT_TRUE(load_rig(write("rig.json", R"({"name":"r","skeleton":{"gltf":"Fox.gltf"},
      "clips":[{"clipsJson":"fox.clips.json","clips":[{"name":"Walk","as":"Stroll"}]},{"gltf":"Fox.gltf","animations":["Run"]}],
      "controller":"c.controller.json"})"), rig, diag)) << diag.to_string();
  ASSERT_EQ(rig.clips.size(), 2u);
  EXPECT_EQ(rig.clips[0].name, "Stroll");
  EXPECT_EQ(rig.clips[0].tracks.size(), fox.clips[1].tracks.size());
  EXPECT_EQ(rig.clips[0].duration, fox.clips[1].duration);
  EXPECT_EQ(rig.clips[1].name, "Run");
}
TEST_F(RigLoader, BadClipsJsonIsReportedInThatFile) {
  write("broken.clips.json", R"({"format":"posecast-clips","clips":3})");
  const std::string path = write("rig.json", R"({"name":"r","skeleton":{"gltf":"Fox.gltf"},"clips":[{"clipsJson":"broken.clips.json"}],"controller":"fox.controller.json"})");
  Rig out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(load_rig(path, out, diag));
  bool in_file = false;
  for (const auto& d : diag.all()) in_file = in_file || (d.severity == Diagnostic::Severity::kError && d.file == (dir_ / "broken.clips.json").string());
  EXPECT_TRUE(in_file) << diag.to_string();
  EXPECT_EQ(out.name, "sentinel");
}
TEST_F(RigLoader, UnknownClipsJsonClip) {
  Rig fox;
  Diagnostics diag;
  ASSERT_TRUE(load_rig(test::source_path("assets/fox/rig.json"), fox, diag));
  write("fox.clips.json", clips_to_json(fox.clips));
  expect_error(R"({"name":"r","skeleton":{"gltf":"Fox.gltf"},"clips":[{"clipsJson":"fox.clips.json","clips":["Trot"]}],"controller":"fox.controller.json"})",
               "/clips/0/clips/0", "no clip \"Trot\"");
}
TEST_F(RigLoader, IndexSelectionOnlyForGltf) {
  Rig fox;
  Diagnostics diag;
  ASSERT_TRUE(load_rig(test::source_path("assets/fox/rig.json"), fox, diag));
  write("fox.clips.json", clips_to_json(fox.clips));
  expect_error(R"({"name":"r","skeleton":{"gltf":"Fox.gltf"},"clips":[{"clipsJson":"fox.clips.json","clips":[{"index":0}]}],"controller":"fox.controller.json"})",
               "/clips/0/clips/0/index", "unknown field");
}
TEST_F(RigLoader, MissingManifest) {
  Rig out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(load_rig((dir_ / "nope.json").string(), out, diag));
  ASSERT_EQ(diag.error_count(), 1u);
  EXPECT_EQ(diag.all()[0].file, (dir_ / "nope.json").string());
  EXPECT_EQ(out.name, "sentinel");
}
TEST_F(RigLoader, InvalidJson) { expect_error(R"({"name":)", "/name", "invalid JSON"); }
TEST_F(RigLoader, UnknownField) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"controller":"fox.controller.json","clip":[]})", "/clip", "unknown field");
}
TEST_F(RigLoader, MissingName) {
  expect_error(R"({"skeleton":{"gltf":"Fox.gltf"},"controller":"fox.controller.json"})", "", "missing required field \"name\"");
}
TEST_F(RigLoader, MissingSkeleton) {
  expect_error(R"({"name":"fox","controller":"fox.controller.json"})", "", "missing required field \"skeleton\"");
}
TEST_F(RigLoader, MissingController) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"}})", "", "missing required field \"controller\"");
}
TEST_F(RigLoader, SkeletonFileNotFound) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Wolf.gltf"},"controller":"fox.controller.json"})", "/skeleton/gltf", "file not found");
}
TEST_F(RigLoader, SkeletonUnknownField) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf","skins":1},"controller":"fox.controller.json"})", "/skeleton/skins",
               "unknown field");
}
TEST_F(RigLoader, NegativeSkin) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf","skin":-1},"controller":"fox.controller.json"})", "/skeleton/skin",
               "negative skin");
}
TEST_F(RigLoader, SkinBeyond32BitsIsNotWrapped) {  // 2^32 + 1 would wrap to skin 1
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf","skin":4294967297},"controller":"fox.controller.json"})",
               "/skeleton/skin", "does not fit in 32 bits");
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf","skin":-2147483649},"controller":"fox.controller.json"})",
               "/skeleton/skin", "does not fit in 32 bits");
}
TEST_F(RigLoader, SkinOutOfRangeIsReportedByTheImporterInTheGltfFile) {
  const std::string path = write("rig.json", R"({"name":"fox","skeleton":{"gltf":"Fox.gltf","skin":3},"controller":"fox.controller.json"})");
  Rig out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(load_rig(path, out, diag));
  bool in_gltf = false;
  for (const auto& d : diag.all()) in_gltf = in_gltf || (d.severity == Diagnostic::Severity::kError && d.file == (dir_ / "Fox.gltf").string());
  EXPECT_TRUE(in_gltf) << diag.to_string();
  EXPECT_EQ(out.name, "sentinel");
}
TEST_F(RigLoader, ClipSourceWithoutKind) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"animations":[]}],"controller":"fox.controller.json"})",
               "/clips/0", "exactly one of \"gltf\" and \"clipsJson\"");
}
TEST_F(RigLoader, ClipSourceWithBothKinds) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf","clipsJson":"c.json"}],"controller":"fox.controller.json"})",
               "/clips/0", "exactly one of");
}
TEST_F(RigLoader, ClipFileNotFound) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf"},{"clipsJson":"extra.clips.json"}],"controller":"fox.controller.json"})",
               "/clips/1/clipsJson", "file not found");
}
TEST_F(RigLoader, UnknownAnimationName) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf","animations":["Walk","Trot"]}],"controller":"fox.controller.json"})",
               "/clips/0/animations/1", "no clip \"Trot\"");
}
TEST_F(RigLoader, AnimationIndexOutOfRange) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf","animations":[{"index":3}]}],"controller":"fox.controller.json"})",
               "/clips/0/animations/0", "no animation with index 3");
}
TEST_F(RigLoader, NameAndIndexTogether) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf","animations":[{"index":1,"name":"Walk"}]}],"controller":"fox.controller.json"})",
               "/clips/0/animations/0", "not both");
}
TEST_F(RigLoader, EmptyRename) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf","animations":[{"name":"Walk","as":""}]}],"controller":"fox.controller.json"})",
               "/clips/0/animations/0/as", "empty clip name");
}
TEST_F(RigLoader, DuplicateClipNames) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf"},{"gltf":"Fox.gltf","animations":["Run"]}],"controller":"fox.controller.json"})",
               "/clips/1/animations/0", "clip name \"Run\" is already used by the clip from /clips/0");
}
TEST_F(RigLoader, DuplicateClipNamesAfterRename) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf","animations":["Run",{"name":"Walk","as":"Run"}]}],"controller":"fox.controller.json"})",
               "/clips/0/animations/1", "already used by the clip from /clips/0/animations/0");
}
TEST_F(RigLoader, NameMapRenamedTwice) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"nameMap":{"rename":[{"from":"a","to":"b"},{"from":"a","to":"c"}]},"controller":"fox.controller.json"})",
               "/nameMap/rename/1/from", "renamed twice");
}
TEST_F(RigLoader, NameMapEmptyPrefix) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"nameMap":{"stripPrefixes":["mixamorig:",""]},"controller":"fox.controller.json"})",
               "/nameMap/stripPrefixes/1", "empty prefix");
}
TEST_F(RigLoader, NameMapWrongTypes) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"nameMap":{"stripPrefixes":[3]},"controller":"fox.controller.json"})",
               "/nameMap/stripPrefixes/0", "expected a string");
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"nameMap":{"rename":[{"from":"a"}]},"controller":"fox.controller.json"})",
               "/nameMap/rename/0", "missing required field \"to\"");
}
TEST_F(RigLoader, ControllerFileNotFound) {
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"controller":"wolf.controller.json"})", "/controller", "file not found");
}
TEST_F(RigLoader, ControllerFormatErrorNamesTheControllerFile) {
  write("bad.controller.json", R"({"layers":[{"name":"L","stateMachine":{"states":[{"name":"S","sped":2}]}}]})");
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"controller":"bad.controller.json"})",
               "/layers/0/stateMachine/states/0/sped", "unknown field", "bad.controller.json");
}
TEST_F(RigLoader, ControllerValidationErrorNamesTheControllerFile) {
  // Fox.gltf's clips are not listed, so the controller's clips are unknown.
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"clips":[{"gltf":"Fox.gltf","animations":["Walk"]}],"controller":"fox.controller.json"})",
               "/layers/0/stateMachine/states/0/blendTree/children/1/clip", "unknown clip \"Run\"", "fox.controller.json");
}
TEST_F(RigLoader, ControllerMaskJointsAreCheckedAgainstTheLoadedSkeleton) {
  write("m.controller.json", R"({"layers":[{"name":"L","stateMachine":{}},{"name":"M","mask":{"joints":["b_Head_05","head"]},"stateMachine":{}}]})");
  expect_error(R"({"name":"fox","skeleton":{"gltf":"Fox.gltf"},"controller":"m.controller.json"})", "/layers/1/mask/joints/1",
               "unknown joint \"head\"", "m.controller.json");
}

}  // namespace
}  // namespace posecast
