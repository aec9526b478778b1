#include "robot_link/hses_link.hpp"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include "robot_link/pose_check.hpp"

namespace binpick {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

// ============================================================================ HsesClient

HsesClient::HsesClient(std::string host, int port, int timeout_ms, int retries)
    : host_(std::move(host)),
      port_(port),
      timeout_ms_(std::max(1, timeout_ms)),
      retries_(std::max(0, retries)) {}

HsesClient::~HsesClient() {
  if (fd_ >= 0) ::close(fd_);
}

bool HsesClient::open(std::string* err) {
  if (fd_ >= 0) return true;
  sockaddr_in sin{};
  sin.sin_family = AF_INET;
  sin.sin_port = htons(static_cast<std::uint16_t>(port_));
  if (inet_pton(AF_INET, host_.c_str(), &sin.sin_addr) != 1) {
    addrinfo hints{};
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_DGRAM;
    addrinfo* res = nullptr;
    if (getaddrinfo(host_.c_str(), nullptr, &hints, &res) != 0 || res == nullptr) {
      if (err) *err = "cannot resolve " + host_;
      return false;
    }
    sin.sin_addr = reinterpret_cast<sockaddr_in*>(res->ai_addr)->sin_addr;
    freeaddrinfo(res);
  }
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    if (err) *err = std::string("socket: ") + std::strerror(errno);
    return false;
  }
  // connected UDP: only the controller's datagrams arrive, ICMP errors are reported
  if (::connect(fd_, reinterpret_cast<sockaddr*>(&sin), sizeof(sin)) != 0) {
    if (err) *err = std::string("connect: ") + std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    return false;
  }
  return true;
}

bool HsesClient::transact(hses::Request rq, hses::Answer& ans, std::string* err) {
  last_timeout_ = true;
  if (fd_ < 0 && !open(err)) return false;
  rq.req_id = next_id_++;
  const std::vector<std::uint8_t> bytes = hses::encodeRequest(rq);
  if (bytes.empty()) {
    last_timeout_ = false;
    if (err) *err = "request data too large";
    return false;
  }
  ++stats_.requests;
  std::uint8_t buf[1024];
  bool refused = false;
  for (int attempt = 0; attempt <= retries_; ++attempt) {
    if (attempt > 0) ++stats_.retries;
    if (::send(fd_, bytes.data(), bytes.size(), 0) < 0) {
      // a pending ICMP error from an earlier datagram: try once more right away
      if (::send(fd_, bytes.data(), bytes.size(), 0) < 0) {
        refused = true;
        std::this_thread::sleep_for(milliseconds(std::min(timeout_ms_, 20)));
        continue;
      }
    }
    const auto deadline = Clock::now() + milliseconds(timeout_ms_);
    for (;;) {
      const auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) break;
      pollfd p{fd_, POLLIN, 0};
      const int n = ::poll(&p, 1, static_cast<int>(left));
      if (n == 0) break;
      if (n < 0) continue;
      const ssize_t got = ::recv(fd_, buf, sizeof(buf), 0);
      if (got < 0) {
        if (errno == ECONNREFUSED) {  // nobody listens on the port (controller restarting)
          refused = true;
          std::this_thread::sleep_for(milliseconds(std::min<long long>(left, 20)));
          break;
        }
        continue;
      }
      hses::Answer a;
      if (hses::decodeAnswer(buf, static_cast<std::size_t>(got), a) != hses::DecodeError::None ||
          a.req_id != rq.req_id || a.service != static_cast<std::uint8_t>(rq.service + 0x80) ||
          a.division != rq.division) {
        ++stats_.bad_answers;
        continue;
      }
      ans = std::move(a);
      last_timeout_ = false;
      return true;
    }
  }
  ++stats_.timeouts;
  if (err) {
    char text[96];
    std::snprintf(text, sizeof(text), "HSES command 0x%02X: no answer after %d attempts%s",
                  rq.command, retries_ + 1, refused ? " (port unreachable)" : "");
    *err = text;
  }
  return false;
}

bool HsesClient::ok(const hses::Answer& a, std::size_t want, const char* what, std::string* err) {
  last_timeout_ = false;
  if (a.status != 0) {
    if (err) {
      char text[96];
      std::snprintf(text, sizeof(text), "%s: HSES status 0x%02X added 0x%04X", what, a.status,
                    a.added_status);
      *err = text;
    }
    return false;
  }
  if (a.data.size() != want) {
    if (err) *err = std::string(what) + ": unexpected answer size";
    return false;
  }
  return true;
}

namespace {
hses::Request req(std::uint16_t cmd, int instance, std::uint8_t attr, std::uint8_t svc) {
  hses::Request r;
  r.command = cmd;
  r.instance = static_cast<std::uint16_t>(instance);
  r.attribute = attr;
  r.service = svc;
  return r;
}
}  // namespace

