// posecast validate <rig manifest>: loads a rig package (skeleton, clips, controller) with every
// check of load_rig, bakes it as posecastd's LoadRig does, prints every error and warning, and
// exits 1 if there was any error. OK here means the server accepts the rig.
#include <iostream>

#include "commands.h"
#include "core/bake/baked_rig.h"
#include "core/import/rig_loader.h"

namespace posecast::tool {

namespace {

std::size_t count_states(const StateMachine& m) {
  std::size_t n = m.states.size();
  for (const auto& c : m.machines) n += count_states(c);
  return n;
}

int run_validate(const std::string& manifest) {
  Rig rig;
  Diagnostics diag;
  // A manifest, or a .controller beside a glTF; then the bake, whose few checks of their own
  // (K5 weights, sizes the baked layout cannot hold) the server applies too.
  const bool ok = load_rig_source(manifest, rig, diag) && bake_rig(rig, diag) != nullptr;
  for (const auto& d : diag.all()) {
    (d.severity == Diagnostic::Severity::kError ? std::cerr : std::cout) << d.to_string() << '\n';
  }
  if (!ok) {
    std::cerr << manifest << ": FAILED: " << diag.error_count() << " error(s), " << diag.warning_count()
              << " warning(s)\n";
    return 1;
  }
  std::size_t states = 0;
  for (const auto& l : rig.controller.layers) states += count_states(l.state_machine);
  std::cout << manifest << ": OK: rig \"" << rig.name << "\": " << rig.skeleton.joint_count() << " joints, "
            << rig.clips.size() << " clips, " << rig.controller.parameters.size() << " parameters, "
            << rig.controller.layers.size() << " layers, " << states << " states, " << diag.warning_count()
            << " warning(s)\n";
  return 0;
}

}  // namespace

void add_validate_command(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand("validate", "Load a rig package and print every error and warning");
  auto manifest = std::make_shared<std::string>();
  cmd->add_option("manifest", *manifest, "The rig manifest (rig.json)")->required();
  cmd->callback([manifest, &exit_code]() { exit_code = run_validate(*manifest); });
}

}  // namespace posecast::tool
