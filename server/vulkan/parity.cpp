#include "vulkan/parity.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

namespace posecast::parity {

namespace {

using namespace baked;

struct Checker {
  const Tolerance& tol;
  Divergence d;

  // `what` is a callable giving the description; it runs only on a mismatch (this is per joint
  // and component of every unit and tick).
  template <class What>
  bool floats(float a, float b, std::uint32_t slot, What&& what) {
    if (d.found) return false;
    const bool same = tol.bitwise ? std::memcmp(&a, &b, sizeof a) == 0
                                  : (a == b || std::fabs(a - b) <= tol.float_tol * std::max(1.0f, std::fabs(a)));
    if (same) return true;
    std::ostringstream s;
    s.precision(9);
    s << what() << ": " << a << " vs " << b;
    fail(slot, s.str());
    return false;
  }
  template <class What>
  bool bits(float a, float b, std::uint32_t slot, What&& what) {
    if (d.found) return false;
    if (std::memcmp(&a, &b, sizeof a) == 0) return true;
    std::ostringstream s;
    s.precision(9);
    s << what() << ": " << a << " vs " << b << " (bit for bit)";
    fail(slot, s.str());
    return false;
  }
  template <class What>
  bool words(std::uint32_t a, std::uint32_t b, std::uint32_t slot, What&& what) {
    if (d.found) return false;
    if (a == b) return true;
    fail(slot, what() + ": " + std::to_string(a) + " vs " + std::to_string(b));
    return false;
  }
  template <class What>
  bool near(float a, float b, float bound, std::uint32_t slot, What&& what) {
    if (d.found) return false;
    if (std::fabs(a - b) <= bound) return true;
    std::ostringstream s;
    s.precision(9);
    s << what() << ": " << a << " vs " << b << " (bound " << bound << ")";
    fail(slot, s.str());
    return false;
  }
  void fail(std::uint32_t slot, std::string what) {
    d.found = true;
    d.slot = slot;
    d.what = std::move(what);
  }
};

// fp32 cannot hold 1e-4 m far from the origin (one ulp is 0.03 at 3e5): a translation's bound
// is the tolerance or 8 ulp of the value, whichever is coarser.
float translation_bound(float tol_t, float value) {
  const float v = std::fabs(value);
  return std::max(tol_t, 8.0f * (std::nextafter(v, INFINITY) - v));
}

std::string fired_string(const FiredEvent& e) {
  static const char* kinds[] = {"animation event", "state enter", "state exit"};
  std::ostringstream s;
  s << (e.kind < 3 ? kinds[e.kind] : "?") << " layer " << e.layer << " state " << e.state;
  if (e.kind == FIRED_ANIMATION_EVENT) s << " clip " << e.clip << " event " << e.event_index;
  return s.str();
}

}  // namespace

Divergence compare(const RigInstances& a, const RigInstances& b, const Tolerance& tol) {
  Checker c{tol, {}};
  if (a.rig != b.rig || a.unit_count != b.unit_count) {
    c.fail(0, "different rigs or unit counts");
    return c.d;
  }
  const BakedRig& rig = *a.rig;
  const std::uint32_t lc = a.layer_count(), pc = a.parameter_count(), joints = a.joint_count();
  // Events first: E6 order is units ascending, so the first differing event names its unit.
  const std::size_t ne = std::min(a.fired.size(), b.fired.size());
  for (std::size_t i = 0; i < ne && !c.d.found; ++i) {
    const FiredEvent& x = a.fired[i];
    const FiredEvent& y = b.fired[i];
    if (x.unit != y.unit || x.kind != y.kind || x.layer != y.layer || x.state != y.state || x.clip != y.clip ||
        x.event_index != y.event_index) {
      c.fail(std::min(x.unit, y.unit), "fired event #" + std::to_string(i) + ": " + fired_string(x) + " (unit " +
                                           std::to_string(x.unit) + ") vs " + fired_string(y) + " (unit " +
                                           std::to_string(y.unit) + ")");
      break;
    }
    c.floats(x.weight, y.weight, x.unit, [&] { return "fired event #" + std::to_string(i) + " weight"; });
    c.floats(x.layer_weight, y.layer_weight, x.unit, [&] { return "fired event #" + std::to_string(i) + " layer_weight"; });
  }
  if (!c.d.found && a.fired.size() != b.fired.size()) {
    const auto& longer = a.fired.size() > b.fired.size() ? a.fired : b.fired;
    c.fail(longer[ne].unit, "fired event count " + std::to_string(a.fired.size()) + " vs " +
                                std::to_string(b.fired.size()) + "; first extra: " + fired_string(longer[ne]));
  }
  for (std::uint32_t u = 0; u < a.unit_count && !c.d.found; ++u) {
    for (std::uint32_t p = 0; p < pc; ++p)
      c.words(a.params[std::size_t{u} * pc + p], b.params[std::size_t{u} * pc + p], u,
              [&] { return "parameter " + rig.parameter_names[p] + " bits"; });
    std::uint32_t slot = u * rig.contributors_per_unit;
    for (std::uint32_t l = 0; l < lc && !c.d.found; ++l) {
      const LayerState& x = a.layer_states[std::size_t{u} * lc + l];
      const LayerState& y = b.layer_states[std::size_t{u} * lc + l];
      auto L = [l](const char* field) { return "layer " + std::to_string(l) + " " + field; };
      c.words(x.current_state, y.current_state, u, [&] { return L("current_state"); });
      c.words(x.flags, y.flags, u, [&] { return L("flags"); });
      c.words(x.transition, y.transition, u, [&] { return L("transition"); });
      c.words(x.dst_state, y.dst_state, u, [&] { return L("dst_state"); });
      c.words(x.source_list_owner, y.source_list_owner, u, [&] { return L("source_list_owner"); });
      c.floats(x.tau, y.tau, u, [&] { return L("tau"); });
      c.floats(x.tau_prev, y.tau_prev, u, [&] { return L("tau_prev"); });
      c.floats(x.dst_tau, y.dst_tau, u, [&] { return L("dst_tau"); });
      c.floats(x.dst_tau_prev, y.dst_tau_prev, u, [&] { return L("dst_tau_prev"); });
      c.floats(x.progress, y.progress, u, [&] { return L("progress"); });
      c.floats(x.frozen_duration, y.frozen_duration, u, [&] { return L("frozen_duration"); });
      c.floats(x.weight, y.weight, u, [&] { return L("weight"); });
      const LayerPoseRequest& qx = a.pose_requests[std::size_t{u} * lc + l];
      const LayerPoseRequest& qy = b.pose_requests[std::size_t{u} * lc + l];
      c.words(qx.contributor_count, qy.contributor_count, u, [&] { return L("contributor_count"); });
      c.words(qx.flags, qy.flags, u, [&] { return L("pose request flags"); });
      c.floats(qx.frozen_weight, qy.frozen_weight, u, [&] { return L("frozen_weight"); });
      c.floats(qx.layer_weight, qy.layer_weight, u, [&] { return L("pose request layer_weight"); });
      for (std::uint32_t k = 0; k < qx.contributor_count && k < rig.layers[l].max_contributors && !c.d.found; ++k) {
        const Contributor& cx = a.contributors[slot + k];
        const Contributor& cy = b.contributors[slot + k];
        auto C = [l, k](const char* field) {
          return "layer " + std::to_string(l) + " contributor " + std::to_string(k) + " " + field;
        };
        c.words(cx.clip, cy.clip, u, [&] { return C("clip"); });
        c.words(cx.flags, cy.flags, u, [&] { return C("flags"); });
        c.floats(cx.time, cy.time, u, [&] { return C("time"); });
        c.floats(cx.weight, cy.weight, u, [&] { return C("weight"); });
      }
      slot += rig.layers[l].max_contributors;
    }
    const float tol_t = tol.metres / tol.metres_per_unit;
    for (std::uint32_t j = 0; j < joints && !c.d.found; ++j) {
      const std::size_t at = std::size_t{u} * joints + j;
      auto J = [&rig, j](const char* field, int i) {
        return "joint " + std::to_string(j) + " (" + rig.joint_names[j] + ") " + field + "[" + std::to_string(i) + "]";
      };
      const PoseTransform& x = a.local_poses[at];
      const PoseTransform& y = b.local_poses[at];
      if (tol.exact_poses) {  // D4: the bounds below are then 0 (a zero's sign aside for matrices)
        for (int i = 0; i < 3; ++i) c.bits(x.t[i], y.t[i], u, [&] { return J("local t", i); });
        for (int i = 0; i < 4; ++i) c.bits(x.r[i], y.r[i], u, [&] { return J("local r", i); });
        for (int i = 0; i < 3; ++i) c.bits(x.s[i], y.s[i], u, [&] { return J("local s", i); });
        for (int i = 0; i < 12; ++i) c.near(a.model_poses[at].m[i], b.model_poses[at].m[i], 0.0f, u, [&] { return J("model m", i); });
        for (int i = 0; i < 12; ++i) c.near(a.skinning[at].m[i], b.skinning[at].m[i], 0.0f, u, [&] { return J("skin m", i); });
      }
      for (int i = 0; i < 3; ++i) c.near(x.t[i], y.t[i], translation_bound(tol_t, x.t[i]), u, [&] { return J("local t", i); });
      for (int i = 0; i < 4; ++i) c.near(x.r[i], y.r[i], tol.rotation, u, [&] { return J("local r", i); });
      for (int i = 0; i < 3; ++i) c.near(x.s[i], y.s[i], tol.rotation, u, [&] { return J("local s", i); });
      const Mat3x4& mx = a.model_poses[at];
      const Mat3x4& my = b.model_poses[at];
      for (int i = 0; i < 12; ++i) {
        const float bound = i % 4 == 3 ? translation_bound(tol_t, mx.m[i]) : tol.rotation * std::max(1.0f, std::fabs(mx.m[i]));
        c.near(mx.m[i], my.m[i], bound, u, [&] { return J("model m", i); });
      }
      // skin = model * inverse_bind: the model's bounds propagate through the inverse bind.
      const Mat3x4& ib = rig.inverse_bind[j];
      for (int r = 0; r < 3; ++r) {
        for (int col = 0; col < 4; ++col) {
          const float value = a.skinning[at].m[r * 4 + col];
          float bound = col == 3 ? translation_bound(tol_t, value) : 0.0f;
          for (int k = 0; k < 3; ++k)
            bound += tol.rotation * std::max(1.0f, std::fabs(mx.m[r * 4 + k])) * std::fabs(ib.m[k * 4 + col]);
          bound = std::max(bound, tol.rotation);
          c.near(value, b.skinning[at].m[r * 4 + col], bound, u,
                 [&] { return J("skin m", r * 4 + col); });
        }
      }
    }
    // Float curves (animated properties other than transforms), bounded like rotations.
    const std::size_t floats = rig.float_curve_names.size();
    for (std::size_t i = 0; i < floats && !c.d.found; ++i) {
      const float x = a.float_curves[u * floats + i], y = b.float_curves[u * floats + i];
      c.near(x, y, tol.rotation * std::max(1.0f, std::fabs(x)), u, [&] { return "float curve " + rig.float_curve_names[i]; });
    }
  }
  return c.d;
}

}  // namespace posecast::parity

