// glTF 2.0 importer. tinygltf parses the JSON / GLB container and loads the buffers; everything
// the animation model depends on (indices, accessor types and bounds, key times, hierarchy) is
// checked here, with the glTF index in every message. See docs/gltf-import.md.
#include "core/import/gltf_importer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <unordered_map>

#include <tiny_gltf.h>

#include "core/base/transform.h"

namespace posecast {

namespace {

using tinygltf::Model;

std::string at(const char* array, std::size_t i) { return std::string(array) + "[" + std::to_string(i) + "]"; }
std::string at(const char* array, int i) { return std::string(array) + "[" + std::to_string(i) + "]"; }

const char* type_name(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return "SCALAR";
    case TINYGLTF_TYPE_VEC2: return "VEC2";
    case TINYGLTF_TYPE_VEC3: return "VEC3";
    case TINYGLTF_TYPE_VEC4: return "VEC4";
    case TINYGLTF_TYPE_MAT2: return "MAT2";
    case TINYGLTF_TYPE_MAT3: return "MAT3";
    case TINYGLTF_TYPE_MAT4: return "MAT4";
    default: return "unknown";
  }
}

int type_components(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    case TINYGLTF_TYPE_MAT2: return 4;
    case TINYGLTF_TYPE_MAT3: return 9;
    case TINYGLTF_TYPE_MAT4: return 16;
    default: return 0;
  }
}

int component_size(int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;  // int / uint / double are not valid for animation data
  }
}

glm::dquat dq(double w, double x, double y, double z) {
  glm::dquat q;
  q.w = w;
  q.x = x;
  q.y = y;
  q.z = z;
  return q;
}

// The most elements an accessor without a bufferView (all zeros) may have: 2^24, hours of keys.
constexpr std::size_t kMaxZeroAccessorElements = std::size_t{1} << 24;

struct Importer {
  const Model& m;
  const std::string& file;
  Diagnostics& diag;

