// The controller JSON format: round trips, and a test for every kind of input the reader rejects
// (each names the file and the exact JSON pointer, and leaves the output untouched).
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "controller_compare.h"
#include "core/import/controller_json.h"
#include "test_paths.h"

namespace posecast {
namespace {

Controller sentinel() {
  Controller c;
  c.name = "sentinel";
  c.parameters.push_back({"untouched", ParameterType::kBool, 0.0f, 0, true});
  return c;
}

// Parses `text` as file "bad.controller.json"; expects failure with an error at `pointer`
// whose message contains `words`, and the output left as it was.
void expect_error(const std::string& text, const std::string& pointer, const std::string& words) {
  Controller out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(parse_controller_json(text, "bad.controller.json", out, diag)) << text;
  bool found = false;
  for (const auto& d : diag.all()) {
    if (d.severity == Diagnostic::Severity::kError && d.file == "bad.controller.json" && d.location == pointer &&
        d.message.find(words) != std::string::npos) {
      found = true;
      EXPECT_NE(d.to_string().find("bad.controller.json: " + pointer), std::string::npos);
    }
  }
  EXPECT_TRUE(found) << "wanted an error at '" << pointer << "' containing '" << words << "', got:\n" << diag.to_string();
  EXPECT_EQ(test::diff_controller(out, sentinel()), "") << "the output was modified";
}

// A controller with a tiny valid core; `layer_extra` and `state_extra` are spliced in.
std::string with_state(const std::string& state_fields, const std::string& machine_extra = "",
                       const std::string& params = R"({"name":"speed","type":"float"},{"name":"go","type":"trigger"})") {
  return R"({"parameters":[)" + params + R"(],"layers":[{"name":"Base","stateMachine":{"states":[{"name":"A")" +
         (state_fields.empty() ? "" : "," + state_fields) + R"(},{"name":"B"}])" + machine_extra + "}}]}";
}

std::shared_ptr<BlendTree> leaf_tree(BlendTreeType type, const std::string& px, const std::string& py) {
  auto t = std::make_shared<BlendTree>();
  t->name = "tree";
  t->type = type;
  t->parameter = px;
  t->parameter_y = py;
  t->normalized_blend_values = true;
  ChildMotion a;
  a.motion.clip = "Walk";
  a.threshold = -0.25f;
  a.position_x = 0.1f;
  a.position_y = -2.5f;
  a.time_scale = -1.5f;
  a.cycle_offset = 0.3f;
  a.direct_parameter = "w";
  ChildMotion b;
  b.motion.clip = "Run";
  t->children = {a, b};
  return t;
}

// Every field of the model set to a value other than its default.
Controller rich_controller() {
  Controller c;
  c.name = "Rich";
  c.options.any_state_ignores_interruption_source = true;
  c.parameters = {{"f", ParameterType::kFloat, 0.1f, 0, false},
                  {"i", ParameterType::kInt, 0.0f, -7, false},
                  {"b", ParameterType::kBool, 0.0f, 0, true},
                  {"t", ParameterType::kTrigger, 0.0f, 0, true},
                  {"w", ParameterType::kFloat, 1e-7f, 0, false}};
  Layer base;
  base.name = "Base";
  base.default_weight = 0.5f;
  base.blending = LayerBlending::kAdditive;
  base.mask = AvatarMask{"m", {{"hip", 1.0f}, {"spine", 0.25f}}, 0.75f};
  StateMachine& root = base.state_machine;
  root.name = "Root";
  root.default_state = "Sub/Inner";
  State a;
  a.name = "A";
  a.motion.clip = "Walk";
  a.speed = -2.0f;
  a.speed_parameter = "f";
  a.cycle_offset = 0.125f;
  a.cycle_offset_parameter = "w";
  a.time_parameter = "f";
  a.write_defaults = false;
  a.tag = "tagged";
  StateTransition t;
  t.name = "full";
  t.target = {TransitionTarget::Kind::kStateMachine, "Sub"};
  t.conditions = {{ConditionMode::kGreater, "f", 0.5f}, {ConditionMode::kEquals, "i", 3.0f},
                  {ConditionMode::kIfNot, "b", 0.0f}, {ConditionMode::kIf, "t", 0.0f},
                  {ConditionMode::kLess, "f", -1e30f}, {ConditionMode::kNotEqual, "i", 2.0f}};
  t.has_exit_time = true;
  t.exit_time = 3.5f;
  t.has_fixed_duration = false;
  t.duration = 0.0f;
  t.offset = 0.9f;
  t.interruption_source = InterruptionSource::kDestinationThenSource;
  t.ordered_interruption = false;
  t.can_transition_to_self = false;
  t.mute = true;
  t.solo = true;
  a.transitions.push_back(t);
  StateTransition to_exit;
  to_exit.target = {TransitionTarget::Kind::kExit, ""};
  to_exit.interruption_source = InterruptionSource::kSource;
  a.transitions.push_back(to_exit);
  State b;
  b.name = "B";
  b.motion.tree = leaf_tree(BlendTreeType::kSimple1D, "f", "");
  auto nested = std::make_shared<BlendTree>();
  nested->type = BlendTreeType::kFreeformDirectional2D;
  nested->parameter = "f";
  nested->parameter_y = "w";
  ChildMotion n0;
  n0.motion.tree = leaf_tree(BlendTreeType::kDirect, "", "");
  ChildMotion n1;
  n1.motion.tree = leaf_tree(BlendTreeType::kFreeformCartesian2D, "f", "w");
  n1.position_x = 1.0f;
  ChildMotion n2;  // no motion
  n2.position_y = 1.0f;
  nested->children = {n0, n1, n2};
  ChildMotion deep;
  deep.motion.tree = nested;
  deep.threshold = 2.0f;
  b.motion.tree->children.push_back(deep);
  State empty;
  empty.name = "Empty";
  root.states = {a, b, empty};
  StateMachine sub;
  sub.name = "Sub";
  sub.default_state = "Inner";
  State inner;
  inner.name = "Inner";
  inner.motion.tree = leaf_tree(BlendTreeType::kSimpleDirectional2D, "f", "w");
  sub.states = {inner};
  StateMachine subsub;
  subsub.name = "Deeper";
  subsub.default_state = "";
  sub.machines = {subsub};
  sub.any_state_transitions.push_back(to_exit);  // ignored at runtime (T3) but representable
  sub.entry_transitions.push_back({{TransitionTarget::Kind::kState, "Sub/Inner"}, {{ConditionMode::kIf, "b", 0.0f}}, true, true});
  StateMachine sub2;
  sub2.name = "Sub2";
  root.machines = {sub, sub2};
  root.exit_routing = {{{{TransitionTarget::Kind::kState, "A"}, {}, false, false},
                        {{TransitionTarget::Kind::kStateMachine, "Sub2"}, {{ConditionMode::kIf, "t", 0.0f}}, true, false}},
                       {}};
  StateTransition any;
  any.target = {TransitionTarget::Kind::kState, "B"};
  any.conditions = {{ConditionMode::kIf, "t", 0.0f}};
  root.any_state_transitions.push_back(any);
  root.entry_transitions.push_back({{TransitionTarget::Kind::kStateMachine, "Sub"}, {}, false, true});
  c.layers.push_back(base);

  Layer synced;
  synced.name = "Synced";
  synced.default_weight = 0.0f;
  synced.synced_layer_index = 0;
  synced.synced_affects_timing = true;
  synced.synced_motions.push_back({"A", Motion{"Run", nullptr}});
  synced.synced_motions.push_back({"Sub/Inner", Motion{"", leaf_tree(BlendTreeType::kDirect, "", "")}});
  c.layers.push_back(synced);
  return c;
}

TEST(ControllerJson, RoundTripRichController) {
  const Controller c = rich_controller();
  const std::string text = controller_to_json(c);
  Controller back;
  Diagnostics diag;
  ASSERT_TRUE(parse_controller_json(text, "rich.json", back, diag)) << diag.to_string() << text;
  EXPECT_EQ(diag.all().size(), 0u) << diag.to_string();
  EXPECT_EQ(test::diff_controller(c, back), "") << text;
  // Writing again gives the same text (stable output).
  EXPECT_EQ(controller_to_json(back), text);
}

TEST(ControllerJson, RoundTripAwkwardFloats) {
  Controller c;
  for (float v : {0.1f, 1.0f / 3.0f, 3.4028235e38f, 1.17549435e-38f, 1e-45f, -0.0f, 16777217.0f, 0.7f}) {
    c.parameters.push_back({"p" + std::to_string(c.parameters.size()), ParameterType::kFloat, v, 0, false});
  }
  Controller back;
  Diagnostics diag;
  ASSERT_TRUE(parse_controller_json(controller_to_json(c), "f.json", back, diag)) << diag.to_string();
  ASSERT_EQ(back.parameters.size(), c.parameters.size());
  for (std::size_t i = 0; i < c.parameters.size(); ++i) {
    EXPECT_EQ(back.parameters[i].default_float, c.parameters[i].default_float) << i;
  }
  EXPECT_NE(controller_to_json(c).find("0.1,"), std::string::npos) << "short decimal form expected";
}

TEST(ControllerJson, DefaultsMatchTheDocumentation) {
  Controller c;
  Diagnostics diag;
  ASSERT_TRUE(parse_controller_json(
      R"({"parameters":[{"name":"p","type":"int"}],"layers":[{"name":"L","stateMachine":{"states":[{"name":"S",
          "transitions":[{"destinationState":"S"}]}],"entryTransitions":[{"destinationState":"S"}]}}]})",
      "d.json", c, diag)) << diag.to_string();
  const Parameter& p = c.parameters[0];
  EXPECT_EQ(p.default_int, 0);
  const Layer& l = c.layers[0];
  EXPECT_EQ(l.default_weight, 1.0f);
  EXPECT_EQ(l.blending, LayerBlending::kOverride);
  EXPECT_FALSE(l.mask.has_value());
  EXPECT_EQ(l.synced_layer_index, -1);
  EXPECT_EQ(l.state_machine.default_state, "S");  // first state when omitted
  const State& s = l.state_machine.states[0];
  EXPECT_EQ(s.speed, 1.0f);
  EXPECT_EQ(s.cycle_offset, 0.0f);
  EXPECT_TRUE(s.write_defaults);
  EXPECT_TRUE(s.motion.empty());
  const StateTransition& t = s.transitions[0];
  EXPECT_FALSE(t.has_exit_time);
  EXPECT_EQ(t.exit_time, 0.75f);
  EXPECT_TRUE(t.has_fixed_duration);
  EXPECT_EQ(t.duration, 0.25f);
  EXPECT_EQ(t.offset, 0.0f);
  EXPECT_EQ(t.interruption_source, InterruptionSource::kNone);
  EXPECT_TRUE(t.ordered_interruption);
  EXPECT_TRUE(t.can_transition_to_self);
  EXPECT_FALSE(t.mute);
  EXPECT_FALSE(t.solo);
  EXPECT_FALSE(c.options.any_state_ignores_interruption_source);
}

