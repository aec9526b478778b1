// Request handling of the MotoPlus application (bp_session.c, bp_io.c) on the host build:
// signing in (the HELLO challenge), duplicate sequence numbers, the journal, refusals, failed
// mp* calls, events, the thesis' functions.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <string>

#include "sim_controller.hpp"

extern "C" {
#include "bp_config.h"
#include "bp_hmac.h"
#include "bp_pose.h"
#include "bp_session.h"
#include "mp_host.h"
}

namespace {

// tool pointing down (a = (0, 0, -1)), at X 600 Y 100 Z -400 mm
const char* kPick = "1 0 0 600 0 -1 0 100 0 0 -1 -400";
const char* kSecret = "0123456789abcdef-test-secret";

class MpSession : public ::testing::Test {
 protected:
  void SetUp() override {
    mpHostReset();
    binpick::sim::seed_controller_state();
    bpConfigDefaults(&cfg_);
    cfg_.verbose = 0;
    char err[128];
    ASSERT_EQ(
        bpConfigSetSecret(&cfg_, kSecret, static_cast<int>(std::strlen(kSecret)), err, sizeof(err)),
        0)
        << err;
    g_bpConfig = cfg_;
    bpSessionInit(&s_, &cfg_);
    signIn("pcA");
  }
  /// A new connection: the greeting and the challenge; returns the nonce.
  std::string connect() {
    char out[BP_MAX_OUT];
    const int n = bpSessionConnect(&s_, out, sizeof(out));
    const std::string banner(out, n > 0 ? n : 0);
    const auto at = banner.find("CHALLENGE 0 ");
    EXPECT_EQ(banner.rfind("HELLO 0 2 binpick-fs100\n", 0), 0u) << banner;
    EXPECT_NE(at, std::string::npos) << banner;
    if (at == std::string::npos) return "";
    return banner.substr(at + 12, 32);
  }
  static std::string helloLine(long seq, const std::string& session, const std::string& nonce,
                               const char* secret = kSecret) {
    char mac[2 * BP_SHA256_LEN + 1];
    bpHelloMac(reinterpret_cast<const unsigned char*>(secret),
               static_cast<int>(std::strlen(secret)), nonce.c_str(), session.c_str(), 2, mac);
    return "HELLO " + std::to_string(seq) + " 2 " + session + " " + mac;
  }
  void signIn(const std::string& session) {
    bpSessionDisconnect(&s_);
    const std::string nonce = connect();
    ASSERT_EQ(send(helloLine(1, session, nonce)), "HELLO 1 2 binpick-fs100\n");
    ASSERT_TRUE(bpSessionSignedIn(&s_));
  }
  std::string send(const std::string& line) {
    char out[BP_MAX_OUT];
    int n = bpSessionHandleLine(&s_, line.data(), static_cast<int>(line.size()), out, sizeof(out));
    return std::string(out, n > 0 ? n : 0);
  }
  std::string pick(long seq, const char* body = kPick) {
    return send("PICK " + std::to_string(seq) + " " + body);
  }
  int b(int n) {
    int v = -1;
    mpHostGetB(n, &v);
    return v;
  }
  std::string drain() {
    std::string all;
    while (const char* e = bpSessionPeek(&s_)) {
      all += e;
      bpSessionPop(&s_);
    }
    return all;
  }
  BP_CONFIG cfg_;
  BP_SESSION s_;
};

TEST_F(MpSession, PickStoresPoseThenSetsReady) {
  EXPECT_EQ(pick(1), "ACK 1 P501\n");
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 1);
  MP_P_VAR_BUFF p, a;
  mpHostGetP(BP_PVAR_PICK, &p);
  mpHostGetP(BP_PVAR_APPROACH, &a);
  EXPECT_EQ(p.dtype, MP_ROBO_DTYPE);
  EXPECT_EQ(p.tool_no, 1);  // from the template P503
  EXPECT_EQ(p.data[0], 600000);
  EXPECT_EQ(p.data[1], 100000);
  EXPECT_EQ(p.data[2], -400000);
  EXPECT_EQ(a.data[2], -400000 + 100000);  // default approach 100 mm back along -a
  EXPECT_EQ(a.data[3], p.data[3]);
  double m[12];
  ASSERT_EQ(bpPVarToMatrix(&p, m), OK);
  EXPECT_NEAR(m[5], -1.0, 1e-9);
  EXPECT_NEAR(m[10], -1.0, 1e-9);
  // explicit approach
  mpHostSetB(BP_BVAR_POSE_READY, 0);
  EXPECT_EQ(send(std::string("PICK 2 ") + kPick + " 50"), "ACK 2 P501\n");
  mpHostGetP(BP_PVAR_APPROACH, &a);
  EXPECT_EQ(a.data[2], -400000 + 50000);
}

