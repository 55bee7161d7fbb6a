#include "core/asset/controller.h"

namespace posecast {

int Controller::find_parameter(const std::string& parameter_name) const {
  for (std::size_t i = 0; i < parameters.size(); ++i) {
    if (parameters[i].name == parameter_name) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace posecast
