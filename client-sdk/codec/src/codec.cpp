#include "posecast/codec/codec.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>

#include "posecast/codec/bitstream.h"

namespace posecast::codec {

namespace {

constexpr int kComponents = 9;              // per joint: rotation 3, translation 3, scale 3
constexpr std::int64_t kMaxFixed = std::int64_t{1} << 40;  // |quantized translation/scale|
constexpr std::int64_t kMaxResidual = std::int64_t{1} << 42;
constexpr unsigned kMaxRiceK = 40;
// Adaptive probabilities of delta residuals (stream-format.md §5.4).
constexpr unsigned kLenK = 16;         // Rice-parameter contexts of the length bits (k clamped)
constexpr unsigned kLenPos = 24;       // position contexts of the length bits (clamped)
constexpr unsigned kMaxLength = 44;    // |r| < 2^43: the length's unary code stops there
constexpr unsigned kMantissaProb = kLenK * kLenPos;     // + min(b, 23): the bit below the leading one
constexpr unsigned kQuietProb = kMantissaProb + kLenPos;  // the quiet flag
constexpr unsigned kSignProb = kQuietProb + 1;  // + min(k, 15) * 3 + the previous residual's sign
constexpr unsigned kProbCount = kSignProb + kLenK * 3;
constexpr std::uint32_t kAdaptLimit = 4;   // halve the Rice state every 4 samples (residuals drift fast)
constexpr std::uint32_t kAdaptInitSum = 4;  // initial mean magnitude (k = 2) after a key frame
constexpr std::uint32_t kMaxRotationQmax = (1u << 29) - 1;  // raw components fit 30 bits
constexpr std::uint32_t kMinRotationQmax = 7;
// LOCAL noise shaping: weight of one bit against the squared error of one rotation step at the
// joint's levers (tuned on the Fox crowd: p99 error against bits, docs/performance.md).
constexpr double kRateWeight = 0.1;

const std::uint8_t kLayoutMagic[4] = {'P', 'C', 'S', 'L'};
constexpr std::uint8_t kLayoutVersion = 2;

// Width of a raw rotation component (the field holds q + qmax in 0..2 qmax).
std::uint8_t raw_rotation_bits(std::uint32_t qmax) {
  return static_cast<std::uint8_t>(64 - std::countl_zero(std::uint64_t{2} * qmax));
}

bool finite(const float* v, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}

// Smallest k with 2^k >= 2/3 of the mean magnitude: the residuals are peaked, and a k that covers
// the mean wastes about 0.17 bit per value (measured on the Fox crowd, docs/performance.md).
unsigned rice_k(std::uint32_t sum, std::uint32_t count) {
  unsigned k = 0;
  while (k < kMaxRiceK && ((std::uint64_t{3} * count) << k) < std::uint64_t{2} * sum) ++k;
  return k;
}

void adapt(StreamState& s, std::size_t c, std::uint64_t u) {
  s.sum[c] += static_cast<std::uint32_t>(std::min<std::uint64_t>(u, 1u << 24));
  if (++s.count[c] >= kAdaptLimit) {
    s.sum[c] = (s.sum[c] + 1) >> 1;
    s.count[c] >>= 1;
  }
}

// A component is quiet when its recent residuals were all zero (the Rice state decayed to 1).
// Initial probability states (stream-format.md §5.4): the length bits start where a residual of
// about 2^k would put them (continue below k, stop above), the others at 1/2. Learning them from
// 1/2 after every key frame cost 0.1 bit per joint on the Fox crowd.
void init_probs(std::vector<std::uint16_t>& p) {
  p.assign(kProbCount, kProbInit);
  for (unsigned k = 0; k < kLenK; ++k)
    for (unsigned i = 0; i < kLenPos; ++i)
      p[k * kLenPos + i] = i + 1 < k ? 128 : i + 1 == k ? 512 : i == k ? 1280 : 1792;
}

bool quiet(const StreamState& s, std::size_t c) { return s.sum[c] <= 1; }

void reset_adaptation(StreamState& s) {
  std::fill(s.sum.begin(), s.sum.end(), kAdaptInitSum);
  std::fill(s.count.begin(), s.count.end(), 1u);
  init_probs(s.probs);
  std::fill(s.last_sign.begin(), s.last_sign.end(), std::uint8_t{0});
}

// Residual of a delta frame (stream-format.md §5.4): the bit length b of |r| in unary (adaptive
// bits in the context of the component's Rice parameter k and the position), the bit below the
// leading one (adaptive, context b), the other bits direct, then the sign (adaptive, context k
// and the sign of the component's previous residual: prediction errors tend to repeat).
unsigned length_context(unsigned k, unsigned i) { return std::min(k, kLenK - 1) * kLenPos + std::min(i, kLenPos - 1); }

std::uint8_t sign_of(std::int64_t r) { return r > 0 ? 1 : r < 0 ? 2 : 0; }
unsigned sign_context(unsigned k, std::uint8_t last) { return kSignProb + std::min(k, kLenK - 1) * 3 + last; }

void write_residual(RangeEncoder& w, std::vector<std::uint16_t>& p, std::int64_t r, unsigned k, std::uint8_t last) {
  const std::uint64_t a = r < 0 ? static_cast<std::uint64_t>(-r) : static_cast<std::uint64_t>(r);
  const auto b = static_cast<unsigned>(64 - std::countl_zero(a));
  for (unsigned i = 0; i < b; ++i) w.encode_bit(p[length_context(k, i)], 1);
  if (b < kMaxLength) w.encode_bit(p[length_context(k, b)], 0);
  if (b >= 2) {
    w.encode_bit(p[kMantissaProb + std::min(b, kLenPos - 1)], static_cast<unsigned>((a >> (b - 2)) & 1u));
    w.write(a, b - 2);
  }
  if (a > 0) w.encode_bit(p[sign_context(k, last)], r < 0 ? 1 : 0);
}

// Bits write_residual would spend (probabilities as they stand; the encoder's rate estimate).
double residual_cost(const std::vector<std::uint16_t>& p, std::int64_t r, unsigned k, std::uint8_t last) {
  static const auto table = [] {
    std::array<float, (1u << kProbBits) + 1> t{};
    for (unsigned i = 1; i < t.size(); ++i) t[i] = static_cast<float>(-std::log2(static_cast<double>(i) / (1u << kProbBits)));
    t[0] = 16.0f;
    return t;
  }();
  auto bit_cost = [&](std::uint16_t prob, unsigned bit) {
    return static_cast<double>(table[bit ? (1u << kProbBits) - prob : prob]);
  };
  const std::uint64_t a = r < 0 ? static_cast<std::uint64_t>(-r) : static_cast<std::uint64_t>(r);
  const auto b = static_cast<unsigned>(64 - std::countl_zero(a));
  double c = 0;
  for (unsigned i = 0; i < b; ++i) c += bit_cost(p[length_context(k, i)], 1);
  if (b < kMaxLength) c += bit_cost(p[length_context(k, b)], 0);
  if (b >= 2) c += bit_cost(p[kMantissaProb + std::min(b, kLenPos - 1)], static_cast<unsigned>((a >> (b - 2)) & 1u)) + (b - 2);
  if (a > 0) c += bit_cost(p[sign_context(k, last)], r < 0 ? 1 : 0);
  return c;
}

bool read_residual(RangeDecoder& rd, std::vector<std::uint16_t>& p, unsigned k, std::uint8_t last, std::int64_t& r) {
  unsigned b = 0;
  while (b < kMaxLength && rd.decode_bit(p[length_context(k, b)]) == 1) ++b;
  std::uint64_t a = b == 0 ? 0 : 1;
  if (b >= 2) {
    a = (a << 1) | rd.decode_bit(p[kMantissaProb + std::min(b, kLenPos - 1)]);
    a = (a << (b - 2)) | rd.read(b - 2);
  }
  const bool negative = a > 0 && rd.decode_bit(p[sign_context(k, last)]) == 1;
  if (rd.failed() || a > static_cast<std::uint64_t>(kMaxResidual)) return false;
  r = negative ? -static_cast<std::int64_t>(a) : static_cast<std::int64_t>(a);
  return true;
}

void init_state(StreamState& s, std::uint32_t joints) {
  s = StreamState{};
  s.rot_index.assign(joints, 3);
  s.value.assign(std::size_t{joints} * kComponents, 0);
  s.prev.assign(std::size_t{joints} * kComponents, 0);
  s.prev_ok.assign(joints, 0);
  s.sum.assign(std::size_t{joints} * kComponents, kAdaptInitSum);
  s.count.assign(std::size_t{joints} * kComponents, 1u);
  init_probs(s.probs);
  s.last_sign.assign(std::size_t{joints} * kComponents, 0);
}

std::int64_t quantize_fixed(float v, int exp) { return std::llround(std::ldexp(static_cast<double>(v), -exp)); }
float dequantize_fixed(std::int64_t q, int exp) { return static_cast<float>(std::ldexp(static_cast<double>(q), exp)); }

// Rice cost of a value (bits), to pick a key frame's k.
std::size_t rice_cost(std::uint64_t u, unsigned k) {
  const std::uint64_t q = u >> k;
  if (q < kRiceEscape) return static_cast<std::size_t>(q) + 1 + k;
  return kRiceEscape + 6 + static_cast<std::size_t>(64 - std::countl_zero(u));
}

unsigned best_k(const std::vector<std::uint64_t>& values) {
  unsigned best = 0;
  std::size_t best_cost = SIZE_MAX;
  for (unsigned k = 0; k <= 31; ++k) {
    std::size_t c = 0;
    for (std::uint64_t u : values) c += rice_cost(u, k);
    if (c < best_cost) best_cost = c, best = k;
  }
  return best;
}

// Quantized pose of the current frame: the 9 components and rotation index per joint.
struct Quantized {
  std::vector<std::uint8_t> rot_index;
  std::vector<std::int64_t> value;
};

// Chooses the dropped component: the largest, unless the reference's index is still at least half
// the largest (hysteresis: a joint swinging through 90 degrees keeps its index and its velocity
// prediction). The three kept components then lie in +-0.894 < kRotationRange.
int choose_index(const float q[4], int ref_index) {
  int largest = 0;
  for (int i = 1; i < 4; ++i)
    if (std::fabs(q[i]) > std::fabs(q[largest])) largest = i;
  if (ref_index >= 0 && std::fabs(q[ref_index]) >= 0.5f * std::fabs(q[largest])) return ref_index;
  return largest;
}

// Also yields the unrounded components (`exact`, in steps) for the encoder's candidate search.
void quantize_rotation(const float in[4], std::uint32_t qmax_u, int ref_index, std::uint8_t& index, std::int64_t* out,
                       double* exact) {
  float q[4];
  const double n = std::sqrt(static_cast<double>(in[0]) * in[0] + static_cast<double>(in[1]) * in[1] +
                             static_cast<double>(in[2]) * in[2] + static_cast<double>(in[3]) * in[3]);
  for (int i = 0; i < 4; ++i) q[i] = static_cast<float>(in[i] / n);
  const int i = choose_index(q, ref_index);
  const float sign = q[i] < 0 ? -1.0f : 1.0f;
  const std::int64_t qmax = qmax_u;
  int o = 0;
  for (int c = 0; c < 4; ++c) {
    if (c == i) continue;
    const double v = static_cast<double>(q[c] * sign) / static_cast<double>(kRotationRange) * static_cast<double>(qmax);
    exact[o] = v;
    out[o++] = std::clamp<std::int64_t>(std::llround(v), -qmax, qmax);
  }
  index = static_cast<std::uint8_t>(i);
}

void dequantize_rotation(std::uint8_t index, const std::int64_t* v, std::uint32_t qmax, float out[4]) {
  const float scale = kRotationRange / static_cast<float>(qmax);
  float c[3];
  float sum = 0;
  for (int k = 0; k < 3; ++k) {
    c[k] = static_cast<float>(v[k]) * scale;
    sum += c[k] * c[k];
  }
  int o = 0;
  for (int k = 0; k < 4; ++k) out[k] = k == index ? std::sqrt(std::max(0.0f, 1.0f - sum)) : c[o++];
  const float len = std::sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3]);
  for (int k = 0; k < 4; ++k) out[k] /= len;
}

