// Client-side cost of the pose stream: applying one frame of N Fox-shaped units to a PoseStore
// (decode + interpolation buffer push) and sampling the whole palette for the shader. Prints
// numbers; never fails on timing.
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "posecast/client/pose_store.h"
#include "sdk/sdk_test_support.h"

namespace pc = posecast::client;
namespace codec = posecast::codec;

namespace {

constexpr std::uint64_t kFrames = 256;  // pre-encoded frames, replayed in a loop

struct Stream {
  explicit Stream(codec::Format format, std::size_t units) : rig(pc::testing::fox_like_rig()) {
    layout = pc::testing::layout_of(rig, format);
    std::vector<std::unique_ptr<pc::testing::ServerUnit>> server;
    for (std::size_t u = 0; u < units; ++u) server.push_back(std::make_unique<pc::testing::ServerUnit>(rig, layout, u + 1));
    packets.resize(kFrames);
    keys.resize(kFrames);
    for (std::uint64_t f = 0; f < kFrames; ++f)
      for (auto& s : server) {
        s->step(f + 1, 1.0f / 30);
        packets[f].push_back(s->packet());
        keys[f].push_back(s->key());
      }
  }
  void reset(pc::PoseStore& store) const {
    store.clear();
    store.set_layout(0, codec::serialize_layout(*layout));
    store.set_rig(0, pc::testing::rig_info_of(rig));
  }
  codec::CodecRig rig;
  std::shared_ptr<const codec::StreamLayout> layout;
  std::vector<std::vector<std::vector<std::uint8_t>>> packets;  // [frame][unit]
  std::vector<std::vector<bool>> keys;
};

void apply_frames(benchmark::State& state, codec::Format format) {
  const std::size_t units = static_cast<std::size_t>(state.range(0));
  const Stream stream(format, units);
  pc::PoseStore store;
  std::vector<pc::PacketView> views(units);
  std::uint64_t f = 0, bytes = 0;
  stream.reset(store);
  for (auto _ : state) {
    if (f == kFrames) {  // replay: a fresh store, ticks start again
      state.PauseTiming();
      stream.reset(store);
      f = 0;
      state.ResumeTiming();
    }
    for (std::size_t u = 0; u < units; ++u) {
      views[u] = pc::PacketView{static_cast<pc::UnitId>(u), 0, stream.packets[f][u], stream.keys[f][u], {}};
      bytes += stream.packets[f][u].size();
    }
    const pc::FrameResult r = store.apply(pc::FrameView{f + 1, views, {}});
    benchmark::DoNotOptimize(r.decoded);
    ++f;
  }
  state.counters["units"] = static_cast<double>(units);
  state.counters["us_per_unit"] = benchmark::Counter(static_cast<double>(state.iterations() * units),
                                                     benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["bytes_per_unit"] = static_cast<double>(bytes) / static_cast<double>(state.iterations() * units);
}

void BM_ApplyFrame_MODEL(benchmark::State& s) { apply_frames(s, codec::Format::kModel); }
void BM_ApplyFrame_LOCAL(benchmark::State& s) { apply_frames(s, codec::Format::kLocal); }
void BM_ApplyFrame_MATRIX(benchmark::State& s) { apply_frames(s, codec::Format::kMatrix); }
BENCHMARK(BM_ApplyFrame_MODEL)->Arg(50)->Arg(500);
BENCHMARK(BM_ApplyFrame_LOCAL)->Arg(50)->Arg(500);
BENCHMARK(BM_ApplyFrame_MATRIX)->Arg(50)->Arg(500);

void BM_SamplePalette(benchmark::State& state) {
  const std::size_t units = static_cast<std::size_t>(state.range(0));
  const Stream stream(codec::Format::kLocal, units);
  pc::PoseStore store;
  stream.reset(store);
  std::vector<pc::PacketView> views(units);
  for (std::uint64_t f = 0; f < 8; ++f) {
    for (std::size_t u = 0; u < units; ++u)
      views[u] = pc::PacketView{static_cast<pc::UnitId>(u), 0, stream.packets[f][u], stream.keys[f][u], {}};
    store.apply(pc::FrameView{f + 1, views, {}});
  }
  std::vector<pc::UnitId> ids;
  store.units(ids);
  std::vector<pc::Mat34> palette(units * stream.rig.joint_count());
  std::vector<pc::SkinInstance> instances(units);
  double t = 5.0 / 30;
  for (auto _ : state) {
    const pc::Status s = store.sample_palette(t, ids, palette, instances);
    benchmark::DoNotOptimize(s.message.size());
    benchmark::DoNotOptimize(palette.data());
    t += 1e-4;
    if (t > 7.0 / 30) t = 5.0 / 30;
  }
  state.counters["us_per_unit"] = benchmark::Counter(static_cast<double>(state.iterations() * units),
                                                     benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_SamplePalette)->Arg(50)->Arg(500);

}  // namespace

BENCHMARK_MAIN();
