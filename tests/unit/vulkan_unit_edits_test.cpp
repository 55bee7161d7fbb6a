// Units created and destroyed on a live world, applied to a rig's GPU copies in place
// (server/vulkan/unit_edits.h): every per-unit buffer of the pose evaluator and the state machines
// follows the World's swap-removes on the device, created units' rows come from the host, and a
// rig moved into larger buffers keeps every unit's state. Checked bit for bit against the same
// edits made to host arrays (World::destroy_unit's order of operations).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <random>
#include <vector>

#include "core/runtime/world_data.h"
#include "test_paths.h"
#include "vulkan/gpu_pose_evaluator.h"
#include "vulkan/gpu_state_machine.h"
#include "vulkan/unit_edits.h"
#include "vulkan_test_support.h"

namespace posecast {
namespace {

using test::VulkanTest;

// One unit's rows of every array, as the host holds them (RigInstances' layouts).
struct HostUnits {
  std::size_t joints = 0, layers = 0, params = 0, contributors = 0;
  std::vector<baked::PoseTransform> local, frozen;
  std::vector<baked::Mat3x4> model, skin;  // uploaded with created units; recomputed before a download
  std::vector<std::uint32_t> params_bits;
  std::vector<baked::LayerState> states;
  std::vector<baked::Contributor> contrib;
  std::vector<baked::LayerPoseRequest> requests;
  std::uint32_t count = 0;

  template <class T>
  static void move_row(std::vector<T>& v, std::size_t per, std::uint32_t from, std::uint32_t to) {
    std::copy_n(v.begin() + static_cast<std::ptrdiff_t>(from * per), per, v.begin() + static_cast<std::ptrdiff_t>(to * per));
  }
  template <class T>
  static void resize(std::vector<T>& v, std::size_t per, std::uint32_t units) { v.resize(units * per); }

