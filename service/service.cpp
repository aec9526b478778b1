/// \file service.cpp
/// HTTP status endpoint (with the status page of status_page.cpp) and systemd notifications.

#include "service/service.hpp"

#include <arpa/inet.h>
#include <microhttpd.h>
#include <netdb.h>
#include <sys/resource.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <mutex>
#include <stdexcept>

#if BINPICK_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

namespace binpick {

void check(const ServiceConfig& c) {
  if (c.port >= 0 && !c.expose && !isLoopbackAddress(c.bind))
    throw KeyError("bind", "'" + c.bind +
                               "' serves beyond this PC; the status page has no login, so set "
                               "service.expose: true to mean it, or bind 127.0.0.1");
  checkNotAbove(c.max_clients_per_address, c.max_clients, "max_clients_per_address",
                "service.max_clients");
}

bool isLoopbackAddress(const std::string& a) {
  if (a == "localhost" || a == "localhost.") return true;
  in_addr v4{};
  if (inet_pton(AF_INET, a.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  if (inet_pton(AF_INET6, a.c_str(), &v6) == 1) {
    if (IN6_IS_ADDR_LOOPBACK(&v6)) return true;
    return IN6_IS_ADDR_V4MAPPED(&v6) && v6.s6_addr[12] == 127;
  }
  return false;
}

namespace {

/// One reply: status, content type, body, extra header.
struct Reply {
  unsigned status = 200;
  std::string type = "text/plain";
  std::string body;
  bool no_store = false;
};

/// The socket address `address:port` resolves to (numeric first, then the resolver).
sockaddr_storage resolve(const std::string& address, int port, socklen_t& len) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const std::string service = std::to_string(port);
  const int rc = getaddrinfo(address.c_str(), service.c_str(), &hints, &found);
  if (rc != 0 || !found)
    throw std::runtime_error("status endpoint: cannot resolve service.bind '" + address +
                             "': " + gai_strerror(rc));
  sockaddr_storage out{};
  std::memcpy(&out, found->ai_addr, found->ai_addrlen);
  len = found->ai_addrlen;
  freeaddrinfo(found);
  return out;
}

}  // namespace

struct StatusServer::Impl {
  Handlers handlers;
  MHD_Daemon* daemon = nullptr;
  std::mutex log_mutex;
  std::string last_error;  // libmicrohttpd's last message, for the bind error

  Reply route(const std::string& url) const {
    const Handlers& h = handlers;
    Reply r;
    if (url == "/healthz") {
      const std::string why = h.health ? h.health() : "";
      r.status = why.empty() ? 200 : 503;
      r.body = why.empty() ? "ok\n" : why + "\n";
    } else if (url == "/status") {
      r.type = "application/json";
      r.body = h.status_json ? h.status_json() : "{}";
    } else if (url == "/metrics") {
      r.type = "text/plain; version=0.0.4";
      r.body = h.metrics_text ? h.metrics_text() : "";
    } else if (url == "/") {
      r.type = "text/html; charset=utf-8";
      r.body = statusPageHtml();
    } else if (url == "/history.json") {
      r.type = "application/json";
      r.no_store = true;
      r.body = h.history_json ? h.history_json() : "{}";
    } else if (url == "/frame.png") {
      r.no_store = true;
      r.body = h.frame_png ? h.frame_png() : "";
      if (r.body.empty()) {
        r.status = 404;
        r.body = "no frame yet\n";
      } else {
        r.type = "image/png";
      }
    } else {
      r.status = 404;
      r.body = "not found\n";
    }
    return r;
  }

  static MHD_Result answer(void* cls, MHD_Connection* connection, const char* url,
                           const char* method, const char* /*version*/, const char* /*upload_data*/,
                           std::size_t* upload_data_size, void** /*con_cls*/) {
    const auto* self = static_cast<const Impl*>(cls);
    const bool head = std::strcmp(method, MHD_HTTP_METHOD_HEAD) == 0;
    Reply r;
    if (!head && std::strcmp(method, MHD_HTTP_METHOD_GET) != 0) {
      r.status = MHD_HTTP_METHOD_NOT_ALLOWED;
      r.body = "only GET and HEAD\n";
    } else if (*upload_data_size != 0) {
      r.status = MHD_HTTP_BAD_REQUEST;
      r.body = "a GET has no body\n";
    } else {
      try {
        r = self->route(url);
      } catch (const std::exception& e) {  // a handler's failure is the client's 500, not ours
        r = Reply{500, "text/plain", std::string("internal error: ") + e.what() + "\n"};
      }
    }
    MHD_Response* res = MHD_create_response_from_buffer(
        r.body.size(), const_cast<char*>(r.body.data()), MHD_RESPMEM_MUST_COPY);
    if (!res) return MHD_NO;  // out of memory: libmicrohttpd closes the connection
    MHD_add_response_header(res, MHD_HTTP_HEADER_CONTENT_TYPE, r.type.c_str());
    if (r.no_store) MHD_add_response_header(res, MHD_HTTP_HEADER_CACHE_CONTROL, "no-store");
    if (r.status == MHD_HTTP_METHOD_NOT_ALLOWED)
      MHD_add_response_header(res, MHD_HTTP_HEADER_ALLOW, "GET, HEAD");
    const MHD_Result queued = MHD_queue_response(connection, r.status, res);
    MHD_destroy_response(res);
    return queued;
  }

  static void log(void* cls, const char* fmt, va_list ap) {
    auto* self = static_cast<Impl*>(cls);
    char buf[512];
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    std::lock_guard<std::mutex> lock(self->log_mutex);
    self->last_error = buf;
    while (!self->last_error.empty() &&
           (self->last_error.back() == '\n' || self->last_error.back() == '\r'))
      self->last_error.pop_back();
  }
};

StatusServer::StatusServer(Handlers handlers) : impl_(std::make_unique<Impl>()) {
  impl_->handlers = std::move(handlers);
}

StatusServer::~StatusServer() { stop(); }

int StatusServer::start(const ServiceConfig& c) {
  if (impl_->daemon) throw std::logic_error("status endpoint: started twice");
  const std::string where = c.bind + ":" + std::to_string(c.port);
  // Each held connection is a descriptor: make room for max_clients beside the cell's own.
  rlimit fds{};
  const rlim_t want = static_cast<rlim_t>(c.max_clients) + 256;
  if (getrlimit(RLIMIT_NOFILE, &fds) == 0 && fds.rlim_cur < want) {
    fds.rlim_cur = std::min(want, fds.rlim_max);
    setrlimit(RLIMIT_NOFILE, &fds);
    if (fds.rlim_cur < want)
      throw std::runtime_error("status endpoint: service.max_clients " +
                               std::to_string(c.max_clients) + " needs " + std::to_string(want) +
                               " file descriptors, the hard limit is " +
                               std::to_string(fds.rlim_max));
  }
  socklen_t len = 0;
  const sockaddr_storage addr = resolve(c.bind, c.port, len);
  unsigned flags = MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_EPOLL | MHD_USE_ERROR_LOG;
  if (addr.ss_family == AF_INET6) flags |= MHD_USE_IPv6;
  // Two event threads: a slow handler (the frame's picture) holds up only the clients of one.
  impl_->daemon = MHD_start_daemon(
      flags, static_cast<std::uint16_t>(c.port), nullptr, nullptr, &Impl::answer, impl_.get(),
      MHD_OPTION_SOCK_ADDR, reinterpret_cast<const sockaddr*>(&addr),  //
      MHD_OPTION_THREAD_POOL_SIZE, 2u,                                 //
      MHD_OPTION_CONNECTION_TIMEOUT, static_cast<unsigned>(c.client_timeout_s),
      MHD_OPTION_CONNECTION_LIMIT, static_cast<unsigned>(c.max_clients),
      MHD_OPTION_PER_IP_CONNECTION_LIMIT, static_cast<unsigned>(c.max_clients_per_address),
      // A connection's memory pool: above 32 KiB libmicrohttpd maps it (mmap) instead of taking
      // it from malloc, so a burst of clients leaves no fragmented heap behind when they go.
      MHD_OPTION_CONNECTION_MEMORY_LIMIT, static_cast<std::size_t>(64 * 1024),
      MHD_OPTION_LISTEN_BACKLOG_SIZE, 128u,                                     //
      MHD_OPTION_EXTERNAL_LOGGER, &Impl::log, static_cast<void*>(impl_.get()),  //
      MHD_OPTION_END);
  if (!impl_->daemon) {
    std::string why;
    {
      std::lock_guard<std::mutex> lock(impl_->log_mutex);
      why = impl_->last_error.empty() ? std::strerror(errno) : impl_->last_error;
    }
    throw std::runtime_error("status endpoint: cannot bind " + where + ": " + why +
                             " (service.port, service.bind)");
  }
  const MHD_DaemonInfo* info = MHD_get_daemon_info(impl_->daemon, MHD_DAEMON_INFO_BIND_PORT);
  return info && info->port ? info->port : c.port;
}

void StatusServer::stop() {
  if (!impl_ || !impl_->daemon) return;
  MHD_stop_daemon(impl_->daemon);
  impl_->daemon = nullptr;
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
