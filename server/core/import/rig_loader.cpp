// Rig packages (docs/rig-package.md): rig.json names a skeleton source, clip sources, a name map
// and a controller, with paths relative to the manifest. Everything is loaded into a local Rig
// and copied out only when no error was found.
#include "core/import/rig_loader.h"

#include <filesystem>
#include <map>

#include "core/import/binding.h"
#include "core/import/clip_json.h"
#include "core/import/controller_json.h"
#include "core/import/gltf_importer.h"
#include "core/import/json_reader.h"

namespace posecast {

namespace {

using json::Json;
using json::ObjectReader;
namespace fs = std::filesystem;

// One wanted clip of a source: by name (or glTF animation index), optionally renamed.
struct Selection {
  std::string name;  // empty: by index
  int index = -1;
  std::string as;    // new name; empty: keep
  std::string pointer;
};

class ManifestLoader {
 public:
  ManifestLoader(const std::string& manifest, Diagnostics& diag)
      : manifest_(manifest), dir_(fs::path(manifest).parent_path()), diag_(diag) {}

  bool load(Rig& out) {
    std::string text;
    if (!json::read_file(manifest_, text, diag_)) return false;
    Json j;
    if (!json::parse(text, manifest_, j, diag_)) return false;
    Rig rig;
    rig.manifest_path = manifest_;
    ObjectReader o(j, "", manifest_, diag_);
    if (!o.valid()) return false;
    std::string schema;
    o.read_string("$schema", schema);
    o.read_string("name", rig.name, true);
    if (o.read_float("metresPerUnit", rig.metres_per_unit) && !(rig.metres_per_unit > 0.0f))
      o.error("/metresPerUnit", "must be > 0");
    const bool skeleton_ok = skeleton(o, rig);
    name_map(o, rig.name_map);
    std::vector<std::string> clip_origin;  // manifest pointer each clip came from
    clips(o, rig, clip_origin);
    std::string controller_file;
    o.read_string("controller", controller_file, true);
    o.finish();
    if (!diag_.ok()) return false;

    // Binding by name: unmatched tracks are reported (never silently dropped).
    if (skeleton_ok) {
      for (std::size_t i = 0; i < rig.clips.size(); ++i) {
        const ClipBinding b = bind_clip(rig.clips[i], rig.skeleton, rig.name_map);
        if (b.unmatched.empty()) continue;
        std::string list;
        for (const auto& u : b.unmatched) list += (list.empty() ? "" : ", ") + u;
        diag_.warning(manifest_, clip_origin[i],
                      "clip \"" + rig.clips[i].name + "\": " + std::to_string(b.unmatched.size()) +
                          " track(s) match no joint of the skeleton (after the name map) and are not played: " + list);
      }
    }

    const std::string controller_path = resolve(controller_file, "/controller");
    if (controller_path.empty()) return false;
    Controller controller;
    if (!load_controller_json(controller_path, controller, diag_)) return false;
    if (!validate_controller(controller, rig, controller_path, diag_)) return false;
    rig.controller = std::move(controller);
    if (!diag_.ok()) return false;
    out = std::move(rig);
    return true;
  }

 private:
  // Path relative to the manifest; reports a missing file at `pointer` and returns "".
  std::string resolve(const std::string& rel, const std::string& pointer) {
    if (rel.empty()) {
      diag_.error(manifest_, pointer, "empty path");
      return "";
    }
    const fs::path p = (fs::path(rel).is_absolute() ? fs::path(rel) : dir_ / rel).lexically_normal();
    std::error_code ec;
    if (!fs::is_regular_file(p, ec)) {
      diag_.error(manifest_, pointer, "file not found: " + p.string());
      return "";
    }
    return p.string();
  }

  // Imports a glTF once per (path, skin).
  const GltfAsset* gltf(const std::string& path, int skin) {
    const std::string key = path + "#" + std::to_string(skin);
    auto it = imported_.find(key);
    if (it != imported_.end()) return it->second ? &*it->second : nullptr;
    GltfImportOptions opt;
    opt.skin = skin;
    GltfAsset asset;
    if (!import_gltf(path, opt, asset, diag_)) {
      imported_[key] = std::nullopt;
      return nullptr;
    }
    for (const auto& u : asset.unbound) diag_.warning(path, "", "animation channel not played: " + u);
    return &*(imported_[key] = std::move(asset));
  }

  bool skeleton(ObjectReader& o, Rig& rig) {
    const Json* s = o.get("skeleton", true);
    if (!s) return false;
    const std::size_t errors_before = diag_.error_count();
    ObjectReader so(*s, o.pointer("skeleton"), manifest_, diag_);
    if (!so.valid()) return false;
    std::string file;
    std::int32_t skin = 0;
    so.read_string("gltf", file, true);
    so.read_int("skin", skin);
    so.finish();
    if (diag_.error_count() != errors_before || file.empty()) return false;
    if (skin < 0) {
      diag_.error(manifest_, so.pointer("skin"), "negative skin index " + std::to_string(skin));
      return false;
    }
    const std::string path = resolve(file, so.pointer("gltf"));
    if (path.empty()) return false;
    const GltfAsset* asset = gltf(path, skin);
    if (!asset) return false;
    rig.skeleton = asset->skeleton;
    return true;
  }

