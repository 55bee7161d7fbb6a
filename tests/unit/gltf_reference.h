// An independent glTF 2.0 animation evaluator for tests: reads the raw accessor arrays through
// tinygltf and evaluates samplers exactly as the glTF 2.0 specification writes them (Appendix C,
// "Interpolation"), in double precision, then composes node matrices from the scene root.
// It shares no code with posecast's importer, baker or sampler.
#pragma once

#include <cmath>
#include <cstring>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <tiny_gltf.h>

namespace posecast::test {

class GltfReference {
 public:
  explicit GltfReference(const std::string& path) {
    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(
        [](tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
          return true;
        },
        nullptr);
    std::string err, warn;
    const bool binary = path.size() > 4 && path.substr(path.size() - 4) == ".glb";
    const bool ok = binary ? loader.LoadBinaryFromFile(&model_, &err, &warn, path)
                           : loader.LoadASCIIFromFile(&model_, &err, &warn, path);
    if (!ok) throw std::runtime_error("cannot load " + path + ": " + err);
    parent_.assign(model_.nodes.size(), -1);
    for (std::size_t n = 0; n < model_.nodes.size(); ++n)
      for (int c : model_.nodes[n].children) parent_[static_cast<std::size_t>(c)] = static_cast<int>(n);
  }

  const tinygltf::Model& model() const { return model_; }

