#include "core/bake/weighted_resample.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/asset/curve_segment.h"

namespace posecast {

namespace {

CurveSegment component(const Key& a, const Key& b, int c) {
  return {a.time,
          b.time,
          a.value[c],
          b.value[c],
          a.out_tangent[c],
          b.in_tangent[c],
          (a.weighted_mode & 2u) ? a.out_weight[c] : kDefaultTangentWeight,
          (b.weighted_mode & 1u) ? b.in_weight[c] : kDefaultTangentWeight};
}

bool segment_weighted(const Key& a, const Key& b, int components) {
  if (!(b.time > a.time)) return false;
  for (int c = 0; c < components; ++c) {
    const CurveSegment g = component(a, b, c);
    if (!is_stepped(g) && is_weighted(g)) return true;
  }
  return false;
}

bool finite_as_float(double v) { return std::isfinite(static_cast<float>(v)); }

// Keys at `times` (times[0] = a.time, times.back() = b.time, increasing) on the exact segment
// a -> b: the first and last are a and b with the slopes that face the segment replaced where it
// is weighted.
void make_keys(const Key& a, const Key& b, int components, const std::vector<float>& times, std::vector<Key>& keys) {
  const std::size_t n = times.size() - 1;
  keys.assign(n + 1, Key{});
  keys[0] = a;
  keys[n] = b;
  for (std::size_t j = 0; j <= n; ++j) {
    keys[j].time = times[j];
    keys[j].weighted_mode = 0;
    keys[j].in_weight = keys[j].out_weight = glm::vec4(static_cast<float>(kDefaultTangentWeight));
  }
  const float inf = std::numeric_limits<float>::infinity();
  for (int c = 0; c < components; ++c) {
    const CurveSegment g = component(a, b, c);
    if (is_stepped(g)) {  // K3 stays stepped: every piece holds v0
      for (std::size_t j = 1; j < n; ++j) {
        keys[j].value[c] = a.value[c];
        keys[j].in_tangent[c] = keys[j].out_tangent[c] = inf;
      }
      continue;
    }
    const bool weighted = is_weighted(g);
    std::vector<double> slope(n + 1);
    for (std::size_t j = 0; j <= n; ++j) {
      const CurveSample r = evaluate(g, keys[j].time);
      if (j > 0 && j < n) keys[j].value[c] = static_cast<float>(r.value);
      slope[j] = r.slope;
    }
    auto secant = [&](std::size_t j0) {
      return (static_cast<double>(keys[j0 + 1].value[c]) - keys[j0].value[c]) /
             (static_cast<double>(keys[j0 + 1].time) - keys[j0].time);
    };
    for (std::size_t j = 0; j <= n; ++j) {
      // A vertical tangent (or one beyond float) becomes each side's chord.
      const bool ok = finite_as_float(slope[j]);
      if (j < n && (j > 0 || weighted)) keys[j].out_tangent[c] = static_cast<float>(ok ? slope[j] : secant(j));
      if (j > 0 && (j < n || weighted)) keys[j].in_tangent[c] = static_cast<float>(ok ? slope[j] : secant(j - 1));
    }
  }
}

// The worst relative error of the piece k0 -> k1 against the exact segment a -> b.
double piece_error(const Key& a, const Key& b, int components, const Key& k0, const Key& k1) {
  double worst = 0.0;
  const double h = static_cast<double>(k1.time) - k0.time;
  for (int c = 0; c < components; ++c) {
    const CurveSegment g = component(a, b, c);
    if (is_stepped(g)) continue;
    const double scale = std::max({1.0, std::abs(g.v0), std::abs(g.v1)});
    for (double s : {0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875}) {
      const double exact = evaluate(g, k0.time + h * s).value;
      // The piece as the runtime reads it (K4, from the float keys the bake stores).
      const CurveSegment piece{0.0, h, k0.value[c], k1.value[c], k0.out_tangent[c], k1.in_tangent[c]};
      const double approx = evaluate(piece, h * s).value;
      worst = std::max(worst, std::abs(exact - approx) / scale);
    }
  }
  return worst;
}

// Segment a -> b as Hermite pieces: every piece over the tolerance is halved (in time), round
// after round, until all hold it or none can be halved (max_depth, float time, max_pieces).
// Halving only where the error is puts the keys where the curve bends (a weight near 0) or
// stands up (a vertical tangent), instead of everywhere.
double resample_segment(const Key& a, const Key& b, int components, const WeightedResampleOptions& options,
                        std::vector<Key>& keys) {
  std::vector<float> times = {a.time, b.time}, next;
  const double min_piece = (static_cast<double>(b.time) - a.time) / static_cast<double>(std::size_t{1} << options.max_depth);
  std::vector<double> errors, last_errors;
  std::vector<Key> last;
  const auto same = [](const Key& x, const Key& y) {
    return x.time == y.time && x.value == y.value && x.in_tangent == y.in_tangent && x.out_tangent == y.out_tangent;
  };
  for (;;) {
    make_keys(a, b, components, times, keys);
    errors.resize(times.size() - 1);
    // A piece whose two keys did not change keeps last round's error (most of them: only the
    // halved pieces and, at a vertical tangent, their neighbours change).
    std::size_t p = 0;
    for (std::size_t j = 0; j + 1 < keys.size(); ++j) {
      while (p + 1 < last.size() && last[p].time < keys[j].time) ++p;
      const bool kept = p + 1 < last.size() && same(last[p], keys[j]) && same(last[p + 1], keys[j + 1]);
      errors[j] = kept ? last_errors[p] : piece_error(a, b, components, keys[j], keys[j + 1]);
    }
    last = keys;
    last_errors = errors;
    next.clear();
    std::size_t pieces = errors.size();
    for (std::size_t j = 0; j < errors.size(); ++j) {
      next.push_back(times[j]);
      const double h = static_cast<double>(times[j + 1]) - times[j];
      if (errors[j] <= options.tolerance || pieces >= options.max_pieces || h < 1.5 * min_piece) continue;
      const float mid = static_cast<float>(0.5 * (static_cast<double>(times[j]) + times[j + 1]));
      if (mid > times[j] && mid < times[j + 1]) {
        next.push_back(mid);
        ++pieces;
      }
    }
    next.push_back(times.back());
    if (next.size() == times.size()) break;
    times.swap(next);
  }
  return errors.empty() ? 0.0 : *std::max_element(errors.begin(), errors.end());
}

}  // namespace

bool has_weighted_segments(const Channel& channel, int components) {
  if (channel.interpolation != Interpolation::kHermite) return false;
  for (std::size_t k = 0; k + 1 < channel.keys.size(); ++k)
    if (segment_weighted(channel.keys[k], channel.keys[k + 1], components)) return true;
  return false;
}

WeightedResampleResult resample_weighted(const Channel& channel, int components, const WeightedResampleOptions& options) {
  WeightedResampleResult out;
  out.channel.interpolation = channel.interpolation;
  const std::vector<Key>& src = channel.keys;
  std::vector<Key>& dst = out.channel.keys;
  std::vector<Key> best;
  for (std::size_t k = 0; k < src.size(); ++k) {
    if (k + 1 == src.size() || !segment_weighted(src[k], src[k + 1], components)) {
      // The key as it is, unless the weighted segment before it already wrote it.
      if (k == 0 || !segment_weighted(src[k - 1], src[k], components)) dst.push_back(src[k]);
      continue;
    }
    const double err = resample_segment(src[k], src[k + 1], components, options, best);
    if (err > options.tolerance) out.unmet_segments.push_back(k);
    out.max_error = std::max(out.max_error, err);
    // best[0] is src[k] with the out slopes that face this segment replaced; where the previous
    // segment was weighted too, its last piece already wrote src[k] with the in slopes replaced.
    if (k > 0 && segment_weighted(src[k - 1], src[k], components))
      dst.back().out_tangent = best[0].out_tangent;
    else
      dst.push_back(best[0]);
    out.added_keys += best.size() - 2;
    dst.insert(dst.end(), best.begin() + 1, best.end());
    if (out.added_keys > options.max_added_keys) {
      out.over_budget = true;
      break;
    }
  }
  for (Key& key : dst) {
    key.weighted_mode = 0;
    key.in_weight = key.out_weight = glm::vec4(static_cast<float>(kDefaultTangentWeight));
  }
  return out;
}

}  // namespace posecast
