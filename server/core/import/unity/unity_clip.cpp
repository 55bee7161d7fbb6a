#include "core/import/unity/unity_clip.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "core/asset/curve_segment.h"
#include "core/import/unity/unity_fields.h"

namespace posecast::unity {

namespace {

using Q = std::array<double, 4>;  // x, y, z, w
constexpr double kPi = 3.14159265358979323846;

Q mul(const Q& a, const Q& b) {
  return {a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
          a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
          a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
          a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2]};
}
Q add(const Q& a, const Q& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]}; }

// Axes in the order they are applied (first = rightmost factor), per m_RotationOrder.
bool order_axes(int order, std::array<int, 3>& axes) {
  switch (order) {
    case 0: axes = {0, 1, 2}; return true;  // XYZ
    case 1: axes = {0, 2, 1}; return true;  // XZY
    case 2: axes = {1, 2, 0}; return true;  // YZX
    case 3: axes = {1, 0, 2}; return true;  // YXZ
    case 4: axes = {2, 0, 1}; return true;  // ZXY: Unity's default, q = qY * qX * qZ
    case 5: axes = {2, 1, 0}; return true;  // ZYX
    default: return false;
  }
}

// q(t) and dq/dt for Euler angles e (degrees) with rates de (degrees per second).
void euler_q(const std::array<double, 3>& e, const std::array<double, 3>& de, const std::array<int, 3>& axes, Q& q,
             Q& dq) {
  Q f[3], df[3];
  for (int i = 0; i < 3; ++i) {
    const int ax = axes[static_cast<std::size_t>(i)];
    const double th = e[static_cast<std::size_t>(ax)] * kPi / 180.0;
    const double dth = de[static_cast<std::size_t>(ax)] * kPi / 180.0;
    Q a{0, 0, 0, std::cos(th / 2)}, da{0, 0, 0, -std::sin(th / 2) * dth / 2};
    a[static_cast<std::size_t>(ax)] = std::sin(th / 2);
    da[static_cast<std::size_t>(ax)] = std::cos(th / 2) * dth / 2;
    f[i] = a;
    df[i] = da;
  }
  // q = f2 * f1 * f0
  q = mul(f[2], mul(f[1], f[0]));
  dq = add(add(mul(df[2], mul(f[1], f[0])), mul(f[2], mul(df[1], f[0]))), mul(f[2], mul(f[1], df[0])));
}

struct ValDer {
  double v = 0.0, d = 0.0;
};

CurveSegment segment(const EulerKey& a, const EulerKey& b, int c) {
  const auto i = static_cast<std::size_t>(c);
  return {a.time,
          b.time,
          a.value[i],
          b.value[i],
          a.out_slope[i],
          b.in_slope[i],
          (a.weighted_mode & 2) ? a.out_weight[i] : kDefaultTangentWeight,
          (b.weighted_mode & 1) ? b.in_weight[i] : kDefaultTangentWeight};
}

bool stepped(const EulerKey& a, const EulerKey& b, int c) { return is_stepped(segment(a, b, c)); }

// Component c of the segment (a, b) at t in [a.time, b.time] (K3-K5), with its time derivative
// (0 at a vertical tangent: the resampling then adds pieces until the error bound holds).
ValDer eval_segment(const EulerKey& a, const EulerKey& b, int c, double t) {
  const CurveSample r = evaluate(segment(a, b, c), t);
  return {r.value, std::isfinite(r.slope) ? r.slope : 0.0};
}

void eval_segment_q(const EulerKey& a, const EulerKey& b, const std::array<int, 3>& axes, double t, Q& q, Q& dq) {
  std::array<double, 3> e{}, de{};
  for (int c = 0; c < 3; ++c) {
    const ValDer vd = eval_segment(a, b, c, t);
    e[static_cast<std::size_t>(c)] = vd.v;
    de[static_cast<std::size_t>(c)] = vd.d;
  }
  euler_q(e, de, axes, q, dq);
}

