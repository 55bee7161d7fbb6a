// Strict JSON reading shared by the posecast file formats (controller JSON, rig manifests):
// every value is type-checked, unknown and duplicate keys are errors, and every message names
// the file and the JSON pointer (RFC 6901) of the value at fault.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/diagnostics.h"

namespace posecast::json {

using Json = nlohmann::ordered_json;

std::string child_pointer(const std::string& pointer, const std::string& key);  // escapes ~ and /
std::string child_pointer(const std::string& pointer, std::size_t index);

// Parses `text`; syntax errors and duplicate object keys are reported (with their pointer).
bool parse(const std::string& text, const std::string& file, Json& out, Diagnostics& diag);
// Reads a whole file; a missing or unreadable file is an error naming it.
bool read_file(const std::string& path, std::string& text, Diagnostics& diag);

// Shortest text that reads back as exactly `value` (keeps written files readable: 0.1, not
// 0.100000001490116).
Json float_value(float value);

// Whether `v` is an integer in [lo, hi] (0 <= hi), stored in `out`: get<int>() alone would wrap a
// larger one into range. A template because the clip format reads with nlohmann::json.
template <typename J>
bool integer_in(const J& v, std::int64_t lo, std::int64_t hi, std::int64_t& out) {
  if (v.is_number_unsigned()) {
    const std::uint64_t u = v.template get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(hi)) return false;
    out = static_cast<std::int64_t>(u);
  } else if (v.is_number_integer()) {
    out = v.template get<std::int64_t>();
  } else {
    return false;
  }
  return out >= lo && out <= hi;
}

// Reads one JSON object. Accessors mark keys as known; finish() reports the rest as unknown.
// Every accessor leaves `out` unchanged when the key is absent or the value is wrong.
class ObjectReader {
 public:
  ObjectReader(const Json& value, std::string pointer, const std::string& file, Diagnostics& diag);

  bool valid() const { return object_ != nullptr; }  // false: not an object (already reported)
  const std::string& pointer() const { return pointer_; }
  std::string pointer(const std::string& key) const { return child_pointer(pointer_, key); }
  bool has(const char* key) const;
  // The value of `key` (marks it known), or nullptr if absent; reports it when required.
  const Json* get(const char* key, bool required = false);

  bool read_string(const char* key, std::string& out, bool required = false);
  bool read_float(const char* key, float& out, bool required = false);  // finite fp32 only
  bool read_int(const char* key, std::int32_t& out, bool required = false);
  bool read_bool(const char* key, bool& out, bool required = false);
  // `key` must be an array; returns nullptr (reported) if it is something else.
  const Json* get_array(const char* key, bool required = false);
  // `key` must be one of the names in `names`.
  template <typename E>
  bool read_enum(const char* key, E& out, const std::vector<std::pair<const char*, E>>& names,
                 bool required = false) {
    const Json* v = get(key, required);
    if (!v) return !required;
    if (v->is_string()) {
      for (const auto& [name, value] : names) {
        if (v->get_ref<const std::string&>() == name) {
          out = value;
          return true;
        }
      }
    }
    std::string list;
    for (const auto& n : names) list += std::string(list.empty() ? "" : ", ") + "\"" + n.first + "\"";
    error(pointer(key), "expected one of " + list + ", got " + v->dump());
    return false;
  }

  // Reports every key that no accessor asked for.
  void finish();

  void error(const std::string& at, const std::string& message) const { diag_.error(file_, at, message); }

 private:
  const Json* object_ = nullptr;
  std::string pointer_;
  const std::string& file_;
  Diagnostics& diag_;
  std::vector<std::string> known_;
};

// Type checks of single values (for array elements); report and return false on mismatch.
bool as_float(const Json& v, const std::string& pointer, const std::string& file, Diagnostics& diag, float& out);
bool as_string(const Json& v, const std::string& pointer, const std::string& file, Diagnostics& diag, std::string& out);

}  // namespace posecast::json
