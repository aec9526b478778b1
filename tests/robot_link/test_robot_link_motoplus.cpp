// MotoPlusLink against binpick-controller-sim (child process) on loopback: full cycles,
// torn lines, a silent peer, controller restarts, refusals on both sides, garbage.
#include <gtest/gtest.h>

#include <functional>
#include <future>
#include <random>

#include "core/config_io.hpp"
#include "robot_link/line_protocol.hpp"
#include "robot_link/motoplus_link.hpp"
#include "robot_link/robot_link.hpp"
#include "support/link_test_support.hpp"

namespace {

using namespace binpick;
using namespace binpick::testing;
using K = RobotEventKind;

/// How long a test waits for what it expects (a loaded 2-core machine runs everything slowly).
/// A wait ends as soon as its condition holds: this bounds only a failing test.
constexpr std::chrono::seconds kWait{30};
/// The same for one line on a raw socket (RawClient::line), in ms.
constexpr int kLineMs = 30000;

/// How often `what` occurs in `text`.
std::size_t occurrences(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}


RobotLinkConfig fastConfig(int port) {
  RobotLinkConfig c;
  c.kind = "motoplus";
  c.port = port;
  c.motoplus.connect_timeout_ms = 300;
  c.motoplus.heartbeat_ms = 100;
  c.motoplus.heartbeat_timeout_ms = 500;
  c.motoplus.answer_timeout_ms = 1000;
  c.motoplus.reconnect_min_ms = 20;
  c.motoplus.reconnect_max_ms = 200;
  c.motoplus.busy_retry_ms = 30;
  c.motoplus.secret_file = testSecretFile();
  return c;
}

const std::vector<K> kCycle = {K::Accepted, K::Picked, K::Clear, K::Placed};

struct Linked {
  explicit Linked(const RobotLinkConfig& c) : link(c) { link.setListener(rec.listener()); }
  Recorder rec;
  MotoPlusLink link;
};

TEST(MotoPlusLink, FullCycleAndQueuedPicksRunOnceInOrder) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  auto made = makeRobotLink(fastConfig(sim.port()));
  Recorder rec;
  made->setListener(rec.listener());
  ASSERT_TRUE(waitUntil([&] { return made->ready(); }, kWait)) << made->describeState();
  ASSERT_TRUE(made->submit(downPick(1)));
  ASSERT_TRUE(rec.waitFor(K::Placed, 1, kWait)) << rec.dump();
  EXPECT_EQ(rec.kinds(1), kCycle);
  // three at once: the controller may answer busy; all run, once each, in order
  for (std::uint64_t id = 2; id <= 4; ++id) ASSERT_TRUE(made->submit(downPick(id, 500 + 10.0 * id)));
  ASSERT_TRUE(rec.waitFor(K::Placed, 4, kWait)) << rec.dump();
  for (std::uint64_t id = 2; id <= 4; ++id) EXPECT_EQ(rec.kinds(id), kCycle) << id;
  EXPECT_EQ(rec.count(K::Disconnected), 0);
  made->stop();
  EXPECT_FALSE(made->ready());
  EXPECT_FALSE(made->submit(downPick(9)));
  const auto s = sim.terminate();
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.taken, 4u);
  EXPECT_EQ(s.placed, 4u);
}

TEST(MotoPlusLink, AnswerTornMidLineIsDroppedThenResentAndNotExecutedTwice) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  CuttingProxy proxy(sim.port());
  proxy.cutAfter(CuttingProxy::ToPc, "ACK 1", 0);  // the PC sees "ACK 1" with no LF, then EOF
  Linked l(fastConfig(proxy.port()));
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait));
  ASSERT_TRUE(l.link.submit(downPick(1)));
  ASSERT_TRUE(l.rec.waitFor(K::Placed, 1, kWait)) << l.rec.dump();
  EXPECT_EQ(proxy.cuts(), 1);
  EXPECT_GE(l.rec.count(K::Disconnected), 1);
  EXPECT_EQ(l.rec.kinds(1), kCycle);  // one Accepted: the torn ACK was never taken for one
  EXPECT_GE(l.link.stats().resends, 1u);
  const std::string sent = proxy.toControllerLog();
  std::size_t picks = 0;
  for (auto at = sent.find("PICK 1 "); at != std::string::npos; at = sent.find("PICK 1 ", at + 1))
    ++picks;
  EXPECT_EQ(picks, 2u);  // the original and the resend after reconnect
  const auto s = sim.terminate();
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.taken, 1u);  // answered from memory, not moved twice
}

