#include "posecast/client/pose_store.h"

#include <algorithm>
#include <cmath>

namespace posecast::client {
namespace {

std::string unit_label(UnitId unit) { return "unit " + std::to_string(unit); }

}  // namespace

PoseStore::PoseStore(codec::InterpolationOptions interpolation) : interpolation_(interpolation) {
  root_frame_.model.resize(1);
}

Status PoseStore::set_layout(std::uint32_t rig, std::span<const std::uint8_t> layout_blob) {
  {
    std::lock_guard lock(mutex_);
    const auto it = rigs_.find(rig);
    if (it != rigs_.end() && it->second.layout && std::equal(layout_blob.begin(), layout_blob.end(),
                                                             it->second.blob.begin(), it->second.blob.end()))
      return {};  // the same layout again (e.g. after a settings change): the units keep their streams
  }
  auto layout = std::make_shared<codec::StreamLayout>();
  if (Status s = codec::parse_layout(layout_blob, *layout); !s.ok())
    return Status::error("rig " + std::to_string(rig) + ": stream layout: " + s.message);
  std::lock_guard lock(mutex_);
  Rig& r = rigs_[rig];
  if (r.info && r.info->joint_count() != layout->joint_count())
    return Status::error("rig " + std::to_string(rig) + ": stream layout has " + std::to_string(layout->joint_count()) +
                         " joints, the rig's metadata " + std::to_string(r.info->joint_count()));
  r.layout = std::move(layout);
  r.blob.assign(layout_blob.begin(), layout_blob.end());
  return {};
}

Status PoseStore::set_rig(std::uint32_t rig, std::shared_ptr<const RigInfo> info) {
  if (!info) return Status::error("rig " + std::to_string(rig) + ": no metadata");
  if (Status s = validate_rig(*info); !s.ok()) return s;
  std::lock_guard lock(mutex_);
  Rig& r = rigs_[rig];
  if (r.layout && r.layout->joint_count() != info->joint_count())
    return Status::error("rig " + std::to_string(rig) + ": metadata has " + std::to_string(info->joint_count()) +
                         " joints, the stream layout " + std::to_string(r.layout->joint_count()));
  r.info = std::move(info);
  for (auto& [id, unit] : units_)
    if (unit.rig == rig) unit.stream->set_rig(r.info);
  return {};
}

std::shared_ptr<const RigInfo> PoseStore::rig(std::uint32_t rig) const {
  std::lock_guard lock(mutex_);
  const auto it = rigs_.find(rig);
  return it == rigs_.end() ? nullptr : it->second.info;
}

bool PoseStore::has_layout(std::uint32_t rig) const {
  std::lock_guard lock(mutex_);
  const auto it = rigs_.find(rig);
  return it != rigs_.end() && it->second.layout != nullptr;
}

void PoseStore::set_tick_seconds(double tick_seconds) {
  std::lock_guard lock(mutex_);
  interpolation_.tick_seconds = tick_seconds;
  units_.clear();
  latest_tick_ = 0;
}

void PoseStore::clear() {
  std::lock_guard lock(mutex_);
  units_.clear();
  latest_tick_ = 0;
}

Status PoseStore::apply_packet(const PacketView& p, std::uint64_t tick) {
  const auto rig_it = rigs_.find(p.rig);
  if (rig_it == rigs_.end() || !rig_it->second.layout)
    return Status::error(unit_label(p.unit) + ": rig " + std::to_string(p.rig) + " has no stream layout");
  const Rig& rig = rig_it->second;
  Trs root = codec::identity_trs();
  const bool has_root = !p.root.empty();
  if (has_root) {
    if (p.root.size() != 12) return Status::error(unit_label(p.unit) + ": root transform of " + std::to_string(p.root.size()) + " floats, not 12");
    Mat34 m;
    for (int k = 0; k < 12; ++k) {
      m.m[k] = p.root[static_cast<std::size_t>(k)];
      if (!std::isfinite(m.m[k])) return Status::error(unit_label(p.unit) + ": root transform is not finite");
    }
    root = codec::decompose(m);
  }
  auto it = units_.find(p.unit);
  const bool restart = it == units_.end() || it->second.rig != p.rig || &it->second.stream->layout() != rig.layout.get();
  if (restart) {
    if (!p.key) {
      if (it != units_.end()) units_.erase(it);
      return Status::error(unit_label(p.unit) + ": delta packet without a key packet before it");
    }
    // A joint count mismatch was refused by set_rig / set_layout; keep the rig for skinning.
    Unit fresh{p.rig, std::make_unique<UnitStream>(rig.layout, rig.info, interpolation_),
               codec::InterpolationBuffer(Format::kModel, 1, interpolation_), codec::identity_trs()};
    if (Status s = fresh.stream->decode(tick, p.packet); !s.ok()) {
      if (it != units_.end()) units_.erase(it);
      return Status::error(unit_label(p.unit) + ": " + s.message);
    }
    fresh.last_root = has_root ? root : (it != units_.end() ? it->second.last_root : codec::identity_trs());
    if (it == units_.end()) it = units_.emplace(p.unit, std::move(fresh)).first;
    else it->second = std::move(fresh);
  } else {
    if (Status s = it->second.stream->decode(tick, p.packet); !s.ok()) {
      units_.erase(it);
      return Status::error(unit_label(p.unit) + ": " + s.message);
    }
    if (has_root) it->second.last_root = root;
  }
  root_frame_.tick = tick;
  root_frame_.model[0] = it->second.last_root;
  it->second.root.push(root_frame_);
  return {};
}

FrameResult PoseStore::apply(const FrameView& frame) {
  std::lock_guard lock(mutex_);
  FrameResult result;
  if (frame.tick <= latest_tick_ && latest_tick_ != 0) {
    result.failed = static_cast<std::uint32_t>(frame.units.size());
    result.first_error = "frame tick " + std::to_string(frame.tick) + " is not after the last frame's tick " +
                         std::to_string(latest_tick_);
    return result;
  }
  for (UnitId u : frame.removed) units_.erase(u);
  if (frame.full_key) {
    // The server lists units in ascending order; search that way when it holds.
    const auto by_unit = [](const PacketView& a, const PacketView& b) { return a.unit < b.unit; };
    const bool sorted = std::is_sorted(frame.units.begin(), frame.units.end(), by_unit);
    std::erase_if(units_, [&](const auto& entry) {
      if (sorted) {
        const PacketView key{entry.first, 0, {}, false, {}};
        return !std::binary_search(frame.units.begin(), frame.units.end(), key, by_unit);
      }
      return std::none_of(frame.units.begin(), frame.units.end(), [&](const PacketView& p) { return p.unit == entry.first; });
    });
  }
  for (const PacketView& p : frame.units) {
    if (Status s = apply_packet(p, frame.tick); !s.ok()) {
      if (result.failed++ == 0) result.first_error = s.message;
    } else {
      ++result.decoded;
    }
  }
  latest_tick_ = frame.tick;
  return result;
}

std::uint64_t PoseStore::latest_tick() const {
  std::lock_guard lock(mutex_);
  return latest_tick_;
}

double PoseStore::latest_time() const {
  std::lock_guard lock(mutex_);
  return static_cast<double>(latest_tick_) * interpolation_.tick_seconds;
}

void PoseStore::units(std::vector<UnitId>& out) const {
  std::lock_guard lock(mutex_);
  out.clear();
  for (const auto& [id, unit] : units_) out.push_back(id);
  std::sort(out.begin(), out.end());
}

bool PoseStore::contains(UnitId unit) const {
  std::lock_guard lock(mutex_);
  return units_.count(unit) != 0;
}

const PoseStore::Unit* PoseStore::find(UnitId unit) const {
  const auto it = units_.find(unit);
  return it == units_.end() ? nullptr : &it->second;
}

std::uint32_t PoseStore::joint_count(UnitId unit) const {
  std::lock_guard lock(mutex_);
  const Unit* u = find(unit);
  return u ? u->stream->joint_count() : 0;
}

bool PoseStore::sample_model(UnitId unit, double time, std::span<Trs> out) const {
  std::lock_guard lock(mutex_);
  const Unit* u = find(unit);
  return u && u->stream->sample_model(time, out);
}

bool PoseStore::sample_skinning(UnitId unit, double time, std::span<Mat34> out) const {
  std::lock_guard lock(mutex_);
  const Unit* u = find(unit);
  return u && u->stream->sample_skinning(time, out);
}

bool PoseStore::sample_root(UnitId unit, double time, Mat34& out) const {
  std::lock_guard lock(mutex_);
  const Unit* u = find(unit);
  Trs t;
  if (!u || !u->root.sample_model(time, std::span<Trs>(&t, 1))) return false;
  out = codec::to_mat34(t);
  return true;
}

Status PoseStore::latest(UnitId unit, const PoseOut& out, std::uint64_t* tick) const {
  std::lock_guard lock(mutex_);
  const Unit* u = find(unit);
  if (!u) return Status::error(unit_label(unit) + ": no pose");
  if (Status s = u->stream->latest(out); !s.ok()) return Status::error(unit_label(unit) + ": " + s.message);
  if (tick) *tick = u->stream->latest_tick();
  return {};
}

Status PoseStore::sample_palette(double time, std::span<const UnitId> units, std::span<Mat34> palette,
                                 std::span<SkinInstance> instances, std::size_t* used) const {
  std::lock_guard lock(mutex_);
  if (instances.size() != units.size())
    return Status::error("palette: " + std::to_string(instances.size()) + " instances for " + std::to_string(units.size()) + " units");
  std::size_t total = 0;
  for (UnitId id : units) {
    const Unit* u = find(id);
    if (!u) return Status::error("palette: " + unit_label(id) + " has no pose");
    if (u->stream->format() != Format::kMatrix && !u->stream->rig())
      return Status::error("palette: " + unit_label(id) + ": the rig's inverse binds are not known");
    total += u->stream->joint_count();
  }
  if (total > palette.size())
    return Status::error("palette: " + std::to_string(total) + " matrices needed, " + std::to_string(palette.size()) + " given");
  std::size_t offset = 0;
  for (std::size_t i = 0; i < units.size(); ++i) {
    const Unit& u = *find(units[i]);
    const std::uint32_t n = u.stream->joint_count();
    u.stream->sample_skinning(time, palette.subspan(offset, n));
    Trs root;
    u.root.sample_model(time, std::span<Trs>(&root, 1));
    const Mat34 r = codec::to_mat34(root);
    SkinInstance& inst = instances[i];
    std::copy(std::begin(r.m), std::end(r.m), std::begin(inst.root));
    inst.palette_offset = static_cast<std::uint32_t>(offset);
    inst.joint_count = n;
    inst.pad[0] = inst.pad[1] = 0;
    offset += n;
  }
  if (used) *used = offset;
  return {};
}

}  // namespace posecast::client
