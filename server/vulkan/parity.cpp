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

  bool floats(float a, float b, std::uint32_t slot, const std::string& what) {
    if (d.found) return false;
    const bool same = tol.bitwise ? std::memcmp(&a, &b, sizeof a) == 0
                                  : (a == b || std::fabs(a - b) <= tol.float_tol * std::max(1.0f, std::fabs(a)));
    if (same) return true;
    std::ostringstream s;
    s.precision(9);
    s << what << ": " << a << " vs " << b;
    fail(slot, s.str());
    return false;
  }
  bool words(std::uint32_t a, std::uint32_t b, std::uint32_t slot, const std::string& what) {
    if (d.found) return false;
    if (a == b) return true;
    fail(slot, what + ": " + std::to_string(a) + " vs " + std::to_string(b));
    return false;
  }
  bool near(float a, float b, float bound, std::uint32_t slot, const std::string& what) {
    if (d.found) return false;
    if (std::fabs(a - b) <= bound) return true;
    std::ostringstream s;
    s.precision(9);
    s << what << ": " << a << " vs " << b << " (bound " << bound << ")";
    fail(slot, s.str());
    return false;
  }
  void fail(std::uint32_t slot, std::string what) {
    d.found = true;
    d.slot = slot;
    d.what = std::move(what);
  }
};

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
    c.floats(x.weight, y.weight, x.unit, "fired event #" + std::to_string(i) + " weight");
    c.floats(x.layer_weight, y.layer_weight, x.unit, "fired event #" + std::to_string(i) + " layer_weight");
  }
  if (!c.d.found && a.fired.size() != b.fired.size()) {
    const auto& longer = a.fired.size() > b.fired.size() ? a.fired : b.fired;
    c.fail(longer[ne].unit, "fired event count " + std::to_string(a.fired.size()) + " vs " +
                                std::to_string(b.fired.size()) + "; first extra: " + fired_string(longer[ne]));
  }
  for (std::uint32_t u = 0; u < a.unit_count && !c.d.found; ++u) {
    for (std::uint32_t p = 0; p < pc; ++p)
      c.words(a.params[std::size_t{u} * pc + p], b.params[std::size_t{u} * pc + p], u,
              "parameter " + rig.parameter_names[p] + " bits");
    std::uint32_t slot = u * rig.contributors_per_unit;
    for (std::uint32_t l = 0; l < lc && !c.d.found; ++l) {
      const LayerState& x = a.layer_states[std::size_t{u} * lc + l];
      const LayerState& y = b.layer_states[std::size_t{u} * lc + l];
      const std::string L = "layer " + std::to_string(l) + " ";
      c.words(x.current_state, y.current_state, u, L + "current_state");
      c.words(x.flags, y.flags, u, L + "flags");
      c.words(x.transition, y.transition, u, L + "transition");
      c.words(x.dst_state, y.dst_state, u, L + "dst_state");
      c.words(x.source_list_owner, y.source_list_owner, u, L + "source_list_owner");
      c.floats(x.tau, y.tau, u, L + "tau");
      c.floats(x.tau_prev, y.tau_prev, u, L + "tau_prev");
      c.floats(x.dst_tau, y.dst_tau, u, L + "dst_tau");
      c.floats(x.dst_tau_prev, y.dst_tau_prev, u, L + "dst_tau_prev");
      c.floats(x.progress, y.progress, u, L + "progress");
      c.floats(x.frozen_duration, y.frozen_duration, u, L + "frozen_duration");
      c.floats(x.weight, y.weight, u, L + "weight");
      const LayerPoseRequest& qx = a.pose_requests[std::size_t{u} * lc + l];
      const LayerPoseRequest& qy = b.pose_requests[std::size_t{u} * lc + l];
      c.words(qx.contributor_count, qy.contributor_count, u, L + "contributor_count");
      c.words(qx.flags, qy.flags, u, L + "pose request flags");
      c.floats(qx.frozen_weight, qy.frozen_weight, u, L + "frozen_weight");
      c.floats(qx.layer_weight, qy.layer_weight, u, L + "pose request layer_weight");
      for (std::uint32_t k = 0; k < qx.contributor_count && k < rig.layers[l].max_contributors && !c.d.found; ++k) {
        const Contributor& cx = a.contributors[slot + k];
        const Contributor& cy = b.contributors[slot + k];
        const std::string C = L + "contributor " + std::to_string(k) + " ";
        c.words(cx.clip, cy.clip, u, C + "clip");
        c.words(cx.flags, cy.flags, u, C + "flags");
        c.floats(cx.time, cy.time, u, C + "time");
        c.floats(cx.weight, cy.weight, u, C + "weight");
      }
      slot += rig.layers[l].max_contributors;
    }
    const float tol_t = tol.metres / tol.metres_per_unit;
    for (std::uint32_t j = 0; j < joints && !c.d.found; ++j) {
      const std::size_t at = std::size_t{u} * joints + j;
      const std::string J = "joint " + std::to_string(j) + " (" + rig.joint_names[j] + ") ";
      const PoseTransform& x = a.local_poses[at];
      const PoseTransform& y = b.local_poses[at];
      for (int i = 0; i < 3; ++i) c.near(x.t[i], y.t[i], tol_t, u, J + "local t[" + std::to_string(i) + "]");
      for (int i = 0; i < 4; ++i) c.near(x.r[i], y.r[i], tol.rotation, u, J + "local r[" + std::to_string(i) + "]");
      for (int i = 0; i < 3; ++i) c.near(x.s[i], y.s[i], tol.rotation, u, J + "local s[" + std::to_string(i) + "]");
      const Mat3x4& mx = a.model_poses[at];
      const Mat3x4& my = b.model_poses[at];
      for (int i = 0; i < 12; ++i) {
        const float bound = i % 4 == 3 ? tol_t : tol.rotation * std::max(1.0f, std::fabs(mx.m[i]));
        c.near(mx.m[i], my.m[i], bound, u, J + "model m[" + std::to_string(i) + "]");
      }
      // skin = model * inverse_bind: the model's bounds propagate through the inverse bind.
      const Mat3x4& ib = rig.inverse_bind[j];
      for (int r = 0; r < 3; ++r) {
        for (int col = 0; col < 4; ++col) {
          float bound = col == 3 ? tol_t : 0.0f;
          for (int k = 0; k < 3; ++k)
            bound += tol.rotation * std::max(1.0f, std::fabs(mx.m[r * 4 + k])) * std::fabs(ib.m[k * 4 + col]);
          bound = std::max(bound, tol.rotation);
          c.near(a.skinning[at].m[r * 4 + col], b.skinning[at].m[r * 4 + col], bound, u,
                 J + "skin m[" + std::to_string(r * 4 + col) + "]");
        }
      }
    }
  }
  return c.d;
}

}  // namespace posecast::parity