  // Reads accessor `index` (used as `role`, e.g. "animations[0].samplers[2].output") into `out`
  // as rows of the type's component count. Only FLOAT is accepted, plus normalized
  // (u)byte/(u)short when `allow_normalized` (glTF rotation outputs). Values must be finite.
  bool read_accessor(int index, const std::string& role, int want_type, bool allow_normalized,
                     std::vector<float>& out) {
    if (index < 0 || static_cast<std::size_t>(index) >= m.accessors.size()) {
      diag.error(file, role,
                 "accessor index " + std::to_string(index) + " is out of range (" + std::to_string(m.accessors.size()) +
                     " accessors)");
      return false;
    }
    const tinygltf::Accessor& a = m.accessors[static_cast<std::size_t>(index)];
    const std::string loc = at("accessors", index);
    const std::string used = " (used as " + role + ")";
    if (a.type != want_type) {
      diag.error(file, loc,
                 std::string("type is ") + type_name(a.type) + ", expected " + type_name(want_type) + used);
      return false;
    }
    const bool is_float = a.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT;
    const int csize = component_size(a.componentType);
    if (!is_float && (!allow_normalized || csize == 0 || csize == 4 || !a.normalized)) {
      diag.error(file, loc,
                 "componentType " + std::to_string(a.componentType) +
                     (allow_normalized ? " is not FLOAT or a normalized byte/short" : " is not FLOAT") + used);
      return false;
    }
    if (a.sparse.isSparse) {
      diag.error(file, loc, "sparse accessors are not supported for animation data" + used);
      return false;
    }
    if (a.count == 0) {
      diag.error(file, loc, "count is 0" + used);
      return false;
    }
    const int comps = type_components(want_type);
    const std::size_t n = a.count * static_cast<std::size_t>(comps);
    if (a.bufferView < 0) {
      // glTF: an accessor without a bufferView is all zeros. Nothing in the file bounds its count,
      // so a limit does (else a corrupt count allocates gigabytes).
      if (a.count > kMaxZeroAccessorElements) {
        diag.error(file, loc,
                   "count " + std::to_string(a.count) + " exceeds " + std::to_string(kMaxZeroAccessorElements) +
                       " for an accessor without a bufferView" + used);
        return false;
      }
      out.assign(n, 0.0f);
      return true;
    }
    if (static_cast<std::size_t>(a.bufferView) >= m.bufferViews.size()) {
      diag.error(file, loc, "bufferView " + std::to_string(a.bufferView) + " is out of range" + used);
      return false;
    }
    const tinygltf::BufferView& bv = m.bufferViews[static_cast<std::size_t>(a.bufferView)];
    const std::string bvloc = at("bufferViews", a.bufferView);
    if (bv.buffer < 0 || static_cast<std::size_t>(bv.buffer) >= m.buffers.size()) {
      diag.error(file, bvloc, "buffer " + std::to_string(bv.buffer) + " is out of range");
      return false;
    }
    const std::vector<unsigned char>& data = m.buffers[static_cast<std::size_t>(bv.buffer)].data;
    const std::uint64_t elem = static_cast<std::uint64_t>(csize) * static_cast<std::uint64_t>(comps);
    const std::uint64_t stride = bv.byteStride != 0 ? bv.byteStride : elem;
    if (stride < elem) {
      diag.error(file, bvloc, "byteStride " + std::to_string(bv.byteStride) + " is smaller than an element of " + loc);
      return false;
    }
    if (bv.byteOffset > data.size() || bv.byteLength > data.size() - bv.byteOffset) {
      diag.error(file, bvloc,
                 "byteOffset " + std::to_string(bv.byteOffset) + " + byteLength " + std::to_string(bv.byteLength) + " exceeds " +
                     at("buffers", bv.buffer) + " (" + std::to_string(data.size()) + " bytes)");
      return false;
    }
    // Each term is bounded by byteLength before the sum is formed, so nothing overflows.
    if (a.count > bv.byteLength || a.byteOffset > bv.byteLength || stride > bv.byteLength ||
        static_cast<std::uint64_t>(a.byteOffset) + stride * (a.count - 1) + elem > bv.byteLength) {
      diag.error(file, loc,
                 std::to_string(a.count) + " elements at byteOffset " + std::to_string(a.byteOffset) + " do not fit in " +
                     bvloc + " (" + std::to_string(bv.byteLength) + " bytes)" + used);
      return false;
    }
    out.assign(n, 0.0f);  // only now: the count is bounded by the buffer's bytes
    const unsigned char* base = data.data() + bv.byteOffset + a.byteOffset;
    for (std::size_t e = 0; e < a.count; ++e) {
      const unsigned char* p = base + e * stride;
      for (int c = 0; c < comps; ++c) {
        const unsigned char* q = p + c * csize;
        float v = 0.0f;
        // Normalized integers per the glTF 2.0 spec (3.11, "Animations"): max(c / 127, -1) etc.
        switch (a.componentType) {
          case TINYGLTF_COMPONENT_TYPE_FLOAT: std::memcpy(&v, q, 4); break;
          case TINYGLTF_COMPONENT_TYPE_BYTE: {
            std::int8_t i8;
            std::memcpy(&i8, q, 1);
            v = std::max(static_cast<float>(i8) / 127.0f, -1.0f);
            break;
          }
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: v = static_cast<float>(*q) / 255.0f; break;
          case TINYGLTF_COMPONENT_TYPE_SHORT: {
            std::int16_t i16;
            std::memcpy(&i16, q, 2);
            v = std::max(static_cast<float>(i16) / 32767.0f, -1.0f);
            break;
          }
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
            std::uint16_t u16;
            std::memcpy(&u16, q, 2);
            v = static_cast<float>(u16) / 65535.0f;
            break;
          }
          default: break;
        }
        if (!std::isfinite(v)) {
          diag.error(file, loc, "element " + std::to_string(e) + " component " + std::to_string(c) + " is not finite" + used);
          return false;
        }
        out[e * static_cast<std::size_t>(comps) + static_cast<std::size_t>(c)] = v;
      }
    }
    return true;
  }

  // A node's local matrix in double precision (matrix, or T * R * S).
  glm::dmat4 node_matrix(const tinygltf::Node& n) const {
    if (n.matrix.size() == 16) {
      glm::dmat4 r;
      for (int c = 0; c < 4; ++c)
        for (int k = 0; k < 4; ++k) r[c][k] = n.matrix[static_cast<std::size_t>(c * 4 + k)];
      return r;
    }
    glm::dvec3 t(0.0), s(1.0);
    glm::dquat q = dq(1.0, 0.0, 0.0, 0.0);
    if (n.translation.size() == 3) t = {n.translation[0], n.translation[1], n.translation[2]};
    if (n.scale.size() == 3) s = {n.scale[0], n.scale[1], n.scale[2]};
    if (n.rotation.size() == 4) {
      q = dq(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
      const double len = glm::length(q);
      if (len > 0.0) q = q / len;
    }
    glm::dmat4 r = glm::mat4_cast(q);
    r[0] *= s.x;
    r[1] *= s.y;
    r[2] *= s.z;
    r[3] = glm::dvec4(t, 1.0);
    return r;
  }

  // Checks a node's TRS / matrix (sizes, finite values, non-zero quaternion).
  bool check_node_transform(int index) {
    const tinygltf::Node& n = m.nodes[static_cast<std::size_t>(index)];
    const std::string loc = at("nodes", index);
    bool ok = true;
    auto check = [&](const std::vector<double>& v, std::size_t want, const char* what) {
      if (v.empty()) return;
      if (v.size() != want) {
        diag.error(file, loc, std::string(what) + " has " + std::to_string(v.size()) + " numbers, expected " + std::to_string(want));
        ok = false;
        return;
      }
      for (double x : v)
        if (!std::isfinite(x) || std::fabs(x) > 3.0e38) {
          diag.error(file, loc, std::string(what) + " has a non-finite value");
          ok = false;
          return;
        }
    };
    check(n.matrix, 16, "matrix");
    check(n.translation, 3, "translation");
    check(n.rotation, 4, "rotation");
    check(n.scale, 3, "scale");
    if (ok && n.rotation.size() == 4) {
      if (is_zero_quaternion(n.rotation[0], n.rotation[1], n.rotation[2], n.rotation[3])) {
        diag.error(file, loc, "rotation is a zero quaternion");
        ok = false;
      }
    }
    return ok;
  }

  // The node's local transform as TRS (a matrix is decomposed; shear is rejected).
  bool node_trs(int index, Transform& out) {
    const tinygltf::Node& n = m.nodes[static_cast<std::size_t>(index)];
    const glm::dmat4 mat = node_matrix(n);
    if (n.matrix.size() != 16) {
      glm::dquat q = dq(1.0, 0.0, 0.0, 0.0);
      if (n.rotation.size() == 4) {
        q = dq(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
        q = q / glm::length(q);
      }
      out.translation = glm::vec3(glm::dvec3(mat[3]));
      out.rotation = glm::quat(q);
      out.scale = n.scale.size() == 3 ? glm::vec3(glm::dvec3(n.scale[0], n.scale[1], n.scale[2])) : glm::vec3(1.0f);
      return true;
    }
    const std::string loc = at("nodes", index);
    if (std::fabs(mat[0][3]) > 1e-9 || std::fabs(mat[1][3]) > 1e-9 || std::fabs(mat[2][3]) > 1e-9 ||
        std::fabs(mat[3][3] - 1.0) > 1e-9) {
      diag.error(file, loc, "matrix is not affine (its last row must be 0 0 0 1)");
      return false;
    }
    glm::dvec3 s{glm::length(glm::dvec3(mat[0])), glm::length(glm::dvec3(mat[1])), glm::length(glm::dvec3(mat[2]))};
    if (s.x < 1e-12 || s.y < 1e-12 || s.z < 1e-12) {
      diag.error(file, loc, "matrix has a zero scale axis and cannot be decomposed into TRS");
      return false;
    }
    glm::dmat3 rot{glm::dvec3(mat[0]) / s.x, glm::dvec3(mat[1]) / s.y, glm::dvec3(mat[2]) / s.z};
    if (glm::determinant(rot) < 0.0) {  // mirror: fold into a negative x scale
      s.x = -s.x;
      rot[0] = -rot[0];
    }
    const glm::dquat q = glm::normalize(glm::quat_cast(rot));
    // Reject shear: the recomposed TRS must reproduce the matrix.
    glm::dmat4 back = glm::mat4_cast(q);
    back[0] *= s.x;
    back[1] *= s.y;
    back[2] *= s.z;
    back[3] = mat[3];
    double scale_ref = std::max({std::fabs(s.x), std::fabs(s.y), std::fabs(s.z), 1.0});
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k)
        if (std::fabs(back[c][k] - mat[c][k]) > 1e-5 * scale_ref) {
          diag.error(file, loc, "matrix has shear and cannot be represented as translation/rotation/scale");
          return false;
        }
    out.translation = glm::vec3(glm::dvec3(mat[3]));
    out.rotation = glm::quat(q);
    out.scale = glm::vec3(s);
    return true;
  }
};