TEST(MotoPlusLink, RequestTornMidLineIsNeverExecutedHalf) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  CuttingProxy proxy(sim.port());
  proxy.cutAfter(CuttingProxy::ToController, "PICK 1 ", 25);  // half a PICK, then close
  Linked l(fastConfig(proxy.port()));
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait));
  ASSERT_TRUE(l.link.submit(downPick(1)));
  ASSERT_TRUE(l.rec.waitFor(K::Placed, 1, kWait)) << l.rec.dump();
  EXPECT_EQ(proxy.cuts(), 1);
  EXPECT_EQ(l.rec.kinds(1), kCycle);
  EXPECT_GE(proxy.accepted(), 2);
  const auto s = sim.terminate();
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.taken, 1u);
}

TEST(MotoPlusLink, SilentPeerTimesOutThenReconnects) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  Linked l(fastConfig(sim.port()));
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait));
  const auto t0 = Clock::now();
  sim.pause();  // the TCP connection stays open, nothing answers
  ASSERT_TRUE(l.rec.waitFor(K::Disconnected, ~0ULL, kWait)) << l.rec.dump();
  const auto took = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t0);
  EXPECT_GE(took.count(), 400);  // not before heartbeat_timeout_ms (500); no upper bound: load
  EXPECT_NE(l.rec.events().front().reason.find("heartbeat"), std::string::npos) << l.rec.dump();
  EXPECT_FALSE(l.link.ready());
  sim.resume();
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait)) << l.link.describeState();
  EXPECT_GE(l.link.stats().connects, 2u);
  ASSERT_TRUE(l.link.submit(downPick(1)));
  ASSERT_TRUE(l.rec.waitFor(K::Placed, 1, kWait)) << l.rec.dump();
  EXPECT_EQ(l.rec.kinds(1), kCycle);
}

TEST(MotoPlusLink, PcHeartbeatsKeepAQuietControllerAlive) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0, {"--heartbeat-ms", "60000"}));  // controller never volunteers
  Linked l(fastConfig(sim.port()));
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait));
  // > 2 x heartbeat_timeout_ms of link time: the PC sends a heartbeat only heartbeat_ms
  // (100) after it last sent anything, so 12 of them span at least 1.2 s
  ASSERT_TRUE(waitUntil([&] { return l.link.stats().heartbeats_sent >= 12; }, kWait))
      << l.link.describeState();
  EXPECT_EQ(l.rec.count(K::Disconnected), 0) << l.rec.dump();
  EXPECT_GE(l.link.stats().heartbeats_sent, 5u);
  EXPECT_EQ(l.link.stats().connects, 1u);
}

TEST(MotoPlusLink, ControllerKilledBeforeAnsweringIsResentToTheNewOneAndRunsOnce) {
  SimProcess a;
  ASSERT_TRUE(a.start(0, 0));
  const int port = a.port(), hses = a.hsesPort();
  Linked l(fastConfig(port));
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait));
  a.pause();  // the PICK reaches the socket buffer but is never read
  ASSERT_TRUE(l.link.submit(downPick(1)));
  // the link has written the PICK to the socket (it counts as sent, waiting for its answer),
  // or, on a machine slow enough to miss that, already given up on the silent controller
  ASSERT_TRUE(waitUntil(
      [&] {
        return l.link.describeState().find(" sent=1 ") != std::string::npos ||
               l.rec.count(K::Disconnected, 1) > 0;
      },
      kWait))
      << l.link.describeState();
  a.kill9();  // gone with its RAM: the PICK was never executed there
  ASSERT_TRUE(l.rec.waitFor(K::Disconnected, 1, kWait)) << l.rec.dump();
  SimProcess b;
  ASSERT_TRUE(b.start(port, hses));
  ASSERT_TRUE(l.rec.waitFor(K::Placed, 1, kWait)) << l.rec.dump();
  EXPECT_EQ(l.rec.kinds(1), kCycle);
  EXPECT_GE(l.link.stats().resends, 1u);
  const auto s = b.terminate();
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.taken, 1u);
  EXPECT_EQ(s.placed, 1u);
}

