// Paths the tests read from: the shared assets beside the checkout and the repo's own data.
#pragma once

#include <string>

namespace posecast::test {

inline std::string shared_path(const std::string& rel) { return std::string(POSECAST_SHARED_DIR) + "/" + rel; }
inline std::string source_path(const std::string& rel) { return std::string(POSECAST_SOURCE_DIR) + "/" + rel; }
inline std::string data_path(const std::string& rel) { return std::string(POSECAST_TEST_DATA_DIR) + "/" + rel; }

}  // namespace posecast::test
