// validate_controller: a test for every kind of bad controller it rejects or warns about. Each
// names the file and the exact JSON pointer. Rule IDs refer to the animator spec.
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/import/controller_json.h"
#include "core/import/rig_loader.h"
#include "test_paths.h"

namespace posecast {
namespace {

using Json = nlohmann::ordered_json;
using Sev = Diagnostic::Severity;
const std::string kFile = "fox-layers.controller.json";

// The Fox skeleton's joint names and clips, without needing the glTF importer.
Rig fox_rig() {
  Rig r;
  r.name = "fox";
  r.skeleton.name = "fox";
  r.skeleton.joint_names = {"_rootJoint", "b_Root_00", "b_Hip_01", "b_Spine01_02", "b_Spine02_03", "b_Neck_04",
                            "b_Head_05", "b_RightUpperArm_06", "b_RightForeArm_07", "b_RightHand_08",
                            "b_LeftUpperArm_09", "b_LeftForeArm_010", "b_LeftHand_011", "b_Tail01_012",
                            "b_Tail02_013", "b_Tail03_014", "b_LeftLeg01_015", "b_LeftLeg02_016",
                            "b_LeftFoot01_017", "b_LeftFoot02_018", "b_RightLeg01_019", "b_RightLeg02_020",
                            "b_RightFoot01_021", "b_RightFoot02_022"};
  for (const char* n : {"Survey", "Walk", "Run"}) {
    Clip c;
    c.name = n;
    c.duration = 1.0f;
    r.clips.push_back(c);
  }
  return r;
}

Json demo_json(const std::string& name = "assets/fox/fox-layers.controller.json") {
  std::ifstream in(test::source_path(name));
  std::stringstream ss;
  ss << in.rdbuf();
  return Json::parse(ss.str());
}

Controller parse(const Json& j) {
  Controller c;
  Diagnostics diag;
  EXPECT_TRUE(parse_controller_json(j.dump(), kFile, c, diag)) << diag.to_string();
  return c;
}

// Validates; expects a diagnostic of `sev` at `pointer` containing `words`, naming the file.
void expect_diag(const Controller& c, Sev sev, const std::string& pointer, const std::string& words) {
  Diagnostics diag;
  const bool ok = validate_controller(c, fox_rig(), kFile, diag);
  if (sev == Sev::kError) {
    EXPECT_FALSE(ok);
  }
  bool found = false;
  for (const auto& d : diag.all()) {
    if (d.severity == sev && d.location == pointer && d.message.find(words) != std::string::npos) {
      found = true;
      EXPECT_EQ(d.file, kFile);
      EXPECT_EQ(d.to_string().rfind(kFile + ": " + pointer + ": ", 0), 0u) << d.to_string();
    }
  }
  EXPECT_TRUE(found) << "wanted " << (sev == Sev::kError ? "an error" : "a warning") << " at '" << pointer
                     << "' containing '" << words << "', got:\n" << diag.to_string();
}
void expect_error(const Json& j, const std::string& pointer, const std::string& words) {
  expect_diag(parse(j), Sev::kError, pointer, words);
}
void expect_warning(const Json& j, const std::string& pointer, const std::string& words) {
  expect_diag(parse(j), Sev::kWarning, pointer, words);
}

Json with(Json j, const std::string& pointer, const Json& value) {
  j[Json::json_pointer(pointer)] = value;
  return j;
}

const std::string kBase = "/layers/0/stateMachine";
const std::string kMove = kBase + "/stateMachines/0/states/0";    // Locomotion/Move (2D tree)
const std::string kSprint = kBase + "/stateMachines/0/states/1";  // Locomotion/Sprint

TEST(Validation, DemoControllersAreCleanAgainstTheFoxRig) {
  for (const char* name : {"assets/fox/fox.controller.json", "assets/fox/fox-layers.controller.json",
                           "docs/examples/complete.controller.json"}) {
    Diagnostics diag;
    EXPECT_TRUE(validate_controller(parse(demo_json(name)), fox_rig(), name, diag)) << diag.to_string();
    EXPECT_EQ(diag.all().size(), 0u) << name << "\n" << diag.to_string();
  }
}

// ---- parameters ----
TEST(Validation, C6_UnknownConditionParameterIsAnError) {
  expect_error(with(demo_json(), kSprint + "/transitions/0/conditions/0/parameter", "sped"),
               kSprint + "/transitions/0/conditions/0/parameter", "unknown parameter \"sped\"");
}
TEST(Validation, EmptyParameterName) {
  expect_error(with(demo_json(), "/parameters/1/name", ""), "/parameters/1/name", "empty parameter name");
}
TEST(Validation, DuplicateParameterName) {
  expect_error(with(demo_json(), "/parameters/2/name", "moveX"), "/parameters/2/name", "duplicate parameter name \"moveX\"");
}
TEST(Validation, NonFiniteParameterDefault) {
  Controller c = parse(demo_json());
  c.parameters[0].default_float = std::numeric_limits<float>::quiet_NaN();
  expect_diag(c, Sev::kError, "/parameters/0/default", "not a finite number");
}
TEST(Validation, InvalidParameterTypeCode) {
  Controller c = parse(demo_json());
  c.parameters[0].type = static_cast<ParameterType>(2);
  expect_diag(c, Sev::kError, "/parameters/0/type", "invalid parameter type");
}

// ---- conditions (C3, C4) ----
TEST(Validation, C3_OffLabelModesAreWarningsThatSayHowTheyEvaluate) {
  const std::string c0 = kSprint + "/transitions/0/conditions/0";
  expect_warning(with(demo_json(), c0 + "/mode", "equals"), c0 + "/mode", "exact float comparison (C4)");
  expect_warning(with(demo_json(), c0 + "/mode", "if"), c0 + "/mode", "not 0 (C4)");
  const std::string alert = kSprint + "/transitions/1/conditions/0";  // bool
  expect_warning(with(demo_json(), alert + "/mode", "greater"), alert + "/mode", "compares 0/1 with the threshold");
  const std::string gait = kBase + "/states/1/transitions/0/conditions/0";  // int
  expect_warning(with(demo_json(), gait + "/mode", "ifNot"), gait + "/mode", "true when the value is 0");
  const std::string survey = kBase + "/anyStateTransitions/0/conditions/0";  // trigger
  expect_warning(with(demo_json(), survey + "/mode", "ifNot"), survey + "/mode", "never consumes it");
  // An off-label mode is not an error.
  Diagnostics diag;
  EXPECT_TRUE(validate_controller(parse(with(demo_json(), survey + "/mode", "ifNot")), fox_rig(), kFile, diag));
}
TEST(Validation, NonFiniteConditionThreshold) {
  Controller c = parse(demo_json());
  c.layers[0].state_machine.machines[0].states[1].transitions[0].conditions[0].threshold = INFINITY;
  expect_diag(c, Sev::kError, kSprint + "/transitions/0/conditions/0/threshold", "not a finite number");
}
TEST(Validation, C2_LegacyExitTimeConditionModeIsAnError) {
  Controller c = parse(demo_json());
  c.layers[0].state_machine.machines[0].states[1].transitions[0].conditions[0].mode = static_cast<ConditionMode>(5);
  expect_diag(c, Sev::kError, kSprint + "/transitions/0/conditions/0/mode", "legacy exit-time condition");
}

// ---- clips and motions ----
TEST(Validation, UnknownClipOnState) {
  expect_error(with(demo_json(), kSprint + "/clip", "Sprint"), kSprint + "/clip", "unknown clip \"Sprint\"");
}
TEST(Validation, UnknownClipInNestedBlendTree) {
  const std::string leaf = kMove + "/blendTree/children/3/blendTree/children/1";
  expect_error(with(demo_json(), leaf + "/clip", "Gallop"), leaf + "/clip", "unknown clip \"Gallop\" (the rig's clips: Survey, Walk, Run)");
}
TEST(Validation, UnknownClipInSyncedMotion) {
  expect_error(with(demo_json(), "/layers/2/syncedMotions/1/clip", "Trot"), "/layers/2/syncedMotions/1/clip", "unknown clip");
}
TEST(Validation, ClipAndTreeOnOneMotionInCode) {
  Controller c = parse(demo_json());
  c.layers[0].state_machine.machines[0].states[1].motion.tree = std::make_shared<BlendTree>();
  expect_diag(c, Sev::kError, kSprint, "not both");
}

// ---- state parameters ----
TEST(Validation, S1_UnknownSpeedParameter) {
  expect_error(with(demo_json(), kSprint + "/speedParameter", "pace"), kSprint + "/speedParameter", "unknown parameter \"pace\"");
}
TEST(Validation, S1_SpeedParameterMustBeFloat) {
  expect_error(with(demo_json(), kSprint + "/speedParameter", "gait"), kSprint + "/speedParameter", "is a int parameter; it must be a float");
}
TEST(Validation, S5_UnknownTimeParameter) {
  expect_error(with(demo_json(), kBase + "/states/1/timeParameter", "t"), kBase + "/states/1/timeParameter", "unknown parameter");
}
TEST(Validation, S6_CycleOffsetParameterMustBeFloat) {
  expect_error(with(demo_json(), kMove + "/cycleOffsetParameter", "alert"), kMove + "/cycleOffsetParameter", "must be a float");
}
TEST(Validation, NonFiniteStateSpeedAndCycleOffset) {
  Controller c = parse(demo_json());
  c.layers[0].state_machine.machines[0].states[1].speed = NAN;
  c.layers[0].state_machine.machines[0].states[1].cycle_offset = -INFINITY;
  expect_diag(c, Sev::kError, kSprint + "/speed", "not a finite number");
  expect_diag(c, Sev::kError, kSprint + "/cycleOffset", "not a finite number");
}

// ---- blend trees ----
TEST(Validation, B5_BlendParameterUnknown) {
  expect_error(with(demo_json(), kMove + "/blendTree/parameter", "x"), kMove + "/blendTree/parameter", "unknown parameter \"x\"");
}
TEST(Validation, B5_BlendParameterMustBeFloat) {
  const std::string t = kMove + "/blendTree/children/3/blendTree";
  expect_error(with(demo_json(), t + "/parameter", "survey"), t + "/parameter", "is a trigger parameter; it must be a float (B5)");
}
TEST(Validation, B5_TwoDimensionalTreeNeedsParameterY) {
  Json j = demo_json();
  j[Json::json_pointer(kMove + "/blendTree")].erase("parameterY");
  expect_error(j, kMove + "/blendTree/parameterY", "unknown parameter \"\"");
}
TEST(Validation, B50_DirectChildNeedsDirectParameter) {
  Json j = demo_json();
  j[Json::json_pointer("/layers/2/syncedMotions/0/blendTree/children/1")].erase("directParameter");
  expect_error(j, "/layers/2/syncedMotions/0/blendTree/children/1/directParameter", "direct blend parameter");
}
TEST(Validation, NonFiniteThresholdPositionTimeScaleCycleOffset) {
  Controller c = parse(demo_json());
  BlendTree& move = *c.layers[0].state_machine.machines[0].states[0].motion.tree;
  move.children[0].position_x = NAN;
  move.children[1].position_y = INFINITY;
  move.children[2].time_scale = NAN;
  move.children[4].cycle_offset = INFINITY;
  move.children[3].motion.tree->children[1].threshold = NAN;
  const std::string t = kMove + "/blendTree/children/";
  expect_diag(c, Sev::kError, t + "0/position/0", "not a finite number");
  expect_diag(c, Sev::kError, t + "1/position/1", "not a finite number");
  expect_diag(c, Sev::kError, t + "2/timeScale", "not a finite number");
  expect_diag(c, Sev::kError, t + "4/cycleOffset", "not a finite number");
  expect_diag(c, Sev::kError, t + "3/blendTree/children/1/threshold", "not a finite number");
}
// A position of length 1e-45 squared to 0 in B22 and gave NaN poses on both backends (found by
// VulkanTest.ParityOnMutatedCompleteExample); 1e18 is the other end, where squares overflow.
TEST(Validation, BlendCoordinatesKeepTheWeightsFinite) {
  const std::string t = kMove + "/blendTree/children/";
  expect_error(with(demo_json(), t + "1/position", Json::array({0, 1e-45})), t + "1/position/1",
               "use 0 or a magnitude in [1e-18, 1e18]");
  expect_error(with(demo_json(), t + "2/position", Json::array({-3e18, 0})), t + "2/position/0",
               "use 0 or a magnitude in [1e-18, 1e18]");
  expect_error(with(demo_json(), t + "3/blendTree/children/1/threshold", 1e-30), t + "3/blendTree/children/1/threshold",
               "use 0 or a magnitude in [1e-18, 1e18]");
  // The bounds themselves are valid, and a 1D tree's stale positions (B7) are not checked.
  Controller c = parse(with(with(demo_json(), t + "1/position", Json::array({0, 1e-18})), t + "2/position",
                            Json::array({1e18, 0})));
  c.layers[0].state_machine.machines[0].states[0].motion.tree->children[3].motion.tree->children[1].position_x = 1e-45f;
  Diagnostics diag;
  validate_controller(c, fox_rig(), kFile, diag);
  EXPECT_EQ(diag.error_count(), 0u) << diag.to_string();
}
TEST(Validation, B12_DuplicateThresholdsWarn) {
  const std::string t = kMove + "/blendTree/children/3/blendTree";
  expect_warning(with(demo_json(), t + "/children/1/threshold", 0), t + "/children/1/threshold", "(B12)");
}
TEST(Validation, B31_CoincidentPositionsWarn) {
  expect_warning(with(demo_json(), kMove + "/blendTree/children/4/position", Json::array({0, 1})),
                 kMove + "/blendTree/children/4/position", "coincides with child 1");
}
TEST(Validation, EmptyBlendTreeWarns) {
  expect_warning(with(demo_json(), kMove + "/blendTree/children/3/blendTree/children", Json::array()),
                 kMove + "/blendTree/children/3/blendTree/children", "empty blend tree");
}
TEST(Validation, B2_ZeroTimeScaleWarns) {
  expect_warning(with(demo_json(), kMove + "/blendTree/children/0/timeScale", 0), kMove + "/blendTree/children/0/timeScale",
                 "treated as 0.01 (B2)");
}
TEST(Validation, B21_SeveralOriginChildrenInSimpleDirectionalWarn) {
  Json j = with(demo_json(), kMove + "/blendTree/type", "simpleDirectional2D");
  j = with(j, kMove + "/blendTree/children/1/position", Json::array({0, 0}));
  expect_warning(j, kMove + "/blendTree/children", "(B21)");
}
TEST(Validation, B44_FreeformDirectionalWithoutOriginChildWarns) {
  Json j = with(demo_json(), kMove + "/blendTree/type", "freeformDirectional2D");
  j = with(j, kMove + "/blendTree/children/0/position", Json::array({0, -1}));
  expect_warning(j, kMove + "/blendTree/children", "(B44)");
}
TEST(Validation, ChildWithoutMotionWarns) {
  Json j = demo_json();
  j[Json::json_pointer(kMove + "/blendTree/children/2")].erase("clip");
  expect_warning(j, kMove + "/blendTree/children/2", "no motion");
}
TEST(Validation, BlendTreeContainingItselfIsAnError) {
  Controller c = parse(demo_json());
  auto tree = c.layers[0].state_machine.machines[0].states[0].motion.tree;
  tree->children[3].motion.tree->children[0].motion.clip.clear();
  tree->children[3].motion.tree->children[0].motion.tree = tree;  // a cycle, only possible in code
  expect_diag(c, Sev::kError, kMove + "/blendTree/children/3/blendTree/children/0/blendTree", "contains itself");
  tree->children[3].motion.tree->children[0].motion.tree.reset();  // break the cycle (no leak)
}
TEST(Validation, InvalidBlendTreeTypeCode) {
  Controller c = parse(demo_json());
  c.layers[0].state_machine.machines[0].states[0].motion.tree->type = static_cast<BlendTreeType>(9);
  expect_diag(c, Sev::kError, kMove + "/blendTree/type", "invalid blend tree type");
}

// ---- transitions ----
TEST(Validation, T2a_NeitherExitTimeNorConditionsWarnsIgnored) {
  Json j = demo_json();
  j[Json::json_pointer(kSprint + "/transitions/0")].erase("conditions");
  expect_warning(j, kSprint + "/transitions/0", "ignored at runtime (T2a)");
}
TEST(Validation, NegativeExitTime) {
  expect_error(with(demo_json(), kBase + "/states/0/transitions/0/exitTime", -0.5), kBase + "/states/0/transitions/0/exitTime",
               "negative exit time");
}
TEST(Validation, NegativeDuration) {
  expect_error(with(demo_json(), kBase + "/anyStateTransitions/0/duration", -1), kBase + "/anyStateTransitions/0/duration",
               "negative duration");
}
TEST(Validation, NonFiniteExitTimeDurationOffset) {
  Controller c = parse(demo_json());
  StateTransition& t = c.layers[0].state_machine.states[0].transitions[0];
  t.exit_time = NAN;
  t.duration = INFINITY;
  t.offset = NAN;
  const std::string p = kBase + "/states/0/transitions/0";
  expect_diag(c, Sev::kError, p + "/exitTime", "not a finite number");
  expect_diag(c, Sev::kError, p + "/duration", "not a finite number");
  expect_diag(c, Sev::kError, p + "/offset", "not a finite number");
}
TEST(Validation, OffsetOutsideUnitRangeWarns) {
  expect_warning(with(demo_json(), kBase + "/states/0/transitions/0/offset", 1.5), kBase + "/states/0/transitions/0/offset",
                 "outside [0, 1]");
}
TEST(Validation, UnknownDestinationState) {
  expect_error(with(demo_json(), kSprint + "/transitions/0/destinationState", "Locomotion/Mov"),
               kSprint + "/transitions/0/destinationState", "no state \"Locomotion/Mov\"");
}
TEST(Validation, DestinationPathsStartAtTheRoot) {
  // "Move" is a sibling of Sprint, but paths are from the layer's root machine.
  expect_error(with(demo_json(), kSprint + "/transitions/0/destinationState", "Move"),
               kSprint + "/transitions/0/destinationState", "paths start at the layer's root");
}
TEST(Validation, UnknownDestinationStateMachine) {
  expect_error(with(demo_json(), kBase + "/states/0/transitions/0/destinationStateMachine", "Locomotoin"),
               kBase + "/states/0/transitions/0/destinationStateMachine", "no state machine \"Locomotoin\"");
}
TEST(Validation, DestinationStateMachineWithoutStates) {
  Json j = demo_json();
  j[Json::json_pointer(kBase + "/stateMachines")].push_back(Json{{"name", "Empty"}});
  j = with(j, kBase + "/states/0/transitions/0/destinationStateMachine", "Empty");
  expect_error(j, kBase + "/states/0/transitions/0/destinationStateMachine", "has no states to enter");
}
TEST(Validation, EmptyDestinationPath) {
  expect_error(with(demo_json(), kSprint + "/transitions/0/destinationState", ""), kSprint + "/transitions/0/destinationState",
               "empty destination");
}
TEST(Validation, AnyStateTransitionCannotGoToExit) {
  Json j = demo_json();
  Json& t = j[Json::json_pointer(kBase + "/anyStateTransitions/0")];
  t.erase("destinationState");
  t["isExit"] = true;
  expect_error(j, kBase + "/anyStateTransitions/0/isExit", "cannot go to Exit");
}
TEST(Validation, EntryTransitionCannotGoToExit) {
  Json j = demo_json();
  Json& t = j[Json::json_pointer(kBase + "/entryTransitions/0")];
  t.erase("destinationState");
  t["isExit"] = true;
  expect_error(j, kBase + "/entryTransitions/0/isExit", "cannot go to Exit");
}
TEST(Validation, UnknownExitRoutingDestination) {
  expect_error(with(demo_json(), kBase + "/stateMachines/0/exitTransitions/0/destinationState", "Surv"),
               kBase + "/stateMachines/0/exitTransitions/0/destinationState", "no state \"Surv\"");
}
TEST(Validation, SM4_EntryIntoItsOwnMachineWarns) {
  Json j = demo_json();
  Json& t = j[Json::json_pointer(kBase + "/stateMachines/0/entryTransitions/0")];
  t.erase("destinationState");
  t["destinationStateMachine"] = "Locomotion";
  expect_warning(j, kBase + "/stateMachines/0/entryTransitions/0/destinationStateMachine", "(SM4)");
}
TEST(Validation, InvalidInterruptionSourceCode) {
  Controller c = parse(demo_json());
  c.layers[0].state_machine.states[0].transitions[0].interruption_source = static_cast<InterruptionSource>(7);
  expect_diag(c, Sev::kError, kBase + "/states/0/transitions/0/interruptionSource", "invalid interruption source");
}

// ---- machines and states ----
TEST(Validation, UnknownDefaultState) {
  expect_error(with(demo_json(), kBase + "/defaultState", "Locomotion/Idle"), kBase + "/defaultState",
               "default state \"Locomotion/Idle\" is not a state of this machine");
}
TEST(Validation, DefaultStateOfChildIsRelativeToIt) {
  expect_error(with(demo_json(), kBase + "/stateMachines/0/defaultState", "Locomotion/Move"),
               kBase + "/stateMachines/0/defaultState", "not a state of this machine");
}
TEST(Validation, MissingDefaultState) {
  expect_error(with(demo_json(), kBase + "/defaultState", ""), kBase + "/defaultState", "no default state");
}
TEST(Validation, EmptyStateName) {
  Controller c = parse(demo_json());
  c.layers[0].state_machine.states[1].name.clear();
  expect_diag(c, Sev::kError, kBase + "/states/1/name", "empty state name");
}
TEST(Validation, DuplicateStateNames) {
  expect_error(with(demo_json(), kBase + "/states/1/name", "Survey"), kBase + "/states/1/name", "duplicate state name \"Survey\"");
}
TEST(Validation, StateNameWithSlash) {
  expect_error(with(demo_json(), kBase + "/states/1/name", "Scrub/Fast"), kBase + "/states/1/name", "contains '/'");
}
TEST(Validation, StateAndMachineWithTheSameName) {
  expect_error(with(demo_json(), kBase + "/stateMachines/0/name", "Survey"), kBase + "/stateMachines/0/name", "ambiguous");
}
TEST(Validation, EmptyMachineNameInCode) {
  Controller c = parse(demo_json());
  c.layers[0].state_machine.machines[0].name.clear();
  expect_diag(c, Sev::kError, kBase + "/stateMachines/0/name", "empty state machine name");
}
TEST(Validation, T3_AnyStateOnChildMachineWarns) {
  Json j = demo_json();
  j[Json::json_pointer(kBase + "/stateMachines/0/anyStateTransitions")] =
      Json::array({Json{{"destinationState", "Survey"}, {"conditions", Json::array({Json{{"parameter", "alert"}, {"mode", "if"}}})}}});
  expect_warning(j, kBase + "/stateMachines/0/anyStateTransitions", "(T3)");
}
TEST(Validation, ExitRoutingForMissingChildInCode) {
  Controller c = parse(demo_json());
  c.layers[0].state_machine.exit_routing.resize(3);
  expect_diag(c, Sev::kError, kBase + "/stateMachines", "exit routing given for 3 child machines");
}

// ---- layers ----
TEST(Validation, EmptyLayerName) {
  expect_error(with(demo_json(), "/layers/1/name", ""), "/layers/1/name", "empty layer name");
}
TEST(Validation, DuplicateLayerName) {
  expect_error(with(demo_json(), "/layers/2/name", "Head"), "/layers/2/name", "duplicate layer name");
}
TEST(Validation, L2_LayerZeroWeightIsIgnoredWithAWarning) {
  expect_warning(with(demo_json(), "/layers/0/defaultWeight", 0.5), "/layers/0/defaultWeight", "(L2)");
}
TEST(Validation, LayerWeightOutsideUnitRangeWarns) {
  expect_warning(with(demo_json(), "/layers/1/defaultWeight", 2), "/layers/1/defaultWeight", "outside [0, 1]");
}
TEST(Validation, NonFiniteLayerWeight) {
  Controller c = parse(demo_json());
  c.layers[1].default_weight = NAN;
  expect_diag(c, Sev::kError, "/layers/1/defaultWeight", "not a finite number");
}
TEST(Validation, InvalidBlendingCode) {
  Controller c = parse(demo_json());
  c.layers[1].blending = static_cast<LayerBlending>(3);
  expect_diag(c, Sev::kError, "/layers/1/blending", "invalid blending mode");
}
TEST(Validation, L7_UnknownMaskJoint) {
  expect_error(with(demo_json(), "/layers/1/mask/joints/1", "b_Head"), "/layers/1/mask/joints/1", "unknown joint \"b_Head\"");
}
TEST(Validation, L7_MaskJointInObjectForm) {
  expect_error(with(demo_json(), "/layers/1/mask/joints/2/joint", "spine"), "/layers/1/mask/joints/2", "unknown joint \"spine\"");
}
TEST(Validation, L7_DuplicateMaskJoint) {
  expect_error(with(demo_json(), "/layers/1/mask/joints/1", "b_Neck_04"), "/layers/1/mask/joints/1", "listed twice");
}
TEST(Validation, L7_EmptyMaskJoint) {
  expect_error(with(demo_json(), "/layers/1/mask/joints/0", ""), "/layers/1/mask/joints/0", "empty joint name");
}
TEST(Validation, L7_MaskWeights) {
  expect_warning(with(demo_json(), "/layers/1/mask/joints/2/weight", 1.5), "/layers/1/mask/joints/2", "outside [0, 1]");
  Controller c = parse(demo_json());
  c.layers[1].mask->joints[2].weight = NAN;
  c.layers[1].mask->default_weight = INFINITY;
  expect_diag(c, Sev::kError, "/layers/1/mask/joints/2", "not a finite number");
  expect_diag(c, Sev::kError, "/layers/1/mask/defaultWeight", "not a finite number");
}
TEST(Validation, LayerWithoutStatesWarns) {
  expect_warning(with(demo_json(), "/layers/1/stateMachine", Json::object()), "/layers/1/stateMachine", "no states");
}
TEST(Validation, NoLayersWarns) {
  Controller c = parse(demo_json());
  c.layers.clear();
  expect_diag(c, Sev::kWarning, "/layers", "no layers");
}

// ---- synced layers (L8, L9) ----
TEST(Validation, L8_SyncedLayerIndexOutOfRange) {
  expect_error(with(demo_json(), "/layers/2/syncedLayerIndex", 3), "/layers/2/syncedLayerIndex", "out of range");
}
TEST(Validation, L8_SyncedLayerIndexNegative) {
  Controller c = parse(demo_json());
  c.layers[2].synced_layer_index = -2;
  expect_diag(c, Sev::kError, "/layers/2/syncedLayerIndex", "out of range");
}
TEST(Validation, L8_SyncedToItself) {
  expect_error(with(demo_json(), "/layers/2/syncedLayerIndex", 2), "/layers/2/syncedLayerIndex", "synced to itself");
}
TEST(Validation, L8_SyncedToASyncedLayer) {
  Json j = demo_json();
  Json extra = j["layers"][2];
  extra["name"] = "Tail2";
  extra["syncedLayerIndex"] = 2;
  j["layers"].push_back(extra);
  expect_error(j, "/layers/3/syncedLayerIndex", "is itself a synced layer");
}
TEST(Validation, L8_LayerZeroCannotBeSynced) {
  Controller c = parse(demo_json());
  c.layers[0].synced_layer_index = 1;
  expect_diag(c, Sev::kError, "/layers/0/syncedLayerIndex", "layer 0 cannot be a synced layer");
}
TEST(Validation, L8_SyncedMotionForUnknownState) {
  expect_error(with(demo_json(), "/layers/2/syncedMotions/1/state", "Locomotion"), "/layers/2/syncedMotions/1/state",
               "no state \"Locomotion\" in the state machine of layer 0");
}
TEST(Validation, L8_TwoOverridesForOneState) {
  expect_error(with(demo_json(), "/layers/2/syncedMotions/1/state", "Locomotion/Move"), "/layers/2/syncedMotions/1/state",
               "second motion override");
}
TEST(Validation, L8_SyncedMotionsOnUnsyncedLayer) {
  Json j = demo_json();
  j["layers"][1]["syncedMotions"] = Json::array({Json{{"state", "Look"}, {"clip", "Walk"}}});
  expect_error(j, "/layers/1/syncedMotions", "need a synced layer");
}
TEST(Validation, L9_AffectsTimingOnUnsyncedLayerWarns) {
  expect_warning(with(demo_json(), "/layers/1/syncedLayerAffectsTiming", true), "/layers/1/syncedLayerAffectsTiming", "not synced");
}

TEST(Validation, EveryProblemIsReportedNotJustTheFirst) {
  Json j = with(demo_json(), kSprint + "/clip", "X");
  j = with(j, "/layers/1/mask/joints/0", "Y");
  j = with(j, kBase + "/defaultState", "Z");
  Diagnostics diag;
  EXPECT_FALSE(validate_controller(parse(j), fox_rig(), kFile, diag));
  EXPECT_EQ(diag.error_count(), 3u) << diag.to_string();
}

}  // namespace
}  // namespace posecast