  // Raw accessor elements as doubles (normalized integers per the spec's table).
  std::vector<double> accessor(int index) const {
    const auto& a = model_.accessors.at(static_cast<std::size_t>(index));
    const auto& bv = model_.bufferViews.at(static_cast<std::size_t>(a.bufferView));
    const auto& buf = model_.buffers.at(static_cast<std::size_t>(bv.buffer));
    const int comps = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(a.type));
    const int csize = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(a.componentType));
    const std::size_t stride = bv.byteStride ? bv.byteStride : static_cast<std::size_t>(comps * csize);
    std::vector<double> out;
    for (std::size_t e = 0; e < a.count; ++e) {
      for (int c = 0; c < comps; ++c) {
        const unsigned char* p = buf.data.data() + bv.byteOffset + a.byteOffset + e * stride +
                                 static_cast<std::size_t>(c * csize);
        double v = 0.0;
        switch (a.componentType) {
          case TINYGLTF_COMPONENT_TYPE_FLOAT: { float f; std::memcpy(&f, p, 4); v = f; break; }
          case TINYGLTF_COMPONENT_TYPE_BYTE: { std::int8_t i; std::memcpy(&i, p, 1); v = std::max(i / 127.0, -1.0); break; }
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: v = *p / 255.0; break;
          case TINYGLTF_COMPONENT_TYPE_SHORT: { std::int16_t i; std::memcpy(&i, p, 2); v = std::max(i / 32767.0, -1.0); break; }
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { std::uint16_t i; std::memcpy(&i, p, 2); v = i / 65535.0; break; }
          default: throw std::runtime_error("unexpected component type");
        }
        out.push_back(v);
      }
    }
    return out;
  }

  // Spec slerp (glTF 2.0 Appendix C): a = acos(|dot|), s = sign(dot).
  static glm::dvec4 slerp(const glm::dvec4& q0, const glm::dvec4& q1, double t) {
    const double d = glm::dot(q0, q1);
    const double s = d < 0.0 ? -1.0 : 1.0;
    const double ad = std::min(std::fabs(d), 1.0);
    const double a = std::acos(ad);
    if (a < 1e-12) return q0 + (s * q1 - q0) * t;  // identical keys
    return (std::sin(a * (1.0 - t)) / std::sin(a)) * q0 + (s * std::sin(a * t) / std::sin(a)) * q1;
  }

  // Value of sampler `sampler` of animation `anim` at time t (components: 3 or 4). Rotations are
  // normalized (as the spec says a CUBICSPLINE rotation must be).
  glm::dvec4 sample(int anim, int sampler, int comps, bool rotation, double t) const {
    const auto& s = model_.animations.at(static_cast<std::size_t>(anim)).samplers.at(static_cast<std::size_t>(sampler));
    const std::vector<double> in = accessor(s.input);
    const std::vector<double> out = accessor(s.output);
    const bool cubic = s.interpolation == "CUBICSPLINE";
    const bool step = s.interpolation == "STEP";
    auto val = [&](std::size_t e) {
      glm::dvec4 v(0.0);
      for (int c = 0; c < comps; ++c) v[c] = out[e * static_cast<std::size_t>(comps) + static_cast<std::size_t>(c)];
      return v;
    };
    auto key_value = [&](std::size_t k) { return cubic ? val(3 * k + 1) : val(k); };
    const std::size_t n = in.size();
    glm::dvec4 r;
    if (t <= in[0]) {
      r = key_value(0);
    } else if (t >= in[n - 1]) {
      r = key_value(n - 1);
    } else {
      std::size_t k = 0;
      while (k + 1 < n && in[k + 1] <= t) ++k;
      const double td = in[k + 1] - in[k];
      const double u = (t - in[k]) / td;
      if (step) {
        r = key_value(k);
      } else if (cubic) {
        const glm::dvec4 vk = val(3 * k + 1), bk = val(3 * k + 2), ak1 = val(3 * (k + 1)), vk1 = val(3 * (k + 1) + 1);
        const double u2 = u * u, u3 = u2 * u;
        r = (2 * u3 - 3 * u2 + 1) * vk + td * (u3 - 2 * u2 + u) * bk + (-2 * u3 + 3 * u2) * vk1 + td * (u3 - u2) * ak1;
      } else if (rotation) {
        r = slerp(glm::normalize(val(k)), glm::normalize(val(k + 1)), u);
      } else {
        r = val(k) + (val(k + 1) - val(k)) * u;
      }
    }
    if (rotation) r = glm::normalize(r);
    return r;
  }

  // Local matrices of all nodes for animation `anim` at time t (anim < 0: static scene).
  std::vector<glm::dmat4> local_matrices(int anim, double t) const {
    std::vector<glm::dvec3> T(model_.nodes.size(), glm::dvec3(0.0)), S(model_.nodes.size(), glm::dvec3(1.0));
    std::vector<glm::dvec4> R(model_.nodes.size(), glm::dvec4(0, 0, 0, 1));
    for (std::size_t n = 0; n < model_.nodes.size(); ++n) {
      const auto& nd = model_.nodes[n];
      if (nd.translation.size() == 3) T[n] = {nd.translation[0], nd.translation[1], nd.translation[2]};
      if (nd.rotation.size() == 4) R[n] = {nd.rotation[0], nd.rotation[1], nd.rotation[2], nd.rotation[3]};
      if (nd.scale.size() == 3) S[n] = {nd.scale[0], nd.scale[1], nd.scale[2]};
    }
    if (anim >= 0) {
      const auto& a = model_.animations.at(static_cast<std::size_t>(anim));
      for (const auto& ch : a.channels) {
        const std::size_t n = static_cast<std::size_t>(ch.target_node);
        if (ch.target_path == "translation") T[n] = glm::dvec3(sample(anim, ch.sampler, 3, false, t));
        if (ch.target_path == "rotation") R[n] = sample(anim, ch.sampler, 4, true, t);
        if (ch.target_path == "scale") S[n] = glm::dvec3(sample(anim, ch.sampler, 3, false, t));
      }
    }
    std::vector<glm::dmat4> local(model_.nodes.size());
    for (std::size_t n = 0; n < model_.nodes.size(); ++n) {
      const auto& nd = model_.nodes[n];
      if (nd.matrix.size() == 16) {
        for (int c = 0; c < 4; ++c)
          for (int k = 0; k < 4; ++k) local[n][c][k] = nd.matrix[static_cast<std::size_t>(4 * c + k)];
        continue;
      }
      glm::dquat q;
      const glm::dvec4 r = glm::normalize(R[n]);
      q.x = r.x;
      q.y = r.y;
      q.z = r.z;
      q.w = r.w;
      glm::dmat4 m = glm::mat4_cast(q);
      m[0] *= S[n].x;
      m[1] *= S[n].y;
      m[2] *= S[n].z;
      m[3] = glm::dvec4(T[n], 1.0);
      local[n] = m;
    }
    return local;
  }

  // Global (scene-space) matrix of every node: product of local matrices from the scene root.
  std::vector<glm::dmat4> world_matrices(int anim, double t) const {
    const std::vector<glm::dmat4> local = local_matrices(anim, t);
    std::vector<glm::dmat4> world(local.size());
    for (std::size_t n = 0; n < local.size(); ++n) {
      glm::dmat4 m = local[n];
      for (int p = parent_[n]; p >= 0; p = parent_[static_cast<std::size_t>(p)]) m = local[static_cast<std::size_t>(p)] * m;
      world[n] = m;
    }
    return world;
  }

 private:
  tinygltf::Model model_;
  std::vector<int> parent_;
};

}  // namespace posecast::test
