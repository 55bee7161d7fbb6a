#include "core/import/unity/unity_fields.h"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>

namespace posecast::unity {

bool parse_number(const std::string& s, double& out) {
  if (s.empty()) return false;
  if (s == "Infinity" || s == "+Infinity" || s == ".inf" || s == "+.inf") {
    out = std::numeric_limits<double>::infinity();
    return true;
  }
  if (s == "-Infinity" || s == "-.inf") {
    out = -std::numeric_limits<double>::infinity();
    return true;
  }
  if (s == "NaN" || s == ".nan") {
    out = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  const char* first = s.data();
  if (*first == '+') ++first;
  auto [p, ec] = std::from_chars(first, s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

void FieldReader::error(const std::string& field, const std::string& message) {
  diag.error(file, where(field), message);
  ok = false;
}

void FieldReader::warning(const std::string& field, const std::string& message) {
  diag.warning(file, where(field), message);
}

double FieldReader::number(const YAML::Node& map, const std::string& key, double def, const std::string& field) {
  if (!map.IsMap()) return def;
  YAML::Node n = map[key];
  if (!n || n.IsNull()) return def;
  double v = 0.0;
  if (!n.IsScalar() || !parse_number(n.Scalar(), v)) {
    error(field, "expected a number");
    return def;
  }
  return v;
}

std::int64_t FieldReader::integer(const YAML::Node& map, const std::string& key, std::int64_t def,
                                  const std::string& field) {
  if (!map.IsMap()) return def;
  YAML::Node n = map[key];
  if (!n || n.IsNull()) return def;
  if (!n.IsScalar()) {
    error(field, "expected an integer");
    return def;
  }
  const std::string& s = n.Scalar();
  std::int64_t v = 0;
  const char* first = s.data();
  if (!s.empty() && *first == '+') ++first;
  auto [p, ec] = std::from_chars(first, s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) {
    error(field, "expected an integer, found '" + s + "'");
    return def;
  }
  return v;
}

std::string FieldReader::string(const YAML::Node& map, const std::string& key, const std::string& field) {
  if (!map.IsMap()) return "";
  YAML::Node n = map[key];
  if (!n || n.IsNull()) return "";
  if (!n.IsScalar()) {
    error(field, "expected a string");
    return "";
  }
  return n.Scalar();
}

Ref FieldReader::ref_value(const YAML::Node& n, const std::string& field) {
  Ref r;
  if (!n || n.IsNull()) return r;
  if (!n.IsMap() || !n["fileID"]) {
    error(field, "expected a reference {fileID: N[, guid: G, type: T]}");
    return r;
  }
  r.file_id = integer(n, "fileID", 0, field + ".fileID");
  r.guid = string(n, "guid", field + ".guid");
  r.type = i32(n, "type", 0, field + ".type");
  return r;
}

Ref FieldReader::ref(const YAML::Node& map, const std::string& key, const std::string& field) {
  if (!map.IsMap()) return {};
  return ref_value(map[key], field);
}

std::vector<YAML::Node> FieldReader::list(const YAML::Node& map, const std::string& key, const std::string& field) {
  std::vector<YAML::Node> out;
  if (!map.IsMap()) return out;
  YAML::Node n = map[key];
  if (!n || n.IsNull()) return out;
  if (n.IsMap() && n.size() == 0) return out;
  if (!n.IsSequence()) {
    error(field, "expected a list");
    return out;
  }
  // Every list posecast reads holds maps (objects or references); anything else is malformed
  // (and yaml-cpp would throw on a subscript).
  std::size_t i = 0;
  for (const auto& e : n) {
    if (e.IsMap()) out.push_back(e);
    else error(field + "[" + std::to_string(i) + "]", "expected a map");
    ++i;
  }
  return out;
}

}  // namespace posecast::unity
