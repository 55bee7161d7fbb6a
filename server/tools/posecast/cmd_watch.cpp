// posecast watch <address>: subscribes to a posecastd stream and prints live statistics once a
// second: frames per second, units, bits per joint per update (key and delta packets apart),
// bandwidth, frames the server replaced (latest wins) and decode errors. Every packet is
// decoded with the pose codec, as a client would.
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <sstream>

#include "commands.h"

#if POSECAST_WITH_GRPC
#include <grpcpp/grpcpp.h>

#include "posecast/codec/codec.h"
#include "posecast/v1/stream.grpc.pb.h"
#endif

namespace posecast::tool {

namespace {

struct WatchOptions {
  std::string address;
  std::string format = "MODEL";
  float rate_hz = 0.0f;
  std::vector<std::uint32_t> units;
  std::vector<float> sphere;  // x, y, z, r
  double seconds = 0.0;       // 0: until interrupted
};

#if POSECAST_WITH_GRPC
int run_watch(const WatchOptions& o) {
  v1::SubscribeRequest req;
  req.set_sequence(1);
  req.set_rate_hz(o.rate_hz);
  if (o.format == "MODEL") req.set_format(v1::POSE_FORMAT_MODEL);
  else if (o.format == "LOCAL") req.set_format(v1::POSE_FORMAT_LOCAL);
  else if (o.format == "MATRIX") req.set_format(v1::POSE_FORMAT_MATRIX);
  else {
    std::fprintf(stderr, "watch: --format must be MODEL, LOCAL or MATRIX\n");
    return 2;
  }
  for (std::uint32_t u : o.units) req.mutable_interest()->add_unit_ids(u);
  if (o.sphere.size() == 4) {
    v1::Sphere* s = req.mutable_interest()->add_spheres();
    s->mutable_center()->set_x(o.sphere[0]);
    s->mutable_center()->set_y(o.sphere[1]);
    s->mutable_center()->set_z(o.sphere[2]);
    s->set_radius(o.sphere[3]);
  } else if (!o.sphere.empty()) {
    std::fprintf(stderr, "watch: --sphere takes x,y,z,r\n");
    return 2;
  }
  if (o.units.empty() && o.sphere.empty()) req.mutable_interest()->set_all_units(true);

  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(-1);
  auto channel = grpc::CreateCustomChannel(o.address, grpc::InsecureChannelCredentials(), args);
  auto stub = v1::Stream::NewStub(channel);
  grpc::ClientContext ctx;
  auto stream = stub->Subscribe(&ctx);
  if (!stream->Write(req)) {
    std::fprintf(stderr, "watch: %s: cannot send the subscription\n", o.address.c_str());
  }
  std::map<std::uint32_t, std::shared_ptr<const codec::StreamLayout>> layouts;
  struct Unit { std::unique_ptr<codec::Decoder> decoder; std::uint32_t rig = 0; };
  std::map<std::uint32_t, Unit> units;
  codec::DecodedPose pose;

  using clock = std::chrono::steady_clock;
  const auto begin = clock::now();
  auto window = begin;
  struct Window { std::uint64_t frames = 0, units = 0, bytes = 0, key_bits = 0, key_joints = 0, delta_bits = 0, delta_joints = 0; };
  Window w;
  std::uint64_t errors = 0, last_tick = 0, replaced = 0, gaps = 0;
  std::size_t last_units = 0;
  v1::SubscribeResponse msg;
  std::printf("watch: %s, %s%s\n", o.address.c_str(), o.format.c_str(), o.rate_hz > 0 ? (" at " + std::to_string(o.rate_hz) + " Hz").c_str() : "");
  while (stream->Read(&msg)) {
    if (msg.has_ack()) {
      if (msg.ack().code() != 0) std::printf("watch: subscription refused: %s\n", msg.ack().message().c_str());
      else std::printf("watch: subscribed as %llu, server at %.4g Hz, a frame every %u tick(s)\n",
                       static_cast<unsigned long long>(msg.ack().subscriber_id()), double(msg.ack().tick_hz()), msg.ack().tick_divisor());
    }
    if (msg.has_layout()) {
      auto l = std::make_shared<codec::StreamLayout>();
      const std::string& b = msg.layout().layout();
      if (codec::parse_layout({reinterpret_cast<const std::uint8_t*>(b.data()), b.size()}, *l).ok()) layouts[msg.layout().rig_id()] = l;
      else ++errors;
    }
    if (msg.has_frame()) {
      const v1::Frame& f = msg.frame();
      if (f.full_key()) {
        std::map<std::uint32_t, Unit> kept;
        for (const auto& p : f.units())
          if (auto it = units.find(p.unit_id()); it != units.end()) kept.emplace(it->first, std::move(it->second));
        units.swap(kept);
      }
      for (std::uint32_t u : f.removed_unit_ids()) units.erase(u);
      for (const v1::UnitPacket& p : f.units()) {
        Unit& u = units[p.unit_id()];
        auto l = layouts.find(p.rig_id());
        if (l == layouts.end()) {
          ++errors;
          continue;
        }
        if (!u.decoder || u.rig != p.rig_id()) u.decoder = std::make_unique<codec::Decoder>(l->second);
        u.rig = p.rig_id();
        if (!u.decoder->decode(f.tick(), {reinterpret_cast<const std::uint8_t*>(p.packet().data()), p.packet().size()}, pose).ok()) ++errors;
        const std::uint64_t bits = 8 * p.packet().size();
        const std::uint64_t joints = l->second->joint_count();
        if (p.key()) w.key_bits += bits, w.key_joints += joints;
        else w.delta_bits += bits, w.delta_joints += joints;
      }
      ++w.frames;
      w.units += static_cast<std::uint64_t>(f.units_size());
      w.bytes += msg.ByteSizeLong();
      if (last_tick != 0 && f.previous_tick() != last_tick) ++gaps;
      last_tick = f.tick();
      replaced = f.counters().frames_replaced();
      last_units = static_cast<std::size_t>(f.units_size());
    }
    const auto now = clock::now();
    const double dt = std::chrono::duration<double>(now - window).count();
    if (dt >= 1.0) {
      const double all_joints = double(w.key_joints + w.delta_joints);
      std::printf("t=%5.1fs tick=%llu fps=%5.1f units=%zu kbit/s=%8.1f bits/joint=%5.2f (key %5.2f, delta %5.2f) replaced=%llu gaps=%llu errors=%llu\n",
                  std::chrono::duration<double>(now - begin).count(), static_cast<unsigned long long>(last_tick), double(w.frames) / dt,
                  last_units, 8.0 * double(w.bytes) / dt / 1000.0,
                  all_joints > 0 ? double(w.key_bits + w.delta_bits) / all_joints : 0.0,
                  w.key_joints ? double(w.key_bits) / double(w.key_joints) : 0.0,
                  w.delta_joints ? double(w.delta_bits) / double(w.delta_joints) : 0.0, static_cast<unsigned long long>(replaced),
                  static_cast<unsigned long long>(gaps), static_cast<unsigned long long>(errors));
      std::fflush(stdout);
      w = Window{};
      window = now;
    }
    if (o.seconds > 0 && std::chrono::duration<double>(now - begin).count() >= o.seconds) {
      ctx.TryCancel();
      break;
    }
  }
  const grpc::Status s = stream->Finish();
  if (!s.ok() && s.error_code() != grpc::StatusCode::CANCELLED) {
    std::fprintf(stderr, "watch: %s: %s\n", o.address.c_str(), s.error_message().c_str());
    return 1;
  }
  return errors == 0 ? 0 : 1;
}
#else
int run_watch(const WatchOptions&) {
  std::fprintf(stderr, "watch: this posecast was built without gRPC (POSECAST_WITH_GRPC=OFF)\n");
  return 1;
}
#endif

}  // namespace

void add_watch_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<WatchOptions>();
  CLI::App* cmd = app.add_subcommand("watch", "subscribe to a posecastd stream and print live statistics");
  cmd->add_option("address", o->address, "server address, e.g. localhost:50051")->required();
  cmd->add_option("--format", o->format, "MODEL, LOCAL or MATRIX");
  cmd->add_option("--rate", o->rate_hz, "frames per second (0: every tick)");
  cmd->add_option("--units", o->units, "explicit unit ids (default: all units)")->delimiter(',');
  cmd->add_option("--sphere", o->sphere, "x,y,z,r: units whose root is inside")->delimiter(',');
  cmd->add_option("--seconds", o->seconds, "stop after S seconds (0: run until interrupted)");
  cmd->callback([o, &exit_code] { exit_code = run_watch(*o); });
}

}  // namespace posecast::tool
