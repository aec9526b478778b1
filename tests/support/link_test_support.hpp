#pragma once
// link_test_support.hpp - test-only helpers for tests/robot_link/test_robot_link_*.cpp: an event
// recorder, the controller simulator as a child process, a cutting TCP proxy and raw sockets.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "robot_link/line_protocol.hpp"
#include "robot_link/robot.hpp"

namespace binpick::testing {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

/// The shared secret of the tests' controller simulators and links.
inline constexpr const char* kTestSecret = "binpick-test-secret-0123456789";

/// A file holding kTestSecret, mode 0600, in the test's temporary folder (written on each call,
/// so no state is kept between calls). Returns its path.
inline std::string testSecretFile() {
  const std::string path =
      ::testing::TempDir() + "/binpick_test_secret_" + std::to_string(::getpid());
  if (FILE* f = std::fopen(path.c_str(), "w")) {
    std::fputs(kTestSecret, f);
    std::fclose(f);
  }
  ::chmod(path.c_str(), 0600);
  return path;
}

/// Collects a link's events; waits for conditions on them.
class Recorder {
 public:
  RobotLink::Listener listener() {
    return [this](const RobotEvent& e) {
      std::lock_guard<std::mutex> lk(mu_);
      events_.push_back(e);
      cv_.notify_all();
    };
  }
  std::vector<RobotEvent> events() const {
    std::lock_guard<std::mutex> lk(mu_);
    return events_;
  }
  int count(RobotEventKind k, std::uint64_t id) const {
    std::lock_guard<std::mutex> lk(mu_);
    return static_cast<int>(std::count_if(events_.begin(), events_.end(), [&](const RobotEvent& e) {
      return e.kind == k && e.request_id == id;
    }));
  }
  int count(RobotEventKind k) const {
    std::lock_guard<std::mutex> lk(mu_);
    return static_cast<int>(std::count_if(events_.begin(), events_.end(),
                                          [&](const RobotEvent& e) { return e.kind == k; }));
  }
  /// Waits until an event of kind k for id (any id when id == ~0) has arrived.
  bool waitFor(RobotEventKind k, std::uint64_t id, std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lk(mu_);
    return cv_.wait_for(lk, timeout, [&] {
      for (const auto& e : events_)
        if (e.kind == k && (id == ~0ULL || e.request_id == id)) return true;
      return false;
    });
  }
  /// The kinds for one request, in order.
  std::vector<RobotEventKind> kinds(std::uint64_t id) const {
    std::lock_guard<std::mutex> lk(mu_);
    std::vector<RobotEventKind> out;
    for (const auto& e : events_)
      if (e.request_id == id && e.kind != RobotEventKind::Disconnected) out.push_back(e.kind);
    return out;
  }
  std::string reason(RobotEventKind k, std::uint64_t id) const {
    std::lock_guard<std::mutex> lk(mu_);
    for (const auto& e : events_)
      if (e.kind == k && e.request_id == id) return e.reason;
    return "";
  }
  std::string dump() const {
    std::lock_guard<std::mutex> lk(mu_);
    std::string s;
    for (const auto& e : events_)
      s += std::string(toString(e.kind)) + "(" + std::to_string(e.request_id) + " " + e.reason +
           ") ";
    return s;
  }

 private:
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<RobotEvent> events_;
};

/// A pick with the tool pointing straight down (rows 1 0 0 / 0 -1 0 / 0 0 -1: tool z along -Z
/// of the base) at (x, y, z) mm; frame_id = id.
inline PickRequest downPick(std::uint64_t id, double x = 600, double y = 100, double z = -400,
                            double approach_mm = 80) {
  PickRequest r;
  r.id = id;
  r.frame_id = id;
  r.T_rob_pick.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  r.T_rob_pick.translation() = Eigen::Vector3d(x, y, z);
  r.approach_mm = approach_mm;
  return r;
}

inline bool waitUntil(const std::function<bool()>& f, std::chrono::milliseconds timeout) {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return f();
}

/// binpick-controller-sim as a child process (its own mp* host state, killable).
class SimProcess {
 public:
  struct Summary {
    bool ok = false;
    unsigned long long taken = 0, placed = 0, failed = 0;
  };
  ~SimProcess() { kill9(); }

