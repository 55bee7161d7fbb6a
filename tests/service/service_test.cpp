// End-to-end tests of posecastd on loopback: the server runs in-process on an ephemeral port;
// the tests talk to it only through the wire contract (plus a tick-thread hook that records the
// World's reference poses to compare against).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <future>

#include "core/runtime/world.h"
#include "posecast/codec/pose_math.h"
#include "service/engine.h"
#include "service/server.h"
#include "stream_client.h"
#include "tick_thread.h"

#include <grpcpp/generic/generic_stub.h>

namespace posecast::test {
namespace {

using service::Engine;
using service::Server;
using service::ServiceOptions;

std::string fox_rig() { return std::string(POSECAST_SOURCE_DIR) + "/assets/fox/rig.json"; }

// A server with the Fox loaded and a recorder of the World's poses after every tick.
class ServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {}
  void start(double tick_hz = 30.0, std::function<void(ServiceOptions&)> tweak = {}) {
    ServiceOptions o;
    o.listen = "127.0.0.1:0";
    o.rigs = fox_rig();
    o.tick_hz = tick_hz;
    o.threads = 1;
    if (tweak) tweak(o);
    std::string error;
    server = Server::start(o, error);
    ASSERT_TRUE(server) << error;
    channel = make_channel(server->address());
    control = v1::Control::NewStub(channel);
  }
  void TearDown() override {
    clients.clear();
    if (server) server->shutdown();
  }

  // Runs fn on the tick thread and waits for it.
  template <class Fn>
  auto on_tick_thread(Fn fn) {
    return test::on_tick_thread(server->engine(), fn);
  }

  // Records model / local-derived / skinning poses of `units` after every tick.
  struct Reference {
    std::vector<baked::Mat3x4> model, skin;
    std::uint32_t speed_bits = 0;
  };
  void record(std::vector<UnitId> units) {
    on_tick_thread([this, units](Engine& e) {
      e.set_after_tick([this, units](Engine& en) {
        std::lock_guard lock(ref_mutex);
        for (UnitId u : units) {
          Reference& r = reference[en.tick()][u];
          const auto m = en.world().model_pose(u);
          const auto s = en.world().skinning_matrices(u);
          r.model.assign(m.begin(), m.end());
          r.skin.assign(s.begin(), s.end());
          r.speed_bits = en.world().parameter_bits(u, 0).value_or(0);
        }
      });
    });
  }

  std::vector<std::uint32_t> create(int n, float speed, float spacing_x = 0.0f) {
    v1::CreateUnitsRequest req;
    for (int i = 0; i < n; ++i) {
      v1::UnitSpec* s = req.add_units();
      s->mutable_rig()->set_name("fox");
      s->mutable_root()->mutable_translation()->set_x(spacing_x * static_cast<float>(i));
      v1::ParameterAssignment* a = s->add_parameters();
      a->set_name("speed");
      a->set_float_value(speed);
    }
    v1::CreateUnitsResponse resp;
    grpc::ClientContext ctx;
    const grpc::Status st = control->CreateUnits(&ctx, req, &resp);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return {resp.unit_ids().begin(), resp.unit_ids().end()};
  }

  StreamClient& subscribe(v1::PoseFormat format, const std::vector<std::uint32_t>& ids, std::uint64_t seq = 1,
                          bool small_window = false) {
    v1::SubscribeRequest req;
    req.set_sequence(seq);
    req.set_format(format);
    for (auto u : ids) req.mutable_interest()->add_unit_ids(u);
    if (ids.empty()) req.mutable_interest()->set_all_units(true);
    clients.push_back(std::make_unique<StreamClient>(small_window ? make_channel(server->address(), true) : channel));
    clients.back()->start(req);
    return *clients.back();
  }

  // QueryPose of `ids` at `tick` (0: the last completed).
  grpc::Status query_pose(const std::vector<std::uint32_t>& ids, std::uint64_t tick, bool skinning,
                          v1::QueryPoseResponse& resp) {
    v1::QueryPoseRequest q;
    q.set_tick(tick);
    q.set_skinning(skinning);
    for (auto u : ids) q.add_unit_ids(u);
    grpc::ClientContext ctx;
    return control->QueryPose(&ctx, q, &resp);
  }

  // The tick of the frame `back` frames before the newest one `c` received.
  static std::uint64_t recent_tick(StreamClient& c, int back) {
    std::lock_guard lock(c.mutex_);
    return std::next(c.frames.rbegin(), back)->first;
  }

  // Every unit's skinning matrices in `resp` are, bit for bit, those `matrix` received at resp.tick().
  static void expect_skinning_as_streamed(const v1::QueryPoseResponse& resp, StreamClient& matrix) {
    std::lock_guard lock(matrix.mutex_);
    for (const v1::UnitPose& p : resp.units()) {
      const auto& streamed = matrix.frames.at(resp.tick()).units.at(p.unit_id()).pose.skinning;
      ASSERT_EQ(static_cast<std::size_t>(p.skinning_size()), streamed.size() * 12);
      EXPECT_EQ(std::memcmp(p.skinning().data(), streamed.data(), streamed.size() * sizeof(codec::Mat34)), 0);
    }
  }