// K4 on each component of a quaternion, then K7 normalization (what the runtime does).
Q hermite_q(const Q& v0, const Q& out0, const Q& v1, const Q& in1, double dt, double s) {
  Q r{};
  for (std::size_t c = 0; c < 4; ++c) {
    const double m0 = out0[c] * dt, m1 = in1[c] * dt;
    const double ca = 2 * v0[c] + m0 - 2 * v1[c] + m1;
    const double cb = -3 * v0[c] - 2 * m0 + 3 * v1[c] - m1;
    r[c] = ((ca * s + cb) * s + m0) * s + v0[c];
  }
  const double n = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
  if (n < 1e-12) return {0, 0, 0, 1};
  return {r[0] / n, r[1] / n, r[2] / n, r[3] / n};
}

double angle_between(const Q& a, const Q& b) {
  const double na = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3]);
  const double nb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2] + b[3] * b[3]);
  double d = std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]) / (na * nb);
  d = std::min(1.0, d);
  return 2.0 * std::acos(d);
}

glm::vec4 to_vec4(const Q& q) {
  return {static_cast<float>(q[0]), static_cast<float>(q[1]), static_cast<float>(q[2]), static_cast<float>(q[3])};
}

void push_key(std::vector<Key>& out, double t, const Q& q, const glm::vec4& din, const glm::vec4& dout) {
  const float tf = static_cast<float>(t);
  const glm::vec4 v = to_vec4(q);
  if (!out.empty() && out.back().time == tf) {
    const glm::vec4 d = out.back().value - v;
    if (std::max({std::abs(d.x), std::abs(d.y), std::abs(d.z), std::abs(d.w)}) < 1e-7f) {
      out.back().out_tangent = dout;  // continuous: one key, in from the left, out to the right
      return;
    }
  }
  Key k;
  k.time = tf;
  k.value = v;
  k.in_tangent = din;
  k.out_tangent = dout;
  out.push_back(k);
}

}  // namespace

std::array<double, 4> euler_to_quaternion(const std::array<double, 3>& degrees, int order) {
  std::array<int, 3> axes{};
  if (!order_axes(order, axes)) return {0, 0, 0, 1};
  Q q, dq;
  euler_q(degrees, {0, 0, 0}, axes, q, dq);
  return q;
}

double evaluate_euler(const std::vector<EulerKey>& keys, int component, double t) {
  if (keys.empty()) return 0.0;
  const auto c = static_cast<std::size_t>(component);
  if (t < keys.front().time) return keys.front().value[c];
  if (t >= keys.back().time) return keys.back().value[c];
  std::size_t k = 0;
  while (k + 1 < keys.size() && keys[k + 1].time <= t) ++k;  // last key with time <= t (K2)
  return eval_segment(keys[k], keys[k + 1], component, t).v;
}

