// Binding clip tracks to skeleton joints by name, through a NameMap.
#include <gtest/gtest.h>

#include "core/import/binding.h"

namespace posecast {
namespace {

Skeleton three_joints() {
  Skeleton s;
  s.joint_names = {"Hips", "Spine", "Head"};
  s.parents = {-1, 0, 1};
  s.bind_pose.resize(3);
  s.inverse_bind.assign(3, glm::mat4(1.0f));
  return s;
}

Clip clip_with(std::vector<std::string> names) {
  Clip c;
  c.name = "c";
  for (auto& n : names) {
    JointTrack t;
    t.joint_name = n;
    c.tracks.push_back(t);
  }
  return c;
}

TEST(NameMap, StripsFirstMatchingPrefixAfterRename) {
  NameMap m;
  m.strip_prefixes = {"mixamorig:", "Armature|"};
  m.rename = {{"mixamorig:Hips2", "mixamorig:Hips"}, {"Neck", "Head"}};
  EXPECT_EQ(m.map("mixamorig:Spine"), "Spine");
  EXPECT_EQ(m.map("Armature|Spine"), "Spine");
  EXPECT_EQ(m.map("mixamorig:Hips2"), "Hips");  // rename first, then strip
  EXPECT_EQ(m.map("Neck"), "Head");
  EXPECT_EQ(m.map("Other"), "Other");
  EXPECT_EQ(m.map("mixamorig"), "mixamorig");  // shorter than the prefix
}

TEST(Binding, ByNameThroughNameMapAndUnmatchedReported) {
  const Skeleton s = three_joints();
  const Clip c = clip_with({"mixamorig:Head", "mixamorig:Hips", "mixamorig:LeftHand", "Neck", "Tail"});
  NameMap m;
  m.strip_prefixes = {"mixamorig:"};
  m.rename = {{"Neck", "Spine"}};
  const ClipBinding b = bind_clip(c, s, m);
  ASSERT_EQ(b.joint_track.size(), 3u);
  EXPECT_EQ(b.joint_track[0], 1);  // Hips <- track 1
  EXPECT_EQ(b.joint_track[1], 3);  // Spine <- "Neck" renamed
  EXPECT_EQ(b.joint_track[2], 0);  // Head <- track 0
  ASSERT_EQ(b.unmatched.size(), 2u);
  EXPECT_EQ(b.unmatched[0], "LeftHand");
  EXPECT_EQ(b.unmatched[1], "Tail");
}

TEST(Binding, WithoutNameMapPrefixedTracksAreUnmatched) {
  const ClipBinding b = bind_clip(clip_with({"mixamorig:Hips", "Spine"}), three_joints(), NameMap{});
  EXPECT_EQ(b.joint_track[0], -1);
  EXPECT_EQ(b.joint_track[1], 1);
  EXPECT_EQ(b.joint_track[2], -1);
  ASSERT_EQ(b.unmatched.size(), 1u);
  EXPECT_EQ(b.unmatched[0], "mixamorig:Hips");
}

TEST(Binding, TwoTracksOnOneJointReportTheSecond) {
  NameMap m;
  m.strip_prefixes = {"mixamorig:"};
  const ClipBinding b = bind_clip(clip_with({"Spine", "mixamorig:Spine"}), three_joints(), m);
  EXPECT_EQ(b.joint_track[1], 0);
  ASSERT_EQ(b.unmatched.size(), 1u);
  EXPECT_NE(b.unmatched[0].find("Spine"), std::string::npos);
}

}  // namespace
}  // namespace posecast
