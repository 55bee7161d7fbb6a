#include "service/options.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

namespace posecast::service {

namespace {

// A config value as text plus how to read it, so JSON and YAML share one key table.
struct Reader {
  virtual ~Reader() = default;
  virtual bool has(const std::string& key) const = 0;
  virtual bool get_string(const std::string& key, std::string& v) const = 0;
  virtual bool get_number(const std::string& key, double& v) const = 0;
};

struct JsonReader final : Reader {
  const nlohmann::json& j;
  explicit JsonReader(const nlohmann::json& json) : j(json) {}
  bool has(const std::string& key) const override { return j.contains(key); }
  bool get_string(const std::string& key, std::string& v) const override {
    if (!j[key].is_string()) return false;
    v = j[key].get<std::string>();
    return true;
  }
  bool get_number(const std::string& key, double& v) const override {
    if (!j[key].is_number()) return false;
    v = j[key].get<double>();
    return true;
  }
};

struct YamlReader final : Reader {
  const YAML::Node& n;
  explicit YamlReader(const YAML::Node& node) : n(node) {}
  bool has(const std::string& key) const override { return static_cast<bool>(n[key]); }
  bool get_string(const std::string& key, std::string& v) const override {
    const YAML::Node x = n[key];
    if (!x.IsScalar()) return false;
    v = x.Scalar();
    return true;
  }
  bool get_number(const std::string& key, double& v) const override {
    const YAML::Node x = n[key];
    if (!x.IsScalar()) return false;
    std::istringstream in(x.Scalar());
    in >> v;
    return !in.fail() && in.eof();
  }
};

bool read_all(const Reader& r, const std::string& path, ServiceOptions& o, std::string& error) {
  const auto str = [&](const char* key, std::string& dst) {
    if (!r.has(key)) return true;
    if (r.get_string(key, dst)) return true;
    error = path + ": " + key + ": expected a string";
    return false;
  };
  const auto num = [&](const char* key, auto& dst, double lo, double hi) {
    if (!r.has(key)) return true;
    double v = 0;
    if (!r.get_number(key, v) || !std::isfinite(v) || v < lo || v > hi) {
      std::ostringstream m;
      m << path << ": " << key << ": expected a number in [" << lo << ", " << hi << "]";
      error = m.str();
      return false;
    }
    using T = std::remove_reference_t<decltype(dst)>;
    if constexpr (std::is_integral_v<T>) {
      if (std::floor(v) != v) {
        error = path + ": " + key + ": expected an integer";
        return false;
      }
    }
    dst = static_cast<T>(v);
    return true;
  };
  constexpr double kMaxU32 = 4294967295.0;
  return str("listen", o.listen) && str("rigs", o.rigs) && num("tick_hz", o.tick_hz, 0.1, 1000.0) &&
         str("backend", o.backend) && str("device", o.device) && num("threads", o.threads, 0, 1024) &&
         num("demo", o.demo_units, 0, kMaxU32) && str("demo_rig", o.demo_rig) &&
         num("max_message_bytes", o.max_message_bytes, 1024, kMaxU32) &&
         num("max_units_per_request", o.max_units_per_request, 1, kMaxU32) &&
         num("max_subscribers", o.max_subscribers, 0, kMaxU32) &&
         num("max_event_streams", o.max_event_streams, 0, kMaxU32) &&
         num("history_seconds", o.history_seconds, 0.0, 3600.0) && str("gpu_readback", o.gpu_readback) &&
         str("cpu_poses", o.cpu_poses) && num("gpu_fence_poll_us", o.gpu_fence_poll_us, -1, 100000);
}

const char* const kKeys[] = {"listen", "rigs", "tick_hz", "backend", "device", "threads", "demo", "demo_rig",
                             "max_message_bytes", "max_units_per_request", "max_subscribers",
                             "max_event_streams", "history_seconds", "gpu_readback", "cpu_poses",
                             "gpu_fence_poll_us"};

bool known_key(const std::string& k) {
  for (const char* key : kKeys)
    if (k == key) return true;
  return false;
}

}  // namespace

bool load_config(const std::string& path, ServiceOptions& out, std::string& error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = path + ": cannot open";
    return false;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  const std::size_t first = text.find_first_not_of(" \t\r\n");
  ServiceOptions o = out;
  if (first != std::string::npos && text[first] == '{') {
    nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded() || !j.is_object()) {
      error = path + ": not valid JSON (expected an object)";
      return false;
    }
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (!known_key(it.key())) {
        error = path + ": /" + it.key() + ": unknown option";
        return false;
      }
    }
    if (!read_all(JsonReader(j), path, o, error)) return false;
  } else {
    YAML::Node root;
    try {
      root = YAML::Load(text);
    } catch (const YAML::Exception& e) {
      error = path + ": not valid YAML: " + e.what();
      return false;
    }
    if (!root.IsNull()) {
      if (!root.IsMap()) {
        error = path + ": expected a map of options";
        return false;
      }
      for (auto it = root.begin(); it != root.end(); ++it) {
        const std::string k = it->first.IsScalar() ? it->first.Scalar() : std::string("?");
        if (!known_key(k)) {
          error = path + ": " + k + ": unknown option";
          return false;
        }
      }
      if (!read_all(YamlReader(root), path, o, error)) return false;
    }
  }
  out = o;
  return true;
}

std::string default_demo_rig() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const std::filesystem::path installed = exe.parent_path().parent_path() / "share/posecast/assets/fox/rig.json";
    if (std::filesystem::is_regular_file(installed, ec)) return installed.string();
  }
  return std::string(POSECAST_SOURCE_DIR) + "/assets/fox/rig.json";
}

bool validate_options(const ServiceOptions& o, std::string& error) {
  if (!std::isfinite(o.tick_hz) || o.tick_hz < 0.1 || o.tick_hz > 1000.0) {
    error = "--tick-hz: must be in [0.1, 1000]";
    return false;
  }
  if (o.backend != "cpu" && o.backend != "vulkan") {
    error = "--backend: must be cpu or vulkan, not \"" + o.backend + "\"";
    return false;
  }
  if (o.gpu_readback != "streamed" && o.gpu_readback != "all") {
    error = "--gpu-readback: must be streamed or all, not \"" + o.gpu_readback + "\"";
    return false;
  }
  if (o.cpu_poses != "streamed" && o.cpu_poses != "all") {
    error = "--cpu-poses: must be streamed or all, not \"" + o.cpu_poses + "\"";
    return false;
  }
  if (o.threads > 1024) {
    error = "--threads: must be in [0, 1024] (0: all cores)";
    return false;
  }
  if (o.max_units_per_request == 0) {
    error = "--max-units-per-request: must be at least 1";
    return false;
  }
  if (o.max_message_bytes < 1024) {
    error = "--max-message-bytes: must be at least 1024";
    return false;
  }
  // The config file's range too: 1e30 s from the command line cast out of range to a history of
  // 0 slots (undefined behaviour), and the first tick divided by that size.
  if (!std::isfinite(o.history_seconds) || o.history_seconds < 0.0 || o.history_seconds > 3600.0) {
    error = "--history-seconds: must be in [0, 3600]";
    return false;
  }
  if (o.gpu_fence_poll_us < -1 || o.gpu_fence_poll_us > 100000) {
    error = "--gpu-fence-poll-us: must be in [-1, 100000] (-1: auto)";
    return false;
  }
  if (o.listen.empty()) {
    error = "--listen: empty address";
    return false;
  }
  return true;
}

}  // namespace posecast::service
