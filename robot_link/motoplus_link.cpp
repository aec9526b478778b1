#include "robot_link/motoplus_link.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "robot_link/line_protocol.hpp"
#include "robot_link/secret_file.hpp"

namespace binpick {

namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr std::size_t kMaxRx = 4096;  // a peer line longer than this is garbage

int msUntil(Clock::time_point t, Clock::time_point now) {
  const auto d = std::chrono::duration_cast<milliseconds>(t - now).count();
  return d < 0 ? 0 : static_cast<int>(std::min<long long>(d, 1000));
}

std::string makeSession() {
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                      std::chrono::system_clock::now().time_since_epoch())
                      .count();
  char buf[24];
  std::snprintf(buf, sizeof(buf), "pc%014llx",
                static_cast<unsigned long long>(ns) & 0xFFFFFFFFFFFFFULL);
  return buf;
}

}  // namespace

struct MotoPlusLink::Impl {
  enum class St { Queued, Sent, Accepted };
  struct Item {
    PickRequest req;
    std::string line;
    St st = St::Queued;
    bool failed = false;
    bool verify = false;  // accepted before a reconnect: ask the journal what became of it
    bool picked = false, cleared = false;
    int sends = 0;
    Clock::time_point next_send{}, sent_at{}, busy_since{};
    bool busy = false;
  };

  MotoPlusLink& owner;  ///< its emit() hands events to the listener
  RobotLinkConfig cfg;
  MotoPlusLinkConfig mc;
  int port = 11000;
  std::string session_token;
  std::string secret;  ///< never logged, never sent

  mutable std::mutex mu;
  std::map<std::uint64_t, Item> items;  // by id: ids increase, so this is submit order
  bool stopping = false;
  std::atomic<bool> is_ready{false};
  Stats st;
  std::string state = "starting";
  std::string last_error;

  int wake_fd = -1;
  std::thread thread;

  // I/O thread only (written under mu so describeState can read)
  int fd = -1;
  std::string rx, tx;
  bool discarding = false;
  bool hello_done = false;
  bool reported_down = false;
  std::uint64_t ctl_seq = 0, hello_seq = 0;
  std::map<std::uint64_t, std::uint64_t> journal_asks;  // JOURNAL seq -> pick id
  int backoff_ms = 0;
  Clock::time_point next_connect{}, hello_deadline{}, last_rx{}, last_tx{};

  Impl(MotoPlusLink& link, const RobotLinkConfig& c) : owner(link), cfg(c), mc(c.motoplus) {
    port = cfg.port > 0 ? cfg.port : 11000;
    session_token = line::validSession(mc.session) ? mc.session : makeSession();
    secret = readSecretFile(mc.secret_file, "robot.motoplus.secret_file");
    backoff_ms = std::max(1, mc.reconnect_min_ms);
    wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    thread = std::thread([this] { run(); });
  }

  void wake() {
    const std::uint64_t one = 1;
    if (wake_fd >= 0) (void)!::write(wake_fd, &one, sizeof(one));
  }

  std::uint64_t nextCtl() {
    ctl_seq = ctl_seq >= line::kMaxSeq ? 1 : ctl_seq + 1;
    return ctl_seq;
  }

  std::uint64_t oldestOpen() const { return items.empty() ? 0 : items.begin()->first; }

  void emitAll(std::vector<RobotEvent>& out) { owner.emit(out); }

