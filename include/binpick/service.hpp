#pragma once
/// \file service.hpp
/// The pieces of `binpick run` around the cell: the HTTP status endpoint (cpp-httplib, on
/// loopback) and the systemd notifications (no-ops when built without libsystemd or when not
/// started by systemd).

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace binpick {

/// GET /healthz (200 "ok" or 503 with the reason), /status (JSON), /metrics (Prometheus text).
/// Serves on its own threads, so it answers while the graph is busy.
class StatusServer {
 public:
  struct Handlers {
    std::function<std::string()> status_json;
    std::function<std::string()> metrics_text;
    /// "" when healthy, else the reason (503).
    std::function<std::string()> health;
  };
  explicit StatusServer(Handlers handlers);
  ~StatusServer();
  StatusServer(const StatusServer&) = delete;
  StatusServer& operator=(const StatusServer&) = delete;

  /// Binds `address:port` (0 = any free port) and starts serving. Returns the bound port.
  /// Throws std::runtime_error naming the address when it cannot bind.
  int start(const std::string& address, int port);
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// systemd's notify protocol (sd_notify(3)).
namespace systemd {
/// True when this build has libsystemd.
bool compiledIn();
/// READY=1 with a STATUS= line.
void ready(const std::string& status);
/// STOPPING=1.
void stopping();
/// WATCHDOG=1.
void watchdog();
/// STATUS=...
void status(const std::string& status);
/// The watchdog period systemd expects (WatchdogSec), when it set one for this process.
std::optional<std::chrono::microseconds> watchdogPeriod();
}  // namespace systemd

}  // namespace binpick
