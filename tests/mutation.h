// Fixed-seed random edits of rig files, for the mutation tests (docs/testing.md): structural
// edits of JSON documents and line edits of Unity YAML. POSECAST_MUTATION_CASES=N and
// POSECAST_MUTATION_SEED=S make a test run N cases from seed S.
#pragma once

#include <array>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

namespace posecast::test::mutation {

namespace fs = std::filesystem;
using nlohmann::json;
using Rng = std::mt19937_64;

inline std::uint64_t env_number(const char* name, std::uint64_t fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::strtoull(v, nullptr, 10) : fallback;
}
inline std::uint64_t case_count(std::uint64_t fallback) { return env_number("POSECAST_MUTATION_CASES", fallback); }
inline std::uint64_t first_seed() { return env_number("POSECAST_MUTATION_SEED", 1); }

inline std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
inline void write_text(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }
inline json read_json(const std::string& path) { return json::parse(read_text(path)); }

// A fresh scratch folder for one test; the process id keeps concurrent runs (a sanitizer build
// beside a release build) out of each other's files.
inline fs::path scratch_folder(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("posecast_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

inline std::size_t pick(Rng& rng, std::size_t n) { return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng); }
inline double uniform(Rng& rng) { return std::uniform_real_distribution<double>(0.0, 1.0)(rng); }

// Values that break importers: wrong types, out-of-range integers, floats beyond fp32.
inline json weird_value(Rng& rng) {
  static const std::vector<json> kWeird = {
      nullptr, true, false, 0, -1, 1, std::int64_t{1} << 31, (std::int64_t{1} << 32) + 5,
      -(std::int64_t{1} << 31), 1e39, -1e39, 1e-45, 0.5, -0.0, "", "x", "NaN", json::array(),
      json::object(), json::array({1, 2}), json{{"a", 1}}, 65535, 4294967295u,
      std::numeric_limits<std::uint64_t>::max()};
  return kWeird[pick(rng, kWeird.size())];
}

inline void collect_pointers(const json& j, const json::json_pointer& at, std::vector<json::json_pointer>& out) {
  if (!at.empty()) out.push_back(at);
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) collect_pointers(it.value(), at / it.key(), out);
  } else if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i) collect_pointers(j[i], at / i, out);
  }
}

// One to three edits anywhere in `doc`: remove a member, duplicate or drop an array element,
// nudge a number, edit a string, or replace a value with a weird one. Returns what it did.
inline std::string mutate_json(json& doc, Rng& rng) {
  std::string what;
  const int edits = std::array{1, 1, 1, 2, 3}[pick(rng, 5)];
  for (int e = 0; e < edits; ++e) {
    std::vector<json::json_pointer> pointers;
    collect_pointers(doc, json::json_pointer(), pointers);
    if (pointers.empty()) break;
    const json::json_pointer p = pointers[pick(rng, pointers.size())];
    json& parent = doc[p.parent_pointer()];
    json& value = doc[p];
    const double r = uniform(rng);
    what += (what.empty() ? "" : "; ") + p.to_string();
    if (r < 0.15 && parent.is_object()) {
      parent.erase(p.back());
      what += " removed";
    } else if (r < 0.25 && parent.is_array()) {
      const json copy = parent[pick(rng, parent.size())];
      parent.insert(parent.begin() + static_cast<std::ptrdiff_t>(pick(rng, parent.size() + 1)), copy);
      what += " array element duplicated";
    } else if (r < 0.32 && parent.is_array()) {
      parent.erase(parent.begin() + static_cast<std::ptrdiff_t>(pick(rng, parent.size())));
      what += " array element removed";
    } else if (value.is_number() && uniform(rng) < 0.5) {
      const double v = value.get<double>();
      const double nudged[] = {v + 1, v - 1, -v, v * 1000, 0};
      value = value.is_number_float() ? json(nudged[pick(rng, 5)])
                                      : json(static_cast<std::int64_t>(nudged[pick(rng, 5)]));
      what += " = " + value.dump();
    } else if (value.is_string() && uniform(rng) < 0.5) {
      const std::string s = value.get<std::string>();
      const std::string edited[] = {s + "x", "", s.empty() ? s : s.substr(0, s.size() - 1), "../" + s};
      value = edited[pick(rng, 4)];
      what += " = " + value.dump();
    } else {
      value = weird_value(rng);
      what += " = " + value.dump();
    }
  }
  return what;
}

