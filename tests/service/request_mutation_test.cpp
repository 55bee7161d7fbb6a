// Random control requests against a running engine (the functions the RPC handlers call, on
// the tick thread): a valid request, or one with a single defect in one item. Each is either
// rejected whole — an error, and the World's inputs and state and the engine's units exactly as
// before — or applied; every valid one is applied; QueryPose and GetDebugView never change
// state; and the server keeps ticking with finite poses. The defects: unknown or destroyed unit
// ids, unknown rigs, parameter names, indices, types and values (NaN, infinities, extremes),
// layer weights, roots (zero quaternions, NaN, huge scales), pose queries of ticks not held,
// subscription settings (formats, rates, error budgets, interest ids, spheres and boxes) and
// event-stream filters, and requests over the size limit, over the Fox and the interruption rig
// (float, int, bool and trigger parameters). A rejected Subscribe keeps the stream's previous
// settings (its ack says so); a rejected StreamEvents keeps nothing of the request.
// POSECAST_MUTATION_CASES=N and POSECAST_MUTATION_SEED=S run N requests from seed S; the
// requests build on each other's units, so a failure replays with the same S and N
// (docs/testing.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include "core/runtime/world.h"
#include "mutation.h"
#include "posecast/v1/control.grpc.pb.h"
#include "service/engine.h"
#include "service/server.h"
#include "stream_client.h"
#include "tick_thread.h"

