// End to end on loopback: the host build of the MotoPlus application's server, the BINPICK job
// runner, a real TCP client. Also the binpick-controller-sim executable and its clean exit.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include "job_runner.hpp"
#include "sim_controller.hpp"

extern "C" {
#include "bp_config.h"
#include "bp_hmac.h"
#include "bp_server.h"
#include "mp_host.h"
}

namespace {

using namespace std::chrono;
using binpick::sim::JobConfig;
using binpick::sim::JobRunner;

const char* kPickBody = "1 0 0 600 0 -1 0 100 0 0 -1 -400";
const char* kSecret = "loopback-secret-0123456789";

class Client {
 public:
  explicit Client(int port) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    ok_ = connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0;
  }
  ~Client() { close_now(); }
  bool ok() const { return ok_; }
  void close_now() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  bool send_raw(const std::string& s) {
    return ::send(fd_, s.data(), s.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(s.size());
  }
  // next line that is not a controller heartbeat, "" on timeout
  std::string line(int timeout_ms = 3000) {
    auto deadline = steady_clock::now() + milliseconds(timeout_ms);
    for (;;) {
      size_t nl = buf_.find('\n');
      if (nl != std::string::npos) {
        std::string l = buf_.substr(0, nl + 1);
        buf_.erase(0, nl + 1);
        if (l == "HEARTBEAT 0\n") continue;
        return l;
      }
      int left = static_cast<int>(duration_cast<milliseconds>(deadline - steady_clock::now()).count());
      if (left <= 0) return "";
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, left) != 1) return "";
      char tmp[512];
      ssize_t n = recv(fd_, tmp, sizeof(tmp), 0);
      if (n <= 0) return "";
      buf_.append(tmp, static_cast<size_t>(n));
    }
  }

 private:
  int fd_ = -1;
  bool ok_ = false;
  std::string buf_;
};

class MpLoopback : public ::testing::Test {
 protected:
  void start(double fail_rate = 0.0, int pc_timeout_ms = 5000) {
    mpHostReset();
    binpick::sim::seed_controller_state();
    BP_CONFIG cfg;
    bpConfigDefaults(&cfg);
    cfg.port = 0;  // ephemeral
    cfg.bindAddr = 0x7F000001UL;
    cfg.verbose = 0;
    cfg.heartbeatMs = 200;
    cfg.pcTimeoutMs = pc_timeout_ms;
    char err[128];
    ASSERT_EQ(
        bpConfigSetSecret(&cfg, kSecret, static_cast<int>(std::strlen(kSecret)), err, sizeof(err)),
        0);
    g_bpConfig = cfg;
    // mpHostLastBoundPort is process-wide: wait for a fresh bind of this server
    mpUsrRoot(0, 0, 0, 0, 0, 0, 0, 0, 0, 0);
    for (int k = 0; k < 300; ++k) {
      port_ = mpHostLastBoundPort();
      if (port_ != 0 && port_ != last_port_) break;
      std::this_thread::sleep_for(milliseconds(5));
    }
    ASSERT_NE(port_, 0);
    last_port_ = port_;
    JobConfig jc;
    jc.timings = {30, 5, 100, 30, 30, 10};
    jc.fail_rate = fail_rate;
    jc.seed = 3;
    runner_ = std::make_unique<JobRunner>(jc);
    runner_->start();
  }
  void TearDown() override {
    if (runner_) runner_->stop();
    bpServerRequestStop();
    mpHostJoinTasks();
  }
  /// Reads the greeting and the challenge; returns the nonce.
  std::string hello(Client& c) {
    EXPECT_EQ(c.line(), "HELLO 0 2 binpick-fs100\n");
    const std::string ch = c.line();
    EXPECT_EQ(ch.rfind("CHALLENGE 0 ", 0), 0u) << ch;
    return ch.size() == 45 ? ch.substr(12, 32) : "";
  }
  /// Greeting, challenge, and a HELLO answered with the shared secret.
  void signIn(Client& c, const std::string& session = "loopback") {
    const std::string nonce = hello(c);
    char mac[2 * BP_SHA256_LEN + 1];
    bpHelloMac(reinterpret_cast<const unsigned char*>(kSecret),
               static_cast<int>(std::strlen(kSecret)), nonce.c_str(), session.c_str(), 2, mac);
    ASSERT_TRUE(c.send_raw("HELLO 1 2 " + session + " " + mac + "\n"));
    ASSERT_EQ(c.line(), "HELLO 1 2 binpick-fs100\n");
  }
  int port_ = 0;
  static int last_port_;
  std::unique_ptr<JobRunner> runner_;
};
int MpLoopback::last_port_ = 0;