bool resample_euler(const std::vector<EulerKey>& keys, int order, double max_error_rad, Channel& out,
                    double& achieved) {
  std::array<int, 3> axes{};
  if (!order_axes(order, axes)) return false;
  achieved = 0.0;
  Channel ch;
  ch.interpolation = Interpolation::kHermite;
  const float inf = std::numeric_limits<float>::infinity();
  const glm::vec4 zero(0.0f), step(inf);
  if (keys.size() == 1) {
    Q q, dq;
    euler_q(keys[0].value, {0, 0, 0}, axes, q, dq);
    push_key(ch.keys, keys[0].time, q, zero, zero);
  }
  bool ok = true;
  for (std::size_t k = 0; k + 1 < keys.size(); ++k) {
    const EulerKey& a = keys[k];
    const EulerKey& b = keys[k + 1];
    const double dt = b.time - a.time;
    if (dt <= 0.0) continue;  // jump: the next segment starts with the new value
    if (stepped(a, b, 0) && stepped(a, b, 1) && stepped(a, b, 2)) {
      Q q, dq;
      euler_q(a.value, {0, 0, 0}, axes, q, dq);
      push_key(ch.keys, a.time, q, zero, step);  // K3 carried over: constant until b
      if (k + 2 == keys.size()) {
        euler_q(b.value, {0, 0, 0}, axes, q, dq);
        push_key(ch.keys, b.time, q, zero, zero);
      }
      continue;
    }
    // Double the number of pieces until every piece's Hermite matches the exact rotation.
    std::vector<double> ts;
    std::vector<Q> qs, dqs;
    double seg_err = 0.0;
    for (int n = 1;; n *= 2) {
      ts.assign(static_cast<std::size_t>(n) + 1, 0.0);
      qs.assign(ts.size(), Q{});
      dqs.assign(ts.size(), Q{});
      for (int j = 0; j <= n; ++j) {
        const auto jj = static_cast<std::size_t>(j);
        ts[jj] = j == n ? b.time : a.time + dt * j / n;
        eval_segment_q(a, b, axes, ts[jj], qs[jj], dqs[jj]);
      }
      seg_err = 0.0;
      for (int j = 0; j < n; ++j) {
        const auto jj = static_cast<std::size_t>(j);
        const double h = ts[jj + 1] - ts[jj];
        for (double s : {0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875}) {
          Q exact, dex;
          eval_segment_q(a, b, axes, ts[jj] + h * s, exact, dex);
          seg_err = std::max(seg_err, angle_between(exact, hermite_q(qs[jj], dqs[jj], qs[jj + 1], dqs[jj + 1], h, s)));
        }
      }
      if (seg_err <= max_error_rad) break;
      if (n >= 1024) {
        ok = false;
        break;
      }
    }
    achieved = std::max(achieved, seg_err);
    for (std::size_t j = 0; j < ts.size(); ++j) {
      // Interior samples are smooth: in = out. The first sample's in-tangent belongs to the
      // previous segment (push_key keeps it when values agree).
      push_key(ch.keys, ts[j], qs[j], to_vec4(dqs[j]), to_vec4(dqs[j]));
    }
  }
  if (!ok) return false;
  out = std::move(ch);
  return true;
}

namespace {

struct RawKey {
  float time = 0.0f;
  glm::vec4 value{0.0f}, in{0.0f}, out{0.0f};
  int weighted = 0;
  glm::vec4 in_w{1.0f / 3.0f}, out_w{1.0f / 3.0f};
};

const char* const kComp[4] = {"x", "y", "z", "w"};

glm::vec4 read_vec(FieldReader& r, const YAML::Node& key, const char* name, int n, float def, bool required,
                   const std::string& field) {
  glm::vec4 v(def);
  YAML::Node node = key[name];
  if (!node || node.IsNull()) {
    if (required) r.error(field + "." + name, "missing");
    return v;
  }
  if (n == 1) {
    v.x = r.f32(key, name, def, field + "." + name);
    return v;
  }
  if (!node.IsMap()) {
    r.error(field + "." + name, "expected {x, y, z" + std::string(n == 4 ? ", w}" : "}"));
    return v;
  }
  for (int c = 0; c < n; ++c) {
    if (!node[kComp[c]]) {
      r.error(field + "." + name, std::string("missing component ") + kComp[c]);
      continue;
    }
    v[c] = r.f32(node, kComp[c], def, field + "." + name + "." + kComp[c]);
  }
  return v;
}

bool read_keys(FieldReader& r, const YAML::Node& curve, int n, const std::string& field, std::vector<RawKey>& out) {
  const bool ok_before = r.ok;
  r.ok = true;
  const auto list = r.list(curve, "m_Curve", field + ".m_Curve");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string kf = field + ".m_Curve[" + std::to_string(i) + "]";
    const YAML::Node& k = list[i];
    if (!k.IsMap()) {
      r.error(kf, "expected a keyframe map");
      continue;
    }
    RawKey rk;
    if (!k["time"]) r.error(kf + ".time", "missing");
    rk.time = r.f32(k, "time", 0.0f, kf + ".time");
    rk.value = read_vec(r, k, "value", n, 0.0f, true, kf);
    rk.in = read_vec(r, k, "inSlope", n, 0.0f, false, kf);
    rk.out = read_vec(r, k, "outSlope", n, 0.0f, false, kf);
    rk.weighted = r.i32(k, "weightedMode", 0, kf + ".weightedMode");
    if (rk.weighted < 0 || rk.weighted > 3) r.error(kf + ".weightedMode", "must be 0..3");
    rk.in_w = read_vec(r, k, "inWeight", n, static_cast<float>(kDefaultTangentWeight), false, kf);
    rk.out_w = read_vec(r, k, "outWeight", n, static_cast<float>(kDefaultTangentWeight), false, kf);
    if (!std::isfinite(rk.time)) r.error(kf + ".time", "not finite");
    for (int c = 0; c < n; ++c) {
      if (!std::isfinite(rk.value[c])) r.error(kf + ".value", "not finite");
      if (std::isnan(rk.in[c]) || std::isnan(rk.out[c])) r.error(kf, "NaN slope");
      if (!std::isfinite(rk.in_w[c]) || !std::isfinite(rk.out_w[c])) r.error(kf, "weights not finite");
    }
    if (!out.empty() && rk.time < out.back().time) r.error(kf + ".time", "keys are not sorted by time");
    out.push_back(rk);
  }
  const bool ok = r.ok;
  r.ok = ok_before && ok;
  return ok;
}

