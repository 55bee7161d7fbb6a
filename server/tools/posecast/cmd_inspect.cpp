// posecast inspect <file>: what an asset file contains, as posecast imports it.
// .gltf / .glb: the skeleton (joints, parents, depth), the clips (duration, key counts per channel
// kind) and the animation channels that bind to no joint. Other kinds of file (rig manifests,
// controllers) get their own branch in run_inspect.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.h"
#include "core/import/gltf_importer.h"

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

int inspect_gltf(const std::string& path) {
  Diagnostics diag;
  GltfAsset asset;
  const bool ok = import_gltf(path, {}, asset, diag);
  if (diag.all().size() > 0) std::cerr << diag.to_string();
  if (!ok) return 1;

  const Skeleton& sk = asset.skeleton;
  std::vector<int> depth(sk.joint_count(), 0);
  int max_depth = 0, roots = 0;
  for (std::size_t j = 0; j < sk.joint_count(); ++j) {
    depth[j] = sk.parents[j] < 0 ? 0 : depth[static_cast<std::size_t>(sk.parents[j])] + 1;
    max_depth = std::max(max_depth, depth[j]);
    roots += sk.parents[j] < 0 ? 1 : 0;
  }
  std::printf("file: %s\n", path.c_str());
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

  std::printf("clips: %zu\n", asset.clips.size());
  for (const Clip& c : asset.clips) {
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
  std::printf("unbound channels: %zu\n", asset.unbound.size());
  for (const std::string& u : asset.unbound) std::printf("  %s\n", u.c_str());
  return 0;
}

int run_inspect(const std::string& path) {
  const std::string ext = extension(path);
  if (ext == "gltf" || ext == "glb") return inspect_gltf(path);
  std::cerr << path << ": error: cannot inspect this kind of file (supported: .gltf, .glb)\n";
  return 2;
}

}  // namespace

void add_inspect_command(CLI::App& app, int& exit_code) {
  auto file = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("inspect", "Print what an asset file contains (glTF: skeleton, clips, unbound channels)");
  cmd->add_option("file", *file, "asset file (.gltf, .glb)")->required();
  cmd->callback([file, &exit_code] { exit_code = run_inspect(*file); });
}

}  // namespace posecast::tool