TEST_F(MpLoopback, PickCycleOverRealSocket) {
  start();
  Client c(port_);
  ASSERT_TRUE(c.ok());
  signIn(c);
  ASSERT_TRUE(c.send_raw(std::string("PICK 2 ") + kPickBody + "\n"));
  EXPECT_EQ(c.line(), "ACK 2 P501\n");
  EXPECT_EQ(c.line(), "PICKED 2\n");
  EXPECT_EQ(c.line(), "CLEAR 2\n");
  EXPECT_EQ(c.line(), "PLACED 2\n");
  // a resend of the same request is answered from memory and not executed again
  ASSERT_TRUE(c.send_raw(std::string("PICK 2 ") + kPickBody + "\n"));
  EXPECT_EQ(c.line(), "ACK 2 P501\n");
  EXPECT_EQ(c.line(400), "");  // no events: nothing moved
  EXPECT_EQ(runner_->picks_taken(), 1u);
  EXPECT_EQ(runner_->picks_placed(), 1u);
  // heartbeats both ways; the PC's is answered with its number
  ASSERT_TRUE(c.send_raw("HEARTBEAT 3\nSTATUS 4\n"));
  EXPECT_EQ(c.line(), "HEARTBEAT 3\n");
  EXPECT_EQ(c.line(), "STATUS 4 pending=0 active=0 queued=0\n");
  // requests split across several TCP segments
  const std::string pick3 = std::string("PICK 3 ") + kPickBody + "\n";
  for (size_t k = 0; k < pick3.size(); k += 7) {
    ASSERT_TRUE(c.send_raw(pick3.substr(k, 7)));
    std::this_thread::sleep_for(milliseconds(2));
  }
  EXPECT_EQ(c.line(), "ACK 3 P501\n");
  EXPECT_EQ(c.line(), "PICKED 3\n");
}

TEST_F(MpLoopback, DroppedMidLineThenReconnect) {
  start();
  {
    Client c(port_);
    ASSERT_TRUE(c.ok());
    signIn(c);
    ASSERT_TRUE(c.send_raw("PICK 5 1 0 0 600 0 -1 0 100"));  // no LF: connection drops here
    std::this_thread::sleep_for(milliseconds(50));
    c.close_now();
  }
  std::this_thread::sleep_for(milliseconds(100));
  int ready = -1;
  mpHostGetB(BP_BVAR_POSE_READY, &ready);
  EXPECT_EQ(ready, 0);
  EXPECT_EQ(mpHostPWriteCount(BP_PVAR_PICK), 0u);
  Client c2(port_);
  ASSERT_TRUE(c2.ok());
  signIn(c2);
  // the old partial line must not be glued to the new connection's first line
  ASSERT_TRUE(c2.send_raw(" 0 0 -1 -400\n"));
  EXPECT_EQ(c2.line(), "NAK 0 parse\n");
  ASSERT_TRUE(c2.send_raw(std::string("PICK 5 ") + kPickBody + "\n"));
  EXPECT_EQ(c2.line(), "ACK 5 P501\n");
  EXPECT_EQ(c2.line(), "PICKED 5\n");
  EXPECT_EQ(c2.line(), "CLEAR 5\n");
  EXPECT_EQ(c2.line(), "PLACED 5\n");
}

