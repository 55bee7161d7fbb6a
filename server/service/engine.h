// Engine: the server's state and its tick thread. One thread owns the World and everything in
// it; RPC handlers (any gRPC thread) post commands that run on that thread at the next tick
// boundary, where requests are validated completely and applied, or rejected with nothing
// applied. Streams are fed from the tick thread through FrameSink / EventSink, whose
// implementations (stream_service.cpp) never block it.
// No generated gRPC/protobuf headers here (they compile slowly): proto types are forward declared.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include "core/runtime/world.h"
#include "posecast/codec/codec.h"
#include "service/options.h"

namespace google::protobuf {
template <typename T>
class RepeatedPtrField;
}  // namespace google::protobuf

namespace posecast::v1 {
class LoadRigResponse;
class ListRigsResponse;
class GetRigRequest;
class GetRigResponse;
class CreateUnitsRequest;
class CreateUnitsResponse;
class DestroyUnitsRequest;
class DestroyUnitsResponse;
class SetParametersRequest;
class SetRootTransformsRequest;
class ParameterBatch;
class GetDebugViewRequest;
class GetDebugViewResponse;
class QueryPoseRequest;
class QueryPoseResponse;
class GetStatsResponse;
class SubscribeRequest;
class StreamEventsRequest;
class EventBatch;
class UnitParameters;
class UnitRootTransform;
}  // namespace posecast::v1

namespace posecast::service {

// A gRPC-independent status: code is a grpc::StatusCode value (0 = OK).
struct Status {
  int code = 0;
  std::string message;
  bool ok() const { return code == 0; }
};
inline constexpr int kInvalidArgument = 3;
inline constexpr int kNotFound = 5;
inline constexpr int kAlreadyExists = 6;
inline constexpr int kResourceExhausted = 8;
inline constexpr int kFailedPrecondition = 9;
inline constexpr int kOutOfRange = 11;
inline constexpr int kUnimplemented = 12;
inline constexpr int kInternal = 13;
inline constexpr int kUnavailable = 14;

// One frame for one stream: `body` is a serialized SubscribeResponse, possibly shared by many
// streams; the sink appends its own tail (counters, previous tick, interest sequence).
struct OutFrame {
  std::shared_ptr<const std::string> body;
  std::uint64_t id = 0;        // engine-chosen, unique per sink
  std::uint64_t tick = 0;      // the frame's tick
  std::uint64_t sequence = 0;  // interest sequence the frame was made with
};

struct SinkCounters {
  std::uint64_t frames_sent = 0;      // frame writes completed
  std::uint64_t frames_replaced = 0;  // frames dropped for a newer one before being written
  std::uint64_t bytes_sent = 0;       // bytes of completed writes (frames and control)
  std::uint64_t pending_bytes = 0;    // bytes held now (in flight + pending + control)
};

// A subscriber's outgoing side. Thread-safe; never blocks on the network. At most one write in
// flight and one pending frame: memory per stream is bounded by two frames plus control.
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  // Queues `frame` unless a frame is pending already (then returns false, changing nothing).
  // Starts writing at once when idle.
  virtual bool try_offer(OutFrame frame) = 0;
  // Drops the pending frame if it is `id` and has not started writing (counted as replaced).
  virtual bool take_pending(std::uint64_t id) = 0;
  // Drops any pending frame (counted as replaced) and queues `frame`.
  virtual void replace(OutFrame frame) = 0;
  // A control message (ack, layout): written before any pending frame, never dropped. Returns
  // false when the bounded control queue overflowed (the sink then ends the stream).
  virtual bool send_control(std::string bytes) = 0;
  // Nothing in flight and nothing pending (frames or control).
  virtual bool idle() const = 0;
  virtual SinkCounters counters() const = 0;
  virtual std::string peer() const = 0;
  // Ends the stream with a status (after the write in flight).
  virtual void finish(Status status) = 0;
};

// An events stream's outgoing side: keeps a bounded queue of batches, drops (and counts) the
// newest when full.
class EventSink {
 public:
  virtual ~EventSink() = default;
  virtual void offer(std::shared_ptr<v1::EventBatch> batch) = 0;
  virtual void finish(Status status) = 0;
};

// A rig as the server holds it: baked data, names, and codec layouts per (format, budget).
struct RigEntry {
  std::shared_ptr<const BakedRig> baked;
  std::string name;             // unique
  std::string source;           // manifest path
  float metres_per_unit = 1.0f;
  RigId world_rig = 0;          // index in the World (equals the rig id on the wire)
  std::uint32_t unit_count = 0; // live units
  codec::CodecRig codec_rig;
};

// A loaded, baked rig not yet added to the engine (prepared off the tick thread).
struct PreparedRig {
  std::shared_ptr<const BakedRig> baked;
  std::string name, source;
  float metres_per_unit = 1.0f;
};