TEST(MotoPlusLink, AcceptedPickLostInControllerRestartEndsFailedNotForgotten) {
  SimProcess a;
  ASSERT_TRUE(a.start(0, 0, {"--pick-ms", "60000"}));  // still moving whenever the kill comes
  const int port = a.port(), hses = a.hsesPort();
  Linked l(fastConfig(port));
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait));
  ASSERT_TRUE(l.link.submit(downPick(1)));
  ASSERT_TRUE(l.rec.waitFor(K::Accepted, 1, kWait));
  a.kill9();  // mid-motion
  SimProcess b;
  ASSERT_TRUE(b.start(port, hses));
  ASSERT_TRUE(l.rec.waitFor(K::Failed, 1, kWait)) << l.rec.dump();
  EXPECT_EQ(l.rec.reason(K::Failed, 1), "lost_in_controller_restart");
  ASSERT_TRUE(l.link.submit(downPick(2)));  // the link goes on with the new controller
  ASSERT_TRUE(l.rec.waitFor(K::Placed, 2, kWait)) << l.rec.dump();
  EXPECT_EQ(l.rec.count(K::Placed, 1), 0);
  const auto s = b.terminate();
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.taken, 1u);  // pick 1 was not resent to the new controller
}

// A client reconnecting every few ms (a careless telnet, an attacker) must not take the robot
// away: the controller keeps the connection it serves, the intruder gets NAK 0 in_use each
// time and nothing else, and the link is never disturbed.
TEST(MotoPlusLink, IntruderReconnectingInALoopDoesNotDisturbIt) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  Linked l(fastConfig(sim.port()));
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait)) << l.link.describeState();
  std::atomic<bool> stop{false};
  std::atomic<int> refused{0}, other{0};
  std::thread intruder([&] {
    while (!stop) {
      RawClient c(sim.port());
      if (!c.ok()) continue;
      // what a careless colleague types into telnet: requests, a HELLO without the secret
      c.send("STATUS 1\nPICK 9 1 0 0 600 0 -1 0 100 0 0 -1 -400\nHELLO 2 2 intruder\n");
      const std::string first = c.line(kLineMs);
      (first == "NAK 0 in_use" ? refused : other)++;
      std::this_thread::sleep_for(5ms);
    }
  });
  constexpr std::uint64_t kPicks = 6;
  for (std::uint64_t id = 1; id <= kPicks; ++id) {
    ASSERT_TRUE(l.link.submit(downPick(id, 500 + 10.0 * id)));
    ASSERT_TRUE(l.rec.waitFor(K::Placed, id, kWait)) << l.rec.dump();
  }
  ASSERT_TRUE(waitUntil([&] { return refused.load() >= 20; }, kWait));
  stop = true;
  intruder.join();
  for (std::uint64_t id = 1; id <= kPicks; ++id) EXPECT_EQ(l.rec.kinds(id), kCycle) << id;
  EXPECT_EQ(l.rec.count(K::Disconnected), 0) << l.rec.dump();
  EXPECT_EQ(l.link.stats().connects, 1u);
  EXPECT_EQ(other.load(), 0);
  const auto s = sim.terminate();
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.taken, kPicks);  // the intruder's PICK 9 never ran
  EXPECT_EQ(s.placed, kPicks);
}

