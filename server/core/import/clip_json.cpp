#include "core/import/clip_json.h"

#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/base/transform.h"
#include "core/import/json_reader.h"

namespace posecast {

namespace {

using nlohmann::json;
namespace json_format = ::posecast::json;  // the shared strict reader's helpers

constexpr int kFormatVersion = 1;

// Tangents may be infinite (Unity's stepped keys, K3); JSON has no infinity, so they are written
// as the strings "inf" / "-inf".
json number(float v) {
  if (std::isinf(v)) return v > 0 ? json("inf") : json("-inf");
  return json(v);
}

json vec(const glm::vec4& v, int n) {
  json a = json::array();
  for (int c = 0; c < n; ++c) a.push_back(number(v[c]));
  return a;
}

const char* interpolation_name(Interpolation i) {
  switch (i) {
    case Interpolation::kStep: return "step";
    case Interpolation::kLinear: return "linear";
    case Interpolation::kHermite: return "hermite";
  }
  return "linear";
}

bool default_weights(const glm::vec4& w, int n) {
  for (int c = 0; c < n; ++c)
    if (w[c] != 1.0f / 3.0f) return false;
  return true;
}

json channel_json(const Channel& ch, int n) {
  json j;
  j["interpolation"] = interpolation_name(ch.interpolation);
  json keys = json::array();
  for (const Key& k : ch.keys) {
    json jk;
    jk["t"] = k.time;
    jk["v"] = vec(k.value, n);
    if (ch.interpolation == Interpolation::kHermite) {
      jk["in"] = vec(k.in_tangent, n);
      jk["out"] = vec(k.out_tangent, n);
    }
    if (k.weighted_mode != 0) jk["weighted"] = k.weighted_mode;
    if (k.weighted_mode != 0 || !default_weights(k.in_weight, n) || !default_weights(k.out_weight, n)) {
      jk["in_weight"] = vec(k.in_weight, n);
      jk["out_weight"] = vec(k.out_weight, n);
    }
    keys.push_back(std::move(jk));
  }
  j["keys"] = std::move(keys);
  return j;
}

// Reading, with errors that name the JSON pointer.
struct Reader {
  const std::string& file;
  Diagnostics& diag;
  bool ok = true;
  void error(const std::string& ptr, const std::string& msg) {
    diag.error(file, ptr, msg);
    ok = false;
  }

  bool get_float(const json& j, const std::string& ptr, float& out, bool allow_inf = false) {
    if (j.is_number()) {
      out = j.get<float>();
      if (!std::isfinite(out)) {
        error(ptr, "number out of float range");
        return false;
      }
      return true;
    }
    if (allow_inf && j.is_string()) {
      const std::string s = j.get<std::string>();
      if (s == "inf") { out = std::numeric_limits<float>::infinity(); return true; }
      if (s == "-inf") { out = -std::numeric_limits<float>::infinity(); return true; }
    }
    error(ptr, allow_inf ? "expected a number, \"inf\" or \"-inf\"" : "expected a number");
    return false;
  }

  void opt_float(const json& obj, const char* key, const std::string& ptr, float& out) {
    if (obj.contains(key)) get_float(obj[key], ptr + "/" + key, out);
  }

  bool get_vec(const json& j, const std::string& ptr, int n, glm::vec4& out, bool allow_inf) {
    if (!j.is_array() || static_cast<int>(j.size()) != n) {
      error(ptr, "expected an array of " + std::to_string(n) + " numbers");
      return false;
    }
    for (int c = 0; c < n; ++c) {
      float v = 0.0f;
      if (!get_float(j[static_cast<std::size_t>(c)], ptr + "/" + std::to_string(c), v, allow_inf)) return false;
      out[c] = v;
    }
    return true;
  }

