#include "core/scenario/parameter_script.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

namespace posecast {

namespace {

using nlohmann::json;

// splitmix64: tiny, fast and good enough to decorrelate units.
std::uint64_t next_u64(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
float next_unit(std::uint64_t& s) { return static_cast<float>(next_u64(s) >> 40) * (1.0f / 16777216.0f); }

bool parse_value(const json& v, const baked::BakedParameter& p, ParameterValue& out) {
  switch (p.type) {
    case baked::PARAM_FLOAT:
      if (!v.is_number()) return false;
      out = ParameterValue::from_float(v.get<float>());
      return std::isfinite(out.f);
    case baked::PARAM_INT:
      if (!v.is_number_integer()) return false;
      out = ParameterValue::from_int(v.get<std::int32_t>());
      return true;
    case baked::PARAM_BOOL:
    case baked::PARAM_TRIGGER:
      if (!v.is_boolean()) return false;
      out = ParameterValue::from_bool(v.get<bool>());
      return true;
    default:
      return false;
  }
}

const char* type_name(std::uint32_t type) {
  switch (type) {
    case baked::PARAM_FLOAT: return "float";
    case baked::PARAM_INT: return "int";
    case baked::PARAM_BOOL: return "bool";
    case baked::PARAM_TRIGGER: return "trigger";
    default: return "unknown";
  }
}

}  // namespace

ParameterScript ParameterScript::default_for(const BakedRig& rig, std::uint64_t seed) {
  ParameterScript s;
  WanderSpec w;
  w.seed = seed;
  for (std::uint32_t i = 0; i < rig.parameters.size(); ++i) {
    if (rig.parameters[i].type == baked::PARAM_FLOAT) w.floats.push_back({i, 0.0f, 1.0f});
    if (rig.parameters[i].type == baked::PARAM_TRIGGER) w.triggers.push_back({i, 0.05f});
  }
  s.wander = w;
  return s;
}

bool parse_parameter_script(const std::string& text, const std::string& file, const BakedRig& rig,
                            ParameterScript& out, Diagnostics& diag) {
  Diagnostics local;
  json doc = json::parse(text, nullptr, false);
  if (doc.is_discarded() || !doc.is_object()) {
    diag.error(file, "", "not a JSON object");
    return false;
  }
  ParameterScript script;
  auto param = [&](const std::string& name, const std::string& where) -> int {
    const int i = rig.find_parameter(name);
    if (i < 0) local.error(file, where, "unknown parameter '" + name + "' (rig '" + rig.name + "')");
    return i;
  };
  for (auto it = doc.begin(); it != doc.end(); ++it)
    if (it.key() != "actions" && it.key() != "wander") local.error(file, "/" + it.key(), "unknown field");

  if (doc.contains("actions")) {
    const json& actions = doc["actions"];
    if (!actions.is_array()) local.error(file, "/actions", "must be an array");
    for (std::size_t i = 0; actions.is_array() && i < actions.size(); ++i) {
      const std::string at = "/actions/" + std::to_string(i);
      const json& a = actions[i];
      if (!a.is_object()) { local.error(file, at, "must be an object"); continue; }
      ScriptAction act;
      if (!a.contains("t") || !a["t"].is_number() || !std::isfinite(a["t"].get<float>()) || a["t"].get<float>() < 0.0f) {
        local.error(file, at + "/t", "needs a finite time >= 0 in seconds");
        continue;
      }
      act.time = a["t"].get<float>();
      if (a.contains("set") == a.contains("trigger")) {
        local.error(file, at, "needs exactly one of \"set\" or \"trigger\"");
        continue;
      }
      if (a.contains("set")) {
        act.kind = ScriptAction::Kind::kSet;
        if (!a["set"].is_object()) { local.error(file, at + "/set", "must be an object"); continue; }
        for (auto v = a["set"].begin(); v != a["set"].end(); ++v) {
          const int p = param(v.key(), at + "/set/" + v.key());
          if (p < 0) continue;
          const baked::BakedParameter& def = rig.parameters[static_cast<std::size_t>(p)];
          ParameterValue value;
          if (def.type == baked::PARAM_TRIGGER) {
            local.error(file, at + "/set/" + v.key(), "is a trigger: use \"trigger\"");
          } else if (!parse_value(v.value(), def, value)) {
            local.error(file, at + "/set/" + v.key(), std::string("needs a finite ") + type_name(def.type) + " value");
          } else {
            act.values.emplace_back(static_cast<std::uint32_t>(p), value);
          }
        }
      } else {
        act.kind = ScriptAction::Kind::kTrigger;
        if (!a["trigger"].is_string()) { local.error(file, at + "/trigger", "must be a parameter name"); continue; }
        const int p = param(a["trigger"].get<std::string>(), at + "/trigger");
        if (p >= 0 && rig.parameters[static_cast<std::size_t>(p)].type != baked::PARAM_TRIGGER)
          local.error(file, at + "/trigger", "'" + a["trigger"].get<std::string>() + "' is not a trigger");
        act.trigger = static_cast<std::uint32_t>(std::max(p, 0));
      }
      if (a.contains("units")) {
        const json& u = a["units"];
        if (u.is_string() && u.get<std::string>() == "all") {
          act.units = ScriptAction::Units::kAll;
        } else if (u.is_array()) {
          act.units = ScriptAction::Units::kList;
          for (const json& x : u) {
            if (!x.is_number_unsigned()) { local.error(file, at + "/units", "unit indices must be integers >= 0"); break; }
            act.unit_list.push_back(x.get<std::uint32_t>());
          }
        } else if (u.is_object() && u.contains("fraction") && u["fraction"].is_number() &&
                   u["fraction"].get<float>() >= 0.0f && u["fraction"].get<float>() <= 1.0f) {
          act.units = ScriptAction::Units::kFraction;
          act.fraction = u["fraction"].get<float>();
        } else {
          local.error(file, at + "/units", "must be \"all\", a list of unit indices or {\"fraction\": 0..1}");
        }
      }
      for (auto f = a.begin(); f != a.end(); ++f)
        if (f.key() != "t" && f.key() != "set" && f.key() != "trigger" && f.key() != "units")
          local.error(file, at + "/" + f.key(), "unknown field");
      script.actions.push_back(std::move(act));
    }
  }
  if (doc.contains("wander")) {
    const json& w = doc["wander"];
    WanderSpec spec;
    if (!w.is_object()) {
      local.error(file, "/wander", "must be an object");
    } else {
      if (w.contains("seed")) {
        if (w["seed"].is_number_unsigned()) spec.seed = w["seed"].get<std::uint64_t>();
        else local.error(file, "/wander/seed", "must be an integer >= 0");
      }
      if (w.contains("interval")) {
        if (w["interval"].is_number() && w["interval"].get<float>() > 0.0f) spec.interval = w["interval"].get<float>();
        else local.error(file, "/wander/interval", "must be a number > 0 (seconds)");
      }
      if (w.contains("floats")) {
        for (auto f = w["floats"].begin(); w["floats"].is_object() && f != w["floats"].end(); ++f) {
          const std::string at = "/wander/floats/" + f.key();
          const int p = param(f.key(), at);
          if (p < 0) continue;
          if (rig.parameters[static_cast<std::size_t>(p)].type != baked::PARAM_FLOAT) {
            local.error(file, at, "is not a float parameter");
            continue;
          }
          const json& r = f.value();
          if (!r.is_array() || r.size() != 2 || !r[0].is_number() || !r[1].is_number() ||
              !(r[0].get<float>() <= r[1].get<float>()) || !std::isfinite(r[0].get<float>()) || !std::isfinite(r[1].get<float>())) {
            local.error(file, at, "must be [lo, hi] with finite lo <= hi");
            continue;
          }
          spec.floats.push_back({static_cast<std::uint32_t>(p), r[0].get<float>(), r[1].get<float>()});
        }
      }
      if (w.contains("triggers")) {
        for (auto t = w["triggers"].begin(); w["triggers"].is_object() && t != w["triggers"].end(); ++t) {
          const std::string at = "/wander/triggers/" + t.key();
          const int p = param(t.key(), at);
          if (p < 0) continue;
          if (rig.parameters[static_cast<std::size_t>(p)].type != baked::PARAM_TRIGGER) {
            local.error(file, at, "is not a trigger");
            continue;
          }
          if (!t.value().is_number() || t.value().get<float>() < 0.0f) {
            local.error(file, at, "must be a rate >= 0 per unit per second");
            continue;
          }
          spec.triggers.push_back({static_cast<std::uint32_t>(p), t.value().get<float>()});
        }
      }
      for (auto f = w.begin(); f != w.end(); ++f)
        if (f.key() != "seed" && f.key() != "interval" && f.key() != "floats" && f.key() != "triggers")
          local.error(file, "/wander/" + f.key(), "unknown field");
    }
    script.wander = spec;
  }
  diag.append(local);
  if (!local.ok()) return false;
  std::stable_sort(script.actions.begin(), script.actions.end(),
                   [](const ScriptAction& a, const ScriptAction& b) { return a.time < b.time; });
  out = std::move(script);
  return true;
}

bool load_parameter_script(const std::string& path, const BakedRig& rig, ParameterScript& out, Diagnostics& diag) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    diag.error(path, "", "cannot open file");
    return false;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_parameter_script(ss.str(), path, rig, out, diag);
}

ScriptPlayer::ScriptPlayer(ParameterScript script, std::vector<UnitId> units)
    : script_(std::move(script)), units_(std::move(units)) {
  if (!script_.wander) return;
  wander_.resize(units_.size());
  for (std::size_t i = 0; i < units_.size(); ++i) {
    UnitWander& w = wander_[i];
    w.rng = script_.wander->seed * 0x100000001B3ull + i;
    w.next_change = 0.0f;
    for (const auto& f : script_.wander->floats) {
      const float v = f.lo + (f.hi - f.lo) * next_unit(w.rng);
      w.current.push_back(v);
      w.target.push_back(v);
    }
  }
}

void ScriptPlayer::apply(World& world, float time) {
  const float dt = std::max(0.0f, time - last_time_);
  last_time_ = time;
  while (next_action_ < script_.actions.size() && script_.actions[next_action_].time <= time) {
    const ScriptAction& a = script_.actions[next_action_++];
    auto each = [&](auto&& fn) {
      switch (a.units) {
        case ScriptAction::Units::kAll:
          for (UnitId u : units_) fn(u);
          break;
        case ScriptAction::Units::kList:
          for (std::uint32_t i : a.unit_list)
            if (i < units_.size()) fn(units_[i]);
          break;
        case ScriptAction::Units::kFraction: {
          const auto n = static_cast<std::size_t>(std::lround(a.fraction * static_cast<float>(units_.size())));
          for (std::size_t i = 0; i < n && i < units_.size(); ++i) fn(units_[i]);
          break;
        }
      }
    };
    if (a.kind == ScriptAction::Kind::kSet) {
      each([&](UnitId u) {
        for (const auto& [p, v] : a.values) world.set_parameter(u, p, v);
      });
    } else {
      each([&](UnitId u) { world.set_parameter(u, a.trigger, ParameterValue::from_bool(true)); });
    }
  }
  if (!script_.wander) return;
  const WanderSpec& spec = *script_.wander;
  for (std::size_t i = 0; i < units_.size(); ++i) {
    UnitWander& w = wander_[i];
    if (time >= w.next_change) {
      for (std::size_t f = 0; f < spec.floats.size(); ++f)
        w.target[f] = spec.floats[f].lo + (spec.floats[f].hi - spec.floats[f].lo) * next_unit(w.rng);
      w.next_change = time + spec.interval * (0.5f + next_unit(w.rng));
    }
    // Ease towards the target so parameters change smoothly, as gameplay code would drive them.
    const float ease = std::min(1.0f, dt * 2.0f);
    for (std::size_t f = 0; f < spec.floats.size(); ++f) {
      w.current[f] += (w.target[f] - w.current[f]) * ease;
      world.set_parameter(units_[i], spec.floats[f].parameter, ParameterValue::from_float(w.current[f]));
    }
    for (const auto& t : spec.triggers)
      if (next_unit(w.rng) < t.per_second * dt) world.set_parameter(units_[i], t.parameter, ParameterValue::from_bool(true));
  }
}

}  // namespace posecast