// A pick the controller PLACED while its event was lost with the connection is counted placed
// (the journal's answer), not lost_in_controller_restart.
TEST(MotoPlusLink, PickPlacedWhileTheConnectionWasDownIsCountedPlaced) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  CuttingProxy proxy(sim.port());
  proxy.cutAfter(CuttingProxy::ToPc, "PLACED 1", 0);  // the line never reaches the PC whole
  Linked l(fastConfig(proxy.port()));
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait)) << l.link.describeState();
  ASSERT_TRUE(l.link.submit(downPick(1)));
  ASSERT_TRUE(l.rec.waitFor(K::Placed, 1, kWait)) << l.rec.dump();
  EXPECT_EQ(proxy.cuts(), 1);
  EXPECT_EQ(l.rec.kinds(1), kCycle);
  EXPECT_EQ(l.rec.count(K::Failed, 1), 0);
  EXPECT_GE(l.link.stats().journal_answers, 1u);
  EXPECT_EQ(l.link.stats().connects, 2u);
  const auto s = sim.terminate();
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.taken, 1u);
  EXPECT_EQ(s.placed, 1u);
}

// A failed pick whose end was lost the same way is counted failed, with the controller's reason.
TEST(MotoPlusLink, PickFailedWhileTheConnectionWasDownIsCountedFailed) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0, {"--fail-rate", "1"}));
  CuttingProxy proxy(sim.port());
  proxy.cutAfter(CuttingProxy::ToPc, "FAILED 1", 0);
  Linked l(fastConfig(proxy.port()));
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait)) << l.link.describeState();
  ASSERT_TRUE(l.link.submit(downPick(1)));
  ASSERT_TRUE(l.rec.waitFor(K::Failed, 1, kWait)) << l.rec.dump();
  EXPECT_EQ(l.rec.reason(K::Failed, 1), "vacuum");
  ASSERT_TRUE(l.rec.waitFor(K::Clear, 1, kWait)) << l.rec.dump();
  EXPECT_EQ(l.rec.count(K::Failed, 1), 1);
}

// The shared secret: a link with another one is refused at HELLO and never moves the robot.
TEST(MotoPlusLink, WrongSecretIsRefusedAndNothingMoves) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  RobotLinkConfig c = fastConfig(sim.port());
  c.motoplus.secret_file = ::testing::TempDir() + "/wrong_secret_" + std::to_string(getpid());
  {
    FILE* f = std::fopen(c.motoplus.secret_file.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("not-the-controllers-secret\n", f);
    std::fclose(f);
    ::chmod(c.motoplus.secret_file.c_str(), 0600);
  }
  Linked l(c);
  ASSERT_TRUE(l.link.submit(downPick(1)));
  ASSERT_TRUE(waitUntil(
      [&] { return l.link.describeState().find("NAK auth") != std::string::npos; }, kWait))
      << l.link.describeState();
  EXPECT_FALSE(l.link.ready());
  l.link.stop();
  EXPECT_EQ(l.rec.count(K::Accepted, 1), 0);
  const auto s = sim.terminate();
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.taken, 0u);
  std::remove(c.motoplus.secret_file.c_str());
}