  bool channel(const json& j, const std::string& ptr, int n, Channel& out) {
    if (!j.is_object()) {
      error(ptr, "expected a channel object {interpolation, keys}");
      return false;
    }
    Channel ch;
    std::string interp = "linear";
    if (j.contains("interpolation")) interp = j["interpolation"].is_string() ? j["interpolation"].get<std::string>() : "";
    if (interp == "step") ch.interpolation = Interpolation::kStep;
    else if (interp == "linear") ch.interpolation = Interpolation::kLinear;
    else if (interp == "hermite") ch.interpolation = Interpolation::kHermite;
    else error(ptr + "/interpolation", "expected \"step\", \"linear\" or \"hermite\"");
    if (!j.contains("keys") || !j["keys"].is_array()) {
      error(ptr + "/keys", "expected an array of keys");
      return false;
    }
    const json& keys = j["keys"];
    for (std::size_t i = 0; i < keys.size(); ++i) {
      const std::string kp = ptr + "/keys/" + std::to_string(i);
      const json& jk = keys[i];
      if (!jk.is_object()) {
        error(kp, "expected a key object");
        continue;
      }
      Key k;
      if (!jk.contains("t") || !jk.contains("v")) {
        error(kp, "a key needs \"t\" and \"v\"");
        continue;
      }
      get_float(jk["t"], kp + "/t", k.time);
      // A rotation key of zero length is no rotation, and nothing can normalize it (K7).
      if (get_vec(jk["v"], kp + "/v", n, k.value, false) && n == 4 && is_zero_quaternion(k.value)) {
        error(kp + "/v", "zero quaternion");
      }
      if (jk.contains("in")) get_vec(jk["in"], kp + "/in", n, k.in_tangent, true);
      if (jk.contains("out")) get_vec(jk["out"], kp + "/out", n, k.out_tangent, true);
      if (jk.contains("weighted")) {
        std::int64_t w = 0;
        if (!json_format::integer_in(jk["weighted"], 0, 3, w)) error(kp + "/weighted", "expected 0..3");
        else k.weighted_mode = static_cast<std::uint8_t>(w);
      }
      if (jk.contains("in_weight")) get_vec(jk["in_weight"], kp + "/in_weight", n, k.in_weight, false);
      if (jk.contains("out_weight")) get_vec(jk["out_weight"], kp + "/out_weight", n, k.out_weight, false);
      if (!ch.keys.empty() && k.time < ch.keys.back().time) error(kp + "/t", "keys must be sorted by time");
      for (int c = 0; c < n; ++c)
        if (std::isnan(k.in_tangent[c]) || std::isnan(k.out_tangent[c])) error(kp, "NaN tangent");
      ch.keys.push_back(k);
    }
    out = std::move(ch);
    return ok;
  }