std::vector<std::string> example_controllers() {
  std::vector<std::string> files;
  for (const char* dir : {"assets", "docs", "tests/data/controllers"}) {
    const auto root = std::filesystem::path(test::source_path(dir));
    if (!std::filesystem::exists(root)) continue;
    for (const auto& e : std::filesystem::recursive_directory_iterator(root)) {
      const std::string name = e.path().filename().string();
      if (e.is_regular_file() && name.size() > 16 && name.ends_with(".controller.json")) files.push_back(e.path().string());
    }
  }
  return files;
}

// Every *.controller.json in the repo (demo rigs, docs, test data) reads with the strict reader
// (unknown fields are errors) and survives a round trip.
TEST(ControllerJson, EveryExampleControllerParsesAndRoundTrips) {
  const auto files = example_controllers();
  ASSERT_GE(files.size(), 3u);
  for (const auto& f : files) {
    Controller c;
    Diagnostics diag;
    ASSERT_TRUE(load_controller_json(f, c, diag)) << f << "\n" << diag.to_string();
    Controller back;
    ASSERT_TRUE(parse_controller_json(controller_to_json(c), f, back, diag)) << diag.to_string();
    EXPECT_EQ(test::diff_controller(c, back), "") << f;
  }
}

TEST(ControllerJson, MissingFileNamesIt) {
  Controller out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(load_controller_json("/nonexistent/x.controller.json", out, diag));
  ASSERT_EQ(diag.error_count(), 1u);
  EXPECT_EQ(diag.all()[0].file, "/nonexistent/x.controller.json");
  EXPECT_EQ(out.name, "sentinel");
}