std::string lower_ext(const std::string& path) {
  const auto dot = path.find_last_of('.');
  if (dot == std::string::npos) return "";
  std::string e = path.substr(dot + 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

// Textures are not needed: skip image decoding (and missing image files are not an error).
bool skip_image(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
  return true;
}

// Reads the .gltf / .glb and its buffers for tinygltf. Its own reader takes a directory (a
// buffer uri of "../") for a file of 2^63 bytes and throws bad_alloc; this one reads regular
// files only, and none larger than a GLB can address (4 GiB).
bool read_regular_file(std::vector<unsigned char>* out, std::string* err, const std::string& path, void*) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const auto fail = [&](const std::string& why) {
    if (err) *err += path + ": " + why + "\n";
    return false;
  };
  if (!fs::is_regular_file(path, ec)) return fail(fs::exists(path, ec) ? "not a regular file" : "file not found");
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) return fail("cannot read its size: " + ec.message());
  if (size == 0) return fail("file is empty");
  if (size > (std::uintmax_t{1} << 32)) return fail("larger than 4 GiB");
  std::ifstream in(path, std::ios::binary);
  std::vector<unsigned char> bytes(static_cast<std::size_t>(size));
  if (!in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size))) return fail("read error");
  *out = std::move(bytes);
  return true;
}

