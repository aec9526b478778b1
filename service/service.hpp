#pragma once
/// \file service.hpp
/// The pieces of `binpick run` around the cell: the HTTP status endpoint (GNU libmicrohttpd, on
/// loopback unless exposed) and the systemd notifications (no-ops when built without libsystemd
/// or when not started by systemd).

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "core/describe.hpp"

namespace binpick {

/// The service around the cell: where the status endpoint listens and how it keeps clients from
/// starving it. The server multiplexes every connection on one event loop (epoll), so a client
/// that is slow to send its request holds a connection slot, never a thread; the slots are
/// bounded per client address and in all, and a connection that sends nothing for
/// `client_timeout_s` is closed.
struct ServiceConfig {
  int port = 8090;
  std::string bind = "127.0.0.1";
  bool expose = false;
  int client_timeout_s = 2;
  int max_clients = 512;
  int max_clients_per_address = 16;
  double stop_timeout_ms = 1500;
  bool log_cycles = true;
};
template <class V>
void describe(V& v, ServiceConfig& c) {
  BINPICK_KEY(v, c, port, "", Range{-1, 65535},
              "HTTP port of the status page (/) and of /healthz, /status, /metrics; 0 = any free; "
              "-1 = off");
  BINPICK_KEY(v, c, bind, "", Address{},
              "address of the status page and endpoints: 127.0.0.1 or ::1 = this PC only; any "
              "other address (0.0.0.0 = every interface) needs expose: true");
  BINPICK_KEY(v, c, expose, "", Any{},
              "true: serve beyond this PC (bind is not a loopback address); the page has no "
              "login, so anyone on that network reads the cell's status and pictures");
  BINPICK_KEY(v, c, client_timeout_s, "s", Range{1, 600},
              "close a client connection that sends nothing for this long (idle keep-alive or a "
              "request that stalls)");
  BINPICK_KEY(v, c, max_clients, "", Range{1, 100000},
              "connections held at once, from all addresses; more are refused at accept");
  BINPICK_KEY(v, c, max_clients_per_address, "", Range{1, 100000},
              "connections held at once from one client address (a browser opens about 6)");
  BINPICK_KEY(v, c, stop_timeout_ms, "ms", Range{1, 600000},
              "on SIGTERM/SIGINT wait this long for the current pick before aborting it");
  BINPICK_KEY(v, c, log_cycles, "", Any{}, "log one line per cycle to stderr");
}
/// Rules: a bind beyond loopback needs `expose`; the per-address limit fits in the total.
void check(const ServiceConfig& c);

/// Whether `address` (a numeric IPv4/IPv6 address or a host name) names this PC only: 127.0.0.0/8,
/// ::1, an IPv4-mapped 127.x, or "localhost". Names are not resolved.
bool isLoopbackAddress(const std::string& address);

/// GET /healthz (200 "ok" or 503 with the reason), /status (JSON), /metrics (Prometheus text),
/// / (the status page: HTML, CSS and JS embedded in the binary, no external asset),
/// /history.json (recent cycle and stage times, plotted by the page) and /frame.png (the last
/// frame with its detections); HEAD too; other methods 405. Serves on its own threads, so it
/// answers while the graph is busy. The handlers run on the server's event threads: they must
/// return quickly (copy what the cell holds, never wait for the graph).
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

  /// Binds `config.bind:config.port` (0 = any free port) and starts serving with the config's
  /// client limits; raises the soft descriptor limit (RLIMIT_NOFILE) to hold max_clients. Returns
  /// the bound port. Throws std::runtime_error naming the address and the keys when it cannot
  /// bind or resolve.
  int start(const ServiceConfig& config);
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
