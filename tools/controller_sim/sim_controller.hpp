// sim_controller.hpp - pieces of binpick-controller-sim shared with the tests: the initial
// controller state (taught poses) and the HSES UDP server thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>

namespace binpick::sim {

// The taught variables a cell would have: P503 (cartesian template: robot frame, tool 1,
// figure 0), P504 place and P505 out-of-view pose. Call after mpHostReset().
void seed_controller_state();

class HsesServer {
 public:
  HsesServer() = default;
  ~HsesServer() { stop(); }
  HsesServer(const HsesServer&) = delete;
  HsesServer& operator=(const HsesServer&) = delete;

  // Binds UDP addr:port (port 0 = ephemeral) and starts answering. False on failure.
  bool start(const std::string& addr, std::uint16_t port);
  void stop();
  std::uint16_t port() const { return port_; }
  std::uint64_t answered() const { return answered_.load(); }

 private:
  void run();
  int fd_ = -1;
  std::uint16_t port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> answered_{0};
  std::thread thread_;
};

}  // namespace binpick::sim
