// HsesLink / HsesClient against the simulator's HSES server and BINPICK job runner, run
// in-process WITHOUT the MotoPlus application (HSES mode: only the INFORM job runs on the
// controller, so nobody else answers B011).
#include <gtest/gtest.h>

#include <memory>
#include <random>

#include "job_runner.hpp"
#include "robot_link/hses_link.hpp"
#include "robot_link/robot_link.hpp"
#include "support/link_test_support.hpp"
#include "sim_controller.hpp"

extern "C" {
#include "bp_config.h"
#include "mp_host.h"
}

namespace {

using namespace binpick;
using namespace binpick::testing;
using K = RobotEventKind;

const std::vector<K> kCycle = {K::Accepted, K::Picked, K::Clear, K::Placed};


RobotLinkConfig hsesConfig(int port) {
  RobotLinkConfig c;
  c.kind = "hses";
  c.port = port;
  c.hses.timeout_ms = 40;
  c.hses.retries = 1;
  c.hses.poll_ms = 5;
  c.hses.status_ms = 50;
  c.hses.reconnect_min_ms = 20;
  c.hses.reconnect_max_ms = 100;
  return c;
}

class HsesSim : public ::testing::Test {
 protected:
  void start(double fail_rate = 0.0, bool small_reach = false) {
    mpHostReset();
    sim::seed_controller_state();
    ASSERT_TRUE(server_.start("127.0.0.1", 0));
    port_ = server_.port();
    sim::JobConfig jc;
    jc.timings = {60, 5, 200, 40, 40, 10};
    jc.fail_rate = fail_rate;
    if (small_reach) jc.reach.max[0] = 550.0;  // x > 550 mm is out of reach
    runner_ = std::make_unique<sim::JobRunner>(jc);
    runner_->start();
    // The job's thread marks it running; the tests read that state through HSES.
    ASSERT_TRUE(waitUntil([&] { return runner_->running(); }, 2s));
  }
  void TearDown() override {
    if (runner_) runner_->stop();
    server_.stop();
  }
  sim::HsesServer server_;
  std::unique_ptr<sim::JobRunner> runner_;
  int port_ = 0;
};

TEST_F(HsesSim, FullCycleWritesTheThesisPickIntoP501AndP502) {
  start();
  auto link = makeRobotLink(hsesConfig(port_));
  Recorder rec;
  link->setListener(rec.listener());
  ASSERT_TRUE(waitUntil([&] { return link->ready(); }, 1s)) << link->describeState();
  // the thesis' ICP pick (docs/yaskawa.md "Reference vectors")
  // -> X=647683 Y=-545 Z=-444563 Rx=-1561878 Ry=48306 Rz=-1340989
  PickRequest r;
  r.id = 7;
  r.T_rob_pick.linear() << -0.693440, -0.633349, 0.343557, -0.715602, 0.661083, -0.225637,
      -0.084212, -0.402307, -0.911632;
  r.T_rob_pick.translation() = Eigen::Vector3d(647.683288574, -0.545234680, -444.563415527);
  r.approach_mm = 80;
  ASSERT_TRUE(link->submit(r));
  ASSERT_TRUE(rec.waitFor(K::Placed, 7, 3s)) << rec.dump() << link->describeState();
  EXPECT_EQ(rec.kinds(7), kCycle);
  MP_P_VAR_BUFF p, a;
  ASSERT_EQ(mpHostGetP(BP_PVAR_PICK, &p), 0);
  ASSERT_EQ(mpHostGetP(BP_PVAR_APPROACH, &a), 0);
  const long want[6] = {647683, -545, -444563, -1561878, 48306, -1340989};
  for (int k = 0; k < 3; ++k) EXPECT_EQ(p.data[k], want[k]) << k;
  for (int k = 3; k < 6; ++k) EXPECT_NEAR(p.data[k], want[k], 60) << k;  // 6-digit matrix
  EXPECT_EQ(p.dtype, MP_ROBO_DTYPE);  // copied from the template P503
  EXPECT_EQ(p.tool_no, 1);
  // approach = grasp - 80 mm * a
  EXPECT_NEAR(a.data[0], 647683 - 80000 * 0.343557, 1.0);
  EXPECT_NEAR(a.data[2], -444563 + 80000 * 0.911632, 1.0);
  for (int k = 3; k < 6; ++k) EXPECT_EQ(a.data[k], p.data[k]);
  int ev = -1;
  mpHostGetB(BP_BVAR_EVENT, &ev);
  EXPECT_EQ(ev, 0);  // every event acknowledged
  EXPECT_EQ(runner_->picks_taken(), 1u);
  EXPECT_NE(link->describeState().find("ready"), std::string::npos);
}

TEST_F(HsesSim, QueuedPicksWaitForTheSlotAndRunOnceInOrder) {
  start();
  HsesLink link(hsesConfig(port_));
  Recorder rec;
  link.setListener(rec.listener());
  for (std::uint64_t id = 1; id <= 3; ++id) ASSERT_TRUE(link.submit(downPick(id, 500 + 20.0 * id)));
  ASSERT_TRUE(rec.waitFor(K::Placed, 3, 4s)) << rec.dump();
  for (std::uint64_t id = 1; id <= 3; ++id) EXPECT_EQ(rec.kinds(id), kCycle) << id;
  EXPECT_TRUE(waitUntil([&] { return runner_->picks_placed() == 3; }, 500ms));
  EXPECT_EQ(runner_->picks_taken(), 3u);
}

TEST_F(HsesSim, VacuumFailureIsFailedThenClear) {
  start(1.0);
  HsesLink link(hsesConfig(port_));
  Recorder rec;
  link.setListener(rec.listener());
  ASSERT_TRUE(link.submit(downPick(1)));
  ASSERT_TRUE(rec.waitFor(K::Clear, 1, 3s)) << rec.dump();
  EXPECT_EQ(rec.kinds(1), (std::vector<K>{K::Accepted, K::Failed, K::Clear}));
  EXPECT_EQ(rec.reason(K::Failed, 1), "vacuum");
  ASSERT_TRUE(link.submit(downPick(2)));  // the failed pick is finished; the next one runs
  ASSERT_TRUE(rec.waitFor(K::Clear, 2, 3s)) << rec.dump();
}

TEST_F(HsesSim, UnreachableTargetShowsTheControllersAlarm) {
  start(0.0, true);
  HsesLink link(hsesConfig(port_));
  Recorder rec;
  link.setListener(rec.listener());
  ASSERT_TRUE(link.submit(downPick(1)));  // inside the PC box, outside the robot's reach
  ASSERT_TRUE(rec.waitFor(K::Clear, 1, 2s)) << rec.dump();
  EXPECT_EQ(rec.reason(K::Failed, 1), "unreachable");
  EXPECT_TRUE(waitUntil([&] { return link.describeState().find("4400") != std::string::npos; },
                        1s))
      << link.describeState();  // read with 0x72 (alarm bit) and 0x70
}

TEST_F(HsesSim, ControllerSilentMidCycleThenBackLosesNothing) {
  start();
  HsesLink link(hsesConfig(port_));
  Recorder rec;
  link.setListener(rec.listener());
  ASSERT_TRUE(link.submit(downPick(1)));
  ASSERT_TRUE(rec.waitFor(K::Accepted, 1, 2s)) << rec.dump();
  server_.stop();  // HSES gone; the job goes on and waits for its B011 event to be taken
  ASSERT_TRUE(rec.waitFor(K::Disconnected, ~0ULL, 2s)) << rec.dump();
  EXPECT_FALSE(link.ready());
  std::this_thread::sleep_for(300ms);
  ASSERT_TRUE(server_.start("127.0.0.1", static_cast<std::uint16_t>(port_)));
  ASSERT_TRUE(rec.waitFor(K::Placed, 1, 3s)) << rec.dump();
  EXPECT_TRUE(link.ready());
  EXPECT_EQ(rec.kinds(1), kCycle);
  EXPECT_EQ(runner_->picks_taken(), 1u);
  EXPECT_GE(link.clientStats().timeouts, 1u);
}

TEST_F(HsesSim, PcRefusalWritesNothing) {
  start();
  HsesLink link(hsesConfig(port_));
  Recorder rec;
  link.setListener(rec.listener());
  ASSERT_TRUE(waitUntil([&] { return link.ready(); }, 1s));
  link.submit(downPick(1, 2000));
  PickRequest skew = downPick(2);
  skew.T_rob_pick.linear()(1, 0) = 0.1;
  link.submit(skew);
  ASSERT_TRUE(rec.waitFor(K::Rejected, 2, 1s)) << rec.dump();
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(rec.reason(K::Rejected, 1).rfind("workspace", 0), 0u);
  EXPECT_EQ(rec.reason(K::Rejected, 2).rfind("not_orthonormal", 0), 0u);
  EXPECT_EQ(mpHostPWriteCount(BP_PVAR_PICK), 0u);
  EXPECT_EQ(runner_->picks_taken(), 0u);
}

// HSES is unauthenticated by its design: a plain UDP client may write P501/P502 with X = 5000 mm
// and set the handshake. The job checks its workspace box (D020..D025) before it moves: alarm
// 8013 naming the variable, FAILED workspace (event 6) then CLEAR, no motion.
TEST_F(HsesSim, PlainClientTargetOutsideTheWorkspaceIsRefusedWithAnAlarm) {
  start();
  HsesClient c("127.0.0.1", port_, 50, 1);
  std::string err;
  ASSERT_TRUE(c.open(&err)) << err;
  hses::Position p;
  ASSERT_TRUE(c.readP(BP_PVAR_AUX, p, &err)) << err;
  p.axis = {5000000, 100000, -400000, 1800000, 0, 0, 0, 0};  // X = 5000 mm
  ASSERT_TRUE(c.writeP(BP_PVAR_APPROACH, p, &err)) << err;
  ASSERT_TRUE(c.writeP(BP_PVAR_PICK, p, &err)) << err;
  ASSERT_TRUE(c.writeB(BP_BVAR_POSE_READY, 1, &err)) << err;
  int ev = 0;
  ASSERT_TRUE(waitUntil([&] { return c.readB(BP_BVAR_EVENT, ev, &err) && ev != 0; }, 10s));
  EXPECT_EQ(ev, BP_EV_FAIL_WORKSPACE);
  MP_HOST_ALARM alarm;
  ASSERT_EQ(mpHostGetAlarm(0, &alarm), 0);
  EXPECT_EQ(alarm.code, BP_ALM_WORKSPACE);
  EXPECT_STREQ(alarm.text, "P501 X OUTSIDE WORKSPACE");
  ASSERT_TRUE(c.writeB(BP_BVAR_EVENT, 0, &err));  // acknowledge: the CLEAR follows
  ASSERT_TRUE(waitUntil([&] { return c.readB(BP_BVAR_EVENT, ev, &err) && ev != 0; }, 10s));
  EXPECT_EQ(ev, BP_EV_CLEAR);
  ASSERT_TRUE(c.writeB(BP_BVAR_EVENT, 0, &err));
  EXPECT_EQ(runner_->picks_refused(), 1u);
  EXPECT_EQ(runner_->picks_placed(), 0u);
  EXPECT_EQ(mpHostGetIO(BP_OUT_VACUUM), 0);  // the valve never opened
  // an approach point outside, grasp inside: refused as well, naming P502
  mpHostClearAlarms();
  ASSERT_TRUE(c.writeP(BP_PVAR_APPROACH, p, &err)) << err;
  p.axis[0] = 600000;
  ASSERT_TRUE(c.writeP(BP_PVAR_PICK, p, &err)) << err;
  ASSERT_TRUE(c.writeB(BP_BVAR_POSE_READY, 1, &err)) << err;
  ASSERT_TRUE(waitUntil([&] { return c.readB(BP_BVAR_EVENT, ev, &err) && ev != 0; }, 10s));
  EXPECT_EQ(ev, BP_EV_FAIL_WORKSPACE);
  ASSERT_EQ(mpHostGetAlarm(0, &alarm), 0);
  EXPECT_STREQ(alarm.text, "P502 X OUTSIDE WORKSPACE");
}

// A P-variable write with numbers no pose has (X = INT_MAX) is refused (status 0x1F, added
// 0x0014) with alarm 8014 naming it; nothing is written.
TEST_F(HsesSim, PVariableWriteOutOfRangeIsRefusedWithAnAlarm) {
  start();
  HsesClient c("127.0.0.1", port_, 50, 1);
  std::string err;
  ASSERT_TRUE(c.open(&err)) << err;
  hses::Position p;
  ASSERT_TRUE(c.readP(BP_PVAR_AUX, p, &err)) << err;
  MP_P_VAR_BUFF before;
  mpHostGetP(BP_PVAR_PICK, &before);
  p.axis = {2147483647, 0, 0, 0, 0, 0, 0, 0};
  EXPECT_FALSE(c.writeP(BP_PVAR_PICK, p, &err));
  EXPECT_FALSE(c.lastWasTimeout());
  EXPECT_NE(err.find("0x0014"), std::string::npos) << err;
  MP_HOST_ALARM alarm;
  ASSERT_EQ(mpHostGetAlarm(0, &alarm), 0);
  EXPECT_EQ(alarm.code, BP_ALM_PVAR_RANGE);
  EXPECT_STREQ(alarm.text, "HSES P501 X OUT OF RANGE");
  MP_P_VAR_BUFF after;
  mpHostGetP(BP_PVAR_PICK, &after);
  EXPECT_EQ(after.data[0], before.data[0]);
  p.axis = {600000, 0, 0, 0, -1800001, 0, 0, 0};  // Ry beyond 180 deg
  EXPECT_FALSE(c.writeP(BP_PVAR_PICK, p, &err));
  ASSERT_EQ(mpHostGetAlarm(0, &alarm), 0);
  EXPECT_STREQ(alarm.text, "HSES P501 B OUT OF RANGE");
  p.axis = {600000, 0, 0, 0, 0, 0, 0, 0};
  EXPECT_TRUE(c.writeP(BP_PVAR_PICK, p, &err)) << err;  // a sane one still goes in
}

TEST_F(HsesSim, ClientRequestsAndErrorAnswers) {
  start();
  HsesClient c("127.0.0.1", port_, 50, 1);
  std::string err;
  ASSERT_TRUE(c.open(&err)) << err;
  hses::Position p;
  ASSERT_TRUE(c.readP(BP_PVAR_AUX, p, &err)) << err;
  EXPECT_EQ(p.type, hses::kRobot);
  EXPECT_EQ(p.tool, 1u);
  p.axis = {1000, 2000, 3000, 10, 20, 30, 0, 0};
  ASSERT_TRUE(c.writeP(600, p, &err)) << err;
  hses::Position back;
  ASSERT_TRUE(c.readP(600, back, &err));
  EXPECT_EQ(back, p);
  EXPECT_FALSE(c.readP(5000, back, &err));  // undefined variable: error answer, not a timeout
  EXPECT_FALSE(c.lastWasTimeout());
  EXPECT_NE(err.find("0xB001"), std::string::npos) << err;
  ASSERT_TRUE(c.writeB(20, 7, &err));
  int v = 0;
  ASSERT_TRUE(c.readB(20, v, &err));
  EXPECT_EQ(v, 7);
  ASSERT_TRUE(c.writeIo(2501, 0x05, &err)) << err;  // network inputs 25010..25017
  EXPECT_EQ(mpHostGetIO(25010), 1);
  EXPECT_EQ(mpHostGetIO(25011), 0);
  EXPECT_EQ(mpHostGetIO(25012), 1);
  EXPECT_FALSE(c.writeIo(1001, 1, &err));  // outputs are read-only
  hses::Status s;
  ASSERT_TRUE(c.readStatus(s, &err));
  EXPECT_TRUE(s.running());  // the job runs
  EXPECT_EQ(c.stats().requests, 9u);
  EXPECT_EQ(c.stats().timeouts, 0u);
}

TEST(HsesClientNoServer, TimesOutWithRetriesAndIgnoresGarbage) {
  // a peer that answers every request with garbage: wrong ids, short, bad magic, requests
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
  socklen_t len = sizeof(a);
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  const int port = ntohs(a.sin_port);
  std::atomic<bool> stop{false};
  std::atomic<int> got{0};
  std::thread peer([&] {
    std::mt19937 rng(1);
    std::uint8_t buf[1024];
    while (!stop) {
      pollfd p{fd, POLLIN, 0};
      if (poll(&p, 1, 20) != 1) continue;
      sockaddr_in from{};
      socklen_t fl = sizeof(from);
      const ssize_t n = recvfrom(fd, buf, sizeof(buf), 0, reinterpret_cast<sockaddr*>(&from), &fl);
      if (n < 32) continue;
      ++got;
      auto reply = [&](std::vector<std::uint8_t> d) {
        sendto(fd, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&from), fl);
      };
      std::vector<std::uint8_t> ans(buf, buf + 32);  // echo as an answer with the wrong id
      ans[10] = 1;
      ans[11] = static_cast<std::uint8_t>(buf[11] + 1);
      ans[12] = 0;
      ans[13] = 0;
      ans[14] = 0;
      ans[15] = 0x80;
      ans[6] = 0;
      ans[24] = static_cast<std::uint8_t>(buf[29] + 0x80);
      reply(ans);
      reply(std::vector<std::uint8_t>(buf, buf + n));  // the request itself
      reply({'Y', 'E', 'R'});
      std::vector<std::uint8_t> junk(rng() % 100);
      for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
      reply(junk);
    }
  });
  HsesClient c("127.0.0.1", port, 30, 2);
  std::string err;
  int v = 0;
  EXPECT_FALSE(c.readB(10, v, &err));
  EXPECT_TRUE(c.lastWasTimeout());
  EXPECT_EQ(c.stats().retries, 2u);
  EXPECT_EQ(c.stats().timeouts, 1u);
  EXPECT_GE(c.stats().bad_answers, 6u);
  EXPECT_NE(err.find("no answer after 3 attempts"), std::string::npos) << err;
  EXPECT_EQ(got.load(), 3);
  // the link on top: never ready, one Disconnected, no crash
  {
    RobotLinkConfig cfg = hsesConfig(port);
    HsesLink link(cfg);
    Recorder rec;
    link.setListener(rec.listener());
    link.submit(downPick(1));
    ASSERT_TRUE(rec.waitFor(K::Disconnected, ~0ULL, 2s));
    std::this_thread::sleep_for(300ms);
    EXPECT_FALSE(link.ready());
    EXPECT_EQ(rec.count(K::Disconnected), 1);
    EXPECT_EQ(rec.count(K::Accepted), 0);
    link.stop();
    link.stop();  // idempotent
    EXPECT_FALSE(link.submit(downPick(2)));
  }
  stop = true;
  peer.join();
  close(fd);
}

}  // namespace