Channel to_channel(const std::vector<RawKey>& raw) {
  Channel ch;
  ch.interpolation = Interpolation::kHermite;
  for (const RawKey& rk : raw) {
    Key k;
    k.time = rk.time;
    k.value = rk.value;
    k.in_tangent = rk.in;
    k.out_tangent = rk.out;
    k.weighted_mode = static_cast<std::uint8_t>(rk.weighted);
    k.in_weight = rk.in_w;
    k.out_weight = rk.out_w;
    ch.keys.push_back(k);
  }
  return ch;
}

std::string last_component(const std::string& path) {
  const auto p = path.rfind('/');
  return p == std::string::npos ? path : path.substr(p + 1);
}

}  // namespace

bool read_clip(const Object& o, const std::string& file, const UnityImportOptions& options, ClipReadResult& out,
               Diagnostics& diag) {
  FieldReader r(diag, file, describe(o));
  const YAML::Node& b = o.body;
  ClipReadResult res;
  Clip& clip = res.clip;
  clip.name = r.string(b, "m_Name", "m_Name");
  clip.source = file + " &" + std::to_string(o.file_id);
  if (clip.name.empty()) r.error("m_Name", "a clip needs a name");
  if (r.flag(b, "m_Legacy", false, "m_Legacy"))
    res.ignored.push_back("clip '" + clip.name + "' m_Legacy: legacy (Animation component) clip; the Animator would refuse it, imported anyway");
  const auto compressed = r.list(b, "m_CompressedRotationCurves", "m_CompressedRotationCurves");
  if (r.flag(b, "m_Compressed", false, "m_Compressed") && !compressed.empty())
    r.error("m_CompressedRotationCurves", "compressed rotation curves (m_Compressed: 1) are not supported (K10); "
                                          "disable Anim. Compression or re-save the clip uncompressed");
  else if (!compressed.empty())
    res.ignored.push_back("clip '" + clip.name + "' m_CompressedRotationCurves: ignored (m_Compressed is 0)");
  clip.sample_rate = r.f32(b, "m_SampleRate", 30.0f, "m_SampleRate");
  if (!(clip.sample_rate > 0.0f)) r.error("m_SampleRate", "must be > 0");

  std::map<std::string, std::size_t> track_of_path;   // Unity path -> track index
  std::map<std::string, std::string> path_of_joint;   // joint name -> Unity path
  auto track_for = [&](const std::string& path, const std::string& field) -> JointTrack* {
    if (auto it = track_of_path.find(path); it != track_of_path.end()) return &clip.tracks[it->second];
    const std::string joint = path.empty() ? options.root_joint_name : last_component(path);
    if (auto it = path_of_joint.find(joint); it != path_of_joint.end()) {
      r.error(field, "paths '" + it->second + "' and '" + path + "' both end in joint '" + joint +
                         "'; tracks bind by the last path component");
      return nullptr;
    }
    path_of_joint.emplace(joint, path);
    track_of_path.emplace(path, clip.tracks.size());
    JointTrack t;
    t.joint_name = joint;
    clip.tracks.push_back(t);
    res.track_paths.push_back(path);
    return &clip.tracks.back();
  };

  struct Section {
    const char* key;
    int comps;
    int kind;  // 0 rotation, 1 euler, 2 position, 3 scale
  };
  std::map<std::string, std::string> rotation_source;  // path -> section that set its rotation
  for (const Section& s : {Section{"m_RotationCurves", 4, 0}, Section{"m_EulerCurves", 3, 1},
                           Section{"m_PositionCurves", 3, 2}, Section{"m_ScaleCurves", 3, 3}}) {
    const auto curves = r.list(b, s.key, s.key);
    for (std::size_t i = 0; i < curves.size(); ++i) {
      const std::string field = std::string(s.key) + "[" + std::to_string(i) + "]";
      const YAML::Node& cv = curves[i];
      const std::string path = r.string(cv, "path", field + ".path");
      const YAML::Node curve = cv["curve"];
      if (!curve || !curve.IsMap()) {
        r.error(field + ".curve", "missing curve");
        continue;
      }
      std::vector<RawKey> raw;
      if (!read_keys(r, curve, s.comps, field + ".curve", raw)) continue;
      if (raw.empty()) continue;
      JointTrack* t = track_for(path, field + ".path");
      if (!t) continue;
      Channel* dst = s.kind <= 1 ? &t->rotation : s.kind == 2 ? &t->translation : &t->scale;
      if (!dst->empty()) {
        r.error(field, "path '" + path + "' already has a " +
                           (s.kind <= 1 ? "rotation curve (from " + rotation_source[path] + ")" : std::string("curve")) +
                           " of this kind");
        continue;
      }
      if (s.kind == 1) {
        const int order = r.i32(curve, "m_RotationOrder", 4, field + ".curve.m_RotationOrder");
        std::vector<EulerKey> ek;
        for (const RawKey& rk : raw) {
          EulerKey e;
          e.time = rk.time;
          e.weighted_mode = rk.weighted;
          for (std::size_t c = 0; c < 3; ++c) {
            const auto ci = static_cast<glm::length_t>(c);
            e.value[c] = rk.value[ci];
            e.in_slope[c] = rk.in[ci];
            e.out_slope[c] = rk.out[ci];
            e.in_weight[c] = rk.in_w[ci];
            e.out_weight[c] = rk.out_w[ci];
          }
          ek.push_back(e);
        }
        double err = 0.0;
        std::array<int, 3> axes{};
        if (!order_axes(order, axes)) {
          r.error(field + ".curve.m_RotationOrder", "unknown rotation order " + std::to_string(order) + " (0..5)");
          continue;
        }
        if (!resample_euler(ek, order, options.euler_max_error_rad, *dst, err)) {
          r.error(field, "Euler curve of path '" + path + "' cannot be resampled within " +
                             std::to_string(options.euler_max_error_rad) + " rad");
          continue;
        }
        res.euler_max_error_rad = std::max(res.euler_max_error_rad, err);
      } else {
        *dst = to_channel(raw);
      }
      if (s.kind <= 1) rotation_source[path] = s.key;
    }
  }
  // Float curves: named "path/attribute" ("attribute" for the root object).
  {
    const auto curves = r.list(b, "m_FloatCurves", "m_FloatCurves");
    for (std::size_t i = 0; i < curves.size(); ++i) {
      const std::string field = "m_FloatCurves[" + std::to_string(i) + "]";
      const YAML::Node& cv = curves[i];
      const std::string path = r.string(cv, "path", field + ".path");
      const std::string attr = r.string(cv, "attribute", field + ".attribute");
      if (attr.empty()) {
        r.error(field + ".attribute", "missing");
        continue;
      }
      const YAML::Node curve = cv["curve"];
      if (!curve || !curve.IsMap()) {
        r.error(field + ".curve", "missing curve");
        continue;
      }
      std::vector<RawKey> raw;
      if (!read_keys(r, curve, 1, field + ".curve", raw)) continue;
      FloatCurve fc;
      fc.name = path.empty() ? attr : path + "/" + attr;
      for (const FloatCurve& other : clip.float_curves)
        if (other.name == fc.name) r.error(field, "duplicate float curve '" + fc.name + "'");
      fc.curve = to_channel(raw);
      if (!fc.curve.empty()) clip.float_curves.push_back(std::move(fc));
    }
  }
  if (!r.list(b, "m_PPtrCurves", "m_PPtrCurves").empty())
    res.ignored.push_back("clip '" + clip.name + "' m_PPtrCurves: object-reference curves (sprites, materials) have no meaning on the server");

  // Settings (K9, S7, L5, §16.7).
  YAML::Node st = b["m_AnimationClipSettings"];
  float stop = 0.0f;
  for (const auto& t : clip.tracks)
    for (const Channel* c : {&t.translation, &t.rotation, &t.scale})
      if (!c->empty()) stop = std::max(stop, c->keys.back().time);
  for (const auto& fc : clip.float_curves) stop = std::max(stop, fc.curve.keys.back().time);
  if (st && st.IsMap()) {
    clip.start_time = r.f32(st, "m_StartTime", 0.0f, "m_AnimationClipSettings.m_StartTime");
    stop = r.f32(st, "m_StopTime", stop, "m_AnimationClipSettings.m_StopTime");
    clip.loop = r.flag(st, "m_LoopTime", false, "m_AnimationClipSettings.m_LoopTime");
    clip.cycle_offset = r.f32(st, "m_CycleOffset", 0.0f, "m_AnimationClipSettings.m_CycleOffset");
    res.has_additive_reference =
        r.flag(st, "m_HasAdditiveReferencePose", false, "m_AnimationClipSettings.m_HasAdditiveReferencePose");
    res.additive_reference =
        r.ref(st, "m_AdditiveReferencePoseClip", "m_AnimationClipSettings.m_AdditiveReferencePoseClip");
    clip.additive_reference_time =
        r.f32(st, "m_AdditiveReferencePoseTime", 0.0f, "m_AnimationClipSettings.m_AdditiveReferencePoseTime");
    if (r.flag(st, "m_LoopBlend", false, "m_AnimationClipSettings.m_LoopBlend"))
      res.ignored.push_back("clip '" + clip.name + "' m_LoopBlend: Loop Pose is not implemented (K12)");
    if (r.flag(st, "m_Mirror", false, "m_AnimationClipSettings.m_Mirror"))
      res.ignored.push_back("clip '" + clip.name + "' m_Mirror: mirroring applies to humanoid clips only (S9)");
  } else {
    res.ignored.push_back("clip '" + clip.name + "': no m_AnimationClipSettings; start 0, stop = last key, not looping");
  }
  clip.duration = stop - clip.start_time;
  if (!std::isfinite(clip.duration) || clip.duration < 0.0f)
    r.error("m_AnimationClipSettings.m_StopTime", "stop time before start time");

  // Events (E1).
  const auto events = r.list(b, "m_Events", "m_Events");
  for (std::size_t i = 0; i < events.size(); ++i) {
    const std::string field = "m_Events[" + std::to_string(i) + "]";
    const YAML::Node& e = events[i];
    AnimationEvent ev;
    ev.time = r.f32(e, "time", 0.0f, field + ".time");
    ev.name = r.string(e, "functionName", field + ".functionName");
    if (ev.name.empty()) r.error(field + ".functionName", "an event needs a function name");
    ev.string_value = r.string(e, "data", field + ".data");
    ev.float_value = r.f32(e, "floatParameter", 0.0f, field + ".floatParameter");
    ev.int_value = r.i32(e, "intParameter", 0, field + ".intParameter");
    if (!r.ref(e, "objectReferenceParameter", field + ".objectReferenceParameter").is_null())
      res.ignored.push_back("clip '" + clip.name + "' " + field + ".objectReferenceParameter: object references are not sent");
    clip.events.push_back(ev);
  }
  std::stable_sort(clip.events.begin(), clip.events.end(),
                   [](const AnimationEvent& a, const AnimationEvent& c) { return a.time < c.time; });
  if (!r.ok) return false;
  out = std::move(res);
  return true;
}

}  // namespace posecast::unity