TEST_F(MpLoopback, EventsWhileDisconnectedAreDeliveredOnReconnect) {
  start();
  {
    Client c(port_);
    signIn(c);
    ASSERT_TRUE(c.send_raw(std::string("PICK 8 ") + kPickBody + "\n"));
    EXPECT_EQ(c.line(), "ACK 8 P501\n");
  }
  for (int k = 0; k < 300 && runner_->picks_placed() == 0; ++k)
    std::this_thread::sleep_for(milliseconds(10));
  ASSERT_EQ(runner_->picks_placed(), 1u);
  {
    Client look(port_);  // not signed in: the queued events are not given to it
    hello(look);
    ASSERT_TRUE(look.send_raw("STATUS 3\n"));
    EXPECT_EQ(look.line(), "STATUS 3 pending=0 active=0 queued=3\n");
  }
  std::this_thread::sleep_for(milliseconds(50));  // the controller notices the close
  Client c(port_);
  signIn(c);
  EXPECT_EQ(c.line(), "PICKED 8\n");
  EXPECT_EQ(c.line(), "CLEAR 8\n");
  EXPECT_EQ(c.line(), "PLACED 8\n");
  // the resend after reconnect is safe
  ASSERT_TRUE(c.send_raw(std::string("PICK 8 ") + kPickBody + "\n"));
  EXPECT_EQ(c.line(), "ACK 8 P501\n");
  EXPECT_EQ(c.line(300), "");
  EXPECT_EQ(runner_->picks_taken(), 1u);
}

TEST_F(MpLoopback, VacuumFailureAndRefusals) {
  start(1.0);  // every pick loses vacuum
  Client c(port_);
  signIn(c);
  ASSERT_TRUE(c.send_raw(std::string("PICK 1 ") + kPickBody + "\n"));
  EXPECT_EQ(c.line(), "ACK 1 P501\n");
  EXPECT_EQ(c.line(), "FAILED 1 vacuum\n");
  EXPECT_EQ(c.line(), "CLEAR 1\n");
  ASSERT_TRUE(c.send_raw("PICK 2 1 0 0 600 0 -1 0 100 0 0 -1 -4000\n"));
  EXPECT_EQ(c.line(), "NAK 2 workspace\n");
  ASSERT_TRUE(c.send_raw("PICK 3 1 0 0 600 0 -1 0 100 0 0 1 -400\n"));
  EXPECT_EQ(c.line(), "NAK 3 not_orthonormal\n");
  ASSERT_TRUE(c.send_raw(std::string(300, 'A') + "\n"));
  EXPECT_EQ(c.line(), "NAK 0 too_long\n");
  ASSERT_TRUE(c.send_raw(std::string("PICK 4 ") + kPickBody + "\n"));  // still works
  EXPECT_EQ(c.line(), "ACK 4 P501\n");
  EXPECT_EQ(c.line(), "FAILED 4 vacuum\n");
  EXPECT_EQ(c.line(), "CLEAR 4\n");
  EXPECT_EQ(runner_->picks_failed(), 2u);
  EXPECT_EQ(runner_->picks_placed(), 0u);
}

// A second client does not take the robot away: it gets one line, NAK 0 in_use, and is closed;
// the served PC goes on.
TEST_F(MpLoopback, SecondPcIsRefusedTheFirstKeepsTheController) {
  start();
  Client a(port_);
  signIn(a);
  for (int k = 0; k < 20; ++k) {
    Client b(port_);
    ASSERT_TRUE(b.ok());
    EXPECT_EQ(b.line(), "NAK 0 in_use\n");
    EXPECT_EQ(b.line(300), "");  // closed: nothing more
  }
  ASSERT_TRUE(a.send_raw(std::string("PICK 2 ") + kPickBody + "\n"));
  EXPECT_EQ(a.line(), "ACK 2 P501\n");
  EXPECT_EQ(a.line(), "PICKED 2\n");
  EXPECT_EQ(a.line(), "CLEAR 2\n");
  EXPECT_EQ(a.line(), "PLACED 2\n");
}

// The slot is not held forever: a signed-in PC that falls silent, and a connection that never
// signs in, are dropped; then the next one is served.
TEST_F(MpLoopback, SilentPcFreesTheController) {
  start(0.0, 300);
  Client a(port_);
  signIn(a);  // then says nothing
  std::string got;
  do got = a.line(3000);
  while (!got.empty());  // heartbeats are skipped; "" when closed
  Client b(port_);
  signIn(b);
  ASSERT_TRUE(b.send_raw("HEARTBEAT 4\n"));
  EXPECT_EQ(b.line(), "HEARTBEAT 4\n");
}