namespace posecast::test {
namespace {

using mutation::pick;
using mutation::Rng;
using mutation::uniform;
using service::Engine;
using service::Server;
using service::ServiceOptions;

// Everything a request may change: the World's per-rig inputs and state, and the engine's units.
struct Snapshot {
  std::vector<std::string> words;  // one byte string per compared array
  bool operator==(const Snapshot&) const = default;
};

template <class T>
std::string bytes_of(const std::vector<T>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

Snapshot snapshot(Engine& e, UnitId max_id) {
  Snapshot s;
  for (const RigInstances& r : e.world().data().rigs) {
    s.words.push_back(std::to_string(r.unit_count));
    s.words.push_back(bytes_of(r.params));
    s.words.push_back(bytes_of(r.pending_writes));
    s.words.push_back(bytes_of(r.pending_layer_weights));
    s.words.push_back(bytes_of(r.root_transforms));
    s.words.push_back(bytes_of(r.layer_states));
  }
  std::string units;
  for (UnitId u = 0; u <= max_id; ++u) {
    units.push_back(e.rig_of_unit(u) != nullptr ? '1' : '0');
    if (const baked::Mat3x4* m = e.root_of(u)) units.append(reinterpret_cast<const char*>(m->m), sizeof m->m);
  }
  s.words.push_back(units);
  return s;
}

float weird_float(Rng& rng) {
  constexpr float kInf = std::numeric_limits<float>::infinity();
  const float values[] = {0.0f, -0.0f, 1.0f, -1.0f, 0.5f, 2.5f, 1e-45f, -1e-38f, 1e30f, -3e38f,
                          kInf, -kInf, std::numeric_limits<float>::quiet_NaN(), 7.0f, 100.0f};
  if (pick(rng, 3) == 0) return static_cast<float>(uniform(rng) * 4.0 - 2.0);
  return values[pick(rng, std::size(values))];
}

// The two rigs' parameters in their order (type: f float, i int, b bool, t trigger) and layers.
struct RigInfo {
  std::string name;
  std::vector<std::pair<std::string, char>> parameters;
  std::uint32_t layers;
};
const RigInfo kRigs[] = {
    {"fox", {{"speed", 'f'}, {"survey", 't'}}, 1},
    {"interrupts", {{"speed", 'f'}, {"x", 'f'}, {"mode", 'i'}, {"go", 'b'}, {"t1", 't'}, {"t2", 't'}, {"t3", 't'}, {"over", 'f'}}, 2},
};

// A write the rig accepts: its parameter by name or index, a value of its type.
void valid_assignment(Rng& rng, const RigInfo& rig, v1::ParameterAssignment& a) {
  const std::size_t p = pick(rng, rig.parameters.size());
  if (pick(rng, 3) == 0) a.set_index(static_cast<std::uint32_t>(p));
  else a.set_name(rig.parameters[p].first);
  switch (rig.parameters[p].second) {
    case 'f': a.set_float_value(pick(rng, 8) == 0 ? 1e30f : static_cast<float>(uniform(rng) * 4.0 - 1.0)); break;
    case 'i': a.set_int_value(static_cast<int>(pick(rng, 5)) - 1); break;
    case 'b': a.set_bool_value(pick(rng, 2) == 0); break;
    default: a.set_trigger(pick(rng, 3) == 0 ? v1::TRIGGER_ACTION_RESET : v1::TRIGGER_ACTION_SET);
  }
}

// Any write: names, indices, types and values of either rig or none.
void random_assignment(Rng& rng, v1::ParameterAssignment& a) {
  static const char* const kNames[] = {"speed", "survey", "x", "mode", "go", "t1", "over", "sped", "", "Speed"};
  switch (pick(rng, 8)) {
    case 0: a.set_index(static_cast<std::uint32_t>(pick(rng, 12))); break;
    case 1: break;  // no parameter named
    default: a.set_name(kNames[pick(rng, std::size(kNames))]);
  }
  switch (pick(rng, 6)) {
    case 0: a.set_float_value(weird_float(rng)); break;
    case 1: a.set_float_value(static_cast<float>(uniform(rng))); break;
    case 2: a.set_int_value(pick(rng, 4) == 0 ? std::numeric_limits<std::int32_t>::min() : static_cast<int>(pick(rng, 5)) - 1); break;
    case 3: a.set_bool_value(pick(rng, 2) == 0); break;
    case 4: a.set_trigger(static_cast<v1::TriggerAction>(pick(rng, 4))); break;  // 0 and 3 are not actions
    default: break;  // no value
  }
}

void valid_transform(Rng& rng, v1::Transform& t) {
  t.mutable_translation()->set_x(static_cast<float>(uniform(rng) * 20.0 - 10.0));
  if (pick(rng, 2)) {  // unit length, as the server requires (within 1e-3)
    const double y = uniform(rng);
    t.mutable_rotation()->set_y(static_cast<float>(y));
    t.mutable_rotation()->set_w(static_cast<float>(std::sqrt(1.0 - y * y)));
  }
  if (pick(rng, 3) == 0) {
    t.mutable_scale()->set_x(1.5f);
    t.mutable_scale()->set_y(1.5f);
    t.mutable_scale()->set_z(1.5f);
  }
}

void random_transform(Rng& rng, v1::Transform& t) {
  if (pick(rng, 3) != 0) {
    t.mutable_translation()->set_x(pick(rng, 2) ? weird_float(rng) : 1.0f);
    t.mutable_translation()->set_z(weird_float(rng));
  }
  if (pick(rng, 2) != 0) {
    v1::Quat* q = t.mutable_rotation();
    q->set_x(pick(rng, 2) ? 0.0f : weird_float(rng));
    q->set_w(pick(rng, 3) ? 0.0f : weird_float(rng));
  }
  if (pick(rng, 2) == 0) {
    t.mutable_scale()->set_x(weird_float(rng));
    t.mutable_scale()->set_y(1.0f);
    t.mutable_scale()->set_z(pick(rng, 2) ? 1.0f : weird_float(rng));
  }
}

// A subscriber's sink that keeps the acks the engine sends (frames are taken and dropped).
class AckSink : public service::FrameSink {
 public:
  bool try_offer(service::OutFrame) override { return true; }
  bool take_pending(std::uint64_t) override { return false; }
  void replace(service::OutFrame) override {}
  bool send_control(std::string bytes) override {
    v1::SubscribeResponse m;
    if (m.ParseFromString(bytes) && m.has_ack()) acks.push_back(m.ack());
    return true;
  }
  bool idle() const override { return true; }
  service::SinkCounters counters() const override { return {}; }
  std::string peer() const override { return "mutation-test"; }
  void finish(service::Status) override { finished = true; }
  std::vector<v1::SubscribeAck> acks;  // tick thread only
  bool finished = false;
};

class NullEventSink : public service::EventSink {
 public:
  void offer(std::shared_ptr<v1::EventBatch>) override {}
  void finish(service::Status) override {}
};

// Subscription settings the server accepts: a format, a rate, an error budget, an interest of
// live units, spheres and boxes.
void valid_subscription(Rng& rng, const std::vector<std::pair<UnitId, std::size_t>>& live, v1::SubscribeRequest& r) {
  r.set_format(static_cast<v1::PoseFormat>(v1::POSE_FORMAT_MODEL + static_cast<int>(pick(rng, 3))));
  const float rates[] = {0.0f, 10.0f, 30.0f, 60.0f, 240.0f, 1000.0f};
  r.set_rate_hz(rates[pick(rng, std::size(rates))]);
  r.set_max_error_mm(pick(rng, 2) ? 0.0f : static_cast<float>(uniform(rng) * 5.0));
  v1::Interest* in = r.mutable_interest();
  in->set_all_units(pick(rng, 3) == 0);
  for (std::size_t k = 0, m = pick(rng, 4); k < m && !live.empty(); ++k) in->add_unit_ids(live[pick(rng, live.size())].first);
  if (pick(rng, 2)) {
    v1::Sphere* sp = in->add_spheres();
    sp->mutable_center()->set_x(static_cast<float>(uniform(rng) * 10.0 - 5.0));
    sp->set_radius(static_cast<float>(0.5 + uniform(rng) * 20.0));
  }
  if (pick(rng, 3) == 0) {
    v1::Box* b = in->add_boxes();
    b->mutable_min()->set_x(-3.0f);
    b->mutable_max()->set_x(static_cast<float>(uniform(rng) * 3.0));
  }
}

class RequestMutationTest : public ::testing::Test {
 protected:
  void TearDown() override {
    if (server) server->shutdown();
  }
  template <class Fn>
  auto on_tick_thread(Fn fn) {
    return test::on_tick_thread(server->engine(), fn);
  }
  std::unique_ptr<Server> server;
};

TEST_F(RequestMutationTest, EveryRequestIsAppliedWholeOrRejectedWithoutChange) {
  ServiceOptions o;
  o.listen = "127.0.0.1:0";
  o.rigs = std::string(POSECAST_SOURCE_DIR) + "/assets/fox/rig.json";
  o.tick_hz = 240.0;
  o.threads = 1;
  o.max_units_per_request = 6;
  std::string error;
  server = Server::start(o, error);
  ASSERT_TRUE(server) << error;
  auto control = v1::Control::NewStub(make_channel(server->address()));
  {
    v1::LoadRigRequest req;
    req.set_path(std::string(POSECAST_SOURCE_DIR) + "/tests/data/controllers/interrupts/rig.json");
    v1::LoadRigResponse resp;
    grpc::ClientContext ctx;
    const grpc::Status st = control->LoadRig(&ctx, req, &resp);
    ASSERT_TRUE(st.ok()) << st.error_message();
  }
  {
    v1::ListRigsResponse rigs;
    grpc::ClientContext ctx;
    ASSERT_TRUE(control->ListRigs(&ctx, v1::ListRigsRequest{}, &rigs).ok());
    ASSERT_EQ(rigs.rigs_size(), 2);
    for (std::uint32_t i = 0; i < 2; ++i) {
      EXPECT_EQ(rigs.rigs(static_cast<int>(i)).rig_id(), i);
      EXPECT_EQ(rigs.rigs(static_cast<int>(i)).name(), kRigs[i].name);
    }
  }
  // One subscriber, configured once with valid settings; each Subscribe case reconfigures it.
  constexpr std::uint64_t kSubscriber = 1u << 20;
  auto sub_sink = std::make_shared<AckSink>();
  std::uint32_t sub_divisor = 1;
  v1::PoseFormat sub_format = v1::POSE_FORMAT_MODEL;
  {
    v1::SubscribeRequest first;
    first.set_format(sub_format);
    first.mutable_interest()->set_all_units(true);
    const service::Status st = on_tick_thread([&](Engine& e) {
      if (!e.add_subscriber(kSubscriber, sub_sink)) return service::Status{1, "add_subscriber refused"};
      return e.configure_subscriber(kSubscriber, first);
    });
    ASSERT_TRUE(st.ok()) << st.message;
  }
  std::uint64_t next_stream = 1;
  // Live units and their rig (0 = fox, 1 = interrupts, the rig ids in load order).
  std::vector<std::pair<UnitId, std::size_t>> live;
  UnitId next_id = 0;  // ids are dense and never reused: every id below it was created once
  std::uint64_t rejected = 0, applied = 0;
  const std::uint64_t cases = mutation::case_count(400);
  for (std::uint64_t c = 0; c < cases; ++c) {
    const std::uint64_t seed = mutation::first_seed() + c;
    SCOPED_TRACE("seed " + std::to_string(seed));
    Rng rng(seed);
    // A valid request, then (half the time) one defect in one of its items.
    // params, roots, batch, create, destroy, query pose, debug view, subscribe, stream events
    std::size_t kind = live.size() > 24 ? 4 : pick(rng, 9);
    if (live.size() < 3 && kind != 3) kind = 3;
    const bool corrupt = pick(rng, 2) == 0;
    const std::size_t defect = pick(rng, 5);
    std::size_t n = 1 + pick(rng, 6);  // the limit is 6
    if (kind == 4) n = std::min(n, live.size());
    if (corrupt && defect == 4) n = 7;
    const std::size_t bad_item = pick(rng, n);
    const auto unit_at = [&](std::size_t i) {
      const UnitId bad_id = next_id > 0 && pick(rng, 2) ? static_cast<UnitId>(pick(rng, next_id)) : next_id + 3;
      if (corrupt && defect == 0 && i == bad_item) return std::pair<UnitId, std::size_t>{bad_id, 0};  // maybe destroyed
      return kind == 4 ? live[live.size() - 1 - i % live.size()] : live[pick(rng, live.size())];  // (7 > live: repeats)
    };
    const auto fill_params = [&](std::size_t i, v1::UnitParameters& u) {
      const auto [unit, rig] = unit_at(i);
      u.set_unit_id(unit);
      for (std::size_t k = 0, m = 1 + pick(rng, 3); k < m; ++k) valid_assignment(rng, kRigs[rig], *u.add_values());
      if (corrupt && defect == 1 && i == bad_item) random_assignment(rng, *u.mutable_values(0));
      if (pick(rng, 3) == 0 || (corrupt && defect == 3 && i == bad_item)) {
        v1::LayerWeight* w = u.add_layer_weights();
        w->set_layer(static_cast<std::uint32_t>(pick(rng, kRigs[rig].layers)));
        w->set_weight(static_cast<float>(uniform(rng)));
        if (corrupt && defect == 3 && i == bad_item) {
          if (pick(rng, 2)) w->set_layer(5);
          else w->set_weight(weird_float(rng));
        }
      }
    };
    const auto fill_root = [&](std::size_t i, v1::UnitRootTransform& r) {
      r.set_unit_id(unit_at(i).first);
      if (corrupt && (defect == 2 || defect == 1) && i == bad_item) random_transform(rng, *r.mutable_root());
      else valid_transform(rng, *r.mutable_root());
    };
    v1::SetParametersRequest params;
    v1::SetRootTransformsRequest roots;
    v1::ParameterBatch batch;
    v1::CreateUnitsRequest create;
    v1::DestroyUnitsRequest destroy;
    v1::QueryPoseRequest query;
    v1::GetDebugViewRequest view;
    v1::SubscribeRequest subscribe;
    v1::StreamEventsRequest events;
    std::vector<std::size_t> create_rigs;
    if (kind == 7) {
      valid_subscription(rng, live, subscribe);
      subscribe.set_sequence(seed);
      if (corrupt) {
        v1::Interest* in = subscribe.mutable_interest();
        switch (defect) {
          case 0: in->add_unit_ids(pick(rng, 2) && next_id > 0 ? static_cast<UnitId>(pick(rng, next_id)) : next_id + 3); break;
          case 1: subscribe.set_format(static_cast<v1::PoseFormat>(pick(rng, 2) ? 0 : 7)); break;
          case 2:
            if (pick(rng, 2)) subscribe.set_rate_hz(pick(rng, 2) ? -1.0f : weird_float(rng));
            else subscribe.set_max_error_mm(pick(rng, 2) ? 1e6f : weird_float(rng));
            break;
          case 3:
            if (pick(rng, 2)) {
              v1::Sphere* sp = in->add_spheres();
              sp->set_radius(pick(rng, 2) ? 0.0f : weird_float(rng));
              sp->mutable_center()->set_y(pick(rng, 2) ? 1.0f : weird_float(rng));
            } else {
              v1::Box* b = in->add_boxes();
              b->mutable_min()->set_z(pick(rng, 2) ? 2.0f : weird_float(rng));
              b->mutable_max()->set_z(1.0f);
            }
            break;
          default:
            for (std::size_t k = 0; k < 7 && !live.empty(); ++k) in->add_unit_ids(live[pick(rng, live.size())].first);
        }
      }
    }
    if (kind == 8) {
      for (std::size_t k = 0, m = pick(rng, 4); k < m; ++k) events.add_unit_ids(live[pick(rng, live.size())].first);
      for (std::size_t k = 0, m = pick(rng, 3); k < m; ++k) events.add_kinds(static_cast<v1::EventKind>(1 + pick(rng, 3)));
      if (corrupt) {
        switch (defect) {
          case 0: events.add_unit_ids(pick(rng, 2) && next_id > 0 ? static_cast<UnitId>(pick(rng, next_id)) : next_id + 3); break;
          case 1: events.add_kinds(static_cast<v1::EventKind>(pick(rng, 2) ? 0 : 9)); break;
          default:
            for (std::size_t k = 0; k < 7; ++k) events.add_unit_ids(live[pick(rng, live.size())].first);
        }
      }
    }
    if (kind == 5) {
      query.set_skinning(pick(rng, 2) == 0);
      // 0: the last tick; a defect asks for one in the future, one long gone or an arbitrary one.
      if (corrupt && defect == 2) query.set_tick(pick(rng, 2) ? 1u << 30 : 1u + pick(rng, 1000));
    }
    for (std::size_t i = 0; i < n && kind < 7; ++i) {
      switch (kind) {
        case 0: fill_params(i, *params.add_units()); break;
        case 1: fill_root(i, *roots.add_roots()); break;
        case 2:
          if (pick(rng, 2)) fill_params(i, *batch.add_units());
          else fill_root(i, *batch.add_roots());
          break;
        case 4: destroy.add_unit_ids(unit_at(i).first); break;
        case 5: query.add_unit_ids(unit_at(i).first); break;
        case 6: view.add_unit_ids(unit_at(i).first); break;
        default: {
          v1::UnitSpec* spec = create.add_units();
          const std::size_t rig = pick(rng, 2);
          create_rigs.push_back(rig);
          if (pick(rng, 3) == 0) spec->mutable_rig()->set_id(static_cast<std::uint32_t>(rig));
          else spec->mutable_rig()->set_name(kRigs[rig].name);
          if (pick(rng, 2)) valid_transform(rng, *spec->mutable_root());
          for (std::size_t k = 0, m = pick(rng, 3); k < m; ++k) valid_assignment(rng, kRigs[rig], *spec->add_parameters());
          if (pick(rng, 4) == 0) {
            v1::LayerWeight* w = spec->add_layer_weights();
            w->set_layer(static_cast<std::uint32_t>(pick(rng, kRigs[rig].layers)));
            w->set_weight(0.5f);
          }
          if (corrupt && i == bad_item) {
            switch (defect) {
              case 0:
                if (pick(rng, 2)) spec->mutable_rig()->set_name(pick(rng, 2) ? "wolf" : "");
                else spec->mutable_rig()->set_id(7);
                break;
              case 1: random_assignment(rng, *spec->add_parameters()); break;
              case 2: random_transform(rng, *spec->mutable_root()); break;
              case 3: {
                v1::LayerWeight* w = spec->add_layer_weights();
                w->set_layer(pick(rng, 2) ? 4u : 0u);
                w->set_weight(weird_float(rng));
                break;
              }
              default: break;
            }
          }
        }
      }
    }
    struct Outcome {
      service::Status status;
      bool unchanged = false;
      std::vector<UnitId> created;
      bool destroyed_gone = true;
      bool answered = true;  // queries: one answer per unit asked, finite
      // Subscribe: the ack for this request, and the subscriber's format after it.
      std::optional<v1::SubscribeAck> ack;
      int format_after = -1;
      bool stream_kept = false;      // StreamEvents: the engine holds the sink after the call
      bool stream_released = true;   // ... and no longer after remove_event_stream
    };
    const Outcome out = on_tick_thread([&](Engine& e) {
      const Snapshot before = snapshot(e, next_id + 4);
      Outcome r;
      std::uint64_t tick = 0;
      switch (kind) {
        case 0: r.status = e.set_parameters(params, tick); break;
        case 1: r.status = e.set_root_transforms(roots, tick); break;
        case 2: r.status = e.apply_batch(batch, tick); break;
        case 5: {
          v1::QueryPoseResponse resp;
          r.status = e.query_pose(query, resp);
          if (r.status.ok()) {
            r.answered = resp.units_size() == query.unit_ids_size();
            for (const v1::UnitPose& u : resp.units()) {
              r.answered = r.answered && u.model_size() > 0 && u.model_size() % 12 == 0 &&
                           (!query.skinning() || u.skinning_size() == u.model_size());
              for (float x : u.model()) r.answered = r.answered && std::isfinite(x);
            }
          }
          break;
        }
        case 6: {
          v1::GetDebugViewResponse resp;
          r.status = e.debug_view(view, resp);
          r.answered = !r.status.ok() || resp.units_size() == view.unit_ids_size();
          break;
        }
        case 7: {
          const std::size_t acks = sub_sink->acks.size();
          r.status = e.configure_subscriber(kSubscriber, subscribe);
          if (sub_sink->acks.size() == acks + 1) r.ack = sub_sink->acks.back();
          v1::GetStatsResponse stats;
          e.stats(stats);
          for (const v1::SubscriberStats& st : stats.subscribers())
            if (st.subscriber_id() == kSubscriber) r.format_after = st.format();
          break;
        }
        case 8: {
          auto sink = std::make_shared<NullEventSink>();
          r.status = e.add_event_stream(next_stream, events, sink);
          r.stream_kept = sink.use_count() > 1;
          if (r.status.ok()) e.remove_event_stream(next_stream);
          r.stream_released = sink.use_count() == 1;
          break;
        }
        case 4: {
          v1::DestroyUnitsResponse resp;
          r.status = e.destroy_units(destroy, resp);
          for (UnitId u : destroy.unit_ids()) r.destroyed_gone = r.destroyed_gone && e.rig_of_unit(u) == nullptr;
          break;
        }
        default: {
          v1::CreateUnitsResponse resp;
          r.status = e.create_units(create, resp);
          r.created.assign(resp.unit_ids().begin(), resp.unit_ids().end());
        }
      }
      r.unchanged = snapshot(e, next_id + 4) == before;
      return r;
    });
    if (kind == 7) {
      // Every Subscribe is acknowledged with its sequence; a rejected one keeps the stream open
      // with its previous settings (the ack gives their divisor).
      ASSERT_TRUE(out.ack.has_value()) << "no ack";
      EXPECT_EQ(out.ack->sequence(), seed);
      EXPECT_EQ(out.ack->code(), out.status.code);
      EXPECT_FALSE(sub_sink->finished) << "a Subscribe request ended the stream";
      if (out.status.ok()) {
        const float rate = subscribe.rate_hz();
        sub_divisor = rate <= 0.0f || rate >= o.tick_hz ? 1u : static_cast<std::uint32_t>(std::lround(o.tick_hz / rate));
        sub_format = subscribe.format();
      } else {
        EXPECT_FALSE(out.ack->message().empty());
      }
      EXPECT_EQ(out.ack->tick_divisor(), sub_divisor);
      EXPECT_EQ(out.format_after, sub_format) << "the subscriber's settings after: " << out.status.message;
    }
    if (kind == 8) {
      EXPECT_EQ(out.stream_kept, out.status.ok()) << out.status.message;
      EXPECT_TRUE(out.stream_released) << "the event stream was not removed";
      ++next_stream;
    }
    if (!out.status.ok()) {
      EXPECT_TRUE(corrupt) << "a valid request was rejected: " << out.status.message;
      ++rejected;
      EXPECT_TRUE(out.unchanged) << "rejected request changed state: " << out.status.message;
      EXPECT_FALSE(out.status.message.empty());
      EXPECT_TRUE(out.created.empty());
      continue;
    }
    ++applied;
    if (kind >= 5) {
      EXPECT_TRUE(out.unchanged) << "a query or a subscription changed the World or the units";
      EXPECT_TRUE(out.answered);
    } else if (kind == 4) {
      EXPECT_TRUE(out.destroyed_gone);
      std::erase_if(live, [&](const auto& l) {
        return std::find(destroy.unit_ids().begin(), destroy.unit_ids().end(), l.first) != destroy.unit_ids().end();
      });
    } else if (kind == 3) {
      ASSERT_EQ(out.created.size(), create_rigs.size());
      for (std::size_t i = 0; i < out.created.size(); ++i) {
        EXPECT_EQ(out.created[i], next_id) << "ids are dense and never reused";
        next_id = out.created[i] + 1;
        live.emplace_back(out.created[i], create_rigs[i]);
      }
    }
  }
  std::cout << "[ requests ] " << applied << " applied, " << rejected << " rejected\n";
  EXPECT_GT(rejected, cases / 10) << "the requests should often be invalid";
  EXPECT_GT(applied, cases / 10) << "the requests should often be valid";

  // The server kept ticking: every live unit has finite poses after a few more ticks.
  const std::uint64_t t0 = on_tick_thread([](Engine& e) { return e.tick(); });
  while (on_tick_thread([](Engine& e) { return e.tick(); }) < t0 + 5) {
  }
  const std::size_t bad = on_tick_thread([&](Engine& e) {
    std::size_t non_finite = 0;
    for (const auto& [u, rig] : live) {
      for (const baked::Mat3x4& m : e.world().skinning_matrices(u))
        for (float x : m.m) non_finite += std::isfinite(x) ? 0 : 1;
    }
    return non_finite;
  });
  EXPECT_EQ(bad, 0u);
  EXPECT_EQ(on_tick_thread([](Engine& e) { return e.world().unit_count(); }), live.size());
}

}  // namespace
}  // namespace posecast::test
