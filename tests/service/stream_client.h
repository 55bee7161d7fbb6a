// Test and benchmark client for posecastd: a Subscribe stream read on its own thread, decoding
// every frame with the pose codec as a real client would. Frames are kept by tick.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "posecast/codec/codec.h"
#include "posecast/v1/control.grpc.pb.h"
#include "posecast/v1/stream.grpc.pb.h"

namespace posecast::test {

inline std::shared_ptr<grpc::Channel> make_channel(const std::string& address, bool small_window = false) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(-1);
  if (small_window) {
    // A stalled reader fills the transport window quickly (no BDP growth).
    args.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
    args.SetInt(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, 16 * 1024);
  }
  return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
}

struct ReceivedUnit {
  std::uint32_t rig = 0;
  bool key = false;
  std::size_t bytes = 0;
  codec::DecodedPose pose;  // decoded at this frame
  std::vector<float> root;  // the root as the client has it after this frame (12 floats)
};

struct ReceivedFrame {
  std::uint64_t tick = 0, previous_tick = 0, sequence = 0;
  bool full_key = false;
  std::map<std::uint32_t, ReceivedUnit> units;
  std::vector<std::uint32_t> removed;
  v1::FrameCounters counters;
  std::size_t wire_bytes = 0;
  std::chrono::steady_clock::time_point received;
};

class StreamClient {
 public:
  explicit StreamClient(std::shared_ptr<grpc::Channel> channel) : stub_(v1::Stream::NewStub(std::move(channel))) {}
  ~StreamClient() { close(); }

  void start(const v1::SubscribeRequest& first) {
    stream_ = stub_->Subscribe(&ctx_);
    stream_->Write(first);
    thread_ = std::thread([this] { read_loop(); });
  }
  bool send(const v1::SubscribeRequest& req) { return stream_->Write(req); }
  // Stops or resumes reading (a stuck client).
  void pause(bool p) {
    std::lock_guard lock(mutex_);
    paused_ = p;
    cv_.notify_all();
  }
  void close() {
    if (!stream_) return;
    ctx_.TryCancel();
    pause(false);
    if (thread_.joinable()) thread_.join();
    stream_.reset();
  }
  // Waits until pred() (called under the lock) holds or the timeout passes.
  bool wait_for(const std::function<bool()>& pred, double seconds = 10.0) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, std::chrono::duration<double>(seconds), pred);
  }

  std::mutex mutex_;
  std::condition_variable cv_;
  std::map<std::uint64_t, ReceivedFrame> frames;  // by tick
  std::vector<v1::SubscribeAck> acks;
  std::vector<std::string> errors;                 // decode errors (must stay empty)
  std::map<std::uint32_t, std::uint32_t> layout_count;  // layouts received per rig
  grpc::Status final_status;
  bool done = false;
  bool keep_poses = true;                          // benchmarks turn this off
  std::function<void(const ReceivedFrame&)> on_frame;  // called on the reader thread

 private:
  void read_loop() {
    v1::SubscribeResponse msg;
    for (;;) {
      {
        std::unique_lock lock(mutex_);
        cv_.wait(lock, [this] { return !paused_; });
      }
      if (!stream_->Read(&msg)) break;
      const std::size_t size = msg.ByteSizeLong();
      std::lock_guard lock(mutex_);
      if (msg.has_ack()) acks.push_back(msg.ack());
      if (msg.has_layout()) {
        auto l = std::make_shared<codec::StreamLayout>();
        const std::string& b = msg.layout().layout();
        if (codec::Status s = codec::parse_layout({reinterpret_cast<const std::uint8_t*>(b.data()), b.size()}, *l); !s.ok())
          errors.push_back("layout: " + s.message);
        layouts_[msg.layout().rig_id()] = l;
        ++layout_count[msg.layout().rig_id()];
      }
      if (msg.has_frame()) handle_frame(msg.frame(), size);
      cv_.notify_all();
    }
    grpc::Status s = stream_->Finish();
    std::lock_guard lock(mutex_);
    final_status = s;
    done = true;
    cv_.notify_all();
  }

  void handle_frame(const v1::Frame& f, std::size_t size) {
    ReceivedFrame rf;
    rf.tick = f.tick();
    rf.previous_tick = f.previous_tick();
    rf.sequence = f.interest_sequence();
    rf.full_key = f.full_key();
    rf.counters = f.counters();
    rf.wire_bytes = size;
    rf.received = std::chrono::steady_clock::now();
    if (f.full_key()) {
      std::map<std::uint32_t, Unit> kept;
      for (const v1::UnitPacket& p : f.units())
        if (auto it = units_.find(p.unit_id()); it != units_.end()) kept.emplace(it->first, std::move(it->second));
      units_.swap(kept);
    }
    for (std::uint32_t u : f.removed_unit_ids()) {
      units_.erase(u);
      rf.removed.push_back(u);
    }
    for (const v1::UnitPacket& p : f.units()) {
      Unit& u = units_[p.unit_id()];
      if (!u.decoder || u.rig != p.rig_id() || p.key()) {
        auto it = layouts_.find(p.rig_id());
        if (it == layouts_.end()) {
          errors.push_back("tick " + std::to_string(f.tick()) + ": unit " + std::to_string(p.unit_id()) + " before its layout");
          continue;
        }
        if (!u.decoder || u.rig != p.rig_id()) u.decoder = std::make_unique<codec::Decoder>(it->second);
        u.rig = p.rig_id();
      }
      if (p.root_size() == 12) u.root.assign(p.root().begin(), p.root().end());
      else if (p.root_size() != 0) errors.push_back("root of " + std::to_string(p.root_size()) + " floats");
      ReceivedUnit ru;
      ru.rig = p.rig_id();
      ru.key = p.key();
      ru.bytes = p.packet().size();
      const auto* bytes = reinterpret_cast<const std::uint8_t*>(p.packet().data());
      if (codec::Status s = u.decoder->decode(f.tick(), {bytes, p.packet().size()}, keep_poses ? ru.pose : scratch_); !s.ok()) {
        errors.push_back("tick " + std::to_string(f.tick()) + " unit " + std::to_string(p.unit_id()) + ": " + s.message);
        continue;
      }
      ru.root = u.root;
      if (!keep_poses) ru.pose = {};
      rf.units.emplace(p.unit_id(), std::move(ru));
    }
    if (on_frame) on_frame(rf);
    if (keep_poses || frames.size() < 100000) frames[rf.tick] = std::move(rf);
  }

  struct Unit {
    std::unique_ptr<codec::Decoder> decoder;
    std::uint32_t rig = 0;
    std::vector<float> root;
  };
  std::unique_ptr<v1::Stream::Stub> stub_;
  grpc::ClientContext ctx_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::SubscribeRequest, v1::SubscribeResponse>> stream_;
  std::thread thread_;
  bool paused_ = false;
  std::map<std::uint32_t, std::shared_ptr<const codec::StreamLayout>> layouts_;
  std::map<std::uint32_t, Unit> units_;
  codec::DecodedPose scratch_;
};

}  // namespace posecast::test