TEST_F(MpSession, DuplicateSequenceNeverExecutedTwice) {
  ASSERT_EQ(pick(5), "ACK 5 P501\n");
  const unsigned long writes = mpHostPWriteCount(BP_PVAR_PICK);
  EXPECT_EQ(pick(5), "ACK 5 P501\n");
  EXPECT_EQ(mpHostPWriteCount(BP_PVAR_PICK), writes);
  // the job takes the pose; a resend (e.g. after a reconnect) must not store it again
  mpHostSetB(BP_BVAR_POSE_READY, 0);
  EXPECT_EQ(pick(5, "1 0 0 700 0 -1 0 100 0 0 -1 -400"), "ACK 5 P501\n");
  EXPECT_EQ(mpHostPWriteCount(BP_PVAR_PICK), writes);
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 0);
  EXPECT_EQ(s_.executed, 1u);
  // remembered refusals are replayed too
  EXPECT_EQ(pick(6, "1 0 0 9000 0 -1 0 100 0 0 -1 -400"), "NAK 6 workspace\n");
  EXPECT_EQ(pick(6), "NAK 6 workspace\n");
  EXPECT_EQ(mpHostPWriteCount(BP_PVAR_PICK), writes);
}

TEST_F(MpSession, BusyIsNotRememberedAndRetrySucceeds) {
  ASSERT_EQ(pick(1), "ACK 1 P501\n");
  EXPECT_EQ(pick(2), "NAK 2 busy\n");
  mpHostSetB(BP_BVAR_POSE_READY, 0);  // the job took pick 1
  EXPECT_EQ(pick(2), "ACK 2 P501\n");
  EXPECT_EQ(s_.executed, 2u);
}

TEST_F(MpSession, RefusalsWriteNothing) {
  EXPECT_EQ(pick(1, "1 0 0 1600 0 -1 0 100 0 0 -1 -400"), "NAK 1 workspace\n");
  // pick inside, approach point 100 mm above leaves the box (z max 500)
  EXPECT_EQ(pick(2, "1 0 0 600 0 -1 0 100 0 0 -1 450"), "NAK 2 workspace\n");
  EXPECT_EQ(pick(3, "1 0 0 600 0 -1 0 100 0 0 1 -400"), "NAK 3 not_orthonormal\n");  // det -1
  EXPECT_EQ(pick(4, "1.1 0 0 600 0 -1 0 100 0 0 -1 -400"), "NAK 4 not_orthonormal\n");
  EXPECT_EQ(pick(5, "1 0 0 nan 0 -1 0 100 0 0 -1 -400"), "NAK 5 nan\n");
  EXPECT_EQ(pick(6, "1 0 0 600 0 -1 0 100 0 0 -1 -400 -5"), "NAK 6 parse\n");
  EXPECT_EQ(pick(7, "1 0 0 600 0 -1 0 100 0 0 -1 -400 900"), "NAK 7 parse\n");
  EXPECT_EQ(send("PICK 8 1 0 0"), "NAK 8 parse\n");
  EXPECT_EQ(send("PICK x 1 0 0"), "NAK 0 parse\n");
  EXPECT_EQ(mpHostPWriteCount(BP_PVAR_PICK), 0u);
  EXPECT_EQ(mpHostPWriteCount(BP_PVAR_APPROACH), 0u);
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 0);
}