  // ------------------------------------------------------------------ connection
  int openSocket(std::string& err) {
    sockaddr_in sin{};
    sin.sin_family = AF_INET;
    sin.sin_port = htons(static_cast<std::uint16_t>(port));
    if (inet_pton(AF_INET, cfg.host.c_str(), &sin.sin_addr) != 1) {
      addrinfo hints{};
      hints.ai_family = AF_INET;
      hints.ai_socktype = SOCK_STREAM;
      addrinfo* res = nullptr;
      if (getaddrinfo(cfg.host.c_str(), nullptr, &hints, &res) != 0 || res == nullptr) {
        err = "cannot resolve " + cfg.host;
        return -1;
      }
      sin.sin_addr = reinterpret_cast<sockaddr_in*>(res->ai_addr)->sin_addr;
      freeaddrinfo(res);
    }
    int s = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (s < 0) {
      err = std::string("socket: ") + std::strerror(errno);
      return -1;
    }
    int rc = ::connect(s, reinterpret_cast<sockaddr*>(&sin), sizeof(sin));
    if (rc != 0 && errno != EINPROGRESS) {
      err = std::string("connect: ") + std::strerror(errno);
      ::close(s);
      return -1;
    }
    if (rc != 0) {
      pollfd p[2] = {{s, POLLOUT, 0}, {wake_fd, POLLIN, 0}};
      const auto deadline = Clock::now() + milliseconds(mc.connect_timeout_ms);
      for (;;) {
        const int left = msUntil(deadline, Clock::now());
        if (left <= 0) {
          err = "connect timeout";
          ::close(s);
          return -1;
        }
        int n = ::poll(p, 2, left);
        if (n < 0 && errno == EINTR) continue;
        if (p[1].revents) {
          std::lock_guard<std::mutex> lk(mu);
          if (stopping) {
            ::close(s);
            err = "stopped";
            return -1;
          }
          std::uint64_t v;
          (void)!::read(wake_fd, &v, sizeof(v));
        }
        if (n > 0 && p[0].revents) break;
      }
      int so = 0;
      socklen_t len = sizeof(so);
      getsockopt(s, SOL_SOCKET, SO_ERROR, &so, &len);
      if (so != 0) {
        err = std::string("connect: ") + std::strerror(so);
        ::close(s);
        return -1;
      }
    }
    // TCP simultaneous open: connecting over loopback to a free port in the ephemeral range can
    // pick that very port as the source and connect the socket to itself; the link would then
    // read its own HELLO back as the controller's. Nothing listens there: treat it as refused.
    sockaddr_in self{}, peer{};
    socklen_t sl = sizeof(self), pl = sizeof(peer);
    if (getsockname(s, reinterpret_cast<sockaddr*>(&self), &sl) == 0 &&
        getpeername(s, reinterpret_cast<sockaddr*>(&peer), &pl) == 0 &&
        self.sin_port == peer.sin_port && self.sin_addr.s_addr == peer.sin_addr.s_addr) {
      err = "connect: Connection refused (the socket connected to itself: nothing listens)";
      ::close(s);
      return -1;
    }
    int one = 1;
    setsockopt(s, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
    return s;
  }

  void queueTx(const std::string& s, Clock::time_point now) {
    tx += s;
    last_tx = now;
  }

  // Returns false when the socket failed.
  bool flushTx() {
    while (!tx.empty()) {
      ssize_t n = ::send(fd, tx.data(), tx.size(), MSG_NOSIGNAL);
      if (n > 0) {
        tx.erase(0, static_cast<std::size_t>(n));
        continue;
      }
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return true;
      if (n < 0 && errno == EINTR) continue;
      return false;
    }
    return true;
  }

  // mu held.
  void onConnected(int s, Clock::time_point now) {
    fd = s;
    rx.clear();
    tx.clear();
    discarding = false;
    hello_done = false;
    hello_deadline = now + milliseconds(mc.connect_timeout_ms);
    last_rx = now;
    hello_seq = 0;  // HELLO goes out with the answer to the controller's CHALLENGE
    journal_asks.clear();
    state = "connected, waiting for CHALLENGE";
  }

  // mu held.
  void closeConn(const std::string& why, Clock::time_point now, std::vector<RobotEvent>& out) {
    if (fd >= 0) ::close(fd);
    fd = -1;
    rx.clear();
    tx.clear();
    const bool was_up = hello_done;
    hello_done = false;
    is_ready = false;
    for (auto& [id, it] : items)
      if (it.st == St::Sent) {
        it.st = St::Queued;  // resend after reconnect: the controller dedups by seq
        it.next_send = now;
      }
    last_error = why;
    state = "disconnected: " + why;
    if (was_up) {
      ++st.disconnects;
      backoff_ms = std::max(1, mc.reconnect_min_ms);
    }
    if (was_up || !reported_down) {
      out.push_back({RobotEventKind::Disconnected, oldestOpen(), why});
      reported_down = true;
    }
    next_connect = now + milliseconds(backoff_ms);
    backoff_ms = std::min(std::max(1, mc.reconnect_max_ms), backoff_ms * 2);
  }

  // ------------------------------------------------------------------ answers and events
  void finish(std::map<std::uint64_t, Item>::iterator it) { items.erase(it); }

  void handleLine(std::string_view text, Clock::time_point now, std::vector<RobotEvent>& out) {
    const auto m = line::parseControllerLine(text);
    if (!m) {
      ++st.garbage_lines;
      return;
    }
    using line::MsgType;
    switch (m->type) {
      case MsgType::Hello:
        if (m->version != line::kProtocolVersion) {
          closeConn("controller speaks protocol version " + std::to_string(m->version) +
                        ", this PC " + std::to_string(line::kProtocolVersion),
                    now, out);
          return;
        }
        if (hello_seq != 0 && m->seq == hello_seq && !hello_done) {
          hello_done = true;
          is_ready = true;
          reported_down = false;
          ++st.connects;
          backoff_ms = std::max(1, mc.reconnect_min_ms);
          state = "ready";
          // Ask the journal for every pick accepted before the reconnect (its events may have
          // been lost with the old connection); the queued events arrive before the answers.
          for (auto& [id, it] : items)
            if (it.st == St::Accepted) {
              it.verify = true;
              const std::uint64_t q = nextCtl();
              journal_asks[q] = id;
              queueTx(line::formatJournal(q, id), now);
            }
        }
        return;
      case MsgType::Challenge:
        if (hello_seq == 0 && !hello_done) {
          hello_seq = nextCtl();
          queueTx(line::formatHello(hello_seq, session_token,
                                    line::helloMac(secret, m->text, session_token)),
                  now);
          state = "connected, waiting for HELLO";
        }
        return;
      case MsgType::Journal:
        onJournal(*m, out);
        return;
      case MsgType::Heartbeat:
      case MsgType::Pose:
      case MsgType::Status:
        return;
      default:
        break;
    }
    if (m->type == MsgType::Nak && m->seq == 0 && m->text == "in_use") {
      closeConn("controller serves another PC (NAK 0 in_use)", now, out);
      return;
    }
    if (m->type == MsgType::Nak && hello_seq != 0 && m->seq == hello_seq) {
      closeConn(m->text == "auth"
                    ? "controller refused the HELLO (NAK auth): robot.motoplus.secret_file must "
                      "hold the controller's secret"
                    : "controller refused the HELLO (NAK " + m->text + ")",
                now, out);
      return;
    }
    if (m->type == MsgType::Nak && journal_asks.erase(m->seq) > 0) return;
    if (m->seq == 0) {  // NAK 0 (a line of ours it could not read) or a thesis-mode event
      ++st.unknown_seq;
      if (m->type == MsgType::Nak) last_error = "NAK 0 " + m->text;
      return;
    }
    auto it = items.find(m->seq);
    if (it == items.end()) {
      ++st.unknown_seq;
      return;
    }
    Item& item = it->second;
    const std::uint64_t id = it->first;
    switch (m->type) {
      case MsgType::Ack:
        if (item.st != St::Accepted) {
          item.st = St::Accepted;
          item.busy = false;
          out.push_back({RobotEventKind::Accepted, id, ""});
        }
        return;
      case MsgType::Nak:
        if (item.st == St::Accepted) return;  // cannot happen with a sane controller
        if (m->text == "busy") {
          if (!item.busy) {
            item.busy = true;
            item.busy_since = now;
          }
          if (now - item.busy_since > milliseconds(mc.busy_timeout_ms)) {
            out.push_back({RobotEventKind::Rejected, id, "busy"});
            finish(it);
            return;
          }
          item.st = St::Queued;
          item.next_send = now + milliseconds(mc.busy_retry_ms);
          return;
        }
        out.push_back({RobotEventKind::Rejected, id, m->text});
        finish(it);
        return;
      case MsgType::Picked:
      case MsgType::Clear:
      case MsgType::Placed:
      case MsgType::Failed: {
        if (item.st != St::Accepted) {  // the ACK was lost in a reconnect
          item.st = St::Accepted;
          out.push_back({RobotEventKind::Accepted, id, ""});
        }
        // Each event once per pick: after a reconnect the journal's answer ("picked",
        // "failing") can come before the same event, queued on the controller while the
        // connection was down (PROTOCOL.md section 6). A second Picked would take a second
        // part out of the hooks' bin.
        if (m->type == MsgType::Picked) {
          if (item.picked) {
            ++st.repeated_events;
            return;
          }
          item.picked = true;
          out.push_back({RobotEventKind::Picked, id, ""});
        } else if (m->type == MsgType::Failed) {
          if (item.failed) {
            ++st.repeated_events;
            return;
          }
          item.failed = true;
          out.push_back({RobotEventKind::Failed, id, m->text});
        } else if (m->type == MsgType::Clear) {
          if (item.cleared) {
            ++st.repeated_events;
            return;
          }
          item.cleared = true;
          out.push_back({RobotEventKind::Clear, id, ""});
          for (auto& [oid, o] : items)  // the slot frees up: retry a busy pose now
            if (o.st == St::Queued && o.busy) o.next_send = now;
          if (item.failed) finish(it);
        } else {
          out.push_back({RobotEventKind::Placed, id, ""});
          finish(it);
        }
        return;
      }
      default:
        return;
    }
  }

  /// The journal's word on a pick accepted before a reconnect: count it as what it was.
  void onJournal(const line::ControllerMsg& m, std::vector<RobotEvent>& out) {
    const auto ask = journal_asks.find(m.seq);
    if (ask == journal_asks.end() || ask->second != m.pick_seq) {
      ++st.unknown_seq;
      return;
    }
    journal_asks.erase(ask);
    const auto it = items.find(m.pick_seq);
    if (it == items.end()) return;  // its events came first and finished it
    Item& item = it->second;
    const std::uint64_t id = it->first;
    if (item.st != St::Accepted || !item.verify) return;
    item.verify = false;
    ++st.journal_answers;
    if (m.text == "placed") {
      if (!item.picked) out.push_back({RobotEventKind::Picked, id, ""});
      if (!item.cleared) out.push_back({RobotEventKind::Clear, id, ""});
      out.push_back({RobotEventKind::Placed, id, ""});
      finish(it);
    } else if (m.text == "failed") {
      if (!item.failed) out.push_back({RobotEventKind::Failed, id, m.reason});
      if (!item.cleared) out.push_back({RobotEventKind::Clear, id, ""});
      finish(it);
    } else if (m.text == "failing") {  // its CLEAR follows as a live event and finishes it
      if (!item.failed) {
        item.failed = true;
        out.push_back({RobotEventKind::Failed, id, m.reason});
      }
      if (item.cleared) finish(it);
    } else if (m.text == "picked") {  // its Picked was lost: the hooks still see the part held
      if (!item.picked) {
        item.picked = true;
        out.push_back({RobotEventKind::Picked, id, ""});
      }
    } else if (m.text == "refused") {
      out.push_back({RobotEventKind::Rejected, id, m.reason});
      finish(it);
    } else if (m.text == "unknown") {
      // Not in the controller's journal: it restarted and lost its RAM (PROTOCOL.md section 6).
      if (!item.failed) out.push_back({RobotEventKind::Failed, id, "lost_in_controller_restart"});
      finish(it);
    }
    // waiting, running: still under way; its events follow
  }

  void onBytes(const char* data, std::size_t n, Clock::time_point now,
               std::vector<RobotEvent>& out) {
    last_rx = now;
    for (std::size_t k = 0; k < n && fd >= 0; ++k) {
      const char c = data[k];
      if (c == '\n') {
        if (discarding)
          ++st.garbage_lines;
        else
          handleLine(rx, now, out);
        rx.clear();
        discarding = false;
      } else if (!discarding) {
        rx.push_back(c);
        if (rx.size() > kMaxRx) {
          rx.clear();
          discarding = true;
        }
      }
    }
  }

  // mu held; connection open.
  void timers(Clock::time_point now, std::vector<RobotEvent>& out) {
    if (!hello_done && now > hello_deadline) {
      closeConn("no HELLO answer within " + std::to_string(mc.connect_timeout_ms) + " ms", now,
                out);
      return;
    }
    if (now - last_rx > milliseconds(mc.heartbeat_timeout_ms)) {
      closeConn("heartbeat timeout: controller silent for " +
                    std::to_string(mc.heartbeat_timeout_ms) + " ms",
                now, out);
      return;
    }
    if (!hello_done) return;
    for (auto& [id, it] : items)
      if (it.st == St::Sent && now - it.sent_at > milliseconds(mc.answer_timeout_ms)) {
        closeConn("no answer to PICK " + std::to_string(id), now, out);
        return;
      }
    for (auto& [id, it] : items) {  // in id order; a waiting (busy) pose holds the later ones
      if (it.st != St::Queued) continue;
      if (it.next_send > now) break;
      queueTx(it.line, now);
      if (it.sends++ > 0) ++st.resends;
      it.st = St::Sent;
      it.sent_at = now;
    }
    if (now - last_tx >= milliseconds(mc.heartbeat_ms)) {
      queueTx(line::formatHeartbeat(nextCtl()), now);
      ++st.heartbeats_sent;
    }
  }

  int pollTimeout(Clock::time_point now) const {
    if (fd < 0) return msUntil(next_connect, now);
    return std::max(1, std::min({20, mc.heartbeat_ms / 2, mc.heartbeat_timeout_ms / 4}));
  }

  void run() {
    std::vector<RobotEvent> out;
    char buf[2048];
    for (;;) {
      int timeout = 0;
      int cur_fd = -1;
      bool want_write = false;
      {
        std::unique_lock<std::mutex> lk(mu);
        if (stopping) break;
        auto now = Clock::now();
        if (fd < 0 && now >= next_connect) {
          lk.unlock();
          std::string err;
          const int s = openSocket(err);
          lk.lock();
          now = Clock::now();
          if (stopping) {
            if (s >= 0) ::close(s);
            break;
          }
          if (s >= 0) {
            onConnected(s, now);
          } else {
            closeConn(err, now, out);
          }
        }
        if (fd >= 0) timers(now, out);
        if (fd >= 0 && !flushTx())
          closeConn(std::string("send: ") + std::strerror(errno), now, out);
        cur_fd = fd;
        want_write = !tx.empty();
        timeout = pollTimeout(now);
      }
      emitAll(out);
      pollfd p[2] = {{wake_fd, POLLIN, 0},
                     {cur_fd, static_cast<short>(POLLIN | (want_write ? POLLOUT : 0)), 0}};
      const int n = ::poll(p, cur_fd >= 0 ? 2 : 1, timeout);
      if (n <= 0) continue;
      if (p[0].revents) {
        std::uint64_t v;
        (void)!::read(wake_fd, &v, sizeof(v));
      }
      if (cur_fd >= 0 && (p[1].revents & (POLLIN | POLLERR | POLLHUP))) {
        std::lock_guard<std::mutex> lk(mu);
        const auto now = Clock::now();
        for (int rounds = 0; rounds < 16 && fd >= 0; ++rounds) {
          ssize_t got = ::recv(fd, buf, sizeof(buf), 0);
          if (got > 0) {
            onBytes(buf, static_cast<std::size_t>(got), now, out);
            continue;
          }
          if (got < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) break;
          closeConn(got == 0 ? "controller closed the connection"
                             : std::string("recv: ") + std::strerror(errno),
                    now, out);
          break;
        }
      }
      emitAll(out);
    }
    std::lock_guard<std::mutex> lk(mu);
    if (fd >= 0) ::close(fd);
    fd = -1;
    is_ready = false;
    state = "stopped";
  }

  void stop() {
    {
      std::lock_guard<std::mutex> lk(mu);
      stopping = true;
      is_ready = false;
    }
    wake();
    if (thread.joinable() && thread.get_id() != std::this_thread::get_id()) thread.join();
  }

  ~Impl() {
    stop();
    if (thread.joinable()) thread.detach();  // only when stop() ran on the I/O thread itself
    if (wake_fd >= 0) ::close(wake_fd);
  }
};

MotoPlusLink::MotoPlusLink(const RobotLinkConfig& config)
    : RobotLink(config.limits, config.approach_mm, line::kMaxSeq),
      impl_(std::make_unique<Impl>(*this, config)) {}

MotoPlusLink::~MotoPlusLink() { stop(); }

std::string MotoPlusLink::enqueue(const PickRequest& r, double approach_mm) {
  Impl& d = *impl_;
  {
    std::lock_guard<std::mutex> lk(d.mu);
    Impl::Item item;
    item.req = r;
    item.line = line::formatPick(r.id, r.T_rob_pick, approach_mm);
    item.next_send = Clock::now();
    d.items.emplace(r.id, std::move(item));
  }
  d.wake();
  return "";
}

bool MotoPlusLink::ready() const { return impl_->is_ready.load(); }

void MotoPlusLink::halt() { impl_->stop(); }

std::string MotoPlusLink::describeState() const {
  const Impl& d = *impl_;
  std::lock_guard<std::mutex> lk(d.mu);
  std::size_t sent = 0, accepted = 0, queued = 0;
  for (const auto& [id, it] : d.items)
    (it.st == Impl::St::Sent ? sent : it.st == Impl::St::Accepted ? accepted : queued)++;
  return "motoplus " + d.cfg.host + ":" + std::to_string(d.port) + " " + d.state +
         " session=" + d.session_token + " queued=" + std::to_string(queued) +
         " sent=" + std::to_string(sent) + " accepted=" + std::to_string(accepted) +
         " connects=" + std::to_string(d.st.connects) + " resends=" + std::to_string(d.st.resends) +
         (d.st.repeated_events ? " repeated=" + std::to_string(d.st.repeated_events) : "") +
         (d.last_error.empty() ? "" : " last_error=\"" + d.last_error + "\"");
}

MotoPlusLink::Stats MotoPlusLink::stats() const {
  std::lock_guard<std::mutex> lk(impl_->mu);
  return impl_->st;
}

std::string MotoPlusLink::session() const { return impl_->session_token; }

}  // namespace binpick
