// posecast inspect <file>: what an asset file contains, as posecast imports it.
// .gltf / .glb: the skeleton (joints, parents, depth), the clips (duration, key counts per channel
// kind) and the animation channels that bind to no joint. Other kinds of file (rig manifests,
// controllers) get their own branch in run_inspect.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.h"
#include "core/import/controller_json.h"
#include "core/import/gltf_importer.h"
#include "core/import/rig_loader.h"

namespace posecast::tool {

namespace {

std::string extension(const std::string& path) {
  const auto dot = path.find_last_of('.');
  if (dot == std::string::npos) return "";
  std::string e = path.substr(dot + 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

const char* interpolation_name(Interpolation i) {
  switch (i) {
    case Interpolation::kStep: return "step";
    case Interpolation::kLinear: return "linear";
    case Interpolation::kHermite: return "hermite";
  }
  return "?";
}

struct ChannelStats {
  std::size_t channels = 0;
  std::size_t keys = 0;
  std::size_t by_interp[3] = {0, 0, 0};  // channels per Interpolation value
  void add(const Channel& c) {
    if (c.empty()) return;
    ++channels;
    keys += c.keys.size();
    ++by_interp[static_cast<int>(c.interpolation)];
  }
  std::string describe() const {
    std::string s = std::to_string(channels) + " channels, " + std::to_string(keys) + " keys";
    std::string kinds;
    for (int i = 0; i < 3; ++i) {
      if (by_interp[i] == 0) continue;
      if (!kinds.empty()) kinds += ", ";
      kinds += std::to_string(by_interp[i]) + " " + interpolation_name(static_cast<Interpolation>(i));
    }
    if (!kinds.empty()) s += " (" + kinds + ")";
    return s;
  }
};

void print_skeleton(const Skeleton& sk) {
  std::vector<int> depth(sk.joint_count(), 0);
  int max_depth = 0, roots = 0;
  for (std::size_t j = 0; j < sk.joint_count(); ++j) {
    depth[j] = sk.parents[j] < 0 ? 0 : depth[static_cast<std::size_t>(sk.parents[j])] + 1;
    max_depth = std::max(max_depth, depth[j]);
    roots += sk.parents[j] < 0 ? 1 : 0;
  }
  std::printf("skeleton '%s': %zu joints, %d root(s), max depth %d\n", sk.name.c_str(), sk.joint_count(), roots,
              max_depth);
  for (std::size_t j = 0; j < sk.joint_count(); ++j) {
    const std::string parent = sk.parents[j] < 0 ? "-" : sk.joint_names[static_cast<std::size_t>(sk.parents[j])];
    std::printf("  %3zu %*s%s  (parent %d %s, depth %d)\n", j, 2 * depth[j], "", sk.joint_names[j].c_str(),
                sk.parents[j], parent.c_str(), depth[j]);
  }
  const glm::mat4& rp = sk.root_parent;
  const bool identity = rp == glm::mat4(1.0f);
  std::printf("root_parent: %s\n", identity ? "identity" : "");
  if (!identity)
    for (int r = 0; r < 4; ++r)
      std::printf("  [% .6g % .6g % .6g % .6g]\n", static_cast<double>(rp[0][r]), static_cast<double>(rp[1][r]),
                  static_cast<double>(rp[2][r]), static_cast<double>(rp[3][r]));

}

void print_clips(const std::vector<Clip>& clips) {
  std::printf("clips: %zu\n", clips.size());
  for (const Clip& c : clips) {
    ChannelStats t, r, s;
    for (const JointTrack& tr : c.tracks) {
      t.add(tr.translation);
      r.add(tr.rotation);
      s.add(tr.scale);
    }
    std::printf("  '%s': duration %.6g s, %s, %zu joint tracks\n", c.name.c_str(), static_cast<double>(c.duration),
                c.loop ? "loop" : "once", c.tracks.size());
    std::printf("    translation: %s\n", t.describe().c_str());
    std::printf("    rotation:    %s\n", r.describe().c_str());
    std::printf("    scale:       %s\n", s.describe().c_str());
  }
}

int inspect_gltf(const std::string& path) {
  Diagnostics diag;
  GltfAsset asset;
  const bool ok = import_gltf(path, {}, asset, diag);
  if (diag.all().size() > 0) std::cerr << diag.to_string();
  if (!ok) return 1;

  std::printf("file: %s\n", path.c_str());
  print_skeleton(asset.skeleton);
  print_clips(asset.clips);
  std::printf("unbound channels: %zu\n", asset.unbound.size());
  for (const std::string& u : asset.unbound) std::printf("  %s\n", u.c_str());
  return 0;
}

const char* parameter_type_name(ParameterType t) {
  switch (t) {
    case ParameterType::kFloat: return "float";
    case ParameterType::kInt: return "int";
    case ParameterType::kBool: return "bool";
    case ParameterType::kTrigger: return "trigger";
  }
  return "?";
}

const char* blend_type_name(BlendTreeType t) {
  switch (t) {
    case BlendTreeType::kSimple1D: return "1D";
    case BlendTreeType::kSimpleDirectional2D: return "2D simple directional";
    case BlendTreeType::kFreeformDirectional2D: return "2D freeform directional";
    case BlendTreeType::kFreeformCartesian2D: return "2D freeform cartesian";
    case BlendTreeType::kDirect: return "direct";
  }
  return "?";
}

std::string describe_motion(const Motion& m, int depth = 0) {
  if (!m.clip.empty()) return "clip '" + m.clip + "'";
  if (!m.tree) return "no motion";
  std::string s = std::string(blend_type_name(m.tree->type)) + " tree";
  if (!m.tree->parameter.empty()) s += " on '" + m.tree->parameter + "'";
  if (!m.tree->parameter_y.empty()) s += ", '" + m.tree->parameter_y + "'";
  s += " [";
  for (std::size_t i = 0; i < m.tree->children.size(); ++i) {
    if (i) s += ", ";
    s += depth < 3 ? describe_motion(m.tree->children[i].motion, depth + 1) : "...";
  }
  return s + "]";
}

void print_machine(const StateMachine& m, int indent) {
  std::printf("%*smachine '%s': %zu states, %zu child machines, default '%s', %zu entry transitions\n", indent, "",
              m.name.c_str(), m.states.size(), m.machines.size(), m.default_state.c_str(), m.entry_transitions.size());
  if (!m.any_state_transitions.empty())
    std::printf("%*s  Any State: %zu transitions\n", indent, "", m.any_state_transitions.size());
  for (const State& st : m.states)
    std::printf("%*s  state '%s': %s, speed %g%s, %zu transitions\n", indent, "", st.name.c_str(),
                describe_motion(st.motion).c_str(), static_cast<double>(st.speed),
                st.speed_parameter.empty() ? "" : (" x '" + st.speed_parameter + "'").c_str(), st.transitions.size());
  for (const StateMachine& child : m.machines) print_machine(child, indent + 2);
}

void print_controller(const Controller& c) {
  std::printf("controller '%s': %zu parameters, %zu layers\n", c.name.c_str(), c.parameters.size(), c.layers.size());
  for (const Parameter& p : c.parameters) {
    std::printf("  parameter '%s': %s, default ", p.name.c_str(), parameter_type_name(p.type));
    if (p.type == ParameterType::kFloat) std::printf("%g\n", static_cast<double>(p.default_float));
    else if (p.type == ParameterType::kInt) std::printf("%d\n", p.default_int);
    else std::printf("%s\n", p.default_bool ? "true" : "false");
  }
  for (std::size_t l = 0; l < c.layers.size(); ++l) {
    const Layer& layer = c.layers[l];
    std::printf("  layer %zu '%s': %s, weight %g%s%s\n", l, layer.name.c_str(),
                layer.blending == LayerBlending::kAdditive ? "additive" : "override",
                static_cast<double>(l == 0 ? 1.0f : layer.default_weight),
                layer.mask ? (", mask '" + layer.mask->name + "' (" + std::to_string(layer.mask->joints.size()) + " joints)").c_str() : "",
                layer.synced_layer_index >= 0 ? (", synced to layer " + std::to_string(layer.synced_layer_index)).c_str() : "");
    if (layer.synced_layer_index < 0) print_machine(layer.state_machine, 4);
  }
}

int inspect_json(const std::string& path) {
  Diagnostics diag;
  Rig rig;
  if (load_rig(path, rig, diag)) {
    if (diag.all().size() > 0) std::cerr << diag.to_string();
    std::printf("rig '%s' (%s)\n", rig.name.c_str(), path.c_str());
    print_skeleton(rig.skeleton);
    print_clips(rig.clips);
    print_controller(rig.controller);
    return 0;
  }
  // Not a loadable rig manifest: maybe a controller on its own.
  Diagnostics controller_diag;
  Controller controller;
  if (load_controller_json(path, controller, controller_diag)) {
    if (controller_diag.all().size() > 0) std::cerr << controller_diag.to_string();
    std::printf("file: %s\n", path.c_str());
    print_controller(controller);
    return 0;
  }
  std::cerr << path << ": neither a loadable rig manifest nor a controller\n"
            << "as a rig manifest:\n" << diag.to_string() << "as a controller:\n" << controller_diag.to_string();
  return 1;
}

int run_inspect(const std::string& path) {
  const std::string ext = extension(path);
  if (ext == "gltf" || ext == "glb") return inspect_gltf(path);
  if (ext == "json") return inspect_json(path);
  std::cerr << path << ": error: cannot inspect this kind of file (supported: .gltf, .glb, rig manifests and controllers (.json))\n";
  return 2;
}

}  // namespace

void add_inspect_command(CLI::App& app, int& exit_code) {
  auto file = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("inspect", "Print what an asset file contains: glTF skeleton, clips and unbound channels; rig manifests and controllers");
  cmd->add_option("file", *file, "asset file (.gltf, .glb, rig.json, *.controller.json)")->required();
  cmd->callback([file, &exit_code] { exit_code = run_inspect(*file); });
}

}  // namespace posecast::tool