TEST_F(MpSession, FailedPWriteLeavesPoseNotReady) {
  mpHostInjectVarFault(1, MP_VAR_P, BP_PVAR_PICK, 0, 1);
  EXPECT_EQ(pick(1), "NAK 1 pvar_write\n");
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 0);
  EXPECT_GE(mpHostAlarmCount(), 1);
  MP_HOST_ALARM a;
  ASSERT_EQ(mpHostGetAlarm(0, &a), 0);
  EXPECT_EQ(a.code, BP_ALM_PVAR_WRITE);
  // transient: the same sequence number may be resent and then succeeds
  EXPECT_EQ(pick(1), "ACK 1 P501\n");
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 1);
}

TEST_F(MpSession, FailedFlagWritesNeverLeaveReadySet) {
  // clearing B010 first fails: no position variable is touched
  mpHostInjectVarFault(1, MP_VAR_B, BP_BVAR_POSE_READY, 0, 1);
  EXPECT_EQ(pick(1), "NAK 1 pvar_write\n");
  EXPECT_EQ(mpHostPWriteCount(BP_PVAR_PICK), 0u);
  // setting B010 = 1 after the poses fails (the clear before it succeeds)
  mpHostInjectVarFault(1, MP_VAR_B, BP_BVAR_POSE_READY, 1, 1);
  EXPECT_EQ(pick(2), "NAK 2 pvar_write\n");
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 0);
  // reading the template P503 fails
  mpHostInjectVarFault(0, MP_VAR_P, BP_PVAR_AUX, 0, 1);
  EXPECT_EQ(pick(3), "NAK 3 pvar_write\n");
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 0);
  // a pulse-type template
  MP_P_VAR_BUFF aux;
  mpHostGetP(BP_PVAR_AUX, &aux);
  aux.dtype = MP_PULSE_DTYPE;
  mpHostSetP(BP_PVAR_AUX, &aux);
  EXPECT_EQ(pick(4), "NAK 4 pvar_write\n");
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 0);
  EXPECT_GE(mpHostAlarmCount(), 4);
}

TEST_F(MpSession, ThesisLineGoesToP501) {
  EXPECT_EQ(send("1,0,0,600,0,-1,0,100,0,0,-1,-400"), "ACK 0 P501\n");
  MP_P_VAR_BUFF p;
  mpHostGetP(BP_PVAR_PICK, &p);
  EXPECT_EQ(p.data[0], 600000);
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 1);
  EXPECT_EQ(send("1,0,0,600,0,-1,0,100,0,0,-1"), "NAK 0 parse\n");
}

// Everything that changes state (PICK, the thesis line) and the journal need a signed-in
// connection; STATUS and HEARTBEAT do not.
TEST_F(MpSession, NothingChangesStateBeforeHello) {
  bpSessionDisconnect(&s_);
  connect();
  const unsigned long writes = mpHostPWriteCount(BP_PVAR_PICK);
  EXPECT_EQ(pick(3), "NAK 3 auth\n");
  EXPECT_EQ(send("1,0,0,600,0,-1,0,100,0,0,-1,-400"), "NAK 0 auth\n");
  EXPECT_EQ(send("JOURNAL 4 3"), "NAK 4 auth\n");
  EXPECT_EQ(send("STATUS 5"), "STATUS 5 pending=0 active=0 queued=0\n");
  EXPECT_EQ(send("HEARTBEAT 6"), "HEARTBEAT 6\n");
  EXPECT_EQ(mpHostPWriteCount(BP_PVAR_PICK), writes);
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 0);
  EXPECT_EQ(s_.executed, 0u);
  EXPECT_FALSE(s_.closeAfter);
}

