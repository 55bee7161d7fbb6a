// posecastd benchmarks on loopback (printed, never asserted; docs/performance.md):
//   latency   SetParameters -> the client's frame stamped with the response's tick (p50 / p99)
//   capacity  the most subscribers, each with 50 distinct Fox units at 20 Hz, with the tick on time
// Usage: posecast_bench_service [latency|capacity|all] [--units N] [--max-subscribers N] [--backend cpu|vulkan]
// Server and clients share this process and machine (client decoding costs CPU too).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "service/engine.h"
#include "service/server.h"
#include "service/stream_client.h"  // tests/service

using namespace posecast;
using clock_type = std::chrono::steady_clock;

namespace {

std::string g_backend = "cpu";  // --backend

std::unique_ptr<service::Server> start_server(double hz, std::uint32_t units) {
  service::ServiceOptions o;
  o.backend = g_backend;
  o.listen = "127.0.0.1:0";
  o.tick_hz = hz;
  o.demo_units = units;
  // POSECAST_FOX_RIG: where the Fox is when the binary runs outside its checkout.
  const char* env = std::getenv("POSECAST_FOX_RIG");
  o.demo_rig = env ? env : std::string(POSECAST_SOURCE_DIR) + "/assets/fox/rig.json";
  o.max_subscribers = 4096;
  std::string error;
  auto s = service::Server::start(o, error);
  if (!s) std::fprintf(stderr, "server: %s\n", error.c_str());
  return s;
}

v1::GetStatsResponse stats(v1::Control::Stub& c) {
  v1::GetStatsResponse r;
  grpc::ClientContext ctx;
  c.GetStats(&ctx, v1::GetStatsRequest{}, &r);
  return r;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
}

void latency(std::uint32_t world_units) {
  const double hz = 30.0;
  auto server = start_server(hz, world_units);
  if (!server) return;
  auto channel = test::make_channel(server->address());
  auto control = v1::Control::NewStub(channel);
  test::StreamClient client(channel);
  std::mutex m;
  std::map<std::uint64_t, clock_type::time_point> arrival;
  client.keep_poses = false;
  client.on_frame = [&](const test::ReceivedFrame& f) {
    std::lock_guard lock(m);
    arrival[f.tick] = f.received;
  };
  v1::SubscribeRequest req;
  req.set_format(v1::POSE_FORMAT_MODEL);
  for (std::uint32_t u = 0; u < 50; ++u) req.mutable_interest()->add_unit_ids(u);
  client.start(req);
  std::this_thread::sleep_for(std::chrono::seconds(1));
  std::vector<double> ms;
  for (int i = 0; i < 150; ++i) {
    v1::SetParametersRequest sp;
    v1::UnitParameters* u = sp.add_units();
    u->set_unit_id(static_cast<std::uint32_t>(i % 50));
    u->add_values()->set_name("speed");
    u->mutable_values(0)->set_float_value(static_cast<float>(i % 2));
    v1::SetParametersResponse resp;
    grpc::ClientContext ctx;
    const auto t0 = clock_type::now();
    if (!control->SetParameters(&ctx, sp, &resp).ok()) continue;
    const std::uint64_t t = resp.tick();
    for (int k = 0; k < 2000; ++k) {
      {
        std::lock_guard lock(m);
        if (auto it = arrival.find(t); it != arrival.end()) {
          ms.push_back(std::chrono::duration<double, std::milli>(it->second - t0).count());
          break;
        }
      }
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    // Spread the calls over the tick phase.
    std::this_thread::sleep_for(std::chrono::microseconds(7919 + 1000 * (i % 7)));
  }
  const auto st = stats(*control);
  std::printf("latency: SetParameters -> frame of the response tick, %zu samples, %g Hz, %u units in the world, 50 streamed (MODEL)\n",
              ms.size(), hz, world_units);
  std::printf("latency: p50 %.2f ms  p99 %.2f ms  max %.2f ms   (tick work mean %.2f ms, max %.2f ms, late ticks %llu)\n",
              percentile(ms, 0.5), percentile(ms, 0.99), percentile(ms, 1.0), double(st.mean_tick_ms()), double(st.max_tick_ms()),
              static_cast<unsigned long long>(st.late_ticks()));
  client.close();
  server->shutdown();
}

void capacity(std::uint32_t world_units, std::uint32_t max_subs) {
  const double hz = 20.0;  // one frame per tick at 20 Hz
  auto server = start_server(hz, world_units);
  if (!server) return;
  auto channel = test::make_channel(server->address());
  auto control = v1::Control::NewStub(channel);
  std::vector<std::unique_ptr<test::StreamClient>> clients;
  std::printf("capacity: world %u Fox units at %g Hz on the %s backend, each subscriber 50 distinct units (MODEL, explicit ids, 20 Hz)\n", world_units, hz, g_backend.c_str());
  std::printf("capacity: %6s %9s %9s %9s %10s %12s\n", "subs", "tick ms", "max ms", "late/s", "fps/sub", "Mbit/s total");
  for (std::uint32_t target = 8; target <= max_subs; target *= 2) {
    while (clients.size() < target) {
      const std::uint32_t k = static_cast<std::uint32_t>(clients.size());
      v1::SubscribeRequest req;
      req.set_format(v1::POSE_FORMAT_MODEL);
      req.set_rate_hz(20.0f);
      for (std::uint32_t u = 0; u < 50; ++u) req.mutable_interest()->add_unit_ids((k * 50 + u + k / 20) % world_units);
      clients.push_back(std::make_unique<test::StreamClient>(test::make_channel(server->address())));
      clients.back()->keep_poses = false;
      clients.back()->start(req);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // settle (key frames, joins)
    const auto a = stats(*control);
    std::vector<std::size_t> frames0;
    for (auto& c : clients) {
      std::lock_guard lock(c->mutex_);
      frames0.push_back(c->frames.size());
    }
    const auto t0 = clock_type::now();
    std::this_thread::sleep_for(std::chrono::seconds(3));
    const auto b = stats(*control);
    const double secs = std::chrono::duration<double>(clock_type::now() - t0).count();
    std::uint64_t frames = 0, bytes = 0, bytes0 = 0;
    for (std::size_t i = 0; i < clients.size(); ++i) {
      std::lock_guard lock(clients[i]->mutex_);
      frames += clients[i]->frames.size() - frames0[i];
    }
    for (const auto& s : b.subscribers()) bytes += s.bytes_sent();
    for (const auto& s : a.subscribers()) bytes0 += s.bytes_sent();
    const double late = double(b.late_ticks() - a.late_ticks()) / secs;
    const double fps = double(frames) / secs / double(clients.size());
    std::printf("capacity: %6zu %9.2f %9.2f %9.2f %10.2f %12.2f%s (backend %s)\n", clients.size(), double(b.mean_tick_ms()),
                double(b.max_tick_ms()), late, fps, 8.0 * double(bytes - bytes0) / secs / 1e6,
                (double(b.mean_tick_ms()) < 1000.0 / hz && late < 0.2 && fps > 19.0) ? "  on time" : "  LATE",
                b.backend().c_str());
    std::fflush(stdout);
    if (double(b.mean_tick_ms()) > 1000.0 / hz) break;
  }
  for (auto& c : clients) c->close();
  server->shutdown();
}

}  // namespace

int main(int argc, char** argv) {
  std::string what = argc > 1 ? argv[1] : "all";
  std::uint32_t units = 1000, max_subs = 512;
  for (int i = 2; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--units") == 0) units = static_cast<std::uint32_t>(std::stoul(argv[i + 1]));
    if (std::strcmp(argv[i], "--max-subscribers") == 0) max_subs = static_cast<std::uint32_t>(std::stoul(argv[i + 1]));
    if (std::strcmp(argv[i], "--backend") == 0) g_backend = argv[i + 1];
  }
  if (what == "latency" || what == "all") latency(units);
  if (what == "capacity" || what == "all") capacity(units, max_subs);
  return 0;
}
