// print_poses: subscribes to a posecastd stream and prints each unit's interpolated pose — the
// root and the first joints' model-space transforms — twice a second, at the render time.
//
//   print_poses [--address host:port] [--format model|local|matrix] [--all | --units 1,2,3 |
//               --sphere x,y,z,r] [--rate hz] [--seconds s] [--joints n]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "posecast/client/client.h"

namespace pc = posecast::client;

namespace {

int usage(const char* argv0, int code) {
  std::fprintf(code ? stderr : stdout,
               "usage: %s [--address host:port] [--format model|local|matrix]\n"
               "          [--all | --units 1,2,3 | --sphere x,y,z,r] [--rate hz] [--seconds s] [--joints n]\n",
               argv0);
  return code;
}

std::vector<float> numbers(const std::string& list) {
  std::vector<float> out;
  std::size_t start = 0;
  while (start <= list.size()) {
    const std::size_t comma = list.find(',', start);
    const std::string item = list.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (!item.empty()) out.push_back(std::strtof(item.c_str(), nullptr));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  pc::ClientOptions client_options;
  pc::SubscribeOptions options;
  options.settings.interest.all_units = true;
  double seconds = 5.0;
  std::size_t joints = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--help" || arg == "-h") return usage(argv[0], 0);
    if (arg == "--all") {
      options.settings.interest.all_units = true;
      continue;
    }
    if (!has_value) return usage(argv[0], 2);
    const std::string value = argv[++i];
    if (arg == "--address") {
      client_options.address = value;
    } else if (arg == "--format") {
      if (value == "model") options.settings.format = pc::Format::kModel;
      else if (value == "local") options.settings.format = pc::Format::kLocal;
      else if (value == "matrix") options.settings.format = pc::Format::kMatrix;
      else return usage(argv[0], 2);
    } else if (arg == "--units") {
      options.settings.interest.all_units = false;
      for (float id : numbers(value)) options.settings.interest.unit_ids.push_back(static_cast<pc::UnitId>(id));
    } else if (arg == "--sphere") {
      const std::vector<float> v = numbers(value);
      if (v.size() != 4) return usage(argv[0], 2);
      options.settings.interest.all_units = false;
      options.settings.interest.spheres.push_back(pc::Sphere{{v[0], v[1], v[2]}, v[3]});
    } else if (arg == "--rate") {
      options.settings.rate_hz = std::strtof(value.c_str(), nullptr);
    } else if (arg == "--seconds") {
      seconds = std::strtod(value.c_str(), nullptr);
    } else if (arg == "--joints") {
      joints = static_cast<std::size_t>(std::strtoul(value.c_str(), nullptr, 10));
    } else {
      return usage(argv[0], 2);
    }
  }

  std::unique_ptr<pc::Client> client;
  if (pc::Status s = pc::Client::connect(client_options, client); !s.ok()) {
    std::fprintf(stderr, "print_poses: %s\n", s.message.c_str());
    return 1;
  }
  std::unique_ptr<pc::Subscription> sub;
  if (pc::Status s = client->subscribe(options, sub); !s.ok()) {
    std::fprintf(stderr, "print_poses: %s\n", s.message.c_str());
    return 1;
  }
  std::printf("subscribed to %s: %s, tick %.1f Hz\n", client_options.address.c_str(),
              posecast::codec::format_name(options.settings.format), sub->stats().tick_hz);

  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  std::vector<pc::UnitId> units;
  std::vector<pc::Trs> model;
  std::vector<pc::Mat34> skinning;
  while (std::chrono::steady_clock::now() < end && sub->active()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const double t = sub->render_time();
    const pc::PoseStore& poses = sub->poses();
    poses.units(units);
    std::printf("render time %.3f s (newest frame tick %llu), %zu units\n", t,
                static_cast<unsigned long long>(poses.latest_tick()), units.size());
    for (pc::UnitId u : units) {
      const std::uint32_t n = poses.joint_count(u);
      pc::Mat34 root;
      if (!poses.sample_root(u, t, root)) continue;
      std::printf("  unit %u: root (%.3f %.3f %.3f)\n", u, root.m[3], root.m[7], root.m[11]);
      if (options.settings.format == pc::Format::kMatrix) {
        skinning.resize(n);
        if (!poses.sample_skinning(u, t, skinning)) continue;
        for (std::size_t j = 0; j < std::min<std::size_t>(joints, n); ++j) {
          const float* m = skinning[j].m;
          std::printf("    joint %zu skin rows [%.4f %.4f %.4f %.4f] [%.4f %.4f %.4f %.4f] [%.4f %.4f %.4f %.4f]\n", j,
                      m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10], m[11]);
        }
        continue;
      }
      model.resize(n);
      if (!poses.sample_model(u, t, model)) continue;
      for (std::size_t j = 0; j < std::min<std::size_t>(joints, n); ++j) {
        const pc::Trs& x = model[j];
        std::printf("    joint %zu t (%.3f %.3f %.3f) r (%.4f %.4f %.4f %.4f)\n", j, x.t[0], x.t[1], x.t[2], x.r[0], x.r[1],
                    x.r[2], x.r[3]);
      }
    }
  }
  const pc::SubscriptionStats st = sub->stats();
  std::printf("%llu frames, %llu bytes, %llu packets (%llu failed)%s%s\n", static_cast<unsigned long long>(st.frames),
              static_cast<unsigned long long>(st.bytes), static_cast<unsigned long long>(st.packets),
              static_cast<unsigned long long>(st.packets_failed), st.last_error.empty() ? "" : "; last error: ",
              st.last_error.c_str());
  sub->close();
  if (!sub->status().ok()) {
    std::fprintf(stderr, "print_poses: %s\n", sub->status().message.c_str());
    return 1;
  }
  return 0;
}
