// Unity text serialization reader (spec §16.1): headers, stripped documents, 64-bit fileIDs,
// errors naming file, line and object.
#include <gtest/gtest.h>

#include "core/import/unity/unity_yaml.h"

namespace posecast::unity {
namespace {

TEST(UnityYaml, ParsesHeadersStrippedAndNegativeFileIds) {
  const std::string text =
      "%YAML 1.1\n%TAG !u! tag:unity3d.com,2011:\n"
      "--- !u!1102 &-8923454449412318138\nAnimatorState:\n  m_Name: Walk\n  m_Speed: 1.5\n"
      "--- !u!1 &100100000 stripped\nGameObject:\n  m_CorrespondingSourceObject: {fileID: 0}\n"
      "--- !u!74 &7400000\r\nAnimationClip:\r\n  m_Name: Run\r\n  m_Motion: {fileID: 1720936854327583921, guid: 478b95a001ebb1244880c127a7c37590,\r\n    type: 3}\r\n";
  File f;
  Diagnostics d;
  ASSERT_TRUE(parse_file(text, "a.controller", f, d)) << d.to_string();
  ASSERT_EQ(f.objects.size(), 3u);
  const Object* s = f.find(-8923454449412318138LL);
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->class_id, 1102);
  EXPECT_EQ(s->type_name, "AnimatorState");
  EXPECT_EQ(s->body["m_Name"].Scalar(), "Walk");
  EXPECT_FALSE(s->stripped);
  const Object* g = f.find(100100000);
  ASSERT_NE(g, nullptr);
  EXPECT_TRUE(g->stripped);
  const Object* c = f.find(7400000);
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->body["m_Motion"]["fileID"].Scalar(), "1720936854327583921");
  EXPECT_EQ(c->body["m_Motion"]["type"].Scalar(), "3");
  EXPECT_EQ(c->line, 10);
  EXPECT_EQ(describe(*s), "AnimatorState 'Walk' (!u!1102 &-8923454449412318138)");
}

TEST(UnityYaml, BrokenYamlNamesFileLineAndObject) {
  const std::string text =
      "%YAML 1.1\n%TAG !u! tag:unity3d.com,2011:\n"
      "--- !u!1102 &5\nAnimatorState:\n  m_Name: Walk\n"
      "--- !u!1101 &6\nAnimatorStateTransition:\n  m_Conditions: [\n  m_Name: x\n";
  File f;
  f.path = "untouched";
  Diagnostics d;
  EXPECT_FALSE(parse_file(text, "broken.controller", f, d));
  EXPECT_EQ(f.path, "untouched");
  ASSERT_EQ(d.error_count(), 1u);
  const Diagnostic& e = d.all()[0];
  EXPECT_EQ(e.file, "broken.controller");
  EXPECT_NE(e.location.find("&6"), std::string::npos) << e.location;
  EXPECT_NE(e.location.find("1101"), std::string::npos) << e.location;
  EXPECT_NE(e.message.find("YAML"), std::string::npos);
}

TEST(UnityYaml, RejectsBadHeadersDuplicatesAndNonUnityFiles) {
  Diagnostics d1;
  File f;
  EXPECT_FALSE(parse_file("%YAML 1.1\n--- !u!abc &1\nX:\n  a: 1\n", "h.asset", f, d1));
  EXPECT_NE(d1.to_string().find("class ID"), std::string::npos);
  Diagnostics d2;
  EXPECT_FALSE(parse_file("%YAML 1.1\n--- !u!1 &1\nX:\n  a: 1\n--- !u!1 &1\nX:\n  a: 2\n", "d.asset", f, d2));
  EXPECT_NE(d2.to_string().find("duplicate fileID"), std::string::npos);
  Diagnostics d3;
  EXPECT_FALSE(parse_file("{\"json\": true}\n", "j.controller", f, d3));
  EXPECT_NE(d3.to_string().find("not a Unity"), std::string::npos);
  Diagnostics d4;
  EXPECT_FALSE(parse_file(std::string("Unity\0binary", 12), "b.controller", f, d4));
  EXPECT_NE(d4.to_string().find("Force Text"), std::string::npos);
}

TEST(UnityYaml, MetaGuidAndModelClipNames) {
  EXPECT_EQ(meta_guid("fileFormatVersion: 2\nguid: e5035cdbf987d9d4da92a0bd486b18c1\nNativeFormatImporter:\n"),
            "e5035cdbf987d9d4da92a0bd486b18c1");
  const std::string meta =
      "fileFormatVersion: 2\nguid: 52ff7facc4957e944815ef86a2669a4a\nModelImporter:\n  serializedVersion: 19301\n"
      "  internalIDToNameTable:\n  - first:\n      74: 1827226128182048838\n    second: Idle\n"
      "  - first:\n      1: 100000\n    second: Root\n"
      "  fileIDToRecycleName:\n    7400002: OldRun\n    100000: Root\n";
  const auto names = model_clip_names(meta);
  ASSERT_EQ(names.size(), 2u);
  EXPECT_EQ(names.at(1827226128182048838LL), "Idle");
  EXPECT_EQ(names.at(7400002), "OldRun");
}

}  // namespace
}  // namespace posecast::unity