std::int64_t predict(const StreamState& s, std::size_t joint, int comp, std::uint64_t tick, std::int64_t lo,
                     std::int64_t hi) {
  const std::size_t at = joint * kComponents + static_cast<std::size_t>(comp);
  const std::int64_t v = s.value[at];
  if (!s.has_prev || (comp < 3 && !s.prev_ok[joint])) return v;
  const auto n = static_cast<std::int64_t>(tick - s.tick);
  const auto m = static_cast<std::int64_t>(s.tick - s.prev_tick);
  if (m <= 0 || m > 65536 || n > 4 * m) return v;  // no velocity across long gaps
  // 7/8 of the velocity, truncated toward zero: a velocity of one step (quantization noise on a
  // joint at rest) predicts no motion, and overshoot at the clips' key frames is smaller
  // (-0.4 bit per joint on the Fox crowd, docs/performance.md).
  const std::int64_t p = v + (v - s.prev[at]) * n * 7 / (8 * m);
  return std::clamp(p, lo, hi);
}

// The state after a frame: value -> prev, new values in.
void advance(StreamState& s, std::uint64_t tick, bool key, const std::vector<std::uint8_t>& index,
             const std::vector<std::int64_t>& value) {
  const std::size_t joints = s.rot_index.size();
  for (std::size_t j = 0; j < joints; ++j) s.prev_ok[j] = s.valid && !key && s.rot_index[j] == index[j] ? 1 : 0;
  s.prev = s.value;
  s.value = value;
  s.rot_index = index;
  s.prev_tick = s.tick;
  s.has_prev = s.valid && !key;
  s.tick = tick;
  s.valid = true;
  s.frames_since_key = key ? 0 : s.frames_since_key + 1;
  if (key) reset_adaptation(s);
}

