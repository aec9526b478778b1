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

/// GET /healthz (200 "ok" or 503 with the reason), /status (JSON), /metrics (Prometheus text),
/// / (the status page: HTML, CSS and JS embedded in the binary, no external asset),
/// /history.json (recent cycle and stage times, plotted by the page) and /frame.png (the last
/// frame with its detections). Serves on its own threads, so it answers while the graph is busy.
class StatusServer {
 public:
  struct Handlers {
    std::function<std::string()> status_json;
    std::function<std::string()> metrics_text;
    /// "" when healthy, else the reason (503).
    std::function<std::string()> health;
    /// JSON for the page's plots; absent: "{}".
    std::function<std::string()> history_json;
    /// PNG bytes of the last frame's picture; empty (or absent): 404, no frame yet.
    std::function<std::string()> frame_png;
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

/// The status page served at `/`: one self-contained HTML document (inline CSS and JS that
/// polls /status and /history.json every second and reloads /frame.png).
const char* statusPageHtml();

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