  void name_map(ObjectReader& o, NameMap& map) {
    const Json* n = o.get("nameMap");
    if (!n) return;
    ObjectReader no(*n, o.pointer("nameMap"), manifest_, diag_);
    if (!no.valid()) return;
    if (const Json* a = no.get_array("stripPrefixes")) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        std::string p;
        if (json::as_string((*a)[i], json::child_pointer(no.pointer("stripPrefixes"), i), manifest_, diag_, p)) {
          if (p.empty()) diag_.error(manifest_, json::child_pointer(no.pointer("stripPrefixes"), i), "empty prefix");
          map.strip_prefixes.push_back(p);
        }
      }
    }
    if (const Json* a = no.get_array("rename")) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        const std::string at = json::child_pointer(no.pointer("rename"), i);
        ObjectReader ro((*a)[i], at, manifest_, diag_);
        if (!ro.valid()) continue;
        std::string from, to;
        ro.read_string("from", from, true);
        ro.read_string("to", to, true);
        ro.finish();
        for (const auto& [f, t] : map.rename) {
          if (f == from) diag_.error(manifest_, at + "/from", "\"" + from + "\" is renamed twice");
        }
        map.rename.emplace_back(from, to);
      }
    }
    no.finish();
  }

  std::vector<Selection> selections(ObjectReader& so, const char* key, bool allow_index) {
    std::vector<Selection> out;
    const Json* a = so.get_array(key);
    if (!a) return out;
    for (std::size_t i = 0; i < a->size(); ++i) {
      Selection s;
      s.pointer = json::child_pointer(so.pointer(key), i);
      if ((*a)[i].is_string()) {
        s.name = (*a)[i].get<std::string>();
      } else {
        ObjectReader eo((*a)[i], s.pointer, manifest_, diag_);
        if (!eo.valid()) continue;
        if (allow_index && eo.has("index")) {
          eo.read_int("index", s.index);
          if (eo.has("name")) eo.error(s.pointer, "give \"name\" or \"index\", not both");
          if (s.index < 0) eo.error(eo.pointer("index"), "negative index");
        } else {
          eo.read_string("name", s.name, true);
        }
        eo.read_string("as", s.as);
        if (eo.has("as") && s.as.empty()) eo.error(eo.pointer("as"), "empty clip name");
        eo.finish();
      }
      out.push_back(std::move(s));
    }
    return out;
  }

  void clips(ObjectReader& o, Rig& rig, std::vector<std::string>& origin) {
    const Json* a = o.get_array("clips");
    if (!a) return;
    std::map<std::string, std::string> seen;  // clip name -> pointer
    for (std::size_t i = 0; i < a->size(); ++i) {
      const std::string ptr = json::child_pointer(o.pointer("clips"), i);
      const std::size_t errors_before = diag_.error_count();
      ObjectReader so((*a)[i], ptr, manifest_, diag_);
      if (!so.valid()) continue;
      const bool is_gltf = so.has("gltf");
      const bool is_json = so.has("clipsJson");
      if (is_gltf == is_json) {
        so.error(ptr, "a clip source has exactly one of \"gltf\" and \"clipsJson\"");
        so.get("gltf");
        so.get("clipsJson");
        so.get("skin");
        so.get("animations");
        so.get("clips");
        continue;
      }
      std::string file;
      std::int32_t skin = 0;
      std::vector<Selection> wanted;
      if (is_gltf) {
        so.read_string("gltf", file);
        so.read_int("skin", skin);
        wanted = selections(so, "animations", true);
      } else {
        so.read_string("clipsJson", file);
        wanted = selections(so, "clips", false);
      }
      const bool explicit_list = so.has(is_gltf ? "animations" : "clips");
      so.finish();
      if (diag_.error_count() != errors_before) continue;
      const std::string key = is_gltf ? "/gltf" : "/clipsJson";
      const std::string path = resolve(file, ptr + key);
      if (path.empty()) continue;
      std::vector<Clip> source;
      if (is_gltf) {
        if (skin < 0) {
          diag_.error(manifest_, ptr + "/skin", "negative skin index");
          continue;
        }
        const GltfAsset* asset = gltf(path, skin);
        if (!asset) continue;
        source = asset->clips;
      } else if (!load_clips_json(path, source, diag_)) {
        continue;
      }
      auto add = [&](Clip clip, const std::string& at) {
        auto [it, fresh] = seen.emplace(clip.name, at);
        if (!fresh) {
          diag_.error(manifest_, at, "clip name \"" + clip.name + "\" is already used by the clip from " + it->second +
                                         " (clip names are unique in a rig; rename one with \"as\")");
          return;
        }
        rig.clips.push_back(std::move(clip));
        origin.push_back(at);
      };
      if (!explicit_list) {
        for (auto& c : source) add(c, ptr);
        continue;
      }
      for (const Selection& s : wanted) {
        const Clip* found = nullptr;
        if (s.index >= 0) {
          if (static_cast<std::size_t>(s.index) < source.size()) found = &source[static_cast<std::size_t>(s.index)];
        } else {
          for (const auto& c : source) {
            if (c.name == s.name) found = &c;
          }
        }
        if (!found) {
          std::string names;
          for (const auto& c : source) names += (names.empty() ? "" : ", ") + c.name;
          diag_.error(manifest_, s.pointer,
                      (s.index >= 0 ? "no animation with index " + std::to_string(s.index) : "no clip \"" + s.name + "\"") +
                          " in " + path + " (it has: " + (names.empty() ? "none" : names) + ")");
          continue;
        }
        Clip c = *found;
        if (!s.as.empty()) c.name = s.as;
        add(std::move(c), s.pointer);
      }
    }
  }

  const std::string& manifest_;
  fs::path dir_;
  Diagnostics& diag_;
  std::map<std::string, std::optional<GltfAsset>> imported_;
};

}  // namespace

bool load_rig(const std::string& manifest_path, Rig& out, Diagnostics& diag) {
  Diagnostics local;
  Rig rig;
  const bool ok = ManifestLoader(manifest_path, local).load(rig) && local.ok();
  diag.append(local);
  if (!ok) return false;
  out = std::move(rig);
  return true;
}

}  // namespace posecast
