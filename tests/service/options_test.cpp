// posecastd configuration (--config YAML / JSON) and rig folder loading (LoadRig's paths).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "service/engine.h"
#include "service/options.h"

namespace posecast::test {
namespace {

std::string write_temp(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::temp_directory_path() / ("posecast-" + std::to_string(::getpid()) + "-" + name);
  std::ofstream(p) << text;
  return p.string();
}

TEST(ServiceOptions, YamlAndJsonConfigsSetTheSameKeys) {
  service::ServiceOptions y, j;
  std::string error;
  ASSERT_TRUE(service::load_config(write_temp("c.yaml", "listen: \"127.0.0.1:1234\"\ntick_hz: 60\ndemo: 5\nbackend: cpu\n"), y, error)) << error;
  ASSERT_TRUE(service::load_config(write_temp("c.json", R"({"listen": "127.0.0.1:1234", "tick_hz": 60, "demo": 5})"), j, error)) << error;
  for (const auto* o : {&y, &j}) {
    EXPECT_EQ(o->listen, "127.0.0.1:1234");
    EXPECT_EQ(o->tick_hz, 60.0);
    EXPECT_EQ(o->demo_units, 5u);
  }
}

// deploy/posecastd.yaml documents every key at its default: loaded over options that differ in
// every field, it must give back exactly the built-in defaults.
TEST(ServiceOptions, DeployExampleConfigHoldsTheDefaults) {
  service::ServiceOptions o;
  o.listen = "x:1";
  o.rigs = "r";
  o.tick_hz = 7;
  o.backend = "vulkan";
  o.device = "d";
  o.threads = 3;
  o.demo_units = 5;
  o.demo_rig = "f";
  o.max_message_bytes = 2048;
  o.max_units_per_request = 9;
  o.max_subscribers = 9;
  o.max_event_streams = 9;
  o.history_seconds = 9;
  o.gpu_readback = "all";
  o.cpu_poses = "streamed";
  o.gpu_fence_poll_us = 7;
  std::string error;
  ASSERT_TRUE(service::load_config(std::string(POSECAST_SOURCE_DIR) + "/deploy/posecastd.yaml", o, error)) << error;
  const service::ServiceOptions d;
  EXPECT_EQ(o.listen, d.listen);
  EXPECT_EQ(o.rigs, d.rigs);
  EXPECT_EQ(o.tick_hz, d.tick_hz);
  EXPECT_EQ(o.backend, d.backend);
  EXPECT_EQ(o.device, d.device);
  EXPECT_EQ(o.threads, d.threads);
  EXPECT_EQ(o.demo_units, d.demo_units);
  EXPECT_EQ(o.demo_rig, d.demo_rig);
  EXPECT_EQ(o.max_message_bytes, d.max_message_bytes);
  EXPECT_EQ(o.max_units_per_request, d.max_units_per_request);
  EXPECT_EQ(o.max_subscribers, d.max_subscribers);
  EXPECT_EQ(o.max_event_streams, d.max_event_streams);
  EXPECT_EQ(o.history_seconds, d.history_seconds);
  EXPECT_EQ(o.gpu_readback, d.gpu_readback);
  EXPECT_EQ(o.cpu_poses, d.cpu_poses);
  EXPECT_EQ(o.gpu_fence_poll_us, d.gpu_fence_poll_us);
  EXPECT_TRUE(service::validate_options(o, error)) << error;
}

TEST(ServiceOptions, BadConfigsNameTheKeyAndChangeNothing) {
  service::ServiceOptions o;
  o.tick_hz = 42;
  std::string error;
  EXPECT_FALSE(service::load_config(write_temp("bad1.json", R"({"tick_hz": 60, "tick_rate": 5})"), o, error));
  EXPECT_NE(error.find("tick_rate: unknown option"), std::string::npos) << error;
  EXPECT_FALSE(service::load_config(write_temp("bad2.yaml", "tick_hz: fast\n"), o, error));
  EXPECT_NE(error.find("tick_hz"), std::string::npos) << error;
  EXPECT_FALSE(service::load_config(write_temp("bad3.yaml", "demo: 2.5\n"), o, error));
  EXPECT_NE(error.find("demo: expected an integer"), std::string::npos) << error;
  EXPECT_FALSE(service::load_config("/nonexistent.yaml", o, error));
  EXPECT_EQ(o.tick_hz, 42.0);
  service::ServiceOptions v;
  v.backend = "metal";
  EXPECT_FALSE(service::validate_options(v, error));
  EXPECT_NE(error.find("--backend"), std::string::npos);
  service::ServiceOptions g;
  g.gpu_readback = "some";
  EXPECT_FALSE(service::validate_options(g, error));
  EXPECT_NE(error.find("--gpu-readback: must be streamed or all"), std::string::npos) << error;
  ASSERT_TRUE(service::load_config(write_temp("g.yaml", "gpu_readback: all\n"), g, error)) << error;
  EXPECT_EQ(g.gpu_readback, "all");
  EXPECT_TRUE(service::validate_options(g, error)) << error;
  service::ServiceOptions c;
  c.cpu_poses = "read";
  EXPECT_FALSE(service::validate_options(c, error));
  EXPECT_NE(error.find("--cpu-poses: must be streamed or all, not \"read\""), std::string::npos) << error;
  ASSERT_TRUE(service::load_config(write_temp("c.json", R"({"cpu_poses": "streamed"})"), c, error)) << error;
  EXPECT_EQ(c.cpu_poses, "streamed");
  EXPECT_TRUE(service::validate_options(c, error)) << error;
  service::ServiceOptions f;
  f.gpu_fence_poll_us = -2;
  EXPECT_FALSE(service::validate_options(f, error));
  EXPECT_NE(error.find("--gpu-fence-poll-us: must be in [-1, 100000]"), std::string::npos) << error;
  EXPECT_FALSE(service::load_config(write_temp("f.yaml", "gpu_fence_poll_us: 200000\n"), f, error));
  EXPECT_NE(error.find("gpu_fence_poll_us: expected a number in [-1, 100000]"), std::string::npos) << error;
  EXPECT_EQ(f.gpu_fence_poll_us, -2) << "a rejected file changes nothing";
  ASSERT_TRUE(service::load_config(write_temp("f.json", R"({"gpu_fence_poll_us": 0})"), f, error)) << error;
  EXPECT_EQ(f.gpu_fence_poll_us, 0);
  EXPECT_TRUE(service::validate_options(f, error)) << error;
  // The command line gets the config file's ranges (a history of 1e30 s would not fit memory).
  service::ServiceOptions h;
  h.history_seconds = 1e30;
  EXPECT_FALSE(service::validate_options(h, error));
  EXPECT_NE(error.find("--history-seconds: must be in [0, 3600]"), std::string::npos) << error;
  h.history_seconds = 3600.0;
  EXPECT_TRUE(service::validate_options(h, error)) << error;
  h.threads = 100000;
  EXPECT_FALSE(service::validate_options(h, error));
  EXPECT_NE(error.find("--threads: must be in [0, 1024]"), std::string::npos) << error;
}

TEST(ServiceRigs, FolderLoadsEveryManifestAllOrNothing) {
  std::vector<service::PreparedRig> rigs;
  const service::Status s = service::prepare_rigs(std::string(POSECAST_SOURCE_DIR) + "/assets/fox", "", 0.0f, rigs);
  ASSERT_TRUE(s.ok()) << s.message;
  ASSERT_EQ(rigs.size(), 2u);
  EXPECT_EQ(rigs[0].name, "fox-layers");
  EXPECT_EQ(rigs[1].name, "fox");
  EXPECT_FLOAT_EQ(rigs[1].metres_per_unit, 0.01f);
  // Relative paths resolve against the rigs folder.
  std::vector<service::PreparedRig> one;
  ASSERT_TRUE(service::prepare_rigs("rig.json", std::string(POSECAST_SOURCE_DIR) + "/assets/fox", 2.0f, one).ok());
  EXPECT_FLOAT_EQ(one.at(0).metres_per_unit, 2.0f);
}

// Issue 5: --rigs accepts a folder that holds a Unity .controller directly (with the glTF that
// gives the skeleton and stand-in clips beside it).
TEST(ServiceRigs, UnityControllerFolderLoadsAsARig) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("posecast-unity-rigs-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "slime");
  const std::string unity = std::string(POSECAST_SHARED_DIR) + "/assets/unity/open-project-1/";
  for (const char* f : {"SlimeCritter.controller", "SlimeCritter.controller.meta"})
    fs::copy_file(unity + f, dir / "slime" / f);
  for (const char* f : {"Fox.gltf", "Fox.bin"})
    fs::copy_file(std::string(POSECAST_SOURCE_DIR) + "/assets/fox/" + f, dir / "slime" / f);
  std::vector<service::PreparedRig> rigs;
  const service::Status s = service::prepare_rigs(dir.string(), "", 0.0f, rigs);
  fs::remove_all(dir);
  ASSERT_TRUE(s.ok()) << s.message;
  ASSERT_EQ(rigs.size(), 1u);
  EXPECT_EQ(rigs[0].name, "SlimeCritter");
  EXPECT_EQ(rigs[0].baked->joint_count(), 24u);
  EXPECT_FALSE(rigs[0].baked->parameters.empty());
}

TEST(ServiceRigs, UnityFolderWithoutSkeletonIsAClearError) {
  std::vector<service::PreparedRig> rigs;
  const service::Status s = service::prepare_rigs(std::string(POSECAST_SHARED_DIR) + "/assets/unity/open-project-1", "", 0.0f, rigs);
  EXPECT_EQ(s.code, service::kFailedPrecondition);
  EXPECT_NE(s.message.find(".controller"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("no .gltf"), std::string::npos) << s.message;
  EXPECT_TRUE(rigs.empty());
}

}  // namespace
}  // namespace posecast::test