bool HsesClient::readB(int var, int& value, std::string* err) {
  hses::Answer a;
  if (!transact(req(hses::kCmdBVar, var, 1, hses::kSvcGetSingle), a, err)) return false;
  if (!ok(a, 1, "read B", err)) return false;
  value = a.data[0];
  return true;
}

bool HsesClient::writeB(int var, int value, std::string* err) {
  hses::Request r = req(hses::kCmdBVar, var, 1, hses::kSvcSetSingle);
  r.data = {static_cast<std::uint8_t>(value)};
  hses::Answer a;
  return transact(r, a, err) && ok(a, 0, "write B", err);
}

bool HsesClient::readP(int var, hses::Position& p, std::string* err) {
  hses::Answer a;
  if (!transact(req(hses::kCmdPVar, var, 0, hses::kSvcGetAll), a, err)) return false;
  if (!ok(a, hses::kPositionSize, "read P", err)) return false;
  return hses::decodePosition(a.data.data(), a.data.size(), p);
}

bool HsesClient::writeP(int var, const hses::Position& p, std::string* err) {
  hses::Request r = req(hses::kCmdPVar, var, 0, hses::kSvcSetAll);
  const auto block = hses::encodePosition(p);
  r.data.assign(block.begin(), block.end());
  hses::Answer a;
  return transact(r, a, err) && ok(a, 0, "write P", err);
}

bool HsesClient::readStatus(hses::Status& s, std::string* err) {
  hses::Answer a;
  if (!transact(req(hses::kCmdStatus, 1, 0, hses::kSvcGetAll), a, err)) return false;
  return ok(a, 8, "read status", err) && hses::decodeStatus(a.data, s);
}

bool HsesClient::readAlarm(int instance, hses::Alarm& al, std::string* err) {
  hses::Answer a;
  if (!transact(req(hses::kCmdAlarm, instance, 0, hses::kSvcGetAll), a, err)) return false;
  return ok(a, hses::kAlarmSize, "read alarm", err) && hses::decodeAlarm(a.data, al);
}

bool HsesClient::readIo(int byte_no, std::uint8_t& value, std::string* err) {
  hses::Answer a;
  if (!transact(req(hses::kCmdIo, byte_no, 1, hses::kSvcGetSingle), a, err)) return false;
  if (!ok(a, 1, "read I/O", err)) return false;
  value = a.data[0];
  return true;
}

bool HsesClient::writeIo(int byte_no, std::uint8_t value, std::string* err) {
  hses::Request r = req(hses::kCmdIo, byte_no, 1, hses::kSvcSetSingle);
  r.data = {value};
  hses::Answer a;
  return transact(r, a, err) && ok(a, 0, "write I/O", err);
}

// ============================================================================ HsesLink

struct HsesLink::Impl {
  struct Item {
    PickRequest req;
    double approach = 0.0;
    bool ready_attempted = false;  // B010 = 1 may have reached the controller
    hses::Position pick_pos;
  };
  struct Taken {
    std::uint64_t id;
    bool failed;
  };

  HsesLink& owner;  ///< its emit() hands events to the listener
  RobotLinkConfig cfg;
  HsesLinkConfig hc;
  int port = 10040;

  mutable std::mutex mu;
  std::condition_variable cv;
  std::deque<Item> outbox;
  bool stopping = false;
  bool kick = false;
  std::atomic<bool> up{false};
  std::string state = "starting";
  std::string last_error, last_alarm;
  HsesClient::Stats client_stats;
  std::uint64_t unknown_events = 0;

  // poll thread only
  HsesClient client;
  std::uint64_t pending_id = 0;  // written, B010 = 1, not yet taken by the job
  std::deque<Taken> taken;       // taken by the job, in order; events belong to the front
  bool reported_down = false;
  int backoff_ms = 0;
  Clock::time_point next_try{}, next_status{};
  hses::Status status;
  std::uint8_t inputs = 0;
  std::thread thread;

  Impl(HsesLink& link, const RobotLinkConfig& c)
      : owner(link),
        cfg(c),
        hc(c.hses),
        port(c.port > 0 ? c.port : 10040),
        client(c.host, c.port > 0 ? c.port : 10040, c.hses.timeout_ms, c.hses.retries) {
    backoff_ms = std::max(1, hc.reconnect_min_ms);
    thread = std::thread([this] { run(); });
  }

  void emitAll(std::vector<RobotEvent>& out) { owner.emit(out); }

  std::uint64_t oldestOpen() {
    if (!taken.empty()) return taken.front().id;
    if (pending_id != 0) return pending_id;
    std::lock_guard<std::mutex> lk(mu);
    return outbox.empty() ? 0 : outbox.front().req.id;
  }

