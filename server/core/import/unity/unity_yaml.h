// Unity's text serialization ("Force Text" YAML, spec §16.1), read one object at a time.
//
// A Unity asset file is a YAML 1.1 stream with a `%TAG !u! tag:unity3d.com,2011:` directive and
// one document per object, introduced by `--- !u!<classID> &<fileID>` (optionally followed by
// `stripped`). yaml-cpp does not cope with every quirk of these headers (the `!u!` tag shorthand,
// `stripped` after the anchor, 64-bit negative anchors), so the header lines are parsed here and
// yaml-cpp only ever sees one document body ("ClassName:\n  m_Field: ...").
//
// Internal to the Unity importer (exposes yaml-cpp types); the public API is unity_import.h.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "core/base/diagnostics.h"

namespace posecast::unity {

// One object of a file: a document of the stream.
struct Object {
  int class_id = 0;           // from `!u!<classID>`
  std::int64_t file_id = 0;   // from `&<fileID>`; unique within the file
  bool stripped = false;      // `stripped` documents (prefab stubs) carry no usable data
  std::string type_name;      // the body's single top-level key ("AnimatorState")
  YAML::Node body;            // the value under type_name (a map; null for stripped stubs)
  int line = 0;               // 1-based line of the `---` header, for messages
};

// A parsed asset file.
struct File {
  std::string path;
  std::vector<Object> objects;                            // file order
  std::unordered_map<std::int64_t, std::size_t> by_id;    // file_id -> index in objects
  const Object* find(std::int64_t file_id) const;        // nullptr if absent
};

// Parses `text` (named `path` in messages). Errors name the file, the line and the object.
// On error `out` is untouched.
bool parse_file(const std::string& text, const std::string& path, File& out, Diagnostics& diag);

// `{fileID: N, guid: G, type: T}`. fileID 0 without guid = null reference.
struct Ref {
  std::int64_t file_id = 0;
  std::string guid;  // empty: same file
  int type = 0;      // 2 = native asset (.anim, .asset, .mask, ...), 3 = sub-asset of an imported file (FBX)
  bool is_null() const { return file_id == 0 && guid.empty(); }
};

// The human-readable name of an object for messages: "AnimatorState 'Walk' (!u!1102 &-513...)".
std::string describe(const Object& o);

// The guid -> asset path index of a folder's `.meta` files, and a cache of parsed files.
class AssetDatabase {
 public:
  // Indexes every `*.meta` under `root` (recursively). `progress` (may be null) is called with the
  // number of .meta files read so far every 500 files. Duplicate guids are reported as warnings
  // (Unity itself regenerates one of them); the first path in directory order wins.
  void index(const std::string& root, Diagnostics& diag, void (*progress)(std::size_t, void*) = nullptr,
             void* progress_ctx = nullptr);
  // Registers one asset (its `<path>.meta` must hold `guid:`); used for files outside the root.
  bool add_asset(const std::string& asset_path, Diagnostics& diag);

  // "" if the guid is unknown.
  std::string path_for_guid(const std::string& guid) const;
  std::string guid_for_path(const std::string& path) const;  // "" if unknown
  // The `.meta` text of an asset ("" if unreadable); FBX clip names live there.
  std::string meta_text(const std::string& asset_path) const;

  // Loads and parses `path` once; nullptr on error (reported to diag each time it is asked).
  const File* load(const std::string& path, Diagnostics& diag);

  std::size_t guid_count() const { return guid_to_path_.size(); }

 private:
  std::unordered_map<std::string, std::string> guid_to_path_;
  std::unordered_map<std::string, std::string> path_to_guid_;
  std::map<std::string, std::unique_ptr<File>> files_;
  std::map<std::string, Diagnostics> failed_;
};

// Reads the `guid:` line of a .meta file's text ("" if none).
std::string meta_guid(const std::string& meta_text);

// Names of the clips inside an imported model (FBX) from its .meta text: Unity 2019.3+
// `internalIDToNameTable` (first: {74: id}, second: name) and older `fileIDToRecycleName`
// (7400000: name). Returns fileID -> clip name.
std::map<std::int64_t, std::string> model_clip_names(const std::string& meta_text);

}  // namespace posecast::unity
