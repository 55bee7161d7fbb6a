// The gRPC side: callback-API reactors for Control and Stream, frame and event sinks with one
// write in flight and latest-wins replacement, health and reflection.
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <mutex>
#include <optional>

#include "posecast/v1/control.grpc.pb.h"
#include "posecast/v1/stream.grpc.pb.h"
#include "service/engine.h"
#include "service/server.h"

namespace posecast::service {

namespace {

grpc::Status to_grpc(const Status& s) {
  return s.ok() ? grpc::Status::OK : grpc::Status(static_cast<grpc::StatusCode>(s.code), s.message);
}

const grpc::Status kShuttingDown(grpc::StatusCode::UNAVAILABLE, "server shutting down");

std::atomic<std::uint64_t> g_next_stream_id{1};

void release_string(void* p) { delete static_cast<std::shared_ptr<const std::string>*>(p); }

// ---- Stream.Subscribe -----------------------------------------------------------------------

class SubscribeReactor;

// The outgoing side of one Subscribe stream (FrameSink). One write in flight; control messages
// first; at most one pending frame, replaced by newer ones.
class SubscribeSink final : public FrameSink {
 public:
  explicit SubscribeSink(grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* reactor, std::string peer)
      : reactor_(reactor), peer_(std::move(peer)) {}

  bool try_offer(OutFrame frame) override {
    std::lock_guard lock(mutex_);
    if (finishing_) return true;  // the stream is ending: accept and drop
    if (pending_) return false;
    pending_ = std::move(frame);
    start_next();
    return true;
  }
  bool take_pending(std::uint64_t id) override {
    std::lock_guard lock(mutex_);
    if (!pending_ || pending_->id != id) return false;
    pending_.reset();
    ++counters_.frames_replaced;
    return true;
  }
  void replace(OutFrame frame) override {
    std::lock_guard lock(mutex_);
    if (finishing_) return;
    if (pending_) ++counters_.frames_replaced;
    pending_ = std::move(frame);
    start_next();
  }
  bool send_control(std::string bytes) override {
    std::lock_guard lock(mutex_);
    if (finishing_) return false;
    if (control_.size() >= kMaxControl) {
      request_finish(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED, "the client does not read its stream (control queue full)"));
      return false;
    }
    control_.push_back(std::move(bytes));
    start_next();
    return true;
  }
  bool idle() const override {
    std::lock_guard lock(mutex_);
    return !in_flight_ && !pending_ && control_.empty();
  }
  SinkCounters counters() const override {
    std::lock_guard lock(mutex_);
    SinkCounters c = counters_;
    c.pending_bytes = in_flight_ ? in_flight_bytes_ : 0;
    if (pending_) c.pending_bytes += pending_->body->size();
    for (const std::string& s : control_) c.pending_bytes += s.size();
    return c;
  }
  std::string peer() const override { return peer_; }
  void finish(Status status) override {
    std::lock_guard lock(mutex_);
    request_finish(to_grpc(status));
  }

  // Reactor side.
  void on_write_done(bool ok) {
    std::lock_guard lock(mutex_);
    in_flight_ = false;
    if (ok) {
      counters_.bytes_sent += in_flight_bytes_;
      if (in_flight_frame_) ++counters_.frames_sent;
    } else {
      finishing_ = true;  // the client is gone
    }
    in_flight_bytes_ = 0;
    start_next();
  }
  // Starts a read unless the stream is ending. Under the lock, so Finish cannot slip between.
  void start_read(grpc::ByteBuffer* buf) {
    std::lock_guard lock(mutex_);
    if (!finished_) reactor_->StartRead(buf);
  }
  void end_from_client() {
    std::lock_guard lock(mutex_);
    request_finish(grpc::Status::OK);
  }
  void detach() {
    std::lock_guard lock(mutex_);
    finished_ = finishing_ = true;
    reactor_ = nullptr;
  }

 private:
  static constexpr std::size_t kMaxControl = 64;

  void request_finish(grpc::Status status) {
    if (!finishing_) status_ = std::move(status);
    finishing_ = true;
    pending_.reset();
    control_.clear();
    start_next();
  }

