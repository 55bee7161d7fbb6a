// Importer of Unity Animator assets as they are: .controller (AnimatorController and the objects
// its layers reference), .anim clips, .asset blend trees, .mask avatar masks, resolved through
// the .meta files of a Unity Assets folder. docs/unity-import.md describes the mapping.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "core/asset/clip.h"
#include "core/asset/controller.h"
#include "core/base/diagnostics.h"

namespace posecast {

// A clip the controller names but whose data is not available as YAML: a sub-asset of an
// imported model (FBX, reference type 3) or a native asset whose guid is not in the folder.
struct UnityUnresolvedClip {
  std::string name;         // the name the controller uses for it (see docs/unity-import.md)
  std::string guid;         // referenced guid
  std::int64_t file_id = 0; // referenced fileID inside that asset
  std::string source;       // the referenced asset's path, or "" when the guid is unknown
  std::string reason;       // "clip inside an imported model (FBX)", "guid not found", ...
  bool missing_asset = false;  // the guid is not in the Assets folder: "no motion" unless bound (§16.1)
  std::vector<std::string> used_by;  // "Base Layer/Walk" (state paths, blend-tree children)
};

struct UnityImportOptions {
  // Euler curves are resampled into quaternion Hermite keys until the angular error is at most
  // this (radians) everywhere (docs/unity-import.md "Euler curves").
  double euler_max_error_rad = 1e-5;
  // Joint name of curves whose path is "" (the GameObject that holds the Animator itself); a
  // rig's name map or `posecast import-unity --root-joint` can point it at a real joint.
  std::string root_joint_name = "(root)";
  // Called with a short line of progress text during long imports (may be empty).
  std::function<void(const std::string&)> progress;
};

struct UnityImport {
  Controller controller;
  std::vector<Clip> clips;                        // clips read from .anim / embedded YAML
  std::vector<UnityUnresolvedClip> unresolved;    // clips named by the controller, not readable
  std::vector<std::string> ignored;               // "what: why" for everything read but not used
  // Per imported clip (same order as clips): track index -> full Unity transform path.
  std::map<std::string, std::vector<std::string>> track_paths;
  std::vector<std::string> files;                 // every file read, in order
};

// Imports `controller_path` (a .controller file). `assets_root` is the folder whose .meta files
// resolve guids ("" = the nearest parent folder named "Assets", else the controller's folder).
// On error `out` is untouched and every problem names the file and the object at fault.
bool import_unity_controller(const std::string& controller_path, const std::string& assets_root,
                             const UnityImportOptions& options, UnityImport& out, Diagnostics& diag);

// Imports one AnimationClip (class 74) from a .anim file (its main object, or the only clip).
bool import_unity_clip(const std::string& anim_path, const UnityImportOptions& options, Clip& out,
                       std::vector<std::string>& track_paths, Diagnostics& diag);

// The .controller files under an Assets folder, sorted.
std::vector<std::string> find_unity_controllers(const std::string& folder);

// Picks, for each unresolved clip, a stand-in among `available` clip names: the one `mapping`
// names for it (key: the unresolved name, or "guid:fileID"), else an available clip of the same
// name. Returns (unresolved name, stand-in name) pairs; matched clips are removed from
// `unresolved`, which keeps those left unresolved.
std::vector<std::pair<std::string, std::string>> match_unresolved_clips(
    std::vector<UnityUnresolvedClip>& unresolved, const std::map<std::string, std::string>& mapping,
    const std::vector<std::string>& available);

// match_unresolved_clips, then renames the matched clips in `controller` to their stand-ins.
void bind_unresolved_clips(Controller& controller, std::vector<UnityUnresolvedClip>& unresolved,
                           const std::map<std::string, std::string>& mapping,
                           const std::vector<std::string>& available);

// Spec §16.1: a motion whose guid is not in the Assets folder is "no motion". Call after binding
// stand-ins: clears every motion that names a still-unresolved missing-asset clip (the state then
// plays nothing) and returns those clips (for the report), removing them from `unresolved`. Clips
// inside FBX files that exist, and missing additive-reference clips, stay unresolved.
std::vector<UnityUnresolvedClip> clear_missing_motions(Controller& controller,
                                                       std::vector<UnityUnresolvedClip>& unresolved);

}  // namespace posecast
