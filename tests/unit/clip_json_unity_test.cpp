// posecast clip files (docs/clip-format.md): Unity clips round-trip exactly (stepped = infinite
// tangents, weighted keys, events, additive reference); bad files name the JSON pointer.
#include <gtest/gtest.h>

#include <cmath>

#include "core/import/clip_json.h"
#include "core/import/unity/unity_import.h"
#include "test_paths.h"

namespace posecast {
namespace {

void expect_same_channel(const Channel& a, const Channel& b) {
  EXPECT_EQ(a.interpolation, b.interpolation);
  ASSERT_EQ(a.keys.size(), b.keys.size());
  for (std::size_t i = 0; i < a.keys.size(); ++i) {
    const Key& x = a.keys[i];
    const Key& y = b.keys[i];
    EXPECT_EQ(x.time, y.time);
    EXPECT_EQ(x.weighted_mode, y.weighted_mode);
    for (int c = 0; c < 4; ++c) {
      EXPECT_EQ(x.value[c], y.value[c]);
      EXPECT_EQ(x.in_tangent[c], y.in_tangent[c]);  // infinities included
      EXPECT_EQ(x.out_tangent[c], y.out_tangent[c]);
      EXPECT_EQ(x.in_weight[c], y.in_weight[c]);
      EXPECT_EQ(x.out_weight[c], y.out_weight[c]);
    }
  }
}

TEST(ClipJson, UnityClipsRoundTripExactly) {
  UnityImport u;
  Diagnostics d;
  ASSERT_TRUE(import_unity_controller(test::data_path("unity/basic/Assets/Hero.controller"), "", {}, u, d))
      << d.to_string();
  const std::string text = clips_to_json(u.clips);
  EXPECT_NE(text.find("\"inf\""), std::string::npos);
  EXPECT_NE(text.find("\"-inf\""), std::string::npos);
  std::vector<Clip> back;
  ASSERT_TRUE(parse_clips_json(text, "clips.json", back, d)) << d.to_string();
  ASSERT_EQ(back.size(), u.clips.size());
  for (std::size_t i = 0; i < back.size(); ++i) {
    const Clip& a = u.clips[i];
    const Clip& b = back[i];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.start_time, b.start_time);
    EXPECT_EQ(a.duration, b.duration);
    EXPECT_EQ(a.sample_rate, b.sample_rate);
    EXPECT_EQ(a.loop, b.loop);
    EXPECT_EQ(a.cycle_offset, b.cycle_offset);
    EXPECT_EQ(a.additive_reference_clip, b.additive_reference_clip);
    EXPECT_EQ(a.additive_reference_time, b.additive_reference_time);
    EXPECT_EQ(a.source, b.source);
    ASSERT_EQ(a.tracks.size(), b.tracks.size());
    for (std::size_t t = 0; t < a.tracks.size(); ++t) {
      EXPECT_EQ(a.tracks[t].joint_name, b.tracks[t].joint_name);
      expect_same_channel(a.tracks[t].translation, b.tracks[t].translation);
      expect_same_channel(a.tracks[t].rotation, b.tracks[t].rotation);
      expect_same_channel(a.tracks[t].scale, b.tracks[t].scale);
    }
    ASSERT_EQ(a.float_curves.size(), b.float_curves.size());
    for (std::size_t f = 0; f < a.float_curves.size(); ++f) {
      EXPECT_EQ(a.float_curves[f].name, b.float_curves[f].name);
      expect_same_channel(a.float_curves[f].curve, b.float_curves[f].curve);
    }
    ASSERT_EQ(a.events.size(), b.events.size());
    for (std::size_t e = 0; e < a.events.size(); ++e) {
      EXPECT_EQ(a.events[e].time, b.events[e].time);
      EXPECT_EQ(a.events[e].name, b.events[e].name);
      EXPECT_EQ(a.events[e].int_value, b.events[e].int_value);
      EXPECT_EQ(a.events[e].float_value, b.events[e].float_value);
      EXPECT_EQ(a.events[e].string_value, b.events[e].string_value);
    }
  }
  EXPECT_TRUE(validate_clip(back[0], "clips.json", "/clips/0", d)) << d.to_string();
}

void expect_error_at(const std::string& text, const std::string& pointer) {
  std::vector<Clip> out(1);
  out[0].name = "untouched";
  Diagnostics d;
  EXPECT_FALSE(parse_clips_json(text, "bad.json", out, d));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].name, "untouched");
  bool found = false;
  for (const auto& e : d.all()) found = found || (e.file == "bad.json" && e.location == pointer);
  EXPECT_TRUE(found) << "wanted " << pointer << ", got:\n" << d.to_string();
}

