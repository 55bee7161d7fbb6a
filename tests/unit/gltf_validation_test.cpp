// glTF import: what is imported from valid files, and every kind of bad input the importer rejects.
// Each bad file is the valid tests/data/gltf/samplers.gltf with one defect, written to a temp file;
// the test checks that the message names the file and the glTF index and that `out` is untouched.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>

#include <nlohmann/json.hpp>

#include "core/import/gltf_importer.h"
#include "test_paths.h"

namespace posecast {
namespace {

using nlohmann::json;

json load_json(const std::string& path) {
  std::ifstream f(path);
  return json::parse(f);
}

std::string base64(const void* data, std::size_t size) {
  static const char* tbl = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const unsigned char*>(data);
  std::string out;
  for (std::size_t i = 0; i < size; i += 3) {
    const unsigned v = (unsigned(p[i]) << 16) | (i + 1 < size ? unsigned(p[i + 1]) << 8 : 0u) |
                       (i + 2 < size ? unsigned(p[i + 2]) : 0u);
    out += tbl[(v >> 18) & 63];
    out += tbl[(v >> 12) & 63];
    out += i + 1 < size ? tbl[(v >> 6) & 63] : '=';
    out += i + 2 < size ? tbl[v & 63] : '=';
  }
  return out;
}

// Adds a buffer + bufferView + float accessor holding `values`; returns the accessor index.
int add_float_accessor(json& doc, const std::vector<float>& values, const std::string& type) {
  const int comps = type == "SCALAR" ? 1 : type == "VEC3" ? 3 : type == "VEC4" ? 4 : 16;
  const std::size_t bytes = values.size() * 4;
  doc["buffers"].push_back({{"byteLength", bytes},
                            {"uri", "data:application/octet-stream;base64," + base64(values.data(), bytes)}});
  doc["bufferViews"].push_back({{"buffer", doc["buffers"].size() - 1}, {"byteOffset", 0}, {"byteLength", bytes}});
  doc["accessors"].push_back({{"bufferView", doc["bufferViews"].size() - 1},
                              {"componentType", 5126},
                              {"count", values.size() / static_cast<std::size_t>(comps)},
                              {"type", type}});
  return static_cast<int>(doc["accessors"].size()) - 1;
}

std::string write_temp(const std::string& name, const json& doc) {
  const std::string path = ::testing::TempDir() + "posecast_" + name + ".gltf";
  std::ofstream f(path);
  f << doc.dump(1);
  return path;
}

GltfAsset sentinel() {
  GltfAsset a;
  a.skeleton.name = "sentinel";
  a.skeleton.joint_names = {"keep"};
  a.clips.resize(1);
  a.clips[0].name = "keep";
  a.unbound = {"keep"};
  return a;
}

bool untouched(const GltfAsset& a) {
  return a.skeleton.name == "sentinel" && a.skeleton.joint_names.size() == 1 && a.clips.size() == 1 &&
         a.clips[0].name == "keep" && a.unbound.size() == 1;
}

// Imports the valid test file with `mutate` applied; expects failure with a message naming the
// file and `location` (and containing `words`), and `out` untouched.
void expect_rejected(const std::string& name, const std::function<void(json&)>& mutate, const std::string& location,
                     const std::string& words, GltfImportOptions options = {}) {
  json doc = load_json(test::data_path("gltf/samplers.gltf"));
  mutate(doc);
  const std::string path = write_temp(name, doc);
  GltfAsset out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(import_gltf(path, options, out, diag)) << name;
  EXPECT_TRUE(untouched(out)) << name;
  bool found = false;
  for (const Diagnostic& d : diag.all()) {
    if (d.severity != Diagnostic::Severity::kError) continue;
    const std::string text = d.to_string();
    if (d.file == path && text.find(location) != std::string::npos && text.find(words) != std::string::npos)
      found = true;
  }
  EXPECT_TRUE(found) << name << ": expected an error naming " << path << " at '" << location << "' saying '" << words
                     << "'; got:\n"
                     << diag.to_string();
}

TEST(GltfImport, ValidSamplerFileImports) {
  GltfAsset a;
  Diagnostics diag;
  ASSERT_TRUE(import_gltf(test::data_path("gltf/samplers.gltf"), {}, a, diag)) << diag.to_string();
  EXPECT_EQ(a.skeleton.joint_names, (std::vector<std::string>{"J0", "J1", "J2"}));
  EXPECT_EQ(a.skeleton.parents, (std::vector<int>{-1, 0, 1}));
  ASSERT_EQ(a.clips.size(), 3u);
  EXPECT_EQ(a.clips[0].name, "Cubic");
  EXPECT_EQ(a.clips[0].tracks[0].translation.interpolation, Interpolation::kHermite);
  EXPECT_EQ(a.clips[1].tracks[0].translation.interpolation, Interpolation::kStep);
  EXPECT_FLOAT_EQ(a.clips[0].duration, 2.0f);
  EXPECT_FLOAT_EQ(a.clips[1].duration, 1.5f);
  EXPECT_FLOAT_EQ(a.clips[2].duration, 1.6f);
  for (const Clip& c : a.clips) {
    EXPECT_TRUE(c.loop);  // glTF has no loop flag: clips loop by default
    EXPECT_EQ(c.start_time, 0.0f);
  }
  // Inverse bind matrices come from the accessor.
  EXPECT_FLOAT_EQ(a.skeleton.inverse_bind[2][3][1], -2.0f);
  // Bind pose = node TRS; J1 is rotated 20 degrees about X.
  EXPECT_NEAR(a.skeleton.bind_pose[1].rotation.x, std::sin(10.0 * M_PI / 180.0), 1e-6);
  EXPECT_FLOAT_EQ(a.skeleton.bind_pose[2].scale.y, 1.5f);
  // root_parent = the Offset node's matrix (T(1,2,3) R_y(90) S(2)).
  EXPECT_FLOAT_EQ(a.skeleton.root_parent[0][2], -2.0f);
  EXPECT_FLOAT_EQ(a.skeleton.root_parent[3][2], 3.0f);
  // The Prop node's translation and its morph weights are reported, not bound.
  ASSERT_EQ(a.unbound.size(), 2u);
  EXPECT_NE(a.unbound[0].find("animations[2].channels[2]"), std::string::npos);
  EXPECT_NE(a.unbound[0].find("Prop"), std::string::npos);
  EXPECT_NE(a.unbound[1].find("weights"), std::string::npos);
  EXPECT_EQ(diag.error_count(), 0u);
  EXPECT_GE(diag.warning_count(), 2u);
  // Clips only carry tracks for animated joints (the baker fills the rest from the bind pose).
  ASSERT_EQ(a.clips[2].tracks.size(), 2u);
  EXPECT_TRUE(a.clips[2].tracks[0].translation.empty());
  EXPECT_EQ(a.clips[2].tracks[0].rotation.keys.size(), 4u);
}

TEST(GltfImport, GlbMatchesGltf) {
  GltfAsset a, b;
  Diagnostics diag;
  ASSERT_TRUE(import_gltf(test::data_path("gltf/samplers.gltf"), {}, a, diag)) << diag.to_string();
  ASSERT_TRUE(import_gltf(test::data_path("gltf/samplers.glb"), {}, b, diag)) << diag.to_string();
  ASSERT_EQ(a.clips.size(), b.clips.size());
  for (std::size_t c = 0; c < a.clips.size(); ++c) {
    ASSERT_EQ(a.clips[c].tracks.size(), b.clips[c].tracks.size());
    for (std::size_t t = 0; t < a.clips[c].tracks.size(); ++t) {
      const auto& ka = a.clips[c].tracks[t].rotation.keys;
      const auto& kb = b.clips[c].tracks[t].rotation.keys;
      ASSERT_EQ(ka.size(), kb.size());
      for (std::size_t k = 0; k < ka.size(); ++k) EXPECT_EQ(ka[k].value, kb[k].value);
    }
  }
}

TEST(GltfImport, ShippedModels) {
  struct Case {
    const char* path;
    std::size_t joints;
    std::vector<std::string> clips;
  };
  for (const Case& c : {Case{"assets/gltf/Fox/Fox.gltf", 24, {"Survey", "Walk", "Run"}},
                        Case{"assets/gltf/CesiumMan/CesiumMan.gltf", 19, {"animation0"}},
                        Case{"assets/gltf/RiggedFigure/RiggedFigure.gltf", 19, {"animation0"}}}) {
    GltfAsset a;
    Diagnostics diag;
    ASSERT_TRUE(import_gltf(test::shared_path(c.path), {}, a, diag)) << diag.to_string();
    EXPECT_EQ(a.skeleton.joint_count(), c.joints) << c.path;
    ASSERT_EQ(a.clips.size(), c.clips.size()) << c.path;
    for (std::size_t i = 0; i < c.clips.size(); ++i) EXPECT_EQ(a.clips[i].name, c.clips[i]) << c.path;
    EXPECT_TRUE(a.unbound.empty()) << c.path;
    Diagnostics v;
    EXPECT_TRUE(validate_skeleton(a.skeleton, c.path, v)) << v.to_string();
  }
  GltfAsset fox;
  Diagnostics diag;
  ASSERT_TRUE(import_gltf(test::shared_path("assets/gltf/Fox/Fox.gltf"), {}, fox, diag));
  EXPECT_EQ(fox.skeleton.joint_names[0], "_rootJoint");
  EXPECT_EQ(fox.skeleton.joint_names[2], "b_Hip_01");
  EXPECT_EQ(fox.skeleton.parents[2], 1);
  EXPECT_EQ(fox.skeleton.parents[13], 2);  // b_Tail01_012 under b_Hip_01
  EXPECT_NEAR(fox.clips[1].duration, 0.7083333f, 1e-6f);
  // CesiumMan: root_parent = Z_UP * Armature (maps the skeleton's +x to scene -z... checked numerically).
  GltfAsset man;
  ASSERT_TRUE(import_gltf(test::shared_path("assets/gltf/CesiumMan/CesiumMan.gltf"), {}, man, diag));
  const glm::mat4 zup(1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1);
  const glm::mat4 arm(-4.371139894487897e-08f, -1, 0, 0, 1, -4.371139894487897e-08f, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1);
  const glm::mat4 expect = zup * arm;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) EXPECT_NEAR(man.skeleton.root_parent[c][r], expect[c][r], 1e-6f);
}

TEST(GltfImport, SecondSkinSelectable) {
  json doc = load_json(test::data_path("gltf/samplers.gltf"));
  doc["skins"].push_back({{"joints", {2, 3}}});  // no inverseBindMatrices
  const std::string path = write_temp("two_skins", doc);
  GltfAsset a;
  Diagnostics diag;
  GltfImportOptions o;
  o.skin = 1;
  ASSERT_TRUE(import_gltf(path, o, a, diag)) << diag.to_string();
  EXPECT_EQ(a.skeleton.joint_names, (std::vector<std::string>{"J1", "J2"}));
  EXPECT_EQ(a.skeleton.parents, (std::vector<int>{-1, 0}));
  // J0 is no joint of skin 1: its channels are unbound; J0's transform is in root_parent.
  EXPECT_EQ(a.skeleton.inverse_bind[1], glm::mat4(1.0f));  // no inverseBindMatrices: identity
  bool j0_unbound = false;
  for (const auto& u : a.unbound) j0_unbound |= u.find("nodes[1] 'J0'") != std::string::npos;
  EXPECT_TRUE(j0_unbound);
  const glm::mat4 offset(0, 0, -2, 0, 0, 2, 0, 0, 2, 0, 0, 0, 1, 2, 3, 1);
  const glm::mat4 j0(1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 1, 0, 1);
  const glm::mat4 expect = offset * j0;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) EXPECT_FLOAT_EQ(a.skeleton.root_parent[c][r], expect[c][r]);
}