// Loads every rig of `path` (a manifest or a folder of manifests). Relative paths resolve against
// `rigs_dir`. File IO and baking: call off the tick thread.
Status prepare_rigs(const std::string& path, const std::string& rigs_dir, float metres_per_unit,
                    std::vector<PreparedRig>& out);

class Engine {
 public:
  explicit Engine(ServiceOptions options);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  // Sets the backend, adds the start-up rigs and demo units; then starts the tick thread.
  Status start(std::vector<PreparedRig> rigs);
  // Stops the tick thread after running the commands already posted.
  void stop();

  // Runs `fn` on the tick thread at the next tick boundary. False once stopped (fn not run).
  bool post(std::function<void()> fn);

  const ServiceOptions& options() const { return options_; }
  double tick_hz() const { return options_.tick_hz; }

  // ---- the commands below run on the tick thread (through post) ---------------------------
  Status add_rigs(std::vector<PreparedRig>& rigs, v1::LoadRigResponse& out);
  void list_rigs(v1::ListRigsResponse& out) const;
  Status get_rig(const v1::GetRigRequest& req, v1::GetRigResponse& out);
  Status create_units(const v1::CreateUnitsRequest& req, v1::CreateUnitsResponse& out);
  Status destroy_units(const v1::DestroyUnitsRequest& req, v1::DestroyUnitsResponse& out);
  Status set_parameters(const v1::SetParametersRequest& req, std::uint64_t& tick);
  Status set_root_transforms(const v1::SetRootTransformsRequest& req, std::uint64_t& tick);
  Status apply_batch(const v1::ParameterBatch& batch, std::uint64_t& tick);
  Status debug_view(const v1::GetDebugViewRequest& req, v1::GetDebugViewResponse& out);
  Status query_pose(const v1::QueryPoseRequest& req, v1::QueryPoseResponse& out) const;
  void stats(v1::GetStatsResponse& out) const;

  // Subscribers: add when the stream opens (false: too many), configure with each request
  // (the ack is sent through the sink), remove when it ends.
  bool add_subscriber(std::uint64_t id, std::shared_ptr<FrameSink> sink);
  Status configure_subscriber(std::uint64_t id, const v1::SubscribeRequest& req);
  void remove_subscriber(std::uint64_t id);

  Status add_event_stream(std::uint64_t id, const v1::StreamEventsRequest& req, std::shared_ptr<EventSink> sink);
  void remove_event_stream(std::uint64_t id);

  std::uint64_t tick() const { return world_.tick_count(); }
  // Test hooks (tick thread only): the World, and a callback run after every tick.
  World& world() { return world_; }
  void set_after_tick(std::function<void(Engine&)> fn) { after_tick_ = std::move(fn); }
  const RigEntry* rig_of_unit(UnitId unit) const;
  const baked::Mat3x4* root_of(UnitId unit) const;

  struct Impl;  // subscription groups, history (engine.cpp)

 private:
  void run();
  void tick_once(float dt);
  void drive_demo(float dt);
  void record_history();
  void publish_events();
  using UnitParametersList = google::protobuf::RepeatedPtrField<v1::UnitParameters>;
  using RootList = google::protobuf::RepeatedPtrField<v1::UnitRootTransform>;
  Status validate_units(const UnitParametersList& units, const char* field) const;
  void apply_units(const UnitParametersList& units);
  Status validate_roots(const RootList& roots, const char* field) const;
  void apply_roots(const RootList& roots);
  Status find_rig(std::uint32_t id, const std::string* name, std::uint32_t& out) const;
  Status add_demo_units();

  ServiceOptions options_;
  World world_;
  std::vector<RigEntry> rigs_;
  // --backend vulkan --gpu-readback streamed or --backend cpu --cpu-poses streamed: the World is
  // told each tick which units' poses are read (World::read_poses_of), and only theirs are exact
  // in it after the tick; false: every unit's are.
  bool streamed_poses_ = false;
  // --backend vulkan --gpu-readback streamed: layer states live on the GPU between syncs.
  bool state_on_gpu_ = false;

  // Per unit id (ids are dense and never reused): rig, root, live flag.
  struct UnitInfo {
    std::uint32_t rig = 0;
    bool alive = false;
    baked::Mat3x4 root{};
  };
  std::vector<UnitInfo> units_;
  std::vector<UnitId> live_;  // ascending

  std::mutex mutex_;
  std::vector<std::function<void()>> commands_;
  bool stopping_ = false;
  std::atomic<bool> stopped_{false};
  std::thread thread_;

  std::unique_ptr<Impl> impl_;
  std::function<void(Engine&)> after_tick_;
};

}  // namespace posecast::service