  void clip(const json& j, const std::string& ptr, Clip& c) {
    if (!j.is_object()) {
      error(ptr, "expected a clip object");
      return;
    }
    if (!j.contains("name") || !j["name"].is_string() || j["name"].get<std::string>().empty()) {
      error(ptr + "/name", "a clip needs a non-empty name");
      return;
    }
    c.name = j["name"].get<std::string>();
    opt_float(j, "start_time", ptr, c.start_time);
    opt_float(j, "duration", ptr, c.duration);
    opt_float(j, "sample_rate", ptr, c.sample_rate);
    opt_float(j, "cycle_offset", ptr, c.cycle_offset);
    if (c.duration < 0.0f) error(ptr + "/duration", "must be >= 0");
    if (!(c.sample_rate > 0.0f)) error(ptr + "/sample_rate", "must be > 0");
    if (j.contains("loop")) {
      if (!j["loop"].is_boolean()) error(ptr + "/loop", "expected true or false");
      else c.loop = j["loop"].get<bool>();
    }
    if (j.contains("source")) {
      if (!j["source"].is_string()) error(ptr + "/source", "expected a string");
      else c.source = j["source"].get<std::string>();
    }
    if (j.contains("additive_reference")) {
      const json& a = j["additive_reference"];
      const std::string ap = ptr + "/additive_reference";
      if (!a.is_object() || !a.contains("clip") || !a["clip"].is_string()) {
        error(ap, "expected {\"clip\": name, \"time\": seconds}");
      } else {
        c.additive_reference_clip = a["clip"].get<std::string>();
        opt_float(a, "time", ap, c.additive_reference_time);
      }
    }
    if (j.contains("tracks")) {
      const json& tracks = j["tracks"];
      if (!tracks.is_array()) error(ptr + "/tracks", "expected an array");
      else {
        std::set<std::string> joints;
        for (std::size_t i = 0; i < tracks.size(); ++i) {
          const std::string tp = ptr + "/tracks/" + std::to_string(i);
          const json& t = tracks[i];
          if (!t.is_object() || !t.contains("joint") || !t["joint"].is_string()) {
            error(tp, "a track needs a \"joint\" name");
            continue;
          }
          JointTrack jt;
          jt.joint_name = t["joint"].get<std::string>();
          if (!joints.insert(jt.joint_name).second) error(tp + "/joint", "duplicate track for joint '" + jt.joint_name + "'");
          if (t.contains("translation")) channel(t["translation"], tp + "/translation", 3, jt.translation);
          if (t.contains("rotation")) channel(t["rotation"], tp + "/rotation", 4, jt.rotation);
          if (t.contains("scale")) channel(t["scale"], tp + "/scale", 3, jt.scale);
          c.tracks.push_back(std::move(jt));
        }
      }
    }
    if (j.contains("float_curves")) {
      const json& fcs = j["float_curves"];
      if (!fcs.is_array()) error(ptr + "/float_curves", "expected an array");
      else {
        std::set<std::string> names;
        for (std::size_t i = 0; i < fcs.size(); ++i) {
          const std::string fp = ptr + "/float_curves/" + std::to_string(i);
          const json& f = fcs[i];
          if (!f.is_object() || !f.contains("name") || !f["name"].is_string() || !f.contains("curve")) {
            error(fp, "a float curve needs \"name\" and \"curve\"");
            continue;
          }
          FloatCurve fc;
          fc.name = f["name"].get<std::string>();
          if (!names.insert(fc.name).second) error(fp + "/name", "duplicate float curve '" + fc.name + "'");
          channel(f["curve"], fp + "/curve", 1, fc.curve);
          c.float_curves.push_back(std::move(fc));
        }
      }
    }
    if (j.contains("events")) {
      const json& evs = j["events"];
      if (!evs.is_array()) error(ptr + "/events", "expected an array");
      else {
        for (std::size_t i = 0; i < evs.size(); ++i) {
          const std::string ep = ptr + "/events/" + std::to_string(i);
          const json& e = evs[i];
          if (!e.is_object() || !e.contains("name") || !e["name"].is_string() || !e.contains("time")) {
            error(ep, "an event needs \"time\" and \"name\"");
            continue;
          }
          AnimationEvent ev;
          get_float(e["time"], ep + "/time", ev.time);
          ev.name = e["name"].get<std::string>();
          if (e.contains("int")) {
            std::int64_t v = 0;
            if (!json_format::integer_in(e["int"], std::numeric_limits<std::int32_t>::min(), std::numeric_limits<std::int32_t>::max(), v))
              error(ep + "/int", "expected a 32-bit integer");
            else ev.int_value = static_cast<std::int32_t>(v);
          }
          if (e.contains("float")) {
            float f = 0.0f;
            if (get_float(e["float"], ep + "/float", f)) ev.float_value = f;
          }
          if (e.contains("string")) {
            if (!e["string"].is_string()) error(ep + "/string", "expected a string");
            else ev.string_value = e["string"].get<std::string>();
          }
          if (!c.events.empty() && ev.time < c.events.back().time) error(ep + "/time", "events must be sorted by time");
          c.events.push_back(std::move(ev));
        }
      }
    }
  }
};

}  // namespace

std::string clips_to_json(const std::vector<Clip>& clips) {
  using nlohmann::json;  // not posecast::json, the strict reader's namespace
  json root;
  root["format"] = "posecast-clips";
  root["version"] = kFormatVersion;
  json arr = json::array();
  for (const Clip& c : clips) {
    json j;
    j["name"] = c.name;
    j["start_time"] = c.start_time;
    j["duration"] = c.duration;
    j["sample_rate"] = c.sample_rate;
    j["loop"] = c.loop;
    j["cycle_offset"] = c.cycle_offset;
    if (c.additive_reference_clip)
      j["additive_reference"] = {{"clip", *c.additive_reference_clip}, {"time", c.additive_reference_time}};
    if (!c.source.empty()) j["source"] = c.source;
    json tracks = json::array();
    for (const JointTrack& t : c.tracks) {
      json jt;
      jt["joint"] = t.joint_name;
      if (!t.translation.empty()) jt["translation"] = channel_json(t.translation, 3);
      if (!t.rotation.empty()) jt["rotation"] = channel_json(t.rotation, 4);
      if (!t.scale.empty()) jt["scale"] = channel_json(t.scale, 3);
      tracks.push_back(std::move(jt));
    }
    j["tracks"] = std::move(tracks);
    json fcs = json::array();
    for (const FloatCurve& f : c.float_curves) fcs.push_back({{"name", f.name}, {"curve", channel_json(f.curve, 1)}});
    j["float_curves"] = std::move(fcs);
    json evs = json::array();
    for (const AnimationEvent& e : c.events) {
      json je;
      je["time"] = e.time;
      je["name"] = e.name;
      if (e.int_value) je["int"] = *e.int_value;
      if (e.float_value) je["float"] = number(*e.float_value);
      if (e.string_value) je["string"] = *e.string_value;
      evs.push_back(std::move(je));
    }
    j["events"] = std::move(evs);
    arr.push_back(std::move(j));
  }
  root["clips"] = std::move(arr);
  return root.dump(1);
}

bool parse_clips_json(const std::string& text, const std::string& file, std::vector<Clip>& out, Diagnostics& diag) {
  using nlohmann::json;  // not posecast::json, the strict reader's namespace
  Diagnostics local;
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    diag.error(file, "byte " + std::to_string(e.byte), std::string("JSON syntax error: ") + e.what());
    return false;
  }
  Reader r{file, local};
  if (!root.is_object()) {
    r.error("", "expected an object {format, version, clips}");
  } else {
    if (!root.contains("format") || !root["format"].is_string() || root["format"].get<std::string>() != "posecast-clips")
      r.error("/format", "expected \"posecast-clips\"");
    std::int64_t version = 0;
    if (!root.contains("version") || !json_format::integer_in(root["version"], kFormatVersion, kFormatVersion, version))
      r.error("/version", "expected version " + std::to_string(kFormatVersion));
    if (!root.contains("clips") || !root["clips"].is_array()) r.error("/clips", "expected an array of clips");
  }
  std::vector<Clip> clips;
  if (r.ok) {
    std::set<std::string> names;
    const json& arr = root["clips"];
    for (std::size_t i = 0; i < arr.size(); ++i) {
      Clip c;
      r.clip(arr[i], "/clips/" + std::to_string(i), c);
      if (!c.name.empty() && !names.insert(c.name).second)
        r.error("/clips/" + std::to_string(i) + "/name", "duplicate clip name '" + c.name + "'");
      clips.push_back(std::move(c));
    }
  }
  diag.append(local);
  if (!local.ok()) return false;
  out = std::move(clips);
  return true;
}

bool load_clips_json(const std::string& path, std::vector<Clip>& out, Diagnostics& diag) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    diag.error(path, "", "cannot read the file");
    return false;
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_clips_json(ss.str(), path, out, diag);
}

}  // namespace posecast