// ---- Files and containers

TEST(GltfReject, MissingFile) {
  GltfAsset out = sentinel();
  Diagnostics diag;
  const std::string path = test::data_path("gltf/does_not_exist.gltf");
  EXPECT_FALSE(import_gltf(path, {}, out, diag));
  EXPECT_TRUE(untouched(out));
  ASSERT_EQ(diag.error_count(), 1u);
  EXPECT_EQ(diag.all()[0].file, path);
}

TEST(GltfReject, NotJson) {
  const std::string path = ::testing::TempDir() + "posecast_not_json.gltf";
  std::ofstream(path) << "{ this is not json";
  GltfAsset out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(import_gltf(path, {}, out, diag));
  EXPECT_TRUE(untouched(out));
  ASSERT_GE(diag.error_count(), 1u);
  EXPECT_EQ(diag.all()[0].file, path);
}

TEST(GltfReject, TruncatedGlb) {
  std::ifstream in(test::data_path("gltf/samplers.glb"), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string path = ::testing::TempDir() + "posecast_truncated.glb";
  std::ofstream(path, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  GltfAsset out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(import_gltf(path, {}, out, diag));
  EXPECT_TRUE(untouched(out));
  ASSERT_GE(diag.error_count(), 1u);
  EXPECT_EQ(diag.all()[0].file, path);
}

TEST(GltfReject, WrongExtension) {
  GltfAsset out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(import_gltf("model.fbx", {}, out, diag));
  EXPECT_TRUE(untouched(out));
  EXPECT_NE(diag.to_string().find("model.fbx"), std::string::npos);
}

// ---- Skins and the node hierarchy

TEST(GltfReject, NoSkin) {
  expect_rejected("no_skin", [](json& d) { d.erase("skins"); }, "skins", "no skin");
}
TEST(GltfReject, SkinIndexOutOfRange) {
  GltfImportOptions o;
  o.skin = 3;
  expect_rejected("skin_index", [](json&) {}, "skins[3]", "out of range", o);
}
TEST(GltfReject, JointNodeOutOfRange) {
  expect_rejected("joint_range", [](json& d) { d["skins"][0]["joints"][1] = 99; }, "skins[0].joints[1]", "out of range");
}
TEST(GltfReject, JointListedTwice) {
  expect_rejected("joint_twice", [](json& d) { d["skins"][0]["joints"] = {1, 2, 1}; }, "skins[0].joints[2]",
                  "listed twice");
}
TEST(GltfReject, ParentAfterChildInJoints) {
  expect_rejected("parent_after_child", [](json& d) { d["skins"][0]["joints"] = {2, 1, 3}; }, "skins[0].joints[0]",
                  "parents before children");
}
TEST(GltfReject, DuplicateJointNames) {
  expect_rejected("dup_names", [](json& d) { d["nodes"][3]["name"] = "J1"; }, "skins[0].joints[2]", "unique");
}
TEST(GltfReject, NonJointBetweenJoints) {
  expect_rejected("non_joint_between", [](json& d) {
    d["nodes"][2]["children"] = {5};
    d["nodes"].push_back({{"name", "Mid"}, {"children", {3}}});
  }, "skins[0].joints[2]", "nodes[5] lies between");
}
TEST(GltfReject, RootJointsWithDifferentParents) {
  expect_rejected("roots_differ", [](json& d) {
    d["scenes"][0]["nodes"] = {0, 4};
    d["nodes"][0]["children"] = {1};
    d["skins"][0]["joints"] = {1, 2, 3, 4};
  }, "skins[0].joints[3]", "share one parent");
}
TEST(GltfReject, ChildIndexOutOfRange) {
  expect_rejected("child_range", [](json& d) { d["nodes"][0]["children"] = {1, 4, 40}; }, "nodes[0].children[2]",
                  "out of range");
}
TEST(GltfReject, NodeIsItsOwnChild) {
  expect_rejected("self_child", [](json& d) { d["nodes"][2]["children"] = {2, 3}; }, "nodes[2].children[0]",
                  "own child");
}
TEST(GltfReject, CycleInHierarchy) {
  expect_rejected("cycle", [](json& d) {
    d["nodes"][0]["children"] = {4};
    d["nodes"][3]["children"] = {1};
  }, "nodes[1]", "cycle");
}
TEST(GltfReject, NodeWithTwoParents) {
  expect_rejected("two_parents", [](json& d) { d["nodes"][4]["children"] = {3}; }, "nodes[4].children[0]",
                  "only one parent");
}
TEST(GltfReject, ZeroQuaternionOnJoint) {
  expect_rejected("zero_quat", [](json& d) { d["nodes"][2]["rotation"] = {0, 0, 0, 0}; }, "nodes[2]", "zero quaternion");
}
TEST(GltfReject, ShearedJointMatrix) {
  expect_rejected("shear", [](json& d) {
    d["nodes"][1].erase("translation");
    d["nodes"][1]["matrix"] = {1, 0, 0, 0, 0.5, 1, 0, 0, 0, 0, 1, 0, 0, 1, 0, 1};
  }, "nodes[1]", "shear");
}
TEST(GltfReject, ProjectiveJointMatrix) {
  expect_rejected("projective", [](json& d) {
    d["nodes"][2].erase("translation");
    d["nodes"][2].erase("rotation");
    d["nodes"][2]["matrix"] = {1, 0, 0, 0.25, 0, 1, 0, 0, 0, 0, 1, 0, 0, 1, 0, 1};
  }, "nodes[2]", "not affine");
}
TEST(GltfReject, ZeroScaleJointMatrix) {
  expect_rejected("zero_scale_matrix", [](json& d) {
    d["nodes"][1].erase("translation");
    d["nodes"][1]["matrix"] = {1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 1, 0, 1};
  }, "nodes[1]", "zero scale axis");
}
TEST(GltfReject, TranslationWithTwoNumbers) {
  expect_rejected("short_translation", [](json& d) { d["nodes"][3]["translation"] = {0, 1}; }, "nodes[3]",
                  "translation has 2 numbers, expected 3");
}
TEST(GltfReject, InverseBindTooFew) {
  expect_rejected("ibm_count", [](json& d) { d["accessors"][0]["count"] = 2; }, "accessors[0]",
                  "skins[0].inverseBindMatrices");
}
TEST(GltfReject, InverseBindWrongType) {
  expect_rejected("ibm_type", [](json& d) { d["accessors"][0]["type"] = "VEC4"; }, "accessors[0]", "expected MAT4");
}
TEST(GltfReject, InverseBindNotAffine) {
  expect_rejected("ibm_affine", [](json& d) {
    std::vector<float> m(48, 0.0f);
    for (int j = 0; j < 3; ++j) m[static_cast<std::size_t>(16 * j)] = m[static_cast<std::size_t>(16 * j + 5)] =
        m[static_cast<std::size_t>(16 * j + 10)] = m[static_cast<std::size_t>(16 * j + 15)] = 1.0f;
    m[16 + 3] = 0.5f;  // projective row of matrix 1
    d["skins"][0]["inverseBindMatrices"] = add_float_accessor(d, m, "MAT4");
  }, "accessors[", "matrix 1 is not affine");
}

// ---- Accessors

TEST(GltfReject, AccessorIndexOutOfRange) {
  expect_rejected("accessor_range", [](json& d) { d["animations"][0]["samplers"][1]["output"] = 500; },
                  "animations[0].samplers[1].output", "out of range");
}
TEST(GltfReject, AccessorTypeMismatch) {
  // Translation channel reading the VEC4 rotation output.
  expect_rejected("accessor_type", [](json& d) {
    d["animations"][0]["samplers"][0]["output"] = d["animations"][0]["samplers"][1]["output"];
  }, "accessors[", "expected VEC3 (used as animations[0].samplers[0].output)");
}
TEST(GltfReject, InputNotFloat) {
  expect_rejected("input_type", [](json& d) {
    const int in = d["animations"][1]["samplers"][0]["input"];
    d["accessors"][static_cast<std::size_t>(in)]["componentType"] = 5123;
  }, "accessors[", "is not FLOAT (used as animations[1].samplers[0].input)");
}
TEST(GltfReject, RotationIntegerNotNormalized) {
  expect_rejected("rotation_unnormalized", [](json& d) {
    const int out = d["animations"][2]["samplers"][0]["output"];
    d["accessors"][static_cast<std::size_t>(out)].erase("normalized");
  }, "accessors[", "normalized byte/short (used as animations[2].samplers[0].output)");
}
TEST(GltfReject, AccessorOverrunsBufferView) {
  expect_rejected("accessor_overrun", [](json& d) {
    const int out = d["animations"][1]["samplers"][2]["output"];
    d["accessors"][static_cast<std::size_t>(out)]["count"] = 1000;
  }, "accessors[", "do not fit");
}
// A corrupt count is rejected before anything is allocated for it (found by mutating the Fox:
// 4294967295 elements of a VEC3 output allocated 48 GB before the bounds check).
TEST(GltfReject, HugeAccessorCountAllocatesNothing) {
  expect_rejected("accessor_count", [](json& d) {
    const int out = d["animations"][1]["samplers"][2]["output"];
    d["accessors"][static_cast<std::size_t>(out)]["count"] = 4294967295u;
  }, "accessors[", "4294967295 elements at byteOffset");
}
// tinygltf's own reader took a directory for a file of 2^63 bytes and threw bad_alloc (found by
// MutationCase.FoxGltf).
TEST(GltfReject, BufferUriNamingADirectory) {
  expect_rejected("buffer_dir", [](json& d) { d["buffers"][0]["uri"] = "."; }, "", "not a regular file");
  expect_rejected("buffer_parent_dir", [](json& d) { d["buffers"][0]["uri"] = "../"; }, "", "not a regular file");
}
TEST(GltfReject, HugeCountWithoutBufferView) {
  expect_rejected("zeros_count", [](json& d) {
    const int out = d["animations"][1]["samplers"][2]["output"];
    d["accessors"][static_cast<std::size_t>(out)].erase("bufferView");
    d["accessors"][static_cast<std::size_t>(out)]["count"] = 4294967295u;
  }, "accessors[", "exceeds 16777216 for an accessor without a bufferView");
}
TEST(GltfReject, BufferViewOverrunsBuffer) {
  expect_rejected("view_overrun", [](json& d) {
    const int out = d["animations"][1]["samplers"][2]["output"];
    const int view = d["accessors"][static_cast<std::size_t>(out)]["bufferView"];
    d["bufferViews"][static_cast<std::size_t>(view)]["byteOffset"] = 100000;
  }, "bufferViews[", "exceeds buffers[0]");
}
TEST(GltfReject, HugeAccessorOffsetDoesNotWrap) {
  expect_rejected("accessor_offset", [](json& d) {
    const int out = d["animations"][1]["samplers"][2]["output"];
    d["accessors"][static_cast<std::size_t>(out)]["byteOffset"] = 18446744073709551000ull;
  }, "accessors[", "do not fit");
}
TEST(GltfReject, ByteStrideSmallerThanElement) {
  expect_rejected("stride", [](json& d) {
    const int out = d["animations"][1]["samplers"][2]["output"];
    const int view = d["accessors"][static_cast<std::size_t>(out)]["bufferView"];
    d["bufferViews"][static_cast<std::size_t>(view)]["byteStride"] = 8;
  }, "bufferViews[", "byteStride 8 is smaller");
}
TEST(GltfReject, AccessorCountZero) {
  expect_rejected("count_zero", [](json& d) {
    const int in = d["animations"][1]["samplers"][0]["input"];
    d["accessors"][static_cast<std::size_t>(in)]["count"] = 0;
  }, "accessors[", "count is 0");
}
TEST(GltfReject, BufferViewIndexOutOfRange) {
  expect_rejected("view_index", [](json& d) {
    const int out = d["animations"][1]["samplers"][2]["output"];
    d["accessors"][static_cast<std::size_t>(out)]["bufferView"] = 77;
  }, "accessors[", "bufferView 77 is out of range");
}
TEST(GltfReject, BufferIndexOutOfRange) {
  expect_rejected("buffer_index", [](json& d) {
    const int out = d["animations"][1]["samplers"][2]["output"];
    const int view = d["accessors"][static_cast<std::size_t>(out)]["bufferView"];
    d["bufferViews"][static_cast<std::size_t>(view)]["buffer"] = 5;
  }, "bufferViews[", "buffer 5 is out of range");
}
TEST(GltfReject, SparseAccessor) {
  expect_rejected("sparse", [](json& d) {
    const int out = d["animations"][1]["samplers"][2]["output"];
    d["accessors"][static_cast<std::size_t>(out)]["sparse"] = {
        {"count", 1}, {"indices", {{"bufferView", 0}, {"componentType", 5125}}}, {"values", {{"bufferView", 0}}}};
  }, "accessors[", "sparse");
}
TEST(GltfReject, NaNInOutput) {
  expect_rejected("nan_output", [](json& d) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    d["animations"][1]["samplers"][0]["output"] = add_float_accessor(d, {0, 0, 0, 1, nan, 3, 0, 0, 0}, "VEC3");
  }, "accessors[", "element 1 component 1 is not finite");
}
TEST(GltfReject, InfinityInInput) {
  expect_rejected("inf_input", [](json& d) {
    d["animations"][1]["samplers"][0]["input"] =
        add_float_accessor(d, {0.0f, 1.0f, std::numeric_limits<float>::infinity()}, "SCALAR");
  }, "accessors[", "element 2 component 0 is not finite (used as animations[1].samplers[0].input)");
}

// ---- Animations

TEST(GltfReject, UnsortedInputTimes) {
  expect_rejected("unsorted", [](json& d) {
    d["animations"][1]["samplers"][1]["input"] = add_float_accessor(d, {0.0f, 0.8f, 0.5f}, "SCALAR");
  }, "accessors[", "not strictly increasing at element 2 (0.800000 then 0.500000; used as animations[1].samplers[1].input)");
}
TEST(GltfReject, RepeatedInputTime) {
  expect_rejected("repeated_time", [](json& d) {
    d["animations"][1]["samplers"][1]["input"] = add_float_accessor(d, {0.0f, 0.5f, 0.5f}, "SCALAR");
  }, "accessors[", "not strictly increasing at element 2");
}
TEST(GltfReject, NegativeInputTime) {
  expect_rejected("negative_time", [](json& d) {
    d["animations"][1]["samplers"][1]["input"] = add_float_accessor(d, {-0.25f, 0.5f, 1.0f}, "SCALAR");
  }, "accessors[", "key time 0 is negative");
}
TEST(GltfReject, OutputCountMismatch) {
  expect_rejected("count_mismatch", [](json& d) {
    d["animations"][1]["samplers"][0]["input"] = add_float_accessor(d, {0.0f, 0.5f, 1.0f, 2.0f}, "SCALAR");
  }, "accessors[", "has 3 elements but the input");
}
TEST(GltfReject, CubicOutputNotThreePerKey) {
  expect_rejected("cubic_count", [](json& d) {
    d["animations"][0]["samplers"][0]["output"] =
        add_float_accessor(d, std::vector<float>(12, 0.5f), "VEC3");  // 4 elements for 4 keys
  }, "accessors[", "CUBICSPLINE needs 3 per key");
}
TEST(GltfReject, CubicWithOneKey) {
  expect_rejected("cubic_one_key", [](json& d) {
    d["animations"][0]["samplers"][0]["input"] = add_float_accessor(d, {0.0f}, "SCALAR");
  }, "animations[0].samplers[0]", "at least 2 keys");
}
TEST(GltfReject, UnknownInterpolation) {
  expect_rejected("interpolation", [](json& d) { d["animations"][1]["samplers"][2]["interpolation"] = "QUADRATIC"; },
                  "animations[1].samplers[2]", "QUADRATIC");
}
TEST(GltfReject, ChannelSamplerOutOfRange) {
  expect_rejected("channel_sampler", [](json& d) { d["animations"][1]["channels"][2]["sampler"] = 7; },
                  "animations[1].channels[2]", "sampler index 7 is out of range");
}
TEST(GltfReject, ChannelTargetOutOfRange) {
  expect_rejected("channel_node", [](json& d) { d["animations"][1]["channels"][0]["target"]["node"] = 31; },
                  "animations[1].channels[0]", "target node 31 is out of range");
}
TEST(GltfReject, TwoChannelsOnOneTarget) {
  expect_rejected("channel_twice", [](json& d) {
    d["animations"][0]["channels"][2]["target"] = {{"node", 1}, {"path", "translation"}};
    d["animations"][0]["channels"][2]["sampler"] = 0;
  }, "animations[0].channels[2]", "already animated by animations[0].channels[0]");
}
TEST(GltfReject, ZeroQuaternionKey) {
  expect_rejected("zero_key", [](json& d) {
    d["animations"][1]["samplers"][1]["output"] = add_float_accessor(d, {0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 1}, "VEC4");
  }, "accessors[", "element 1 is a zero quaternion");
}

TEST(GltfReject, ManyErrorsAllReported) {
  json doc = load_json(test::data_path("gltf/samplers.gltf"));
  doc["animations"][0]["channels"][0]["sampler"] = 9;
  doc["animations"][2]["samplers"][1]["interpolation"] = "BEZIER";
  const std::string path = write_temp("many", doc);
  GltfAsset out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(import_gltf(path, {}, out, diag));
  EXPECT_TRUE(untouched(out));
  EXPECT_EQ(diag.error_count(), 2u) << diag.to_string();
}

}  // namespace
}  // namespace posecast
