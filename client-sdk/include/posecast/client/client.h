// The posecast client: connects to posecastd, fetches rig metadata, and subscribes to the pose
// stream. A Subscription receives frames on a background thread, decodes them into its
// PoseStore (per unit: decoder + interpolation buffer) and keeps a ServerClock, so that a render
// thread samples poses at render_time() with no network code of its own.
//
// The wire contract is proto/posecast/v1/*.proto (docs/protocol.md); this header exposes none of
// the generated types. Errors are values: every call returns a Status and nothing throws.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "posecast/client/pose_store.h"
#include "posecast/client/rig_info.h"
#include "posecast/client/types.h"

namespace grpc {
class Channel;
}

namespace posecast::client {

struct ClientOptions {
  std::string address = "localhost:50051";        // host:port of posecastd
  std::chrono::milliseconds connect_timeout{5000};  // connect() fails if the channel is not ready by then
  std::chrono::milliseconds call_timeout{5000};     // deadline of unary calls (ListRigs, GetRig)
  int max_receive_message_bytes = 64 << 20;         // frames of many MATRIX units are large
};

// A rig as ListRigs describes it.
struct RigSummary {
  std::uint32_t id = 0;            // the server's rig id (dense from 0, never changes)
  std::string name;                // unique on the server
  std::uint32_t joint_count = 0;
  std::uint32_t unit_count = 0;    // live units of the rig
  float metres_per_unit = 1.0f;
};

// Which units to receive: the union of everything given.
struct Sphere {
  float center[3] = {0, 0, 0};  // world space
  float radius = 1.0f;          // > 0, world units
};
struct Box {
  float min[3] = {0, 0, 0};  // world space, min <= max per axis
  float max[3] = {0, 0, 0};
};
struct Interest {
  bool all_units = false;           // every unit on the server
  std::vector<UnitId> unit_ids;     // these units (unknown ids are an error)
  std::vector<Sphere> spheres;      // units whose root translation lies inside, re-evaluated
  std::vector<Box> boxes;           //   by the server every tick as units move

  static Interest all() {
    Interest i;
    i.all_units = true;
    return i;
  }
  static Interest units(std::vector<UnitId> ids) {
    Interest i;
    i.unit_ids = std::move(ids);
    return i;
  }
  static Interest sphere(float x, float y, float z, float radius) {
    Interest i;
    i.spheres.push_back(Sphere{{x, y, z}, radius});
    return i;
  }
};

// What the server streams (replaced as a whole by Subscription::update).
struct StreamSettings {
  Interest interest;
  float rate_hz = 0.0f;             // frames per second; 0 or >= the tick rate: every tick
  Format format = Format::kModel;
  float max_error_mm = 0.0f;        // codec error budget; 0: the format's default
};

// What the receive thread did with one frame (SubscribeOptions::on_frame).
struct FrameEvent {
  std::uint64_t tick = 0;
  std::uint64_t interest_sequence = 0;  // the settings the frame was made with (update's sequence)
  std::uint32_t units = 0;              // packets in the frame
  std::uint32_t failed = 0;             // packets that failed to decode (FrameResult)
  std::size_t bytes = 0;                // serialized size of the message
};

struct SubscribeOptions {
  StreamSettings settings;
  double delay_s = 0.1;               // render time = estimated server time - delay
  double max_extrapolation_s = 0.1;   // past the newest frame, extrapolate at most this long
  std::uint32_t frames_kept = 8;      // per unit, for interpolation
  // GetRig for every rig the stream announces, so that MODEL / LOCAL give skinning matrices
  // (inverse binds). Off: model-space poses only (MATRIX needs nothing).
  bool fetch_rig_metadata = true;
  // When a packet fails to decode, its unit is dropped until its next key packet. The protocol
  // has no per-unit resync request, but the server answers any settings request with a full key
  // frame: the receive thread re-sends the current settings, at most once per this interval
  // (0: never; the unit then waits for the periodic key frame).
  std::chrono::milliseconds resync_interval{1000};
  // Called on the receive thread after each frame was decoded (keep it short; no locks of the
  // subscription are held). Empty: none.
  std::function<void(const FrameEvent&)> on_frame;
  std::chrono::milliseconds ack_timeout{5000};  // subscribe() waits this long for the first ack
};

struct SubscriptionStats {
  std::uint64_t frames = 0;             // frames received and applied
  std::uint64_t bytes = 0;              // their serialized bytes
  std::uint64_t packets = 0;            // unit packets decoded
  std::uint64_t packets_failed = 0;     // unit packets that failed (units dropped until a key)
  std::string last_error;               // the last decode / metadata error, "" if none
  std::uint64_t server_frames_replaced = 0;  // the server's count for this stream (latest wins)
  std::uint64_t resyncs = 0;            // settings re-sent to recover from decode failures
  std::uint64_t subscriber_id = 0;      // the server's id of this stream
  double tick_hz = 0.0;                 // the server's tick rate
  std::uint32_t tick_divisor = 1;       // frames every N ticks
};

class Subscription {
 public:
  ~Subscription();  // cancels the stream and joins the receive thread
  Subscription(const Subscription&) = delete;
  Subscription& operator=(const Subscription&) = delete;

  // Replaces the settings on the same stream. Returns when the request is written; `sequence`
  // receives its number, whose ack wait_for_ack awaits and whose frames carry it.
  Status update(const StreamSettings& settings, std::uint64_t* sequence = nullptr);
  // update() with a new interest and the other settings unchanged.
  Status set_interest(const Interest& interest, std::uint64_t* sequence = nullptr);
  // Waits for the server's answer to request `sequence`: ok once applied, else its error (the
  // previous settings stay) or the stream's end.
  Status wait_for_ack(std::uint64_t sequence, std::chrono::milliseconds timeout);
  // Waits until a frame with tick >= min_tick made with settings >= min_sequence was applied.
  // False on timeout or when the stream ended.
  bool wait_for_frame(std::uint64_t min_tick, std::chrono::milliseconds timeout, std::uint64_t min_sequence = 0);

  // Ends the stream (cancels it) and joins the receive thread; the poses stay readable.
  void close();
  bool active() const;
  // Why the stream ended (ok while active or after close()).
  Status status() const;

  // The decoded poses (thread-safe). Sample them at render_time().
  const PoseStore& poses() const;
  // The server's time now as the client estimates it, minus the delay (ServerClock): advances
  // smoothly between frames. 0 before the first frame.
  double render_time() const;
  double tick_seconds() const;
  const StreamSettings& settings() const;  // the settings last sent (by the caller's thread)
  SubscriptionStats stats() const;

  struct Impl;  // the gRPC stream and the receive thread (client.cpp)

 private:
  friend class Client;
  explicit Subscription(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

class Client {
 public:
  // Connects (waits up to connect_timeout for the channel to be ready).
  static Status connect(const ClientOptions& options, std::unique_ptr<Client>& out);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  Status list_rigs(std::vector<RigSummary>& out) const;
  // Joint names, parents and inverse bind matrices of a rig (by id or name), validated.
  Status get_rig(std::uint32_t rig_id, RigInfo& out) const;
  Status get_rig(const std::string& name, RigInfo& out) const;
  // Opens a Subscribe stream with the given settings and waits for the server's first ack
  // (errors such as an unknown unit id come back here). Frames then arrive in the background.
  Status subscribe(SubscribeOptions options, std::unique_ptr<Subscription>& out) const;

  // The channel, to call the Control service with the generated stubs (posecast::proto).
  std::shared_ptr<grpc::Channel> channel() const;

 private:
  struct Impl;
  explicit Client(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace posecast::client