  // Called under the lock: starts the next write, or Finish once nothing is in flight.
  void start_next() {
    if (in_flight_ || finished_) return;
    if (finishing_) {
      finished_ = true;
      reactor_->Finish(status_);
      return;
    }
    if (!control_.empty()) {
      std::string bytes = std::move(control_.front());
      control_.pop_front();
      grpc::Slice slice(bytes.data(), bytes.size());
      write_buf_ = grpc::ByteBuffer(&slice, 1);
      in_flight_bytes_ = bytes.size();
      in_flight_frame_ = false;
    } else if (pending_) {
      OutFrame f = std::move(*pending_);
      pending_.reset();
      // The shared body travels without a copy; this stream's tail is a second message that
      // protobuf merges into the first (same oneof field).
      v1::SubscribeResponse tail_msg;
      v1::Frame* fr = tail_msg.mutable_frame();
      fr->set_previous_tick(previous_tick_);
      fr->set_interest_sequence(f.sequence);
      fr->mutable_counters()->set_frames_sent(counters_.frames_sent);
      fr->mutable_counters()->set_frames_replaced(counters_.frames_replaced);
      fr->mutable_counters()->set_bytes_sent(counters_.bytes_sent);
      std::string tail;
      tail_msg.SerializeToString(&tail);
      auto* holder = new std::shared_ptr<const std::string>(f.body);
      grpc::Slice slices[2] = {
          grpc::Slice(const_cast<char*>((*holder)->data()), (*holder)->size(), release_string, holder),
          grpc::Slice(tail.data(), tail.size())};
      write_buf_ = grpc::ByteBuffer(slices, 2);
      in_flight_bytes_ = f.body->size() + tail.size();
      in_flight_frame_ = true;
      previous_tick_ = f.tick;
    } else {
      return;
    }
    in_flight_ = true;
    reactor_->StartWrite(&write_buf_);
  }

  mutable std::recursive_mutex mutex_;
  grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* reactor_;
  std::string peer_;
  std::deque<std::string> control_;
  std::optional<OutFrame> pending_;
  grpc::ByteBuffer write_buf_;
  bool in_flight_ = false, in_flight_frame_ = false;
  std::size_t in_flight_bytes_ = 0;
  bool finishing_ = false, finished_ = false;
  grpc::Status status_;
  std::uint64_t previous_tick_ = 0;
  SinkCounters counters_;
};

class SubscribeReactor final : public grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer> {
 public:
  SubscribeReactor(Engine& engine, grpc::CallbackServerContext* ctx)
      : engine_(engine), id_(g_next_stream_id++), sink_(std::make_shared<SubscribeSink>(this, ctx->peer())) {
    auto sink = sink_;
    const std::uint64_t id = id_;
    Engine* e = &engine_;
    grpc::ByteBuffer* buf = &read_buf_;
    if (!engine_.post([e, sink, id, buf] {
          if (!e->add_subscriber(id, sink)) {
            sink->finish(Status{kResourceExhausted, "too many subscribers (--max-subscribers " +
                                                        std::to_string(e->options().max_subscribers) + ")"});
            return;
          }
          sink->start_read(buf);
        }))
      Finish(kShuttingDown);
  }

  void OnReadDone(bool ok) override {
    // The client half-closed (no more setting changes): frames go on until it cancels.
    if (!ok) return;
    auto req = std::make_shared<v1::SubscribeRequest>();
    if (!grpc::SerializationTraits<v1::SubscribeRequest>::Deserialize(&read_buf_, req.get()).ok()) {
      sink_->finish(Status{kInvalidArgument, "SubscribeRequest does not parse"});
      return;
    }
    auto sink = sink_;
    const std::uint64_t id = id_;
    Engine* e = &engine_;
    grpc::ByteBuffer* buf = &read_buf_;
    if (!engine_.post([e, sink, id, req, buf] {
          // An invalid first request ends the stream (the engine finishes the sink); later ones
          // are answered with an error ack and reading goes on.
          e->configure_subscriber(id, *req);
          sink->start_read(buf);
        }))
      sink_->finish(Status{kUnavailable, "server shutting down"});
  }
  void OnWriteDone(bool ok) override { sink_->on_write_done(ok); }
  void OnCancel() override { sink_->end_from_client(); }
  void OnDone() override {
    sink_->detach();
    Engine* e = &engine_;
    const std::uint64_t id = id_;
    e->post([e, id] { e->remove_subscriber(id); });
    delete this;
  }

 private:
  Engine& engine_;
  std::uint64_t id_;
  std::shared_ptr<SubscribeSink> sink_;
  grpc::ByteBuffer read_buf_;
};

class StreamService final : public v1::Stream::WithRawCallbackMethod_Subscribe<v1::Stream::Service> {
 public:
  explicit StreamService(Engine& e) : engine_(e) {}
  grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* Subscribe(grpc::CallbackServerContext* ctx) override {
    return new SubscribeReactor(engine_, ctx);
  }