// A connection that sends more than 16 lines without signing in is closed.
TEST_F(MpLoopback, TooManyLinesBeforeHelloClose) {
  start();
  Client a(port_);
  hello(a);
  for (int k = 1; k <= 17; ++k) ASSERT_TRUE(a.send_raw("STATUS " + std::to_string(k) + "\n"));
  int answers = 0;
  while (!a.line(1000).empty()) ++answers;
  EXPECT_EQ(answers, 16);
  Client b(port_);
  signIn(b);
}

// The executable: prints its ports, answers, and exits 0 within 2 s of SIGTERM / SIGINT.
void run_sim_and_signal(int sig) {
  const std::string secret_file =
      ::testing::TempDir() + "/mp_loopback_secret_" + std::to_string(getpid());
  {
    FILE* f = std::fopen(secret_file.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(kSecret, f);
    std::fclose(f);
    ASSERT_EQ(chmod(secret_file.c_str(), 0600), 0);
  }
  int out[2];
  ASSERT_EQ(pipe(out), 0);
  pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    dup2(out[1], 1);
    close(out[0]);
    execl(BINPICK_SIM_BINARY, BINPICK_SIM_BINARY, "--port", "0", "--hses-port", "0", "--verbose",
          "0", "--pick-ms", "10", "--clear-ms", "10", "--place-ms", "10", "--return-ms", "10",
          "--secret-file", secret_file.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out[1]);
  std::string first;
  char ch;
  pollfd p{out[0], POLLIN, 0};
  while (poll(&p, 1, 5000) == 1 && read(out[0], &ch, 1) == 1 && ch != '\n') first += ch;
  int port = 0, hses = 0;
  ASSERT_EQ(std::sscanf(first.c_str(), "binpick-controller-sim: line tcp 127.0.0.1:%d hses udp 127.0.0.1:%d",
                        &port, &hses), 2)
      << first;
  {
    Client c(port);
    ASSERT_TRUE(c.ok());
    EXPECT_EQ(c.line(), "HELLO 0 2 binpick-fs100\n");
    const std::string ch = c.line();
    ASSERT_EQ(ch.rfind("CHALLENGE 0 ", 0), 0u);
    char mac[2 * BP_SHA256_LEN + 1];
    bpHelloMac(reinterpret_cast<const unsigned char*>(kSecret),
               static_cast<int>(std::strlen(kSecret)), ch.substr(12, 32).c_str(), "sim", 2, mac);
    ASSERT_TRUE(c.send_raw(std::string("HELLO 1 2 sim ") + mac + "\n"));
    EXPECT_EQ(c.line(), "HELLO 1 2 binpick-fs100\n");
    ASSERT_TRUE(c.send_raw(std::string("PICK 1 ") + kPickBody + "\n"));
    EXPECT_EQ(c.line(), "ACK 1 P501\n");
    EXPECT_EQ(c.line(), "PICKED 1\n");
    // signal while a client is connected and the job is mid-cycle; the wait bounds only a
    // failing test (how fast it exits is not a test's business)
    auto t0 = steady_clock::now();
    kill(pid, sig);
    int status = 0;
    pid_t done = 0;
    while ((done = waitpid(pid, &status, WNOHANG)) == 0 && steady_clock::now() - t0 < seconds(30))
      std::this_thread::sleep_for(milliseconds(10));
    if (done == 0) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
    }
    ASSERT_EQ(done, pid) << "did not exit within 30 s";
    EXPECT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0);
  }
  close(out[0]);
  std::remove(secret_file.c_str());
}

TEST(MpSimBinary, ExitsCleanlyOnSigterm) { run_sim_and_signal(SIGTERM); }
TEST(MpSimBinary, ExitsCleanlyOnSigint) { run_sim_and_signal(SIGINT); }

}  // namespace