// A wrong answer, a v1 HELLO, a HELLO without answer, a replayed answer: refused (NAK auth or
// version), the connection closed, one attempt per challenge.
TEST_F(MpSession, HelloMustAnswerThisChallenge) {
  bpSessionDisconnect(&s_);
  std::string nonce = connect();
  const std::string good = helloLine(7, "pcA", nonce);
  EXPECT_EQ(send(helloLine(7, "pcA", nonce, "another-secret-of-16+")), "NAK 7 auth\n");
  EXPECT_TRUE(s_.closeAfter);
  EXPECT_FALSE(bpSessionSignedIn(&s_));
  EXPECT_EQ(send(good), "NAK 7 auth\n");  // the challenge is used up
  EXPECT_EQ(pick(8), "NAK 8 auth\n");
  bpSessionDisconnect(&s_);
  nonce = connect();
  EXPECT_EQ(send(good), "NAK 7 auth\n");  // a recorded answer does not fit a new challenge
  bpSessionDisconnect(&s_);
  connect();
  EXPECT_EQ(send("HELLO 1 1 pcA"), "NAK 1 version\n");  // a v1 PC
  EXPECT_TRUE(s_.closeAfter);
  bpSessionDisconnect(&s_);
  connect();
  EXPECT_EQ(send("HELLO 1 2 pcA"), "NAK 1 auth\n");  // no answer
  bpSessionDisconnect(&s_);
  nonce = connect();
  std::string bad = helloLine(2, "pcA", nonce);
  bad.back() = bad.back() == '0' ? '1' : '0';  // one hex digit off
  EXPECT_EQ(send(bad), "NAK 2 auth\n");
  // and a controller without a secret refuses every HELLO
  BP_CONFIG none;
  bpConfigDefaults(&none);
  none.verbose = 0;
  BP_SESSION s2;
  bpSessionInit(&s2, &none);
  char out[BP_MAX_OUT];
  int n = bpSessionConnect(&s2, out, sizeof(out));
  const std::string banner(out, n);
  const std::string line = helloLine(3, "pcA", banner.substr(banner.find("CHALLENGE 0 ") + 12, 32));
  n = bpSessionHandleLine(&s2, line.data(), static_cast<int>(line.size()), out, sizeof(out));
  EXPECT_EQ(std::string(out, n), "NAK 3 auth\n");
}

// A new session resets nothing that could make a pick run twice: the memory of answered
// sequence numbers is kept by session and survives other sessions.
TEST_F(MpSession, NewSessionResetsNothing) {
  ASSERT_EQ(pick(3), "ACK 3 P501\n");
  mpHostSetB(BP_BVAR_POSE_READY, 0);
  signIn("pcA");  // a reconnect of the same PC: its resend is answered from memory
  EXPECT_EQ(pick(3), "ACK 3 P501\n");
  EXPECT_EQ(s_.executed, 1u);
  signIn("pcB");  // another PC process: its own numbers
  EXPECT_EQ(pick(5), "ACK 5 P501\n");
  mpHostSetB(BP_BVAR_POSE_READY, 0);
  EXPECT_EQ(s_.executed, 2u);
  signIn("pcA");  // the first one comes back and resends: still not run again
  EXPECT_EQ(pick(3), "ACK 3 P501\n");
  EXPECT_EQ(s_.executed, 2u);
  EXPECT_EQ(send("HEARTBEAT 9"), "HEARTBEAT 9\n");
  EXPECT_EQ(send("HEARTBEAT 0"), "");
  EXPECT_EQ(send("STATUS 10"), "STATUS 10 pending=5 active=3 queued=0\n");
}