 private:
  Engine& engine_;
};

// ---- Control.StreamEvents -------------------------------------------------------------------

class EventsReactor final : public grpc::ServerWriteReactor<v1::EventBatch>, public EventSink {
 public:
  // Shared ownership: the engine holds the sink side; the reactor releases its share in OnDone.
  static void start(Engine& engine, const v1::StreamEventsRequest* req, std::shared_ptr<EventsReactor> self) {
    self->self_ = self;
    Engine* e = &engine;
    const std::uint64_t id = self->id_;
    std::shared_ptr<EventsReactor> me = self;
    if (!engine.post([e, id, req, me] {
          if (Status s = e->add_event_stream(id, *req, me); !s.ok()) me->finish(s);
        }))
      self->finish(Status{kUnavailable, "server shutting down"});
  }
  explicit EventsReactor(Engine& engine) : engine_(engine), id_(g_next_stream_id++) {}

  void offer(std::shared_ptr<v1::EventBatch> batch) override {
    std::lock_guard lock(mutex_);
    if (finishing_) return;
    if (queue_.size() >= kMaxQueue) {
      ++dropped_;
      return;
    }
    queue_.push_back(std::move(batch));
    next();
  }
  void finish(Status status) override {
    std::lock_guard lock(mutex_);
    if (!finishing_) status_ = to_grpc(status);
    finishing_ = true;
    queue_.clear();
    next();
  }
  void OnWriteDone(bool ok) override {
    std::lock_guard lock(mutex_);
    in_flight_.reset();
    if (!ok) finishing_ = true;
    next();
  }
  void OnCancel() override {
    std::lock_guard lock(mutex_);
    finishing_ = true;
    queue_.clear();
    next();
  }
  void OnDone() override {
    Engine* e = &engine_;
    const std::uint64_t id = id_;
    e->post([e, id] { e->remove_event_stream(id); });
    std::shared_ptr<EventsReactor> me;
    {
      std::lock_guard lock(mutex_);
      me.swap(self_);
    }
    // `me` may be the last owner: this object goes away here, outside the lock.
  }

 private:
  static constexpr std::size_t kMaxQueue = 64;
  void next() {
    if (in_flight_ || finished_) return;
    if (finishing_) {
      finished_ = true;
      Finish(status_);
      return;
    }
    if (queue_.empty()) return;
    in_flight_ = std::move(queue_.front());
    queue_.pop_front();
    in_flight_->set_dropped_batches(dropped_);
    StartWrite(in_flight_.get());
  }
  Engine& engine_;
  std::uint64_t id_;
  std::recursive_mutex mutex_;
  std::deque<std::shared_ptr<v1::EventBatch>> queue_;
  std::shared_ptr<v1::EventBatch> in_flight_;
  std::uint64_t dropped_ = 0;
  bool finishing_ = false, finished_ = false;
  grpc::Status status_;
  std::shared_ptr<EventsReactor> self_;
};

// ---- Control.StreamParameters ---------------------------------------------------------------

class ParametersReactor final : public grpc::ServerBidiReactor<v1::ParameterBatch, v1::ParameterBatchAck> {
 public:
  explicit ParametersReactor(Engine& engine) : engine_(engine) { StartRead(&read_); }

  void OnReadDone(bool ok) override {
    if (!ok) {
      std::lock_guard lock(mutex_);
      read_closed_ = true;
      next();
      return;
    }
    auto batch = std::make_shared<v1::ParameterBatch>(std::move(read_));
    read_.Clear();
    Engine* e = &engine_;
    const bool posted = engine_.post([this, e, batch] {
      std::uint64_t tick = 0;
      const Status s = e->apply_batch(*batch, tick);
      v1::ParameterBatchAck ack;
      ack.set_sequence(batch->sequence());
      ack.set_tick(s.ok() ? tick : e->tick());
      ack.set_code(s.code);
      ack.set_message(s.message);
      std::lock_guard lock(mutex_);
      acks_.push_back(std::move(ack));
      --posted_;
      next();
    });
    std::lock_guard lock(mutex_);
    if (!posted) {
      status_ = kShuttingDown;
      read_closed_ = true;
      next();
      return;
    }
    ++posted_;
    // Read on while the client keeps up with its acks; pause beyond a bounded backlog.
    if (acks_.size() + posted_ < kMaxBacklog) StartRead(&read_);
    else read_paused_ = true;
  }
  void OnWriteDone(bool ok) override {
    std::lock_guard lock(mutex_);
    writing_ = false;
    if (!ok) read_closed_ = true, broken_ = true;
    next();
  }
  void OnDone() override { delete this; }