// The secret file: it must exist, be private to its owner and hold 16-128 bytes; the error names
// the key and the file, never the secret.
TEST(MotoPlusLink, SecretFileIsChecked) {
  RobotLinkConfig c = fastConfig(1);
  const std::string path = ::testing::TempDir() + "/secret_check_" + std::to_string(getpid());
  auto write = [&](const char* text, mode_t mode) {
    FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(text, f);
    std::fclose(f);
    ::chmod(path.c_str(), mode);
  };
  auto error = [&]() -> std::string {
    c.motoplus.secret_file = path;
    try {
      MotoPlusLink link(c);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  write("a-secret-long-enough-1234", 0644);
  std::string e = error();
  EXPECT_NE(e.find("robot.motoplus.secret_file"), std::string::npos) << e;
  EXPECT_NE(e.find("chmod 600"), std::string::npos) << e;
  EXPECT_EQ(e.find("a-secret-long-enough"), std::string::npos) << e;
  write("short\n", 0600);
  e = error();
  EXPECT_NE(e.find("expected 16 to 128"), std::string::npos) << e;
  EXPECT_EQ(e.find("short"), std::string::npos) << e;
  std::remove(path.c_str());
  e = error();
  EXPECT_NE(e.find(path), std::string::npos) << e;
  c.motoplus.secret_file = "";
  EXPECT_THROW(MotoPlusLink link(c), ConfigError);
}

// The listen queue holds several connections (a backlog of 1 makes rapid connects wait for a
// SYN retry): with the controller stopped, six connects complete in its queue.
TEST(MotoPlusLink, ListenQueueHoldsSeveralConnects) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  sim.pause();
  constexpr int kConns = 6;
  std::vector<int> fds;
  for (int k = 0; k < kConns; ++k) {
    const int fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(sim.port()));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    (void)!connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a));
    fds.push_back(fd);
  }
  int connected = 0;
  for (int fd : fds) {
    pollfd p{fd, POLLOUT, 0};
    int err = -1;
    socklen_t len = sizeof(err);
    if (poll(&p, 1, 10000) == 1 && getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len) == 0 &&
        err == 0)
      ++connected;
  }
  EXPECT_EQ(connected, kConns);  // a backlog of 1 completes only 2 while the controller sleeps
  sim.resume();
  int refused = 0, served = 0;
  for (int fd : fds) {  // all kept open: a closed served one would let the next in
    std::string got;
    char ch;
    pollfd p{fd, POLLIN, 0};
    while (poll(&p, 1, kLineMs) == 1 && recv(fd, &ch, 1, 0) == 1 && ch != '\n') got += ch;
    if (got == "NAK 0 in_use") ++refused;
    if (got == "HELLO 0 2 binpick-fs100") ++served;
  }
  for (int fd : fds) close(fd);
  EXPECT_EQ(served, 1);  // one is served, the others told why they are not
  EXPECT_EQ(refused, kConns - 1);
}

TEST(MotoPlusLink, PcRefusesBadPosesWithoutSending) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  CuttingProxy proxy(sim.port());  // records what reaches the controller
  Linked l(fastConfig(proxy.port()));
  ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait));
  l.link.submit(downPick(1, 9000, 0, -400));  // outside the box
  PickRequest skew = downPick(2);
  skew.T_rob_pick.linear()(0, 1) = 0.05;  // not a rotation
  l.link.submit(skew);
  PickRequest mirror = downPick(3);
  mirror.T_rob_pick.linear()(2, 2) = 1.0;  // det < 0
  l.link.submit(mirror);
  PickRequest nan = downPick(4);
  nan.T_rob_pick.translation().x() = std::nan("");
  l.link.submit(nan);
  l.link.submit(downPick(5, 600, 100, 450));  // grasp inside, approach point 80 mm higher: outside
  l.link.submit(downPick(5));                 // id 5 was refused above, so it may be used now
  ASSERT_TRUE(l.rec.waitFor(K::Placed, 5, kWait)) << l.rec.dump();
  l.link.submit(downPick(5));  // reused id
  ASSERT_TRUE(waitUntil([&] { return l.rec.count(K::Rejected, 5) == 2; }, kWait)) << l.rec.dump();
  EXPECT_EQ(l.rec.reason(K::Rejected, 1).rfind("workspace", 0), 0u) << l.rec.dump();
  EXPECT_EQ(l.rec.reason(K::Rejected, 2).rfind("not_orthonormal", 0), 0u);
  EXPECT_EQ(l.rec.reason(K::Rejected, 3).rfind("not_orthonormal", 0), 0u);
  EXPECT_EQ(l.rec.reason(K::Rejected, 4).rfind("nan", 0), 0u);
  EXPECT_EQ(l.rec.reason(K::Rejected, 5).rfind("workspace", 0), 0u);
  EXPECT_EQ(l.rec.kinds(5), (std::vector<K>{K::Rejected, K::Accepted, K::Picked, K::Clear,
                                            K::Placed, K::Rejected}));
  // Whatever the link sent up to now has reached the proxy once a heartbeat queued after this
  // point has (one connection, in order): the link queues a heartbeat after any line due.
  const std::uint64_t heartbeats = l.link.stats().heartbeats_sent;
  ASSERT_TRUE(waitUntil(
      [&] { return occurrences(proxy.toControllerLog(), "HEARTBEAT ") > heartbeats; }, kWait))
      << proxy.toControllerLog();
  const std::string sent = proxy.toControllerLog();
  for (const char* never : {"PICK 1 ", "PICK 2 ", "PICK 3 ", "PICK 4 "})
    EXPECT_EQ(sent.find(never), std::string::npos) << never;
  std::size_t n5 = 0;
  for (auto at = sent.find("PICK 5 "); at != std::string::npos; at = sent.find("PICK 5 ", at + 1))
    ++n5;
  EXPECT_EQ(n5, 1u);
}

