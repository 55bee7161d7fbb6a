#include "service/engine.h"

#include <cstdio>
#if defined(POSECAST_WITH_VULKAN)
#include "vulkan/vulkan_backend.h"
#endif

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "core/base/diagnostics.h"
#include "core/bake/baked_rig.h"
#include "core/import/rig_loader.h"
#include "core/import/unity/unity_import.h"
#include "core/runtime/cpu/cpu_backend.h"
#include "core/runtime/cpu/hierarchy.h"
#include "core/scenario/parameter_script.h"
#include "core/stream/codec_rig.h"
#include "posecast/v1/control.pb.h"
#include "posecast/v1/stream.pb.h"
#include "service/engine_impl.h"

namespace posecast::service {

namespace fs = std::filesystem;

namespace {

Status error(int code, std::string message) { return Status{code, std::move(message)}; }

std::string unit_label(UnitId u) { return "unit " + std::to_string(u); }

bool finite3(const v1::Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

// A wire Transform to a 3x4 matrix; validates (finite, unit rotation, positive scale).
Status to_matrix(const v1::Transform& t, const std::string& field, baked::Mat3x4& out) {
  baked::PoseTransform p{{0, 0, 0}, {0, 0, 0, 1}, {1, 1, 1}};
  if (t.has_translation()) {
    if (!finite3(t.translation())) return error(kInvalidArgument, field + ".translation: not finite");
    p.t[0] = t.translation().x();
    p.t[1] = t.translation().y();
    p.t[2] = t.translation().z();
  }
  if (t.has_rotation()) {
    const v1::Quat& q = t.rotation();
    const float c[4] = {q.x(), q.y(), q.z(), q.w()};
    for (float x : c)
      if (!std::isfinite(x)) return error(kInvalidArgument, field + ".rotation: not finite");
    const double len = std::sqrt(double(c[0]) * c[0] + double(c[1]) * c[1] + double(c[2]) * c[2] + double(c[3]) * c[3]);
    if (std::fabs(len - 1.0) > 1e-3)
      return error(kInvalidArgument, field + ".rotation: length " + std::to_string(len) + " is not 1 (within 1e-3)");
    for (int i = 0; i < 4; ++i) p.r[i] = static_cast<float>(c[i] / len);
  }
  if (t.has_scale()) {
    if (!finite3(t.scale())) return error(kInvalidArgument, field + ".scale: not finite");
    p.s[0] = t.scale().x();
    p.s[1] = t.scale().y();
    p.s[2] = t.scale().z();
    if (!(p.s[0] > 0.0f && p.s[1] > 0.0f && p.s[2] > 0.0f))
      return error(kInvalidArgument, field + ".scale: must be positive");
  }
  out = cpu::to_mat3x4(p);
  return {};
}

baked::Mat3x4 identity_matrix() {
  baked::Mat3x4 m{};
  m.m[0] = m.m[5] = m.m[10] = 1.0f;
  return m;
}

const char* param_type_name(std::uint32_t type) {
  switch (type) {
    case baked::PARAM_FLOAT: return "float";
    case baked::PARAM_INT: return "int";
    case baked::PARAM_BOOL: return "bool";
    case baked::PARAM_TRIGGER: return "trigger";
    default: return "unknown";
  }
}

// A validated parameter write.
struct ResolvedWrite {
  std::uint32_t parameter = 0;
  ParameterValue value;
};

Status resolve_assignment(const RigEntry& rig, const v1::ParameterAssignment& a, const std::string& field,
                          const std::string& who, ResolvedWrite& out) {
  const BakedRig& b = *rig.baked;
  std::uint32_t index = 0;
  switch (a.parameter_case()) {
    case v1::ParameterAssignment::kIndex:
      if (a.index() >= b.parameters.size())
        return error(kNotFound, field + ": " + who + " (rig \"" + rig.name + "\") has no parameter index " +
                                    std::to_string(a.index()) + " (" + std::to_string(b.parameters.size()) + " parameters)");
      index = a.index();
      break;
    case v1::ParameterAssignment::kName: {
      const int i = b.find_parameter(a.name());
      if (i < 0) return error(kNotFound, field + ": " + who + " (rig \"" + rig.name + "\") has no parameter \"" + a.name() + "\"");
      index = static_cast<std::uint32_t>(i);
      break;
    }
    default:
      return error(kInvalidArgument, field + ": no parameter (set index or name)");
  }
  const std::uint32_t type = b.parameters[index].type;
  const std::string pname = "parameter \"" + b.parameter_names[index] + "\" (" + param_type_name(type) + ")";
  const auto mismatch = [&](const char* given) {
    return error(kInvalidArgument, field + ": " + pname + " of " + who + " takes no " + given);
  };
  out.parameter = index;
  switch (a.value_case()) {
    case v1::ParameterAssignment::kFloatValue:
      if (type != baked::PARAM_FLOAT) return mismatch("float_value");
      if (!std::isfinite(a.float_value())) return error(kInvalidArgument, field + ": " + pname + " of " + who + ": value is not finite");
      out.value = ParameterValue::from_float(a.float_value());
      break;
    case v1::ParameterAssignment::kIntValue:
      if (type != baked::PARAM_INT) return mismatch("int_value");
      out.value = ParameterValue::from_int(a.int_value());
      break;
    case v1::ParameterAssignment::kBoolValue:
      if (type != baked::PARAM_BOOL) return mismatch("bool_value");
      out.value = ParameterValue::from_bool(a.bool_value());
      break;
    case v1::ParameterAssignment::kTrigger:
      if (type != baked::PARAM_TRIGGER) return mismatch("trigger");
      if (a.trigger() != v1::TRIGGER_ACTION_SET && a.trigger() != v1::TRIGGER_ACTION_RESET)
        return error(kInvalidArgument, field + ": " + pname + " of " + who + ": trigger action must be SET or RESET");
      out.value = ParameterValue::from_bool(a.trigger() == v1::TRIGGER_ACTION_SET);
      break;
    default:
      return error(kInvalidArgument, field + ": " + pname + " of " + who + ": no value");
  }
  return {};
}

Status check_layer_weight(const RigEntry& rig, const v1::LayerWeight& w, const std::string& field, const std::string& who) {
  if (w.layer() >= rig.baked->layers.size())
    return error(kNotFound, field + ": " + who + " (rig \"" + rig.name + "\") has no layer " + std::to_string(w.layer()));
  if (!std::isfinite(w.weight()) || w.weight() < 0.0f || w.weight() > 1.0f)
    return error(kInvalidArgument, field + ": layer weight must be in [0, 1]");
  return {};
}

void set_vec3(v1::Vec3* v, const float* f) {
  v->set_x(f[0]);
  v->set_y(f[1]);
  v->set_z(f[2]);
}

void fill_summary(const RigEntry& r, v1::RigSummary* s) {
  s->set_rig_id(r.world_rig);
  s->set_name(r.name);
  s->set_joint_count(r.baked->joint_count());
  s->set_parameter_count(static_cast<std::uint32_t>(r.baked->parameters.size()));
  s->set_layer_count(static_cast<std::uint32_t>(r.baked->layers.size()));
  s->set_unit_count(r.unit_count);
  s->set_metres_per_unit(r.metres_per_unit);
  s->set_source(r.source);
}

Status prepare_manifest(const std::string& path, float metres_per_unit, PreparedRig& out) {
  Rig rig;
  Diagnostics diag;
  // A manifest, or a Unity .controller beside the glTF that gives its skeleton (issue 5). The
  // importers report bad input as errors; an exception that still escapes one (a bug, or
  // bad_alloc) fails this request instead of the whole server.
  std::shared_ptr<const BakedRig> baked;
  try {
    if (!load_rig_source(path, rig, diag))
      return error(kFailedPrecondition, path + ": rig package has errors:\n" + diag.to_string());
    baked = bake_rig(rig, diag);
  } catch (const std::exception& e) {
    return error(kInternal, path + ": rig import failed: " + e.what());
  }
  if (!baked || !diag.ok()) return error(kFailedPrecondition, path + ": rig does not bake:\n" + diag.to_string());
  out.baked = std::move(baked);
  out.name = rig.name.empty() ? fs::path(path).stem().string() : rig.name;
  out.source = path;
  out.metres_per_unit = metres_per_unit > 0.0f ? metres_per_unit : rig.metres_per_unit;
  return {};
}

}  // namespace

Status prepare_rigs(const std::string& path_in, const std::string& rigs_dir, float metres_per_unit,
                    std::vector<PreparedRig>& out) {
  if (path_in.empty()) return error(kInvalidArgument, "path: empty");
  if (!std::isfinite(metres_per_unit) || metres_per_unit < 0.0f)
    return error(kInvalidArgument, "metres_per_unit: must be finite and >= 0");
  fs::path path(path_in);
  if (path.is_relative() && !rigs_dir.empty()) path = fs::path(rigs_dir) / path;
  std::error_code ec;
  if (!fs::exists(path, ec)) return error(kNotFound, path.string() + ": no such file or folder");
  std::vector<PreparedRig> rigs;
  if (fs::is_directory(path, ec)) {
    // The folder's and its direct sub-folders' rig manifests, or where a folder has none, its
    // Unity .controller files (find_rig_sources, docs/rig-package.md#rigs-folders).
    const std::vector<std::string> sources = find_rig_sources(path.string());
    if (sources.empty())
      return error(kNotFound, path.string() +
                                  ": no rig manifest (*.json with \"skeleton\" and \"controller\") and no Unity "
                                  ".controller in this folder or its direct sub-folders");
    for (const std::string& m : sources) {
      PreparedRig r;
      if (Status s = prepare_manifest(m, metres_per_unit, r); !s.ok()) return s;
      rigs.push_back(std::move(r));
    }
  } else {
    PreparedRig r;
    if (Status s = prepare_manifest(path.string(), metres_per_unit, r); !s.ok()) return s;
    rigs.push_back(std::move(r));
  }
  for (std::size_t i = 0; i < rigs.size(); ++i)
    for (std::size_t k = 0; k < i; ++k)
      if (rigs[i].name == rigs[k].name)
        return error(kAlreadyExists, rigs[i].source + ": rig name \"" + rigs[i].name + "\" also used by " + rigs[k].source);
  for (PreparedRig& r : rigs) out.push_back(std::move(r));
  return {};
}

// ---------------------------------------------------------------------------------------------

Engine::Engine(ServiceOptions options)
    : options_(std::move(options)), world_(WorldOptions{options_.threads}), impl_(std::make_unique<Impl>(*this)) {}

Engine::~Engine() { stop(); }

Status Engine::start(std::vector<PreparedRig> rigs) {
  if (options_.backend == "vulkan") {
#if defined(POSECAST_WITH_VULKAN)
    // --gpu-readback all: every tick brings the whole world back (history and streams read any
    // unit); streamed: only events and the units in some subscription's interest (selected
    // before each tick). A GPU failure later falls back to the CPU backend inside VulkanBackend.
    vk::VulkanBackendOptions bo;
    bo.device_selector = options_.device;
    const bool streamed = options_.gpu_readback != "all";
    bo.readback = streamed ? vk::Readback::kEvents : vk::Readback::kEverything;
    bo.fallback_threads = options_.threads;
    bo.fence_poll_us = options_.gpu_fence_poll_us;
    bo.log = [](const std::string& line) { std::fprintf(stderr, "posecastd: %s\n", line.c_str()); };
    auto backend = vk::VulkanBackend::create(bo);
    if (!backend.ok()) return error(kFailedPrecondition, "--backend vulkan: " + backend.status().message);
    world_.set_backend(backend.take());
    streamed_poses_ = state_on_gpu_ = streamed;
#else
    return error(kUnimplemented, "--backend vulkan: posecastd was built without Vulkan (POSECAST_WITH_VULKAN=OFF)");
#endif
  } else if (options_.backend == "cpu") {
    // --cpu-poses streamed: where a rig's poses are memoryless, only the streamed units' poses are
    // evaluated each tick (the others' when something syncs the World).
    if (options_.cpu_poses == "streamed") {
      world_.set_backend(std::make_unique<CpuBackend>(CpuBackendOptions{options_.threads, true}));
      streamed_poses_ = true;
    }
  } else {
    return error(kInvalidArgument, "--backend: unknown backend \"" + options_.backend + "\"");
  }
  v1::LoadRigResponse ignored;
  if (Status s = add_rigs(rigs, ignored); !s.ok()) return s;
  if (options_.demo_units > 0) {
    if (Status s = add_demo_units(); !s.ok()) return s;
  }
  impl_->init_history();
  thread_ = std::thread([this] { run(); });
  return {};
}

void Engine::stop() {
  {
    std::lock_guard lock(mutex_);
    if (stopping_) {
      if (thread_.joinable() && std::this_thread::get_id() != thread_.get_id()) thread_.join();
      return;
    }
    stopping_ = true;
  }
  if (thread_.joinable()) thread_.join();
  // Commands posted but not run: run them now so their RPCs finish (the world no longer ticks).
  std::vector<std::function<void()>> rest;
  {
    std::lock_guard lock(mutex_);
    rest.swap(commands_);
  }
  for (auto& fn : rest) fn();
  stopped_ = true;
  impl_->close_all();
}

bool Engine::post(std::function<void()> fn) {
  std::lock_guard lock(mutex_);
  if (stopping_) return false;
  commands_.push_back(std::move(fn));
  return true;
}

void Engine::run() {
  using clock = std::chrono::steady_clock;
  const auto period = std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(1.0 / options_.tick_hz));
  const float dt = static_cast<float>(1.0 / options_.tick_hz);
  auto next = clock::now();
  std::vector<std::function<void()>> batch;
  for (;;) {
    std::this_thread::sleep_until(next);
    const auto begin = clock::now();
    {
      std::lock_guard lock(mutex_);
      if (stopping_) break;
      batch.swap(commands_);
    }
    impl_->tick_started(begin - next > period);
    // The tick boundary: every command posted since the last tick is validated and applied.
    for (auto& fn : batch) fn();
    batch.clear();
    tick_once(dt);
    impl_->tick_finished(std::chrono::duration<double, std::milli>(clock::now() - begin).count());
    next += period;
    const auto now = clock::now();
    if (now > next + period) {
      // Far behind: the ticks that could not start on time are late; do not catch up in a burst.
      impl_->late_ticks += static_cast<std::uint64_t>((now - next) / period);
      next = now;
    }
  }
}

void Engine::tick_once(float dt) {
  if (options_.demo_units > 0) drive_demo(dt);
  if (streamed_poses_) impl_->select_readback();
  world_.tick(dt);
  record_history();
  publish_events();
  impl_->stream_tick(world_.tick_count());
  if (after_tick_) after_tick_(*this);
}

void Engine::record_history() { impl_->record_history(); }
void Engine::publish_events() { impl_->publish_events(); }

const RigEntry* Engine::rig_of_unit(UnitId unit) const {
  if (unit >= units_.size() || !units_[unit].alive) return nullptr;
  return &rigs_[units_[unit].rig];
}

const baked::Mat3x4* Engine::root_of(UnitId unit) const {
  if (unit >= units_.size() || !units_[unit].alive) return nullptr;
  return &units_[unit].root;
}

// ---- rigs -----------------------------------------------------------------------------------

Status Engine::add_rigs(std::vector<PreparedRig>& rigs, v1::LoadRigResponse& out) {
  for (std::size_t i = 0; i < rigs.size(); ++i)
    for (const RigEntry& e : rigs_)
      if (e.name == rigs[i].name)
        return error(kAlreadyExists, rigs[i].source + ": a rig named \"" + e.name + "\" is already loaded (from " + e.source + ")");
  out.set_tick(world_.tick_count());
  for (PreparedRig& p : rigs) {
    RigEntry e;
    e.baked = p.baked;
    e.name = p.name;
    e.source = p.source;
    e.metres_per_unit = p.metres_per_unit;
    e.codec_rig = make_codec_rig(*p.baked, p.metres_per_unit);
    e.world_rig = world_.add_rig(p.baked);
    rigs_.push_back(std::move(e));
    fill_summary(rigs_.back(), out.add_rigs());
  }
  return {};
}

void Engine::list_rigs(v1::ListRigsResponse& out) const {
  out.set_tick(world_.tick_count());
  for (const RigEntry& r : rigs_) fill_summary(r, out.add_rigs());
}

Status Engine::find_rig(std::uint32_t id, const std::string* name, std::uint32_t& out) const {
  if (name) {
    for (const RigEntry& r : rigs_)
      if (r.name == *name) {
        out = r.world_rig;
        return {};
      }
    return error(kNotFound, "no rig named \"" + *name + "\"");
  }
  if (id >= rigs_.size()) return error(kNotFound, "no rig with id " + std::to_string(id));
  out = id;
  return {};
}

Status Engine::get_rig(const v1::GetRigRequest& req, v1::GetRigResponse& out) {
  std::uint32_t id = 0;
  if (req.rig().ref_case() == v1::RigRef::REF_NOT_SET) return error(kInvalidArgument, "rig: not set (id or name)");
  const std::string* name = req.rig().ref_case() == v1::RigRef::kName ? &req.rig().name() : nullptr;
  if (Status s = find_rig(req.rig().id(), name, id); !s.ok()) return error(s.code, "rig: " + s.message);
  std::vector<std::shared_ptr<const Impl::LayoutEntry>> layouts;
  for (int i = 0; i < req.layouts_size(); ++i) {
    const int f = req.layouts(i);
    if (f < v1::POSE_FORMAT_MODEL || f > v1::POSE_FORMAT_MATRIX)
      return error(kInvalidArgument, "layouts[" + std::to_string(i) + "]: not a pose format");
    std::shared_ptr<const Impl::LayoutEntry> l;
    if (Status s = impl_->layout(id, static_cast<v1::PoseFormat>(f), 0.0f, l); !s.ok()) return s;
    layouts.push_back(std::move(l));
  }
  const RigEntry& r = rigs_[id];
  const BakedRig& b = *r.baked;
  out.set_tick(world_.tick_count());
  v1::RigInfo* info = out.mutable_rig();
  fill_summary(r, info->mutable_summary());
  for (std::uint32_t j = 0; j < b.joint_count(); ++j) {
    v1::Joint* jt = info->add_joints();
    jt->set_name(b.joint_names[j]);
    jt->set_parent(b.joints[j].parent == baked::PC_NONE ? -1 : static_cast<std::int32_t>(b.joints[j].parent));
    for (float x : b.inverse_bind[j].m) jt->add_inverse_bind(x);
    v1::Transform* t = jt->mutable_bind_local();
    set_vec3(t->mutable_translation(), b.joints[j].bind_t);
    t->mutable_rotation()->set_x(b.joints[j].bind_r[0]);
    t->mutable_rotation()->set_y(b.joints[j].bind_r[1]);
    t->mutable_rotation()->set_z(b.joints[j].bind_r[2]);
    t->mutable_rotation()->set_w(b.joints[j].bind_r[3]);
    set_vec3(t->mutable_scale(), b.joints[j].bind_s);
  }
  for (std::size_t p = 0; p < b.parameters.size(); ++p) {
    v1::Parameter* pm = info->add_parameters();
    pm->set_name(b.parameter_names[p]);
    const std::uint32_t bits = b.parameters[p].default_bits;
    switch (b.parameters[p].type) {
      case baked::PARAM_FLOAT: pm->set_type(v1::PARAMETER_TYPE_FLOAT); pm->set_default_float(std::bit_cast<float>(bits)); break;
      case baked::PARAM_INT: pm->set_type(v1::PARAMETER_TYPE_INT); pm->set_default_int(static_cast<std::int32_t>(bits)); break;
      case baked::PARAM_BOOL: pm->set_type(v1::PARAMETER_TYPE_BOOL); pm->set_default_bool(bits != 0); break;
      case baked::PARAM_TRIGGER: pm->set_type(v1::PARAMETER_TYPE_TRIGGER); pm->set_default_bool(bits != 0); break;
      default: break;
    }
  }
  for (const baked::BakedLayer& l : b.layers) {
    v1::Layer* lp = info->add_layers();
    lp->set_name(b.string(l.name_id));
    lp->set_default_weight(l.default_weight);
  }
  for (const baked::BakedClip& c : b.clips) info->add_clips(b.string(c.name_id));
  for (const std::string& f : b.float_curve_names) info->add_float_curves(f);
  for (const auto& l : layouts) {
    v1::CodecLayout* cl = info->add_layouts();
    cl->set_format(l->wire_format);
    cl->set_layout(l->blob);
  }
  return {};
}

// ---- units ----------------------------------------------------------------------------------

Status Engine::validate_units(const UnitParametersList& units, const char* field) const {
  for (int i = 0; i < units.size(); ++i) {
    const v1::UnitParameters& u = units.Get(i);
    const std::string f = std::string(field) + "[" + std::to_string(i) + "]";
    const RigEntry* rig = rig_of_unit(u.unit_id());
    if (!rig) return error(kNotFound, f + ".unit_id: unknown unit " + std::to_string(u.unit_id()));
    ResolvedWrite w;
    for (int k = 0; k < u.values_size(); ++k)
      if (Status s = resolve_assignment(*rig, u.values(k), f + ".values[" + std::to_string(k) + "]", unit_label(u.unit_id()), w); !s.ok())
        return s;
    for (int k = 0; k < u.layer_weights_size(); ++k)
      if (Status s = check_layer_weight(*rig, u.layer_weights(k), f + ".layer_weights[" + std::to_string(k) + "]", unit_label(u.unit_id())); !s.ok())
        return s;
  }
  return {};
}

void Engine::apply_units(const UnitParametersList& units) {
  for (int i = 0; i < units.size(); ++i) {
    const v1::UnitParameters& u = units.Get(i);
    const RigEntry& rig = *rig_of_unit(u.unit_id());
    ResolvedWrite w;
    for (const v1::ParameterAssignment& a : u.values()) {
      (void)resolve_assignment(rig, a, "", "", w);
      world_.set_parameter(u.unit_id(), w.parameter, w.value);
    }
    for (const v1::LayerWeight& lw : u.layer_weights()) world_.set_layer_weight(u.unit_id(), lw.layer(), lw.weight());
  }
}

Status Engine::validate_roots(const RootList& roots, const char* field) const {
  for (int i = 0; i < roots.size(); ++i) {
    const std::string f = std::string(field) + "[" + std::to_string(i) + "]";
    if (!rig_of_unit(roots.Get(i).unit_id())) return error(kNotFound, f + ".unit_id: unknown unit " + std::to_string(roots.Get(i).unit_id()));
    baked::Mat3x4 m;
    if (Status s = to_matrix(roots.Get(i).root(), f + ".root", m); !s.ok()) return s;
  }
  return {};
}

void Engine::apply_roots(const RootList& roots) {
  for (int i = 0; i < roots.size(); ++i) {
    baked::Mat3x4 m;
    (void)to_matrix(roots.Get(i).root(), "", m);
    units_[roots.Get(i).unit_id()].root = m;
    world_.set_root_transform(roots.Get(i).unit_id(), m);
  }
}

static Status too_many(const char* field, int n, std::uint32_t limit) {
  return error(kInvalidArgument, std::string(field) + ": " + std::to_string(n) + " entries, more than the limit of " +
                                     std::to_string(limit) + " per request (--max-units-per-request)");
}

Status Engine::create_units(const v1::CreateUnitsRequest& req, v1::CreateUnitsResponse& out) {
  if (static_cast<std::uint32_t>(req.units_size()) > options_.max_units_per_request)
    return too_many("units", req.units_size(), options_.max_units_per_request);
  std::vector<std::uint32_t> rig_ids(static_cast<std::size_t>(req.units_size()));
  std::vector<baked::Mat3x4> roots(rig_ids.size());
  for (int i = 0; i < req.units_size(); ++i) {
    const v1::UnitSpec& u = req.units(i);
    const std::string f = "units[" + std::to_string(i) + "]";
    if (u.rig().ref_case() == v1::RigRef::REF_NOT_SET) return error(kInvalidArgument, f + ".rig: not set (id or name)");
    const std::string* name = u.rig().ref_case() == v1::RigRef::kName ? &u.rig().name() : nullptr;
    std::uint32_t rid = 0;
    if (Status s = find_rig(u.rig().id(), name, rid); !s.ok()) return error(s.code, f + ".rig: " + s.message);
    rig_ids[static_cast<std::size_t>(i)] = rid;
    roots[static_cast<std::size_t>(i)] = identity_matrix();
    if (u.has_root())
      if (Status s = to_matrix(u.root(), f + ".root", roots[static_cast<std::size_t>(i)]); !s.ok()) return s;
    ResolvedWrite w;
    for (int k = 0; k < u.parameters_size(); ++k)
      if (Status s = resolve_assignment(rigs_[rid], u.parameters(k), f + ".parameters[" + std::to_string(k) + "]", "the new unit", w); !s.ok())
        return s;
    for (int k = 0; k < u.layer_weights_size(); ++k)
      if (Status s = check_layer_weight(rigs_[rid], u.layer_weights(k), f + ".layer_weights[" + std::to_string(k) + "]", "the new unit"); !s.ok())
        return s;
  }
  std::map<std::uint32_t, std::uint32_t> new_per_rig;
  for (std::uint32_t rid : rig_ids) ++new_per_rig[rid];
  for (auto [rid, n] : new_per_rig) world_.reserve_units(rid, rigs_[rid].unit_count + n);
  for (int i = 0; i < req.units_size(); ++i) {
    const v1::UnitSpec& u = req.units(i);
    const std::uint32_t rid = rig_ids[static_cast<std::size_t>(i)];
    const UnitId id = world_.create_unit(rid);
    if (units_.size() <= id) units_.resize(id + 1);
    units_[id] = UnitInfo{rid, true, roots[static_cast<std::size_t>(i)]};
    live_.push_back(id);  // ids increase: stays sorted
    ++rigs_[rid].unit_count;
    world_.set_root_transform(id, units_[id].root);
    ResolvedWrite w;
    for (const v1::ParameterAssignment& a : u.parameters()) {
      (void)resolve_assignment(rigs_[rid], a, "", "", w);
      world_.set_parameter(id, w.parameter, w.value);
    }
    for (const v1::LayerWeight& lw : u.layer_weights()) world_.set_layer_weight(id, lw.layer(), lw.weight());
    out.add_unit_ids(id);
  }
  out.set_tick(world_.tick_count() + 1);
  return {};
}

Status Engine::destroy_units(const v1::DestroyUnitsRequest& req, v1::DestroyUnitsResponse& out) {
  if (static_cast<std::uint32_t>(req.unit_ids_size()) > options_.max_units_per_request)
    return too_many("unit_ids", req.unit_ids_size(), options_.max_units_per_request);
  std::set<UnitId> seen;
  for (int i = 0; i < req.unit_ids_size(); ++i) {
    const UnitId u = req.unit_ids(i);
    const std::string f = "unit_ids[" + std::to_string(i) + "]";
    if (!rig_of_unit(u)) return error(kNotFound, f + ": unknown unit " + std::to_string(u));
    if (!seen.insert(u).second) return error(kInvalidArgument, f + ": unit " + std::to_string(u) + " listed twice");
  }
  for (UnitId u : req.unit_ids()) {
    world_.destroy_unit(u);
    units_[u].alive = false;
    --rigs_[units_[u].rig].unit_count;
    live_.erase(std::lower_bound(live_.begin(), live_.end(), u));
  }
  out.set_tick(world_.tick_count() + 1);
  return {};
}

Status Engine::set_parameters(const v1::SetParametersRequest& req, std::uint64_t& tick) {
  if (static_cast<std::uint32_t>(req.units_size()) > options_.max_units_per_request)
    return too_many("units", req.units_size(), options_.max_units_per_request);
  if (Status s = validate_units(req.units(), "units"); !s.ok()) return s;
  apply_units(req.units());
  tick = world_.tick_count() + 1;
  return {};
}

Status Engine::set_root_transforms(const v1::SetRootTransformsRequest& req, std::uint64_t& tick) {
  if (static_cast<std::uint32_t>(req.roots_size()) > options_.max_units_per_request)
    return too_many("roots", req.roots_size(), options_.max_units_per_request);
  if (Status s = validate_roots(req.roots(), "roots"); !s.ok()) return s;
  apply_roots(req.roots());
  tick = world_.tick_count() + 1;
  return {};
}

Status Engine::apply_batch(const v1::ParameterBatch& batch, std::uint64_t& tick) {
  if (static_cast<std::uint32_t>(batch.units_size()) > options_.max_units_per_request)
    return too_many("units", batch.units_size(), options_.max_units_per_request);
  if (static_cast<std::uint32_t>(batch.roots_size()) > options_.max_units_per_request)
    return too_many("roots", batch.roots_size(), options_.max_units_per_request);
  if (Status s = validate_units(batch.units(), "units"); !s.ok()) return s;
  if (Status s = validate_roots(batch.roots(), "roots"); !s.ok()) return s;
  apply_units(batch.units());
  apply_roots(batch.roots());
  tick = world_.tick_count() + 1;
  return {};
}

Status Engine::debug_view(const v1::GetDebugViewRequest& req, v1::GetDebugViewResponse& out) {
  if (static_cast<std::uint32_t>(req.unit_ids_size()) > options_.max_units_per_request)
    return too_many("unit_ids", req.unit_ids_size(), options_.max_units_per_request);
  for (int i = 0; i < req.unit_ids_size(); ++i)
    if (!rig_of_unit(req.unit_ids(i)))
      return error(kNotFound, "unit_ids[" + std::to_string(i) + "]: unknown unit " + std::to_string(req.unit_ids(i)));
  out.set_tick(world_.tick_count());
  if (state_on_gpu_) world_.sync();  // layer states live on the GPU: bring them back (rare, on demand)
  for (UnitId u : req.unit_ids()) {
    const std::optional<UnitDebugView> v = world_.debug_view(u);
    v1::UnitDebugView* d = out.add_units();
    d->set_unit_id(u);
    if (!v) continue;
    d->set_rig(v->rig);
    for (const LayerDebugView& l : v->layers) {
      v1::LayerDebugView* dl = d->add_layers();
      dl->set_layer(l.layer);
      dl->set_weight(l.weight);
      dl->set_current_state(l.current_state);
      dl->set_normalized_time(l.normalized_time);
      dl->set_transition(l.transition);
      dl->set_next_state(l.next_state);
      dl->set_transition_progress(l.transition_progress);
      dl->set_next_normalized_time(l.next_normalized_time);
      for (const auto& c : l.clips) {
        v1::ClipWeight* cw = dl->add_clips();
        cw->set_clip(c.clip);
        cw->set_time(c.time);
        cw->set_weight(c.weight);
      }
    }
    const baked::Mat3x4& m = units_[u].root;
    v1::Transform* t = d->mutable_root();
    t->mutable_translation()->set_x(m.m[3]);
    t->mutable_translation()->set_y(m.m[7]);
    t->mutable_translation()->set_z(m.m[11]);
  }
  return {};
}

Status Engine::query_pose(const v1::QueryPoseRequest& req, v1::QueryPoseResponse& out) const {
  if (static_cast<std::uint32_t>(req.unit_ids_size()) > options_.max_units_per_request)
    return too_many("unit_ids", req.unit_ids_size(), options_.max_units_per_request);
  return impl_->query_pose(req, out);
}

void Engine::stats(v1::GetStatsResponse& out) const { impl_->stats(out); }

bool Engine::add_subscriber(std::uint64_t id, std::shared_ptr<FrameSink> sink) { return impl_->add_subscriber(id, std::move(sink)); }
Status Engine::configure_subscriber(std::uint64_t id, const v1::SubscribeRequest& req) { return impl_->configure(id, req); }
void Engine::remove_subscriber(std::uint64_t id) { impl_->remove_subscriber(id); }
Status Engine::add_event_stream(std::uint64_t id, const v1::StreamEventsRequest& req, std::shared_ptr<EventSink> sink) {
  return impl_->add_event_stream(id, req, std::move(sink));
}
void Engine::remove_event_stream(std::uint64_t id) { impl_->remove_event_stream(id); }

// ---- demo -----------------------------------------------------------------------------------

Status Engine::add_demo_units() {
  std::string rig_path = options_.demo_rig;
  if (rig_path.empty()) rig_path = default_demo_rig();
  std::uint32_t rid = 0;
  bool found = false;
  for (const RigEntry& r : rigs_)
    if (fs::equivalent(r.source, rig_path)) {
      rid = r.world_rig;
      found = true;
    }
  if (!found) {
    std::vector<PreparedRig> p;
    if (Status s = prepare_rigs(rig_path, "", 0.0f, p); !s.ok()) return error(s.code, "--demo: " + s.message);
    // A demo rig whose name is taken (e.g. loaded from --rigs under another path) reuses it.
    for (const RigEntry& r : rigs_)
      if (r.name == p[0].name) {
        rid = r.world_rig;
        found = true;
      }
    if (!found) {
      v1::LoadRigResponse ignored;
      if (Status s = add_rigs(p, ignored); !s.ok()) return s;
      rid = static_cast<std::uint32_t>(rigs_.size() - 1);
    }
  }
  impl_->demo_rig = rid;
  const RigEntry& rig = rigs_[rid];
  const float spacing = 1.5f / rig.metres_per_unit;  // 1.5 m apart on a grid
  const auto side = static_cast<std::uint32_t>(std::ceil(std::sqrt(double(options_.demo_units))));
  std::vector<UnitId> ids;
  world_.reserve_units(rid, rig.unit_count + options_.demo_units);
  for (std::uint32_t i = 0; i < options_.demo_units; ++i) {
    const UnitId id = world_.create_unit(rid);
    baked::Mat3x4 root = identity_matrix();
    root.m[3] = (static_cast<float>(i % side) - 0.5f * static_cast<float>(side)) * spacing;
    root.m[11] = (static_cast<float>(i / side) - 0.5f * static_cast<float>(side)) * spacing;
    if (units_.size() <= id) units_.resize(id + 1);
    units_[id] = UnitInfo{rid, true, root};
    live_.push_back(id);
    ++rigs_[rid].unit_count;
    world_.set_root_transform(id, root);
    ids.push_back(id);
  }
  impl_->start_demo(ParameterScript::default_for(*rig.baked, 7), std::move(ids), static_cast<float>(side) * spacing * 0.5f);
  return {};
}

void Engine::drive_demo(float dt) { impl_->drive_demo(dt); }

}  // namespace posecast::service
