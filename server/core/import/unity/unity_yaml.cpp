#include "core/import/unity/unity_yaml.h"

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace posecast::unity {

namespace fs = std::filesystem;

namespace {

bool read_text(const std::string& path, std::string& out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  out = ss.str();
  return true;
}

std::string trim(const std::string& s) {
  std::size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r')) --e;
  return s.substr(b, e - b);
}

template <typename T>
bool parse_int(const std::string& s, T& out) {
  if (s.empty()) return false;
  const char* first = s.data();
  if (*first == '+') ++first;
  auto [p, ec] = std::from_chars(first, s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

// A document header "--- !u!<classID> &<fileID>[ stripped]".
bool parse_header(const std::string& line, Object& o, std::string& why) {
  std::istringstream ss(line.substr(3));
  std::string tag, anchor, extra;
  ss >> tag >> anchor;
  if (tag.rfind("!u!", 0) != 0) {
    why = "document header without a '!u!<classID>' tag: '" + line + "'";
    return false;
  }
  if (!parse_int(tag.substr(3), o.class_id)) {
    why = "bad class ID in document header '" + line + "'";
    return false;
  }
  if (anchor.size() < 2 || anchor[0] != '&' || !parse_int(anchor.substr(1), o.file_id)) {
    why = "bad '&<fileID>' anchor in document header '" + line + "'";
    return false;
  }
  while (ss >> extra) {
    if (extra == "stripped") {
      o.stripped = true;
    } else {
      why = "unexpected '" + extra + "' in document header '" + line + "'";
      return false;
    }
  }
  return true;
}

}  // namespace

const Object* File::find(std::int64_t file_id) const {
  auto it = by_id.find(file_id);
  return it == by_id.end() ? nullptr : &objects[it->second];
}

std::string describe(const Object& o) {
  std::string s = o.type_name.empty() ? std::string("object") : o.type_name;
  if (o.body.IsMap() && o.body["m_Name"] && o.body["m_Name"].IsScalar() && !o.body["m_Name"].Scalar().empty())
    s += " '" + o.body["m_Name"].Scalar() + "'";
  s += " (!u!" + std::to_string(o.class_id) + " &" + std::to_string(o.file_id) + ")";
  return s;
}

bool parse_file(const std::string& text, const std::string& path, File& out, Diagnostics& diag) {
  if (text.find('\0') != std::string::npos) {
    diag.error(path, "", "binary serialized asset; set Unity's Asset Serialization mode to Force Text");
    return false;
  }
  // Split into lines, keeping 1-based numbers.
  std::vector<std::string> lines;
  {
    std::size_t start = 0;
    while (start <= text.size()) {
      std::size_t nl = text.find('\n', start);
      if (nl == std::string::npos) nl = text.size();
      std::string l = text.substr(start, nl - start);
      if (!l.empty() && l.back() == '\r') l.pop_back();
      lines.push_back(std::move(l));
      start = nl + 1;
    }
  }
  File f;
  f.path = path;
  bool saw_yaml = false;
  std::size_t i = 0;
  for (; i < lines.size(); ++i) {
    const std::string& l = lines[i];
    if (l.rfind("---", 0) == 0) break;
    const std::string t = trim(l);
    if (t.empty() || t[0] == '#') continue;
    if (t.rfind("%YAML", 0) == 0) { saw_yaml = true; continue; }
    if (t[0] == '%') continue;  // %TAG !u! ...
    diag.error(path, "line " + std::to_string(i + 1),
               "not a Unity text-serialized asset (content before the first '---' document)");
    return false;
  }
  if (!saw_yaml) {
    diag.error(path, "line 1", "not a Unity text-serialized asset: no '%YAML' header");
    return false;
  }
  bool ok = true;
  while (i < lines.size()) {
    const std::string& header = lines[i];
    Object o;
    o.line = static_cast<int>(i + 1);
    std::string why;
    if (!parse_header(trim(header), o, why)) {
      diag.error(path, "line " + std::to_string(i + 1), why);
      return false;
    }
    std::string body;
    std::size_t j = i + 1;
    for (; j < lines.size(); ++j) {
      const std::string& l = lines[j];
      if (l.rfind("---", 0) == 0 && (l.size() == 3 || l[3] == ' ')) break;
      if (l == "...") continue;
      body += l;
      body += '\n';
    }
    const std::string where = "line " + std::to_string(o.line) + " (!u!" + std::to_string(o.class_id) + " &" +
                              std::to_string(o.file_id) + ")";
    try {
      YAML::Node doc = YAML::Load(body);
      if (doc.IsMap() && doc.size() == 1) {
        auto it = doc.begin();
        o.type_name = it->first.as<std::string>();
        o.body = it->second;
        if (!o.stripped && !o.body.IsMap() && !o.body.IsNull()) {
          diag.error(path, where, "the body of '" + o.type_name + "' is not a map");
          ok = false;
        }
      } else if (!o.stripped) {
        diag.error(path, where, "a document must hold exactly one 'ClassName:' map");
        ok = false;
      }
    } catch (const YAML::Exception& e) {
      diag.error(path, "line " + std::to_string(o.line + 1 + e.mark.line) + " (!u!" + std::to_string(o.class_id) +
                           " &" + std::to_string(o.file_id) + ")",
                 "YAML syntax error: " + e.msg);
      ok = false;
    }
    if (f.by_id.count(o.file_id)) {
      diag.error(path, where, "duplicate fileID " + std::to_string(o.file_id));
      ok = false;
    }
    f.by_id.emplace(o.file_id, f.objects.size());
    f.objects.push_back(std::move(o));
    i = j;
  }
  if (!ok) return false;
  out = std::move(f);
  return true;
}

std::string meta_guid(const std::string& meta_text) {
  std::istringstream ss(meta_text);
  std::string line;
  while (std::getline(ss, line)) {
    if (line.rfind("guid:", 0) == 0) return trim(line.substr(5));
  }
  return "";
}

std::map<std::int64_t, std::string> model_clip_names(const std::string& meta_text) {
  std::map<std::int64_t, std::string> names;
  if (meta_text.empty()) return names;
  try {
    YAML::Node doc = YAML::Load(meta_text);
    YAML::Node importer = doc["ModelImporter"];
    if (!importer) return names;
    if (YAML::Node table = importer["internalIDToNameTable"]; table && table.IsSequence()) {
      for (const auto& e : table) {
        YAML::Node first = e["first"];
        if (!first || !first.IsMap()) continue;
        for (const auto& kv : first) {
          if (kv.first.Scalar() != "74") continue;  // AnimationClip sub-assets only
          std::int64_t id = 0;
          if (parse_int(kv.second.Scalar(), id) && e["second"]) names[id] = e["second"].Scalar();
        }
      }
    }
    if (YAML::Node table = importer["fileIDToRecycleName"]; table && table.IsMap()) {
      for (const auto& kv : table) {
        std::int64_t id = 0;
        // Legacy layout: 74xxxxx = AnimationClip sub-asset ids.
        if (parse_int(kv.first.Scalar(), id) && id / 100000 == 74 && !names.count(id))
          names[id] = kv.second.Scalar();
      }
    }
  } catch (const YAML::Exception&) {
    // An unreadable .meta only costs the clip names; the caller reports the clip as unresolved.
  }
  return names;
}

void AssetDatabase::index(const std::string& root, Diagnostics& diag, void (*progress)(std::size_t, void*),
                          void* progress_ctx) {
  std::error_code ec;
  std::vector<fs::path> metas;
  for (auto it = fs::recursive_directory_iterator(root, fs::directory_options::skip_permission_denied, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (it->is_regular_file(ec) && it->path().extension() == ".meta") metas.push_back(it->path());
  }
  if (ec) diag.warning(root, "", "could not list the whole folder: " + ec.message());
  std::sort(metas.begin(), metas.end());
  std::size_t n = 0;
  for (const auto& m : metas) {
    std::string text;
    if (!read_text(m.string(), text)) continue;
    const std::string guid = meta_guid(text);
    std::string asset = m.string();
    asset.resize(asset.size() - 5);
    if (!guid.empty()) {
      auto [it, inserted] = guid_to_path_.emplace(guid, asset);
      if (!inserted && it->second != asset)
        diag.warning(m.string(), "guid", "guid " + guid + " is also used by " + it->second + "; keeping the first");
      path_to_guid_.emplace(asset, guid);
    }
    if (progress && (++n % 500) == 0) progress(n, progress_ctx);
  }
}

bool AssetDatabase::add_asset(const std::string& asset_path, Diagnostics& diag) {
  std::string text;
  if (!read_text(asset_path + ".meta", text)) {
    diag.warning(asset_path + ".meta", "", "no .meta file: other assets cannot reference this one by guid");
    return false;
  }
  const std::string guid = meta_guid(text);
  if (guid.empty()) {
    diag.warning(asset_path + ".meta", "", "no 'guid:' line");
    return false;
  }
  guid_to_path_.emplace(guid, asset_path);
  path_to_guid_.emplace(asset_path, guid);
  return true;
}

std::string AssetDatabase::path_for_guid(const std::string& guid) const {
  auto it = guid_to_path_.find(guid);
  return it == guid_to_path_.end() ? std::string() : it->second;
}

std::string AssetDatabase::guid_for_path(const std::string& path) const {
  auto it = path_to_guid_.find(path);
  return it == path_to_guid_.end() ? std::string() : it->second;
}

std::string AssetDatabase::meta_text(const std::string& asset_path) const {
  std::string text;
  if (!read_text(asset_path + ".meta", text)) return "";
  return text;
}

const File* AssetDatabase::load(const std::string& path, Diagnostics& diag) {
  if (auto it = files_.find(path); it != files_.end()) return it->second.get();
  if (auto it = failed_.find(path); it != failed_.end()) {
    diag.append(it->second);
    return nullptr;
  }
  Diagnostics local;
  std::string text;
  auto f = std::make_unique<File>();
  if (!read_text(path, text)) {
    local.error(path, "", "cannot read the file");
  } else {
    parse_file(text, path, *f, local);
  }
  diag.append(local);
  if (!local.ok()) {
    failed_.emplace(path, local);
    return nullptr;
  }
  const File* p = f.get();
  files_.emplace(path, std::move(f));
  return p;
}

}  // namespace posecast::unity