 private:
  static constexpr std::size_t kMaxBacklog = 256;
  void next() {
    if (writing_ || finished_) return;
    if (!acks_.empty() && !broken_) {
      write_ = std::move(acks_.front());
      acks_.pop_front();
      writing_ = true;
      StartWrite(&write_);
      if (read_paused_ && acks_.size() + posted_ < kMaxBacklog / 2 && !read_closed_) {
        read_paused_ = false;
        StartRead(&read_);
      }
      return;
    }
    if (read_closed_ && posted_ == 0) {
      finished_ = true;
      Finish(status_);
    }
  }
  Engine& engine_;
  std::recursive_mutex mutex_;
  v1::ParameterBatch read_;
  v1::ParameterBatchAck write_;
  std::deque<v1::ParameterBatchAck> acks_;
  std::size_t posted_ = 0;
  bool writing_ = false, read_closed_ = false, read_paused_ = false, finished_ = false, broken_ = false;
  grpc::Status status_;
};

// ---- Control ------------------------------------------------------------------------------------

class ControlService final : public v1::Control::CallbackService {
 public:
  explicit ControlService(Engine& e) : engine_(e) {}

  // Runs fn on the tick thread and finishes the call with its status.
  template <class Fn>
  grpc::ServerUnaryReactor* run(grpc::CallbackServerContext* ctx, Fn fn) {
    grpc::ServerUnaryReactor* r = ctx->DefaultReactor();
    if (!engine_.post([r, fn] { r->Finish(to_grpc(fn())); })) r->Finish(kShuttingDown);
    return r;
  }

  grpc::ServerUnaryReactor* LoadRig(grpc::CallbackServerContext* ctx, const v1::LoadRigRequest* req, v1::LoadRigResponse* resp) override {
    // File IO and baking on this gRPC thread; only adding the rigs runs at the tick boundary.
    auto rigs = std::make_shared<std::vector<PreparedRig>>();
    const Status s = prepare_rigs(req->path(), engine_.options().rigs, req->metres_per_unit(), *rigs);
    if (!s.ok()) {
      grpc::ServerUnaryReactor* r = ctx->DefaultReactor();
      r->Finish(to_grpc(s));
      return r;
    }
    Engine* e = &engine_;
    return run(ctx, [e, rigs, resp] { return e->add_rigs(*rigs, *resp); });
  }
  grpc::ServerUnaryReactor* ListRigs(grpc::CallbackServerContext* ctx, const v1::ListRigsRequest*, v1::ListRigsResponse* resp) override {
    Engine* e = &engine_;
    return run(ctx, [e, resp] {
      e->list_rigs(*resp);
      return Status{};
    });
  }
  grpc::ServerUnaryReactor* GetRig(grpc::CallbackServerContext* ctx, const v1::GetRigRequest* req, v1::GetRigResponse* resp) override {
    Engine* e = &engine_;
    return run(ctx, [e, req, resp] { return e->get_rig(*req, *resp); });
  }
  grpc::ServerUnaryReactor* CreateUnits(grpc::CallbackServerContext* ctx, const v1::CreateUnitsRequest* req, v1::CreateUnitsResponse* resp) override {
    Engine* e = &engine_;
    return run(ctx, [e, req, resp] { return e->create_units(*req, *resp); });
  }
  grpc::ServerUnaryReactor* DestroyUnits(grpc::CallbackServerContext* ctx, const v1::DestroyUnitsRequest* req, v1::DestroyUnitsResponse* resp) override {
    Engine* e = &engine_;
    return run(ctx, [e, req, resp] { return e->destroy_units(*req, *resp); });
  }
  grpc::ServerUnaryReactor* SetParameters(grpc::CallbackServerContext* ctx, const v1::SetParametersRequest* req, v1::SetParametersResponse* resp) override {
    Engine* e = &engine_;
    return run(ctx, [e, req, resp] {
      std::uint64_t tick = 0;
      Status s = e->set_parameters(*req, tick);
      resp->set_tick(tick);
      return s;
    });
  }
  grpc::ServerUnaryReactor* SetRootTransforms(grpc::CallbackServerContext* ctx, const v1::SetRootTransformsRequest* req, v1::SetRootTransformsResponse* resp) override {
    Engine* e = &engine_;
    return run(ctx, [e, req, resp] {
      std::uint64_t tick = 0;
      Status s = e->set_root_transforms(*req, tick);
      resp->set_tick(tick);
      return s;
    });
  }
  grpc::ServerUnaryReactor* GetDebugView(grpc::CallbackServerContext* ctx, const v1::GetDebugViewRequest* req, v1::GetDebugViewResponse* resp) override {
    Engine* e = &engine_;
    return run(ctx, [e, req, resp] { return e->debug_view(*req, *resp); });
  }
  grpc::ServerUnaryReactor* QueryPose(grpc::CallbackServerContext* ctx, const v1::QueryPoseRequest* req, v1::QueryPoseResponse* resp) override {
    Engine* e = &engine_;
    return run(ctx, [e, req, resp] { return e->query_pose(*req, *resp); });
  }
  grpc::ServerUnaryReactor* GetStats(grpc::CallbackServerContext* ctx, const v1::GetStatsRequest*, v1::GetStatsResponse* resp) override {
    Engine* e = &engine_;
    return run(ctx, [e, resp] {
      e->stats(*resp);
      return Status{};
    });
  }
  grpc::ServerBidiReactor<v1::ParameterBatch, v1::ParameterBatchAck>* StreamParameters(grpc::CallbackServerContext*) override {
    return new ParametersReactor(engine_);
  }
  grpc::ServerWriteReactor<v1::EventBatch>* StreamEvents(grpc::CallbackServerContext*, const v1::StreamEventsRequest* req) override {
    auto r = std::make_shared<EventsReactor>(engine_);
    EventsReactor* raw = r.get();
    EventsReactor::start(engine_, req, std::move(r));
    return raw;
  }

