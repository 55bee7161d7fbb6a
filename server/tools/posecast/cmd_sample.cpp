// posecast sample <file.gltf> --clip <name|index> --times t0,t1,... [--json]
// Samples a glTF clip through posecast's real pipeline (import, bake_skeleton_and_clips,
// cpu::sample_clip, cpu::local_to_model) and prints every joint's global transform in glTF scene
// space (Skeleton::root_parent x model-space pose), for comparing imports with other viewers.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "core/bake/clip_baker.h"
#include "core/import/gltf_importer.h"
#include "core/runtime/cpu/hierarchy.h"
#include "core/runtime/cpu/sampling.h"

namespace posecast::tool {

namespace {

struct SampleOptions {
  std::string file;
  std::string clip;
  std::string times;
  bool json = false;
};

bool parse_times(const std::string& text, std::vector<double>& out) {
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t comma = text.find(',', pos);
    const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || !std::isfinite(v)) {
      std::cerr << "error: --times: '" << item << "' is not a number\n";
      return false;
    }
    out.push_back(v);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return !out.empty();
}

int run_sample(const SampleOptions& o) {
  std::vector<double> times;
  if (!parse_times(o.times, times)) return 2;
  Diagnostics diag;
  GltfAsset asset;
  if (!import_gltf(o.file, {}, asset, diag)) {
    std::cerr << diag.to_string();
    return 1;
  }
  int clip = -1;
  for (std::size_t i = 0; i < asset.clips.size(); ++i)
    if (asset.clips[i].name == o.clip) clip = static_cast<int>(i);
  if (clip < 0) {
    char* end = nullptr;
    const long idx = std::strtol(o.clip.c_str(), &end, 10);
    if (!o.clip.empty() && *end == '\0' && idx >= 0 && static_cast<std::size_t>(idx) < asset.clips.size())
      clip = static_cast<int>(idx);
  }
  if (clip < 0) {
    std::cerr << o.file << ": error: no clip named or numbered '" << o.clip << "' (clips:";
    for (const Clip& c : asset.clips) std::cerr << " '" << c.name << "'";
    std::cerr << ")\n";
    return 1;
  }
  Rig rig;
  rig.name = o.file;
  rig.skeleton = asset.skeleton;
  rig.clips = asset.clips;
  BakedRig baked;
  if (!bake_skeleton_and_clips(rig, baked, diag)) {
    std::cerr << diag.to_string();
    return 1;
  }
  const int baked_clip = baked.find_clip(asset.clips[static_cast<std::size_t>(clip)].name);
  if (baked_clip < 0) {
    std::cerr << o.file << ": error: clip '" << asset.clips[static_cast<std::size_t>(clip)].name << "' was not baked\n";
    return 1;
  }
  // Skin order -> baked joint order (by name; the baker keeps the names).
  const Skeleton& sk = asset.skeleton;
  std::vector<std::size_t> baked_joint(sk.joint_count());
  for (std::size_t j = 0; j < sk.joint_count(); ++j) {
    std::size_t b = 0;
    while (b < baked.joint_names.size() && baked.joint_names[b] != sk.joint_names[j]) ++b;
    if (b == baked.joint_names.size()) {
      std::cerr << o.file << ": error: joint '" << sk.joint_names[j] << "' is missing from the baked rig\n";
      return 1;
    }
    baked_joint[j] = b;
  }

  std::vector<baked::PoseTransform> local(baked.joint_count());
  std::vector<baked::Mat3x4> model(baked.joint_count());
  const glm::dmat4 root_parent(sk.root_parent);
  nlohmann::json out;
  out["clip"] = asset.clips[static_cast<std::size_t>(clip)].name;
  out["joints"] = sk.joint_names;
  out["samples"] = nlohmann::json::array();
  for (double t : times) {
    // Sampled at the fp32 time the runtime uses; printed as given.
    cpu::sample_clip(baked, static_cast<std::uint32_t>(baked_clip), static_cast<float>(t), local);
    cpu::local_to_model(baked, local, model);
    nlohmann::json world = nlohmann::json::array();
    for (std::size_t j = 0; j < sk.joint_count(); ++j) {
      const baked::Mat3x4& m = model[baked_joint[j]];
      glm::dmat4 mm(1.0);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) mm[c][r] = static_cast<double>(m.m[r * 4 + c]);
      const glm::dmat4 w = root_parent * mm;
      std::vector<double> cols;
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) cols.push_back(static_cast<double>(static_cast<float>(w[c][r])));
      world.push_back(cols);
    }
    out["samples"].push_back({{"t", t}, {"world", world}});
  }
  if (o.json) {
    std::cout << out.dump() << "\n";
  } else {
    for (const auto& s : out["samples"]) {
      std::printf("t = %g\n", s["t"].get<double>());
      for (std::size_t j = 0; j < sk.joint_count(); ++j) {
        const auto& w = s["world"][j];
        std::printf("  %-28s position % .6g % .6g % .6g\n", sk.joint_names[j].c_str(), w[12].get<double>(),
                    w[13].get<double>(), w[14].get<double>());
      }
    }
  }
  return 0;
}

}  // namespace

void add_sample_command(CLI::App& app, int& exit_code) {
  auto opts = std::make_shared<SampleOptions>();
  CLI::App* cmd = app.add_subcommand("sample", "Sample a glTF clip and print joint transforms in glTF scene space");
  cmd->add_option("file", opts->file, "glTF file (.gltf, .glb)")->required();
  cmd->add_option("--clip", opts->clip, "clip name or index")->required();
  cmd->add_option("--times", opts->times, "comma-separated clip-local times in seconds")->required();
  cmd->add_flag("--json", opts->json,
                "print {\"clip\", \"joints\", \"samples\": [{\"t\", \"world\": [16 column-major numbers per joint]}]}");
  cmd->callback([opts, &exit_code] { exit_code = run_sample(*opts); });
}

}  // namespace posecast::tool