enum class Path { kTranslation, kRotation, kScale };

}  // namespace

bool import_gltf(const std::string& path, const GltfImportOptions& options, GltfAsset& out, Diagnostics& diag) {
  Diagnostics local;
  Model model;
  {
    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(skip_image, nullptr);
    loader.SetFsCallbacks({&tinygltf::FileExists, &tinygltf::ExpandFilePath, &read_regular_file,
                           &tinygltf::WriteWholeFile, nullptr});
    std::string err, warn;
    const std::string ext = lower_ext(path);
    if (ext != "glb" && ext != "gltf") {
      diag.error(path, "", "not a glTF file: expected a .gltf or .glb extension");
      return false;
    }
    bool loaded = false;
    try {
      loaded = ext == "glb" ? loader.LoadBinaryFromFile(&model, &err, &warn, path)
                            : loader.LoadASCIIFromFile(&model, &err, &warn, path);
    } catch (const std::exception& e) {  // tinygltf's parser may throw (e.g. bad_alloc)
      diag.error(path, "", std::string("cannot load glTF: ") + e.what());
      return false;
    }
    // Images are never loaded (skip_image), so tinygltf's notes about missing image files are
    // noise; every other tinygltf warning is passed on.
    std::size_t start = 0;
    while (start < warn.size()) {
      std::size_t end = warn.find('\n', start);
      if (end == std::string::npos) end = warn.size();
      const std::string line = warn.substr(start, end - start);
      start = end + 1;
      if (line.empty() || line.find("image") != std::string::npos || line.find("File not found") != std::string::npos)
        continue;
      local.warning(path, "", "tinygltf: " + line);
    }
    // tinygltf 2.7 reports an absent (optional) skin.inverseBindMatrices as an error but loads the
    // file with -1 there; glTF says identity matrices then, which is what we do.
    for (std::size_t p = err.find("'inverseBindMatrices' property is missing in Skin."); p != std::string::npos;
         p = err.find("'inverseBindMatrices' property is missing in Skin.")) {
      std::size_t end = err.find('\n', p);
      err.erase(p, end == std::string::npos ? std::string::npos : end - p + 1);
    }
    if (!loaded || !err.empty()) {
      if (!err.empty() && err.back() == '\n') err.pop_back();
      local.error(path, "", "cannot load glTF: " + (err.empty() ? std::string("unknown error") : err));
      diag.append(local);
      return false;
    }
  }

  Importer im{model, path, local};
  const std::size_t node_count = model.nodes.size();

  // --- Node hierarchy: children in range, one parent per node, no cycles.
  std::vector<int> parent_of(node_count, -1);
  bool hierarchy_ok = true;
  for (std::size_t n = 0; n < node_count; ++n) {
    const auto& children = model.nodes[n].children;
    for (std::size_t k = 0; k < children.size(); ++k) {
      const int c = children[k];
      const std::string loc = at("nodes", n) + ".children[" + std::to_string(k) + "]";
      if (c < 0 || static_cast<std::size_t>(c) >= node_count) {
        local.error(path, loc, "node index " + std::to_string(c) + " is out of range (" + std::to_string(node_count) + " nodes)");
        hierarchy_ok = false;
      } else if (static_cast<std::size_t>(c) == n) {
        local.error(path, loc, "node is its own child (cycle in the node hierarchy)");
        hierarchy_ok = false;
      } else if (parent_of[static_cast<std::size_t>(c)] >= 0) {
        local.error(path, loc,
                    at("nodes", c) + " already has the parent " + at("nodes", parent_of[static_cast<std::size_t>(c)]) +
                        " (a node may have only one parent)");
        hierarchy_ok = false;
      } else {
        parent_of[static_cast<std::size_t>(c)] = static_cast<int>(n);
      }
    }
  }
  if (hierarchy_ok) {
    std::vector<char> in_cycle(node_count, 0);
    for (std::size_t n = 0; n < node_count && hierarchy_ok; ++n) {
      int p = parent_of[n];
      std::size_t steps = 0;
      while (p >= 0 && steps <= node_count) {
        p = parent_of[static_cast<std::size_t>(p)];
        ++steps;
      }
      if (p >= 0) {
        local.error(path, at("nodes", n), "node is part of a cycle in the node hierarchy (children lists loop)");
        hierarchy_ok = false;
      }
    }
  }
  if (!hierarchy_ok) {
    diag.append(local);
    return false;
  }

  // --- Skin -> skeleton.
  GltfAsset asset;
  Skeleton& sk = asset.skeleton;
  if (model.skins.empty()) {
    local.error(path, "skins", "the file has no skin; posecast takes the skeleton from a skin");
    diag.append(local);
    return false;
  }
  if (options.skin < 0 || static_cast<std::size_t>(options.skin) >= model.skins.size()) {
    local.error(path, at("skins", options.skin),
                "skin index is out of range (the file has " + std::to_string(model.skins.size()) + " skins)");
    diag.append(local);
    return false;
  }
  const tinygltf::Skin& skin = model.skins[static_cast<std::size_t>(options.skin)];
  const std::string skin_loc = at("skins", options.skin);
  sk.name = skin.name.empty() ? "skin" + std::to_string(options.skin) : skin.name;
  if (skin.joints.empty()) {
    local.error(path, skin_loc + ".joints", "the skin has no joints");
    diag.append(local);
    return false;
  }
  std::unordered_map<int, int> joint_of_node;  // node index -> joint index
  bool joints_ok = true;
  for (std::size_t j = 0; j < skin.joints.size(); ++j) {
    const int node = skin.joints[j];
    const std::string loc = skin_loc + ".joints[" + std::to_string(j) + "]";
    if (node < 0 || static_cast<std::size_t>(node) >= node_count) {
      local.error(path, loc, "node index " + std::to_string(node) + " is out of range (" + std::to_string(node_count) + " nodes)");
      joints_ok = false;
      continue;
    }
    auto [it, inserted] = joint_of_node.emplace(node, static_cast<int>(j));
    if (!inserted) {
      local.error(path, loc, at("nodes", node) + " is listed twice (also at joints[" + std::to_string(it->second) + "])");
      joints_ok = false;
    }
  }
  if (!joints_ok) {
    diag.append(local);
    return false;
  }
  const std::size_t jc = skin.joints.size();
  sk.joint_names.resize(jc);
  sk.parents.assign(jc, -1);
  sk.bind_pose.resize(jc);
  sk.inverse_bind.assign(jc, glm::mat4(1.0f));
  std::unordered_map<std::string, std::size_t> name_used;
  int root_parent_node = -2;  // -2: not yet seen; -1: roots are scene roots
  std::size_t first_root = 0;
  for (std::size_t j = 0; j < jc; ++j) {
    const int node = skin.joints[j];
    const std::string loc = skin_loc + ".joints[" + std::to_string(j) + "]";
    const tinygltf::Node& nd = model.nodes[static_cast<std::size_t>(node)];
    sk.joint_names[j] = nd.name.empty() ? "node" + std::to_string(node) : nd.name;
    auto [it, inserted] = name_used.emplace(sk.joint_names[j], j);
    if (!inserted)
      local.error(path, loc,
                  "joint name '" + sk.joint_names[j] + "' (" + at("nodes", node) + ") is also the name of " + skin_loc +
                      ".joints[" + std::to_string(it->second) + "]; joint names must be unique (tracks bind by name)");
    if (im.check_node_transform(node)) im.node_trs(node, sk.bind_pose[j]);
    // Parent: nearest ancestor node that is a joint of this skin. A non-joint node in between
    // would carry a transform the skeleton cannot represent.
    int p = parent_of[static_cast<std::size_t>(node)];
    int first_non_joint = -1;
    while (p >= 0 && joint_of_node.find(p) == joint_of_node.end()) {
      if (first_non_joint < 0) first_non_joint = p;
      p = parent_of[static_cast<std::size_t>(p)];
    }
    if (p >= 0) {
      const int pj = joint_of_node[p];
      if (first_non_joint >= 0)
        local.error(path, loc,
                    at("nodes", first_non_joint) + " lies between this joint (" + at("nodes", node) + ") and its parent joint " +
                        at("nodes", p) + " but is not a joint of the skin; add it to the skin's joints");
      if (pj > static_cast<int>(j))
        local.error(path, loc,
                    "its parent joint " + at("nodes", p) + " comes later, at " + skin_loc + ".joints[" + std::to_string(pj) +
                        "]; posecast requires parents before children in the joints array");
      sk.parents[j] = pj;
    } else {
      const int above = parent_of[static_cast<std::size_t>(node)];
      if (root_parent_node == -2) {
        root_parent_node = above;
        first_root = j;
      } else if (root_parent_node != above) {
        local.error(path, loc,
                    "root joint " + at("nodes", node) + " has a different parent node than the root joint at " + skin_loc +
                        ".joints[" + std::to_string(first_root) + "]; all root joints must share one parent node");
      }
    }
  }
  // root_parent: product of node matrices from the scene root down to the roots' parent.
  {
    glm::dmat4 rp(1.0);
    for (int p = root_parent_node; p >= 0; p = parent_of[static_cast<std::size_t>(p)]) {
      if (!im.check_node_transform(p)) break;
      rp = im.node_matrix(model.nodes[static_cast<std::size_t>(p)]) * rp;
    }
    sk.root_parent = glm::mat4(rp);
  }
  if (skin.inverseBindMatrices >= 0) {
    std::vector<float> ibm;
    if (im.read_accessor(skin.inverseBindMatrices, skin_loc + ".inverseBindMatrices", TINYGLTF_TYPE_MAT4, false, ibm)) {
      const std::size_t count = ibm.size() / 16;
      if (count < jc) {
        local.error(path, at("accessors", skin.inverseBindMatrices),
                    "has " + std::to_string(count) + " matrices but " + skin_loc + " has " + std::to_string(jc) +
                        " joints (used as " + skin_loc + ".inverseBindMatrices)");
      } else {
        for (std::size_t j = 0; j < jc; ++j) {
          glm::mat4 mat;
          for (int c = 0; c < 4; ++c)
            for (int r = 0; r < 4; ++r) mat[c][r] = ibm[j * 16 + static_cast<std::size_t>(c * 4 + r)];
          if (std::fabs(mat[0][3]) > 1e-5f || std::fabs(mat[1][3]) > 1e-5f || std::fabs(mat[2][3]) > 1e-5f ||
              std::fabs(mat[3][3] - 1.0f) > 1e-5f)
            local.error(path, at("accessors", skin.inverseBindMatrices),
                        "matrix " + std::to_string(j) + " is not affine (last row must be 0 0 0 1; used as " + skin_loc +
                            ".inverseBindMatrices)");
          sk.inverse_bind[j] = mat;
        }
      }
    }
  }

  // --- Animations -> clips.
  std::set<std::string> clip_names;
  for (std::size_t ai = 0; ai < model.animations.size(); ++ai) {
    const tinygltf::Animation& anim = model.animations[ai];
    const std::string aloc = at("animations", ai);
    Clip clip;
    clip.name = anim.name.empty() ? "animation" + std::to_string(ai) : anim.name;
    if (!clip_names.insert(clip.name).second) {
      const std::string renamed = clip.name + "#" + std::to_string(ai);
      local.warning(path, aloc, "clip name '" + clip.name + "' is used twice; this one is named '" + renamed + "'");
      clip.name = renamed;
      clip_names.insert(renamed);
    }
    clip.start_time = 0.0f;
    clip.loop = true;  // glTF has no loop flag (docs/gltf-import.md)
    clip.source = path + "#" + aloc;

    // Samplers: interpolation and input times (strictly increasing, >= 0).
    struct SamplerInfo {
      bool ok = false;
      Interpolation interp = Interpolation::kLinear;
      bool cubic = false;
      std::vector<float> times;
    };
    std::vector<SamplerInfo> samplers(anim.samplers.size());
    float duration = 0.0f;
    for (std::size_t si = 0; si < anim.samplers.size(); ++si) {
      const tinygltf::AnimationSampler& s = anim.samplers[si];
      const std::string sloc = aloc + ".samplers[" + std::to_string(si) + "]";
      SamplerInfo& info = samplers[si];
      if (s.interpolation.empty() || s.interpolation == "LINEAR") {
        info.interp = Interpolation::kLinear;
      } else if (s.interpolation == "STEP") {
        info.interp = Interpolation::kStep;
      } else if (s.interpolation == "CUBICSPLINE") {
        info.interp = Interpolation::kHermite;
        info.cubic = true;
      } else {
        local.error(path, sloc, "interpolation '" + s.interpolation + "' is not LINEAR, STEP or CUBICSPLINE");
        continue;
      }
      if (!im.read_accessor(s.input, sloc + ".input", TINYGLTF_TYPE_SCALAR, false, info.times)) continue;
      bool times_ok = true;
      for (std::size_t k = 0; k < info.times.size() && times_ok; ++k) {
        if (info.times[k] < 0.0f) {
          local.error(path, at("accessors", s.input),
                      "key time " + std::to_string(k) + " is negative (" + std::to_string(info.times[k]) + "; used as " +
                          sloc + ".input)");
          times_ok = false;
        } else if (k > 0 && !(info.times[k] > info.times[k - 1])) {
          local.error(path, at("accessors", s.input),
                      "key times are not strictly increasing at element " + std::to_string(k) + " (" +
                          std::to_string(info.times[k - 1]) + " then " + std::to_string(info.times[k]) + "; used as " +
                          sloc + ".input)");
          times_ok = false;
        }
      }
      if (!times_ok) continue;
      if (info.cubic && info.times.size() < 2) {
        local.error(path, sloc, "a CUBICSPLINE sampler needs at least 2 keys");
        continue;
      }
      info.ok = true;
      duration = std::max(duration, info.times.back());
    }
    clip.duration = duration;

    std::map<std::pair<int, int>, std::size_t> targeted;  // (node, path) -> channel
    std::unordered_map<int, std::size_t> track_of_joint;
    for (std::size_t ci = 0; ci < anim.channels.size(); ++ci) {
      const tinygltf::AnimationChannel& ch = anim.channels[ci];
      const std::string cloc = aloc + ".channels[" + std::to_string(ci) + "]";
      if (ch.sampler < 0 || static_cast<std::size_t>(ch.sampler) >= anim.samplers.size()) {
        local.error(path, cloc,
                    "sampler index " + std::to_string(ch.sampler) + " is out of range (" +
                        std::to_string(anim.samplers.size()) + " samplers)");
        continue;
      }
      if (ch.target_node < 0) {
        local.warning(path, cloc, "channel has no target node (extension target?); ignored");
        asset.unbound.push_back(cloc + ": no target node (ignored)");
        continue;
      }
      if (static_cast<std::size_t>(ch.target_node) >= node_count) {
        local.error(path, cloc,
                    "target node " + std::to_string(ch.target_node) + " is out of range (" + std::to_string(node_count) +
                        " nodes)");
        continue;
      }
      const std::string node_desc =
          at("nodes", ch.target_node) + " '" + model.nodes[static_cast<std::size_t>(ch.target_node)].name + "'";
      Path p;
      int comps = 3;
      if (ch.target_path == "translation") {
        p = Path::kTranslation;
      } else if (ch.target_path == "rotation") {
        p = Path::kRotation;
        comps = 4;
      } else if (ch.target_path == "scale") {
        p = Path::kScale;
      } else if (ch.target_path == "weights") {
        local.warning(path, cloc, "morph target weights of " + node_desc + " are not imported; ignored");
        asset.unbound.push_back(cloc + ": " + node_desc + ".weights (morph weights, ignored)");
        continue;
      } else {
        local.warning(path, cloc, "target path '" + ch.target_path + "' is not supported; ignored");
        asset.unbound.push_back(cloc + ": " + node_desc + "." + ch.target_path + " (unsupported path, ignored)");
        continue;
      }
      auto [tit, first] = targeted.emplace(std::make_pair(ch.target_node, static_cast<int>(p)), ci);
      if (!first) {
        local.error(path, cloc,
                    node_desc + "." + ch.target_path + " is already animated by " + aloc + ".channels[" +
                        std::to_string(tit->second) + "]");
        continue;
      }
      const SamplerInfo& info = samplers[static_cast<std::size_t>(ch.sampler)];
      if (!info.ok) continue;  // already reported
      const tinygltf::AnimationSampler& s = anim.samplers[static_cast<std::size_t>(ch.sampler)];
      const std::string sloc = aloc + ".samplers[" + std::to_string(ch.sampler) + "]";
      std::vector<float> values;
      if (!im.read_accessor(s.output, sloc + ".output", comps == 4 ? TINYGLTF_TYPE_VEC4 : TINYGLTF_TYPE_VEC3,
                            p == Path::kRotation, values))
        continue;
      const std::size_t n = info.times.size();
      const std::size_t want = info.cubic ? 3 * n : n;
      const std::size_t got = values.size() / static_cast<std::size_t>(comps);
      if (got != want) {
        local.error(path, at("accessors", s.output),
                    "has " + std::to_string(got) + " elements but the input " + at("accessors", s.input) + " has " +
                        std::to_string(n) + " key times" + (info.cubic ? " (CUBICSPLINE needs 3 per key)" : "") +
                        " (used as " + sloc + ".output)");
        continue;
      }
      auto value_at = [&](std::size_t e) {
        glm::vec4 v(0.0f);
        for (int c = 0; c < comps; ++c) v[c] = values[e * static_cast<std::size_t>(comps) + static_cast<std::size_t>(c)];
        return v;
      };
      Channel channel;
      channel.interpolation = info.interp;
      channel.keys.resize(n);
      bool values_ok = true;
      for (std::size_t k = 0; k < n; ++k) {
        Key& key = channel.keys[k];
        key.time = info.times[k];
        if (info.cubic) {
          // glTF CUBICSPLINE output: (in-tangent, value, out-tangent) per key; tangents per second.
          key.in_tangent = value_at(3 * k);
          key.value = value_at(3 * k + 1);
          key.out_tangent = value_at(3 * k + 2);
        } else {
          key.value = value_at(k);
          if (p == Path::kRotation) {
            if (is_zero_quaternion(key.value)) {
              local.error(path, at("accessors", s.output),
                          "element " + std::to_string(k) + " is a zero quaternion (used as " + sloc + ".output)");
              values_ok = false;
              break;
            }
            key.value /= glm::length(key.value);
            // LINEAR rotation is slerp along the shorter arc: make neighbours hemisphere-continuous
            // so any slerp implementation takes that arc (q and -q are the same rotation).
            if (k > 0 && info.interp == Interpolation::kLinear && glm::dot(key.value, channel.keys[k - 1].value) < 0.0f)
              key.value = -key.value;
          }
        }
      }
      if (!values_ok) continue;

      auto jit = joint_of_node.find(ch.target_node);
      if (jit == joint_of_node.end()) {
        local.warning(path, cloc, node_desc + " is not a joint of " + skin_loc + "; channel not bound");
        asset.unbound.push_back(cloc + ": " + node_desc + "." + ch.target_path + " (not a joint of " + skin_loc + ")");
        continue;
      }
      auto [trit, new_track] = track_of_joint.emplace(jit->second, clip.tracks.size());
      if (new_track) {
        clip.tracks.emplace_back();
        clip.tracks.back().joint_name = sk.joint_names[static_cast<std::size_t>(jit->second)];
      }
      JointTrack& track = clip.tracks[trit->second];
      (p == Path::kTranslation ? track.translation : p == Path::kRotation ? track.rotation : track.scale) =
          std::move(channel);
    }
    // Tracks in joint order, so clips are deterministic whatever the channel order.
    std::vector<std::pair<int, std::size_t>> order(track_of_joint.begin(), track_of_joint.end());
    std::sort(order.begin(), order.end());
    std::vector<JointTrack> sorted;
    sorted.reserve(order.size());
    for (const auto& [j, t] : order) sorted.push_back(std::move(clip.tracks[t]));
    clip.tracks = std::move(sorted);
    asset.clips.push_back(std::move(clip));
  }

  if (local.ok()) {
    validate_skeleton(sk, path, local);
    for (std::size_t ai = 0; ai < asset.clips.size(); ++ai) validate_clip(asset.clips[ai], path, at("animations", ai), local);
  }
  diag.append(local);
  if (!local.ok()) return false;
  out = std::move(asset);
  return true;
}

}  // namespace posecast