namespace posecast::parity {

ParameterScript randomized_script(const BakedRig& rig, std::uint32_t units, float seconds, std::uint64_t seed) {
  ParameterScript s;
  WanderSpec w;
  w.seed = seed;
  w.interval = 0.5f;
  std::uint64_t rng = seed * 0x9E3779B97F4A7C15ull + 1;
  auto next = [&rng]() {
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return rng;
  };
  std::vector<std::uint32_t> ints, bools;
  for (std::uint32_t p = 0; p < rig.parameters.size(); ++p) {
    switch (rig.parameters[p].type) {
      case baked::PARAM_FLOAT: w.floats.push_back({p, -0.5f, 2.0f}); break;
      case baked::PARAM_TRIGGER: w.triggers.push_back({p, 0.7f}); break;
      case baked::PARAM_INT: ints.push_back(p); break;
      case baked::PARAM_BOOL: bools.push_back(p); break;
      default: break;
    }
  }
  s.wander = w;
  if (units == 0 || (ints.empty() && bools.empty())) return s;
  for (float t = 0.25f; t < seconds; t += 0.25f) {
    ScriptAction a;
    a.time = t;
    a.kind = ScriptAction::Kind::kSet;
    a.units = ScriptAction::Units::kList;
    for (std::uint32_t u = 0; u < units; ++u)
      if (next() % 5 == 0) a.unit_list.push_back(u);
    for (std::uint32_t p : ints) a.values.push_back({p, ParameterValue::from_int(static_cast<std::int32_t>(next() % 5))});
    for (std::uint32_t p : bools) a.values.push_back({p, ParameterValue::from_bool(next() % 2 == 0)});
    if (!a.unit_list.empty()) s.actions.push_back(std::move(a));
  }
  return s;
}

RunResult run(std::shared_ptr<const BakedRig> rig, const RunOptions& o) {
  RunResult res;
  vk::VulkanBackendOptions bo = o.backend;
  bo.readback = o.sync_every > 0 ? vk::Readback::kEvents : vk::Readback::kEverything;
  std::vector<std::string> log;
  bo.log = [&log](const std::string& line) { log.push_back(line); };
  std::unique_ptr<vk::VulkanBackend> backend;
  if (o.context) {
    backend = vk::VulkanBackend::create(*o.context, bo);
  } else {
    auto created = vk::VulkanBackend::create(bo);
    if (!created.ok()) {
      res.error = created.status().message;
      return res;
    }
    backend = created.take();
  }
  res.device = backend->context().info().name;
  vk::VulkanBackend* vb = backend.get();
  World cpu_world(WorldOptions{1}), gpu_world(WorldOptions{1});
  const RigId a = cpu_world.add_rig(rig), b = gpu_world.add_rig(rig);
  std::vector<UnitId> ua, ub;
  cpu_world.reserve_units(a, o.units);
  gpu_world.reserve_units(b, std::max(o.units, o.room));
  for (std::uint32_t i = 0; i < o.units; ++i) {
    ua.push_back(cpu_world.create_unit(a));
    ub.push_back(gpu_world.create_unit(b));
  }
  if (o.sync_every > 0 && o.units > 0) {
    const std::vector<std::uint32_t> read = {0, o.units / 2, o.units - 1};
    vb->subscribe(0, read);
  }
  gpu_world.set_backend(std::move(backend));
  const float seconds = static_cast<float>(o.ticks) * o.dt + 1.0f;
  ScriptPlayer pa(randomized_script(*rig, o.units, seconds, o.seed), ua);
  ScriptPlayer pb(randomized_script(*rig, o.units, seconds, o.seed), ub);
  for (std::uint64_t t = 0; t < o.ticks; ++t) {
    const float time = static_cast<float>(t) * o.dt;
    pa.apply(cpu_world, time);
    pb.apply(gpu_world, time);
    cpu_world.tick(o.dt);
    gpu_world.tick(o.dt);
    res.ticks_run = t + 1;
    res.state_machine_local_size = vb->state_machine_local_size();
    res.state_machine_builtin_division = vb->state_machine_builtin_division();
    if (vb->fell_back()) {
      res.fell_back = true;
      res.diverged = true;
      res.tick = t;
      res.what = "the Vulkan backend fell back to the CPU: " + vb->fallback_reason();
      return res;
    }
    const RigInstances& ra = cpu_world.data().rigs[0];
    const bool whole = o.sync_every == 0 || t % o.sync_every == o.sync_every - 1;
    if (whole && o.sync_every > 0) gpu_world.sync();
    Divergence d;
    if (whole) {
      d = compare(ra, gpu_world.data().rigs[0], o.tol);
    } else {  // only the events come back between syncs
      RigInstances events_only = ra;
      events_only.fired = gpu_world.data().rigs[0].fired;
      d = compare(ra, events_only, o.tol);
    }
    if (d.found) {
      res.diverged = true;
      res.tick = t;
      res.unit = d.slot;
      res.what = d.what;
      return res;
    }
    for (const baked::FiredEvent& e : ra.fired) {
      ++res.events;
      if (e.kind == baked::FIRED_STATE_ENTER) ++res.state_enters;
      if (e.kind == baked::FIRED_ANIMATION_EVENT) ++res.animation_events;
    }
    for (const baked::LayerPoseRequest& q : ra.pose_requests)
      if (q.flags & baked::LAYER_POSE_CAPTURE_FROZEN) ++res.interruptions;
  }
  return res;
}

}  // namespace posecast::parity