 private:
  Engine& engine_;
};

}  // namespace

struct Server::Impl {
  std::unique_ptr<Engine> engine;
  std::unique_ptr<ControlService> control;
  std::unique_ptr<StreamService> stream;
  std::unique_ptr<grpc::Server> server;
  int port = 0;
  std::string host;
  bool down = false;
};

std::unique_ptr<Server> Server::start(const ServiceOptions& options, std::string& error) {
  if (!validate_options(options, error)) return nullptr;
  std::vector<PreparedRig> rigs;
  if (!options.rigs.empty()) {
    if (Status s = prepare_rigs(options.rigs, "", 0.0f, rigs); !s.ok()) {
      error = "--rigs: " + s.message;
      return nullptr;
    }
  }
  auto impl = std::make_unique<Impl>();
  impl->engine = std::make_unique<Engine>(options);
  if (Status s = impl->engine->start(std::move(rigs)); !s.ok()) {
    error = s.message;
    return nullptr;
  }
  impl->control = std::make_unique<ControlService>(*impl->engine);
  impl->stream = std::make_unique<StreamService>(*impl->engine);
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options.listen, grpc::InsecureServerCredentials(), &impl->port);
  builder.SetMaxReceiveMessageSize(static_cast<int>(std::min<std::uint32_t>(options.max_message_bytes, 0x7fffffff)));
  builder.RegisterService(impl->control.get());
  builder.RegisterService(impl->stream.get());
  impl->server = builder.BuildAndStart();
  if (!impl->server || impl->port == 0) {
    error = "--listen " + options.listen + ": cannot listen there";
    impl->engine->stop();
    return nullptr;
  }
  if (auto* health = impl->server->GetHealthCheckService()) {
    health->SetServingStatus(true);
    health->SetServingStatus("posecast.v1.Control", true);
    health->SetServingStatus("posecast.v1.Stream", true);
  }
  const std::size_t colon = options.listen.rfind(':');
  std::string host = colon == std::string::npos ? options.listen : options.listen.substr(0, colon);
  if (host.empty() || host == "0.0.0.0" || host == "[::]") host = "127.0.0.1";
  impl->host = host;
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Server::~Server() { shutdown(); }
int Server::port() const { return impl_->port; }
std::string Server::address() const { return impl_->host + ":" + std::to_string(impl_->port); }
Engine& Server::engine() { return *impl_->engine; }

void Server::shutdown() {
  if (impl_->down) return;
  impl_->down = true;
  if (auto* health = impl_->server->GetHealthCheckService()) health->SetServingStatus(false);
  impl_->engine->stop();  // streams end with UNAVAILABLE; commands already posted still answer
  impl_->server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
  impl_->server->Wait();
}

}  // namespace posecast::service
