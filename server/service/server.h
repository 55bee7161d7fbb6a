// posecastd's gRPC server: the Control and Stream services, health and reflection, over an
// Engine. Start it in-process (tests) or from the daemon's main. No generated headers here.
#pragma once

#include <memory>
#include <string>

#include "service/options.h"

namespace posecast::service {

class Engine;

class Server {
 public:
  // Loads --rigs and the demo, starts the tick thread and listens on options.listen (port 0:
  // an ephemeral port, see port()). On failure returns null and a message in `error`.
  static std::unique_ptr<Server> start(const ServiceOptions& options, std::string& error);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  int port() const;
  std::string address() const;  // "127.0.0.1:<port>"-style address clients can dial
  // Graceful: health NOT_SERVING, streams end with UNAVAILABLE, in-flight calls get a short
  // deadline, the tick thread stops. Idempotent; also run by the destructor.
  void shutdown();
  Engine& engine();

  struct Impl;

 private:
  explicit Server(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace posecast::service