// The journal: the fate of each PICK of the session by its seq (PROTOCOL.md section 6).
TEST_F(MpSession, JournalTellsTheFateOfEachPick) {
  EXPECT_EQ(send("JOURNAL 1 21"), "JOURNAL 1 21 unknown\n");
  ASSERT_EQ(pick(21), "ACK 21 P501\n");
  EXPECT_EQ(send("JOURNAL 2 21"), "JOURNAL 2 21 waiting\n");
  mpHostSetB(BP_BVAR_POSE_READY, 0);  // the job takes it
  bpSessionPoll(&s_);
  EXPECT_EQ(send("JOURNAL 3 21"), "JOURNAL 3 21 running\n");
  mpHostSetB(BP_BVAR_EVENT, BP_EV_PICKED);
  bpSessionPoll(&s_);
  EXPECT_EQ(send("JOURNAL 4 21"), "JOURNAL 4 21 picked\n");
  mpHostSetB(BP_BVAR_EVENT, BP_EV_CLEAR);
  bpSessionPoll(&s_);
  mpHostSetB(BP_BVAR_EVENT, BP_EV_PLACED);
  bpSessionPoll(&s_);
  EXPECT_EQ(send("JOURNAL 5 21"), "JOURNAL 5 21 placed\n");
  ASSERT_EQ(pick(22), "ACK 22 P501\n");
  mpHostSetB(BP_BVAR_POSE_READY, 0);
  mpHostSetB(BP_BVAR_EVENT, BP_EV_FAIL_VACUUM);
  bpSessionPoll(&s_);
  EXPECT_EQ(send("JOURNAL 6 22"), "JOURNAL 6 22 failing vacuum\n");  // finished at its CLEAR
  mpHostSetB(BP_BVAR_EVENT, BP_EV_CLEAR);
  bpSessionPoll(&s_);
  EXPECT_EQ(send("JOURNAL 7 22"), "JOURNAL 7 22 failed vacuum\n");
  EXPECT_EQ(pick(23, "1 0 0 600 0 -1 0 100 0 0 -1 -4000"), "NAK 23 workspace\n");
  EXPECT_EQ(send("JOURNAL 8 23"), "JOURNAL 8 23 refused workspace\n");
  signIn("pcB");  // another session's journal is its own
  EXPECT_EQ(send("JOURNAL 9 21"), "JOURNAL 9 21 unknown\n");
  signIn("pcA");
  EXPECT_EQ(send("JOURNAL 10 21"), "JOURNAL 10 21 placed\n");
  // a journal full of refusals never forgets a pick in progress
  ASSERT_EQ(pick(24), "ACK 24 P501\n");
  for (long q = 100; q < 100 + 2 * BP_MEMO_SIZE; ++q)
    ASSERT_EQ(pick(q, "1 0 0 600 0 -1 0 100 0 0 -1 -4000"),
              "NAK " + std::to_string(q) + " workspace\n");
  EXPECT_EQ(send("JOURNAL 11 24"), "JOURNAL 11 24 waiting\n");
}

TEST_F(MpSession, JobEventsCarryTheSequenceNumber) {
  ASSERT_EQ(pick(11), "ACK 11 P501\n");
  bpSessionPoll(&s_);
  EXPECT_EQ(drain(), "");
  mpHostSetB(BP_BVAR_POSE_READY, 0);  // job: SET B010 0
  mpHostSetB(BP_BVAR_EVENT, BP_EV_PICKED);
  bpSessionPoll(&s_);
  EXPECT_EQ(b(BP_BVAR_EVENT), 0);  // acknowledged for BP_EVWAIT
  mpHostSetB(BP_BVAR_EVENT, BP_EV_CLEAR);
  bpSessionPoll(&s_);
  EXPECT_EQ(send("STATUS 1"), "STATUS 1 pending=0 active=11 queued=2\n");
  mpHostSetB(BP_BVAR_EVENT, BP_EV_PLACED);
  bpSessionPoll(&s_);
  EXPECT_EQ(drain(), "PICKED 11\nCLEAR 11\nPLACED 11\n");
  // a failed pick: FAILED then CLEAR ends it
  ASSERT_EQ(pick(12), "ACK 12 P501\n");
  mpHostSetB(BP_BVAR_POSE_READY, 0);
  mpHostSetB(BP_BVAR_EVENT, BP_EV_FAIL_VACUUM);
  bpSessionPoll(&s_);
  mpHostSetB(BP_BVAR_EVENT, BP_EV_CLEAR);
  bpSessionPoll(&s_);
  EXPECT_EQ(drain(), "FAILED 12 vacuum\nCLEAR 12\n");
  EXPECT_EQ(send("STATUS 2"), "STATUS 2 pending=0 active=0 queued=0\n");
  // a failed acknowledgement forwards nothing and is retried on the next poll
  mpHostSetB(BP_BVAR_EVENT, BP_EV_PICKED);
  mpHostInjectVarFault(1, MP_VAR_B, BP_BVAR_EVENT, 0, 1);
  bpSessionPoll(&s_);
  EXPECT_EQ(drain(), "");
  bpSessionPoll(&s_);
  EXPECT_EQ(drain(), "PICKED 0\n");
}

