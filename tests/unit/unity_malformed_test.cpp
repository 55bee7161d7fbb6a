// Malformed Unity inputs: every error names the file and the object (fileID / class) at fault,
// and nothing partial is produced.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/import/unity/unity_import.h"
#include "test_paths.h"

namespace posecast {
namespace {

namespace fs = std::filesystem;

// A copy of tests/data/unity/basic with one text replacement applied.
class Variant {
 public:
  Variant(const std::string& name, const std::string& file, const std::string& from, const std::string& to) {
    root_ = fs::path(::testing::TempDir()) / ("posecast_unity_" + name);
    fs::remove_all(root_);
    fs::copy(test::data_path("unity/basic"), root_, fs::copy_options::recursive);
    if (file.empty()) return;
    const fs::path p = root_ / "Assets" / file;
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    std::string text = ss.str();
    const auto pos = text.find(from);
    EXPECT_NE(pos, std::string::npos) << "test setup: '" << from << "' not in " << file;
    if (pos != std::string::npos) text.replace(pos, from.size(), to);
    std::ofstream(p) << text;
  }
  ~Variant() { fs::remove_all(root_); }
  std::string path(const std::string& rel) const { return (root_ / "Assets" / rel).string(); }
  void remove(const std::string& rel) const { fs::remove(root_ / "Assets" / rel); }