bool streamed(const JointLayout& jl, int comp) {
  if (comp < 3) return (jl.streams & kStreamRotation) != 0;
  if (comp < 6) return (jl.streams & kStreamTranslation) != 0;
  return (jl.streams & kStreamScale) != 0;
}

void range_of(const JointLayout& jl, int comp, std::int64_t& lo, std::int64_t& hi) {
  if (comp < 3) {
    hi = jl.rotation_qmax;
  } else {
    hi = kMaxFixed;
  }
  lo = -hi;
}

// Base of key-frame translations and scales: the quantized fixed value.
std::int64_t key_base(const StreamLayout& l, std::size_t j, int comp) {
  const JointLayout& jl = l.joints[j];
  if (comp < 6) return quantize_fixed(l.fixed[j].t[comp - 3], jl.translation_exp);
  return quantize_fixed(l.fixed[j].s[comp - 6], jl.scale_exp);
}

void put_u32(std::vector<std::uint8_t>& o, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) o.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void put_f32(std::vector<std::uint8_t>& o, float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, 4);
  put_u32(o, u);
}

}  // namespace

const char* format_name(Format f) {
  switch (f) {
    case Format::kModel: return "MODEL";
    case Format::kLocal: return "LOCAL";
    case Format::kMatrix: return "MATRIX";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------
// Layout
// ---------------------------------------------------------------------------------------------
Status make_layout(const CodecRig& rig, Format format, const LayoutOptions& options, StreamLayout& out) {
  const std::uint32_t n = rig.joint_count();
  if (n == 0) return Status::error("rig has no joints");
  if (rig.flags.size() != n || rig.bind.size() != n)
    return Status::error("rig: parents, flags and bind must have one entry per joint");
  if (!(rig.metres_per_unit > 0) || !std::isfinite(rig.metres_per_unit))
    return Status::error("rig: metres_per_unit must be positive and finite");
  if (!(options.max_error_mm >= 0) || !(options.vertex_distance_m > 0) || !(options.root_vertex_distance_m > 0) ||
      !std::isfinite(options.max_error_mm))
    return Status::error("layout options: error budget and vertex distances must be positive");
  for (std::uint32_t j = 0; j < n; ++j) {
    if (rig.parents[j] != kNoParent && rig.parents[j] >= j)
      return Status::error("rig: joint " + std::to_string(j) + " has parent " + std::to_string(rig.parents[j]) +
                           " (parents must come before children)");
    const Trs& b = rig.bind[j];
    if (!finite(b.t, 3) || !finite(b.r, 4) || !finite(b.s, 3))
      return Status::error("rig: joint " + std::to_string(j) + " has a non-finite bind transform");
  }

  StreamLayout l;
  l.format = format;
  l.key_interval = options.key_interval;
  l.vertex_distance_m = options.vertex_distance_m;
  l.root_vertex_distance_m = options.root_vertex_distance_m;
  l.metres_per_unit = rig.metres_per_unit;
  l.parents = rig.parents;
  l.joints.assign(n, JointLayout{});
  l.fixed.assign(n, identity_trs());

  // Bind model-space transforms, vertex distances (metres) and depths.
  std::vector<Trs> model(n);
  std::vector<double> dist(n);
  std::vector<std::uint32_t> depth(n, 0), height(n, 0);
  std::vector<std::uint8_t> scale_chain(n, 0);  // scale animated on the joint or an ancestor
  for (std::uint32_t j = 0; j < n; ++j) {
    const std::uint32_t p = rig.parents[j];
    model[j] = p == kNoParent ? rig.bind[j] : compose(model[p], rig.bind[j]);
    dist[j] = p == kNoParent ? options.root_vertex_distance_m : options.vertex_distance_m;
    depth[j] = p == kNoParent ? 0 : depth[p] + 1;
    scale_chain[j] = ((rig.flags[j] & kJointScaleAnimated) || (p != kNoParent && scale_chain[p])) ? 1 : 0;
  }
  for (std::uint32_t j = n; j-- > 0;)
    if (rig.parents[j] != kNoParent) height[rig.parents[j]] = std::max(height[rig.parents[j]], height[j] + 1);

  const float budget_mm = options.max_error_mm > 0 ? options.max_error_mm
                          : format == Format::kLocal ? kDefaultLocalErrorMm : kDefaultModelErrorMm;
  const double E = static_cast<double>(budget_mm) / 1000.0;  // metres
  const double mpu = rig.metres_per_unit;
  auto set_rotation = [](JointLayout& jl, double theta) {
    // Angle error bound of a smallest-three component step: about 4 * step (stream-format.md).
    // Any qmax, not only 2^b - 1: the step meets the budget without rounding it down to a power
    // of two (on average half a bit per component saved).
    const double q = std::ceil(4.0 * static_cast<double>(kRotationRange) / theta);
    jl.rotation_qmax = static_cast<std::uint32_t>(std::clamp(q, double{kMinRotationQmax}, double{kMaxRotationQmax}));
    jl.rotation_bits = raw_rotation_bits(jl.rotation_qmax);
  };
  auto exp_for = [](double step) {  // largest power of two <= step
    return static_cast<std::int8_t>(std::clamp(std::floor(std::log2(step)), -60.0, 60.0));
  };

  if (format == Format::kModel) {
    for (std::uint32_t j = 0; j < n; ++j) {
      JointLayout& jl = l.joints[j];
      jl.streams = kStreamRotation | kStreamTranslation | (scale_chain[j] ? kStreamScale : 0);
      const double parts = scale_chain[j] ? 3.0 : 2.0;
      const double e = E / parts;
      set_rotation(jl, e / dist[j]);
      jl.translation_exp = exp_for(e / (0.8660254 * mpu));
      jl.scale_exp = exp_for(e / (0.8660254 * dist[j]));
      l.fixed[j] = model[j];
    }
  } else if (format == Format::kLocal) {
    // Lever of each joint's rotation error. The encoder quantizes closed-loop (each joint against
    // its reconstructed parent), so a rotation error moves the joint's own virtual vertices and
    // its children's origins (by the bone lengths); deeper joints see that only as a shift.
    // Animated translations get a margin of 25% for bones that stretch.
    std::vector<double> reach(dist);
    for (std::uint32_t k = 0; k < n; ++k) {
      const std::uint32_t a = rig.parents[k];
      if (a == kNoParent) continue;
      const double len = std::sqrt(double(rig.bind[k].t[0]) * rig.bind[k].t[0] + double(rig.bind[k].t[1]) * rig.bind[k].t[1] +
                                   double(rig.bind[k].t[2]) * rig.bind[k].t[2]) *
                         mpu * ((rig.flags[k] & kJointTranslationAnimated) ? 1.25 : 1.0);
      reach[a] = std::max(reach[a], len);
    }
    for (std::uint32_t j = 0; j < n; ++j) {
      JointLayout& jl = l.joints[j];
      const bool t = rig.flags[j] & kJointTranslationAnimated, s = rig.flags[j] & kJointScaleAnimated;
      const bool r = !(rig.flags[j] & kJointRotationStatic);
      jl.streams = static_cast<std::uint8_t>((r ? kStreamRotation : 0) | (t ? kStreamTranslation : 0) | (s ? kStreamScale : 0));
      // Errors add up along a chain. Quantization errors of the joints on it are independent, so
      // they grow like the square root of its length: a joint gets E / sqrt(longest chain through
      // it). This is not a strict bound; the defaults are checked by measurement.
      const double chain = static_cast<double>(depth[j] + 1 + height[j]);
      const double parts = 1.0 + (t ? 1.0 : 0.0) + (s ? 1.0 : 0.0);
      const double e = E / std::sqrt(chain) / parts;
      set_rotation(jl, e / reach[j]);
      jl.translation_exp = exp_for(e / (0.8660254 * mpu));
      jl.scale_exp = exp_for(e / (0.8660254 * reach[j]));
      l.fixed[j] = rig.bind[j];
    }
  }
  out = std::move(l);
  return {};
}

std::vector<std::uint8_t> serialize_layout(const StreamLayout& l) {
  std::vector<std::uint8_t> o(kLayoutMagic, kLayoutMagic + 4);
  o.push_back(kLayoutVersion);
  o.push_back(static_cast<std::uint8_t>(l.format));
  o.push_back(0);
  o.push_back(0);
  put_u32(o, l.key_interval);
  put_f32(o, l.metres_per_unit);
  put_u32(o, l.joint_count());
  for (std::uint32_t j = 0; j < l.joint_count(); ++j) {
    put_u32(o, l.parents[j]);
    const JointLayout& jl = l.joints[j];
    put_u32(o, jl.rotation_qmax);
    o.push_back(static_cast<std::uint8_t>(jl.translation_exp));
    o.push_back(static_cast<std::uint8_t>(jl.scale_exp));
    o.push_back(jl.streams);
    o.push_back(0);
    const Trs& f = l.fixed[j];
    for (float v : f.t) put_f32(o, v);
    for (float v : f.r) put_f32(o, v);
    for (float v : f.s) put_f32(o, v);
  }
  return o;
}

Status parse_layout(std::span<const std::uint8_t> b, StreamLayout& out) {
  std::size_t at = 0;
  auto need = [&](std::size_t k) { return at + k <= b.size(); };
  auto u32 = [&] {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(b[at + static_cast<std::size_t>(i)]) << (8 * i);
    at += 4;
    return v;
  };
  auto f32 = [&] {
    const std::uint32_t u = u32();
    float f;
    std::memcpy(&f, &u, 4);
    return f;
  };
  if (!need(20) || std::memcmp(b.data(), kLayoutMagic, 4) != 0) return Status::error("layout: bad magic or too short");
  at = 4;
  if (b[at] != kLayoutVersion) return Status::error("layout: unsupported version " + std::to_string(b[at]));
  const std::uint8_t format = b[at + 1];
  if (format > 2) return Status::error("layout: unknown format " + std::to_string(format));
  at += 4;
  StreamLayout l;
  l.format = static_cast<Format>(format);
  l.key_interval = u32();
  l.metres_per_unit = f32();
  const std::uint32_t n = u32();
  if (!(l.metres_per_unit > 0) || !std::isfinite(l.metres_per_unit)) return Status::error("layout: bad metres_per_unit");
  constexpr std::size_t kJointBytes = 4 + 4 + 4 + 40;
  if (n == 0 || (b.size() - at) / kJointBytes < n || b.size() - at != std::size_t{n} * kJointBytes)
    return Status::error("layout: joint count does not match the size");
  l.parents.resize(n);
  l.joints.resize(n);
  l.fixed.resize(n);
  for (std::uint32_t j = 0; j < n; ++j) {
    l.parents[j] = u32();
    if (l.parents[j] != kNoParent && l.parents[j] >= j) return Status::error("layout: joint " + std::to_string(j) + ": bad parent");
    JointLayout& jl = l.joints[j];
    jl.rotation_qmax = u32();
    jl.rotation_bits = raw_rotation_bits(jl.rotation_qmax);
    jl.translation_exp = static_cast<std::int8_t>(b[at]);
    jl.scale_exp = static_cast<std::int8_t>(b[at + 1]);
    jl.streams = b[at + 2];
    const std::uint8_t reserved = b[at + 3];
    at += 4;
    if ((jl.streams & kStreamRotation) && (jl.rotation_qmax < kMinRotationQmax || jl.rotation_qmax > kMaxRotationQmax))
      return Status::error("layout: joint " + std::to_string(j) + ": rotation qmax out of range");
    if (reserved != 0 || jl.streams > 7 || jl.translation_exp < -60 || jl.translation_exp > 60 || jl.scale_exp < -60 || jl.scale_exp > 60)
      return Status::error("layout: joint " + std::to_string(j) + ": bad field");
    if (l.format == Format::kModel && !(jl.streams & kStreamRotation))
      return Status::error("layout: joint " + std::to_string(j) + ": rotation must be streamed");
    Trs& f = l.fixed[j];
    for (float& v : f.t) v = f32();
    for (float& v : f.r) v = f32();
    for (float& v : f.s) v = f32();
    if (!finite(f.t, 3) || !finite(f.r, 4) || !finite(f.s, 3)) return Status::error("layout: joint " + std::to_string(j) + ": non-finite");
  }
  out = std::move(l);
  return {};
}

// ---------------------------------------------------------------------------------------------
// Reconstruction (decoder output; also what the encoder's reference stands for)
// ---------------------------------------------------------------------------------------------
namespace {
// The float transform a joint's quantized components stand for (LOCAL: local; MODEL: model).
Trs dequantize_joint(const StreamLayout& l, std::uint32_t j, std::uint8_t rot_index, const std::int64_t* v) {
  const JointLayout& jl = l.joints[j];
  Trs x = l.fixed[j];
  if (jl.streams & kStreamRotation) dequantize_rotation(rot_index, v, jl.rotation_qmax, x.r);
  if (jl.streams & kStreamTranslation)
    for (int c = 0; c < 3; ++c) x.t[c] = dequantize_fixed(v[3 + c], jl.translation_exp);
  if (jl.streams & kStreamScale)
    for (int c = 0; c < 3; ++c) x.s[c] = dequantize_fixed(v[6 + c], jl.scale_exp);
  return x;
}

// Local transform that puts a joint at `model` under the parent `parent` (the inverse of compose).
bool relative_to(const Trs& parent, const Trs& model, Trs& local) {
  for (float v : parent.s)
    if (!(std::fabs(v) > 1e-12f)) return false;
  const float inv[4] = {-parent.r[0], -parent.r[1], -parent.r[2], parent.r[3]};
  const float* b = model.r;
  local.r[0] = inv[3] * b[0] + inv[0] * b[3] + inv[1] * b[2] - inv[2] * b[1];
  local.r[1] = inv[3] * b[1] - inv[0] * b[2] + inv[1] * b[3] + inv[2] * b[0];
  local.r[2] = inv[3] * b[2] + inv[0] * b[1] - inv[1] * b[0] + inv[2] * b[3];
  local.r[3] = inv[3] * b[3] - inv[0] * b[0] - inv[1] * b[1] - inv[2] * b[2];
  const float d[3] = {model.t[0] - parent.t[0], model.t[1] - parent.t[1], model.t[2] - parent.t[2]};
  float r[3];
  rotate(inv, d, r);
  for (int c = 0; c < 3; ++c) {
    local.t[c] = r[c] / parent.s[c];
    local.s[c] = model.s[c] / parent.s[c];
  }
  return true;
}
}  // namespace

void reconstruct(const StreamLayout& l, const StreamState& s, DecodedPose& out) {
  const std::uint32_t n = l.joint_count();
  out.tick = s.tick;
  out.model.resize(n);
  if (l.format == Format::kLocal) out.local.resize(n);
  for (std::uint32_t j = 0; j < n; ++j) {
    const Trs x = dequantize_joint(l, j, s.rot_index[j], &s.value[std::size_t{j} * kComponents]);
    if (l.format == Format::kLocal) {
      out.local[j] = x;
      const std::uint32_t p = l.parents[j];
      out.model[j] = p == kNoParent ? x : compose(out.model[p], x);
    } else {
      out.model[j] = x;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Encoder
// ---------------------------------------------------------------------------------------------
Encoder::Encoder(std::shared_ptr<const StreamLayout> layout) : layout_(std::move(layout)) {
  init_state(committed_, layout_->joint_count());
  candidate_ = committed_;
  // Children whose origin follows the joint's rotation (translation not streamed), each weighted
  // by the joints its origin carries (its subtree).
  const StreamLayout& l = *layout_;
  const std::uint32_t n = l.joint_count();
  std::vector<float> subtree(n, 1.0f);
  for (std::uint32_t j = n; j-- > 0;)
    if (l.parents[j] != kNoParent) subtree[l.parents[j]] += subtree[j];
  child_begin_.assign(n + 1, 0);
  for (std::uint32_t k = 0; k < n; ++k)
    if (l.parents[k] != kNoParent && !(l.joints[k].streams & kStreamTranslation)) ++child_begin_[l.parents[k] + 1];
  for (std::uint32_t j = 0; j < n; ++j) child_begin_[j + 1] += child_begin_[j];
  child_.assign(child_begin_[n], 0);
  child_weight_.assign(child_begin_[n], 0.0f);
  child_st_.assign(std::size_t{child_begin_[n]} * 3, 0.0f);
  std::vector<std::uint32_t> fill(child_begin_.begin(), child_begin_.end() - 1);
  for (std::uint32_t k = 0; k < n; ++k) {
    const std::uint32_t p = l.parents[k];
    if (p == kNoParent || (l.joints[k].streams & kStreamTranslation)) continue;
    child_[fill[p]] = k;
    child_weight_[fill[p]++] = subtree[k];
  }
  vertex_distance_.resize(n);
  for (std::uint32_t j = 0; j < n; ++j)
    vertex_distance_[j] = (l.parents[j] == kNoParent ? l.root_vertex_distance_m : l.vertex_distance_m) / l.metres_per_unit;
}

// LOCAL noise shaping: of the 8 lattice points around the exact rotation (each component rounded
// down or up), take the one whose reconstruction best places the joint's own virtual vertices
// and its children's origins, which it alone decides (their translations are not streamed).
// The parent's rotation error moved this joint's origin; choosing the rounding directions
// partly cancels it for the children instead of letting it add up down the chain. Any lattice
// point decodes the same way, so this is invisible to the decoder.
void Encoder::shape_rotation(std::uint32_t j, std::uint8_t index, const double exact[3], std::int64_t* v, std::uint64_t tick,
                             bool key) {
  const StreamLayout& l = *layout_;
  const JointLayout& jl = l.joints[j];
  const std::uint32_t parent = l.parents[j];
  const auto qmax = static_cast<std::int64_t>(jl.rotation_qmax);
  std::int64_t lo[3];
  for (int c = 0; c < 3; ++c) lo[c] = static_cast<std::int64_t>(std::floor(exact[c]));
  const Trs& truth = true_model_[j];
  const float d2 = vertex_distance_[j] * vertex_distance_[j];
  double best_cost = 0;
  std::int64_t best[3] = {v[0], v[1], v[2]};
  bool have = false;
  const Trs rec0 = dequantize_joint(l, j, index, v);
  const Trs base = parent == kNoParent ? rec0 : compose(rec_model_[parent], rec0);
  for (std::uint32_t i = child_begin_[j]; i < child_begin_[j + 1]; ++i)
    for (int c = 0; c < 3; ++c) child_st_[3 * i + static_cast<std::uint32_t>(c)] = base.s[c] * l.fixed[child_[i]].t[c];
  // Rate term (delta frames where the index is kept): the Rice bits of the residuals, weighed
  // against distortion in units of one step's squared error at the joint's levers.
  const bool coded = !key && committed_.valid && index == committed_.rot_index[j];
  std::int64_t pred[3] = {0, 0, 0};
  unsigned kk[3] = {0, 0, 0};
  const double step = static_cast<double>(kRotationRange) / static_cast<double>(qmax);
  double lever2 = static_cast<double>(d2);
  for (std::uint32_t i = child_begin_[j]; i < child_begin_[j + 1]; ++i) {
    const Trs& ck = l.fixed[child_[i]];
    lever2 += static_cast<double>(child_weight_[i]) *
              static_cast<double>(ck.t[0] * ck.t[0] + ck.t[1] * ck.t[1] + ck.t[2] * ck.t[2]);
  }
  const double lambda = kRateWeight * 4.0 * step * step * lever2;
  if (coded)
    for (int c = 0; c < 3; ++c) {
      const std::size_t at = std::size_t{j} * kComponents + static_cast<std::size_t>(c);
      pred[c] = predict(committed_, j, c, tick, -qmax, qmax);
      kk[c] = rice_k(committed_.sum[at], committed_.count[at]);
    }
  for (unsigned m = 0; m < 8; ++m) {
    std::int64_t cand[kComponents];
    for (int c = 0; c < kComponents; ++c) cand[c] = v[c];
    for (int c = 0; c < 3; ++c) cand[c] = std::clamp<std::int64_t>(lo[c] + ((m >> c) & 1u), -qmax, qmax);
    // Only the rotation differs between candidates: compose's translation and scale are `base`'s.
    float lr[4];
    dequantize_rotation(index, cand, jl.rotation_qmax, lr);
    Trs mj = base;
    if (parent == kNoParent) {
      for (int c = 0; c < 4; ++c) mj.r[c] = lr[c];
    } else {  // compose's rotation product, term for term
      const float* pr = rec_model_[parent].r;
      mj.r[0] = pr[3] * lr[0] + pr[0] * lr[3] + pr[1] * lr[2] - pr[2] * lr[1];
      mj.r[1] = pr[3] * lr[1] - pr[0] * lr[2] + pr[1] * lr[3] + pr[2] * lr[0];
      mj.r[2] = pr[3] * lr[2] + pr[0] * lr[1] - pr[1] * lr[0] + pr[2] * lr[3];
      mj.r[3] = pr[3] * lr[3] - pr[0] * lr[0] - pr[1] * lr[1] - pr[2] * lr[2];
    }
    // Rotation error: |q - (+-q')|^2 is about (angle / 2)^2.
    const float dot = mj.r[0] * truth.r[0] + mj.r[1] * truth.r[1] + mj.r[2] * truth.r[2] + mj.r[3] * truth.r[3];
    const float sg = dot < 0 ? -1.0f : 1.0f;
    double dq = 0;
    for (int c = 0; c < 4; ++c) {
      const double e = static_cast<double>(mj.r[c] - sg * truth.r[c]);
      dq += e * e;
    }
    double cost = 4.0 * dq * static_cast<double>(d2);
    for (std::uint32_t i = child_begin_[j]; i < child_begin_[j + 1]; ++i) {
      const std::uint32_t k = child_[i];
      float r[3];
      rotate(mj.r, &child_st_[3 * i], r);
      double e2 = 0;
      for (int c = 0; c < 3; ++c) {
        const double e = static_cast<double>(mj.t[c] + r[c] - true_model_[k].t[c]);
        e2 += e * e;
      }
      cost += static_cast<double>(child_weight_[i]) * e2;
    }
    if (coded)
      for (int c = 0; c < 3; ++c)
        cost += lambda * residual_cost(committed_.probs, cand[c] - pred[c], kk[c],
                                       committed_.last_sign[std::size_t{j} * kComponents + static_cast<std::size_t>(c)]);
    if (!have || cost < best_cost) {
      have = true;
      best_cost = cost;
      for (int c = 0; c < 3; ++c) best[c] = cand[c];
    }
  }
  for (int c = 0; c < 3; ++c) v[c] = best[c];
}

Status Encoder::encode(std::uint64_t tick, const PoseInput& pose, std::vector<std::uint8_t>& out, EncodeInfo* info) {
  const StreamLayout& l = *layout_;
  const std::uint32_t n = l.joint_count();
  if (committed_.valid && tick <= committed_.tick)
    return Status::error("encode: tick " + std::to_string(tick) + " is not after the reference tick " +
                         std::to_string(committed_.tick));

  if (l.format == Format::kMatrix) {
    if (pose.skinning.size() != n) return Status::error("encode: MATRIX needs one skinning matrix per joint");
    for (std::uint32_t j = 0; j < n; ++j)
      if (!finite(pose.skinning[j].m, 12)) return Status::error("encode: joint " + std::to_string(j) + " has a non-finite matrix");
    out.clear();
    BitWriter w(out);
    w.write(1, 8);  // key flag + 7 zero bits: the floats start byte aligned
    for (std::uint32_t j = 0; j < n; ++j)
      for (float f : pose.skinning[j].m) w.write_float(f);
    candidate_ = committed_;
    std::vector<std::uint8_t>& idx = work_.index;
    idx.assign(n, 3);
    std::vector<std::int64_t>& val = work_.value;
    val.assign(std::size_t{n} * kComponents, 0);
    advance(candidate_, tick, true, idx, val);
    has_candidate_ = true;
    if (info) *info = EncodeInfo{true, w.bit_count()};
    return {};
  }

  // Gather the float pose.
  scratch_.resize(n);
  if (l.format == Format::kLocal) {
    if (pose.local.size() != n) return Status::error("encode: LOCAL needs one local transform per joint");
    for (std::uint32_t j = 0; j < n; ++j) scratch_[j] = pose.local[j];
  } else {
    if (pose.model.size() != n) return Status::error("encode: MODEL needs one model matrix per joint");
    for (std::uint32_t j = 0; j < n; ++j) {
      if (!finite(pose.model[j].m, 12)) return Status::error("encode: joint " + std::to_string(j) + " has a non-finite matrix");
      scratch_[j] = decompose(pose.model[j]);
    }
  }
  const bool key = !committed_.valid || force_key_ || (l.key_interval > 0 && committed_.frames_since_key + 1 >= l.key_interval);

  for (std::uint32_t j = 0; j < n; ++j) {
    const Trs& x = scratch_[j];
    if (!finite(x.t, 3) || !finite(x.r, 4) || !finite(x.s, 3))
      return Status::error("encode: joint " + std::to_string(j) + " has a non-finite transform");
    const double qn = static_cast<double>(x.r[0]) * x.r[0] + static_cast<double>(x.r[1]) * x.r[1] +
                      static_cast<double>(x.r[2]) * x.r[2] + static_cast<double>(x.r[3]) * x.r[3];
    if (!(qn > 1e-6)) return Status::error("encode: joint " + std::to_string(j) + " has a zero rotation quaternion");
  }

  // Quantize. LOCAL is closed-loop: each joint is quantized relative to its parent as the client
  // will reconstruct it, so that rotation and (animated) translation errors do not accumulate
  // down the chain (stream-format.md §Encoder notes; the decoder does not depend on this).
  std::vector<std::uint8_t>& index = work_.index;
  index.assign(n, 3);
  std::vector<std::int64_t>& value = work_.value;
  value.assign(std::size_t{n} * kComponents, 0);
  if (l.format == Format::kLocal) {
    true_model_.resize(n);
    rec_model_.resize(n);
    // What is not streamed is the rig's fixed value; a pose that changes it contradicts the
    // rig's flags (the stream would be wrong), so it is an error.
    for (std::uint32_t j = 0; j < n; ++j) {
      const JointLayout& jl = l.joints[j];
      Trs& x = scratch_[j];
      const Trs& fx = l.fixed[j];
      bool same = true;
      for (int c = 0; c < 3; ++c) {
        if (!(jl.streams & kStreamTranslation)) same = same && std::fabs(x.t[c] - fx.t[c]) <= 1e-4f * (1.0f + std::fabs(fx.t[c]));
        if (!(jl.streams & kStreamScale)) same = same && std::fabs(x.s[c] - fx.s[c]) <= 1e-4f * (1.0f + std::fabs(fx.s[c]));
      }
      if (!(jl.streams & kStreamRotation)) {
        const float d = x.r[0] * fx.r[0] + x.r[1] * fx.r[1] + x.r[2] * fx.r[2] + x.r[3] * fx.r[3];
        same = same && std::fabs(d) >= 1.0f - 1e-6f;
      }
      if (!same)
        return Status::error("encode: joint " + std::to_string(j) +
                             " changes a translation, rotation or scale that the rig marks as not animated");
      for (int c = 0; c < 3; ++c) {
        if (!(jl.streams & kStreamTranslation)) x.t[c] = fx.t[c];
        if (!(jl.streams & kStreamScale)) x.s[c] = fx.s[c];
      }
      if (!(jl.streams & kStreamRotation))
        for (int c = 0; c < 4; ++c) x.r[c] = fx.r[c];
      const std::uint32_t parent = l.parents[j];
      true_model_[j] = parent == kNoParent ? x : compose(true_model_[parent], x);
    }
  }
  for (std::uint32_t j = 0; j < n; ++j) {
    const JointLayout& jl = l.joints[j];
    Trs x = scratch_[j];
    const std::uint32_t parent = l.parents[j];
    if (l.format == Format::kLocal) {
      Trs target;
      if (parent != kNoParent && relative_to(rec_model_[parent], true_model_[j], target)) {
        for (int c = 0; c < 4; ++c) x.r[c] = target.r[c];
        for (int c = 0; c < 3; ++c) {
          if (jl.streams & kStreamTranslation) x.t[c] = target.t[c];
          if (jl.streams & kStreamScale) x.s[c] = target.s[c];
        }
        if (!finite(x.t, 3) || !finite(x.r, 4) || !finite(x.s, 3)) x = scratch_[j];
      }
    }
    std::int64_t* v = &value[std::size_t{j} * kComponents];
    for (int c = 0; c < 3; ++c) {
      if (jl.streams & kStreamTranslation) {
        if (!(std::fabs(std::ldexp(static_cast<double>(x.t[c]), -jl.translation_exp)) < static_cast<double>(kMaxFixed)))
          return Status::error("encode: joint " + std::to_string(j) + " translation out of range");
        v[3 + c] = quantize_fixed(x.t[c], jl.translation_exp);
      }
      if (jl.streams & kStreamScale) {
        if (!(std::fabs(std::ldexp(static_cast<double>(x.s[c]), -jl.scale_exp)) < static_cast<double>(kMaxFixed)))
          return Status::error("encode: joint " + std::to_string(j) + " scale out of range");
        v[6 + c] = quantize_fixed(x.s[c], jl.scale_exp);
      }
    }
    if (jl.streams & kStreamRotation) {
      double exact[3];
      quantize_rotation(x.r, jl.rotation_qmax, key ? -1 : committed_.rot_index[j], index[j], v, exact);
      if (l.format == Format::kLocal) shape_rotation(j, index[j], exact, v, tick, key);
    }
    if (l.format == Format::kLocal) {
      const Trs rec = dequantize_joint(l, j, index[j], v);
      rec_model_[j] = parent == kNoParent ? rec : compose(rec_model_[parent], rec);
    }
  }

  out.clear();
  RangeEncoder w(out);
  w.write(key ? 1 : 0, 1);
  candidate_ = committed_;
  if (key) {
    std::vector<std::uint64_t>& tv = work_.key_t;
    std::vector<std::uint64_t>& sv = work_.key_s;
    tv.clear();
    sv.clear();
    for (std::uint32_t j = 0; j < n; ++j)
      for (int c = 3; c < 9; ++c)
        if (streamed(l.joints[j], c))
          (c < 6 ? tv : sv).push_back(zigzag(value[std::size_t{j} * kComponents + static_cast<std::size_t>(c)] - key_base(l, j, c)));
    const unsigned kt = tv.empty() ? 0 : best_k(tv), ks = sv.empty() ? 0 : best_k(sv);
    if (!tv.empty()) w.write(kt, 5);
    if (!sv.empty()) w.write(ks, 5);
    for (std::uint32_t j = 0; j < n; ++j) {
      const JointLayout& jl = l.joints[j];
      const std::int64_t* v = &value[std::size_t{j} * kComponents];
      if (jl.streams & kStreamRotation) {
        w.write(index[j], 2);
        for (int c = 0; c < 3; ++c) w.write(static_cast<std::uint64_t>(v[c] + jl.rotation_qmax), jl.rotation_bits);
      }
      for (int c = 3; c < 9; ++c)
        if (streamed(jl, c)) w.write_rice(zigzag(v[c] - key_base(l, j, c)), c < 6 ? kt : ks);
    }
  } else {
    // Joints whose dropped component changes are sent whole (re-keyed), first.
    std::vector<std::uint32_t>& rekey = work_.rekey;
    rekey.clear();
    for (std::uint32_t j = 0; j < n; ++j)
      if (index[j] != committed_.rot_index[j]) rekey.push_back(j);
    w.write_exp_golomb(rekey.size());
    std::uint32_t last = 0;
    for (std::size_t i = 0; i < rekey.size(); ++i) {
      const std::uint32_t j = rekey[i];
      w.write_exp_golomb(i == 0 ? j : j - last - 1);
      last = j;
      const JointLayout& jl = l.joints[j];
      w.write(index[j], 2);
      for (int c = 0; c < 3; ++c)
        w.write(static_cast<std::uint64_t>(value[std::size_t{j} * kComponents + static_cast<std::size_t>(c)] + jl.rotation_qmax), jl.rotation_bits);
    }
    // Quiet components (their recent residuals were all zero) share one flag: 0 = all of them
    // are zero again this frame and are not coded.
    bool any_quiet = false, quiet_moves = false;
    for (std::uint32_t j = 0; j < n; ++j) {
      const bool rekeyed = index[j] != committed_.rot_index[j];
      for (int c = 0; c < 9; ++c) {
        const std::size_t at = std::size_t{j} * kComponents + static_cast<std::size_t>(c);
        if (!streamed(l.joints[j], c) || (c < 3 && rekeyed) || !quiet(committed_, at)) continue;
        any_quiet = true;
        std::int64_t lo, hi;
        range_of(l.joints[j], c, lo, hi);
        quiet_moves = quiet_moves || value[at] != predict(committed_, j, c, tick, lo, hi);
      }
    }
    if (any_quiet) w.encode_bit(candidate_.probs[kQuietProb], quiet_moves ? 1 : 0);
    for (std::uint32_t j = 0; j < n; ++j) {
      const JointLayout& jl = l.joints[j];
      const bool rekeyed = index[j] != committed_.rot_index[j];
      for (int c = 0; c < 9; ++c) {
        if (!streamed(jl, c) || (c < 3 && rekeyed)) continue;
        std::int64_t lo, hi;
        range_of(jl, c, lo, hi);
        const std::size_t at = std::size_t{j} * kComponents + static_cast<std::size_t>(c);
        const std::int64_t residual = value[at] - predict(committed_, j, c, tick, lo, hi);
        if (quiet(committed_, at) && !quiet_moves) {
          adapt(candidate_, at, 0);
          candidate_.last_sign[at] = 0;
          continue;
        }
        write_residual(w, candidate_.probs, residual, rice_k(candidate_.sum[at], candidate_.count[at]), candidate_.last_sign[at]);
        adapt(candidate_, at, zigzag(residual));
        candidate_.last_sign[at] = sign_of(residual);
      }
    }
  }
  w.finish();
  advance(candidate_, tick, key, index, value);
  has_candidate_ = true;
  if (info) *info = EncodeInfo{key, out.size() * 8};
  return {};
}

void Encoder::commit() {
  if (!has_candidate_) return;
  committed_ = candidate_;
  has_candidate_ = false;
  force_key_ = false;
}

// ---------------------------------------------------------------------------------------------
// Decoder
// ---------------------------------------------------------------------------------------------
Decoder::Decoder(std::shared_ptr<const StreamLayout> layout) : layout_(std::move(layout)) {
  init_state(state_, layout_->joint_count());
}

Status Decoder::decode(std::uint64_t tick, std::span<const std::uint8_t> bytes, DecodedPose& out) {
  const StreamLayout& l = *layout_;
  const std::uint32_t n = l.joint_count();
  if (state_.valid && tick <= state_.tick)
    return Status::error("decode: tick " + std::to_string(tick) + " is not after the reference tick " + std::to_string(state_.tick));
  if (l.format == Format::kMatrix) {
    BitReader r(bytes);
    if (r.read(8) != 1 || r.failed()) return Status::error("decode: MATRIX frames are key frames with a zero-padded first byte");
    if (bytes.size() != 1 + std::size_t{n} * 48) return Status::error("decode: MATRIX frame has the wrong size");
    scratch_.skinning.resize(n);
    for (std::uint32_t j = 0; j < n; ++j)
      for (float& f : scratch_.skinning[j].m) f = r.read_float();
    for (std::uint32_t j = 0; j < n; ++j)
      if (!finite(scratch_.skinning[j].m, 12)) return Status::error("decode: joint " + std::to_string(j) + ": non-finite matrix");
    next_ = state_;
    std::vector<std::uint8_t>& idx = work_.index;
    idx.assign(n, 3);
    std::vector<std::int64_t>& val = work_.value;
    val.assign(std::size_t{n} * kComponents, 0);
    advance(next_, tick, true, idx, val);
    std::swap(state_, next_);
    out.tick = tick;
    out.skinning = scratch_.skinning;
    out.model.clear();
    out.local.clear();
    return {};
  }

  RangeDecoder r(bytes);
  const bool key = r.read(1) == 1;
  if (!key && !state_.valid) return Status::error("decode: delta frame without a reference (no key frame yet)");
  next_ = state_;
  std::vector<std::uint8_t>& index = work_.index;
  index = state_.rot_index;
  std::vector<std::int64_t>& value = work_.value;
  value.assign(std::size_t{n} * kComponents, 0);
  auto read_rotation = [&](std::uint32_t j) -> bool {
    const JointLayout& jl = l.joints[j];
    index[j] = static_cast<std::uint8_t>(r.read(2));
    const std::int64_t qmax = jl.rotation_qmax;
    for (int c = 0; c < 3; ++c) {
      const std::int64_t q = static_cast<std::int64_t>(r.read(jl.rotation_bits)) - qmax;
      if (q < -qmax || q > qmax) return false;
      value[std::size_t{j} * kComponents + static_cast<std::size_t>(c)] = q;
    }
    return !r.failed();
  };
  auto checked_add = [](std::int64_t base, std::uint64_t u, std::int64_t lo, std::int64_t hi, std::int64_t& outv) {
    const std::int64_t d = unzigzag(u);
    if (u > static_cast<std::uint64_t>(kMaxResidual) * 2) return false;
    outv = base + d;
    return outv >= lo && outv <= hi;
  };

  if (key) {
    bool any_t = false, any_s = false;
    for (const JointLayout& jl : l.joints) {
      any_t = any_t || (jl.streams & kStreamTranslation);
      any_s = any_s || (jl.streams & kStreamScale);
    }
    const unsigned kt = any_t ? static_cast<unsigned>(r.read(5)) : 0, ks = any_s ? static_cast<unsigned>(r.read(5)) : 0;
    for (std::uint32_t j = 0; j < n; ++j) {
      if ((l.joints[j].streams & kStreamRotation) && !read_rotation(j))
        return Status::error("decode: key frame: joint " + std::to_string(j) + ": bad rotation");
      for (int c = 3; c < 9; ++c) {
        if (!streamed(l.joints[j], c)) continue;
        const std::uint64_t u = r.read_rice(c < 6 ? kt : ks);
        if (r.failed() || !checked_add(key_base(l, j, c), u, -kMaxFixed, kMaxFixed, value[std::size_t{j} * kComponents + static_cast<std::size_t>(c)]))
          return Status::error("decode: key frame: joint " + std::to_string(j) + ": bad value");
      }
    }
  } else {
    const std::uint64_t count = r.read_exp_golomb();
    if (r.failed() || count > n) return Status::error("decode: bad re-key count");
    std::vector<std::uint8_t>& rekeyed = work_.flags;
    rekeyed.assign(n, 0);
    std::uint64_t next_joint = 0;
    for (std::uint64_t i = 0; i < count; ++i) {
      const std::uint64_t gap = r.read_exp_golomb();
      if (r.failed() || gap >= n || next_joint + gap >= n) return Status::error("decode: bad re-keyed joint index");
      const auto j = static_cast<std::uint32_t>(next_joint + gap);
      next_joint = j + 1u;
      if (!(l.joints[j].streams & kStreamRotation) || !read_rotation(j))
        return Status::error("decode: re-keyed joint " + std::to_string(j) + ": bad rotation");
      rekeyed[j] = 1;
    }
    bool any_quiet = false;
    for (std::uint32_t j = 0; j < n; ++j)
      for (int c = 0; c < 9; ++c)
        any_quiet = any_quiet || (streamed(l.joints[j], c) && !(c < 3 && rekeyed[j]) &&
                                  quiet(state_, std::size_t{j} * kComponents + static_cast<std::size_t>(c)));
    const bool quiet_moves = any_quiet ? r.decode_bit(next_.probs[kQuietProb]) == 1 : false;
    for (std::uint32_t j = 0; j < n; ++j) {
      const JointLayout& jl = l.joints[j];
      for (int c = 0; c < 9; ++c) {
        if (!streamed(jl, c) || (c < 3 && rekeyed[j])) continue;
        std::int64_t lo, hi;
        range_of(jl, c, lo, hi);
        const std::size_t at = std::size_t{j} * kComponents + static_cast<std::size_t>(c);
        if (quiet(state_, at) && !quiet_moves) {
          value[at] = predict(state_, j, c, tick, lo, hi);
          adapt(next_, at, 0);
          next_.last_sign[at] = 0;
          continue;
        }
        std::int64_t residual = 0;
        if (!read_residual(r, next_.probs, rice_k(next_.sum[at], next_.count[at]), next_.last_sign[at], residual) ||
            !checked_add(predict(state_, j, c, tick, lo, hi), zigzag(residual), lo, hi, value[at]))
          return Status::error("decode: delta frame: joint " + std::to_string(j) + ": bad residual");
        adapt(next_, at, zigzag(residual));
        next_.last_sign[at] = sign_of(residual);
      }
    }
  }
  if (!r.at_clean_end()) return Status::error("decode: frame has trailing or missing bits");
  advance(next_, tick, key, index, value);
  reconstruct(l, next_, scratch_);
  std::swap(state_, next_);
  out.tick = tick;
  out.model = scratch_.model;
  out.local = scratch_.local;
  out.skinning.clear();
  return {};
}

}  // namespace posecast::codec