TEST(MotoPlusLink, ControllerRefusesBadPosesToo) {
  SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  {  // raw socket: no PC check at all
    RawClient c(sim.port());
    ASSERT_TRUE(c.ok());
    EXPECT_EQ(c.signIn("raw", kTestSecret, kLineMs), "HELLO 1 2 binpick-fs100");
    ASSERT_TRUE(c.send("PICK 7 1 0 0 9000 0 -1 0 100 0 0 -1 -400 80\n"));
    EXPECT_EQ(c.line(kLineMs), "NAK 7 workspace");
    ASSERT_TRUE(c.send("PICK 8 1 0.05 0 600 0 -1 0 100 0 0 -1 -400 80\n"));
    EXPECT_EQ(c.line(kLineMs), "NAK 8 not_orthonormal");
    ASSERT_TRUE(c.send(line::formatPick(9, downPick(9, 600, 100, 480).T_rob_pick, 80)));
    EXPECT_EQ(c.line(kLineMs), "NAK 9 workspace");  // the approach point is above the box
  }
  {  // the link with its PC check opened wide: the controller's NAK becomes Rejected
    RobotLinkConfig c = fastConfig(sim.port());
    c.limits.ortho_tol = 1.0;
    c.limits.workspace_min_mm = Eigen::Vector3d::Constant(-1e5);
    c.limits.workspace_max_mm = Eigen::Vector3d::Constant(1e5);
    Linked l(c);
    ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait));
    l.link.submit(downPick(1, 9000, 0, -400));
    PickRequest skew = downPick(2);
    skew.T_rob_pick.linear()(0, 1) = 0.05;
    l.link.submit(skew);
    ASSERT_TRUE(l.rec.waitFor(K::Rejected, 2, kWait)) << l.rec.dump();
    EXPECT_EQ(l.rec.reason(K::Rejected, 1), "workspace");
    EXPECT_EQ(l.rec.reason(K::Rejected, 2), "not_orthonormal");
    EXPECT_EQ(l.rec.kinds(1), std::vector<K>{K::Rejected});
  }
  const auto s = sim.terminate();
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.taken, 0u);
}

