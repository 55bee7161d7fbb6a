// GLSL and C++ agree on every struct of baked_layout.h: the std430 member offsets and array
// strides that glslang wrote into the SPIR-V of shaders/layout_probe.comp (OpMemberDecorate
// Offset, OpDecorate ArrayStride) are compared with offsetof/sizeof. No device needed.
#include <gtest/gtest.h>

#include <cstddef>
#include <fstream>
#include <iterator>
#include <set>
#include <map>
#include <string>
#include <vector>

#include "core/bake/baked_layout.h"
#include "test_paths.h"
#include "vulkan/spirv_shaders.h"

namespace posecast {
namespace {

using namespace posecast::baked;

struct Field {
  const char* name;
  std::size_t offset;
};
struct CppStruct {
  const char* name;
  std::size_t size;
  std::vector<Field> fields;  // in declaration order
};

#define F(T, f) Field{#f, offsetof(T, f)}
#define S(T, ...) CppStruct{#T, sizeof(T), {__VA_ARGS__}}

const std::vector<CppStruct>& cpp_structs() {
  static const std::vector<CppStruct> all = {
      S(BakedJoint, F(BakedJoint, parent), F(BakedJoint, depth), F(BakedJoint, bind_t), F(BakedJoint, bind_r),
        F(BakedJoint, bind_s)),
      S(Mat3x4, F(Mat3x4, m)),
      S(PoseTransform, F(PoseTransform, t), F(PoseTransform, r), F(PoseTransform, s)),
      S(BakedClip, F(BakedClip, first_channel), F(BakedClip, first_float_curve), F(BakedClip, float_curve_count),
        F(BakedClip, first_event), F(BakedClip, event_count), F(BakedClip, reference_pose), F(BakedClip, start_time),
        F(BakedClip, duration), F(BakedClip, inv_duration), F(BakedClip, cycle_offset), F(BakedClip, flags),
        F(BakedClip, name_id), F(BakedClip, first_time_group), F(BakedClip, time_group_count),
        F(BakedClip, reference_clip), F(BakedClip, reference_time)),
      S(BakedTimeGroup, F(BakedTimeGroup, first_time), F(BakedTimeGroup, key_count), F(BakedTimeGroup, first_bucket),
        F(BakedTimeGroup, bucket_count), F(BakedTimeGroup, t0), F(BakedTimeGroup, bucket_scale),
        F(BakedTimeGroup, coeff_stride)),
      S(BakedChannel, F(BakedChannel, mode), F(BakedChannel, time_group), F(BakedChannel, first_coeff),
        F(BakedChannel, flags)),
      S(BakedEvent, F(BakedEvent, time), F(BakedEvent, name_id), F(BakedEvent, int_value), F(BakedEvent, float_value),
        F(BakedEvent, string_id), F(BakedEvent, flags)),
      S(BakedParameter, F(BakedParameter, type), F(BakedParameter, default_bits)),
      S(BakedCondition, F(BakedCondition, mode), F(BakedCondition, parameter), F(BakedCondition, threshold),
        F(BakedCondition, param_type)),
      S(BakedTransition, F(BakedTransition, target_kind), F(BakedTransition, target_index),
        F(BakedTransition, first_condition), F(BakedTransition, condition_count), F(BakedTransition, flags),
        F(BakedTransition, exit_time), F(BakedTransition, duration), F(BakedTransition, offset),
        F(BakedTransition, interruption_source), F(BakedTransition, list_owner), F(BakedTransition, list_index),
        F(BakedTransition, name_id)),
      S(BakedRouting, F(BakedRouting, target_kind), F(BakedRouting, target_index), F(BakedRouting, first_condition),
        F(BakedRouting, condition_count), F(BakedRouting, flags)),
      S(BakedState, F(BakedState, machine), F(BakedState, layer), F(BakedState, motion_kind),
        F(BakedState, motion_index), F(BakedState, speed), F(BakedState, speed_parameter), F(BakedState, cycle_offset),
        F(BakedState, cycle_offset_parameter), F(BakedState, time_parameter), F(BakedState, first_transition),
        F(BakedState, transition_count), F(BakedState, flags), F(BakedState, name_id), F(BakedState, leaf_count)),
      S(BakedMachine, F(BakedMachine, parent), F(BakedMachine, layer), F(BakedMachine, default_state),
        F(BakedMachine, first_entry), F(BakedMachine, entry_count), F(BakedMachine, first_exit_routing),
        F(BakedMachine, exit_routing_count), F(BakedMachine, name_id)),
      S(BakedLayer, F(BakedLayer, root_machine), F(BakedLayer, first_any_state), F(BakedLayer, any_state_count),
        F(BakedLayer, default_weight), F(BakedLayer, blending), F(BakedLayer, mask), F(BakedLayer, synced_layer),
        F(BakedLayer, first_synced_motion), F(BakedLayer, flags), F(BakedLayer, max_contributors),
        F(BakedLayer, name_id)),
      S(BakedBlendNode, F(BakedBlendNode, type), F(BakedBlendNode, parameter_x), F(BakedBlendNode, parameter_y),
        F(BakedBlendNode, first_child), F(BakedBlendNode, child_count), F(BakedBlendNode, flags),
        F(BakedBlendNode, fallback_duration)),
      S(BakedBlendChild, F(BakedBlendChild, motion_kind), F(BakedBlendChild, motion_index),
        F(BakedBlendChild, threshold), F(BakedBlendChild, position_x), F(BakedBlendChild, position_y),
        F(BakedBlendChild, time_scale), F(BakedBlendChild, cycle_offset), F(BakedBlendChild, direct_parameter),
        F(BakedBlendChild, fixed_length), F(BakedBlendChild, inv_gap)),
      S(LayerState, F(LayerState, current_state), F(LayerState, tau), F(LayerState, tau_prev), F(LayerState, flags),
        F(LayerState, transition), F(LayerState, dst_state), F(LayerState, dst_tau), F(LayerState, dst_tau_prev),
        F(LayerState, progress), F(LayerState, frozen_duration), F(LayerState, weight),
        F(LayerState, source_list_owner)),
      S(Contributor, F(Contributor, clip), F(Contributor, time), F(Contributor, weight), F(Contributor, flags)),
      S(LayerPoseRequest, F(LayerPoseRequest, contributor_count), F(LayerPoseRequest, frozen_weight),
        F(LayerPoseRequest, flags), F(LayerPoseRequest, layer_weight)),
      S(FiredEvent, F(FiredEvent, unit), F(FiredEvent, kind), F(FiredEvent, layer), F(FiredEvent, state),
        F(FiredEvent, clip), F(FiredEvent, event_index), F(FiredEvent, weight), F(FiredEvent, layer_weight)),
  };
  return all;
}
#undef F
#undef S

// What the SPIR-V says about one struct type.
struct SpirvStruct {
  std::vector<std::string> member_names;
  std::map<std::uint32_t, std::uint32_t> offsets;  // member -> Offset
  std::uint32_t array_stride = 0;                  // ArrayStride of the runtime array of it
};

// Minimal SPIR-V walk: OpName/OpMemberName for names, OpMemberDecorate Offset, OpDecorate
// ArrayStride on OpTypeRuntimeArray. Struct types named alike (glslang may emit one per block)
// must agree with each other too.
std::map<std::string, SpirvStruct> reflect(std::span<const std::uint32_t> words, std::string* error) {
  constexpr std::uint32_t kOpName = 5, kOpMemberName = 6, kOpTypeRuntimeArray = 29, kOpTypeStruct = 30,
                          kOpDecorate = 71, kOpMemberDecorate = 72;
  constexpr std::uint32_t kDecArrayStride = 6, kDecOffset = 35;
  auto str = [&](std::size_t at, std::size_t end) {
    std::string s;
    for (std::size_t w = at; w < end; ++w) {
      for (int b = 0; b < 4; ++b) {
        const char c = static_cast<char>((words[w] >> (8 * b)) & 0xFFu);
        if (c == '\0') return s;
        s += c;
      }
    }
    return s;
  };
  std::map<std::uint32_t, std::string> names;
  std::map<std::uint32_t, std::map<std::uint32_t, std::string>> member_names;
  std::map<std::uint32_t, std::map<std::uint32_t, std::uint32_t>> offsets;
  std::map<std::uint32_t, std::uint32_t> strides;
  std::map<std::uint32_t, std::uint32_t> runtime_array_elem;  // array id -> element type
  std::vector<std::uint32_t> structs;
  if (words.size() < 5 || words[0] != 0x07230203u) {
    *error = "not SPIR-V";
    return {};
  }
  for (std::size_t i = 5; i < words.size();) {
    const std::uint32_t op = words[i] & 0xFFFFu;
    const std::uint32_t n = words[i] >> 16;
    if (n == 0 || i + n > words.size()) {
      *error = "truncated instruction at word " + std::to_string(i);
      return {};
    }
    if (op == kOpName) names[words[i + 1]] = str(i + 2, i + n);
    if (op == kOpMemberName) member_names[words[i + 1]][words[i + 2]] = str(i + 3, i + n);
    if (op == kOpMemberDecorate && n >= 5 && words[i + 3] == kDecOffset) offsets[words[i + 1]][words[i + 2]] = words[i + 4];
    if (op == kOpDecorate && n >= 4 && words[i + 2] == kDecArrayStride) strides[words[i + 1]] = words[i + 3];
    if (op == kOpTypeRuntimeArray) runtime_array_elem[words[i + 1]] = words[i + 2];
    if (op == kOpTypeStruct) structs.push_back(words[i + 1]);
    i += n;
  }
  std::map<std::string, SpirvStruct> out;
  for (std::uint32_t id : structs) {
    SpirvStruct s;
    for (const auto& [m, name] : member_names[id]) s.member_names.push_back(name);
    s.offsets = offsets[id];
    for (const auto& [arr, elem] : runtime_array_elem) {
      if (elem == id) s.array_stride = strides[arr];
    }
    const std::string& name = names[id];
    auto [it, fresh] = out.emplace(name, s);
    if (!fresh && (it->second.offsets != s.offsets || (s.array_stride != 0 && it->second.array_stride != 0 &&
                                                       s.array_stride != it->second.array_stride))) {
      *error += "struct " + name + " appears twice with different layouts\n";
    }
    if (!fresh && it->second.array_stride == 0) it->second.array_stride = s.array_stride;
  }
  return out;
}

TEST(VulkanLayout, GlslStructOffsetsAndSizesMatchCpp) {
  std::string error;
  const auto reflected = reflect(vk::spirv::layout_probe_code(), &error);
  ASSERT_TRUE(error.empty()) << error;
  for (const CppStruct& cpp : cpp_structs()) {
    SCOPED_TRACE(cpp.name);
    auto it = reflected.find(cpp.name);
    ASSERT_NE(it, reflected.end()) << "layout_probe.comp has no buffer of " << cpp.name;
    const SpirvStruct& glsl = it->second;
    // Same member list: a field added on one side only fails here.
    ASSERT_EQ(glsl.member_names.size(), cpp.fields.size());
    for (std::size_t m = 0; m < cpp.fields.size(); ++m) {
      EXPECT_EQ(glsl.member_names[m], cpp.fields[m].name);
      auto off = glsl.offsets.find(static_cast<std::uint32_t>(m));
      ASSERT_NE(off, glsl.offsets.end()) << cpp.fields[m].name << " has no Offset";
      EXPECT_EQ(off->second, cpp.fields[m].offset) << cpp.fields[m].name;
    }
    EXPECT_EQ(glsl.array_stride, cpp.size) << "std430 array stride vs sizeof";
  }
}

TEST(VulkanLayout, ProbeCoversEveryStructOfTheHeader) {
  // Every `struct X {` of baked_layout.h must be in the table above (and so in the probe).
  std::ifstream in(test::source_path("server/core/bake/baked_layout.h"));
  ASSERT_TRUE(in) << "cannot read baked_layout.h";
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // Plain scan (std::regex trips GCC 12's -Wmaybe-uninitialized under the sanitizers).
  std::set<std::string> header;
  const std::string key = "\nstruct ";
  for (std::size_t at = text.find(key); at != std::string::npos; at = text.find(key, at + 1)) {
    const std::size_t begin = at + key.size();
    const std::size_t end = text.find(' ', begin);
    if (end != std::string::npos && text.compare(end, 2, " {") == 0) header.insert(text.substr(begin, end - begin));
  }
  std::set<std::string> tested;
  for (const CppStruct& s : cpp_structs()) tested.insert(s.name);
  EXPECT_FALSE(header.empty());
  EXPECT_EQ(header, tested);
}

// Some shaders move records as whole words through vector aliases of their bindings, unpacking
// the fields in declaration order: pose_fused.comp stores a PoseTransform as 5 uvec2 (kStorePairs),
// state_machine.comp a LayerState as 3 uvec4 and a Contributor and a LayerPoseRequest as one
// (kVectorRecords). Those word counts hold only for these sizes and orders.
TEST(VulkanLayout, RecordsMovedAsWordsHaveTheSizesAndOrderTheShadersAssume) {
  EXPECT_EQ(sizeof(PoseTransform), 5 * 8u);
  EXPECT_EQ(sizeof(LayerState), 3 * 16u);
  EXPECT_EQ(sizeof(Contributor), 16u);
  EXPECT_EQ(sizeof(LayerPoseRequest), 16u);
  EXPECT_EQ(offsetof(PoseTransform, t), 0u);
  EXPECT_EQ(offsetof(PoseTransform, r), 12u);
  EXPECT_EQ(offsetof(PoseTransform, s), 28u);
  const std::size_t state_words[] = {
      offsetof(LayerState, current_state), offsetof(LayerState, tau),           offsetof(LayerState, tau_prev),
      offsetof(LayerState, flags),         offsetof(LayerState, transition),    offsetof(LayerState, dst_state),
      offsetof(LayerState, dst_tau),       offsetof(LayerState, dst_tau_prev),  offsetof(LayerState, progress),
      offsetof(LayerState, frozen_duration), offsetof(LayerState, weight),      offsetof(LayerState, source_list_owner)};
  for (std::size_t i = 0; i < std::size(state_words); ++i) EXPECT_EQ(state_words[i], 4 * i) << "LayerState word " << i;
  EXPECT_EQ(offsetof(Contributor, clip), 0u);
  EXPECT_EQ(offsetof(Contributor, time), 4u);
  EXPECT_EQ(offsetof(Contributor, weight), 8u);
  EXPECT_EQ(offsetof(Contributor, flags), 12u);
  EXPECT_EQ(offsetof(LayerPoseRequest, contributor_count), 0u);
  EXPECT_EQ(offsetof(LayerPoseRequest, frozen_weight), 4u);
  EXPECT_EQ(offsetof(LayerPoseRequest, flags), 8u);
  EXPECT_EQ(offsetof(LayerPoseRequest, layer_weight), 12u);
}

}  // namespace
}  // namespace posecast