TEST(ControllerJsonErrors, SyntaxError) {
  expect_error(R"({"layers": [)", "/layers/0", "invalid JSON");
  expect_error(R"({"parameters": [{"name": "a",, }]})", "/parameters/0", "invalid JSON");
}
TEST(ControllerJsonErrors, NotAnObject) { expect_error("[1,2]", "", "expected an object"); }
TEST(ControllerJsonErrors, DuplicateKey) {
  expect_error(with_state(R"("speed":1,"speed":2)"), "/layers/0/stateMachine/states/0/speed", "duplicate key");
}
TEST(ControllerJsonErrors, UnknownTopLevelField) { expect_error(R"({"layerz":[]})", "/layerz", "unknown field"); }
TEST(ControllerJsonErrors, UnknownStateField) {
  expect_error(with_state(R"("sped":1)"), "/layers/0/stateMachine/states/0/sped", "unknown field \"sped\"");
}
TEST(ControllerJsonErrors, UnknownConditionField) {
  expect_error(with_state(R"("transitions":[{"destinationState":"B","conditions":[{"parameter":"go","mode":"if","treshold":1}]}])"),
               "/layers/0/stateMachine/states/0/transitions/0/conditions/0/treshold", "unknown field");
}
TEST(ControllerJsonErrors, UnknownFieldNameIsEscapedInPointer) {
  expect_error(R"({"a/b~c":1})", "/a~1b~0c", "unknown field");
}
TEST(ControllerJsonErrors, WrongTypeNumber) {
  expect_error(with_state(R"("speed":"fast")"), "/layers/0/stateMachine/states/0/speed", "expected a number");
}
TEST(ControllerJsonErrors, WrongTypeString) {
  expect_error(with_state(R"("tag":3)"), "/layers/0/stateMachine/states/0/tag", "expected a string");
}
TEST(ControllerJsonErrors, WrongTypeBool) {
  expect_error(with_state(R"("writeDefaults":1)"), "/layers/0/stateMachine/states/0/writeDefaults", "expected true or false");
}
TEST(ControllerJsonErrors, WrongTypeArray) {
  expect_error(with_state(R"("transitions":{})"), "/layers/0/stateMachine/states/0/transitions", "expected an array");
}
TEST(ControllerJsonErrors, ArrayElementNotAnObject) {
  expect_error(with_state(R"("transitions":[3])"), "/layers/0/stateMachine/states/0/transitions/0", "expected an object");
}
TEST(ControllerJsonErrors, NumberNotFiniteFloat) {
  expect_error(with_state(R"("cycleOffset":1e39)"), "/layers/0/stateMachine/states/0/cycleOffset", "not a finite 32-bit float");
}
TEST(ControllerJsonErrors, NumberOverflowsDouble) {
  expect_error(with_state(R"("speed":1e999)"), "/layers/0/stateMachine/states/0/speed", "number overflow");
}
TEST(ControllerJsonErrors, MissingStateName) {
  expect_error(R"({"layers":[{"name":"L","stateMachine":{"states":[{"clip":"x"}]}}]})", "/layers/0/stateMachine/states/0",
               "missing required field \"name\"");
}
TEST(ControllerJsonErrors, MissingParameterType) {
  expect_error(R"({"parameters":[{"name":"p"}]})", "/parameters/0", "missing required field \"type\"");
}
TEST(ControllerJsonErrors, UnknownParameterType) {
  expect_error(R"({"parameters":[{"name":"p","type":"double"}]})", "/parameters/0/type", "expected one of");
}
TEST(ControllerJsonErrors, DefaultOfWrongTypeForParameter) {
  expect_error(R"({"parameters":[{"name":"p","type":"bool","default":1}]})", "/parameters/0/default", "expected true or false");
  expect_error(R"({"parameters":[{"name":"p","type":"int","default":1.5}]})", "/parameters/0/default", "expected an integer");
  expect_error(R"({"parameters":[{"name":"p","type":"float","default":true}]})", "/parameters/0/default", "expected a number");
}
TEST(ControllerJsonErrors, IntDefaultOutOfRange) {
  expect_error(R"({"parameters":[{"name":"p","type":"int","default":4294967296}]})", "/parameters/0/default", "32 bits");
}
TEST(ControllerJsonErrors, UnknownConditionMode) {
  expect_error(with_state(R"("transitions":[{"destinationState":"B","conditions":[{"parameter":"go","mode":"exitTime"}]}])"),
               "/layers/0/stateMachine/states/0/transitions/0/conditions/0/mode", "expected one of");
}
TEST(ControllerJsonErrors, MissingConditionMode) {
  expect_error(with_state(R"("transitions":[{"destinationState":"B","conditions":[{"parameter":"go"}]}])"),
               "/layers/0/stateMachine/states/0/transitions/0/conditions/0", "missing required field \"mode\"");
}
TEST(ControllerJsonErrors, UnknownInterruptionSource) {
  expect_error(with_state(R"("transitions":[{"destinationState":"B","hasExitTime":true,"interruptionSource":"next"}])"),
               "/layers/0/stateMachine/states/0/transitions/0/interruptionSource", "expected one of");
}
TEST(ControllerJsonErrors, TransitionWithoutDestination) {
  expect_error(with_state(R"("transitions":[{"hasExitTime":true}])"), "/layers/0/stateMachine/states/0/transitions/0",
               "no destination");
}
TEST(ControllerJsonErrors, TransitionWithTwoDestinations) {
  expect_error(with_state(R"("transitions":[{"destinationState":"B","isExit":true}])"),
               "/layers/0/stateMachine/states/0/transitions/0", "more than one destination");
}
TEST(ControllerJsonErrors, RoutingWithoutDestination) {
  expect_error(with_state("", R"(,"entryTransitions":[{"conditions":[]}])"), "/layers/0/stateMachine/entryTransitions/0",
               "no destination");
}
TEST(ControllerJsonErrors, ClipAndBlendTreeOnOneState) {
  expect_error(with_state(R"("clip":"Walk","blendTree":{"type":"direct","children":[]})"),
               "/layers/0/stateMachine/states/0", "not both");
}
TEST(ControllerJsonErrors, EmptyClipName) {
  expect_error(with_state(R"("clip":"")"), "/layers/0/stateMachine/states/0/clip", "empty clip name");
}
TEST(ControllerJsonErrors, BlendTreeWithoutType) {
  expect_error(with_state(R"("blendTree":{"children":[]})"), "/layers/0/stateMachine/states/0/blendTree",
               "missing required field \"type\"");
}
TEST(ControllerJsonErrors, BlendTreeWithoutChildren) {
  expect_error(with_state(R"("blendTree":{"type":"simple1D"})"), "/layers/0/stateMachine/states/0/blendTree",
               "missing required field \"children\"");
}
TEST(ControllerJsonErrors, UnknownBlendTreeType) {
  expect_error(with_state(R"("blendTree":{"type":"1D","children":[]})"), "/layers/0/stateMachine/states/0/blendTree/type",
               "expected one of");
}
TEST(ControllerJsonErrors, MalformedPosition) {
  expect_error(with_state(R"("blendTree":{"type":"freeformCartesian2D","children":[{"clip":"a","position":[1]}]})"),
               "/layers/0/stateMachine/states/0/blendTree/children/0/position", "expected [x, y]");
  expect_error(with_state(R"("blendTree":{"type":"freeformCartesian2D","children":[{"clip":"a","position":[1,"y"]}]})"),
               "/layers/0/stateMachine/states/0/blendTree/children/0/position/1", "expected a number");
}
TEST(ControllerJsonErrors, UnknownBlendChildField) {
  expect_error(with_state(R"("blendTree":{"type":"simple1D","children":[{"clip":"a","speed":2}]})"),
               "/layers/0/stateMachine/states/0/blendTree/children/0/speed", "unknown field");
}
TEST(ControllerJsonErrors, NestingTooDeep) {
  std::string tree = R"({"type":"simple1D","children":[]})";
  for (int i = 0; i < 40; ++i) tree = R"({"type":"simple1D","children":[{"blendTree":)" + tree + "}]}";
  std::string ptr = "/layers/0/stateMachine/states/0/blendTree";
  for (int i = 0; i < 33; ++i) ptr += "/children/0/blendTree";
  expect_error(with_state(R"("blendTree":)" + tree), ptr, "nested deeper than 32");
}
TEST(ControllerJsonErrors, ExitTransitionsOnRootMachine) {
  expect_error(with_state("", R"(,"exitTransitions":[{"destinationState":"A"}])"), "/layers/0/stateMachine/exitTransitions",
               "root state machine");
}
TEST(ControllerJsonErrors, ChildMachineWithoutName) {
  expect_error(with_state("", R"(,"stateMachines":[{"states":[{"name":"C"}]}])"), "/layers/0/stateMachine/stateMachines/0",
               "missing required field \"name\"");
}
TEST(ControllerJsonErrors, LayerWithoutStateMachine) {
  expect_error(R"({"layers":[{"name":"L"}]})", "/layers/0", "missing required field \"stateMachine\"");
}
TEST(ControllerJsonErrors, SyncedLayerWithStateMachine) {
  expect_error(R"({"layers":[{"name":"L","stateMachine":{}},{"name":"S","syncedLayerIndex":0,"stateMachine":{}}]})",
               "/layers/1/stateMachine", "synced layer has no state machine");
}
TEST(ControllerJsonErrors, MaskJointEntryMalformed) {
  expect_error(R"({"layers":[{"name":"L","mask":{"joints":[{"weight":1}]},"stateMachine":{}}]})", "/layers/0/mask/joints/0",
               "missing required field \"joint\"");
  expect_error(R"({"layers":[{"name":"L","mask":{"joints":[7]},"stateMachine":{}}]})", "/layers/0/mask/joints/0",
               "expected an object");
}
TEST(ControllerJsonErrors, UnknownOption) {
  expect_error(R"({"options":{"unityNeighbourLists":true}})", "/options/unityNeighbourLists", "unknown field");
}
TEST(ControllerJsonErrors, UnknownBlending) {
  expect_error(R"({"layers":[{"name":"L","blending":"multiply","stateMachine":{}}]})", "/layers/0/blending", "expected one of");
}
TEST(ControllerJsonErrors, AllErrorsAreReportedAtOnce) {
  Controller out = sentinel();
  Diagnostics diag;
  EXPECT_FALSE(parse_controller_json(with_state(R"("sped":1,"tag":3)"), "bad.controller.json", out, diag));
  EXPECT_EQ(diag.error_count(), 2u) << diag.to_string();
}

}  // namespace
}  // namespace posecast