// Where the numbers of a line are (-?digits, optionally .digits): (position, length) pairs.
// (Hand-written: std::regex trips GCC 12's -Wmaybe-uninitialized under the sanitizers.)
inline std::vector<std::pair<std::size_t, std::size_t>> number_spans(const std::string& line) {
  std::vector<std::pair<std::size_t, std::size_t>> spans;
  const auto digit = [&](std::size_t i) { return i < line.size() && line[i] >= '0' && line[i] <= '9'; };
  for (std::size_t i = 0; i < line.size();) {
    const std::size_t start = i;
    if (line[i] == '-' && digit(i + 1)) ++i;
    if (!digit(i)) {
      i = start + 1;
      continue;
    }
    while (digit(i)) ++i;
    if (i < line.size() && line[i] == '.' && digit(i + 1)) {
      ++i;
      while (digit(i)) ++i;
    }
    spans.emplace_back(start, i - start);
  }
  return spans;
}

// One to three line edits of a Unity YAML file: drop or repeat a line, replace a value or a
// number with a token that YAML or Unity's schema does not expect, or truncate a line.
inline std::string mutate_yaml(std::string& text, Rng& rng) {
  static const std::vector<std::string> kTokens = {
      "", "-1", "0", "4294967296", "1e39", "-1e39", "nan", "inf", "{}", "[]", "{fileID: 0}",
      "{fileID: 99, guid: 1}", "~", "'", "\"", "- ", ":", "&1", "*1", "!u!", "--- !u!91 &9100000",
      "9999999999999999999999", "  ", "\t"};
  std::vector<std::string> lines;
  std::stringstream ss(text);
  for (std::string l; std::getline(ss, l);) lines.push_back(l);
  if (lines.empty()) lines.emplace_back();
  std::string what;
  const int edits = std::array{1, 1, 2, 3}[pick(rng, 4)];
  for (int e = 0; e < edits; ++e) {
    const std::size_t i = pick(rng, lines.size());
    const double r = uniform(rng);
    what += (what.empty() ? "line " : "; line ") + std::to_string(i + 1);
    std::string& line = lines[i];
    if (r < 0.2 && lines.size() > 1) {
      lines.erase(lines.begin() + static_cast<std::ptrdiff_t>(i));
      what += " removed";
    } else if (r < 0.3) {
      const std::string copy = lines[pick(rng, lines.size())];
      lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(i), copy);
      what += " inserted a copy";
    } else if (r < 0.75 && line.find(':') != std::string::npos) {
      const std::string key = line.substr(0, line.find(':'));
      line = key + ": " + kTokens[pick(rng, kTokens.size())];
      what += " value replaced";
    } else {
      const auto numbers = number_spans(line);
      if (!numbers.empty()) {
        const auto [at, length] = numbers[pick(rng, numbers.size())];
        line = line.substr(0, at) + kTokens[pick(rng, kTokens.size())] + line.substr(at + length);
        what += " number replaced";
      } else {
        line = line.substr(0, pick(rng, line.size() + 1));
        what += " truncated";
      }
    }
  }
  text.clear();
  for (const auto& l : lines) text += l + "\n";
  return what;
}

// One case of a set of JSON files: writes `originals` into `dir`, one of them (picked by `rng`)
// edited by mutate_json; returns "seed S, file: edits".
inline std::string write_json_mutant(const fs::path& dir, const std::vector<std::pair<std::string, json>>& originals,
                                     std::uint64_t seed, Rng& rng) {
  const std::size_t target = pick(rng, originals.size());
  std::string mutant;
  for (std::size_t i = 0; i < originals.size(); ++i) {
    json doc = originals[i].second;
    if (i == target) mutant = "seed " + std::to_string(seed) + ", " + originals[i].first + ": " + mutate_json(doc, rng);
    write_text(dir / originals[i].first, doc.dump(1));
  }
  return mutant;
}

}  // namespace posecast::test::mutation