TEST_F(MpSession, Signal10030SendsP500) {
  bpSessionPoll(&s_);  // learns the initial level
  mpHostSetIO(BP_SIG_SENDPOSE, 1);
  bpSessionPoll(&s_);
  bpSessionPoll(&s_);  // level stays high: no second send
  std::string ev = drain();
  ASSERT_EQ(ev.rfind("POSE 0 P500 ", 0), 0u) << ev;
  EXPECT_EQ(std::count(ev.begin(), ev.end(), '\n'), 1);
  BP_MSG m;
  std::string nums = ev.substr(12, ev.size() - 13);
  std::string line = "PICK 1 " + nums;
  ASSERT_EQ(bpParseLine(line.data(), static_cast<int>(line.size()), &m), BP_OK) << line;
  EXPECT_NEAR(m.m[0], -0.173616, 5.1e-7);
  EXPECT_NEAR(m.m[3], 513.422, 1e-6);
  EXPECT_NEAR(m.m[11], -445.163, 1e-6);
}

TEST_F(MpSession, Signal10035BuildsP501FromRegisters) {
  const float r[12] = {1, 0, 0, 650, 0, -1, 0, -20, 0, 0, -1, -430};
  for (int k = 0; k < 12; ++k) mpHostSetR(BP_RREG_MATRIX + k, r[k]);
  bpSessionPoll(&s_);
  mpHostSetIO(BP_SIG_RREG_PICK, 1);
  bpSessionPoll(&s_);
  EXPECT_EQ(drain(), "ACK 0 P501\n");
  MP_P_VAR_BUFF p;
  mpHostGetP(BP_PVAR_PICK, &p);
  EXPECT_EQ(p.data[0], 650000);
  EXPECT_EQ(p.data[1], -20000);
  EXPECT_EQ(p.data[2], -430000);
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 1);
  // a bad matrix in the registers is refused
  mpHostSetIO(BP_SIG_RREG_PICK, 0);
  mpHostSetB(BP_BVAR_POSE_READY, 0);
  mpHostSetR(BP_RREG_MATRIX + 0, 2.0f);
  bpSessionPoll(&s_);
  mpHostSetIO(BP_SIG_RREG_PICK, 1);
  bpSessionPoll(&s_);
  EXPECT_EQ(drain(), "NAK 0 not_orthonormal\n");
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 0);
}

TEST_F(MpSession, Signal10035UnreadableRegisterIsRegRead) {
  const float r[12] = {1, 0, 0, 650, 0, -1, 0, -20, 0, 0, -1, -430};
  for (int k = 0; k < 12; ++k) mpHostSetR(BP_RREG_MATRIX + k, r[k]);
  const unsigned long writes = mpHostPWriteCount(BP_PVAR_PICK);
  mpHostInjectVarFault(0, MP_VAR_R, -1, 3, 1);  // R003 of the matrix cannot be read
  bpSessionPoll(&s_);
  mpHostSetIO(BP_SIG_RREG_PICK, 1);
  bpSessionPoll(&s_);
  EXPECT_EQ(drain(), "NAK 0 reg_read\n");
  EXPECT_EQ(b(BP_BVAR_POSE_READY), 0);
  EXPECT_EQ(mpHostPWriteCount(BP_PVAR_PICK), writes);
  MP_HOST_ALARM a;
  ASSERT_EQ(mpHostGetAlarm(0, &a), 0);
  EXPECT_EQ(a.code, BP_ALM_HANDSHAKE);
  EXPECT_EQ(static_cast<int>(a.subcode), 5);
}

}  // namespace