  void goDown(const std::string& why, Clock::time_point now, std::vector<RobotEvent>& out) {
    const bool was_up = up.exchange(false);
    if (was_up) backoff_ms = std::max(1, hc.reconnect_min_ms);
    if (was_up || !reported_down) {
      out.push_back({RobotEventKind::Disconnected, oldestOpen(), why});
      reported_down = true;
    }
    next_try = now + milliseconds(backoff_ms);
    backoff_ms = std::min(std::max(1, hc.reconnect_max_ms), backoff_ms * 2);
    std::lock_guard<std::mutex> lk(mu);
    last_error = why;
    state = "no answer: " + why;
  }

  void popFront(std::uint64_t id) {
    std::lock_guard<std::mutex> lk(mu);
    if (!outbox.empty() && outbox.front().req.id == id) outbox.pop_front();
  }

  void onEvent(int code, std::vector<RobotEvent>& out) {
    if (taken.empty()) {  // an event for a pose the PC did not write (e.g. taught on the pendant)
      std::lock_guard<std::mutex> lk(mu);
      ++unknown_events;
      return;
    }
    Taken& t = taken.front();
    const std::uint64_t id = t.id;
    switch (code) {
      case 1:
        out.push_back({RobotEventKind::Picked, id, ""});
        break;
      case 2:
        out.push_back({RobotEventKind::Clear, id, ""});
        if (t.failed) taken.pop_front();
        break;
      case 3:
        out.push_back({RobotEventKind::Placed, id, ""});
        taken.pop_front();
        break;
      case 4:
        t.failed = true;
        out.push_back({RobotEventKind::Failed, id, "vacuum"});
        break;
      case 5:
        t.failed = true;
        out.push_back({RobotEventKind::Failed, id, "unreachable"});
        break;
      case 6:  // the job's own workspace check (BINPICK.JBI, D020..D025)
        t.failed = true;
        out.push_back({RobotEventKind::Failed, id, "workspace"});
        break;
      default:
        t.failed = true;
        out.push_back({RobotEventKind::Failed, id, "job_event_" + std::to_string(code)});
        break;
    }
  }

  // Writes the front pose. False on a communication failure (timeout), with err.
  bool writePose(Item item, std::vector<RobotEvent>& out, std::string& err) {
    const std::uint64_t id = item.req.id;
    auto reject = [&](const std::string& why) {
      popFront(id);
      out.push_back({RobotEventKind::Rejected, id, why});
      return true;
    };
    std::string e;
    if (item.ready_attempted) {  // did the job take it before the link failed?
      hses::Position jp;
      if (!client.readP(hc.p_job_pick, jp, &e)) {
        if (client.lastWasTimeout()) return err = e, false;
      } else if (jp == item.pick_pos) {
        popFront(id);
        taken.push_back({id, false});
        out.push_back({RobotEventKind::Accepted, id, ""});
        return true;
      }
    }
    hses::Position tmpl;
    if (!client.readP(hc.p_template, tmpl, &e))
      return client.lastWasTimeout() ? (err = e, false) : reject("pvar_write: template " + e);
    if (tmpl.type == hses::kPulse) return reject("pvar_write: template is a pulse variable");
    hses::Position pick = tmpl, appr = tmpl;
    if (!hses::poseToPosition(item.req.T_rob_pick, pick) ||
        !hses::poseToPosition(approachPose(item.req.T_rob_pick, item.approach), appr))
      return reject("pvar_write: pose does not fit the position variable");
    hses::Position back_a, back_p;
    if (!client.writeB(hc.b_ready, 0, &e) || !client.writeP(hc.p_approach, appr, &e) ||
        !client.writeP(hc.p_pick, pick, &e) || !client.readP(hc.p_approach, back_a, &e) ||
        !client.readP(hc.p_pick, back_p, &e))
      return client.lastWasTimeout() ? (err = e, false) : reject("pvar_write: " + e);
    if (!(back_a == appr) || !(back_p == pick)) return reject("pvar_write: read-back differs");
    {
      std::lock_guard<std::mutex> lk(mu);
      if (!outbox.empty() && outbox.front().req.id == id) {
        outbox.front().ready_attempted = true;
        outbox.front().pick_pos = pick;
      }
    }
    if (!client.writeB(hc.b_ready, 1, &e))
      return client.lastWasTimeout() ? (err = e, false) : reject("pvar_write: " + e);
    popFront(id);
    pending_id = id;
    out.push_back({RobotEventKind::Accepted, id, ""});
    return true;
  }