// A scripted controller that answers HELLO, then floods garbage around a valid cycle.
TEST(MotoPlusLink, GarbageFromThePeerNeverCrashesOrConfusesTheClient) {
  int port = 0;
  const int lfd = listenTcp(port);
  ASSERT_GE(lfd, 0);
  // The peer keeps the connection open until the client's checks are done.
  std::promise<void> checked;
  std::shared_future<void> checked_done = checked.get_future().share();
  std::thread peer([&, checked_done] {
    const int c = accept(lfd, nullptr, nullptr);
    auto send = [&](const std::string& s) { ::send(c, s.data(), s.size(), MSG_NOSIGNAL); };
    send("HELLO 0 2 binpick-fs100\nCHALLENGE 0 00112233445566778899aabbccddeeff\n");
    std::string in;
    char buf[512];
    std::mt19937 rng(7);
    bool answered_pick = false;
    const auto end = Clock::now() + kWait;
    while (Clock::now() < end && !answered_pick) {
      pollfd p{c, POLLIN, 0};
      if (poll(&p, 1, 50) != 1) continue;
      const ssize_t n = recv(c, buf, sizeof(buf), 0);
      if (n <= 0) break;
      in.append(buf, static_cast<std::size_t>(n));
      std::size_t nl;
      while ((nl = in.find('\n')) != std::string::npos) {
        const std::string l = in.substr(0, nl);
        in.erase(0, nl + 1);
        if (l.rfind("HELLO ", 0) == 0) {
          send(std::string("\x00\x01\xff garbage\n", 12));
          send("HELLO " + l.substr(6, l.find(' ', 6) - 6) + " 2 binpick-fs100\n");
          send(std::string(10000, 'x') + "\n");  // far too long
          const char* junk[] = {"ACK 99 P501",
                                "ACK 1",
                                "ack 1 P501",
                                "ACK 1 P501 extra",
                                "ACK -1 P501",
                                "ACK 1234567890 P501",
                                "NAK 1",
                                "PICKED",
                                "PICKED 1 2",
                                "STATUS 1 pending=x active=0 queued=0",
                                "CLEAR 1.0",
                                "FAILED 1 bad reason",
                                "ACK 1 P\xc3\xa9",
                                "POSE 0 P500 1 2 3",
                                "PLACED 0x1",
                                "\r",
                                "",
                                "ACK\t\t",
                                "HEARTBEAT 1 2",
                                "ACK 00000000001x P501"};
          for (const char* j : junk) send(std::string(j) + "\n");
          for (int k = 0; k < 200; ++k) {  // random bytes, LF-terminated lines
            std::string r(static_cast<std::size_t>(rng() % 60), ' ');
            for (auto& ch : r) ch = static_cast<char>(rng() % 256);
            std::replace(r.begin(), r.end(), '\n', ' ');
            if (r.rfind("ACK", 0) == 0 || r.rfind("NAK", 0) == 0) r[0] = '#';
            send(r + "\n");
          }
        } else if (l.rfind("PICK 1 ", 0) == 0) {
          send("ACK 1 P501\nPICKED 1\nCLEAR 1\nPLACED 1\n");
          answered_pick = true;
        }
      }
    }
    (void)checked_done.wait_for(kWait);
    close(c);
  });
  struct Join {
    std::thread& t;
    ~Join() { t.join(); }
  } join{peer};
  struct Checked {  // set before the join, whatever the test's path
    std::promise<void>& p;
    bool set;
    void operator()() {
      if (!set) p.set_value();
      set = true;
    }
    ~Checked() { (*this)(); }
  } done_checking{checked, false};
  {
    RobotLinkConfig c = fastConfig(port);
    c.motoplus.heartbeat_timeout_ms = 2000;
    Linked l(c);
    ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait)) << l.link.describeState();
    ASSERT_TRUE(l.link.submit(downPick(1)));
    ASSERT_TRUE(l.rec.waitFor(K::Placed, 1, kWait)) << l.rec.dump();
    EXPECT_EQ(l.rec.kinds(1), kCycle);
    EXPECT_GE(l.link.stats().garbage_lines, 200u);
    EXPECT_GE(l.link.stats().unknown_seq, 1u);  // ACK 99
    EXPECT_TRUE(l.link.ready());
    done_checking();
  }
  close(lfd);
}

/// One connection of a scripted controller on `lfd`: the challenge, the answer to the PC's HELLO,
/// then `on(line, send)` for every other line until it returns false or kWait passes.
void scriptedConnection(int lfd,
                        const std::function<bool(const std::string&,
                                                 const std::function<void(const std::string&)>&)>& on) {
  pollfd a{lfd, POLLIN, 0};
  if (poll(&a, 1, static_cast<int>(std::chrono::milliseconds(kWait).count())) != 1) return;
  const int c = accept(lfd, nullptr, nullptr);
  if (c < 0) return;
  const std::function<void(const std::string&)> send = [c](const std::string& s) {
    ::send(c, s.data(), s.size(), MSG_NOSIGNAL);
  };
  send("HELLO 0 2 binpick-fs100\nCHALLENGE 0 00112233445566778899aabbccddeeff\n");
  std::string in;
  char buf[512];
  const auto end = Clock::now() + kWait;
  for (bool more = true; more && Clock::now() < end;) {
    pollfd p{c, POLLIN, 0};
    if (poll(&p, 1, 50) != 1) continue;
    const ssize_t n = recv(c, buf, sizeof(buf), 0);
    if (n <= 0) break;
    in.append(buf, static_cast<std::size_t>(n));
    for (std::size_t nl; more && (nl = in.find('\n')) != std::string::npos;) {
      const std::string l = in.substr(0, nl);
      in.erase(0, nl + 1);
      if (l.rfind("HELLO ", 0) == 0)
        send("HELLO " + l.substr(6, l.find(' ', 6) - 6) + " 2 binpick-fs100\n");
      else
        more = on(l, send);
    }
  }
  close(c);
}

