// Engine internals: subscription groups, pose history, event streams, tick statistics and the
// demo driver. Included by engine.cpp and streaming.cpp only (it pulls in generated code).
#pragma once

#include <deque>
#include <list>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/scenario/parameter_script.h"
#include "posecast/v1/control.pb.h"
#include "posecast/v1/stream.pb.h"
#include "service/engine.h"

namespace posecast::service {

struct Engine::Impl {
  explicit Impl(Engine& e) : engine(e) {}
  Engine& engine;

  // ---- codec layouts, per (rig, format, error budget) ---------------------------------------
  struct LayoutEntry {
    std::shared_ptr<const codec::StreamLayout> layout;
    v1::PoseFormat wire_format = v1::POSE_FORMAT_UNSPECIFIED;
    std::string blob;     // serialize_layout
    std::string message;  // a serialized SubscribeResponse{layout}
    std::uint64_t key = 0;
  };
  std::map<std::uint64_t, std::shared_ptr<const LayoutEntry>> layouts;
  Status layout(std::uint32_t rig, v1::PoseFormat format, float max_error_mm, std::shared_ptr<const LayoutEntry>& out);

  // ---- subscriptions --------------------------------------------------------------------------
  struct Settings {
    v1::PoseFormat format = v1::POSE_FORMAT_UNSPECIFIED;
    std::uint32_t divisor = 1;   // frames on ticks with tick % divisor == 0
    float max_error_mm = 0.0f;
    bool all = false;
    std::vector<UnitId> ids;     // sorted, unique
    struct Sphere { float c[3]; float r2; };
    struct Box { float lo[3], hi[3]; };
    std::vector<Sphere> spheres;
    std::vector<Box> boxes;
    std::string key;             // canonical form of all of the above: equal keys share frames
  };
  struct Group;
  struct Subscriber {
    std::uint64_t id = 0;
    std::shared_ptr<FrameSink> sink;
    bool configured = false;
    Settings settings;
    std::uint64_t sequence = 0;
    std::set<std::uint64_t> layouts_sent;  // LayoutEntry keys
    Group* group = nullptr;
  };
  // One stream state of one unit in a group: encoder plus what the client has (committed) and
  // what the last encoded, not yet written frame would give it (candidate).
  struct UnitStream {
    std::unique_ptr<codec::Encoder> encoder;
    std::uint32_t rig = 0;
    bool in_committed = false;  // the client has this unit
    bool in_candidate = false;  // the candidate frame holds it
    bool candidate_root = false;
    baked::Mat3x4 root_committed{};
    baked::Mat3x4 root_candidate{};
  };
  // Subscribers with equal settings whose streams are in the same state share one encoder state
  // and one serialized frame. With one member the group follows the codec's latest-wins
  // protocol (commit when written); with several it commits at encode, and a member that cannot
  // take a frame without replacing one leaves for a group of its own.
  struct Group {
    Settings settings;
    std::vector<Subscriber*> members;
    std::unordered_map<UnitId, UnitStream> units;
    bool candidate_outstanding = false;  // single-member: a frame encoded but not committed
    std::uint64_t candidate_id = 0;
    Subscriber* candidate_member = nullptr;
    bool candidate_full = false;         // the candidate is a full key frame
    bool full_key_next = true;
    std::uint64_t last_full_key_tick = 0;
    std::uint64_t last_tick = 0;         // the tick of the last frame (once per tick)
    std::vector<UnitId> interest;        // this tick's units (evaluate_interest)
    std::uint64_t interest_tick = 0;     // the tick `interest` was evaluated for (0: never)
    std::vector<std::uint32_t> rigs;     // scratch: rigs in this tick's frame
  };
  std::unordered_map<std::uint64_t, Subscriber> subscribers;
  std::list<Group> groups;
  std::uint64_t next_frame_id = 1;
  std::vector<std::uint8_t> packet_scratch;

  bool add_subscriber(std::uint64_t id, std::shared_ptr<FrameSink> sink);
  Status configure(std::uint64_t id, const v1::SubscribeRequest& req);
  void remove_subscriber(std::uint64_t id);
  void leave_group(Subscriber& s);
  Group& new_group(const Settings& settings);
  void stream_tick(std::uint64_t tick);
  void merge_groups(std::uint64_t tick);
  void deliver(Group& g, std::uint64_t tick);
  std::shared_ptr<const std::string> build_frame(Group& g, std::uint64_t tick, bool full);
  void commit(Group& g);
  void discard(Group& g);
  void send_layouts(Group& g, Subscriber& s);
  // The group's units for the frame of `tick`; evaluated once per tick (interest changes only at
  // tick boundaries), whether first by select_readback or by build_frame.
  void evaluate_interest(Group& g, std::uint64_t tick);

  // ---- history (QueryPose) --------------------------------------------------------------------
  struct HistorySlot {
    std::uint64_t tick = 0;            // 0: empty
    std::vector<UnitId> ids;           // ascending
    std::vector<std::uint32_t> rig;    // per unit
    std::vector<std::uint32_t> offset; // per unit, into model
    std::vector<baked::Mat3x4> model;  // model-space joints, as World::model_pose gave them
    std::vector<baked::Mat3x4> skin;   // skinning matrices, as World::skinning_matrices gave them
    std::vector<baked::Mat3x4> root;   // per unit
  };
  std::vector<HistorySlot> history;
  // Engine::streamed_poses_: the units some group's interest holds this tick (ascending), the
  // only ones whose poses the backend brings into the World and the history keeps.
  std::vector<UnitId> readback_units;
  void select_readback();
  void init_history();
  void record_history();
  Status query_pose(const v1::QueryPoseRequest& req, v1::QueryPoseResponse& out) const;

  // ---- events ---------------------------------------------------------------------------------
  struct EventStream {
    std::shared_ptr<EventSink> sink;
    std::vector<UnitId> units;  // sorted; empty = all
    std::uint32_t kinds = 0;    // bit per EventKind; 0 = all
  };
  std::unordered_map<std::uint64_t, EventStream> event_streams;
  Status add_event_stream(std::uint64_t id, const v1::StreamEventsRequest& req, std::shared_ptr<EventSink> sink);
  void remove_event_stream(std::uint64_t id) { event_streams.erase(id); }
  void publish_events();

  // ---- stats ----------------------------------------------------------------------------------
  std::uint64_t late_ticks = 0;
  double last_tick_ms = 0, max_tick_ms = 0;
  std::deque<double> recent_ms;  // the last second of ticks
  void tick_started(bool late) { late_ticks += late ? 1 : 0; }
  void tick_finished(double ms);
  void stats(v1::GetStatsResponse& out) const;

  // ---- demo -----------------------------------------------------------------------------------
  std::uint32_t demo_rig = 0;
  std::optional<ScriptPlayer> demo_player;
  struct Walker { UnitId unit; float heading; std::uint64_t rng; };
  std::vector<Walker> walkers;
  float demo_half_extent = 1.0f;
  float demo_time = 0.0f;
  int demo_speed_param = -1;
  void start_demo(ParameterScript script, std::vector<UnitId> units, float half_extent);
  void drive_demo(float dt);

  void close_all();
};

}  // namespace posecast::service