  // A unit of random bits (valid clip indices where the pose evaluator checks them).
  void push(std::mt19937& rng) {
    ++count;
    auto fill = [&](auto& v, std::size_t per) {
      resize(v, per, count);
      auto* bytes = reinterpret_cast<unsigned char*>(v.data() + (count - 1) * per);
      for (std::size_t i = 0; i < per * sizeof(v[0]); ++i) bytes[i] = static_cast<unsigned char>(rng());
    };
    fill(local, joints);
    fill(model, joints);
    fill(skin, joints);
    fill(frozen, joints * layers);
    fill(params_bits, params);
    fill(states, layers);
    fill(contrib, contributors);
    fill(requests, layers);
    for (std::size_t c = 0; c < contributors; ++c) contrib[(count - 1) * contributors + c].clip = 0;
    for (std::size_t l = 0; l < layers; ++l) requests[(count - 1) * layers + l].contributor_count = 0;
  }
  void swap_remove(std::uint32_t slot) {
    const std::uint32_t last = count - 1;
    move_row(local, joints, last, slot);
    move_row(model, joints, last, slot);
    move_row(skin, joints, last, slot);
    move_row(frozen, joints * layers, last, slot);
    move_row(params_bits, params, last, slot);
    move_row(states, layers, last, slot);
    move_row(contrib, contributors, last, slot);
    move_row(requests, layers, last, slot);
    count = last;
    resize(local, joints, count);
    resize(model, joints, count);
    resize(skin, joints, count);
    resize(frozen, joints * layers, count);
    resize(params_bits, params, count);
    resize(states, layers, count);
    resize(contrib, contributors, count);
    resize(requests, layers, count);
  }
};

// What the GPU holds, downloaded, equal bit for bit to `want` (a test failure names the array).
void expect_gpu_holds(vk::GpuPoseEvaluator& pose, vk::GpuStateMachine& sm, const HostUnits& want) {
  ASSERT_EQ(pose.unit_count(), want.count);
  ASSERT_EQ(sm.unit_count(), want.count);
  std::vector<baked::PoseTransform> local(want.local.size()), frozen(want.frozen.size());
  ASSERT_TRUE(pose.download_state(local, {}, {}, frozen).ok());
  std::vector<std::uint32_t> params(want.params_bits.size());
  std::vector<baked::LayerState> states(want.states.size());
  std::vector<baked::Contributor> contrib(want.contrib.size());
  std::vector<baked::LayerPoseRequest> requests(want.requests.size());
  ASSERT_TRUE(sm.download_state(params, states, contrib, requests).ok());
  auto same = [](const auto& a, const auto& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0;
  };
  EXPECT_TRUE(same(local, want.local)) << "local poses";
  EXPECT_TRUE(same(frozen, want.frozen)) << "frozen poses";
  EXPECT_TRUE(same(params, want.params_bits)) << "parameters";
  EXPECT_TRUE(same(states, want.states)) << "layer states";
  EXPECT_TRUE(same(contrib, want.contrib)) << "contributors";
  EXPECT_TRUE(same(requests, want.requests)) << "pose requests";
}

vk::PoseUnitRows rows_of(const HostUnits& h) {
  vk::PoseUnitRows r;
  r.contributors = h.contrib;
  r.requests = h.requests;
  r.local = h.local;
  r.model = h.model;
  r.skin = h.skin;
  r.frozen = h.frozen;
  return r;
}

// Record planes (unit_edits.h): word w of unit u at (w * plane_units + u) * 16 in the buffer, as
// the shaders index them (sm_common.glsl, pose_common.glsl), whatever the number of units in use;
// a move and a host row land in every plane; the host gets its rows back side by side.
TEST_F(VulkanTest, RecordPlanesHoldWordWOfUnitUAtWTimesTheRoomPlusU) {
  constexpr std::uint32_t kRoom = 7, kUnits = 5, kWords = 3;  // a LayerState: 3 words
  constexpr VkDeviceSize kUnitBytes = kWords * vk::kPlaneWordBytes;
  auto buffer = ctx_->create_buffer(kRoom * kUnitBytes,
                                    VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT |
                                        VK_BUFFER_USAGE_TRANSFER_DST_BIT,
                                    vk::MemoryKind::kDevice, "planes");
  ASSERT_TRUE(buffer.ok());
  // Host rows: 32-bit value 1000 * unit + 10 * word + component.
  std::vector<std::uint32_t> rows(kRoom * kWords * 4);
  auto value = [](std::uint32_t u, std::uint32_t w, std::uint32_t c) { return 1000 * u + 10 * w + c; };
  for (std::uint32_t u = 0; u < kRoom; ++u)
    for (std::uint32_t w = 0; w < kWords; ++w)
      for (std::uint32_t c = 0; c < 4; ++c) rows[(u * kWords + w) * 4 + c] = value(u, w, c);
  const vk::UnitArray a{&buffer.value(), kUnitBytes, rows.data(), rows.size() * 4, kRoom};
  ASSERT_TRUE(vk::upload_units(*ctx_, a, kUnits, "planes").ok());

  auto expect_planes = [&](const std::vector<std::uint32_t>& want_rows, std::uint32_t units) {
    std::vector<std::uint32_t> raw(kRoom * kWords * 4);
    ASSERT_TRUE(ctx_->download(buffer.value(), 0, raw.data(), raw.size() * 4, "planes").ok());
    for (std::uint32_t u = 0; u < units; ++u)
      for (std::uint32_t w = 0; w < kWords; ++w)
        for (std::uint32_t c = 0; c < 4; ++c)
          EXPECT_EQ(raw[(w * kRoom + u) * 4 + c], want_rows[(u * kWords + w) * 4 + c])
              << "unit " << u << " word " << w << " component " << c;
    std::vector<std::uint32_t> back(units * kWords * 4);
    ASSERT_TRUE(vk::download_units(*ctx_, a, units, back.data(), "planes").ok());
    EXPECT_TRUE(std::equal(back.begin(), back.end(), want_rows.begin())) << "rows back from the planes";
  };
  expect_planes(rows, kUnits);

  // Unit 4 moved over unit 1, then units 5 and 6 created from the host (consecutive: one region
  // per plane), as World::destroy_unit and create_unit would.
  std::vector<std::uint32_t> want = rows;
  std::copy_n(rows.begin() + 4 * kWords * 4, kWords * 4, want.begin() + 1 * kWords * 4);
  const vk::UnitMove moves[] = {{4, 1}};
  const std::uint32_t created[] = {5, 6};
  vk::UnitEdits e;
  e.moves = moves;
  e.host_slots = created;
  e.unit_count = kRoom;
  auto slot = vk::CommandSlot::create(*ctx_, 0, "planes");
  ASSERT_TRUE(slot.ok());
  vk::Buffer staging;
  ASSERT_TRUE(vk::apply_unit_edits(*ctx_, slot.value(), staging, std::span<const vk::UnitArray>(&a, 1), e, "planes").ok());
  expect_planes(want, kRoom);

  // A unit that is not whole words cannot lie in planes: refused, nothing copied.
  const vk::UnitArray odd{&buffer.value(), 20, rows.data(), rows.size() * 4, kRoom};
  EXPECT_FALSE(vk::upload_units(*ctx_, odd, 1, "planes").ok());
  expect_planes(want, kRoom);
}

// The state machines write the evaluator's contributors and requests in planes of their own
// capacity: an evaluator sized for another capacity would put every unit's words where the pose
// shaders do not read them, so GpuStateMachine::create refuses it and names the mismatch.
TEST_F(VulkanTest, StateMachinesRefuseAPoseEvaluatorOfAnotherCapacity) {
  auto rig = test::load_baked(test::source_path("assets/fox/rig-layers.json"));
  ASSERT_TRUE(rig);
  auto pose = vk::GpuPoseEvaluator::create(*ctx_, rig, 10, vk::PosePasses::kAuto, vk::PoseStorage::kPoses, 16);
  ASSERT_TRUE(pose.ok()) << pose.status().message;
  auto wider = vk::GpuStateMachine::create(*ctx_, nullptr, rig, 10, pose.value()->contributor_buffer(),
                                           pose.value()->request_buffer(), 0, 20);
  ASSERT_FALSE(wider.ok());
  EXPECT_NE(wider.status().message.find("not sized for 20 units"), std::string::npos) << wider.status().message;
  auto same = vk::GpuStateMachine::create(*ctx_, nullptr, rig, 10, pose.value()->contributor_buffer(),
                                          pose.value()->request_buffer(), 0, 16);
  EXPECT_TRUE(same.ok()) << same.status().message;
}

TEST_F(VulkanTest, UnitEditsFollowTheWorldsSwapRemovesOnEveryPerUnitBuffer) {
  // The layered Fox: two layers, frozen poses (interruptions), contributors on both layers.
  auto rig = test::load_baked(test::source_path("assets/fox/rig-layers.json"));
  ASSERT_TRUE(rig);
  ASSERT_TRUE(rig->needs_frozen_pose);
  std::mt19937 rng(5);
  HostUnits h;
  h.joints = rig->joint_count();
  h.layers = rig->layers.size();
  h.params = rig->parameters.size();
  h.contributors = rig->contributors_per_unit;
  for (int i = 0; i < 10; ++i) h.push(rng);

  auto pose = vk::GpuPoseEvaluator::create(*ctx_, rig, 10, vk::PosePasses::kAuto, vk::PoseStorage::kPoses, 16);
  ASSERT_TRUE(pose.ok()) << pose.status().message;
  EXPECT_EQ(pose.value()->capacity(), 16u);
  auto sm = vk::GpuStateMachine::create(*ctx_, nullptr, rig, 10, pose.value()->contributor_buffer(),
                                        pose.value()->request_buffer(), 0, 16);
  ASSERT_TRUE(sm.ok()) << sm.status().message;
  // Contributors and requests reach the GPU through a run (which also writes local poses), then
  // the persistent state.
  ASSERT_TRUE(pose.value()->evaluate(h.contrib, h.requests, {}).ok());
  ASSERT_TRUE(pose.value()->upload_state(h.local, h.frozen).ok());
  ASSERT_TRUE(sm.value()->upload_state(h.params_bits, h.states).ok());
  expect_gpu_holds(*pose.value(), *sm.value(), h);

  // The edits as VulkanBackend records them: moves of units whose state is on the GPU, in
  // order; slots whose state is the host's (created since) uploaded last.
  std::vector<vk::UnitMove> moves;
  std::vector<unsigned char> from_host(10, 0);
  auto destroy = [&](std::uint32_t slot) {
    const std::uint32_t last = h.count - 1;
    if (slot != last) {
      if (!from_host[last]) moves.push_back({last, slot});
      from_host[slot] = from_host[last];
    }
    from_host.pop_back();
    h.swap_remove(slot);
  };
  auto create = [&] {
    h.push(rng);
    from_host.push_back(1);
  };
  destroy(5);  // 9 -> 5
  destroy(8);  // the last: nothing moves
  destroy(7);
  destroy(6);
  destroy(0);  // 5 (unit 9) -> 0: moved twice
  create();    // slot 5
  create();    // slot 6
  destroy(2);  // 6 (new) -> 2: a host row moved, nothing on the GPU
  destroy(1);  // 5 (new) -> 1
  create();
  create();
  create();  // slots 5..7
  destroy(3);  // 6 (new) -> 3
  ASSERT_FALSE(moves.empty());
  std::vector<std::uint32_t> host_slots;
  for (std::uint32_t u = 0; u < h.count; ++u)
    if (from_host[u]) host_slots.push_back(u);
  // [unit 9, new, new, new, unit 4, new, new]
  ASSERT_EQ(host_slots, (std::vector<std::uint32_t>{1, 2, 3, 5, 6}));
  vk::UnitEdits e;
  e.moves = moves;
  e.host_slots = host_slots;
  e.unit_count = h.count;
  vk::VkStatus st = pose.value()->edit_units(e, rows_of(h));
  ASSERT_TRUE(st.ok()) << st.message;
  ASSERT_TRUE(sm.value()->edit_units(e, h.params_bits, h.states).ok());
  expect_gpu_holds(*pose.value(), *sm.value(), h);

  // Growing past the room: a larger evaluator and state machine take every unit's state on the
  // device, then more units are created into them.
  auto pose2 = vk::GpuPoseEvaluator::create(*ctx_, rig, 0, vk::PosePasses::kAuto, vk::PoseStorage::kPoses, 40);
  ASSERT_TRUE(pose2.ok()) << pose2.status().message;
  auto sm2 = vk::GpuStateMachine::create(*ctx_, nullptr, rig, 0, pose2.value()->contributor_buffer(),
                                         pose2.value()->request_buffer(), 0, 40);
  ASSERT_TRUE(sm2.ok()) << sm2.status().message;
  ASSERT_TRUE(pose2.value()->copy_units_from(*pose.value()).ok());
  ASSERT_TRUE(sm2.value()->copy_units_from(*sm.value()).ok());
  expect_gpu_holds(*pose2.value(), *sm2.value(), h);
  from_host.assign(h.count, 0);
  moves.clear();
  for (int i = 0; i < 25; ++i) create();
  destroy(0);
  host_slots.clear();
  for (std::uint32_t u = 0; u < h.count; ++u)
    if (from_host[u]) host_slots.push_back(u);
  e.moves = moves;
  e.host_slots = host_slots;
  e.unit_count = h.count;
  ASSERT_EQ(h.count, 31u);
  st = pose2.value()->edit_units(e, rows_of(h));
  ASSERT_TRUE(st.ok()) << st.message;
  ASSERT_TRUE(sm2.value()->edit_units(e, h.params_bits, h.states).ok());
  expect_gpu_holds(*pose2.value(), *sm2.value(), h);

  // Beyond the room, or a slot beyond the host's arrays: refused, nothing changed.
  e.unit_count = 41;
  EXPECT_FALSE(pose2.value()->edit_units(e, rows_of(h)).ok());
  EXPECT_FALSE(sm2.value()->edit_units(e, h.params_bits, h.states).ok());
  const std::uint32_t beyond[] = {31};
  e.unit_count = 32;
  e.moves = {};
  e.host_slots = beyond;
  EXPECT_FALSE(pose2.value()->edit_units(e, rows_of(h)).ok());
  EXPECT_FALSE(sm2.value()->edit_units(e, h.params_bits, h.states).ok());
  expect_gpu_holds(*pose2.value(), *sm2.value(), h);
}

}  // namespace
}  // namespace posecast
