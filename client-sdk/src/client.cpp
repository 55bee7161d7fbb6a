#include "posecast/client/client.h"

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <condition_variable>
#include <map>
#include <mutex>
#include <thread>

#include "posecast/client/server_clock.h"
#include "posecast/v1/control.grpc.pb.h"
#include "posecast/v1/stream.grpc.pb.h"

namespace posecast::client {
namespace pb = ::posecast::v1;

namespace {

pb::PoseFormat to_proto(Format f) {
  switch (f) {
    case Format::kModel: return pb::POSE_FORMAT_MODEL;
    case Format::kLocal: return pb::POSE_FORMAT_LOCAL;
    case Format::kMatrix: return pb::POSE_FORMAT_MATRIX;
  }
  return pb::POSE_FORMAT_UNSPECIFIED;
}

Status grpc_error(const std::string& call, const grpc::Status& s) {
  return Status::error(call + ": gRPC status " + std::to_string(static_cast<int>(s.error_code())) + ": " + s.error_message());
}

void set_deadline(grpc::ClientContext& context, std::chrono::milliseconds timeout) {
  context.set_deadline(std::chrono::system_clock::now() + timeout);
}

double local_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

pb::Vec3* fill(pb::Vec3* v, const float x[3]) {
  v->set_x(x[0]);
  v->set_y(x[1]);
  v->set_z(x[2]);
  return v;
}

void fill_request(const StreamSettings& s, std::uint64_t sequence, pb::SubscribeRequest& r) {
  r.set_sequence(sequence);
  pb::Interest* in = r.mutable_interest();
  in->set_all_units(s.interest.all_units);
  for (UnitId u : s.interest.unit_ids) in->add_unit_ids(u);
  for (const Sphere& sp : s.interest.spheres) {
    pb::Sphere* o = in->add_spheres();
    fill(o->mutable_center(), sp.center);
    o->set_radius(sp.radius);
  }
  for (const Box& b : s.interest.boxes) {
    pb::Box* o = in->add_boxes();
    fill(o->mutable_min(), b.min);
    fill(o->mutable_max(), b.max);
  }
  r.set_rate_hz(s.rate_hz);
  r.set_format(to_proto(s.format));
  r.set_max_error_mm(s.max_error_mm);
}

Status rig_from_proto(const pb::RigInfo& in, RigInfo& out) {
  RigInfo rig;
  rig.id = in.summary().rig_id();
  rig.name = in.summary().name();
  rig.metres_per_unit = in.summary().metres_per_unit();
  const std::string where = "GetRig: rig \"" + rig.name + "\": ";
  for (int j = 0; j < in.joints_size(); ++j) {
    const pb::Joint& joint = in.joints(j);
    rig.joint_names.push_back(joint.name());
    if (joint.parent() < -1) return Status::error(where + "joints[" + std::to_string(j) + "].parent is " + std::to_string(joint.parent()));
    rig.parents.push_back(joint.parent() == -1 ? codec::kNoParent : static_cast<std::uint32_t>(joint.parent()));
    if (joint.inverse_bind_size() != 12)
      return Status::error(where + "joints[" + std::to_string(j) + "].inverse_bind has " +
                           std::to_string(joint.inverse_bind_size()) + " floats, not 12");
    Mat34 m;
    for (int k = 0; k < 12; ++k) m.m[k] = joint.inverse_bind(k);
    rig.inverse_bind.push_back(m);
  }
  if (Status s = validate_rig(rig); !s.ok()) return Status::error("GetRig: " + s.message);
  out = std::move(rig);
  return {};
}

Status get_rig_call(pb::Control::Stub& control, std::chrono::milliseconds timeout, const pb::RigRef& ref, RigInfo& out) {
  pb::GetRigRequest request;
  *request.mutable_rig() = ref;
  pb::GetRigResponse response;
  grpc::ClientContext context;
  set_deadline(context, timeout);
  const grpc::Status s = control.GetRig(&context, request, &response);
  if (!s.ok()) return grpc_error("GetRig", s);
  return rig_from_proto(response.rig(), out);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Subscription
// ---------------------------------------------------------------------------------------------
struct Subscription::Impl {
  Impl(SubscribeOptions opts, std::shared_ptr<grpc::Channel> ch, std::chrono::milliseconds timeout)
      : options(std::move(opts)),
        channel(std::move(ch)),
        control(pb::Control::NewStub(channel)),
        stream(pb::Stream::NewStub(channel)),
        call_timeout(timeout),
        settings(options.settings),
        store(interpolation(options, 1.0 / 30.0)) {}

  static codec::InterpolationOptions interpolation(const SubscribeOptions& o, double tick_seconds) {
    codec::InterpolationOptions i;
    i.tick_seconds = tick_seconds;
    i.delay_s = o.delay_s;
    i.max_extrapolation_s = o.max_extrapolation_s;
    i.capacity = o.frames_kept;
    return i;
  }

  Status start();
  Status write(const StreamSettings& s, std::uint64_t* sequence);
  void run();  // the receive thread
  void on_ack(const pb::SubscribeAck& ack);
  void on_layout(const pb::StreamLayout& layout);
  void on_frame(const pb::Frame& frame, std::size_t bytes);
  void stop();

  SubscribeOptions options;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<pb::Control::Stub> control;
  std::unique_ptr<pb::Stream::Stub> stream;
  std::chrono::milliseconds call_timeout;

  grpc::ClientContext context;
  std::unique_ptr<grpc::ClientReaderWriter<pb::SubscribeRequest, pb::SubscribeResponse>> rw;
  std::mutex write_mutex;             // one writer at a time; guards the fields below it
  bool writes_closed = false;         // the stream ended: no more writes
  std::uint64_t next_sequence = 1;
  StreamSettings settings;            // the settings last sent

  PoseStore store;
  mutable std::mutex mutex;           // guards everything below
  std::condition_variable cv;
  std::map<std::uint64_t, Status> acks;  // answers by request sequence (the latest few)
  bool ended = false;
  bool closing = false;
  Status end_status;
  std::uint64_t last_tick = 0, last_sequence = 0;
  SubscriptionStats stats;
  mutable ServerClock clock;
  double tick_seconds = 1.0 / 30.0;

  double last_resync = -1e300;        // local time of the last resync request (receive thread)

  std::thread reader;
  std::vector<PacketView> views;      // scratch of on_frame
  std::vector<UnitId> removed;
};

Status Subscription::Impl::start() {
  rw = stream->Subscribe(&context);
  if (!rw) return Status::error("Subscribe: could not open the stream");
  std::uint64_t sequence = 0;
  {
    std::lock_guard lock(write_mutex);
    pb::SubscribeRequest request;
    sequence = next_sequence++;
    fill_request(settings, sequence, request);
    if (!rw->Write(request)) writes_closed = true;
  }
  reader = std::thread([this] { run(); });
  return {};
}

Status Subscription::Impl::write(const StreamSettings& s, std::uint64_t* sequence) {
  std::lock_guard lock(write_mutex);
  if (writes_closed) return Status::error("Subscribe: the stream has ended");
  pb::SubscribeRequest request;
  const std::uint64_t seq = next_sequence;
  fill_request(s, seq, request);
  if (!rw->Write(request)) {
    writes_closed = true;
    return Status::error("Subscribe: the stream has ended");
  }
  ++next_sequence;
  settings = s;
  if (sequence) *sequence = seq;
  return {};
}

void Subscription::Impl::on_ack(const pb::SubscribeAck& ack) {
  if (ack.code() == 0 && ack.tick_hz() > 0.0f) {
    const double ts = 1.0 / static_cast<double>(ack.tick_hz());
    bool changed = false;
    {
      std::lock_guard lock(mutex);
      changed = ts != tick_seconds || stats.tick_hz == 0.0;
      tick_seconds = ts;
      stats.tick_hz = ack.tick_hz();
      stats.tick_divisor = std::max<std::uint32_t>(1, ack.tick_divisor());
      stats.subscriber_id = ack.subscriber_id();
      if (changed) clock.reset();
    }
    if (changed) store.set_tick_seconds(ts);
  }
  std::lock_guard lock(mutex);
  acks[ack.sequence()] = ack.code() == 0 ? Status{}
                                         : Status::error("Subscribe: request " + std::to_string(ack.sequence()) +
                                                         ": gRPC status " + std::to_string(ack.code()) + ": " + ack.message());
  while (acks.size() > 64) acks.erase(acks.begin());
  cv.notify_all();
}

void Subscription::Impl::on_layout(const pb::StreamLayout& layout) {
  const std::string& blob = layout.layout();
  Status s = store.set_layout(layout.rig_id(), std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(blob.data()), blob.size()));
  if (s.ok() && options.fetch_rig_metadata && !store.rig(layout.rig_id())) {
    pb::RigRef ref;
    ref.set_id(layout.rig_id());
    auto info = std::make_shared<RigInfo>();
    s = get_rig_call(*control, call_timeout, ref, *info);
    if (s.ok()) s = store.set_rig(layout.rig_id(), std::move(info));
  }
  if (!s.ok()) {
    std::lock_guard lock(mutex);
    stats.last_error = "rig " + std::to_string(layout.rig_id()) + " (\"" + layout.rig_name() + "\"): " + s.message;
  }
}

void Subscription::Impl::on_frame(const pb::Frame& frame, std::size_t bytes) {
  views.clear();
  for (const pb::UnitPacket& p : frame.units()) {
    PacketView v;
    v.unit = p.unit_id();
    v.rig = p.rig_id();
    v.packet = std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(p.packet().data()), p.packet().size());
    v.key = p.key();
    v.root = std::span<const float>(p.root().data(), static_cast<std::size_t>(p.root_size()));
    views.push_back(v);
  }
  removed.assign(frame.removed_unit_ids().begin(), frame.removed_unit_ids().end());
  FrameView view;
  view.tick = frame.tick();
  view.units = views;
  view.removed = removed;
  view.full_key = frame.full_key();
  const FrameResult result = store.apply(view);
  const double arrival = local_seconds();
  FrameEvent event;
  event.tick = frame.tick();
  event.interest_sequence = frame.interest_sequence();
  event.units = static_cast<std::uint32_t>(frame.units_size());
  event.failed = result.failed;
  event.bytes = bytes;
  {
    std::lock_guard lock(mutex);
    clock.observe(static_cast<double>(frame.tick()) * tick_seconds, arrival);
    last_tick = std::max(last_tick, frame.tick());
    last_sequence = std::max(last_sequence, frame.interest_sequence());
    ++stats.frames;
    stats.bytes += bytes;
    stats.packets += result.decoded;
    stats.packets_failed += result.failed;
    if (!result.first_error.empty()) stats.last_error = result.first_error;
    stats.server_frames_replaced = frame.counters().frames_replaced();
    cv.notify_all();
  }
  if (result.failed > 0 && options.resync_interval.count() > 0 &&
      arrival - last_resync >= std::chrono::duration<double>(options.resync_interval).count()) {
    last_resync = arrival;
    StreamSettings current;
    {
      std::lock_guard lock(write_mutex);
      current = settings;
    }
    if (write(current, nullptr).ok()) {
      std::lock_guard lock(mutex);
      ++stats.resyncs;
    }
  }
  if (options.on_frame) options.on_frame(event);
}

void Subscription::Impl::run() {
  pb::SubscribeResponse message;
  while (rw->Read(&message)) {
    switch (message.message_case()) {
      case pb::SubscribeResponse::kAck: on_ack(message.ack()); break;
      case pb::SubscribeResponse::kLayout: on_layout(message.layout()); break;
      case pb::SubscribeResponse::kFrame: on_frame(message.frame(), message.ByteSizeLong()); break;
      default: break;  // a newer server's message: ignored
    }
  }
  {
    std::lock_guard lock(write_mutex);
    writes_closed = true;
  }
  const grpc::Status s = rw->Finish();
  std::lock_guard lock(mutex);
  ended = true;
  end_status = closing || s.ok() ? Status{} : grpc_error("Subscribe", s);
  cv.notify_all();
}

void Subscription::Impl::stop() {
  {
    std::lock_guard lock(mutex);
    if (!reader.joinable()) return;
    closing = true;
  }
  context.TryCancel();
  reader.join();
}

Subscription::Subscription(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Subscription::~Subscription() {
  if (impl_) impl_->stop();
}

Status Subscription::update(const StreamSettings& settings, std::uint64_t* sequence) { return impl_->write(settings, sequence); }

Status Subscription::set_interest(const Interest& interest, std::uint64_t* sequence) {
  StreamSettings s;
  {
    std::lock_guard lock(impl_->write_mutex);
    s = impl_->settings;
  }
  s.interest = interest;
  return update(s, sequence);
}

Status Subscription::wait_for_ack(std::uint64_t sequence, std::chrono::milliseconds timeout) {
  std::unique_lock lock(impl_->mutex);
  impl_->cv.wait_for(lock, timeout, [&] { return impl_->acks.count(sequence) || impl_->ended; });
  const auto it = impl_->acks.find(sequence);
  if (it != impl_->acks.end()) return it->second;
  if (impl_->ended) return impl_->end_status.ok() ? Status::error("Subscribe: the stream has ended") : impl_->end_status;
  return Status::error("Subscribe: no answer to request " + std::to_string(sequence) + " within " +
                       std::to_string(timeout.count()) + " ms");
}

bool Subscription::wait_for_frame(std::uint64_t min_tick, std::chrono::milliseconds timeout, std::uint64_t min_sequence) {
  std::unique_lock lock(impl_->mutex);
  const auto reached = [&] {
    return impl_->stats.frames > 0 && impl_->last_tick >= min_tick && impl_->last_sequence >= min_sequence;
  };
  impl_->cv.wait_for(lock, timeout, [&] { return impl_->ended || reached(); });
  return reached();
}

void Subscription::close() { impl_->stop(); }

bool Subscription::active() const {
  std::lock_guard lock(impl_->mutex);
  return !impl_->ended;
}

Status Subscription::status() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->end_status;
}

const PoseStore& Subscription::poses() const { return impl_->store; }

double Subscription::render_time() const {
  std::lock_guard lock(impl_->mutex);
  if (!impl_->clock.valid()) return 0.0;
  return impl_->clock.now(local_seconds()) - impl_->options.delay_s;
}

double Subscription::tick_seconds() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->tick_seconds;
}

