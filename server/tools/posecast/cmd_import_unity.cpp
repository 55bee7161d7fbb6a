// posecast import-unity <Assets folder | .controller> [--clips <gltf>] -o <rig dir>
// Imports Unity Animator controllers as they are (docs/unity-import.md) and writes a rig package
// per controller: <name>.controller.json, clips.json (the .anim clips) and rig.json naming the
// glTF that stands in for clips Unity keeps inside FBX files. Prints what was imported, what was
// ignored (and why) and what is unresolved; then loads the written package as a check.
// Exit code: 0 complete, 2 written but incomplete (unresolved clips or no skeleton), 1 error.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "core/bake/baked_rig.h"
#include "core/import/clip_json.h"
#include "core/import/controller_json.h"
#include "core/import/gltf_importer.h"
#include "core/import/rig_loader.h"
#include "core/import/unity/unity_import.h"

namespace posecast::tool {

namespace {

namespace fs = std::filesystem;

struct ImportUnityOptions {
  std::string input;
  std::string out;
  std::string clips_gltf;     // stand-in clips (and the default skeleton)
  std::string skeleton_gltf;  // overrides the skeleton source
  std::string assets_root;
  std::string root_joint = "(root)";
  std::vector<std::string> maps;  // "unity clip=source clip"
  double euler_error = 1e-5;
  bool quiet = false;
};

std::size_t count_states(const StateMachine& m) {
  std::size_t n = m.states.size();
  for (const auto& c : m.machines) n += count_states(c);
  return n;
}

bool write_file(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
  return static_cast<bool>(out);
}

std::string rel(const fs::path& target, const fs::path& dir) {
  std::error_code ec;
  const fs::path r = fs::relative(fs::absolute(target), fs::absolute(dir), ec);
  return ec || r.empty() ? fs::absolute(target).string() : r.string();
}

void print_diag(const Diagnostics& d) {
  for (const auto& e : d.all())
    (e.severity == Diagnostic::Severity::kError ? std::cerr : std::cout) << "  " << e.to_string() << '\n';
}

// Imports one controller into `dir`. Returns the exit code.
int import_one(const std::string& controller, const fs::path& dir, const ImportUnityOptions& o,
               const std::map<std::string, std::string>& mapping) {
  std::cout << "== " << controller << '\n';
  UnityImportOptions opt;
  opt.euler_max_error_rad = o.euler_error;
  opt.root_joint_name = o.root_joint;
  if (!o.quiet) opt.progress = [](const std::string& line) { std::cerr << "[import-unity] " << line << '\n'; };
  UnityImport u;
  Diagnostics diag;
  if (!import_unity_controller(controller, o.assets_root, opt, u, diag)) {
    std::cerr << "failed; nothing written:\n";
    print_diag(diag);
    return 1;
  }
  // Stand-in clips from the glTF.
  std::vector<std::string> gltf_names;
  std::string skeleton = o.skeleton_gltf.empty() ? o.clips_gltf : o.skeleton_gltf;
  if (!o.clips_gltf.empty()) {
    GltfAsset asset;
    Diagnostics gd;
    if (!import_gltf(o.clips_gltf, {}, asset, gd)) {
      std::cerr << "cannot read --clips " << o.clips_gltf << ":\n";
      print_diag(gd);
      return 1;
    }
    for (const Clip& c : asset.clips) gltf_names.push_back(c.name);
  }
  const auto matched = match_unresolved_clips(u.unresolved, mapping, gltf_names);
  const auto no_motion = clear_missing_motions(u.controller, u.unresolved);

  // Write the package.
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    std::cerr << "cannot create " << dir << ": " << ec.message() << '\n';
    return 1;
  }
  std::string base = u.controller.name.empty() ? fs::path(controller).stem().string() : u.controller.name;
  for (char& ch : base)
    if (ch == '/' || ch == '\\' || ch == ' ') ch = '_';
  const std::string controller_file = base + ".controller.json";
  nlohmann::json manifest;
  manifest["name"] = u.controller.name;
  if (!skeleton.empty()) manifest["skeleton"] = {{"gltf", rel(skeleton, dir)}};
  nlohmann::json sources = nlohmann::json::array();
  if (!u.clips.empty()) {
    if (!write_file(dir / "clips.json", clips_to_json(u.clips))) {
      std::cerr << "cannot write " << (dir / "clips.json") << '\n';
      return 1;
    }
    sources.push_back({{"clipsJson", "clips.json"}});
  }
  if (!matched.empty()) {
    nlohmann::json anims = nlohmann::json::array();
    for (const auto& [unity_name, gltf_name] : matched) {
      if (unity_name == gltf_name) anims.push_back(gltf_name);
      else anims.push_back({{"name", gltf_name}, {"as", unity_name}});
    }
    sources.push_back({{"gltf", rel(o.clips_gltf, dir)}, {"animations", anims}});
  }
  manifest["clips"] = sources;
  manifest["controller"] = controller_file;
  if (!write_file(dir / controller_file, controller_to_json(u.controller)) ||
      !write_file(dir / "rig.json", manifest.dump(2) + "\n")) {
    std::cerr << "cannot write into " << dir << '\n';
    return 1;
  }