  // One poll round. False on a communication failure (timeout), with err.
  bool step(Clock::time_point now, std::vector<RobotEvent>& out, std::string& err) {
    std::string e;
    auto fail = [&](const std::string& what) {
      if (client.lastWasTimeout()) {
        err = what;
        return false;
      }
      std::lock_guard<std::mutex> lk(mu);
      last_error = what;  // an error answer: the controller is there, keep polling
      return true;
    };
    if (now >= next_status) {
      next_status = now + milliseconds(hc.status_ms);
      if (!client.readStatus(status, &e)) return fail(e);
      if (status.alarm()) {
        hses::Alarm a;
        if (client.readAlarm(1, a, &e)) {
          std::lock_guard<std::mutex> lk(mu);
          last_alarm = std::to_string(a.code) + " " + a.name;
        } else if (!fail(e)) {
          return false;
        }
      }
      if (!client.readIo(hc.io_inputs_byte, inputs, &e) && !fail(e)) return false;
    }
    int ready = 0, ev = 0;
    if (!client.readB(hc.b_ready, ready, &e)) return fail(e);
    if (pending_id != 0 && ready == 0) {
      taken.push_back({pending_id, false});
      pending_id = 0;
    }
    if (!client.readB(hc.b_event, ev, &e)) return fail(e);
    if (ev != 0) {
      if (!client.writeB(hc.b_event, 0, &e)) return fail(e);
      onEvent(ev, out);
    }
    Item front;
    bool have = false;
    {
      std::lock_guard<std::mutex> lk(mu);
      if (!outbox.empty()) {
        front = outbox.front();
        have = true;
      }
    }
    if (have && pending_id == 0 && ready == 1 && front.ready_attempted) {
      popFront(front.req.id);  // our B010 = 1 got through before the link failed
      pending_id = front.req.id;
      out.push_back({RobotEventKind::Accepted, pending_id, ""});
      return true;
    }
    if (have && pending_id == 0 && ready == 0) return writePose(front, out, err);
    return true;
  }

  void run() {
    std::vector<RobotEvent> out;
    std::string err;
    for (;;) {
      {
        std::unique_lock<std::mutex> lk(mu);
        cv.wait_for(lk, milliseconds(std::max(1, hc.poll_ms)), [&] { return stopping || kick; });
        kick = false;
        if (stopping) break;
      }
      auto now = Clock::now();
      if (!up) {
        if (now < next_try) continue;
        hses::Status s;
        if (!client.readStatus(s, &err)) {
          goDown(err, Clock::now(), out);
          emitAll(out);
          continue;
        }
        up = true;
        reported_down = false;
        backoff_ms = std::max(1, hc.reconnect_min_ms);
        next_status = now;
        std::lock_guard<std::mutex> lk(mu);
        state = "ready";
      }
      err.clear();
      if (!step(now, out, err)) goDown(err, Clock::now(), out);
      {
        std::lock_guard<std::mutex> lk(mu);
        client_stats = client.stats();
      }
      emitAll(out);
    }
    up = false;
    std::lock_guard<std::mutex> lk(mu);
    state = "stopped";
  }

  void stop() {
    {
      std::lock_guard<std::mutex> lk(mu);
      stopping = true;
    }
    cv.notify_all();
    if (thread.joinable() && thread.get_id() != std::this_thread::get_id()) thread.join();
    up = false;
  }

  ~Impl() {
    stop();
    if (thread.joinable()) thread.detach();
  }
};

HsesLink::HsesLink(const RobotLinkConfig& config)
    : RobotLink(config.limits, config.approach_mm), impl_(std::make_unique<Impl>(*this, config)) {}

HsesLink::~HsesLink() { stop(); }

std::string HsesLink::enqueue(const PickRequest& r, double approach_mm) {
  Impl& d = *impl_;
  {
    std::lock_guard<std::mutex> lk(d.mu);
    Impl::Item item;
    item.req = r;
    item.approach = approach_mm;
    d.outbox.push_back(item);
    d.kick = true;
  }
  d.cv.notify_all();
  return "";
}

bool HsesLink::ready() const { return impl_->up.load(); }

void HsesLink::halt() { impl_->stop(); }

std::string HsesLink::describeState() const {
  const Impl& d = *impl_;
  std::lock_guard<std::mutex> lk(d.mu);
  return "hses " + d.cfg.host + ":" + std::to_string(d.port) + " " + d.state +
         " queued=" + std::to_string(d.outbox.size()) +
         " requests=" + std::to_string(d.client_stats.requests) +
         " retries=" + std::to_string(d.client_stats.retries) +
         " timeouts=" + std::to_string(d.client_stats.timeouts) +
         (d.last_alarm.empty() ? "" : " alarm=\"" + d.last_alarm + "\"") +
         (d.last_error.empty() ? "" : " last_error=\"" + d.last_error + "\"");
}

HsesClient::Stats HsesLink::clientStats() const {
  std::lock_guard<std::mutex> lk(impl_->mu);
  return impl_->client_stats;
}

}  // namespace binpick
