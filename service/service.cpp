/// \file service.cpp
/// HTTP status endpoint (with the status page of status_page.cpp) and systemd notifications.

#include "service/service.hpp"

#include <httplib.h>

#include <stdexcept>
#include <thread>

#if BINPICK_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

namespace binpick {

struct StatusServer::Impl {
  Handlers handlers;
  httplib::Server server;
  std::thread thread;
};

StatusServer::StatusServer(Handlers handlers) : impl_(std::make_unique<Impl>()) {
  impl_->handlers = std::move(handlers);
  auto& h = impl_->handlers;
  auto& s = impl_->server;
  s.Get("/healthz", [&h](const httplib::Request&, httplib::Response& res) {
    const std::string why = h.health ? h.health() : "";
    res.status = why.empty() ? 200 : 503;
    res.set_content(why.empty() ? "ok\n" : why + "\n", "text/plain");
  });
  s.Get("/status", [&h](const httplib::Request&, httplib::Response& res) {
    res.set_content(h.status_json ? h.status_json() : "{}", "application/json");
  });
  s.Get("/metrics", [&h](const httplib::Request&, httplib::Response& res) {
    res.set_content(h.metrics_text ? h.metrics_text() : "", "text/plain; version=0.0.4");
  });
  s.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(statusPageHtml(), "text/html; charset=utf-8");
  });
  s.Get("/history.json", [&h](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_content(h.history_json ? h.history_json() : "{}", "application/json");
  });
  s.Get("/frame.png", [&h](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    const std::string png = h.frame_png ? h.frame_png() : "";
    if (png.empty()) {
      res.status = 404;
      res.set_content("no frame yet\n", "text/plain");
      return;
    }
    res.set_content(png, "image/png");
  });
}

StatusServer::~StatusServer() { stop(); }

int StatusServer::start(const std::string& address, int port) {
  auto& s = impl_->server;
  int bound = port;
  if (port == 0) {
    bound = s.bind_to_any_port(address);
  } else if (!s.bind_to_port(address, port)) {
    bound = -1;
  }
  if (bound <= 0)
    throw std::runtime_error("status endpoint: cannot bind " + address + ":" +
                             std::to_string(port) + " (service.port, service.bind)");
  impl_->thread = std::thread([&s] { s.listen_after_bind(); });
  return bound;
}

void StatusServer::stop() {
  if (!impl_) return;
  impl_->server.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

namespace systemd {
#if BINPICK_HAVE_SYSTEMD
bool compiledIn() { return true; }
void ready(const std::string& st) { sd_notify(0, ("READY=1\nSTATUS=" + st).c_str()); }
void stopping() { sd_notify(0, "STOPPING=1"); }
void watchdog() { sd_notify(0, "WATCHDOG=1"); }
void status(const std::string& st) { sd_notify(0, ("STATUS=" + st).c_str()); }
std::optional<std::chrono::microseconds> watchdogPeriod() {
  uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0 && usec > 0)
    return std::chrono::microseconds(static_cast<long long>(usec));
  return std::nullopt;
}
#else
bool compiledIn() { return false; }
void ready(const std::string&) {}
void stopping() {}
void watchdog() {}
void status(const std::string&) {}
std::optional<std::chrono::microseconds> watchdogPeriod() { return std::nullopt; }
#endif
}  // namespace systemd

}  // namespace binpick