const StreamSettings& Subscription::settings() const { return impl_->settings; }

SubscriptionStats Subscription::stats() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->stats;
}

// ---------------------------------------------------------------------------------------------
// Client
// ---------------------------------------------------------------------------------------------
struct Client::Impl {
  ClientOptions options;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<pb::Control::Stub> control;
};

Client::Client(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Client::~Client() = default;

Status Client::connect(const ClientOptions& options, std::unique_ptr<Client>& out) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options.max_receive_message_bytes);
  auto channel = grpc::CreateCustomChannel(options.address, grpc::InsecureChannelCredentials(), args);
  if (!channel) return Status::error("connect " + options.address + ": could not create a channel");
  if (!channel->WaitForConnected(std::chrono::system_clock::now() + options.connect_timeout))
    return Status::error("connect " + options.address + ": not reachable within " +
                         std::to_string(options.connect_timeout.count()) + " ms");
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->control = pb::Control::NewStub(channel);
  impl->channel = std::move(channel);
  out.reset(new Client(std::move(impl)));
  return {};
}

std::shared_ptr<grpc::Channel> Client::channel() const { return impl_->channel; }

Status Client::list_rigs(std::vector<RigSummary>& out) const {
  pb::ListRigsResponse response;
  grpc::ClientContext context;
  set_deadline(context, impl_->options.call_timeout);
  const grpc::Status s = impl_->control->ListRigs(&context, pb::ListRigsRequest{}, &response);
  if (!s.ok()) return grpc_error("ListRigs", s);
  std::vector<RigSummary> rigs;
  for (const pb::RigSummary& r : response.rigs())
    rigs.push_back(RigSummary{r.rig_id(), r.name(), r.joint_count(), r.unit_count(), r.metres_per_unit()});
  out = std::move(rigs);
  return {};
}

Status Client::get_rig(std::uint32_t rig_id, RigInfo& out) const {
  pb::RigRef ref;
  ref.set_id(rig_id);
  return get_rig_call(*impl_->control, impl_->options.call_timeout, ref, out);
}

Status Client::get_rig(const std::string& name, RigInfo& out) const {
  pb::RigRef ref;
  ref.set_name(name);
  return get_rig_call(*impl_->control, impl_->options.call_timeout, ref, out);
}

Status Client::subscribe(SubscribeOptions options, std::unique_ptr<Subscription>& out) const {
  const auto timeout = options.ack_timeout;
  auto impl = std::make_unique<Subscription::Impl>(std::move(options), impl_->channel, impl_->options.call_timeout);
  if (Status s = impl->start(); !s.ok()) return s;
  std::unique_ptr<Subscription> sub(new Subscription(std::move(impl)));
  if (Status s = sub->wait_for_ack(1, timeout); !s.ok()) return s;  // ~Subscription cancels
  out = std::move(sub);
  return {};
}

}  // namespace posecast::client