TEST(ClipJson, ErrorsNameTheJsonPointer) {
  const std::string head = R"({"format": "posecast-clips", "version": 1, "clips": [)";
  expect_error_at(R"({"format": "other", "version": 1, "clips": []})", "/format");
  expect_error_at(R"({"format": "posecast-clips", "version": 2, "clips": []})", "/version");
  expect_error_at(head + R"({"duration": 1}]})", "/clips/0/name");
  expect_error_at(head + R"({"name": "a", "tracks": [{"joint": "j", "rotation": {"keys": [{"t": 0, "v": [0, 0, 1]}]}}]}]})",
                  "/clips/0/tracks/0/rotation/keys/0/v");
  expect_error_at(head + R"({"name": "a", "tracks": [{"joint": "j", "translation": {"interpolation": "hermite", "keys": [{"t": 0, "v": [0, 0, 1], "out": [0, "up", 0]}]}}]}]})",
                  "/clips/0/tracks/0/translation/keys/0/out/1");
  expect_error_at(head + R"({"name": "a", "tracks": [{"joint": "j", "scale": {"keys": [{"t": 1, "v": [1, 1, 1]}, {"t": 0, "v": [1, 1, 1]}]}}]}]})",
                  "/clips/0/tracks/0/scale/keys/1/t");
  expect_error_at(head + R"({"name": "a", "events": [{"time": 0.5, "name": "e", "int": 1.5}]}]})", "/clips/0/events/0/int");
  expect_error_at(head + R"({"name": "a"}, {"name": "a"}]})", "/clips/1/name");
  expect_error_at(head + R"({"name": "a", "float_curves": [{"name": "f", "curve": {"interpolation": "cubic", "keys": []}}]}]})",
                  "/clips/0/float_curves/0/curve/interpolation");
  // Values of the wrong type or out of range are errors too, not exceptions or wrapped values
  // (found by mutating tests/data's clips: a number as the format or an interpolation threw).
  expect_error_at(R"({"format": 0, "version": 1, "clips": []})", "/format");
  expect_error_at(R"({"format": "posecast-clips", "version": 4294967297, "clips": []})", "/version");
  expect_error_at(head + R"({"name": "a", "tracks": [{"joint": "j", "rotation": {"interpolation": 1, "keys": []}}]}]})",
                  "/clips/0/tracks/0/rotation/interpolation");
  expect_error_at(head + R"({"name": "a", "tracks": [{"joint": "j", "scale": {"keys": [{"t": 0, "v": [1, 1, 1], "weighted": 4294967298}]}}]}]})",
                  "/clips/0/tracks/0/scale/keys/0/weighted");
  expect_error_at(head + R"({"name": "a", "events": [{"time": 0.5, "name": "e", "int": 4294967296}]}]})", "/clips/0/events/0/int");
  expect_error_at(head + R"({"name": "a", "events": [{"time": 0.5, "name": "e", "int": -2147483649}]}]})", "/clips/0/events/0/int");
  expect_error_at(head + R"({"name": "a", "source": 7}]})", "/clips/0/source");  // was silently ignored
  // A zero-length rotation key passed the reader and failed only in bake_rig, whose error named
  // the manifest rather than this file (found by MutationCase.InterruptionRigJson).
  for (const char* interpolation : {"linear", "hermite", "step"}) {
    expect_error_at(head + R"({"name": "a", "tracks": [{"joint": "j", "rotation": {"interpolation": ")" + interpolation +
                        R"(", "keys": [{"t": 0, "v": [0, 0, 0, 1]}, {"t": 1, "v": [0, 0, 0, 0]}]}}]}]})",
                    "/clips/0/tracks/0/rotation/keys/1/v");
  }
  std::vector<Clip> out;
  Diagnostics d;
  EXPECT_FALSE(parse_clips_json("{\"format\": ", "bad.json", out, d));
  EXPECT_NE(d.to_string().find("JSON syntax"), std::string::npos);
}

}  // namespace
}  // namespace posecast
