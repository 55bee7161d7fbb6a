#include "core/import/json_reader.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

namespace posecast::json {

std::string child_pointer(const std::string& pointer, const std::string& key) {
  std::string out = pointer + "/";
  for (char c : key) {
    if (c == '~') out += "~0";
    else if (c == '/') out += "~1";
    else out += c;
  }
  return out;
}

std::string child_pointer(const std::string& pointer, std::size_t index) {
  return pointer + "/" + std::to_string(index);
}

namespace {

// Tracks the JSON pointer of the value being parsed, to name duplicate keys precisely.
struct Frame {
  bool is_array = false;
  std::size_t index = 0;    // arrays: index of the element being parsed
  std::string key;          // objects: the current key
  bool has_key = false;     // objects: false before the first key and after its value ended
  std::set<std::string> keys;
};

std::string frames_pointer(const std::vector<Frame>& frames, std::size_t count) {
  std::string p;
  for (std::size_t i = 0; i < count; ++i) {
    if (frames[i].is_array) p = child_pointer(p, frames[i].index);
    else if (frames[i].has_key) p = child_pointer(p, frames[i].key);
  }
  return p;
}

}  // namespace

bool parse(const std::string& text, const std::string& file, Json& out, Diagnostics& diag) {
  std::vector<Frame> frames;
  Diagnostics local;
  auto after_value = [&frames]() {
    if (frames.empty()) return;
    if (frames.back().is_array) ++frames.back().index;
    else frames.back().has_key = false;
  };
  Json::parser_callback_t cb = [&](int, Json::parse_event_t ev, Json& parsed) {
    switch (ev) {
      case Json::parse_event_t::object_start: frames.push_back(Frame{}); break;
      case Json::parse_event_t::array_start: frames.push_back(Frame{true, 0, {}, false, {}}); break;
      case Json::parse_event_t::object_end:
      case Json::parse_event_t::array_end:
        if (!frames.empty()) frames.pop_back();
        after_value();
        break;
      case Json::parse_event_t::key: {
        Frame& f = frames.back();
        f.key = parsed.get<std::string>();
        f.has_key = true;
        if (!f.keys.insert(f.key).second) {
          local.error(file, frames_pointer(frames, frames.size()), "duplicate key \"" + f.key + "\"");
        }
        break;
      }
      case Json::parse_event_t::value: after_value(); break;
    }
    return true;
  };
  Json parsed;
  try {
    parsed = Json::parse(text, cb, /*allow_exceptions=*/true, /*ignore_comments=*/false);
  } catch (const Json::exception& e) {
    // The frames still describe where the parser stopped: name that value.
    diag.error(file, frames_pointer(frames, frames.size()), std::string("invalid JSON: ") + e.what());
    return false;
  }
  if (!local.ok()) {
    diag.append(local);
    return false;
  }
  out = std::move(parsed);
  return true;
}

bool read_file(const std::string& path, std::string& text, Diagnostics& diag) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    diag.error(path, "", "cannot open the file");
    return false;
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) {
    diag.error(path, "", "cannot read the file");
    return false;
  }
  text = ss.str();
  return true;
}

Json float_value(float value) {
  if (!std::isfinite(value)) return Json(static_cast<double>(value));  // dumps as null; never parsed back
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof(buf), value);
  double d = 0.0;
  std::from_chars(buf, res.ptr, d);
  if (static_cast<float>(d) != value) d = static_cast<double>(value);  // double rounding guard
  return Json(d);
}

ObjectReader::ObjectReader(const Json& value, std::string pointer, const std::string& file, Diagnostics& diag)
    : pointer_(std::move(pointer)), file_(file), diag_(diag) {
  if (value.is_object()) {
    object_ = &value;
  } else {
    error(pointer_, "expected an object, got " + std::string(value.type_name()));
  }
}

bool ObjectReader::has(const char* key) const { return object_ && object_->contains(key); }

const Json* ObjectReader::get(const char* key, bool required) {
  if (!object_) return nullptr;
  known_.emplace_back(key);
  auto it = object_->find(key);
  if (it == object_->end()) {
    if (required) error(pointer_, std::string("missing required field \"") + key + "\"");
    return nullptr;
  }
  return &*it;
}

bool as_float(const Json& v, const std::string& pointer, const std::string& file, Diagnostics& diag, float& out) {
  if (!v.is_number()) {
    diag.error(file, pointer, "expected a number, got " + std::string(v.type_name()));
    return false;
  }
  const double d = v.get<double>();
  // Magnitudes below 2^128 - 2^103 round to a finite float; at or above it they round to inf.
  static const double kLimit = std::ldexp(1.0, 128) - std::ldexp(1.0, 103);
  if (!std::isfinite(d) || std::fabs(d) >= kLimit) {
    diag.error(file, pointer, "number " + v.dump() + " is not a finite 32-bit float");
    return false;
  }
  out = static_cast<float>(d);
  return true;
}

bool as_string(const Json& v, const std::string& pointer, const std::string& file, Diagnostics& diag, std::string& out) {
  if (!v.is_string()) {
    diag.error(file, pointer, "expected a string, got " + std::string(v.type_name()));
    return false;
  }
  out = v.get<std::string>();
  return true;
}

bool ObjectReader::read_string(const char* key, std::string& out, bool required) {
  const Json* v = get(key, required);
  if (!v) return !required;
  return as_string(*v, pointer(key), file_, diag_, out);
}

bool ObjectReader::read_float(const char* key, float& out, bool required) {
  const Json* v = get(key, required);
  if (!v) return !required;
  return as_float(*v, pointer(key), file_, diag_, out);
}

bool ObjectReader::read_int(const char* key, std::int32_t& out, bool required) {
  const Json* v = get(key, required);
  if (!v) return !required;
  if (!v->is_number_integer()) {
    error(pointer(key), "expected an integer, got " + v->dump());
    return false;
  }
  std::int64_t i = 0;
  if (!integer_in(*v, std::numeric_limits<std::int32_t>::min(), std::numeric_limits<std::int32_t>::max(), i)) {
    error(pointer(key), "integer " + v->dump() + " does not fit in 32 bits");
    return false;
  }
  out = static_cast<std::int32_t>(i);
  return true;
}

bool ObjectReader::read_bool(const char* key, bool& out, bool required) {
  const Json* v = get(key, required);
  if (!v) return !required;
  if (!v->is_boolean()) {
    error(pointer(key), "expected true or false, got " + v->dump());
    return false;
  }
  out = v->get<bool>();
  return true;
}

const Json* ObjectReader::get_array(const char* key, bool required) {
  const Json* v = get(key, required);
  if (!v) return nullptr;
  if (!v->is_array()) {
    error(pointer(key), "expected an array, got " + std::string(v->type_name()));
    return nullptr;
  }
  return v;
}

void ObjectReader::finish() {
  if (!object_) return;
  for (auto it = object_->begin(); it != object_->end(); ++it) {
    if (std::find(known_.begin(), known_.end(), it.key()) == known_.end()) {
      error(pointer(it.key()), "unknown field \"" + it.key() + "\"");
    }
  }
}

}  // namespace posecast::json