// After a reconnect the journal may answer "picked" before the controller sends the PICKED it
// queued while the connection was down: the link reports the pick held once, not twice (the
// hooks would take a second part out of their bin).
TEST(MotoPlusLink, PickedFromTheJournalAndThenLiveIsReportedOnce) {
  int port = 0;
  const int lfd = listenTcp(port);
  ASSERT_GE(lfd, 0);
  std::thread peer([&] {
    // the first connection accepts PICK 1 and drops
    scriptedConnection(lfd, [](const std::string& l, const auto& send) {
      if (l.rfind("PICK 1 ", 0) != 0) return true;
      send("ACK 1 P501\n");
      return false;
    });
    // the second answers the PC's question from the journal, then sends the queued events
    scriptedConnection(lfd, [](const std::string& l, const auto& send) {
      if (l.rfind("JOURNAL ", 0) != 0) return true;
      const std::string q = l.substr(8, l.find(' ', 8) - 8);
      send("JOURNAL " + q + " 1 picked\nPICKED 1\nCLEAR 1\nPLACED 1\n");
      return false;
    });
  });
  struct Join {
    std::thread& t;
    ~Join() { t.join(); }
  } join{peer};
  {
    Linked l(fastConfig(port));
    ASSERT_TRUE(waitUntil([&] { return l.link.ready(); }, kWait)) << l.link.describeState();
    ASSERT_TRUE(l.link.submit(downPick(1)));
    ASSERT_TRUE(l.rec.waitFor(K::Placed, 1, kWait)) << l.rec.dump();
    EXPECT_EQ(l.rec.kinds(1), kCycle) << l.rec.dump();
    EXPECT_EQ(l.link.stats().journal_answers, 1u);
    EXPECT_EQ(l.link.stats().repeated_events, 1u);
    EXPECT_EQ(l.link.stats().connects, 2u);
  }
  close(lfd);
}

// The link's thread starts connecting in its constructor; what it reports before the owner
// sets the listener (here: the refused connection) is delivered when it does, not lost.
TEST(MotoPlusLink, EventsBeforeTheListenerIsSetAreDeliveredToIt) {
  int port = 0;
  const int reserved = reserveTcpPort(port);
  ASSERT_GE(reserved, 0);
  MotoPlusLink link(fastConfig(port));
  ASSERT_TRUE(
      waitUntil([&] { return link.describeState().find("refused") != std::string::npos; }, kWait))
      << link.describeState();
  Recorder rec;
  link.setListener(rec.listener());
  EXPECT_EQ(rec.count(K::Disconnected), 1) << rec.dump();
  link.stop();
  close(reserved);
}

TEST(MotoPlusLink, UnreachableControllerReportsOnceAndBacksOff) {
  int port = 0;
  const int reserved = reserveTcpPort(port);  // nobody listens, and no other test gets it
  ASSERT_GE(reserved, 0);
  RobotLinkConfig c = fastConfig(port);
  Linked l(c);
  ASSERT_TRUE(l.rec.waitFor(K::Disconnected, 0, kWait));
  // an observation window, not a synchronisation: the attempts in it (backoff 20, 40, 80, 160,
  // 200 ms ...) must report nothing more; a slower machine makes fewer, never a false failure
  std::this_thread::sleep_for(600ms);
  EXPECT_EQ(l.rec.count(K::Disconnected), 1);  // not once per attempt
  EXPECT_FALSE(l.link.ready());
  EXPECT_NE(l.link.describeState().find("refused"), std::string::npos) << l.link.describeState();
  // a pick submitted meanwhile waits, then goes out once a controller appears on that port
  ASSERT_TRUE(l.link.submit(downPick(1)));
  close(reserved);
  SimProcess sim;
  ASSERT_TRUE(sim.start(port, 0));
  ASSERT_TRUE(l.rec.waitFor(K::Placed, 1, kWait)) << l.rec.dump();
  EXPECT_EQ(l.rec.kinds(1), kCycle);
}

}  // namespace