  // Report.
  std::size_t states = 0;
  for (const auto& l : u.controller.layers) states += count_states(l.state_machine);
  std::cout << "imported: controller \"" << u.controller.name << "\": " << u.controller.parameters.size()
            << " parameters, " << u.controller.layers.size() << " layers, " << states << " states\n";
  for (const Clip& c : u.clips) {
    std::cout << "imported: clip \"" << c.name << "\" (" << c.tracks.size() << " tracks, " << c.float_curves.size()
              << " float curves, " << c.events.size() << " events) from " << c.source << '\n';
    const auto& paths = u.track_paths[c.name];
    for (std::size_t i = 0; i < c.tracks.size() && i < paths.size(); ++i)
      if (paths[i] != c.tracks[i].joint_name)
        std::cout << "    track \"" << c.tracks[i].joint_name << "\" <- path \"" << paths[i] << "\"\n";
  }
  for (const auto& [unity_name, gltf_name] : matched)
    std::cout << "imported: clip \"" << unity_name << "\" <- glTF animation \"" << gltf_name << "\" of "
              << o.clips_gltf << '\n';
  for (const auto& s : u.ignored) std::cout << "ignored: " << s << '\n';
  for (const auto& c : u.unresolved) {
    std::cout << "unresolved: clip \"" << c.name << "\" (" << c.reason << "; guid " << c.guid << ", fileID "
              << c.file_id << (c.source.empty() ? "" : ", " + c.source) << "), used by";
    for (const auto& s : c.used_by) std::cout << ' ' << s;
    std::cout << '\n';
  }
  for (const auto& c : no_motion) {
    std::cout << "no motion: clip \"" << c.name << "\" (guid " << c.guid << " not in the Assets folder; spec 16.1), used by";
    for (const auto& s : c.used_by) std::cout << ' ' << s;
    std::cout << '\n';
  }
  for (const auto& e : diag.all()) std::cout << "warning: " << e.to_string() << '\n';
  std::cout << "wrote " << (dir / "rig.json").string() << '\n';

  if (!u.unresolved.empty() || skeleton.empty()) {
    if (skeleton.empty()) std::cout << "incomplete: no skeleton (give --clips or --skeleton with a glTF)\n";
    if (!u.unresolved.empty())
      std::cout << "incomplete: " << u.unresolved.size()
                << " unresolved clip(s); bind them with --clips <gltf> and --map \"<unity clip>=<glTF animation>\"\n";
    return 2;
  }
  Rig rig;
  Diagnostics check;
  if (!load_rig((dir / "rig.json").string(), rig, check)) {
    std::cerr << "the written package does not load:\n";
    print_diag(check);
    return 1;
  }
  // Baking is where runtime limits apply (e.g. K5 weighted tangents are rejected, naming the
  // clip and curve): check it here rather than at the server's start.
  if (!bake_rig(rig, check)) {
    std::cerr << "the written package loads but does not bake:\n";
    print_diag(check);
    return 1;
  }
  std::cout << "check: the package loads and bakes (" << rig.clips.size() << " clips, " << rig.skeleton.joint_count()
            << " joints, " << check.warning_count() << " warnings)\n";
  if (check.warning_count() > 0) print_diag(check);
  return 0;
}

int run_import_unity(const ImportUnityOptions& o) {
  std::map<std::string, std::string> mapping;
  for (const auto& m : o.maps) {
    const auto eq = m.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == m.size()) {
      std::cerr << "--map \"" << m << "\": expected <unity clip>=<source clip>\n";
      return 1;
    }
    mapping[m.substr(0, eq)] = m.substr(eq + 1);
  }
  std::error_code ec;
  std::vector<std::string> controllers;
  std::string assets_root = o.assets_root;
  if (fs::is_directory(o.input, ec)) {
    controllers = find_unity_controllers(o.input);
    if (assets_root.empty()) assets_root = o.input;
    if (controllers.empty()) {
      std::cerr << o.input << ": no .controller file\n";
      return 1;
    }
  } else if (fs::is_regular_file(o.input, ec)) {
    controllers.push_back(o.input);
  } else {
    std::cerr << o.input << ": not found\n";
    return 1;
  }
  ImportUnityOptions opts = o;
  opts.assets_root = assets_root;
  int worst = 0;
  for (std::size_t i = 0; i < controllers.size(); ++i) {
    if (!o.quiet && controllers.size() > 1)
      std::cerr << "[import-unity] controller " << (i + 1) << "/" << controllers.size() << '\n';
    const fs::path dir = controllers.size() == 1 ? fs::path(o.out) : fs::path(o.out) / fs::path(controllers[i]).stem();
    const int rc = import_one(controllers[i], dir, opts, mapping);
    if (rc == 1 || worst == 0) worst = std::max(worst, rc);
  }
  return worst;
}

}  // namespace

void add_import_unity_command(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand("import-unity", "Import Unity Animator controllers and clips into rig packages");
  auto o = std::make_shared<ImportUnityOptions>();
  cmd->add_option("input", o->input, "A Unity Assets folder or a .controller file")->required();
  cmd->add_option("-o,--out", o->out, "Output folder (one sub-folder per controller for an Assets folder with several)")
      ->required();
  cmd->add_option("--clips", o->clips_gltf, "glTF whose animations stand in for clips kept inside FBX files");
  cmd->add_option("--skeleton", o->skeleton_gltf, "glTF whose skin is the skeleton (default: the --clips glTF)");
  cmd->add_option("--map", o->maps, "Bind an unresolved clip: \"<unity clip>=<glTF animation>\" (repeatable)");
  cmd->add_option("--assets", o->assets_root, "Folder whose .meta files resolve guids (default: the nearest Assets)");
  cmd->add_option("--root-joint", o->root_joint, "Joint name for curves on the Animator's own object (path \"\")");
  cmd->add_option("--euler-error", o->euler_error, "Maximum angular error (radians) of resampled Euler curves");
  cmd->add_flag("-q,--quiet", o->quiet, "No progress output");
  cmd->callback([o, &exit_code]() { exit_code = run_import_unity(*o); });
}

}  // namespace posecast::tool
