// The controller JSON format (docs/controller-format.md, schema in docs/controller.schema.json).
#pragma once

#include <string>

#include "core/asset/controller.h"
#include "core/base/diagnostics.h"

namespace posecast {

// Parses `text` (named `file` in messages). On error `out` is untouched; every error names the
// JSON pointer of the offending value.
bool parse_controller_json(const std::string& text, const std::string& file, Controller& out,
                           Diagnostics& diag);
bool load_controller_json(const std::string& path, Controller& out, Diagnostics& diag);
std::string controller_to_json(const Controller& c);  // round-trips through parse_controller_json

}  // namespace posecast
