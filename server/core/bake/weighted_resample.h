// K5 weighted segments resampled into K4 Hermite keys. The runtime (CPU and GPU, from the same
// baked buffers) evaluates only K4 polynomials: a weighted segment needs x(u) = s solved per
// sample, so the baker replaces it with Hermite pieces whose keys lie on the exact curve, with
// its exact slopes, and adds pieces until the error bound holds.
#pragma once

#include <cstddef>
#include <vector>

#include "core/asset/clip.h"

namespace posecast {

struct WeightedResampleOptions {
  // Largest |exact - resampled| of a component, relative to max(1, |v0|, |v1|) of its segment.
  double tolerance = 1e-5;
  std::size_t max_pieces = 256;  // per source segment
  // No piece is shorter than the segment / 2^max_depth: keys crowd around a vertical tangent at
  // most ~2 per halving, so the K2 lookup's walk within one time bucket stays short.
  unsigned max_depth = 10;
  // Stop once this many keys were added (a bound on time and memory for hostile input).
  std::size_t max_added_keys = std::size_t{1} << 18;
};

struct WeightedResampleResult {
  Channel channel;               // the same curve with K4 keys only (no weights)
  std::size_t added_keys = 0;
  double max_error = 0.0;        // the worst relative error measured (8 points per piece)
  // Source key indices k of the segments k -> k+1 left above the tolerance: a vertical tangent
  // inside (both weights near 1: y ~ (t - t*)^(1/3)), which no piece of max_depth follows.
  std::vector<std::size_t> unmet_segments;
  bool over_budget = false;      // max_added_keys reached: `channel` is incomplete
};

// Whether some segment of a Hermite channel has K5 weights other than 1/3 on a component of the
// first `components` that is neither stepped (K3) nor a jump.
bool has_weighted_segments(const Channel& channel, int components);

// Every weighted segment as Hermite pieces, halving those over the tolerance until all hold it
// (or max_depth, float time or max_pieces stops it); other segments and all key values and slopes outside
// the weighted ones are kept as they are.
WeightedResampleResult resample_weighted(const Channel& channel, int components,
                                         const WeightedResampleOptions& options = {});

}  // namespace posecast
