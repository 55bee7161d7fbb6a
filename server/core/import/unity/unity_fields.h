// Typed reads of fields of a Unity object body, with errors that name file, object and field.
// Internal to the Unity importer.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/base/diagnostics.h"
#include "core/import/unity/unity_yaml.h"

namespace posecast::unity {

// The object being read: every error names `file` and `object` (+ the field).
struct FieldReader {
  Diagnostics& diag;
  std::string file;
  std::string object;  // describe(o)
  bool ok = true;

  FieldReader(Diagnostics& d, std::string f, std::string obj) : diag(d), file(std::move(f)), object(std::move(obj)) {}

  void error(const std::string& field, const std::string& message);
  void warning(const std::string& field, const std::string& message);
  std::string where(const std::string& field) const { return field.empty() ? object : object + " " + field; }

  // Scalars. A missing field gives `def`; a field of the wrong kind is an error.
  double number(const YAML::Node& map, const std::string& key, double def, const std::string& field);
  float f32(const YAML::Node& map, const std::string& key, float def, const std::string& field) {
    return static_cast<float>(number(map, key, def, field));
  }
  std::int64_t integer(const YAML::Node& map, const std::string& key, std::int64_t def, const std::string& field);
  int i32(const YAML::Node& map, const std::string& key, int def, const std::string& field) {
    return static_cast<int>(integer(map, key, def, field));
  }
  bool flag(const YAML::Node& map, const std::string& key, bool def, const std::string& field) {
    return integer(map, key, def ? 1 : 0, field) != 0;
  }
  std::string string(const YAML::Node& map, const std::string& key, const std::string& field);
  Ref ref(const YAML::Node& map, const std::string& key, const std::string& field);
  Ref ref_value(const YAML::Node& node, const std::string& field);
  // A sequence of maps (missing or `[]` = empty); also accepts `{}` (Unity writes empty maps so).
  // Elements that are not maps are errors and left out.
  std::vector<YAML::Node> list(const YAML::Node& map, const std::string& key, const std::string& field);
};

// Parses a YAML scalar as a number: decimal, exponent, Infinity/-Infinity/NaN (Unity spelling).
bool parse_number(const std::string& s, double& out);

}  // namespace posecast::unity