 private:
  fs::path root_;
};

struct Outcome {
  bool ok = false;
  Diagnostics diag;
  UnityImport out;
};

Outcome run(const Variant& v) {
  Outcome o;
  o.out.controller.name = "untouched";
  o.ok = import_unity_controller(v.path("Hero.controller"), "", {}, o.out, o.diag);
  return o;
}

// The first error mentions every part (file name, object, field...).
void expect_error(const Outcome& o, const std::string& file, std::initializer_list<std::string> parts) {
  EXPECT_FALSE(o.ok);
  EXPECT_EQ(o.out.controller.name, "untouched") << "partial result";
  EXPECT_TRUE(o.out.clips.empty());
  ASSERT_GT(o.diag.error_count(), 0u);
  bool found = false;
  for (const Diagnostic& d : o.diag.all()) {
    if (d.severity != Diagnostic::Severity::kError) continue;
    if (d.file.find(file) == std::string::npos) continue;
    const std::string text = d.to_string();
    bool all = true;
    for (const auto& p : parts) all = all && text.find(p) != std::string::npos;
    found = found || all;
  }
  EXPECT_TRUE(found) << o.diag.to_string();
}

TEST(UnityMalformed, BaselineVariantImports) {
  Variant v("baseline", "", "", "");
  const Outcome o = run(v);
  EXPECT_TRUE(o.ok) << o.diag.to_string();
}

TEST(UnityMalformed, BrokenYamlInController) {
  Variant v("broken_yaml", "Hero.controller", "  m_Name: Wave\n", "  m_Name: [Wave\n");
  expect_error(run(v), "Hero.controller", {"&2100", "1102", "YAML"});
}

TEST(UnityMalformed, BrokenYamlInReferencedClip) {
  Variant v("broken_anim", "Anim/Lean.anim", "  m_Name: Lean\n", "  m_Name: {Lean\n");
  expect_error(run(v), "Lean.anim", {"&7400000", "YAML"});
}

TEST(UnityMalformed, MissingMaskGuid) {
  Variant v("missing_guid", "Hero.controller", "guid: 55555555555555555555555555555555",
            "guid: 5555555555555555555555555555dead");
  expect_error(run(v), "Hero.controller", {"AnimatorController 'Hero'", "m_Mask", "5555555555555555555555555555dead"});
}

TEST(UnityMalformed, MissingBlendTreeAssetGuid) {
  Variant v("missing_tree", "", "", "");
  v.remove("Anim/Locomotion.asset.meta");
  expect_error(run(v), "Hero.controller", {"AnimatorState 'Move'", "&2002", "m_Motion", "44444444444444444444444444444444"});
}

TEST(UnityMalformed, DanglingFileIdInController) {
  Variant v("dangling", "Hero.controller", "    m_State: {fileID: 2005}", "    m_State: {fileID: 2006}");
  expect_error(run(v), "Hero.controller", {"AnimatorStateMachine 'Combat'", "&1001", "dangling", "2006"});
}

TEST(UnityMalformed, DanglingFileIdAcrossFiles) {
  Variant v("dangling_asset", "Anim/Locomotion.asset", "m_Motion: {fileID: 20600002}", "m_Motion: {fileID: 20600003}");
  expect_error(run(v), "Locomotion.asset", {"BlendTree 'Locomotion'", "&20600000", "m_Childs[2]", "20600003"});
}

TEST(UnityMalformed, DanglingGuidFileIdAcrossFiles) {
  Variant v("dangling_guid_fileid", "Hero.controller",
            "m_Motion: {fileID: 7400000, guid: 22222222222222222222222222222222, type: 2}\n  m_Tag: rest",
            "m_Motion: {fileID: 7400001, guid: 22222222222222222222222222222222, type: 2}\n  m_Tag: rest");
  expect_error(run(v), "Hero.controller", {"AnimatorState 'Idle'", "m_Motion", "7400001", "Idle.anim"});
}

TEST(UnityMalformed, WrongClassInTransitionList) {
  Variant v("wrong_class", "Hero.controller", "  m_Transitions:\n  - {fileID: 4005}", "  m_Transitions:\n  - {fileID: 5001}");
  expect_error(run(v), "Hero.controller", {"AnimatorState 'Move'", "m_Transitions[0]", "AnimatorTransition", "expected AnimatorStateTransition (1101)"});
}

TEST(UnityMalformed, WrongClassForMask) {
  Variant v("wrong_mask", "Hero.controller", "m_Mask: {fileID: 31900000, guid: 55555555555555555555555555555555, type: 2}",
            "m_Mask: {fileID: 7400000, guid: 22222222222222222222222222222222, type: 2}");
  expect_error(run(v), "Hero.controller", {"m_Mask", "AnimationClip 'Idle'", "expected AvatarMask"});
}

TEST(UnityMalformed, C2_ConditionMode5IsLegacy) {
  Variant v("mode5", "Hero.controller", "  - m_ConditionMode: 7\n", "  - m_ConditionMode: 5\n");
  expect_error(run(v), "Hero.controller", {"&4007", "m_ConditionMode", "mode 5"});
}

TEST(UnityMalformed, Unity4FormatRejected) {
  Variant v("unity4", "Hero.controller", "--- !u!1101 &4001\nAnimatorStateTransition:", "--- !u!1101 &4001\nTransition:");
  expect_error(run(v), "Hero.controller", {"Unity 4", "&4001"});
}

TEST(UnityMalformed, DuplicateStateNames) {
  Variant v("dup_names", "Hero.controller", "  m_Name: Move\n", "  m_Name: Idle\n");
  expect_error(run(v), "Hero.controller", {"AnimatorStateMachine 'Base'", "two states named 'Idle'"});
}

TEST(UnityMalformed, ReferencedTransitionWithoutDestination) {
  Variant v("no_dest", "Hero.controller", "  m_DstState: {fileID: 2005}\n  m_Solo: 0\n  m_Mute: 0\n  m_IsExit: 0\n  serializedVersion: 3\n  m_TransitionDuration: 0.25\n  m_TransitionOffset: 0\n  m_ExitTime: 0.75\n  m_HasExitTime: 0\n  m_HasFixedDuration: 1\n  m_InterruptionSource: 4",
            "  m_DstState: {fileID: 0}\n  m_Solo: 0\n  m_Mute: 0\n  m_IsExit: 0\n  serializedVersion: 3\n  m_TransitionDuration: 0.25\n  m_TransitionOffset: 0\n  m_ExitTime: 0.75\n  m_HasExitTime: 0\n  m_HasFixedDuration: 1\n  m_InterruptionSource: 4");
  expect_error(run(v), "Hero.controller", {"&4007", "no destination"});
}

TEST(UnityMalformed, K10_CompressedFlagWithoutCompressedCurvesIsAccepted) {
  Variant v("compressed_flag", "Anim/Idle.anim", "  m_Compressed: 0\n", "  m_Compressed: 1\n");
  const Outcome o = run(v);
  EXPECT_TRUE(o.ok) << o.diag.to_string();
}

TEST(UnityMalformed, K10_CompressedRotationCurvesRejected) {
  Variant v("compressed", "Anim/Idle.anim", "  m_Compressed: 0\n  m_UseHighQualityCurve: 1\n  m_RotationCurves:",
            "  m_Compressed: 1\n  m_UseHighQualityCurve: 1\n  m_CompressedRotationCurves:\n  - path: Root/Hips\n  m_RotationCurves:");
  // drop the original empty list so the key is not duplicated
  std::ifstream in(v.path("Anim/Idle.anim"));
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  text.erase(text.find("  m_CompressedRotationCurves: []\n"), 33);
  std::ofstream(v.path("Anim/Idle.anim")) << text;
  expect_error(run(v), "Idle.anim", {"AnimationClip 'Idle'", "&7400000", "m_CompressedRotationCurves", "not supported"});
}

TEST(UnityMalformed, TwoTracksEndingInTheSameJoint) {
  Variant v("dup_joint", "Anim/Idle.anim", "    path: Root/Hips/Spine\n", "    path: Other/Hips\n");
  expect_error(run(v), "Idle.anim", {"AnimationClip 'Idle'", "m_ScaleCurves[0]", "'Root/Hips'", "'Other/Hips'"});
}

TEST(UnityMalformed, BadNumberInKeyframe) {
  Variant v("bad_number", "Anim/Lean.anim", "        time: 1.5\n", "        time: soon\n");
  expect_error(run(v), "Lean.anim", {"AnimationClip 'Lean'", "m_EulerCurves[0].curve.m_Curve[2].time", "number"});
}

TEST(UnityMalformed, UnsortedKeys) {
  Variant v("unsorted", "Anim/Lean.anim", "        time: 1.5\n", "        time: 0.5\n");
  expect_error(run(v), "Lean.anim", {"m_EulerCurves[0].curve.m_Curve[2].time", "sorted"});
}

TEST(UnityMalformed, ScalarWhereACurveIsExpected) {
  Variant v("scalar_curve", "Anim/Idle.anim", "  m_ScaleCurves:\n  - curve:", "  m_ScaleCurves:\n  - 5\n  - curve:");
  expect_error(run(v), "Idle.anim", {"AnimationClip 'Idle'", "m_ScaleCurves[0]"});
}

TEST(UnityMalformed, ScalarWhereAStateIsExpected) {
  Variant v("scalar_state", "Hero.controller", "  m_ChildStates:\n  - serializedVersion: 1\n    m_State: {fileID: 2004}",
            "  m_ChildStates:\n  - 7\n  - serializedVersion: 1\n    m_State: {fileID: 2004}");
  expect_error(run(v), "Hero.controller", {"AnimatorStateMachine 'Combat'", "m_ChildStates[0]"});
}

TEST(UnityMalformed, NoControllerObject) {
  Variant v("no_controller", "Hero.controller", "--- !u!91 &9100000\nAnimatorController:", "--- !u!90 &9100000\nAvatar:");
  expect_error(run(v), "Hero.controller", {"no AnimatorController"});
}

TEST(UnityMalformed, ClipFileErrorsNameTheFile) {
  Clip c;
  c.name = "untouched";
  std::vector<std::string> paths;
  Diagnostics d;
  EXPECT_FALSE(import_unity_clip(test::data_path("unity/basic/Assets/UpperBody.mask"), {}, c, paths, d));
  EXPECT_EQ(c.name, "untouched");
  EXPECT_NE(d.to_string().find("UpperBody.mask"), std::string::npos);
  EXPECT_NE(d.to_string().find("no AnimationClip"), std::string::npos);
}

}  // namespace
}  // namespace posecast
