// Key lookup: the segment search that sampling does for every channel of every contributor
// (spec K2: the last key with time <= t). posecast bakes a uniform time index per time group
// (BakedTimeGroup buckets; cpu::locate_segment, transcribed line by line as find_key in
// shaders/pose_sample_blend.glsl), so the cost does not grow with the key count. The seed
// searched linearly from the first key; binary search is the usual alternative. Google
// Benchmark, one clip of N keys at 30 keys/s, random sample times (the *Crowded cases: half of
// the keys 0.1 ms apart, sampled there):
//   build/release/bench/posecast_bench_key_lookup
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "core/runtime/cpu/sampling.h"
#include "core/workloads/pose_workloads.h"

namespace posecast {
namespace {

struct Fixture {
  std::shared_ptr<BakedRig> rig;
  const baked::BakedTimeGroup* group = nullptr;
  std::vector<float> times;  // sample times, uniformly random over the clip
};

// crowded: the second half of the keys 0.1 ms apart right after the first (30 keys/s), as K5
// resampling or a clip that holds still and then moves fast leaves them, and the sample times
// within that crowd, where a one-bucket-per-key index walks the longest.
Fixture make(std::uint32_t keys, bool crowded = false) {
  Rig rig;
  rig.skeleton.joint_names = {"root"};
  rig.skeleton.parents = {-1};
  rig.skeleton.bind_pose = {Transform{}};
  rig.skeleton.inverse_bind = {glm::mat4(1.0f)};
  Clip clip;
  clip.name = "long";
  const std::uint32_t even = crowded ? keys / 2 : keys;
  auto key_time = [&](std::uint32_t k) {
    return k < even ? static_cast<float>(k) / 30.0f
                    : static_cast<float>(even) / 30.0f + 1e-4f * static_cast<float>(k - even + 1);
  };
  clip.duration = key_time(keys - 1);
  JointTrack tr;
  tr.joint_name = "root";
  tr.rotation.interpolation = Interpolation::kHermite;
  std::mt19937 rng(keys);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (std::uint32_t k = 0; k < keys; ++k) {
    Key key;
    key.time = key_time(k);
    key.value = glm::normalize(glm::vec4(0.1f * u(rng), 0.1f * u(rng), 0.1f * u(rng), 1.0f));
    tr.rotation.keys.push_back(key);
  }
  clip.tracks.push_back(tr);
  rig.clips.push_back(clip);
  Diagnostics diag;
  Fixture f;
  f.rig = workloads::bake_pose_rig(rig, diag);
  if (!f.rig || f.rig->time_groups.empty()) return f;
  f.group = &f.rig->time_groups[0];
  std::uniform_real_distribution<float> t(crowded ? key_time(even) : 0.0f, clip.duration);
  for (int i = 0; i < 4096; ++i) f.times.push_back(t(rng));
  return f;
}

template <class Lookup>
void run(benchmark::State& state, Lookup lookup, bool crowded = false) {
  const Fixture f = make(static_cast<std::uint32_t>(state.range(0)), crowded);
  if (!f.group) {
    state.SkipWithError("bake failed");
    return;
  }
  std::uint64_t sum = 0;
  std::size_t i = 0;
  for (auto _ : state) {
    sum += lookup(f, f.times[i]);
    i = (i + 1) & 4095;
  }
  benchmark::DoNotOptimize(sum);
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}

// posecast: the baked uniform index, then at most a few steps (cpu::locate_segment).
void BM_BucketIndex(benchmark::State& state) {
  run(state, [](const Fixture& f, float t) { return cpu::locate_segment(*f.rig, *f.group, t).key; });
}

void BM_BucketIndexCrowded(benchmark::State& state) {
  run(state, [](const Fixture& f, float t) { return cpu::locate_segment(*f.rig, *f.group, t).key; }, true);
  state.counters["buckets_per_key"] =
      static_cast<double>(make(static_cast<std::uint32_t>(state.range(0)), true).group->bucket_count) /
      static_cast<double>(state.range(0));
}

// The seed: linear search from the first key.
void BM_LinearFromFirstKey(benchmark::State& state) {
  run(state, [](const Fixture& f, float t) {
    const float* times = f.rig->key_times.data() + f.group->first_time;
    std::uint32_t k = 0;
    while (k + 1 < f.group->key_count && times[k + 1] <= t) ++k;
    return k;
  });
}

std::uint32_t binary_search(const Fixture& f, float t) {
  const float* times = f.rig->key_times.data() + f.group->first_time;
  const float* it = std::upper_bound(times, times + f.group->key_count, t);
  return static_cast<std::uint32_t>(std::max<std::ptrdiff_t>(it - times - 1, 0));
}
void BM_BinarySearch(benchmark::State& state) { run(state, binary_search); }
void BM_BinarySearchCrowded(benchmark::State& state) { run(state, binary_search, true); }

BENCHMARK(BM_BucketIndex)->RangeMultiplier(8)->Range(8, 32768);
BENCHMARK(BM_LinearFromFirstKey)->RangeMultiplier(8)->Range(8, 32768);
BENCHMARK(BM_BinarySearch)->RangeMultiplier(8)->Range(8, 32768);
BENCHMARK(BM_BucketIndexCrowded)->RangeMultiplier(8)->Range(64, 4096);
BENCHMARK(BM_BinarySearchCrowded)->RangeMultiplier(8)->Range(64, 4096);

}  // namespace
}  // namespace posecast

BENCHMARK_MAIN();
