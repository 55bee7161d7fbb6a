// Engine::Impl: subscription groups and frames, the QueryPose history, event streams, tick
// statistics and the demo driver. Everything here runs on the tick thread.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

#include "core/stream/codec_rig.h"
#include "service/engine_impl.h"
#if defined(POSECAST_WITH_VULKAN)
#include "vulkan/vulkan_backend.h"
#endif

namespace posecast::service {

namespace {

Status error(int code, std::string message) { return Status{code, std::move(message)}; }

codec::Format codec_format(v1::PoseFormat f) {
  switch (f) {
    case v1::POSE_FORMAT_MODEL: return codec::Format::kModel;
    case v1::POSE_FORMAT_LOCAL: return codec::Format::kLocal;
    default: return codec::Format::kMatrix;
  }
}

bool finite3(const v1::Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

template <class T>
void append_bytes(std::string& key, const T& v) {
  key.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

std::uint64_t next_due(std::uint64_t after, std::uint32_t divisor) {
  const std::uint64_t t = after + 1;
  return (t + divisor - 1) / divisor * divisor;
}

}  // namespace

// ---- layouts ----------------------------------------------------------------------------------

Status Engine::Impl::layout(std::uint32_t rig, v1::PoseFormat format, float max_error_mm,
                            std::shared_ptr<const LayoutEntry>& out) {
  const std::uint64_t key = (std::uint64_t(rig) << 40) | (std::uint64_t(format) << 32) | std::bit_cast<std::uint32_t>(max_error_mm);
  if (auto it = layouts.find(key); it != layouts.end()) {
    out = it->second;
    return {};
  }
  const RigEntry& r = engine.rigs_.at(rig);
  auto l = std::make_shared<codec::StreamLayout>();
  codec::LayoutOptions lo;
  lo.max_error_mm = max_error_mm;
  if (codec::Status s = codec::make_layout(r.codec_rig, codec_format(format), lo, *l); !s.ok())
    return error(kFailedPrecondition, "rig \"" + r.name + "\": no " + v1::PoseFormat_Name(format) + " layout: " + s.message);
  auto e = std::make_shared<LayoutEntry>();
  e->layout = l;
  e->wire_format = format;
  const std::vector<std::uint8_t> blob = codec::serialize_layout(*l);
  e->blob.assign(blob.begin(), blob.end());
  e->key = key;
  v1::SubscribeResponse msg;
  v1::StreamLayout* sl = msg.mutable_layout();
  sl->set_rig_id(rig);
  sl->set_rig_name(r.name);
  sl->set_format(format);
  sl->set_layout(e->blob);
  msg.SerializeToString(&e->message);
  layouts.emplace(key, e);
  out = std::move(e);
  return {};
}

// ---- subscribers --------------------------------------------------------------------------------

bool Engine::Impl::add_subscriber(std::uint64_t id, std::shared_ptr<FrameSink> sink) {
  if (subscribers.size() >= engine.options_.max_subscribers) return false;
  Subscriber& s = subscribers[id];
  s.id = id;
  s.sink = std::move(sink);
  return true;
}

Status Engine::Impl::configure(std::uint64_t id, const v1::SubscribeRequest& req) {
  auto it = subscribers.find(id);
  if (it == subscribers.end()) return error(kNotFound, "subscriber gone");
  Subscriber& sub = it->second;
  Settings st;
  Status status;
  const auto fail = [&](int code, std::string m) {
    status = error(code, std::move(m));
    return false;
  };
  const auto parse = [&]() -> bool {
    const int f = req.format();
    if (f < v1::POSE_FORMAT_MODEL || f > v1::POSE_FORMAT_MATRIX) return fail(kInvalidArgument, "format: must be MODEL, LOCAL or MATRIX");
    st.format = static_cast<v1::PoseFormat>(f);
    if (!std::isfinite(req.rate_hz()) || req.rate_hz() < 0.0f) return fail(kInvalidArgument, "rate_hz: must be finite and >= 0");
    const double hz = engine.options_.tick_hz;
    // A frame at least every kMaxDivisor ticks: a tinier rate (1e-45 Hz) would overflow the divisor.
    constexpr double kMaxDivisor = 1e6;
    if (req.rate_hz() > 0.0f && hz / req.rate_hz() > kMaxDivisor)
      return fail(kInvalidArgument, "rate_hz: must be 0 or at least the tick rate / 1e6 (" + std::to_string(hz / kMaxDivisor) + " Hz)");
    st.divisor = req.rate_hz() <= 0.0f || req.rate_hz() >= hz ? 1u : static_cast<std::uint32_t>(std::max(1.0, std::round(hz / req.rate_hz())));
    if (!std::isfinite(req.max_error_mm()) || req.max_error_mm() < 0.0f || req.max_error_mm() > 1000.0f)
      return fail(kInvalidArgument, "max_error_mm: must be in [0, 1000]");
    st.max_error_mm = req.max_error_mm();
    const v1::Interest& in = req.interest();
    st.all = in.all_units();
    if (static_cast<std::uint32_t>(in.unit_ids_size()) > engine.options_.max_units_per_request)
      return fail(kInvalidArgument, "interest.unit_ids: " + std::to_string(in.unit_ids_size()) + " ids, more than the limit of " +
                                        std::to_string(engine.options_.max_units_per_request));
    for (int i = 0; i < in.unit_ids_size(); ++i) {
      if (!engine.rig_of_unit(in.unit_ids(i)))
        return fail(kNotFound, "interest.unit_ids[" + std::to_string(i) + "]: unknown unit " + std::to_string(in.unit_ids(i)));
      st.ids.push_back(in.unit_ids(i));
    }
    std::sort(st.ids.begin(), st.ids.end());
    st.ids.erase(std::unique(st.ids.begin(), st.ids.end()), st.ids.end());
    for (int i = 0; i < in.spheres_size(); ++i) {
      const v1::Sphere& s = in.spheres(i);
      if (!finite3(s.center()) || !std::isfinite(s.radius()) || s.radius() <= 0.0f)
        return fail(kInvalidArgument, "interest.spheres[" + std::to_string(i) + "]: center must be finite and radius > 0");
      st.spheres.push_back({{s.center().x(), s.center().y(), s.center().z()}, s.radius() * s.radius()});
    }
    for (int i = 0; i < in.boxes_size(); ++i) {
      const v1::Box& b = in.boxes(i);
      if (!finite3(b.min()) || !finite3(b.max())) return fail(kInvalidArgument, "interest.boxes[" + std::to_string(i) + "]: not finite");
      if (b.min().x() > b.max().x() || b.min().y() > b.max().y() || b.min().z() > b.max().z())
        return fail(kInvalidArgument, "interest.boxes[" + std::to_string(i) + "]: min > max");
      st.boxes.push_back({{b.min().x(), b.min().y(), b.min().z()}, {b.max().x(), b.max().y(), b.max().z()}});
    }
    if (static_cast<std::uint32_t>(in.spheres_size() + in.boxes_size()) > engine.options_.max_units_per_request)
      return fail(kInvalidArgument, "interest: too many spheres and boxes");
    // Every rig must have a layout in this format (fails only for rigs the codec rejects).
    for (std::uint32_t r = 0; r < engine.rigs_.size(); ++r) {
      std::shared_ptr<const LayoutEntry> l;
      if (Status s = layout(r, st.format, st.max_error_mm, l); !s.ok()) return fail(s.code, s.message);
    }
    return true;
  };
  const bool ok = parse();
  v1::SubscribeResponse ack_msg;
  v1::SubscribeAck* ack = ack_msg.mutable_ack();
  ack->set_sequence(req.sequence());
  ack->set_tick_hz(static_cast<float>(engine.options_.tick_hz));
  ack->set_subscriber_id(id);
  if (!ok) {
    if (!sub.configured) {
      sub.sink->finish(status);
      return status;
    }
    ack->set_code(status.code);
    ack->set_message(status.message);
    ack->set_tick_divisor(sub.settings.divisor);
    std::string bytes;
    ack_msg.SerializeToString(&bytes);
    sub.sink->send_control(std::move(bytes));
    return status;
  }
  // Canonical key: equal settings share frames.
  append_bytes(st.key, st.format);
  append_bytes(st.key, st.divisor);
  append_bytes(st.key, st.max_error_mm);
  append_bytes(st.key, st.all);
  append_bytes(st.key, st.ids.size());
  for (UnitId u : st.ids) append_bytes(st.key, u);
  for (const auto& s : st.spheres) append_bytes(st.key, s);
  st.key.push_back('|');
  for (const auto& b : st.boxes) append_bytes(st.key, b);
  const std::uint64_t first = next_due(engine.world_.tick_count(), st.divisor);
  ack->set_tick(first);
  ack->set_tick_divisor(st.divisor);
  std::string bytes;
  ack_msg.SerializeToString(&bytes);
  sub.sequence = req.sequence();
  const bool same = sub.configured && sub.settings.key == st.key;
  if (!same) {
    leave_group(sub);
    sub.settings = std::move(st);
    sub.configured = true;
    Group& g = new_group(sub.settings);
    g.members.push_back(&sub);
    sub.group = &g;
  }
  sub.sink->send_control(std::move(bytes));
  return {};
}

void Engine::Impl::leave_group(Subscriber& s) {
  Group* g = s.group;
  if (!g) return;
  g->members.erase(std::remove(g->members.begin(), g->members.end(), &s), g->members.end());
  if (g->candidate_member == &s) {
    g->candidate_outstanding = false;
    g->candidate_member = nullptr;
  }
  s.group = nullptr;
  // Empty groups are erased at the next stream tick.
}

void Engine::Impl::remove_subscriber(std::uint64_t id) {
  auto it = subscribers.find(id);
  if (it == subscribers.end()) return;
  leave_group(it->second);
  subscribers.erase(it);
}

Engine::Impl::Group& Engine::Impl::new_group(const Settings& settings) {
  groups.emplace_back();
  Group& g = groups.back();
  g.settings = settings;
  return g;
}

// ---- frames -------------------------------------------------------------------------------------

void Engine::Impl::evaluate_interest(Group& g, std::uint64_t tick) {
  if (g.interest_tick == tick) return;
  g.interest_tick = tick;
  const Settings& st = g.settings;
  g.interest.clear();
  const std::vector<UnitId>& live = engine.live_;
  if (st.all) {
    g.interest.assign(live.begin(), live.end());
    return;
  }
  if (st.spheres.empty() && st.boxes.empty()) {
    for (UnitId u : st.ids)
      if (engine.rig_of_unit(u)) g.interest.push_back(u);
    return;
  }
  for (UnitId u : live) {
    bool in = std::binary_search(st.ids.begin(), st.ids.end(), u);
    const float* m = engine.units_[u].root.m;
    const float p[3] = {m[3], m[7], m[11]};
    for (std::size_t i = 0; !in && i < st.spheres.size(); ++i) {
      const auto& s = st.spheres[i];
      const float dx = p[0] - s.c[0], dy = p[1] - s.c[1], dz = p[2] - s.c[2];
      in = dx * dx + dy * dy + dz * dz <= s.r2;
    }
    for (std::size_t i = 0; !in && i < st.boxes.size(); ++i) {
      const auto& b = st.boxes[i];
      in = p[0] >= b.lo[0] && p[0] <= b.hi[0] && p[1] >= b.lo[1] && p[1] <= b.hi[1] && p[2] >= b.lo[2] && p[2] <= b.hi[2];
    }
    if (in) g.interest.push_back(u);
  }
}

std::shared_ptr<const std::string> Engine::Impl::build_frame(Group& g, std::uint64_t tick, bool full) {
  evaluate_interest(g, tick);
  if (full) g.units.clear();
  v1::SubscribeResponse resp;
  v1::Frame* f = resp.mutable_frame();
  f->set_tick(tick);
  f->set_full_key(full);
  g.rigs.clear();
  const World& world = engine.world_;
  for (UnitId u : g.interest) {
    const RigEntry* rig = engine.rig_of_unit(u);
    UnitStream& us = g.units[u];
    if (!us.encoder) {
      std::shared_ptr<const LayoutEntry> l;
      if (!layout(rig->world_rig, g.settings.format, g.settings.max_error_mm, l).ok()) continue;
      us.encoder = std::make_unique<codec::Encoder>(l->layout);
      us.rig = rig->world_rig;
    }
    codec::PoseInput in;
    switch (g.settings.format) {
      case v1::POSE_FORMAT_LOCAL: in.local = as_codec(world.local_pose(u)); break;
      case v1::POSE_FORMAT_MODEL: in.model = as_codec(world.model_pose(u)); break;
      default: in.skinning = as_codec(world.skinning_matrices(u)); break;
    }
    codec::EncodeInfo info;
    if (!us.encoder->encode(tick, in, packet_scratch, &info).ok()) continue;  // non-finite pose: skipped this tick
    v1::UnitPacket* p = f->add_units();
    p->set_unit_id(u);
    p->set_rig_id(us.rig);
    p->set_packet(packet_scratch.data(), packet_scratch.size());
    p->set_key(info.key);
    const baked::Mat3x4& root = engine.units_[u].root;
    if (info.key || !us.in_committed || std::memcmp(&root, &us.root_committed, sizeof root) != 0) {
      for (float x : root.m) p->add_root(x);
      us.candidate_root = true;
      us.root_candidate = root;
    }
    us.in_candidate = true;
    if (std::find(g.rigs.begin(), g.rigs.end(), us.rig) == g.rigs.end()) g.rigs.push_back(us.rig);
  }
  std::vector<UnitId> removed;
  for (auto& [u, us] : g.units)
    if (!us.in_candidate && us.in_committed && !std::binary_search(g.interest.begin(), g.interest.end(), u)) removed.push_back(u);
  std::sort(removed.begin(), removed.end());
  for (UnitId u : removed) f->add_removed_unit_ids(u);
  auto body = std::make_shared<std::string>();
  resp.SerializeToString(body.get());
  return body;
}

void Engine::Impl::commit(Group& g) {
  for (auto it = g.units.begin(); it != g.units.end();) {
    UnitStream& us = it->second;
    if (us.in_candidate) {
      us.encoder->commit();
      us.in_committed = true;
      if (us.candidate_root) us.root_committed = us.root_candidate;
      us.in_candidate = us.candidate_root = false;
      ++it;
    } else if (!us.in_committed || !std::binary_search(g.interest.begin(), g.interest.end(), it->first)) {
      it = g.units.erase(it);  // removed by this frame, or never written
    } else {
      ++it;  // in the interest but skipped this frame (encode error): the client keeps it
    }
  }
}

void Engine::Impl::discard(Group& g) {
  for (auto it = g.units.begin(); it != g.units.end();) {
    UnitStream& us = it->second;
    us.in_candidate = us.candidate_root = false;
    if (!us.in_committed) it = g.units.erase(it);
    else ++it;
  }
}

void Engine::Impl::send_layouts(Group& g, Subscriber& s) {
  for (std::uint32_t r : g.rigs) {
    std::shared_ptr<const LayoutEntry> l;
    if (!layout(r, g.settings.format, g.settings.max_error_mm, l).ok()) continue;
    if (s.layouts_sent.insert(l->key).second) s.sink->send_control(l->message);
  }
}

void Engine::Impl::deliver(Group& g, std::uint64_t tick) {
  if (g.candidate_outstanding) {
    // Latest wins: a candidate still pending is dropped and the reference stays; one that
    // started writing is what the client has now.
    if (g.candidate_member && g.candidate_member->sink->take_pending(g.candidate_id)) {
      discard(g);
      if (g.candidate_full) g.full_key_next = true;  // the reset it stood for still has to reach the client
    } else {
      commit(g);
    }
    g.candidate_outstanding = false;
    g.candidate_member = nullptr;
  }
  bool full = g.full_key_next;
  g.full_key_next = false;
  std::shared_ptr<const std::string> body = build_frame(g, tick, full);
  if (full) g.last_full_key_tick = tick;
  if (g.members.size() == 1) {
    Subscriber& s = *g.members[0];
    send_layouts(g, s);
    OutFrame f{body, next_frame_id++, tick, s.sequence};
    if (!s.sink->try_offer(f)) {
      // A frame this group does not track is pending (encoded while the group was shared): its
      // reference is unknown, so start again from a full key frame that replaces it.
      discard(g);
      body = build_frame(g, tick, true);
      g.last_full_key_tick = tick;
      send_layouts(g, s);
      f = OutFrame{body, next_frame_id++, tick, s.sequence};
      s.sink->replace(f);
    }
    g.candidate_outstanding = true;
    g.candidate_id = f.id;
    g.candidate_member = &s;
    g.candidate_full = g.last_full_key_tick == tick;
    return;
  }
  commit(g);
  std::vector<Subscriber*> lagging;
  for (Subscriber* s : g.members) {
    send_layouts(g, *s);
    if (!s->sink->try_offer(OutFrame{body, next_frame_id++, tick, s->sequence})) lagging.push_back(s);
  }
  for (Subscriber* s : lagging) {
    // Two frames behind: continue on its own encoders from a key frame (latest wins).
    g.members.erase(std::remove(g.members.begin(), g.members.end(), s), g.members.end());
    Group& h = new_group(g.settings);
    h.members.push_back(s);
    s->group = &h;
    h.last_tick = tick;
    h.full_key_next = false;
    std::shared_ptr<const std::string> b = build_frame(h, tick, true);
    h.last_full_key_tick = tick;
    send_layouts(h, *s);
    OutFrame f{b, next_frame_id++, tick, s->sequence};
    s->sink->replace(f);
    h.candidate_outstanding = true;
    h.candidate_id = f.id;
    h.candidate_member = s;
    h.candidate_full = true;
  }
}

void Engine::Impl::merge_groups(std::uint64_t tick) {
  std::unordered_map<std::string_view, std::vector<Group*>> by_key;
  for (Group& g : groups)
    if (!g.members.empty() && tick % g.settings.divisor == 0) by_key[g.settings.key].push_back(&g);
  const auto second = static_cast<std::uint64_t>(std::ceil(engine.options_.tick_hz));
  for (auto& [key, list] : by_key) {
    if (list.size() < 2) continue;
    Group* target = list[0];
    for (Group* g : list)
      if (g->members.size() > target->members.size()) target = g;
    // A full key frame for the whole group at most once a second, so joins stay cheap.
    if (target->last_full_key_tick != 0 && tick < target->last_full_key_tick + second) continue;
    bool absorbed = false;
    for (Group* g : list) {
      if (g == target) continue;
      bool all_idle = true;
      for (Subscriber* s : g->members) all_idle = all_idle && s->sink->idle();
      if (!all_idle) continue;  // a slow stream would force key frames on everyone
      for (Subscriber* s : g->members) {
        target->members.push_back(s);
        s->group = target;
      }
      g->members.clear();
      g->candidate_outstanding = false;
      g->candidate_member = nullptr;
      absorbed = true;
    }
    if (absorbed) target->full_key_next = true;
  }
}

void Engine::Impl::stream_tick(std::uint64_t tick) {
  groups.remove_if([](const Group& g) { return g.members.empty(); });
  merge_groups(tick);
  for (Group& g : groups) {
    if (g.members.empty() || g.last_tick == tick || tick % g.settings.divisor != 0) continue;
    g.last_tick = tick;
    deliver(g, tick);
  }
}

// ---- history --------------------------------------------------------------------------------------

void Engine::Impl::init_history() {
  const double n = std::ceil(engine.options_.history_seconds * engine.options_.tick_hz) + 1.0;
  history.resize(static_cast<std::size_t>(std::max(2.0, n)));
}

void Engine::Impl::select_readback() {
  readback_units.clear();
  const std::uint64_t tick = engine.world_.tick_count() + 1;  // the tick about to run
  for (Group& g : groups) {
    evaluate_interest(g, tick);  // from the roots set before this tick; build_frame reuses it
    readback_units.insert(readback_units.end(), g.interest.begin(), g.interest.end());
  }
  std::sort(readback_units.begin(), readback_units.end());
  readback_units.erase(std::unique(readback_units.begin(), readback_units.end()), readback_units.end());
  engine.world_.read_poses_of(readback_units);
}

void Engine::Impl::record_history() {
  const std::uint64_t tick = engine.world_.tick_count();
  HistorySlot& h = history[tick % history.size()];
  h.tick = tick;
  h.ids.clear();
  h.rig.clear();
  h.offset.clear();
  h.model.clear();
  h.skin.clear();
  h.root.clear();
  const World& world = engine.world_;
  // With --gpu-readback streamed (--cpu-poses streamed) only the streamed units' poses are exact
  // in the World.
  const std::vector<UnitId>& kept = engine.streamed_poses_ ? readback_units : engine.live_;
  for (UnitId u : kept) {
    if (!world.alive(u)) continue;
    const auto model = world.model_pose(u);
    const auto skin = world.skinning_matrices(u);
    h.ids.push_back(u);
    h.rig.push_back(engine.units_[u].rig);
    h.offset.push_back(static_cast<std::uint32_t>(h.model.size()));
    h.model.insert(h.model.end(), model.begin(), model.end());
    h.skin.insert(h.skin.end(), skin.begin(), skin.end());
    h.root.push_back(engine.units_[u].root);
  }
}

Status Engine::Impl::query_pose(const v1::QueryPoseRequest& req, v1::QueryPoseResponse& out) const {
  const std::uint64_t newest = engine.world_.tick_count();
  std::uint64_t oldest = newest;
  for (const HistorySlot& h : history)
    if (h.tick != 0) oldest = std::min(oldest, h.tick);
  const std::uint64_t t = req.tick() == 0 ? newest : req.tick();
  const HistorySlot& h = history[t % history.size()];
  if (t == 0 || t > newest || h.tick != t)
    return error(kOutOfRange, "tick: " + std::to_string(t) + " is outside the history [" + std::to_string(oldest) + ", " +
                                  std::to_string(newest) + "]");
  std::vector<std::size_t> index;
  for (int i = 0; i < req.unit_ids_size(); ++i) {
    const auto it = std::lower_bound(h.ids.begin(), h.ids.end(), req.unit_ids(i));
    if (it == h.ids.end() || *it != req.unit_ids(i)) {
      if (engine.streamed_poses_ && engine.rig_of_unit(req.unit_ids(i)))
        return error(kNotFound, "unit_ids[" + std::to_string(i) + "]: unit " + std::to_string(req.unit_ids(i)) +
                                    " was not streamed at tick " + std::to_string(t) +
                                    (engine.state_on_gpu_
                                         ? " (posecastd --backend vulkan --gpu-readback streamed keeps the poses of "
                                           "streamed units; --gpu-readback all keeps every unit's)"
                                         : " (posecastd --backend cpu --cpu-poses streamed keeps the poses of streamed "
                                           "units; --cpu-poses all keeps every unit's)"));
      return error(kNotFound, "unit_ids[" + std::to_string(i) + "]: unit " + std::to_string(req.unit_ids(i)) +
                                  " did not exist at tick " + std::to_string(t));
    }
    index.push_back(static_cast<std::size_t>(it - h.ids.begin()));
  }
  out.set_tick(t);
  out.set_oldest_tick(oldest);
  out.set_newest_tick(newest);
  for (std::size_t k : index) {
    v1::UnitPose* p = out.add_units();
    p->set_unit_id(h.ids[k]);
    p->set_rig_id(h.rig[k]);
    const std::uint32_t joints = engine.rigs_[h.rig[k]].baked->joint_count();
    for (std::uint32_t j = 0; j < joints; ++j)
      for (float x : h.model[h.offset[k] + j].m) p->add_model(x);
    if (req.skinning())
      for (std::uint32_t j = 0; j < joints; ++j)
        for (float x : h.skin[h.offset[k] + j].m) p->add_skinning(x);
    for (float x : h.root[k].m) p->add_root(x);
  }
  return {};
}

// ---- events ---------------------------------------------------------------------------------------

Status Engine::Impl::add_event_stream(std::uint64_t id, const v1::StreamEventsRequest& req, std::shared_ptr<EventSink> sink) {
  if (event_streams.size() >= engine.options_.max_event_streams)
    return error(kResourceExhausted, "too many event streams (--max-event-streams " + std::to_string(engine.options_.max_event_streams) + ")");
  if (static_cast<std::uint32_t>(req.unit_ids_size()) > engine.options_.max_units_per_request)
    return error(kInvalidArgument, "unit_ids: more than the limit of " + std::to_string(engine.options_.max_units_per_request));
  EventStream es;
  for (int i = 0; i < req.unit_ids_size(); ++i) {
    if (!engine.rig_of_unit(req.unit_ids(i)))
      return error(kNotFound, "unit_ids[" + std::to_string(i) + "]: unknown unit " + std::to_string(req.unit_ids(i)));
    es.units.push_back(req.unit_ids(i));
  }
  for (int i = 0; i < req.kinds_size(); ++i) {
    const int k = req.kinds(i);
    if (k < v1::EVENT_KIND_ANIMATION || k > v1::EVENT_KIND_STATE_EXIT)
      return error(kInvalidArgument, "kinds[" + std::to_string(i) + "]: not an event kind");
    es.kinds |= 1u << k;
  }
  std::sort(es.units.begin(), es.units.end());
  es.sink = std::move(sink);
  event_streams[id] = std::move(es);
  return {};
}

void Engine::Impl::publish_events() {
  if (event_streams.empty()) return;
  const std::vector<WorldEvent> events = engine.world_.events();
  if (events.empty()) return;
  const std::uint64_t tick = engine.world_.tick_count();
  for (auto& [id, es] : event_streams) {
    std::shared_ptr<v1::EventBatch> batch;
    for (const WorldEvent& e : events) {
      const v1::EventKind kind = e.kind == WorldEvent::Kind::kAnimationEvent ? v1::EVENT_KIND_ANIMATION
                                 : e.kind == WorldEvent::Kind::kStateEnter   ? v1::EVENT_KIND_STATE_ENTER
                                                                             : v1::EVENT_KIND_STATE_EXIT;
      if (es.kinds != 0 && !(es.kinds & (1u << kind))) continue;
      if (!es.units.empty() && !std::binary_search(es.units.begin(), es.units.end(), e.unit)) continue;
      if (!batch) {
        batch = std::make_shared<v1::EventBatch>();
        batch->set_tick(tick);
      }
      v1::Event* ev = batch->add_events();
      ev->set_unit_id(e.unit);
      ev->set_kind(kind);
      ev->set_layer(e.layer);
      ev->set_state(std::string(e.state));
      ev->set_clip(std::string(e.clip));
      ev->set_name(std::string(e.name));
      ev->set_weight(e.weight);
      ev->set_layer_weight(e.layer_weight);
      if (e.payload) {
        ev->set_float_value(e.payload->float_value);
        ev->set_int_value(e.payload->int_value);
        const RigEntry* rig = engine.rig_of_unit(e.unit);
        if (rig && e.payload->string_id != baked::PC_NONE) ev->set_string_value(rig->baked->string(e.payload->string_id));
      }
    }
    if (batch) es.sink->offer(std::move(batch));
  }
}

// ---- stats ----------------------------------------------------------------------------------------

void Engine::Impl::tick_finished(double ms) {
  last_tick_ms = ms;
  max_tick_ms = std::max(max_tick_ms, ms);
  recent_ms.push_back(ms);
  while (recent_ms.size() > static_cast<std::size_t>(std::ceil(engine.options_.tick_hz))) recent_ms.pop_front();
}

void Engine::Impl::stats(v1::GetStatsResponse& out) const {
  out.set_tick(engine.world_.tick_count());
  out.set_tick_hz(static_cast<float>(engine.options_.tick_hz));
  out.set_late_ticks(late_ticks);
  out.set_last_tick_ms(static_cast<float>(last_tick_ms));
  out.set_max_tick_ms(static_cast<float>(max_tick_ms));
  double sum = 0;
  for (double x : recent_ms) sum += x;
  out.set_mean_tick_ms(recent_ms.empty() ? 0.0f : static_cast<float>(sum / static_cast<double>(recent_ms.size())));
  out.set_unit_count(static_cast<std::uint32_t>(engine.live_.size()));
  out.set_backend(std::string(engine.world_.backend_name()));
  out.set_history_ticks(history.size());
  for (const auto& [id, s] : subscribers) {
    v1::SubscriberStats* st = out.add_subscribers();
    const SinkCounters c = s.sink->counters();
    st->set_subscriber_id(id);
    st->set_peer(s.sink->peer());
    st->set_format(s.settings.format);
    st->set_units(s.group ? static_cast<std::uint32_t>(s.group->interest.size()) : 0u);
    st->set_frames_sent(c.frames_sent);
    st->set_frames_replaced(c.frames_replaced);
    st->set_bytes_sent(c.bytes_sent);
    st->set_pending_bytes(c.pending_bytes);
    st->set_shared(s.group && s.group->members.size() > 1);
  }
}

// ---- demo -----------------------------------------------------------------------------------------

void Engine::Impl::start_demo(ParameterScript script, std::vector<UnitId> units, float half_extent) {
  demo_half_extent = std::max(half_extent, 1.0f);
  demo_speed_param = engine.rigs_[demo_rig].baked->find_parameter("speed");
  std::uint64_t seed = 0x9E3779B97F4A7C15ull;
  for (UnitId u : units) {
    seed = seed * 6364136223846793005ull + 1442695040888963407ull;
    walkers.push_back({u, static_cast<float>(seed >> 40) * (6.2831853f / 16777216.0f), seed});
  }
  demo_player.emplace(std::move(script), std::move(units));
}

void Engine::Impl::drive_demo(float dt) {
  World& world = engine.world_;
  demo_player->apply(world, demo_time);
  demo_time += dt;
  const float mpu = engine.rigs_[demo_rig].metres_per_unit;
  for (Walker& w : walkers) {
    if (w.unit >= engine.units_.size() || !engine.units_[w.unit].alive) continue;
    float speed = 0.5f;
    if (demo_speed_param >= 0)
      if (auto bits = world.parameter_bits(w.unit, static_cast<std::uint32_t>(demo_speed_param))) speed = std::bit_cast<float>(*bits);
    w.rng = w.rng * 6364136223846793005ull + 1442695040888963407ull;
    const float r = static_cast<float>(w.rng >> 40) / 16777216.0f - 0.5f;
    baked::Mat3x4& m = engine.units_[w.unit].root;
    const float x = m.m[3], z = m.m[11];
    if (std::fabs(x) > demo_half_extent || std::fabs(z) > demo_half_extent) w.heading = std::atan2(-x, -z);
    else w.heading += r * 2.0f * dt;
    const float v = (0.3f + 2.5f * speed) / mpu * dt;  // metres per second, in rig units
    const float s = std::sin(w.heading), c = std::cos(w.heading);
    m.m[0] = c;  m.m[1] = 0; m.m[2] = s;
    m.m[4] = 0;  m.m[5] = 1; m.m[6] = 0;
    m.m[8] = -s; m.m[9] = 0; m.m[10] = c;
    m.m[3] = x + s * v;
    m.m[11] = z + c * v;
    world.set_root_transform(w.unit, m);
  }
}

void Engine::Impl::close_all() {
  for (auto& [id, s] : subscribers) s.sink->finish(error(kUnavailable, "server shutting down"));
  for (auto& [id, es] : event_streams) es.sink->finish(error(kUnavailable, "server shutting down"));
  groups.clear();
  subscribers.clear();
  event_streams.clear();
}

}  // namespace posecast::service