  /// Starts with the given ports (0 = ephemeral) and short job timings. False on failure.
  bool start(int port, int hses_port, std::vector<std::string> extra = {}) {
    int out[2];
    if (pipe(out) != 0) return false;
    std::vector<std::string> args = {BINPICK_SIM_BINARY,
                                     "--port",
                                     std::to_string(port),
                                     "--hses-port",
                                     std::to_string(hses_port),
                                     "--verbose",
                                     "0",
                                     "--pick-ms",
                                     "60",
                                     "--clear-ms",
                                     "40",
                                     "--place-ms",
                                     "40",
                                     "--return-ms",
                                     "10",
                                     "--vacuum-ms",
                                     "5",
                                     "--secret-file",
                                     testSecretFile()};
    args.insert(args.end(), extra.begin(), extra.end());
    pid_ = fork();
    if (pid_ < 0) return false;
    if (pid_ == 0) {
      dup2(out[1], 1);
      close(out[0]);
      close(out[1]);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(out[1]);
    out_ = out[0];
    std::string first;
    char ch;
    pollfd p{out_, POLLIN, 0};
    while (poll(&p, 1, 5000) == 1 && read(out_, &ch, 1) == 1 && ch != '\n') first += ch;
    return std::sscanf(first.c_str(),
                       "binpick-controller-sim: line tcp 127.0.0.1:%d hses udp 127.0.0.1:%d",
                       &port_, &hses_port_) == 2;
  }
  int port() const { return port_; }
  int hsesPort() const { return hses_port_; }
  /// SIGSTOP, and waits until the kernel reports the process stopped ('T' in /proc).
  void pause() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGSTOP);
    const std::string path = "/proc/" + std::to_string(pid_) + "/stat";
    for (int k = 0; k < 200; ++k) {
      char buf[256] = {};
      if (FILE* f = std::fopen(path.c_str(), "r")) {
        const std::size_t n = std::fread(buf, 1, sizeof(buf) - 1, f);
        std::fclose(f);
        const char* rp = std::strrchr(buf, ')');
        if (n > 0 && rp != nullptr && rp[1] == ' ' && rp[2] == 'T') return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  void resume() {
    if (pid_ > 0) ::kill(pid_, SIGCONT);
  }
  /// SIGKILL: the controller dies with its RAM state; no summary.
  void kill9() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    int st = 0;
    waitpid(pid_, &st, 0);
    pid_ = -1;
    if (out_ >= 0) close(out_);
    out_ = -1;
  }
  /// SIGTERM and read the final summary line (picks taken, placed, failed).
  Summary terminate() {
    Summary s;
    if (pid_ <= 0) return s;
    // the job counts a pick as placed only after its PLACED was acknowledged
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ::kill(pid_, SIGCONT);
    ::kill(pid_, SIGTERM);
    std::string rest;
    char buf[256];
    pollfd p{out_, POLLIN, 0};
    while (poll(&p, 1, 3000) == 1) {
      ssize_t n = read(out_, buf, sizeof(buf));
      if (n <= 0) break;
      rest.append(buf, static_cast<std::size_t>(n));
    }
    int st = 0;
    waitpid(pid_, &st, 0);
    pid_ = -1;
    close(out_);
    out_ = -1;
    const auto at = rest.find("picks taken");
    if (at == std::string::npos) return s;
    const auto start = rest.rfind(',', at);
    if (start == std::string::npos) return s;
    s.ok = std::sscanf(rest.c_str() + start, ", %llu picks taken, %llu placed, %llu failed",
                       &s.taken, &s.placed, &s.failed) == 3;
    return s;
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  int port_ = 0, hses_port_ = 0;
};

/// A TCP socket bound to loopback `port` (0: any free one, written back): listening, or (when
/// `listening` is false) bound only, so that the port stays reserved but refuses connections
/// (the kernel answers SYNs with RST) and no parallel test is given it.
inline int bindTcp(int& port, bool listening) {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  int one = 1;
  if (listening) setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0 ||
      (listening && listen(fd, 8) != 0)) {
    close(fd);
    return -1;
  }
  socklen_t len = sizeof(a);
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  port = ntohs(a.sin_port);
  return fd;
}
inline int listenTcp(int& port) { return bindTcp(port, true); }
/// A free loopback port, held bound but not listening (see bindTcp).
inline int reserveTcpPort(int& port) {
  port = 0;
  return bindTcp(port, false);
}

inline int connectTcp(int port) {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

/// A raw line client (bypasses every PC check).
class RawClient {
 public:
  explicit RawClient(int port) : fd_(connectTcp(port)) {}
  ~RawClient() {
    if (fd_ >= 0) close(fd_);
  }
  bool ok() const { return fd_ >= 0; }
  bool send(const std::string& s) {
    return ::send(fd_, s.data(), s.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(s.size());
  }
  /// Next line that is not "HEARTBEAT 0" (without LF), "" on timeout.
  /// Reads the greeting and the CHALLENGE, answers with a HELLO of `session` under `secret` and
  /// returns the controller's answer to it ("" on timeout).
  std::string signIn(const std::string& session = "raw", const std::string& secret = kTestSecret,
                     int timeout_ms = 30000) {
    if (line(timeout_ms) != "HELLO 0 2 binpick-fs100") return "";
    const std::string ch = line(timeout_ms);
    if (ch.rfind("CHALLENGE 0 ", 0) != 0) return "";
    send(line::formatHello(1, session, line::helloMac(secret, ch.substr(12), session)));
    return line(timeout_ms);
  }
  std::string line(int timeout_ms = 2000) {
    const auto end = Clock::now() + std::chrono::milliseconds(timeout_ms);
    for (;;) {
      const auto nl = buf_.find('\n');
      if (nl != std::string::npos) {
        std::string l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        if (l == "HEARTBEAT 0") continue;
        return l;
      }
      const int left = static_cast<int>(
          std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now()).count());
      pollfd p{fd_, POLLIN, 0};
      if (left <= 0 || poll(&p, 1, left) != 1) return "";
      char tmp[512];
      const ssize_t n = recv(fd_, tmp, sizeof(tmp), 0);
      if (n <= 0) return "";
      buf_.append(tmp, static_cast<std::size_t>(n));
    }
  }

 private:
  int fd_;
  std::string buf_;
};

/// TCP proxy between a link and the simulator. `cutAfter(dir, pattern, extra)` closes both
/// sides once `pattern` plus `extra` more bytes have been forwarded in that direction (once),
/// so a line is torn in the middle. `silence(true)` stops forwarding while keeping both
/// sockets open.
class CuttingProxy {
 public:
  enum Dir { ToController = 0, ToPc = 1 };
  explicit CuttingProxy(int upstream_port) : up_port_(upstream_port) {
    lfd_ = listenTcp(port_);
    thread_ = std::thread([this] { run(); });
  }
  ~CuttingProxy() {
    stop_ = true;
    thread_.join();
    if (lfd_ >= 0) close(lfd_);
  }
  int port() const { return port_; }
  void cutAfter(Dir d, std::string pattern, std::size_t extra) {
    std::lock_guard<std::mutex> lk(mu_);
    cut_dir_ = d;
    cut_pattern_ = std::move(pattern);
    cut_extra_ = extra;
  }
  int cuts() const { return cuts_.load(); }
  int accepted() const { return accepted_.load(); }
  /// Everything forwarded towards the controller (all connections).
  std::string toControllerLog() const {
    std::lock_guard<std::mutex> lk(mu_);
    return log_;
  }

 private:
  void closePair(int& a, int& b) {
    if (a >= 0) close(a);
    if (b >= 0) close(b);
    a = b = -1;
  }
  void run() {
    int pc = -1, ctl = -1;
    std::string seen[2];
    while (!stop_) {
      pollfd p[3] = {{lfd_, POLLIN, 0}, {pc, POLLIN, 0}, {ctl, POLLIN, 0}};
      if (poll(p, 3, 20) <= 0) continue;
      if (p[0].revents & POLLIN) {
        int c = accept(lfd_, nullptr, nullptr);
        if (c >= 0) {
          closePair(pc, ctl);
          pc = c;
          ctl = connectTcp(up_port_);
          seen[0].clear();
          seen[1].clear();
          ++accepted_;
          if (ctl < 0) closePair(pc, ctl);
        }
        continue;
      }
      for (int side = 0; side < 2; ++side) {
        const int from = side == 0 ? pc : ctl;  // side 0: PC -> controller
        const int to = side == 0 ? ctl : pc;
        if (from < 0 || !(p[1 + side].revents & (POLLIN | POLLHUP | POLLERR))) continue;
        char buf[1024];
        const ssize_t n = recv(from, buf, sizeof(buf), 0);
        if (n <= 0) {
          closePair(pc, ctl);
          break;
        }
        std::string chunk(buf, static_cast<std::size_t>(n));
        std::size_t forward = chunk.size();
        bool cut = false;
        {
          std::lock_guard<std::mutex> lk(mu_);
          const Dir d = side == 0 ? ToController : ToPc;
          if (!cut_pattern_.empty() && d == cut_dir_) {
            const std::size_t before = seen[side].size();
            seen[side] += chunk;
            const auto at = seen[side].find(cut_pattern_);
            if (at != std::string::npos) {
              const std::size_t end = at + cut_pattern_.size() + cut_extra_;
              if (end <= before + chunk.size()) {
                forward = end > before ? end - before : 0;
                cut = true;
                cut_pattern_.clear();
              }
            }
          }
          if (side == 0) log_.append(chunk, 0, forward);
        }
        ::send(to, chunk.data(), forward, MSG_NOSIGNAL);
        if (cut) {
          std::this_thread::sleep_for(20ms);
          closePair(pc, ctl);
          ++cuts_;
          break;
        }
      }
    }
    closePair(pc, ctl);
  }

  int up_port_;
  int port_ = 0;
  int lfd_ = -1;
  std::atomic<bool> stop_{false};
  std::atomic<int> cuts_{0}, accepted_{0};
  mutable std::mutex mu_;
  Dir cut_dir_ = ToPc;
  std::string cut_pattern_;
  std::size_t cut_extra_ = 0;
  std::string log_;
  std::thread thread_;
};

}  // namespace binpick::testing
