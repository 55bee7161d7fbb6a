#include "core/asset/clip.h"

#include <cmath>
#include <unordered_set>

#include "core/base/diagnostics.h"

namespace posecast {

namespace {

bool finite_n(const glm::vec4& v, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}
// Tangents may be +-infinity (K3: a stepped segment), never NaN.
bool no_nan_n(const glm::vec4& v, int n) {
  for (int i = 0; i < n; ++i)
    if (std::isnan(v[i])) return false;
  return true;
}

void validate_channel(const Channel& ch, int components, const std::string& file, const std::string& loc,
                      Diagnostics& diag) {
  for (std::size_t k = 0; k < ch.keys.size(); ++k) {
    const Key& key = ch.keys[k];
    const std::string kl = loc + ".keys[" + std::to_string(k) + "]";
    if (!std::isfinite(key.time)) {
      diag.error(file, kl, "key time is not finite");
    } else if (k > 0 && std::isfinite(ch.keys[k - 1].time) && key.time < ch.keys[k - 1].time) {
      diag.error(file, kl,
                 "key time " + std::to_string(key.time) + " is before the previous key's " +
                     std::to_string(ch.keys[k - 1].time) + " (keys must be sorted)");
    }
    if (!finite_n(key.value, components)) diag.error(file, kl, "key value has a non-finite component");
    if (ch.interpolation == Interpolation::kHermite) {
      if (!no_nan_n(key.in_tangent, components) || !no_nan_n(key.out_tangent, components))
        diag.error(file, kl, "key tangent is NaN");
      if (key.weighted_mode > 3) diag.error(file, kl, "weighted_mode " + std::to_string(key.weighted_mode) + " is not 0..3");
      if (key.weighted_mode != 0 && (!finite_n(key.in_weight, components) || !finite_n(key.out_weight, components)))
        diag.error(file, kl, "key weight has a non-finite component");
    }
  }
}

}  // namespace

bool validate_clip(const Clip& c, const std::string& file, const std::string& location, Diagnostics& diag) {
  const std::size_t before = diag.error_count();
  const std::string where = location.empty() ? "clip '" + c.name + "'" : location;
  if (c.name.empty()) diag.error(file, where, "clip has an empty name");
  if (!std::isfinite(c.start_time)) diag.error(file, where, "start_time is not finite");
  if (!std::isfinite(c.duration) || c.duration < 0.0f)
    diag.error(file, where, "duration " + std::to_string(c.duration) + " must be finite and >= 0");
  if (!std::isfinite(c.sample_rate) || c.sample_rate <= 0.0f)
    diag.error(file, where, "sample_rate " + std::to_string(c.sample_rate) + " must be finite and > 0");
  if (!std::isfinite(c.cycle_offset)) diag.error(file, where, "cycle_offset is not finite");
  if (!std::isfinite(c.additive_reference_time)) diag.error(file, where, "additive_reference_time is not finite");

  std::unordered_set<std::string> names;
  for (std::size_t t = 0; t < c.tracks.size(); ++t) {
    const JointTrack& tr = c.tracks[t];
    const std::string tl = where + ".tracks[" + std::to_string(t) + "]";
    if (tr.joint_name.empty()) diag.error(file, tl, "track has an empty joint name");
    else if (!names.insert(tr.joint_name).second)
      diag.error(file, tl, "a second track for joint '" + tr.joint_name + "'");
    validate_channel(tr.translation, 3, file, tl + ".translation", diag);
    validate_channel(tr.rotation, 4, file, tl + ".rotation", diag);
    validate_channel(tr.scale, 3, file, tl + ".scale", diag);
  }
  names.clear();
  for (std::size_t f = 0; f < c.float_curves.size(); ++f) {
    const FloatCurve& fc = c.float_curves[f];
    const std::string fl = where + ".float_curves[" + std::to_string(f) + "]";
    if (fc.name.empty()) diag.error(file, fl, "float curve has an empty name");
    else if (!names.insert(fc.name).second) diag.error(file, fl, "a second float curve named '" + fc.name + "'");
    validate_channel(fc.curve, 1, file, fl, diag);
  }
  const float end = c.start_time + c.duration;
  for (std::size_t e = 0; e < c.events.size(); ++e) {
    const AnimationEvent& ev = c.events[e];
    const std::string el = where + ".events[" + std::to_string(e) + "]";
    if (ev.name.empty()) diag.error(file, el, "event has an empty function name");
    if (!std::isfinite(ev.time)) {
      diag.error(file, el, "event time is not finite");
      continue;
    }
    if (ev.time < c.start_time || ev.time > end)
      diag.error(file, el,
                 "event time " + std::to_string(ev.time) + " is outside the clip [" + std::to_string(c.start_time) +
                     ", " + std::to_string(end) + "]");
    if (e > 0 && std::isfinite(c.events[e - 1].time) && ev.time < c.events[e - 1].time)
      diag.error(file, el, "events must be sorted by time");
    if (ev.float_value && !std::isfinite(*ev.float_value)) diag.error(file, el, "event float payload is not finite");
  }
  return diag.error_count() == before;
}

}  // namespace posecast