  // With the poses of streamed units only: QueryPose of `streamed` and the unstreamed `other` is
  // NOT_FOUND for `other`, naming the option (`option_all`) that keeps every unit's.
  void expect_query_pose_refuses_unstreamed(UnitId streamed, UnitId other, const std::string& option_all) {
    v1::QueryPoseResponse resp;
    const grpc::Status st = query_pose({streamed, other}, 0, false, resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_NE(st.error_message().find("unit_ids[1]: unit " + std::to_string(other) + " was not streamed"),
              std::string::npos)
        << st.error_message();
    EXPECT_NE(st.error_message().find(option_all), std::string::npos) << st.error_message();
  }

  // GetDebugView of `unit` shows its layer 0 in a state, some time into it (the state machines ran).
  void expect_debug_view_ran(UnitId unit) {
    v1::GetDebugViewRequest dq;
    dq.add_unit_ids(unit);
    v1::GetDebugViewResponse dv;
    grpc::ClientContext ctx;
    ASSERT_TRUE(control->GetDebugView(&ctx, dq, &dv).ok());
    ASSERT_EQ(dv.units_size(), 1);
    ASSERT_GT(dv.units(0).layers_size(), 0);
    EXPECT_FALSE(dv.units(0).layers(0).current_state().empty());
    EXPECT_GT(dv.units(0).layers(0).normalized_time(), 0.0f) << "the unit's layer state did not advance";
  }

  v1::GetStatsResponse stats() {
    v1::GetStatsResponse r;
    grpc::ClientContext ctx;
    EXPECT_TRUE(control->GetStats(&ctx, v1::GetStatsRequest{}, &r).ok());
    return r;
  }

  std::unique_ptr<Server> server;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Control::Stub> control;
  std::vector<std::unique_ptr<StreamClient>> clients;
  std::mutex ref_mutex;
  std::map<std::uint64_t, std::map<UnitId, Reference>> reference;
};

codec::Mat34 as_mat(const baked::Mat3x4& m) {
  codec::Mat34 r;
  std::memcpy(r.m, m.m, sizeof r.m);
  return r;
}

// Fox: rig units are centimetres.
constexpr float kFoxMetresPerUnit = 0.01f;

TEST_F(ServiceTest, DecodedPosesInAllFormatsMatchTheWorld) {
  start();
  const auto units = create(3, 0.0f, 200.0f);
  {
    v1::SetParametersRequest req;
    for (int i = 0; i < 3; ++i) {
      v1::UnitParameters* u = req.add_units();
      u->set_unit_id(units[static_cast<std::size_t>(i)]);
      u->add_values()->set_name("speed");
      u->mutable_values(0)->set_float_value(0.5f * static_cast<float>(i));
    }
    v1::SetParametersResponse resp;
    grpc::ClientContext ctx;
    ASSERT_TRUE(control->SetParameters(&ctx, req, &resp).ok());
  }
  record(units);
  StreamClient& model = subscribe(v1::POSE_FORMAT_MODEL, units);
  StreamClient& local = subscribe(v1::POSE_FORMAT_LOCAL, units);
  StreamClient& matrix = subscribe(v1::POSE_FORMAT_MATRIX, units);
  for (StreamClient* c : {&model, &local, &matrix}) ASSERT_TRUE(c->wait_for([c] { return c->frames.size() >= 45; }, 20.0));
  v1::GetRigRequest greq;
  greq.mutable_rig()->set_name("fox");
  v1::GetRigResponse rig;
  grpc::ClientContext gctx;
  ASSERT_TRUE(control->GetRig(&gctx, greq, &rig).ok());
  ASSERT_FLOAT_EQ(rig.rig().summary().metres_per_unit(), kFoxMetresPerUnit);
  const std::size_t joints = static_cast<std::size_t>(rig.rig().joints_size());
  std::lock_guard rl(ref_mutex);
  for (StreamClient* c : {&model, &local, &matrix}) {
    std::lock_guard lock(c->mutex_);
    EXPECT_TRUE(c->errors.empty()) << c->errors.front();
    double max_mm = 0;
    std::size_t compared = 0;
    for (const auto& [tick, f] : c->frames) {
      auto ref = reference.find(tick);
      if (ref == reference.end()) continue;
      EXPECT_EQ(f.units.size(), units.size()) << "tick " << tick;
      for (const auto& [u, ru] : f.units) {
        const Reference& r = ref->second.at(u);
        ASSERT_EQ(r.model.size(), joints);
        if (c == &matrix) {
          ASSERT_EQ(ru.pose.skinning.size(), joints);
          for (std::size_t j = 0; j < joints; ++j)
            EXPECT_EQ(std::memcmp(ru.pose.skinning[j].m, r.skin[j].m, sizeof(float) * 12), 0) << "tick " << tick << " joint " << j;
        } else {
          ASSERT_EQ(ru.pose.model.size(), joints);
          for (std::size_t j = 0; j < joints; ++j) {
            const float d = rig.rig().joints(static_cast<int>(j)).parent() < 0 ? 1.0f : 0.03f;
            max_mm = std::max(max_mm, codec::vertex_error_mm(as_mat(r.model[j]), codec::to_mat34(ru.pose.model[j]),
                                                             d / kFoxMetresPerUnit, kFoxMetresPerUnit));
          }
        }
        ++compared;
      }
    }
    EXPECT_GE(compared, 30 * units.size());
    EXPECT_LE(max_mm, 1.0) << "max virtual-vertex error (mm)";
  }
}

TEST_F(ServiceTest, ParameterChangeShowsInTheFrameOfTheResponseTick) {
  start();
  // Two identical units: identical poses until one of them changes speed.
  const auto units = create(2, 0.0f);
  StreamClient& c = subscribe(v1::POSE_FORMAT_MATRIX, units);
  ASSERT_TRUE(c.wait_for([&] { return c.frames.size() >= 5; }));
  v1::SetParametersRequest req;
  v1::UnitParameters* u = req.add_units();
  u->set_unit_id(units[0]);
  u->add_values()->set_name("speed");
  u->mutable_values(0)->set_float_value(1.0f);
  v1::SetParametersResponse resp;
  grpc::ClientContext ctx;
  ASSERT_TRUE(control->SetParameters(&ctx, req, &resp).ok());
  const std::uint64_t t = resp.tick();
  ASSERT_TRUE(c.wait_for([&] { return c.frames.count(t) > 0; }));
  std::lock_guard lock(c.mutex_);
  ASSERT_TRUE(c.frames.count(t - 1)) << "every tick is streamed";
  const auto same = [&](std::uint64_t tick) {
    const auto& f = c.frames.at(tick);
    const auto& a = f.units.at(units[0]).pose.skinning;
    const auto& b = f.units.at(units[1]).pose.skinning;
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(codec::Mat34)) == 0;
  };
  EXPECT_TRUE(same(t - 1)) << "the change must not show before its tick";
  EXPECT_FALSE(same(t)) << "the change must show in the frame stamped with the response's tick";
}

TEST_F(ServiceTest, InterestFollowsSpheresBoxesAndUpdates) {
  start();
  // Unit a at x=0, b at x=1000 (10 m).
  const auto units = create(2, 0.0f, 1000.0f);
  v1::SubscribeRequest req;
  req.set_sequence(1);
  req.set_format(v1::POSE_FORMAT_MODEL);
  v1::Sphere* s = req.mutable_interest()->add_spheres();
  s->set_radius(100.0f);  // around the origin: only a
  clients.push_back(std::make_unique<StreamClient>(channel));
  StreamClient& c = *clients.back();
  c.start(req);
  ASSERT_TRUE(c.wait_for([&] { return c.frames.size() >= 3; }));
  {
    std::lock_guard lock(c.mutex_);
    const auto& f = c.frames.rbegin()->second;
    ASSERT_EQ(f.units.size(), 1u);
    EXPECT_EQ(f.units.begin()->first, units[0]);
  }
  // Move b into the sphere: it joins at the response's tick.
  v1::SetRootTransformsRequest rr;
  v1::UnitRootTransform* r = rr.add_roots();
  r->set_unit_id(units[1]);
  r->mutable_root()->mutable_translation()->set_x(50.0f);
  v1::SetRootTransformsResponse rresp;
  grpc::ClientContext rctx;
  ASSERT_TRUE(control->SetRootTransforms(&rctx, rr, &rresp).ok());
  const std::uint64_t moved = rresp.tick();
  ASSERT_TRUE(c.wait_for([&] { return c.frames.count(moved) > 0; }));
  {
    std::lock_guard lock(c.mutex_);
    EXPECT_EQ(c.frames.at(moved - 1).units.size(), 1u);
    const auto& f = c.frames.at(moved);
    ASSERT_EQ(f.units.size(), 2u);
    const auto& root = f.units.at(units[1]).root;
    ASSERT_EQ(root.size(), 12u);
    EXPECT_FLOAT_EQ(root[3], 50.0f);
    EXPECT_TRUE(f.units.at(units[1]).key);
  }
  // A new interest on the same stream: a box around x=1000 holds nothing now; explicit a only.
  v1::SubscribeRequest upd;
  upd.set_sequence(2);
  upd.set_format(v1::POSE_FORMAT_MODEL);
  upd.mutable_interest()->add_unit_ids(units[0]);
  v1::Box* b = upd.mutable_interest()->add_boxes();
  b->mutable_min()->set_x(900.0f);
  b->mutable_min()->set_y(-10.0f);
  b->mutable_min()->set_z(-10.0f);
  b->mutable_max()->set_x(1100.0f);
  b->mutable_max()->set_y(10.0f);
  b->mutable_max()->set_z(10.0f);
  ASSERT_TRUE(c.send(upd));
  ASSERT_TRUE(c.wait_for([&] { return c.acks.size() >= 2; }));
  std::uint64_t applied = 0;
  {
    std::lock_guard lock(c.mutex_);
    EXPECT_EQ(c.acks[1].code(), 0) << c.acks[1].message();
    applied = c.acks[1].tick();
  }
  ASSERT_TRUE(c.wait_for([&] { return c.frames.count(applied + 2) > 0; }));
  std::lock_guard lock(c.mutex_);
  for (const auto& [tick, f] : c.frames) {
    if (tick < applied) {
      EXPECT_EQ(f.sequence, 1u);
      continue;
    }
    EXPECT_EQ(f.sequence, 2u) << "tick " << tick;
    ASSERT_EQ(f.units.size(), 1u) << "tick " << tick;
    EXPECT_EQ(f.units.begin()->first, units[0]);
  }
  EXPECT_TRUE(c.errors.empty());
}

TEST_F(ServiceTest, QueryPoseEqualsTheFrameStreamedAtThatTick) {
  start();
  const auto units = create(2, 0.7f);
  StreamClient& matrix = subscribe(v1::POSE_FORMAT_MATRIX, units);
  StreamClient& model = subscribe(v1::POSE_FORMAT_MODEL, units);
  ASSERT_TRUE(matrix.wait_for([&] { return matrix.frames.size() >= 40; }));  // more than a second of history
  ASSERT_TRUE(model.wait_for([&] { return model.frames.size() >= 10; }));
  const std::uint64_t t = recent_tick(matrix, 3);
  v1::QueryPoseResponse resp;
  ASSERT_TRUE(query_pose(units, t, true, resp).ok());
  ASSERT_EQ(resp.tick(), t);
  ASSERT_EQ(resp.units_size(), 2);
  expect_skinning_as_streamed(resp, matrix);
  std::lock_guard l2(model.mutex_);
  for (const v1::UnitPose& p : resp.units()) {
    ASSERT_TRUE(model.frames.count(t));
    const auto& m = model.frames.at(t).units.at(p.unit_id()).pose.model;
    for (std::size_t j = 0; j < m.size(); ++j) {
      codec::Mat34 ref;
      std::memcpy(ref.m, p.model().data() + 12 * j, sizeof ref.m);
      EXPECT_LE(codec::vertex_error_mm(ref, codec::to_mat34(m[j]), 0.03f / kFoxMetresPerUnit, kFoxMetresPerUnit), 1.0);
    }
    EXPECT_EQ(p.root_size(), 12);
  }
  // At least a second of history; a future tick is out of range.
  EXPECT_GE(resp.newest_tick() - resp.oldest_tick() + 1, 31u);
  EXPECT_EQ(query_pose(units, resp.newest_tick() + 1000, true, resp).error_code(), grpc::StatusCode::OUT_OF_RANGE);
}

#if defined(POSECAST_WITH_VULKAN)
// --backend vulkan: the world ticks on the Vulkan backend (lavapipe in CI) and the stream,
// QueryPose and the World agree exactly, as on the CPU backend.
TEST_F(ServiceTest, VulkanBackendStreamsWhatQueryPoseReturns) {
  start(30.0, [](ServiceOptions& o) { o.backend = "vulkan"; });
  EXPECT_EQ(on_tick_thread([](Engine& e) { return std::string(e.world().backend_name()); }), "vulkan");
  const auto units = create(2, 0.7f);
  StreamClient& matrix = subscribe(v1::POSE_FORMAT_MATRIX, units);
  ASSERT_TRUE(matrix.wait_for([&] { return matrix.frames.size() >= 8; }));
  v1::QueryPoseResponse resp;
  ASSERT_TRUE(query_pose(units, recent_tick(matrix, 2), true, resp).ok());
  ASSERT_EQ(resp.units_size(), 2);
  expect_skinning_as_streamed(resp, matrix);
}
#endif

// --gpu-readback streamed (the default with --backend vulkan): the GPU reads back only the units
// some subscription holds. QueryPose has exactly the streamed units and names the option for the
// others; GetDebugView still answers for any unit (the engine syncs on demand); with
// --gpu-readback all QueryPose has every unit.
TEST_F(ServiceTest, VulkanStreamedReadbackKeepsOnlyStreamedUnitsPoses) {
  start(30.0, [](ServiceOptions& o) { o.backend = "vulkan"; });
  const auto units = create(3, 0.7f);
  StreamClient& model = subscribe(v1::POSE_FORMAT_MODEL, {units[0]});
  ASSERT_TRUE(model.wait_for([&] { return model.frames.size() >= 5; }));
  v1::QueryPoseResponse resp;
  ASSERT_TRUE(query_pose({units[0]}, 0, false, resp).ok());
  ASSERT_EQ(resp.units_size(), 1);
  EXPECT_GT(resp.units(0).model_size(), 0);
  expect_query_pose_refuses_unstreamed(units[0], units[2], "--gpu-readback all");
  expect_debug_view_ran(units[2]);  // the GPU's layer state brought back
}

TEST_F(ServiceTest, VulkanReadbackAllKeepsEveryUnitsPoses) {
  start(30.0, [](ServiceOptions& o) {
    o.backend = "vulkan";
    o.gpu_readback = "all";
  });
  const auto units = create(3, 0.7f);
  StreamClient& model = subscribe(v1::POSE_FORMAT_MODEL, {units[0]});
  ASSERT_TRUE(model.wait_for([&] { return model.frames.size() >= 5; }));
  v1::QueryPoseResponse resp;
  ASSERT_TRUE(query_pose(units, 0, false, resp).ok());
  EXPECT_EQ(resp.units_size(), 3);
}

// --backend cpu --cpu-poses streamed: where a rig's poses are memoryless (the Fox), each tick
// evaluates only the poses of the units some subscription holds, as the GPU does. The stream and
// QueryPose agree for those; QueryPose names the option for the others, whose poses in the World
// stay where they were (not evaluated); GetDebugView answers for any unit.
TEST_F(ServiceTest, CpuStreamedPosesEvaluateOnlyStreamedUnits) {
  start(30.0, [](ServiceOptions& o) { o.cpu_poses = "streamed"; });
  EXPECT_EQ(on_tick_thread([](Engine& e) { return std::string(e.world().backend_name()); }), "cpu");
  const auto units = create(3, 0.7f);
  StreamClient& matrix = subscribe(v1::POSE_FORMAT_MATRIX, {units[0]});
  ASSERT_TRUE(matrix.wait_for([&] { return matrix.frames.size() >= 8; }));
  v1::QueryPoseResponse resp;
  ASSERT_TRUE(query_pose({units[0]}, recent_tick(matrix, 2), true, resp).ok());
  ASSERT_EQ(resp.units_size(), 1);
  expect_skinning_as_streamed(resp, matrix);
  expect_query_pose_refuses_unstreamed(units[0], units[2], "--cpu-poses all");
  using Poses = std::pair<std::vector<baked::Mat3x4>, std::vector<baked::Mat3x4>>;
  auto model_of = [&](UnitId streamed, UnitId unread) {
    return on_tick_thread([=](Engine& e) {
      const auto a = e.world().model_pose(streamed), b = e.world().model_pose(unread);
      return Poses{{a.begin(), a.end()}, {b.begin(), b.end()}};
    });
  };
  const Poses before = model_of(units[0], units[2]);
  std::size_t t0 = 0;
  ASSERT_TRUE(matrix.wait_for([&] { return (t0 = matrix.frames.size()) > 0; }));
  ASSERT_TRUE(matrix.wait_for([&] { return matrix.frames.size() >= t0 + 4; }));
  const Poses after = model_of(units[0], units[2]);
  auto same = [](const std::vector<baked::Mat3x4>& x, const std::vector<baked::Mat3x4>& y) {
    return x.size() == y.size() && std::memcmp(x.data(), y.data(), x.size() * sizeof(x[0])) == 0;
  };
  EXPECT_FALSE(same(before.first, after.first)) << "the streamed unit did not move";
  EXPECT_TRUE(same(before.second, after.second)) << "the unstreamed unit's pose was evaluated";
  expect_debug_view_ran(units[2]);
}

TEST_F(ServiceTest, StuckSubscriberIsBoundedAndDoesNotDelayOthersOrTheTick) {
  start();
  const auto units = create(200, 0.5f, 10.0f);
  // Same settings: the two streams start out sharing frames.
  StreamClient& healthy = subscribe(v1::POSE_FORMAT_MODEL, {}, 1, false);
  StreamClient& stuck = subscribe(v1::POSE_FORMAT_MODEL, {}, 1, true);
  ASSERT_TRUE(stuck.wait_for([&] { return stuck.frames.size() >= 40; }, 20.0));
  ASSERT_TRUE(healthy.wait_for([&] { return healthy.frames.size() >= 40; }, 20.0));
  const std::uint64_t tick_before = stats().tick();
  stuck.pause(true);
  std::uint64_t max_pending = 0, max_frame = 0;
  for (int i = 0; i < 25; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const v1::GetStatsResponse now = stats();
    for (const auto& s : now.subscribers()) max_pending = std::max(max_pending, s.pending_bytes());
  }
  const v1::GetStatsResponse st = stats();
  {
    std::lock_guard lock(healthy.mutex_);
    for (const auto& [tick, f] : healthy.frames) max_frame = std::max<std::uint64_t>(max_frame, f.wire_bytes);
  }
  // The tick kept running while the client was stuck (a blocked tick would not advance).
  const double expected = 5.0 * 30.0;
  EXPECT_GE(static_cast<double>(st.tick() - tick_before), 0.5 * expected);
  std::uint64_t replaced = 0;
  for (const auto& s : st.subscribers()) replaced = std::max(replaced, s.frames_replaced());
  EXPECT_GT(replaced, 30u) << "latest wins: the stuck stream's frames are replaced, not queued";
  EXPECT_LE(max_pending, 2 * max_frame + 64 * 1024) << "at most the write in flight plus one pending frame";
  stuck.pause(false);
  const std::uint64_t resume_tick = st.tick();
  ASSERT_TRUE(stuck.wait_for([&] { return !stuck.frames.empty() && stuck.frames.rbegin()->first > resume_tick + 15; }, 20.0));
  {
    // The healthy stream got every frame, in order, without gaps.
    std::lock_guard lock(healthy.mutex_);
    std::uint64_t prev = 0;
    for (const auto& [tick, f] : healthy.frames) {
      if (prev != 0) {
        EXPECT_EQ(tick, prev + 1);
        EXPECT_EQ(f.previous_tick, prev);
      }
      prev = tick;
    }
    EXPECT_TRUE(healthy.errors.empty());
    EXPECT_EQ(healthy.frames.rbegin()->second.units.size(), units.size());
  }
  // After resuming, the stuck stream decodes cleanly: deltas were based on what it really got.
  std::lock_guard lock(stuck.mutex_);
  EXPECT_TRUE(stuck.errors.empty()) << stuck.errors.front();
  bool gap = false;
  for (const auto& [tick, f] : stuck.frames) gap = gap || (f.previous_tick != 0 && f.previous_tick + 1 != tick);
  EXPECT_TRUE(gap) << "the stuck stream skipped frames";
}

// ---- bad input: every rejected request changes nothing ------------------------------------------

TEST_F(ServiceTest, BadInputIsRejectedWholeAndNamesTheCulprit) {
  start(30.0, [](ServiceOptions& o) { o.max_units_per_request = 8; });
  const auto units = create(2, 0.25f);
  const auto unit_count = [&] {
    v1::ListRigsResponse r;
    grpc::ClientContext ctx;
    EXPECT_TRUE(control->ListRigs(&ctx, v1::ListRigsRequest{}, &r).ok());
    return r.rigs(0).unit_count();
  };
  const auto speed_bits = [&](std::uint32_t u) {
    return on_tick_thread([u](Engine& e) { return e.world().parameter_bits(u, 0).value_or(0xdead); });
  };
  const std::uint32_t speed0 = speed_bits(units[0]);
  const auto expect = [](const grpc::Status& s, grpc::StatusCode code, const std::string& needle) {
    EXPECT_EQ(s.error_code(), code) << s.error_message();
    EXPECT_NE(s.error_message().find(needle), std::string::npos) << s.error_message();
  };

  // CreateUnits: one bad spec among good ones creates nothing.
  {
    v1::CreateUnitsRequest req;
    req.add_units()->mutable_rig()->set_name("fox");
    v1::UnitSpec* bad = req.add_units();
    bad->mutable_rig()->set_name("fox");
    bad->add_parameters()->set_name("sped");
    bad->mutable_parameters(0)->set_float_value(1.0f);
    v1::CreateUnitsResponse resp;
    grpc::ClientContext ctx;
    expect(control->CreateUnits(&ctx, req, &resp), grpc::StatusCode::NOT_FOUND, "units[1].parameters[0]");
  }
  {
    v1::CreateUnitsRequest req;
    req.add_units()->mutable_rig()->set_name("wolf");
    v1::CreateUnitsResponse resp;
    grpc::ClientContext ctx;
    expect(control->CreateUnits(&ctx, req, &resp), grpc::StatusCode::NOT_FOUND, "wolf");
  }
  {
    v1::CreateUnitsRequest req;
    v1::UnitSpec* s = req.add_units();
    s->mutable_rig()->set_name("fox");
    s->mutable_root()->mutable_translation()->set_y(std::nanf(""));
    v1::CreateUnitsResponse resp;
    grpc::ClientContext ctx;
    expect(control->CreateUnits(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT, "units[0].root.translation");
  }
  {
    v1::CreateUnitsRequest req;
    for (int i = 0; i < 9; ++i) req.add_units()->mutable_rig()->set_id(0);
    v1::CreateUnitsResponse resp;
    grpc::ClientContext ctx;
    expect(control->CreateUnits(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT, "limit");
  }
  EXPECT_EQ(unit_count(), 2u);

  // SetParameters: a good write followed by a bad one applies neither.
  const auto set_params = [&](const std::function<void(v1::ParameterAssignment*)>& bad, grpc::StatusCode code, const std::string& needle) {
    v1::SetParametersRequest req;
    v1::UnitParameters* good = req.add_units();
    good->set_unit_id(units[0]);
    good->add_values()->set_name("speed");
    good->mutable_values(0)->set_float_value(0.9f);
    v1::UnitParameters* u = req.add_units();
    u->set_unit_id(units[1]);
    bad(u->add_values());
    v1::SetParametersResponse resp;
    grpc::ClientContext ctx;
    expect(control->SetParameters(&ctx, req, &resp), code, needle);
  };
  set_params([](v1::ParameterAssignment* a) { a->set_name("sped"); a->set_float_value(1); }, grpc::StatusCode::NOT_FOUND, "\"sped\"");
  set_params([](v1::ParameterAssignment* a) { a->set_index(7); a->set_float_value(1); }, grpc::StatusCode::NOT_FOUND, "index 7");
  set_params([](v1::ParameterAssignment* a) { a->set_name("speed"); a->set_float_value(std::nanf("")); }, grpc::StatusCode::INVALID_ARGUMENT, "not finite");
  set_params([](v1::ParameterAssignment* a) { a->set_name("speed"); a->set_float_value(INFINITY); }, grpc::StatusCode::INVALID_ARGUMENT, "not finite");
  set_params([](v1::ParameterAssignment* a) { a->set_name("speed"); a->set_bool_value(true); }, grpc::StatusCode::INVALID_ARGUMENT, "speed");
  set_params([](v1::ParameterAssignment* a) { a->set_name("survey"); a->set_trigger(v1::TRIGGER_ACTION_UNSPECIFIED); }, grpc::StatusCode::INVALID_ARGUMENT, "trigger");
  set_params([](v1::ParameterAssignment* a) { a->set_name("survey"); a->set_float_value(1); }, grpc::StatusCode::INVALID_ARGUMENT, "survey");
  {
    v1::SetParametersRequest req;
    req.add_units()->set_unit_id(units[0]);
    req.mutable_units(0)->add_values()->set_name("speed");
    req.mutable_units(0)->mutable_values(0)->set_float_value(0.9f);
    req.add_units()->set_unit_id(4242);
    v1::SetParametersResponse resp;
    grpc::ClientContext ctx;
    expect(control->SetParameters(&ctx, req, &resp), grpc::StatusCode::NOT_FOUND, "unknown unit 4242");
  }
  {
    v1::SetParametersRequest req;
    req.add_units()->set_unit_id(units[0]);
    v1::LayerWeight* w = req.mutable_units(0)->add_layer_weights();
    w->set_layer(0);
    w->set_weight(1.5f);
    v1::SetParametersResponse resp;
    grpc::ClientContext ctx;
    expect(control->SetParameters(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT, "layer weight");
  }
  // Let a tick pass: nothing was applied.
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(speed_bits(units[0]), speed0);

  // SetRootTransforms: NaN, non-unit rotation, zero scale, unknown unit.
  const auto bad_root = [&](const std::function<void(v1::Transform*)>& f, grpc::StatusCode code, const std::string& needle) {
    v1::SetRootTransformsRequest req;
    v1::UnitRootTransform* good = req.add_roots();
    good->set_unit_id(units[0]);
    good->mutable_root()->mutable_translation()->set_x(77.0f);
    v1::UnitRootTransform* r = req.add_roots();
    r->set_unit_id(units[1]);
    f(r->mutable_root());
    v1::SetRootTransformsResponse resp;
    grpc::ClientContext ctx;
    expect(control->SetRootTransforms(&ctx, req, &resp), code, needle);
  };
  bad_root([](v1::Transform* t) { t->mutable_translation()->set_z(INFINITY); }, grpc::StatusCode::INVALID_ARGUMENT, "roots[1].root.translation");
  bad_root([](v1::Transform* t) { t->mutable_rotation()->set_w(2.0f); }, grpc::StatusCode::INVALID_ARGUMENT, "roots[1].root.rotation");
  bad_root([](v1::Transform* t) { t->mutable_scale()->set_x(1.0f); }, grpc::StatusCode::INVALID_ARGUMENT, "roots[1].root.scale");
  {
    v1::SetRootTransformsRequest req;
    req.add_roots()->set_unit_id(999);
    v1::SetRootTransformsResponse resp;
    grpc::ClientContext ctx;
    expect(control->SetRootTransforms(&ctx, req, &resp), grpc::StatusCode::NOT_FOUND, "unknown unit 999");
  }
  EXPECT_EQ(on_tick_thread([&](Engine& e) { return e.root_of(units[0])->m[3]; }), 0.0f);

  // DestroyUnits: an unknown or repeated id destroys nothing.
  {
    v1::DestroyUnitsRequest req;
    req.add_unit_ids(units[0]);
    req.add_unit_ids(555);
    v1::DestroyUnitsResponse resp;
    grpc::ClientContext ctx;
    expect(control->DestroyUnits(&ctx, req, &resp), grpc::StatusCode::NOT_FOUND, "unit_ids[1]");
    v1::DestroyUnitsRequest twice;
    twice.add_unit_ids(units[0]);
    twice.add_unit_ids(units[0]);
    grpc::ClientContext ctx2;
    expect(control->DestroyUnits(&ctx2, twice, &resp), grpc::StatusCode::INVALID_ARGUMENT, "twice");
  }
  EXPECT_EQ(unit_count(), 2u);

  // Reads.
  {
    v1::GetRigRequest req;
    req.mutable_rig()->set_id(9);
    v1::GetRigResponse resp;
    grpc::ClientContext ctx;
    expect(control->GetRig(&ctx, req, &resp), grpc::StatusCode::NOT_FOUND, "rig");
    v1::GetDebugViewRequest dreq;
    dreq.add_unit_ids(31337);
    v1::GetDebugViewResponse dresp;
    grpc::ClientContext dctx;
    expect(control->GetDebugView(&dctx, dreq, &dresp), grpc::StatusCode::NOT_FOUND, "31337");
    v1::QueryPoseRequest qreq;
    qreq.add_unit_ids(31337);
    v1::QueryPoseResponse qresp;
    grpc::ClientContext qctx;
    expect(control->QueryPose(&qctx, qreq, &qresp), grpc::StatusCode::NOT_FOUND, "31337");
  }
  // LoadRig: missing path, invalid package, duplicate name; nothing added.
  {
    v1::LoadRigRequest req;
    v1::LoadRigResponse resp;
    req.set_path("/nonexistent/rig.json");
    grpc::ClientContext c1;
    expect(control->LoadRig(&c1, req, &resp), grpc::StatusCode::NOT_FOUND, "/nonexistent/rig.json");
    req.set_path(std::string(POSECAST_SOURCE_DIR) + "/tests/data/controllers/bad-rig/rig.json");
    grpc::ClientContext c2;
    expect(control->LoadRig(&c2, req, &resp), grpc::StatusCode::FAILED_PRECONDITION, "unknown parameter \"sped\"");
    req.set_path(fox_rig());
    grpc::ClientContext c3;
    expect(control->LoadRig(&c3, req, &resp), grpc::StatusCode::ALREADY_EXISTS, "fox");
    v1::ListRigsResponse list;
    grpc::ClientContext c4;
    ASSERT_TRUE(control->ListRigs(&c4, v1::ListRigsRequest{}, &list).ok());
    EXPECT_EQ(list.rigs_size(), 1);
  }
  // StreamParameters: a bad batch is acknowledged with its error and applies nothing; the
  // stream goes on and the next good batch applies.
  {
    grpc::ClientContext ctx;
    auto stream = control->StreamParameters(&ctx);
    v1::ParameterBatch bad;
    bad.set_sequence(1);
    bad.add_units()->set_unit_id(units[0]);
    bad.mutable_units(0)->add_values()->set_name("speed");
    bad.mutable_units(0)->mutable_values(0)->set_float_value(0.9f);
    bad.add_roots()->set_unit_id(units[1]);
    bad.mutable_roots(0)->mutable_root()->mutable_rotation()->set_x(NAN);
    ASSERT_TRUE(stream->Write(bad));
    v1::ParameterBatchAck ack;
    ASSERT_TRUE(stream->Read(&ack));
    EXPECT_EQ(ack.sequence(), 1u);
    EXPECT_EQ(ack.code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(ack.message().find("roots[0].root.rotation"), std::string::npos) << ack.message();
    v1::ParameterBatch good;
    good.set_sequence(2);
    good.add_units()->set_unit_id(units[0]);
    good.mutable_units(0)->add_values()->set_index(0);
    good.mutable_units(0)->mutable_values(0)->set_float_value(0.75f);
    ASSERT_TRUE(stream->Write(good));
    ASSERT_TRUE(stream->Read(&ack));
    EXPECT_EQ(ack.sequence(), 2u);
    EXPECT_EQ(ack.code(), 0);
    stream->WritesDone();
    EXPECT_TRUE(stream->Finish().ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    float v = 0;
    const std::uint32_t bits = speed_bits(units[0]);
    std::memcpy(&v, &bits, 4);
    EXPECT_EQ(v, 0.75f);
  }
  // StreamEvents: an unknown unit in the filter ends the stream with NOT_FOUND.
  {
    v1::StreamEventsRequest req;
    req.add_unit_ids(8888);
    grpc::ClientContext ctx;
    auto reader = control->StreamEvents(&ctx, req);
    v1::EventBatch b;
    EXPECT_FALSE(reader->Read(&b));
    expect(reader->Finish(), grpc::StatusCode::NOT_FOUND, "8888");
  }
  // Subscribe: a bad first request ends the stream; a bad update is refused with an ack and
  // the subscription goes on unchanged.
  {
    v1::SubscribeRequest req;
    req.set_sequence(1);
    req.mutable_interest()->set_all_units(true);  // no format
    StreamClient c(channel);
    c.start(req);
    ASSERT_TRUE(c.wait_for([&] { return c.done; }));
    expect(c.final_status, grpc::StatusCode::INVALID_ARGUMENT, "format");
  }
  {
    // A rate so small that tick_hz / rate overflows the frame divisor (1e-45 Hz: a frame every
    // 1e47 ticks) is refused, not wrapped to a divisor of 0.
    v1::SubscribeRequest req;
    req.set_sequence(1);
    req.set_format(v1::POSE_FORMAT_MODEL);
    req.set_rate_hz(1e-45f);
    req.mutable_interest()->set_all_units(true);
    StreamClient c(channel);
    c.start(req);
    ASSERT_TRUE(c.wait_for([&] { return c.done; }));
    expect(c.final_status, grpc::StatusCode::INVALID_ARGUMENT, "rate_hz");
  }
  {
    StreamClient& c = subscribe(v1::POSE_FORMAT_LOCAL, {units[0]});
    ASSERT_TRUE(c.wait_for([&] { return c.frames.size() >= 2; }));
    v1::SubscribeRequest upd;
    upd.set_sequence(2);
    upd.set_format(v1::POSE_FORMAT_LOCAL);
    upd.mutable_interest()->add_unit_ids(units[1]);
    upd.mutable_interest()->add_unit_ids(123456);
    ASSERT_TRUE(c.send(upd));
    ASSERT_TRUE(c.wait_for([&] { return c.acks.size() >= 2; }));
    std::uint64_t after = 0;
    {
      std::lock_guard lock(c.mutex_);
      EXPECT_EQ(c.acks[1].code(), grpc::StatusCode::NOT_FOUND);
      EXPECT_NE(c.acks[1].message().find("interest.unit_ids[1]"), std::string::npos) << c.acks[1].message();
      after = c.frames.rbegin()->first + 3;
    }
    ASSERT_TRUE(c.wait_for([&] { return c.frames.count(after) > 0; }));
    std::lock_guard lock(c.mutex_);
    EXPECT_EQ(c.frames.at(after).units.size(), 1u);
    EXPECT_EQ(c.frames.at(after).units.count(units[0]), 1u);
    EXPECT_EQ(c.frames.at(after).sequence, 1u);
  }
  // A message over the size limit is refused by gRPC itself.
  {
    v1::SetParametersRequest req;
    req.add_units()->set_unit_id(units[0]);
    for (int i = 0; i < 300000; ++i) req.mutable_units(0)->add_values()->set_name("speed-speed-speed");
    v1::SetParametersResponse resp;
    grpc::ClientContext ctx;
    EXPECT_EQ(control->SetParameters(&ctx, req, &resp).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  EXPECT_EQ(unit_count(), 2u);
}

TEST_F(ServiceTest, SubscriberLimitAndSharedFrames) {
  start(30.0, [](ServiceOptions& o) { o.max_subscribers = 3; });
  create(4, 0.3f);
  StreamClient& a = subscribe(v1::POSE_FORMAT_LOCAL, {});
  StreamClient& b = subscribe(v1::POSE_FORMAT_LOCAL, {});
  StreamClient& c = subscribe(v1::POSE_FORMAT_MODEL, {});
  ASSERT_TRUE(a.wait_for([&] { return a.frames.size() >= 5; }));
  StreamClient& d = subscribe(v1::POSE_FORMAT_MODEL, {});
  ASSERT_TRUE(d.wait_for([&] { return d.done; }));
  EXPECT_EQ(d.final_status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  // a and b have equal settings: after a second they share one group (and still decode).
  bool shared = false;
  for (int i = 0; i < 40 && !shared; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    int n = 0;
    const v1::GetStatsResponse now = stats();
    for (const auto& s : now.subscribers()) n += s.shared() ? 1 : 0;
    shared = n == 2;
  }
  EXPECT_TRUE(shared);
  const std::uint64_t t = stats().tick();
  ASSERT_TRUE(b.wait_for([&] { return !b.frames.empty() && b.frames.rbegin()->first > t + 10; }));
  for (StreamClient* s : {&a, &b, &c}) {
    std::lock_guard lock(s->mutex_);
    EXPECT_TRUE(s->errors.empty()) << s->errors.front();
    EXPECT_EQ(s->frames.rbegin()->second.units.size(), 4u);
  }
}

TEST_F(ServiceTest, DemoUnitsWanderAndEventsStream) {
  start(30.0, [](ServiceOptions& o) {
    o.rigs.clear();
    o.demo_units = 20;
  });
  v1::StreamEventsRequest req;
  grpc::ClientContext ctx;
  auto reader = control->StreamEvents(&ctx, req);
  StreamClient& c = subscribe(v1::POSE_FORMAT_MODEL, {});
  ASSERT_TRUE(c.wait_for([&] { return c.frames.size() >= 60; }, 20.0));
  {
    std::lock_guard lock(c.mutex_);
    const auto& first = c.frames.begin()->second;
    const auto& last = c.frames.rbegin()->second;
    ASSERT_EQ(last.units.size(), 20u);
    int moved = 0;
    for (const auto& [u, ru] : last.units) moved += std::fabs(ru.root[3] - first.units.at(u).root[3]) + std::fabs(ru.root[11] - first.units.at(u).root[11]) > 1.0f;
    EXPECT_GT(moved, 10);
    EXPECT_TRUE(c.errors.empty());
  }
  // The wander script fires survey triggers: state enter / exit events arrive, stamped.
  v1::EventBatch b;
  bool got = false;
  for (int i = 0; i < 200 && !got; ++i) {
    ASSERT_TRUE(reader->Read(&b));
    for (const auto& e : b.events()) got = got || e.kind() == v1::EVENT_KIND_STATE_ENTER;
  }
  EXPECT_TRUE(got);
  EXPECT_GT(b.tick(), 0u);
  ctx.TryCancel();
}

// grpc.health.v1.Health/Check through a generic call (the health protos are not installed as
// headers): HealthCheckRequest{service} in, HealthCheckResponse{status = SERVING (1)} out.
TEST_F(ServiceTest, HealthServiceReportsServing) {
  start();
  grpc::GenericStub stub(channel);
  for (const std::string service : {"", "posecast.v1.Control", "posecast.v1.Stream"}) {
    std::string req;
    if (!service.empty()) {
      req.push_back(0x0a);
      req.push_back(static_cast<char>(service.size()));
      req += service;
    }
    grpc::Slice slice(req.data(), req.size());
    grpc::ByteBuffer in(&slice, 1), out;
    grpc::ClientContext ctx;
    std::promise<grpc::Status> done;
    stub.UnaryCall(&ctx, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &in, &out,
                   [&done](grpc::Status s) { done.set_value(s); });
    const grpc::Status st = done.get_future().get();
    ASSERT_TRUE(st.ok()) << service << ": " << st.error_message();
    std::vector<grpc::Slice> slices;
    ASSERT_TRUE(out.Dump(&slices).ok());
    std::string bytes;
    for (const auto& sl : slices) bytes.append(reinterpret_cast<const char*>(sl.begin()), sl.size());
    EXPECT_EQ(bytes, std::string("\x08\x01", 2)) << service;
  }
}

}  // namespace
}  // namespace posecast::test
