// Keeps docs/controller-format.md, docs/controller.schema.json and the reader from drifting:
// every example controller satisfies the schema (checked by a small draft 2020-12 subset
// validator that refuses keywords it does not implement) and the strict reader; every schema
// field is documented and used by some example that the reader accepts.
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/import/controller_json.h"
#include "test_paths.h"

namespace posecast {
namespace {

using Json = nlohmann::json;

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class SchemaChecker {
 public:
  explicit SchemaChecker(Json schema) : root_(std::move(schema)) {}

  // Problems with `v` against `s`, as "pointer: reason" lines; empty = valid.
  std::vector<std::string> check(const Json& v) {
    errors_.clear();
    validate(v, root_, "");
    return errors_;
  }

 private:
  bool validate(const Json& v, const Json& s, const std::string& at) {
    const std::size_t before = errors_.size();
    static const std::set<std::string> kAnnotations = {"$schema", "$id", "title", "description", "default", "$defs"};
    for (auto it = s.begin(); it != s.end(); ++it) {
      const std::string& k = it.key();
      const Json& x = it.value();
      if (kAnnotations.count(k)) continue;
      if (k == "$ref") {
        const std::string ref = x.get<std::string>();
        EXPECT_EQ(ref.rfind("#/$defs/", 0), 0u) << ref;
        validate(v, root_["$defs"][ref.substr(8)], at);
      } else if (k == "type") {
        const std::vector<std::string> types = x.is_array() ? x.get<std::vector<std::string>>() : std::vector<std::string>{x.get<std::string>()};
        bool ok = false;
        for (const auto& t : types) {
          ok = ok || (t == "object" && v.is_object()) || (t == "array" && v.is_array()) || (t == "string" && v.is_string()) ||
               (t == "number" && v.is_number()) || (t == "integer" && v.is_number_integer()) || (t == "boolean" && v.is_boolean());
        }
        if (!ok) fail(at, "type is not " + x.dump());
      } else if (k == "properties") {
        if (!v.is_object()) continue;
        for (auto p = x.begin(); p != x.end(); ++p) {
          if (v.contains(p.key())) validate(v[p.key()], p.value(), at + "/" + p.key());
        }
      } else if (k == "additionalProperties") {
        EXPECT_EQ(x, Json(false)) << "only additionalProperties: false is implemented";
        if (!v.is_object()) continue;
        for (auto p = v.begin(); p != v.end(); ++p) {
          if (!s.contains("properties") || !s["properties"].contains(p.key())) fail(at + "/" + p.key(), "unknown property");
        }
      } else if (k == "required") {
        if (!v.is_object()) continue;
        for (const auto& r : x) {
          if (!v.contains(r.get<std::string>())) fail(at, "missing " + r.dump());
        }
      } else if (k == "enum") {
        if (std::find(x.begin(), x.end(), v) == x.end()) fail(at, v.dump() + " not in enum");
      } else if (k == "const") {
        if (v != x) fail(at, v.dump() + " != const " + x.dump());
      } else if (k == "items") {
        if (!v.is_array()) continue;
        for (std::size_t i = 0; i < v.size(); ++i) validate(v[i], x, at + "/" + std::to_string(i));
      } else if (k == "minItems") {
        if (v.is_array() && v.size() < x.get<std::size_t>()) fail(at, "too few items");
      } else if (k == "maxItems") {
        if (v.is_array() && v.size() > x.get<std::size_t>()) fail(at, "too many items");
      } else if (k == "minLength") {
        if (v.is_string() && v.get<std::string>().size() < x.get<std::size_t>()) fail(at, "string too short");
      } else if (k == "minimum") {
        if (v.is_number() && v.get<double>() < x.get<double>()) fail(at, "below minimum");
      } else if (k == "oneOf" || k == "anyOf" || k == "allOf") {
        std::size_t passing = 0;
        for (const auto& sub : x) passing += quietly(v, sub, at) ? 1 : 0;
        if (k == "oneOf" && passing != 1) fail(at, "matches " + std::to_string(passing) + " of oneOf");
        if (k == "anyOf" && passing == 0) fail(at, "matches none of anyOf");
        if (k == "allOf" && passing != x.size()) fail(at, "fails allOf");
      } else if (k == "not") {
        if (quietly(v, x, at)) fail(at, "matches a \"not\" schema");
      } else {
        ADD_FAILURE() << "schema keyword \"" << k << "\" is not implemented by this checker";
      }
    }
    return errors_.size() == before;
  }

  bool quietly(const Json& v, const Json& s, const std::string& at) {
    auto saved = errors_;
    const bool ok = validate(v, s, at);
    errors_ = std::move(saved);
    return ok;
  }

  void fail(const std::string& at, const std::string& why) { errors_.push_back(at + ": " + why); }

  Json root_;
  std::vector<std::string> errors_;
};

Json schema() { return Json::parse(read(test::source_path("docs/controller.schema.json"))); }

std::vector<std::string> example_files() {
  std::vector<std::string> files;
  for (const char* dir : {"assets", "docs", "tests/data"}) {
    const auto root = std::filesystem::path(test::source_path(dir));
    if (!std::filesystem::exists(root)) continue;
    for (const auto& e : std::filesystem::recursive_directory_iterator(root)) {
      if (e.is_regular_file() && e.path().filename().string().ends_with(".controller.json")) files.push_back(e.path().string());
    }
  }
  return files;
}

void collect_keys(const Json& v, std::set<std::string>& keys) {
  if (v.is_object()) {
    for (auto it = v.begin(); it != v.end(); ++it) {
      keys.insert(it.key());
      collect_keys(it.value(), keys);
    }
  } else if (v.is_array()) {
    for (const auto& e : v) collect_keys(e, keys);
  }
}

void collect_schema_properties(const Json& s, std::set<std::string>& names) {
  if (s.is_object()) {
    if (s.contains("properties")) {
      for (auto it = s["properties"].begin(); it != s["properties"].end(); ++it) names.insert(it.key());
    }
    for (const auto& [k, v] : s.items()) collect_schema_properties(v, names);
  } else if (s.is_array()) {
    for (const auto& e : s) collect_schema_properties(e, names);
  }
}

TEST(ControllerSchema, EveryExampleSatisfiesTheSchemaAndTheReader) {
  SchemaChecker checker(schema());
  const auto files = example_files();
  ASSERT_GE(files.size(), 3u);
  for (const auto& f : files) {
    const std::string text = read(f);
    for (const auto& e : checker.check(Json::parse(text))) ADD_FAILURE() << f << ": " << e;
    Controller c;
    Diagnostics diag;
    EXPECT_TRUE(parse_controller_json(text, f, c, diag)) << diag.to_string();
    // What the writer produces satisfies the schema too.
    for (const auto& e : checker.check(Json::parse(controller_to_json(c)))) ADD_FAILURE() << f << " (rewritten): " << e;
  }
}

TEST(ControllerSchema, CheckerAndReaderRejectTheSameBadFiles) {
  SchemaChecker checker(schema());
  const std::string base = R"({"layers":[{"name":"L","stateMachine":{"states":[{"name":"A",%s}]}}]})";
  for (const char* bad : {R"("sped":1)", R"("transitions":[{"hasExitTime":true}])",
                          R"("transitions":[{"destinationState":"A","isExit":true}])", R"("clip":"a","blendTree":{"type":"direct","children":[]})",
                          R"("blendTree":{"children":[]})", R"("transitions":[{"isExit":true,"interruptionSource":"next"}])",
                          R"("blendTree":{"type":"simple1D","children":[{"position":[1]}]})"}) {
    std::string text = base;
    text.replace(text.find("%s"), 2, bad);
    EXPECT_FALSE(checker.check(Json::parse(text)).empty()) << "schema accepted " << text;
    Controller c;
    Diagnostics diag;
    EXPECT_FALSE(parse_controller_json(text, "x.json", c, diag)) << "reader accepted " << text;
  }
  EXPECT_FALSE(checker.check(Json::parse(R"({"layers":[{"name":"S","syncedLayerIndex":0,"stateMachine":{}}]})")).empty());
}

TEST(ControllerSchema, EverySchemaFieldIsDocumentedAndUsedByAnAcceptedExample) {
  std::set<std::string> fields;
  collect_schema_properties(schema(), fields);
  const std::string doc = read(test::source_path("docs/controller-format.md"));
  std::set<std::string> used;
  for (const auto& f : example_files()) collect_keys(Json::parse(read(f)), used);
  for (const auto& name : fields) {
    EXPECT_NE(doc.find("`" + name + "`"), std::string::npos) << "field " << name << " is not documented";
    EXPECT_TRUE(used.count(name)) << "no example uses field " << name;
  }
  // And the other way: every key an accepted example uses is in the schema.
  for (const auto& name : used) EXPECT_TRUE(fields.count(name)) << "example key " << name << " is not in the schema";
}

TEST(ControllerSchema, FormatPageShowsTheCompleteExampleVerbatim) {
  const std::string doc = read(test::source_path("docs/controller-format.md"));
  const std::string example = read(test::source_path("docs/examples/complete.controller.json"));
  EXPECT_NE(doc.find("```json\n" + example + "```"), std::string::npos);
}

}  // namespace
}  // namespace posecast
